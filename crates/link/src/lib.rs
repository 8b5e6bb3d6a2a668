//! MAVLink: telemetry conversion, `.tlog` logs, framing, signing and the links.
//!
//! - [`convert`]: the only place MAVLink's scaled units exist. [`Snapshot`](shearguard_core::sim::Snapshot)
//!   → the messages a fixed-wing ArduPilot-style autopilot streams ([`TelemetryEncoder`]), and
//!   received messages → an SI [`Telemetry`] view that rejects (and counts) non-finite and
//!   out-of-range values.
//! - [`tlog`]: `.tlog` records (8-byte big-endian µs Unix timestamp + one raw v1/v2 frame), a
//!   writer and a resynchronising reader.
//! - [`framing`]: the pure resynchronising frame decoder and the encoder (shared by every
//!   link, the fuzz target and the property test); [`signing`]: MAVLink 2 message signing.
//! - [`transport`]: UDP (in/out), TCP (client/server, reconnecting) and serial links, each run
//!   by a tokio task behind channels ([`transport::open`] → [`transport::LinkHandle`]), each
//!   with several peers where the transport allows (udpin, tcpin).
//! - [`router`]: the MAVLink routing rules (pure); [`hub`]: several links at once with
//!   routing between them (what the vehicle and the daemon run on).
//!
//! The dialect is `ardupilotmega` (it includes `common`, and has WIND and AOA_SSA), built with
//! `mav2-message-extensions` and `mav2-message-signing` (see docs/mavlink.md#the-mavlink-interface-of-the-advisory-daemon).
//! Identity: the simulated vehicle is system [`VEHICLE_SYSTEM_ID`], component
//! [`AUTOPILOT_COMPONENT_ID`]; the daemon is component [`COMPANION_COMPONENT_ID`] of the same
//! system.

pub mod address;
pub mod convert;
pub mod framing;
pub mod hub;
pub mod router;
pub mod signing;
pub mod tlog;
pub mod transport;

pub use convert::{EncoderConfig, GeoOrigin, Telemetry, TelemetryEncoder, TelemetryKind};
pub use mavlink::dialects::ardupilotmega as dialect;
pub use mavlink::dialects::ardupilotmega::MavMessage;
pub use mavlink::{MavHeader, MavlinkVersion};
pub use tlog::{TlogError, TlogItem, TlogReader, TlogRecord, TlogStats, TlogWriter};

/// System id of the (simulated) vehicle.
pub const VEHICLE_SYSTEM_ID: u8 = 1;
/// Component id of its autopilot (`MAV_COMP_ID_AUTOPILOT1`).
pub const AUTOPILOT_COMPONENT_ID: u8 = 1;
/// Component id of the advisory daemon (`MAV_COMP_ID_ONBOARD_COMPUTER`).
pub const COMPANION_COMPONENT_ID: u8 = 191;

/// The header the simulated autopilot sends with (system 1, component 1).
pub fn vehicle_header(sequence: u8) -> MavHeader {
    MavHeader {
        system_id: u32::from(VEHICLE_SYSTEM_ID),
        component_id: AUTOPILOT_COMPONENT_ID,
        sequence,
    }
}
