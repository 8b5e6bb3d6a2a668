//! MAVLink frames on bytes, pure (no I/O, no tokio): the decoder every link, the fuzz target
//! and the property test share, and the encoder.
//!
//! # Decoding ([`FrameDecoder`])
//! Bytes arrive in *units*: a UDP datagram (a frame never spans two: a partial frame at the end
//! of one is counted as truncated) or a read from a byte stream (TCP, serial: a partial frame
//! waits for the next read). The decoder looks for a start marker (`0xFE` v1, `0xFD` v2),
//! reads the length from the header, and accepts a candidate only when its CRC (with the
//! dialect's CRC_EXTRA) matches; otherwise it resumes one byte after the candidate's marker,
//! so a false marker inside garbage or inside a payload never loses the frame behind it.
//! Everything skipped between two good frames is one *bad region*, counted once by its first
//! failure: [`DecodeCounts::bad_crc`] (a complete candidate whose CRC does not match, which is
//! also what a frame cut short in mid-stream looks like) or [`DecodeCounts::bad_frame`]
//! (bytes without a marker, unsupported incompat flags, a frame truncated by the end of a
//! datagram).
//!
//! A frame whose message id the dialect does not know cannot have its CRC checked (no
//! CRC_EXTRA), so it is never trusted to skip by its length (garbage that happens to look like
//! a frame header right after a good frame would otherwise swallow the good frames behind it):
//! the decoder resumes one byte after its marker like any bad candidate. The bad region it
//! starts is counted as [`DecodeCounts::unknown_message`] when it starts in sync (at the start
//! of a unit or right after a good frame) and its boundary looks right (a marker or the end of
//! the unit right after its declared length), otherwise as [`DecodeCounts::bad_frame`]. A CRC-valid
//! frame whose payload does not decode (an enum value the dialect lacks) is
//! [`DecodeCounts::decode_errors`], one per frame. rust-mavlink's own reader drops both kinds
//! silently (docs/mavlink.md#links-and-routing); here they are counted.
//!
//! Signed frames (v2, incompat flag 0x01) carry a 13-byte trailer; with a [`Signer`] the
//! decoder applies its verdict ([`Verdict`]) and counts rejections; without one, signed and
//! unsigned frames are delivered alike (the signature is not checked). Incompat flags other
//! than "signed" (rust-mavlink's experimental sysid32) are not accepted.
//!
//! # Encoding ([`encode_frame`])
//! MAVLink 2 (payload trailing zeros truncated, as the spec says) or MAVLink 1 (message ids
//! ≤ 255, no extension fields); signed with a [`Signer`] (v2 only).

use super::signing::{IFLAG_SIGNED, SIGNATURE_TRAILER_LEN, Signer, Verdict};
use crate::{MavHeader, MavMessage};
use mavlink::{MavlinkVersion, Message, calculate_crc};

/// MAVLink 1 start marker.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 start marker.
pub const STX_V2: u8 = 0xFD;
/// v1 header bytes, marker included.
pub const V1_HEADER_LEN: usize = 6;
/// v2 header bytes, marker included.
pub const V2_HEADER_LEN: usize = 10;
/// Checksum bytes.
pub const CRC_LEN: usize = 2;
/// The longest frame: a signed v2 frame with a 255-byte payload.
pub const MAX_FRAME_LEN: usize = V2_HEADER_LEN + 255 + CRC_LEN + SIGNATURE_TRAILER_LEN;

/// Counts of what the decoder saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeCounts {
    /// Frames delivered.
    pub frames: u64,
    /// Bad regions starting with a CRC mismatch.
    pub bad_crc: u64,
    /// Bad regions starting with garbage, unsupported flags or a truncated frame.
    pub bad_frame: u64,
    /// Bad regions starting with a plausible frame of a message id the dialect does not know.
    pub unknown_message: u64,
    /// CRC-valid frames whose payload does not decode.
    pub decode_errors: u64,
    /// Unsigned frames rejected because signing is required.
    pub unsigned_rejected: u64,
    /// Signed frames with a wrong signature.
    pub bad_signature: u64,
    /// Authentic signed frames whose timestamp did not increase (replays).
    pub replayed: u64,
}

