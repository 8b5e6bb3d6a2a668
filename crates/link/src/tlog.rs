//! `.tlog` telemetry logs, as MAVProxy, QGroundControl and pymavlink write them.
//!
//! A `.tlog` has no file header: it is a sequence of records, each an 8-byte **big-endian**
//! timestamp in microseconds since the Unix epoch followed by one raw MAVLink frame, v1
//! (`0xFE`, 8 + len bytes) or v2 (`0xFD`, 12 + len bytes, plus 13 when incompat flag 0x01 says
//! the frame is signed). MAVProxy keeps a link number in the low 2 bits of the timestamp
//! (3 for frames it sent itself); [`TlogRecord::link`] exposes them.
//!
//! [`TlogWriter`] writes records to any [`Write`]. [`TlogReader`] reads any [`Read`] and yields
//! [`TlogItem`]s: a decoded [`TlogRecord`], or a [`BadRecord`] naming what was wrong and how
//! many bytes were skipped. It never panics and never gives up on bad input; only an I/O error
//! ends it (a [`TlogError::Io`] naming the file and byte offset).
//!
//! # Framing and resynchronisation
//! - In sync (at the start of the file or right after a good record), a record is accepted
//!   when its marker, length and CRC (with the dialect's CRC_EXTRA) check, whatever its
//!   timestamp, as pymavlink does.
//! - A frame whose message id the dialect does not know cannot have its CRC checked; in sync it
//!   is skipped by its declared length (a [`BadKind::UnknownMessage`], one record) if the next
//!   record boundary looks right (a marker 8 bytes after it, or the end of the file).
//! - A frame whose CRC checks but whose payload does not decode (an enum value the dialect
//!   lacks, an over-long payload) is one [`BadKind::Decode`] record; the reader stays in sync.
//! - Anything else (no marker, a CRC mismatch, unsupported incompat flags, a frame cut by the
//!   end of the file) starts a resynchronisation: the reader scans forward one byte at a time
//!   for the next position holding a timestamp and a complete, CRC-valid frame of a known
//!   message, whose timestamp is within 3 days of the last good record's (pymavlink's rule) or,
//!   failing that, of a second verified record right after it (so one corrupt timestamp that
//!   was accepted in sync cannot make the rest of the log unreachable), and reports the bytes
//!   in between as one [`BadRecord`] classified by the first failure. A
//!   frame cut short in mid-file is indistinguishable from a corrupted one and is reported as
//!   [`BadKind::Crc`]; only a cut at the end of the file is [`BadKind::Truncated`].
//! - Signatures are carried ([`Frame::signature`]) but not verified: a log has no key. The
//!   rust-mavlink-only `sysid32` flag (0x02) is not accepted (standard tools never write it).

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message, SigningData, calculate_crc};
use std::fs::File;
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;

/// Bytes of the record timestamp.
pub const TIMESTAMP_LEN: usize = 8;
/// MAVLink 1 start marker.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 start marker.
pub const STX_V2: u8 = 0xFD;
/// v1 header bytes, marker included.
const V1_HEADER_LEN: usize = 6;
/// v2 header bytes, marker included.
const V2_HEADER_LEN: usize = 10;
/// Checksum bytes.
const CRC_LEN: usize = 2;
/// v2 signature bytes.
const SIGNATURE_LEN: usize = 13;
/// Incompat flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;
/// The largest record: timestamp + signed v2 frame with a 255-byte payload.
pub const MAX_RECORD_LEN: usize = TIMESTAMP_LEN + V2_HEADER_LEN + 255 + CRC_LEN + SIGNATURE_LEN;
/// While resynchronising, a candidate's timestamp must be within this of the last good one, µs.
pub const RESYNC_WINDOW_US: u64 = 3 * 24 * 3600 * 1_000_000;
/// Read granularity, bytes.
const CHUNK: usize = 64 * 1024;

/// Errors of tlog reading and writing.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    /// Reading or writing failed.
    #[error("{path}: I/O error at byte offset {offset}: {cause}")]
    Io {
        /// The file (or the label given to the stream).
        path: String,
        /// Byte offset in the log where it happened.
        offset: u64,
        /// The error.
        cause: io::Error,
    },
    /// A message cannot be framed as asked.
    #[error("{path}: cannot write {message} (id {message_id}) at byte offset {offset}: {reason}")]
    Encode {
        /// The file (or label).
        path: String,
        /// Byte offset the record would have started at.
        offset: u64,
        /// Message name.
        message: &'static str,
        /// Message id.
        message_id: u32,
        /// Why.
        reason: String,
    },
    /// [`TlogWriter::write_raw`] was given something that is not one complete frame.
    #[error("{path}: not one complete MAVLink frame at byte offset {offset}: {reason}")]
    BadFrame {
        /// The file (or label).
        path: String,
        /// Byte offset the record would have started at.
        offset: u64,
        /// Why.
        reason: String,
    },
}

/// The current time as µs since the Unix epoch (0 if the clock is before 1970).
pub fn unix_time_us_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// A MAVLink 2 signature trailer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signature {
    /// Link id.
    pub link_id: u8,
    /// Signing timestamp, units of 10 µs since 2015-01-01 00:00 UTC (48 bits).
    pub timestamp: u64,
    /// The 48-bit signature.
    pub value: [u8; 6],
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Sender and sequence.
    pub header: MavHeader,
    /// Protocol version of the frame.
    pub version: MavlinkVersion,
    /// Message id.
    pub message_id: u32,
    /// The signature trailer of a signed v2 frame (not verified).
    pub signature: Option<Signature>,
    /// The message.
    pub message: MavMessage,
}

/// One good record.
#[derive(Debug, Clone, PartialEq)]
pub struct TlogRecord {
    /// Byte offset of the record (its timestamp) in the log.
    pub offset: u64,
    /// The record timestamp, µs since the Unix epoch, as stored (link bits included).
    pub timestamp_us: u64,
    /// The decoded frame.
    pub frame: Frame,
    /// The raw frame bytes (marker to CRC, signature included), e.g. to resend or verify.
    pub raw: Vec<u8>,
}

impl TlogRecord {
    /// MAVProxy's link number: the low 2 bits of the timestamp (3 = sent by MAVProxy itself).
    pub fn link(&self) -> u8 {
        (self.timestamp_us & 0x3) as u8
    }

