//! The small services a ground station expects of an autopilot besides telemetry (pure): the
//! mission protocol with an empty mission, TIMESYNC, MAVLink FTP refused, HOME_POSITION, and
//! ArduPilot's per-link stream-rate groups (`SRn_*`, REQUEST_DATA_STREAM).
//!
//! - **Mission** (mavlink.io "Mission Protocol"): the vehicle stores no items of any type
//!   (mission, fence, rally). MISSION_REQUEST_LIST → MISSION_COUNT 0 of the type asked;
//!   an upload (MISSION_COUNT n) → MISSION_ACK ACCEPTED for 0 items, else NO_SPACE (capacity
//!   0); MISSION_CLEAR_ALL → ACCEPTED; a request for any item → INVALID_SEQUENCE.
//! - **TIMESYNC** (mavlink.io "Time Synchronization"): a request (`tc1` = 0) is answered with
//!   `tc1` = our clock in ns and the request's `ts1`, addressed to the requester; answers
//!   (`tc1` ≠ 0) are not answered.
//! - **FTP**: not implemented, and not claimed (no FTP bit in AUTOPILOT_VERSION); so that a
//!   client that tries anyway (MAVProxy fetches parameters by FTP first) learns at once
//!   instead of timing out, every request is answered with a NAK: opening or listing →
//!   `FileNotFound` (there are no files), TerminateSession / ResetSessions → ACK (nothing to
//!   end), anything else → `UnknownCommand`.
//! - **HOME_POSITION**: the runway threshold (the NED origin), zero local offset, identity
//!   attitude, approach vector (0, 0, 0).
//! - **Stream groups**: per link n, `SRn_RAW_SENS` (HIGHRES_IMU), `SRn_EXT_STAT` (SYS_STATUS),
//!   `SRn_POSITION` (GLOBAL_POSITION_INT, LOCAL_POSITION_NED), `SRn_EXTRA1` (ATTITUDE, AOA_SSA),
//!   `SRn_EXTRA2` (VFR_HUD), `SRn_EXTRA3` (WIND), in Hz (0 = off), as ArduPlane groups them; a
//!   PARAM_SET or a REQUEST_DATA_STREAM sets every message of the group on that link (a later
//!   SET_MESSAGE_INTERVAL for one message is not reflected in the parameter, as in ArduPilot).

use shearguard_link::dialect::{
    FILE_TRANSFER_PROTOCOL_DATA, HOME_POSITION_DATA, MISSION_ACK_DATA, MISSION_COUNT_DATA,
    MavMissionResult, MavMissionType, TIMESYNC_DATA,
};
use shearguard_link::{GeoOrigin, MavHeader, MavMessage, TelemetryKind};

/// MAVLink FTP opcodes and errors used here (mavlink.io "File Transfer Protocol").
pub mod ftp {
    /// TerminateSession.
    pub const OP_TERMINATE_SESSION: u8 = 1;
    /// ResetSessions.
    pub const OP_RESET_SESSIONS: u8 = 2;
    /// ListDirectory.
    pub const OP_LIST_DIRECTORY: u8 = 3;
    /// OpenFileRO.
    pub const OP_OPEN_FILE_RO: u8 = 4;
    /// OpenFileWO.
    pub const OP_OPEN_FILE_WO: u8 = 11;
    /// CalcFileCRC32.
    pub const OP_CALC_FILE_CRC32: u8 = 14;
    /// ListDirectoryWithTime (not in every spec revision; MAVProxy uses it).
    pub const OP_LIST_DIRECTORY_WITH_TIME: u8 = 16;
    /// ACK.
    pub const OP_ACK: u8 = 128;
    /// NAK.
    pub const OP_NAK: u8 = 129;
    /// Unknown command.
    pub const ERR_UNKNOWN_COMMAND: u8 = 7;
    /// File not found.
    pub const ERR_FILE_NOT_FOUND: u8 = 10;
}