impl DecodeCounts {
    /// Add `o` to `self`.
    pub fn add(&mut self, o: &DecodeCounts) {
        self.frames += o.frames;
        self.bad_crc += o.bad_crc;
        self.bad_frame += o.bad_frame;
        self.unknown_message += o.unknown_message;
        self.decode_errors += o.decode_errors;
        self.unsigned_rejected += o.unsigned_rejected;
        self.bad_signature += o.bad_signature;
        self.replayed += o.replayed;
    }

    /// Frames and regions that were not delivered.
    pub fn rejected(&self) -> u64 {
        self.bad_crc
            + self.bad_frame
            + self.unknown_message
            + self.decode_errors
            + self.unsigned_rejected
            + self.bad_signature
            + self.replayed
    }
}

/// One decoded, accepted frame.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedFrame {
    /// Sender and sequence.
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
    /// Protocol version.
    pub version: MavlinkVersion,
    /// Whether it was signed (and, with a signer, verified).
    pub signed: bool,
    /// The frame as received, marker to CRC (signature trailer included).
    pub raw: Vec<u8>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BadKind {
    Crc,
    Frame,
    Unknown,
}

enum Step {
    /// Need more bytes (stream units only).
    More,
    /// Skip the candidate's marker: a bad region of this kind.
    Skip(BadKind),
    /// A frame of `len` bytes at the cursor: deliver (or count) it.
    Frame(usize),
}

/// A resynchronising MAVLink frame decoder (see the module docs).
#[derive(Debug, Default, Clone)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    in_bad: bool,
}

/// The declared frame length of a candidate starting at `b[0]` (a marker), when the header
/// prefix is there: `Ok(None)` = need more bytes, `Err` = unsupported flags.
fn declared_len(b: &[u8]) -> Result<Option<(usize, bool)>, ()> {
    match b[0] {
        STX_V1 => Ok(b
            .get(1)
            .map(|&len| (V1_HEADER_LEN + usize::from(len) + CRC_LEN, false))),
        _ => {
            if b.len() < 3 {
                return Ok(None);
            }
            let flags = b[2];
            if flags & !IFLAG_SIGNED != 0 {
                return Err(());
            }
            let signed = flags & IFLAG_SIGNED != 0;
            let sig = if signed { SIGNATURE_TRAILER_LEN } else { 0 };
            Ok(Some((
                V2_HEADER_LEN + usize::from(b[1]) + CRC_LEN + sig,
                signed,
            )))
        }
    }
}

fn message_id_of(frame: &[u8]) -> u32 {
    if frame[0] == STX_V1 {
        u32::from(frame[5])
    } else {
        u32::from_le_bytes([frame[7], frame[8], frame[9], 0])
    }
}

fn known(id: u32) -> bool {
    MavMessage::default_message_from_id(id).is_some()
}