    /// The timestamp in seconds since the Unix epoch.
    pub fn timestamp_s(&self) -> f64 {
        self.timestamp_us as f64 * 1e-6
    }
}

/// What was wrong with a skipped region.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BadKind {
    /// No MAVLink marker where a frame should start.
    Garbage,
    /// The frame's CRC does not match (corruption, or a frame cut short in mid-file).
    Crc {
        /// The message id as read.
        message_id: u32,
    },
    /// MAVLink 2 incompat flags other than "signed".
    UnsupportedFlags {
        /// The flags.
        flags: u8,
    },
    /// The file ends inside the record.
    Truncated {
        /// Bytes the record needs.
        needed: usize,
        /// Bytes left.
        available: usize,
    },
    /// A message id the dialect does not know (the frame was skipped by its length).
    UnknownMessage {
        /// The id.
        message_id: u32,
    },
    /// CRC-valid, but the payload does not decode.
    Decode {
        /// The id.
        message_id: u32,
        /// The parser's message.
        error: String,
    },
}

impl BadKind {
    /// A short name for logs and counters.
    pub fn name(&self) -> &'static str {
        match self {
            BadKind::Garbage => "garbage",
            BadKind::Crc { .. } => "crc",
            BadKind::UnsupportedFlags { .. } => "unsupported-flags",
            BadKind::Truncated { .. } => "truncated",
            BadKind::UnknownMessage { .. } => "unknown-message",
            BadKind::Decode { .. } => "decode",
        }
    }
}

/// A skipped region of the log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadRecord {
    /// Byte offset where it starts.
    pub offset: u64,
    /// Bytes skipped.
    pub len: u64,
    /// The timestamp read at `offset`, when a marker followed it.
    pub timestamp_us: Option<u64>,
    /// The first failure found at `offset`.
    pub kind: BadKind,
}

/// One item of a [`TlogReader`].
#[derive(Debug, Clone, PartialEq)]
pub enum TlogItem {
    /// A good record (boxed: a decoded message is a few hundred bytes).
    Record(Box<TlogRecord>),
    /// A skipped region.
    Bad(BadRecord),
}

/// Counts kept by a [`TlogReader`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TlogStats {
    /// Good records.
    pub records: u64,
    /// Regions without a marker.
    pub garbage: u64,
    /// CRC mismatches.
    pub crc_errors: u64,
    /// Unsupported incompat flags.
    pub unsupported_flags: u64,
    /// Records cut by the end of the file.
    pub truncated: u64,
    /// Frames of unknown message ids.
    pub unknown_messages: u64,
    /// CRC-valid frames that did not decode.
    pub decode_errors: u64,
    /// Bytes in bad regions.
    pub skipped_bytes: u64,
}

impl TlogStats {
    /// Bad regions of every kind.
    pub fn bad(&self) -> u64 {
        self.garbage
            + self.crc_errors
            + self.unsupported_flags
            + self.truncated
            + self.unknown_messages
            + self.decode_errors
    }
}

// ---------------------------------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------------------------------

/// Writes `.tlog` records to any [`Write`].
#[derive(Debug)]
pub struct TlogWriter<W: Write> {
    inner: W,
    path: String,
    version: MavlinkVersion,
    offset: u64,
    records: u64,
}

impl TlogWriter<BufWriter<File>> {
    /// Create (truncate) a log file.
    ///
    /// # Errors
    /// [`TlogError::Io`] if the file cannot be created.
    pub fn create(path: &Path) -> Result<Self, TlogError> {
        let name = path.display().to_string();
        let file = File::create(path).map_err(|source| TlogError::Io {
            path: name.clone(),
            offset: 0,
            cause: source,
        })?;
        Ok(Self::new(BufWriter::new(file), name))
    }
}

impl<W: Write> TlogWriter<W> {
    /// A writer of MAVLink 2 frames; `path` names the destination in errors.
    pub fn new(inner: W, path: impl Into<String>) -> Self {
        Self {
            inner,
            path: path.into(),
            version: MavlinkVersion::V2,
            offset: 0,
            records: 0,
        }
    }

    /// Frame messages as `version` from now on.
    pub fn with_version(mut self, version: MavlinkVersion) -> Self {
        self.version = version;
        self
    }

    /// Frame messages as `version` from now on (a log may mix v1 and v2 frames).
    pub fn set_version(&mut self, version: MavlinkVersion) {
        self.version = version;
    }

    /// Records written.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Bytes written.
    pub fn bytes_written(&self) -> u64 {
        self.offset
    }

    fn encode_error(&self, msg: &MavMessage, reason: impl Into<String>) -> TlogError {
        TlogError::Encode {
            path: self.path.clone(),
            offset: self.offset,
            message: msg.message_name(),
            message_id: msg.message_id(),
            reason: reason.into(),
        }
    }

    fn frame(
        &self,
        header: MavHeader,
        msg: &MavMessage,
        signing: Option<&SigningData>,
    ) -> Result<Vec<u8>, TlogError> {
        if header.system_id > 255 {
            return Err(self.encode_error(msg, "system id above 255 (sysid32 is not standard)"));
        }
        if self.version == MavlinkVersion::V1 && msg.message_id() > 255 {
            return Err(self.encode_error(msg, "message id above 255 is MAVLink 2 only"));
        }
        let mut buf = Vec::with_capacity(MAX_RECORD_LEN);
        mavlink::write_versioned_msg_signed(&mut buf, self.version, header, msg, signing)
            .map_err(|e| self.encode_error(msg, format!("{e:?}")))?;
        Ok(buf)
    }

    fn put(&mut self, timestamp_us: u64, frame: &[u8]) -> Result<usize, TlogError> {
        let mut record = Vec::with_capacity(TIMESTAMP_LEN + frame.len());
        record.extend_from_slice(&timestamp_us.to_be_bytes());
        record.extend_from_slice(frame);
        self.inner
            .write_all(&record)
            .map_err(|source| TlogError::Io {
                path: self.path.clone(),
                offset: self.offset,
                cause: source,
            })?;
        self.offset += record.len() as u64;
        self.records += 1;
        Ok(record.len())
    }

    /// Write one record: `timestamp_us` (µs since the Unix epoch) and `msg` framed with
    /// `header` (its sequence number is written as given). Returns the record's length.
    ///
    /// # Errors
    /// [`TlogError::Encode`] for a message or system id the version cannot carry;
    /// [`TlogError::Io`].
    pub fn write_message(
        &mut self,
        timestamp_us: u64,
        header: MavHeader,
        msg: &MavMessage,
    ) -> Result<usize, TlogError> {
        let frame = self.frame(header, msg, None)?;
        self.put(timestamp_us, &frame)
    }