fn ids(from: &MavHeader) -> (u8, u8) {
    (u8::try_from(from.system_id).unwrap_or(0), from.component_id)
}

/// MISSION_COUNT 0 of `mission_type`, to the requester.
pub fn mission_count_empty(from: &MavHeader, mission_type: MavMissionType) -> MavMessage {
    let (s, c) = ids(from);
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 0,
        target_system: s,
        target_component: c,
        mission_type,
        opaque_id: 0,
    })
}

/// MISSION_ACK `result` for `mission_type`, to the requester.
pub fn mission_ack(
    from: &MavHeader,
    mission_type: MavMissionType,
    result: MavMissionResult,
) -> MavMessage {
    let (s, c) = ids(from);
    MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: s,
        target_component: c,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    })
}

/// The answer to a TIMESYNC at our clock `now_ns` (`None` for an answer).
pub fn timesync_reply(from: &MavHeader, t: &TIMESYNC_DATA, now_ns: i64) -> Option<MavMessage> {
    if t.tc1 != 0 {
        return None;
    }
    let (s, c) = ids(from);
    Some(MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: now_ns,
        ts1: t.ts1,
        target_system: s,
        target_component: c,
    }))
}

/// The answer to an FTP request (see the module docs).
pub fn ftp_reply(from: &MavHeader, f: &FILE_TRANSFER_PROTOCOL_DATA) -> MavMessage {
    let p = &f.payload;
    let seq = u16::from_le_bytes([p[0], p[1]]);
    let (session, opcode) = (p[2], p[3]);
    let (op, err) = match opcode {
        ftp::OP_TERMINATE_SESSION | ftp::OP_RESET_SESSIONS => (ftp::OP_ACK, None),
        ftp::OP_LIST_DIRECTORY
        | ftp::OP_OPEN_FILE_RO
        | ftp::OP_OPEN_FILE_WO
        | ftp::OP_CALC_FILE_CRC32
        | ftp::OP_LIST_DIRECTORY_WITH_TIME => (ftp::OP_NAK, Some(ftp::ERR_FILE_NOT_FOUND)),
        _ => (ftp::OP_NAK, Some(ftp::ERR_UNKNOWN_COMMAND)),
    };
    let mut payload = [0u8; 251];
    payload[..2].copy_from_slice(&seq.wrapping_add(1).to_le_bytes());
    payload[2] = session;
    payload[3] = op;
    payload[4] = u8::from(err.is_some()); // size
    payload[5] = opcode; // req_opcode
    // burst_complete, padding 0; offset 0.
    if let Some(e) = err {
        payload[12] = e;
    }
    let (s, c) = ids(from);
    MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system: s,
        target_component: c,
        payload,
    })
}

/// HOME_POSITION at the runway threshold `origin`, at stream time `t_s`.
pub fn home_position(origin: &GeoOrigin, t_s: f64) -> MavMessage {
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: (origin.lat_deg * 1e7).round() as i32,
        longitude: (origin.lon_deg * 1e7).round() as i32,
        altitude: (origin.alt_amsl_m * 1e3).round() as i32,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: (t_s.max(0.0) * 1e6) as u64,
    })
}

/// ArduPlane's stream groups as the vehicle streams them: (parameter suffix,
/// REQUEST_DATA_STREAM id, messages).
pub const STREAM_GROUPS: [(&str, u8, &[TelemetryKind]); 6] = [
    ("RAW_SENS", 1, &[TelemetryKind::HighresImu]),
    ("EXT_STAT", 2, &[TelemetryKind::SysStatus]),
    (
        "POSITION",
        6,
        &[
            TelemetryKind::GlobalPositionInt,
            TelemetryKind::LocalPositionNed,
        ],
    ),
    (
        "EXTRA1",
        10,
        &[TelemetryKind::Attitude, TelemetryKind::AoaSsa],
    ),
    ("EXTRA2", 11, &[TelemetryKind::VfrHud]),
    ("EXTRA3", 12, &[TelemetryKind::Wind]),
];