impl FrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Bytes held back waiting for the rest of a frame (stream units).
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    fn bad(&mut self, kind: BadKind, counts: &mut DecodeCounts) {
        if !self.in_bad {
            self.in_bad = true;
            match kind {
                BadKind::Crc => counts.bad_crc += 1,
                BadKind::Frame => counts.bad_frame += 1,
                BadKind::Unknown => counts.unknown_message += 1,
            }
        }
    }

    fn step(b: &[u8], end: bool, in_bad: bool) -> Step {
        let Ok(len) = declared_len(b) else {
            return Step::Skip(BadKind::Frame);
        };
        let Some((len, _signed)) = len else {
            return if end {
                Step::Skip(BadKind::Frame)
            } else {
                Step::More
            };
        };
        if b.len() < len {
            return if end {
                Step::Skip(BadKind::Frame)
            } else {
                Step::More
            };
        }
        let (header_len, payload_len) = if b[0] == STX_V1 {
            (V1_HEADER_LEN, usize::from(b[1]))
        } else {
            (V2_HEADER_LEN, usize::from(b[1]))
        };
        let id = message_id_of(b);
        if !known(id) {
            // Unverifiable: never skipped by its length. Classified as an unknown message when
            // in sync with a plausible boundary (a marker or the end of the unit after it).
            if in_bad {
                return Step::Skip(BadKind::Frame);
            }
            return match b.get(len) {
                Some(&STX_V1 | &STX_V2) => Step::Skip(BadKind::Unknown),
                None if end => Step::Skip(BadKind::Unknown),
                None => Step::More,
                Some(_) => Step::Skip(BadKind::Frame),
            };
        }
        let crc_at = header_len + payload_len;
        let wire = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
        if calculate_crc(&b[1..crc_at], MavMessage::extra_crc(id)) != wire {
            return Step::Skip(BadKind::Crc);
        }
        Step::Frame(len)
    }

    /// Decode one unit of bytes. `end_of_unit`: the unit is complete (a datagram); otherwise
    /// (a stream read) an incomplete frame at the end is kept for the next call. Accepted
    /// frames are appended to `out`; everything else is counted in `counts`.
    pub fn decode(
        &mut self,
        data: &[u8],
        end_of_unit: bool,
        mut signer: Option<&mut Signer>,
        counts: &mut DecodeCounts,
        out: &mut Vec<DecodedFrame>,
    ) {
        let mut owned = std::mem::take(&mut self.buf);
        let b: &[u8] = if owned.is_empty() {
            data
        } else {
            owned.extend_from_slice(data);
            &owned
        };
        let mut i = 0;
        while i < b.len() {
            let Some(k) = b[i..].iter().position(|&c| c == STX_V1 || c == STX_V2) else {
                self.bad(BadKind::Frame, counts);
                i = b.len();
                break;
            };
            if k > 0 {
                self.bad(BadKind::Frame, counts);
                i += k;
            }
            match Self::step(&b[i..], end_of_unit, self.in_bad) {
                Step::More => break,
                Step::Skip(kind) => {
                    self.bad(kind, counts);
                    i += 1;
                }
                Step::Frame(len) => {
                    self.in_bad = false;
                    let frame = &b[i..i + len];
                    i += len;
                    if let Some(f) = Self::accept(frame, signer.as_deref_mut(), counts) {
                        counts.frames += 1;
                        out.push(f);
                    }
                }
            }
        }
        if end_of_unit {
            self.in_bad = false;
        } else if i < b.len() {
            self.buf = b[i..].to_vec();
        }
    }

    /// A CRC-valid frame: signing policy, then the payload.
    fn accept(
        frame: &[u8],
        signer: Option<&mut Signer>,
        counts: &mut DecodeCounts,
    ) -> Option<DecodedFrame> {
        let v1 = frame[0] == STX_V1;
        let signed = !v1 && frame[2] & IFLAG_SIGNED != 0;
        let id = message_id_of(frame);
        let (seq, sys, comp) = if v1 {
            (frame[2], frame[3], frame[4])
        } else {
            (frame[4], frame[5], frame[6])
        };
        if let Some(s) = signer {
            match s.verify(frame, signed, id, sys, comp) {
                Verdict::AcceptedSigned | Verdict::AcceptedUnsigned => {}
                Verdict::RejectedUnsigned => {
                    counts.unsigned_rejected += 1;
                    return None;
                }
                Verdict::BadSignature => {
                    counts.bad_signature += 1;
                    return None;
                }
                Verdict::Replayed => {
                    counts.replayed += 1;
                    return None;
                }
            }
        }
        let (version, header_len) = if v1 {
            (MavlinkVersion::V1, V1_HEADER_LEN)
        } else {
            (MavlinkVersion::V2, V2_HEADER_LEN)
        };
        let payload = &frame[header_len..header_len + usize::from(frame[1])];
        match MavMessage::parse(version, id, payload) {
            Ok(message) => Some(DecodedFrame {
                header: MavHeader {
                    system_id: u32::from(sys),
                    component_id: comp,
                    sequence: seq,
                },
                message,
                version,
                signed,
                raw: frame.to_vec(),
            }),
            Err(_) => {
                counts.decode_errors += 1;
                None
            }
        }
    }
}

/// Decode one complete unit (a datagram, a file) without signing: the pure entry point of the
/// fuzz target and the property test (the links use [`FrameDecoder`] the same way).
pub fn parse_frames(bytes: &[u8]) -> (Vec<DecodedFrame>, DecodeCounts) {
    let mut counts = DecodeCounts::default();
    let mut out = Vec::new();
    FrameDecoder::new().decode(bytes, true, None, &mut counts, &mut out);
    (out, counts)
}