    /// Like [`write_message`](Self::write_message), signing the frame (MAVLink 2 only; the
    /// signing state advances as on a link).
    ///
    /// # Errors
    /// As [`write_message`](Self::write_message); signing with MAVLink 1 is an
    /// [`TlogError::Encode`].
    pub fn write_message_signed(
        &mut self,
        timestamp_us: u64,
        header: MavHeader,
        msg: &MavMessage,
        signing: &SigningData,
    ) -> Result<usize, TlogError> {
        if self.version == MavlinkVersion::V1 {
            return Err(self.encode_error(msg, "MAVLink 1 frames cannot be signed"));
        }
        let frame = self.frame(header, msg, Some(signing))?;
        self.put(timestamp_us, &frame)
    }

    /// Write one record holding a raw frame as received (checked to be exactly one frame by its
    /// marker and length; the CRC is not checked, so a log can keep what the wire carried).
    ///
    /// # Errors
    /// [`TlogError::BadFrame`] if the bytes are not one frame; [`TlogError::Io`].
    pub fn write_raw(&mut self, timestamp_us: u64, frame: &[u8]) -> Result<usize, TlogError> {
        let bad = |reason: String| TlogError::BadFrame {
            path: self.path.clone(),
            offset: self.offset,
            reason,
        };
        let expected = match frame {
            [STX_V1, len, ..] => V1_HEADER_LEN + usize::from(*len) + CRC_LEN,
            [STX_V2, len, flags, ..] => {
                if flags & !IFLAG_SIGNED != 0 {
                    return Err(bad(format!("unsupported incompat flags {flags:#04x}")));
                }
                let sig = if flags & IFLAG_SIGNED != 0 {
                    SIGNATURE_LEN
                } else {
                    0
                };
                V2_HEADER_LEN + usize::from(*len) + CRC_LEN + sig
            }
            [] => return Err(bad("empty".into())),
            [b, ..] if *b != STX_V1 && *b != STX_V2 => {
                return Err(bad(format!("starts with {b:#04x}, not a MAVLink marker")));
            }
            _ => return Err(bad("too short for a header".into())),
        };
        if frame.len() != expected {
            return Err(bad(format!(
                "{} bytes, the header says {expected}",
                frame.len()
            )));
        }
        self.put(timestamp_us, frame)
    }

    /// Flush the destination.
    ///
    /// # Errors
    /// [`TlogError::Io`].
    pub fn flush(&mut self) -> Result<(), TlogError> {
        self.inner.flush().map_err(|source| TlogError::Io {
            path: self.path.clone(),
            offset: self.offset,
            cause: source,
        })
    }

    /// The destination (not flushed: call [`flush`](Self::flush) first).
    pub fn into_inner(self) -> W {
        self.inner
    }
}

// ---------------------------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------------------------

/// How strictly [`TlogReader::try_at`] checks a candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// Right after a good record: marker, length and CRC.
    Sync,
    /// Searching: also a known message id, and a timestamp within [`RESYNC_WINDOW_US`] of
    /// `anchor` or (with `confirm`) of a verified record right after the candidate.
    Resync { anchor: Option<u64>, confirm: bool },
}

/// The outcome of trying to read a record at one position.
enum Attempt {
    /// Well framed: consumes `len` bytes and yields `item` (a record, or a one-record
    /// unknown-message/decode error).
    Framed { len: usize, item: TlogItem },
    /// Not a record here.
    Bad(BadKind),
}

/// Reads `.tlog` records from any [`Read`] (it buffers itself; no `BufReader` needed).
pub struct TlogReader<R: Read> {
    inner: R,
    path: String,
    buf: Vec<u8>,
    /// Absolute offset of `buf[0]`.
    base: u64,
    /// Cursor into `buf`.
    pos: usize,
    eof: bool,
    /// An I/O error met while reading ahead, reported once the bytes before it are used up.
    io_error: Option<TlogError>,
    failed: bool,
    last_timestamp_us: Option<u64>,
    pending: Option<TlogItem>,
    stats: TlogStats,
}

impl TlogReader<File> {
    /// Open a log file.
    ///
    /// # Errors
    /// [`TlogError::Io`] if it cannot be opened.
    pub fn open(path: &Path) -> Result<Self, TlogError> {
        let name = path.display().to_string();
        let file = File::open(path).map_err(|source| TlogError::Io {
            path: name.clone(),
            offset: 0,
            cause: source,
        })?;
        Ok(Self::new(file, name))
    }
}

impl<R: Read> TlogReader<R> {
    /// A reader; `path` names the source in errors.
    pub fn new(inner: R, path: impl Into<String>) -> Self {
        Self {
            inner,
            path: path.into(),
            buf: Vec::with_capacity(2 * CHUNK),
            base: 0,
            pos: 0,
            eof: false,
            io_error: None,
            failed: false,
            last_timestamp_us: None,
            pending: None,
            stats: TlogStats::default(),
        }
    }

    /// Counts so far.
    pub fn stats(&self) -> TlogStats {
        self.stats
    }

    /// Only the good records, counting (and skipping) the bad ones; stops at an I/O error.
    pub fn records(self) -> impl Iterator<Item = Result<TlogRecord, TlogError>> {
        self.filter_map(|item| match item {
            Ok(TlogItem::Record(r)) => Some(Ok(*r)),
            Ok(TlogItem::Bad(_)) => None,
            Err(e) => Some(Err(e)),
        })
    }

    /// Drop consumed bytes before index `keep`; returns how far indices moved.
    fn compact(&mut self, keep: usize) -> usize {
        if keep > CHUNK && keep <= self.buf.len() {
            self.buf.drain(..keep);
            self.base += keep as u64;
            self.pos = self.pos.saturating_sub(keep);
            keep
        } else {
            0
        }
    }