/// The parameter name of group `suffix` on link `link`.
pub fn stream_param(link: usize, suffix: &str) -> String {
    format!("SR{link}_{suffix}")
}

/// `(link, group index)` of a stream parameter name.
pub fn parse_stream_param(name: &str) -> Option<(usize, usize)> {
    let rest = name.strip_prefix("SR")?;
    let (n, suffix) = rest.split_once('_')?;
    let link = n.parse().ok()?;
    let g = STREAM_GROUPS.iter().position(|(s, _, _)| *s == suffix)?;
    Some((link, g))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 230,
            sequence: 0,
        }
    }

    #[test]
    fn ftp_requests_are_refused_in_the_spec_layout() {
        // mavlink.io FTP payload: seq u16, session, opcode, size, req_opcode, burst_complete,
        // padding, offset u32, data.
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&41u16.to_le_bytes());
        payload[2] = 3;
        payload[3] = ftp::OP_OPEN_FILE_RO;
        let req = FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
        };
        let MavMessage::FILE_TRANSFER_PROTOCOL(r) = ftp_reply(&gcs(), &req) else {
            panic!()
        };
        assert_eq!(u16::from_le_bytes([r.payload[0], r.payload[1]]), 42);
        assert_eq!(
            (r.payload[2], r.payload[3], r.payload[4], r.payload[5]),
            (3, ftp::OP_NAK, 1, ftp::OP_OPEN_FILE_RO)
        );
        assert_eq!(r.payload[12], ftp::ERR_FILE_NOT_FOUND);
        assert_eq!((r.target_system, r.target_component), (255, 230));
        let mut t = req;
        t.payload[3] = ftp::OP_TERMINATE_SESSION;
        let MavMessage::FILE_TRANSFER_PROTOCOL(r) = ftp_reply(&gcs(), &t) else {
            panic!()
        };
        assert_eq!((r.payload[3], r.payload[4]), (ftp::OP_ACK, 0));
        t.payload[3] = 7; // WriteFile
        let MavMessage::FILE_TRANSFER_PROTOCOL(r) = ftp_reply(&gcs(), &t) else {
            panic!()
        };
        assert_eq!(r.payload[12], ftp::ERR_UNKNOWN_COMMAND);
    }

    #[test]
    fn timesync_answers_requests_only() {
        let req = TIMESYNC_DATA {
            tc1: 0,
            ts1: 123_456,
            target_system: 0,
            target_component: 0,
        };
        let Some(MavMessage::TIMESYNC(r)) = timesync_reply(&gcs(), &req, 9_000) else {
            panic!()
        };
        assert_eq!((r.tc1, r.ts1, r.target_system), (9_000, 123_456, 255));
        let ans = TIMESYNC_DATA { tc1: 5, ..req };
        assert!(timesync_reply(&gcs(), &ans, 9_000).is_none());
    }

    #[test]
    fn stream_parameter_names() {
        assert_eq!(stream_param(1, "EXTRA1"), "SR1_EXTRA1");
        assert_eq!(parse_stream_param("SR1_EXTRA1"), Some((1, 3)));
        assert_eq!(parse_stream_param("SR0_RAW_SENS"), Some((0, 0)));
        assert_eq!(parse_stream_param("SR1_NOPE"), None);
        assert_eq!(parse_stream_param("SYSID_MYGCS"), None);
        assert!(
            STREAM_GROUPS
                .iter()
                .all(|(s, _, _)| stream_param(99, s).len() <= 16)
        );
    }

    #[test]
    fn home_is_the_threshold() {
        let o = GeoOrigin::new(39.85, -104.67, 1655.0).unwrap();
        let MavMessage::HOME_POSITION(h) = home_position(&o, 2.0) else {
            panic!()
        };
        assert_eq!(
            (h.latitude, h.longitude, h.altitude),
            (398_500_000, -1_046_700_000, 1_655_000)
        );
        assert_eq!((h.x, h.y, h.z, h.q), (0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0]));
    }
}