/// The fuzz/property check of one input (panics on a violation, as a fuzz target should):
/// decode it as a datagram; every delivered frame must be accepted by rust-mavlink's own
/// reader (an independent implementation) with a valid CRC and decode to the same message and
/// sender, and its raw bytes must be a contiguous slice of the input. Returns the counts.
pub fn check_input(bytes: &[u8]) -> DecodeCounts {
    let (frames, counts) = parse_frames(bytes);
    assert_eq!(counts.frames as usize, frames.len());
    let mut from = 0;
    for f in &frames {
        let at = bytes[from..]
            .windows(f.raw.len())
            .position(|w| w == f.raw.as_slice())
            .expect("a delivered frame is a slice of the input, in order");
        from += at + f.raw.len();
        let mut r = mavlink::MavlinkReader::new(f.raw.as_slice());
        let raw = r
            .read_any_raw_message::<MavMessage>()
            .expect("rust-mavlink accepts every delivered frame");
        let m = MavMessage::parse(f.version, raw.message_id(), raw.payload())
            .expect("rust-mavlink decodes every delivered frame");
        // Bit-exact (NaN payloads compare unequal as floats).
        let (mut a, mut b) = ([0u8; 255], [0u8; 255]);
        let (na, nb) = (m.ser(f.version, &mut a), f.message.ser(f.version, &mut b));
        assert_eq!(
            (m.message_id(), &a[..na]),
            (f.message.message_id(), &b[..nb])
        );
        assert_eq!(
            (raw.system_id(), raw.component_id(), raw.sequence()),
            (f.header.system_id, f.header.component_id, f.header.sequence)
        );
    }
    counts
}

/// Why a message cannot be framed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// A system id above 255 (rust-mavlink's sysid32 is not standard).
    #[error("{message}: system id {system_id} above 255")]
    SystemId {
        /// Message name.
        message: &'static str,
        /// The id.
        system_id: u32,
    },
    /// A message id above 255 on MAVLink 1.
    #[error("{message} (id {id}) cannot be sent as MAVLink 1")]
    NotV1 {
        /// Message name.
        message: &'static str,
        /// Its id.
        id: u32,
    },
}

/// Frame `msg` with `header` (its sequence number as given) as `version`, signed with
/// `signer` when given and the version is 2 (MAVLink 1 frames cannot be signed: they go out
/// unsigned).
///
/// # Errors
/// [`EncodeError`].
pub fn encode_frame(
    version: MavlinkVersion,
    header: &MavHeader,
    msg: &MavMessage,
    signer: Option<&mut Signer>,
) -> Result<Vec<u8>, EncodeError> {
    let id = msg.message_id();
    let sys = u8::try_from(header.system_id).map_err(|_| EncodeError::SystemId {
        message: msg.message_name(),
        system_id: header.system_id,
    })?;
    let mut payload = [0u8; 255];
    let mut out = Vec::with_capacity(MAX_FRAME_LEN);
    match version {
        MavlinkVersion::V1 => {
            let id8 = u8::try_from(id).map_err(|_| EncodeError::NotV1 {
                message: msg.message_name(),
                id,
            })?;
            let n = msg.ser(MavlinkVersion::V1, &mut payload);
            out.extend_from_slice(&[
                STX_V1,
                n as u8,
                header.sequence,
                sys,
                header.component_id,
                id8,
            ]);
            out.extend_from_slice(&payload[..n]);
        }
        MavlinkVersion::V2 => {
            let n = msg.ser(MavlinkVersion::V2, &mut payload);
            let flags = if signer.is_some() { IFLAG_SIGNED } else { 0 };
            let idb = id.to_le_bytes();
            out.extend_from_slice(&[
                STX_V2,
                n as u8,
                flags,
                0,
                header.sequence,
                sys,
                header.component_id,
                idb[0],
                idb[1],
                idb[2],
            ]);
            out.extend_from_slice(&payload[..n]);
        }
    }
    let crc = calculate_crc(&out[1..], MavMessage::extra_crc(id));
    out.extend_from_slice(&crc.to_le_bytes());
    if version == MavlinkVersion::V2
        && let Some(s) = signer
    {
        let t = s.trailer(&out);
        out.extend_from_slice(&t);
    }
    Ok(out)
}