    /// Read until `buf` holds index `end` (exclusive) or the source is exhausted. An I/O error
    /// ends reading like the end of the file and is kept in `io_error`, so that everything
    /// complete before it is still yielded.
    fn fill_to(&mut self, end: usize) {
        while self.buf.len() < end && !self.eof {
            let old = self.buf.len();
            self.buf.resize(old + CHUNK.max(end - old), 0);
            match self.inner.read(&mut self.buf[old..]) {
                Ok(0) => {
                    self.buf.truncate(old);
                    self.eof = true;
                }
                Ok(n) => self.buf.truncate(old + n.min(self.buf.len() - old)),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => self.buf.truncate(old),
                Err(source) => {
                    self.buf.truncate(old);
                    self.eof = true;
                    self.io_error = Some(TlogError::Io {
                        path: self.path.clone(),
                        offset: self.base + old as u64,
                        cause: source,
                    });
                }
            }
        }
    }

    fn timestamp_at(&self, i: usize) -> u64 {
        let mut b = [0u8; TIMESTAMP_LEN];
        b.copy_from_slice(&self.buf[i..i + TIMESTAMP_LEN]);
        u64::from_be_bytes(b)
    }

    /// Try to read a record at index `i`.
    fn try_at(&mut self, i: usize, mode: Mode) -> Attempt {
        self.fill_to(i + TIMESTAMP_LEN + 3);
        let avail = self.buf.len() - i;
        if avail < TIMESTAMP_LEN + 1 {
            return Attempt::Bad(BadKind::Truncated {
                needed: TIMESTAMP_LEN + 1,
                available: avail,
            });
        }
        let timestamp_us = self.timestamp_at(i);
        let f = i + TIMESTAMP_LEN;
        let (version, header_len) = match self.buf[f] {
            STX_V1 => (MavlinkVersion::V1, V1_HEADER_LEN),
            STX_V2 => (MavlinkVersion::V2, V2_HEADER_LEN),
            _ => return Attempt::Bad(BadKind::Garbage),
        };
        let prefix = if version == MavlinkVersion::V1 { 2 } else { 3 };
        if avail < TIMESTAMP_LEN + prefix {
            return Attempt::Bad(BadKind::Truncated {
                needed: TIMESTAMP_LEN + prefix,
                available: avail,
            });
        }
        let payload_len = usize::from(self.buf[f + 1]);
        let mut signature_len = 0;
        if version == MavlinkVersion::V2 {
            let flags = self.buf[f + 2];
            if flags & !IFLAG_SIGNED != 0 {
                return Attempt::Bad(BadKind::UnsupportedFlags { flags });
            }
            if flags & IFLAG_SIGNED != 0 {
                signature_len = SIGNATURE_LEN;
            }
        }
        let frame_len = header_len + payload_len + CRC_LEN + signature_len;
        let total = TIMESTAMP_LEN + frame_len;
        self.fill_to(i + total + TIMESTAMP_LEN + 1);
        let avail = self.buf.len() - i;
        if avail < total {
            return Attempt::Bad(BadKind::Truncated {
                needed: total,
                available: avail,
            });
        }
        let message_id = match version {
            MavlinkVersion::V1 => u32::from(self.buf[f + 5]),
            MavlinkVersion::V2 => {
                u32::from_le_bytes([self.buf[f + 7], self.buf[f + 8], self.buf[f + 9], 0])
            }
        };
        if MavMessage::default_message_from_id(message_id).is_none() {
            // No CRC_EXTRA: the frame cannot be verified. In sync, trust its length if the
            // next record boundary looks right.
            let next = i + total;
            let boundary_ok = next == self.buf.len()
                || (self.buf.len() > next + TIMESTAMP_LEN
                    && matches!(self.buf[next + TIMESTAMP_LEN], STX_V1 | STX_V2));
            let kind = BadKind::UnknownMessage { message_id };
            if mode != Mode::Sync || !boundary_ok {
                return Attempt::Bad(kind);
            }
            return Attempt::Framed {
                len: total,
                item: TlogItem::Bad(BadRecord {
                    offset: self.base + i as u64,
                    len: total as u64,
                    timestamp_us: Some(timestamp_us),
                    kind,
                }),
            };
        }
        let crc_at = f + header_len + payload_len;
        let wire_crc = u16::from_le_bytes([self.buf[crc_at], self.buf[crc_at + 1]]);
        let crc = calculate_crc(&self.buf[f + 1..crc_at], MavMessage::extra_crc(message_id));
        if crc != wire_crc {
            return Attempt::Bad(BadKind::Crc { message_id });
        }
        if let Mode::Resync {
            anchor: Some(anchor),
            confirm,
        } = mode
            && timestamp_us.abs_diff(anchor) > RESYNC_WINDOW_US
        {
            // Implausibly far from the last good record, unless the record after this one is
            // verified too and agrees with it (the last good timestamp may itself have been
            // corrupt: in sync, timestamps are not checked).
            let next = Mode::Resync {
                anchor: Some(timestamp_us),
                confirm: false,
            };
            if !(confirm && matches!(self.try_at(i + total, next), Attempt::Framed { .. })) {
                return Attempt::Bad(BadKind::Garbage);
            }
        }
        let frame = &self.buf[f..f + frame_len];
        let (sequence, system_id, component_id) = match version {
            MavlinkVersion::V1 => (frame[2], frame[3], frame[4]),
            MavlinkVersion::V2 => (frame[4], frame[5], frame[6]),
        };
        let header = MavHeader {
            sequence,
            system_id: u32::from(system_id),
            component_id,
        };
        let crc_end = header_len + payload_len + CRC_LEN;
        let signature = (signature_len > 0).then(|| {
            let s = &frame[crc_end..];
            let mut ts = [0u8; 8];
            ts[..6].copy_from_slice(&s[1..7]);
            let mut value = [0u8; 6];
            value.copy_from_slice(&s[7..13]);
            Signature {
                link_id: s[0],
                timestamp: u64::from_le_bytes(ts),
                value,
            }
        });
        let payload = &frame[header_len..header_len + payload_len];
        let offset = self.base + i as u64;
        let item = match MavMessage::parse(version, message_id, payload) {
            Ok(message) => TlogItem::Record(Box::new(TlogRecord {
                offset,
                timestamp_us,
                frame: Frame {
                    header,
                    version,
                    message_id,
                    signature,
                    message,
                },
                raw: frame.to_vec(),
            })),
            Err(e) => TlogItem::Bad(BadRecord {
                offset,
                len: total as u64,
                timestamp_us: Some(timestamp_us),
                kind: BadKind::Decode {
                    message_id,
                    error: e.to_string(),
                },
            }),
        };
        Attempt::Framed { len: total, item }
    }

    fn account(&mut self, item: &TlogItem) {
        let s = &mut self.stats;
        match item {
            TlogItem::Record(r) => {
                s.records += 1;
                self.last_timestamp_us = Some(r.timestamp_us);
            }
            TlogItem::Bad(b) => {
                s.skipped_bytes += b.len;
                match b.kind {
                    BadKind::Garbage => s.garbage += 1,
                    BadKind::Crc { .. } => s.crc_errors += 1,
                    BadKind::UnsupportedFlags { .. } => s.unsupported_flags += 1,
                    BadKind::Truncated { .. } => s.truncated += 1,
                    BadKind::UnknownMessage { .. } => s.unknown_messages += 1,
                    BadKind::Decode { .. } => s.decode_errors += 1,
                }
            }
        }
    }

    fn next_item(&mut self) -> Result<Option<TlogItem>, TlogError> {
        if let Some(item) = self.pending.take() {
            return Ok(Some(item));
        }
        self.compact(self.pos);
        self.fill_to(self.pos + 1);
        if self.pos >= self.buf.len() {
            return match self.io_error.take() {
                Some(e) => Err(e),
                None => Ok(None),
            };
        }
        let start = self.pos;
        let kind = match self.try_at(start, Mode::Sync) {
            Attempt::Framed { len, item } => {
                self.pos = start + len;
                return Ok(Some(item));
            }
            Attempt::Bad(BadKind::Truncated { .. }) if self.io_error.is_some() => {
                // Cut by an I/O error, not by the end of the file.
                return Err(self.io_error.take().expect("checked above"));
            }
            Attempt::Bad(kind) => kind,
        };
        // Resynchronise: scan for the next position holding a verified record.
        let start_abs = self.base + start as u64;
        let timestamp_us = (kind != BadKind::Garbage && self.buf.len() >= start + TIMESTAMP_LEN)
            .then(|| self.timestamp_at(start));
        let mut scan = start + 1;
        let end_abs = loop {
            let shift = self.compact(scan);
            scan -= shift;
            self.fill_to(scan + TIMESTAMP_LEN + 1);
            let from = scan + TIMESTAMP_LEN;
            let found = self
                .buf
                .get(from..)
                .and_then(|tail| tail.iter().position(|&b| b == STX_V1 || b == STX_V2));
            match found {
                Some(k) => {
                    let q = scan + k;
                    let mode = Mode::Resync {
                        anchor: self.last_timestamp_us,
                        confirm: true,
                    };
                    match self.try_at(q, mode) {
                        Attempt::Framed { len, item } => {
                            self.pending = Some(item);
                            self.pos = q + len;
                            break self.base + q as u64;
                        }
                        Attempt::Bad(_) => scan = q + 1,
                    }
                }
                None if self.eof => {
                    self.pos = self.buf.len();
                    break self.base + self.buf.len() as u64;
                }
                None => {
                    // Nothing in what is buffered: keep the last TIMESTAMP_LEN bytes (a
                    // candidate's timestamp) and read more.
                    scan = scan.max(self.buf.len().saturating_sub(TIMESTAMP_LEN));
                    let want = self.buf.len() + 1;
                    self.fill_to(want);
                }
            }
        };
        Ok(Some(TlogItem::Bad(BadRecord {
            offset: start_abs,
            len: end_abs - start_abs,
            timestamp_us,
            kind,
        })))
    }
}

impl<R: Read> Iterator for TlogReader<R> {
    type Item = Result<TlogItem, TlogError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        match self.next_item() {
            Ok(Some(item)) => {
                self.account(&item);
                Some(Ok(item))
            }
            Ok(None) => None,
            Err(e) => {
                self.failed = true;
                Some(Err(e))
            }
        }
    }
}