/// A received frame made ready for a signing link: a v2 frame gets this link's signature
/// (the incompat flag set, the CRC recomputed over the new header, any old signature
/// replaced); a v1 frame (which cannot be signed) and anything that is not a well-formed v2
/// frame are returned as they are.
pub fn resign_frame(frame: &[u8], signer: &mut Signer) -> Vec<u8> {
    if frame.len() < V2_HEADER_LEN + CRC_LEN || frame[0] != STX_V2 {
        return frame.to_vec();
    }
    let body = V2_HEADER_LEN + usize::from(frame[1]);
    if frame.len() < body + CRC_LEN {
        return frame.to_vec();
    }
    let id = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
    let mut out = Vec::with_capacity(body + CRC_LEN + SIGNATURE_TRAILER_LEN);
    out.extend_from_slice(&frame[..body]);
    out[2] |= IFLAG_SIGNED;
    let crc = calculate_crc(&out[1..], MavMessage::extra_crc(id));
    out.extend_from_slice(&crc.to_le_bytes());
    let t = signer.trailer(&out);
    out.extend_from_slice(&t);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dialect::{
        ATTITUDE_DATA, HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType,
    };
    use crate::signing::{SigningKey, SigningSetup};

    fn attitude(t: u32) -> MavMessage {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: t,
            roll: 0.1,
            pitch: -0.2,
            yaw: 1.5,
            rollspeed: 0.0,
            pitchspeed: 0.01,
            yawspeed: 0.0,
        })
    }

    fn h(seq: u8) -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        }
    }

    #[test]
    fn encoder_matches_rust_mavlink() {
        for v in [MavlinkVersion::V1, MavlinkVersion::V2] {
            let m = attitude(1234);
            let ours = encode_frame(v, &h(7), &m, None).unwrap();
            let mut theirs = Vec::new();
            mavlink::write_versioned_msg(&mut theirs, v, h(7), &m).unwrap();
            assert_eq!(ours, theirs, "{v:?}");
        }
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        let ours = encode_frame(MavlinkVersion::V2, &h(0), &hb, None).unwrap();
        let mut theirs = Vec::new();
        mavlink::write_v2_msg(&mut theirs, h(0), &hb).unwrap();
        assert_eq!(ours, theirs);
    }

    #[test]
    fn stream_split_anywhere_and_garbage_between() {
        let mut bytes = Vec::new();
        for k in 0..5u8 {
            bytes.extend_from_slice(b"\x00junk\xfd\x09");
            bytes.extend(
                encode_frame(MavlinkVersion::V2, &h(k), &attitude(k.into()), None).unwrap(),
            );
        }
        for cut in 1..bytes.len() {
            let mut d = FrameDecoder::new();
            let (mut c, mut out) = (DecodeCounts::default(), Vec::new());
            d.decode(&bytes[..cut], false, None, &mut c, &mut out);
            d.decode(&bytes[cut..], false, None, &mut c, &mut out);
            assert_eq!(out.len(), 5, "cut {cut}");
            assert_eq!(c.bad_frame + c.bad_crc, 5, "cut {cut}: {c:?}");
        }
    }

    #[test]
    fn datagram_truncation_and_unknown_ids() {
        let f = encode_frame(MavlinkVersion::V2, &h(0), &attitude(1), None).unwrap();
        let (out, c) = parse_frames(&f[..f.len() - 1]);
        assert!(out.is_empty());
        assert_eq!((c.bad_frame, c.bad_crc), (1, 0));
        // An unknown message id (0xFFFF00) between two good frames.
        let mut u = f.clone();
        u[7] = 0x00;
        u[8] = 0xFF;
        u[9] = 0xFF;
        let mut all = f.clone();
        all.extend(&u);
        all.extend(&f);
        let (out, c) = parse_frames(&all);
        assert_eq!(out.len(), 2);
        assert_eq!(c.unknown_message, 1);
        assert_eq!(c.rejected(), 1);
    }

    #[test]
    fn signed_frames_through_the_decoder() {
        let key = SigningKey::from_bytes([9; 32]);
        let mut tx = Signer::new(SigningSetup::strict(key.clone(), 1));
        let mut rx = Signer::new(SigningSetup::strict(key, 2));
        let f = encode_frame(MavlinkVersion::V2, &h(0), &attitude(1), Some(&mut tx)).unwrap();
        let plain = encode_frame(MavlinkVersion::V2, &h(1), &attitude(2), None).unwrap();
        let mut d = FrameDecoder::new();
        let (mut c, mut out) = (DecodeCounts::default(), Vec::new());
        for unit in [&f, &f, &plain] {
            d.decode(unit, true, Some(&mut rx), &mut c, &mut out);
        }
        assert_eq!(out.len(), 1);
        assert!(out[0].signed);
        assert_eq!((c.replayed, c.unsigned_rejected), (1, 1));
        // Unverified (no signer): delivered, marked signed.
        let (out, _) = parse_frames(&f);
        assert!(out[0].signed && out[0].raw == f);
    }
}