impl<R: Read> std::fmt::Debug for TlogReader<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TlogReader")
            .field("path", &self.path)
            .field("offset", &(self.base + self.pos as u64))
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::{EncoderConfig, GeoOrigin, TelemetryEncoder};
    use mavlink::SigningConfig;
    use mavlink::dialects::ardupilotmega::{
        ATTITUDE_DATA, MavSeverity, STATUSTEXT_DATA, WIND_DATA,
    };
    use rand::{Rng, RngCore, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const T0_US: u64 = 1_767_225_600_000_000; // 2026-01-01T00:00:00Z

    fn hdr(seq: u8) -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        }
    }

    fn attitude(k: usize) -> MavMessage {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 100 * k as u32,
            roll: 0.01 * k as f32,
            pitch: -0.02 * k as f32,
            yaw: 1.5,
            rollspeed: 0.1,
            pitchspeed: 0.2,
            yawspeed: -0.3,
        })
    }

    /// A log of `n` records: encoder telemetry of a real snapshot, mixed v1/v2, and one
    /// signed frame. Returns the bytes and the records' (offset, len).
    fn sample_log(n: usize) -> (Vec<u8>, Vec<(MavMessage, u64, usize)>) {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let wind = sc.wind_field(None);
        let sim = sc.simulator(&wind);
        let snap = sim.snapshot(&wind);
        let mut enc = TelemetryEncoder::new(EncoderConfig::new(
            GeoOrigin::new(39.85, -104.67, 0.0).unwrap(),
        ));
        let telemetry = enc.encode_all(&snap);
        let signing = SigningData::from_config(SigningConfig::new([7; 32], 2, true, false));
        let mut w = TlogWriter::new(Vec::new(), "memory");
        let mut out = Vec::new();
        for k in 0..n {
            let msg = match k % 4 {
                0 | 1 => telemetry[k % telemetry.len()].clone(),
                2 => attitude(k),
                _ => MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                    severity: MavSeverity::MAV_SEVERITY_CRITICAL,
                    text: "WINDSHEAR ESCAPE".into(),
                    id: 0,
                    chunk_seq: 0,
                }),
            };
            let v1 = k % 5 == 3 && mavlink::Message::message_id(&msg) < 256;
            w.set_version(if v1 {
                MavlinkVersion::V1
            } else {
                MavlinkVersion::V2
            });
            let offset = w.bytes_written();
            let ts = T0_US + 100_000 * k as u64;
            let len = if k == 6 {
                w.write_message_signed(ts, hdr(k as u8), &msg, &signing)
                    .unwrap()
            } else {
                w.write_message(ts, hdr(k as u8), &msg).unwrap()
            };
            out.push((msg, offset, len));
        }
        (w.into_inner(), out)
    }

    fn read_all(bytes: &[u8]) -> (Vec<TlogItem>, TlogStats) {
        let mut r = TlogReader::new(bytes, "memory");
        let items: Vec<TlogItem> = r.by_ref().map(|i| i.unwrap()).collect();
        (items, r.stats())
    }

    fn records(items: &[TlogItem]) -> Vec<&TlogRecord> {
        items
            .iter()
            .filter_map(|i| match i {
                TlogItem::Record(r) => Some(&**r),
                TlogItem::Bad(_) => None,
            })
            .collect()
    }

    /// Every byte is in exactly one record or one bad region, in order.
    fn assert_covers(items: &[TlogItem], len: usize) {
        let mut at = 0u64;
        for item in items {
            let (offset, n) = match item {
                TlogItem::Record(r) => (r.offset, (TIMESTAMP_LEN + r.raw.len()) as u64),
                TlogItem::Bad(b) => (b.offset, b.len),
            };
            assert_eq!(offset, at, "{item:?}");
            assert!(n > 0);
            at += n;
        }
        assert_eq!(at, len as u64);
    }

    #[test]
    fn round_trip_v1_v2_signed() {
        let (bytes, written) = sample_log(40);
        let (items, stats) = read_all(&bytes);
        assert_eq!(stats.bad(), 0, "{stats:?}");
        assert_eq!(stats.skipped_bytes, 0);
        let recs = records(&items);
        assert_eq!(recs.len(), written.len());
        assert_covers(&items, bytes.len());
        for (k, (r, (msg, offset, len))) in recs.iter().zip(&written).enumerate() {
            assert_eq!(&r.frame.message, msg, "record {k}");
            assert_eq!(r.offset, *offset);
            assert_eq!(TIMESTAMP_LEN + r.raw.len(), *len);
            assert_eq!(r.timestamp_us, T0_US + 100_000 * k as u64);
            assert_eq!(r.link(), (r.timestamp_us & 3) as u8);
            assert_eq!(r.frame.header, hdr(k as u8));
            assert_eq!(r.frame.message_id, mavlink::Message::message_id(msg));
            let v1 = k % 5 == 3 && r.frame.message_id < 256;
            assert_eq!(
                r.frame.version,
                if v1 {
                    MavlinkVersion::V1
                } else {
                    MavlinkVersion::V2
                }
            );
            assert_eq!(r.frame.signature.is_some(), k == 6);
        }
        let sig = recs[6].frame.signature.unwrap();
        assert_eq!(sig.link_id, 2);
        assert!(sig.timestamp > 0);
        // The signature verifies with the key it was made with.
        let mut raw = mavlink::MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..recs[6].raw.len()].copy_from_slice(&recs[6].raw);
        let verifier = SigningData::from_config(SigningConfig::new([7; 32], 2, false, false));
        assert!(verifier.verify_signature(&raw));
        // Also through a file on disk.
        let dir = std::env::temp_dir().join(format!("shearguard-tlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rt.tlog");
        let mut w = TlogWriter::create(&path).unwrap();
        for (k, (msg, _, _)) in written.iter().enumerate() {
            w.write_message(T0_US + k as u64, hdr(0), msg).unwrap();
        }
        w.flush().unwrap();
        drop(w);
        let n = TlogReader::open(&path)
            .unwrap()
            .records()
            .inspect(|r| assert!(r.is_ok()))
            .count();
        assert_eq!(n, written.len());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn garbage_is_counted_and_skipped() {
        let (bytes, written) = sample_log(12);
        let n = written.len();
        let junk: Vec<u8> = (0u8..50).map(|b| b.wrapping_mul(37) | 1).collect();
        let mid = written[5].1 as usize;
        let mut log = junk.clone();
        log.extend_from_slice(&bytes[..mid]);
        log.extend_from_slice(&junk);
        // Junk that contains markers too.
        log.extend_from_slice(&[STX_V2, 9, 0, 0, STX_V1, 3, 4, STX_V2]);
        log.extend_from_slice(&bytes[mid..]);
        log.extend_from_slice(&junk);
        let (items, stats) = read_all(&log);
        assert_covers(&items, log.len());
        let recs = records(&items);
        assert_eq!(recs.len(), n);
        for (r, (msg, _, _)) in recs.iter().zip(&written) {
            assert_eq!(&r.frame.message, msg);
        }
        assert_eq!(stats.records, n as u64);
        assert_eq!(stats.bad(), 3, "{stats:?}");
        assert_eq!(
            stats.skipped_bytes,
            (3 * junk.len() + 8) as u64,
            "{stats:?}"
        );
    }

    #[test]
    fn truncated_frames_are_counted() {
        let (bytes, written) = sample_log(10);
        // The last record cut in its payload: reported as truncated, the rest intact.
        let cut = bytes.len() - 5;
        let (items, stats) = read_all(&bytes[..cut]);
        assert_covers(&items, cut);
        assert_eq!(records(&items).len(), written.len() - 1);
        assert_eq!(stats.truncated, 1, "{stats:?}");
        // Only part of a timestamp left.
        let cut = written[9].1 as usize + 3;
        let (items, stats) = read_all(&bytes[..cut]);
        assert_eq!(records(&items).len(), 9);
        assert_eq!(stats.truncated, 1);
        // A record cut in mid-file, followed by complete ones: one bad region, then sync.
        let (a, b) = (written[3].1 as usize, written[4].1 as usize);
        let mut log = bytes[..b - 7].to_vec();
        log.extend_from_slice(&bytes[b..]);
        let (items, stats) = read_all(&log);
        assert_covers(&items, log.len());
        let recs = records(&items);
        assert_eq!(recs.len(), written.len() - 1);
        assert_eq!(stats.bad(), 1, "{stats:?}");
        assert_eq!(stats.skipped_bytes, (b - 7 - a) as u64);
        assert!(recs.iter().all(|r| r.offset != a as u64));
        // Empty input.
        let (items, stats) = read_all(&[]);
        assert!(items.is_empty());
        assert_eq!(stats, TlogStats::default());
    }

    #[test]
    fn every_single_bit_flip_costs_at_most_one_record() {
        let (bytes, written) = sample_log(9);
        let n = written.len();
        for k in [2usize, 6, 8] {
            let (offset, len) = (written[k].1 as usize, written[k].2);
            // Record 6 is signed: its 13-byte trailer is not covered by the CRC, and a log
            // has no key to check it with.
            let end = offset + len - if k == 6 { SIGNATURE_LEN } else { 0 };
            for byte in offset + TIMESTAMP_LEN..end {
                for bit in 0..8 {
                    let mut log = bytes.clone();
                    log[byte] ^= 1 << bit;
                    let (items, stats) = read_all(&log);
                    assert_covers(&items, log.len());
                    let recs = records(&items);
                    assert_eq!(
                        recs.len(),
                        n - 1,
                        "record {k}, byte {}, bit {bit}: {stats:?}",
                        byte - offset
                    );
                    assert!(stats.bad() >= 1);
                    for (j, (msg, _, _)) in written.iter().enumerate().filter(|(j, _)| *j != k) {
                        assert!(
                            recs.iter()
                                .any(|r| &r.frame.message == msg && r.offset == written[j].1)
                        );
                    }
                }
            }
        }
        // A flip in the payload or the CRC is a CRC error exactly.
        let (offset, len) = (written[2].1 as usize, written[2].2);
        let mut log = bytes.clone();
        log[offset + len - 3] ^= 0x10;
        let (_, stats) = read_all(&log);
        assert_eq!((stats.crc_errors, stats.bad()), (1, 1), "{stats:?}");
    }

    #[test]
    fn unknown_and_undecodable_frames_keep_sync() {
        let (bytes, written) = sample_log(6);
        // Record 2 (ATTITUDE, v2) with an unknown message id and a fixed-up CRC-less frame:
        // skipped by its length as one unknown-message record.
        let (offset, _) = (written[2].1 as usize, written[2].2);
        let mut log = bytes.clone();
        let f = offset + TIMESTAMP_LEN;
        assert_eq!(log[f], STX_V2);
        log[f + 7..f + 10].copy_from_slice(&[0x55, 0x55, 0x55]);
        let (items, stats) = read_all(&log);
        assert_covers(&items, log.len());
        assert_eq!(records(&items).len(), 5);
        assert_eq!((stats.unknown_messages, stats.bad()), (1, 1), "{stats:?}");
        // A CRC-valid WIND... replaced by a HEARTBEAT with an undefined MAV_TYPE: decode error.
        let mut w = TlogWriter::new(Vec::new(), "memory");
        w.write_message(T0_US, hdr(0), &written[0].0).unwrap();
        let mut frame = Vec::new();
        let hb = crate::convert::heartbeat(
            &{
                let sc = shearguard_core::scenario::load("calm").unwrap();
                let wind = sc.wind_field(None);
                sc.simulator(&wind).snapshot(&wind)
            },
            &EncoderConfig::new(GeoOrigin::new(0.0, 0.0, 0.0).unwrap()),
        );
        mavlink::write_v2_msg(&mut frame, hdr(1), &MavMessage::HEARTBEAT(hb)).unwrap();
        // mavtype is payload byte 4 (after the u32 custom_mode).
        frame[10 + 4] = 200;
        let crc_at = frame.len() - 2;
        let crc = calculate_crc(&frame[1..crc_at], MavMessage::extra_crc(0));
        frame[crc_at..].copy_from_slice(&crc.to_le_bytes());
        w.write_raw(T0_US + 1, &frame).unwrap();
        let wind = MavMessage::WIND(WIND_DATA {
            direction: 1.0,
            speed: 2.0,
            speed_z: 3.0,
        });
        w.write_message(T0_US + 2, hdr(2), &wind).unwrap();
        let log = w.into_inner();
        let (items, stats) = read_all(&log);
        assert_covers(&items, log.len());
        assert_eq!(records(&items).len(), 2);
        assert_eq!((stats.decode_errors, stats.bad()), (1, 1), "{stats:?}");
        match &items[1] {
            TlogItem::Bad(b) => {
                assert_eq!(b.timestamp_us, Some(T0_US + 1));
                assert!(matches!(b.kind, BadKind::Decode { message_id: 0, .. }));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unsupported_flags_and_far_timestamps() {
        let (bytes, written) = sample_log(4);
        let mut log = bytes.clone();
        let f = written[1].1 as usize + TIMESTAMP_LEN;
        log[f + 2] = 0x02; // sysid32
        let (_, stats) = read_all(&log);
        assert_eq!((stats.unsupported_flags, stats.records), (1, 3));
        // After a bad region, a record 10 days away is not a plausible resync point
        // (pymavlink's rule); one within 3 days is.
        let mut w = TlogWriter::new(Vec::new(), "memory");
        w.write_message(T0_US, hdr(0), &attitude(0)).unwrap();
        let good = w.bytes_written() as usize;
        w.write_raw(T0_US, &[STX_V2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
            .unwrap(); // a frame whose CRC is wrong
        w.write_message(T0_US + 10 * 86_400_000_000, hdr(1), &attitude(1))
            .unwrap();
        w.write_message(T0_US + 86_400_000_000, hdr(2), &attitude(2))
            .unwrap();
        let log = w.into_inner();
        let (items, stats) = read_all(&log);
        assert_covers(&items, log.len());
        let recs = records(&items);
        assert_eq!(recs.len(), 2, "{stats:?}");
        assert_eq!(recs[1].frame.header.sequence, 2);
        assert_eq!(stats.crc_errors, 1);
        assert!(stats.skipped_bytes as usize > log.len() - good - 100);
    }

    /// Reads `chunk` bytes at a time (and sometimes 0 with `Interrupted`).
    struct Trickle<'a> {
        data: &'a [u8],
        chunk: usize,
        interrupt: bool,
    }

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            self.interrupt = !self.interrupt;
            if self.interrupt {
                return Err(io::ErrorKind::Interrupted.into());
            }
            let n = self.chunk.min(buf.len()).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            Ok(n)
        }
    }

    #[test]
    fn chunked_input_reads_the_same() {
        let (bytes, _) = sample_log(30);
        let mut log = vec![0xAA; 300];
        log.extend_from_slice(&bytes);
        log.truncate(log.len() - 4);
        let (whole, stats) = read_all(&log);
        for chunk in [1, 3, 17, 300] {
            let mut r = TlogReader::new(
                Trickle {
                    data: &log,
                    chunk,
                    interrupt: false,
                },
                "trickle",
            );
            let items: Vec<TlogItem> = r.by_ref().map(|i| i.unwrap()).collect();
            assert_eq!(items, whole, "chunk {chunk}");
            assert_eq!(r.stats(), stats);
        }
    }

    #[test]
    fn long_garbage_regions_and_long_logs() {
        // 150 kB of noise (more than the read-ahead chunk) between two halves of a log, and a
        // log of thousands of records: buffer compaction and refills keep every offset right.
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let (bytes, written) = sample_log(200);
        let mid = written[100].1 as usize;
        let mut noise = vec![0u8; 150_000];
        rng.fill_bytes(&mut noise);
        let mut log = bytes[..mid].to_vec();
        log.extend_from_slice(&noise);
        log.extend_from_slice(&bytes[mid..]);
        for chunk in [4096, 1 << 20] {
            let mut r = TlogReader::new(
                Trickle {
                    data: &log,
                    chunk,
                    interrupt: false,
                },
                "noise",
            );
            let items: Vec<TlogItem> = r.by_ref().map(|i| i.unwrap()).collect();
            assert_covers(&items, log.len());
            let recs = records(&items);
            assert_eq!(recs.len(), 200, "chunk {chunk}: {:?}", r.stats());
            assert_eq!(recs[100].offset, (mid + noise.len()) as u64);
            assert_eq!(r.stats().bad(), 1);
            assert_eq!(r.stats().skipped_bytes, noise.len() as u64);
        }
        let mut long = Vec::new();
        for _ in 0..20 {
            long.extend_from_slice(&bytes);
        }
        let (items, stats) = read_all(&long);
        assert_covers(&items, long.len());
        assert_eq!((stats.records, stats.bad()), (4000, 0));
    }

    /// Fails with an I/O error after `ok` bytes.
    struct Failing<'a> {
        data: &'a [u8],
        ok: usize,
    }

    impl Read for Failing<'_> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.ok == 0 {
                return Err(io::Error::other("disk on fire"));
            }
            let n = self.ok.min(buf.len()).min(self.data.len());
            buf[..n].copy_from_slice(&self.data[..n]);
            self.data = &self.data[n..];
            self.ok -= n;
            Ok(n)
        }
    }

    #[test]
    fn io_errors_name_the_file_and_offset() {
        let (bytes, written) = sample_log(5);
        let ok = written[2].1 as usize + 3;
        let mut r = TlogReader::new(Failing { data: &bytes, ok }, "flight.tlog");
        let items: Vec<_> = r.by_ref().collect();
        assert_eq!(items.len(), 3);
        assert!(
            items[..2]
                .iter()
                .all(|i| matches!(i, Ok(TlogItem::Record(_))))
        );
        match &items[2] {
            Err(e @ TlogError::Io { path, offset, .. }) => {
                assert_eq!(path, "flight.tlog");
                assert_eq!(*offset, ok as u64);
                let text = e.to_string();
                assert!(
                    text.contains("flight.tlog") && text.contains(&ok.to_string()),
                    "{text}"
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(r.next().is_none(), "fused after an error");
        let e = TlogReader::open(Path::new("/nonexistent/x.tlog")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.tlog"));
    }

    #[test]
    fn writer_refuses_what_it_cannot_frame() {
        let mut w = TlogWriter::new(Vec::new(), "out.tlog").with_version(MavlinkVersion::V1);
        let aoa = MavMessage::AOA_SSA(mavlink::dialects::ardupilotmega::AOA_SSA_DATA {
            time_usec: 1,
            AOA: 2.0,
            SSA: 0.0,
        });
        let e = w.write_message(T0_US, hdr(0), &aoa).unwrap_err();
        assert!(
            matches!(
                e,
                TlogError::Encode {
                    message_id: 11020,
                    ..
                }
            ),
            "{e}"
        );
        let signing = SigningData::from_config(SigningConfig::new([1; 32], 0, true, false));
        assert!(
            w.write_message_signed(T0_US, hdr(0), &attitude(0), &signing)
                .is_err()
        );
        let big = MavHeader {
            system_id: 300,
            ..hdr(0)
        };
        w.set_version(MavlinkVersion::V2);
        assert!(w.write_message(T0_US, big, &attitude(0)).is_err());
        for bad in [
            &[][..],
            &[0x00, 1, 2][..],
            &[STX_V2, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0][..],
            &[STX_V1, 5, 0, 0][..],
        ] {
            assert!(matches!(
                w.write_raw(T0_US, bad),
                Err(TlogError::BadFrame { .. })
            ));
        }
        assert_eq!(w.records(), 0);
        assert_eq!(w.bytes_written(), 0);
    }

    #[test]
    fn random_bytes_never_panic_and_every_byte_is_accounted() {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_71C6);
        let (good, _) = sample_log(25);
        for case in 0..2000 {
            let log: Vec<u8> = match case % 4 {
                // Pure noise, marker-rich.
                0 => (0..rng.random_range(0..3000))
                    .map(|_| match rng.random_range(0..6) {
                        0 => STX_V1,
                        1 => STX_V2,
                        _ => rng.random(),
                    })
                    .collect(),
                // A good log with random bytes overwritten.
                1 => {
                    let mut l = good.clone();
                    for _ in 0..rng.random_range(1..20) {
                        let i = rng.random_range(0..l.len());
                        l[i] = rng.random();
                    }
                    l
                }
                // Random splices: insertions and deletions.
                2 => {
                    let mut l = good.clone();
                    for _ in 0..rng.random_range(1..8) {
                        let i = rng.random_range(0..l.len());
                        if rng.random_bool(0.5) {
                            let n = rng.random_range(1..40).min(l.len() - i);
                            l.drain(i..i + n);
                        } else {
                            let mut junk = vec![0u8; rng.random_range(1..40)];
                            rng.fill_bytes(&mut junk);
                            l.splice(i..i, junk);
                        }
                        if l.is_empty() {
                            break;
                        }
                    }
                    l
                }
                // Records glued from random pieces of good ones.
                _ => {
                    let mut l = Vec::new();
                    for _ in 0..rng.random_range(1..30) {
                        let a = rng.random_range(0..good.len());
                        let b = (a + rng.random_range(1..200)).min(good.len());
                        l.extend_from_slice(&good[a..b]);
                    }
                    l
                }
            };
            let (items, stats) = read_all(&log);
            assert_covers(&items, log.len());
            assert_eq!(stats.records + stats.bad(), items.len() as u64);
            if case % 4 == 1 {
                assert!(stats.records >= 25 - 20, "case {case}: {stats:?}");
            }
        }
    }
}
