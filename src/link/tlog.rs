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
//!   message, whose timestamp is within 3 days of the last good record's (pymavlink's rule),
//!   and reports the bytes in between as one [`BadRecord`] classified by the first failure. A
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
    #[error("{path}: I/O error at byte offset {offset}: {source}")]
    Io {
        /// The file (or the label given to the stream).
        path: String,
        /// Byte offset in the log where it happened.
        offset: u64,
        /// The error.
        #[source]
        source: io::Error,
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
    /// A good record.
    Record(TlogRecord),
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
            source,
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
                source,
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
            source,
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
            source,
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
            Ok(TlogItem::Record(r)) => Some(Ok(r)),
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

    /// Read until `buf` holds index `end` (exclusive) or the source is exhausted.
    fn fill_to(&mut self, end: usize) -> Result<(), TlogError> {
        while self.buf.len() < end && !self.eof {
            let old = self.buf.len();
            self.buf.resize(old + CHUNK.max(end - old), 0);
            match self.inner.read(&mut self.buf[old..]) {
                Ok(0) => {
                    self.buf.truncate(old);
                    self.eof = true;
                }
                Ok(n) => self.buf.truncate(old + n),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => self.buf.truncate(old),
                Err(source) => {
                    self.buf.truncate(old);
                    return Err(TlogError::Io {
                        path: self.path.clone(),
                        offset: self.base + old as u64,
                        source,
                    });
                }
            }
        }
        Ok(())
    }

    /// Try to read a record at index `i`. `resync`: only a CRC-verified frame of a known
    /// message with a plausible timestamp counts.
    fn try_at(&mut self, i: usize, resync: bool) -> Result<Attempt, TlogError> {
        self.fill_to(i + TIMESTAMP_LEN + 3)?;
        let avail = self.buf.len() - i;
        if avail < TIMESTAMP_LEN + 1 {
            return Ok(Attempt::Bad(BadKind::Truncated {
                needed: TIMESTAMP_LEN + 1,
                available: avail,
            }));
        }
        let mut ts_bytes = [0u8; TIMESTAMP_LEN];
        ts_bytes.copy_from_slice(&self.buf[i..i + TIMESTAMP_LEN]);
        let timestamp_us = u64::from_be_bytes(ts_bytes);
        let f = i + TIMESTAMP_LEN;
        let (version, header_len) = match self.buf[f] {
            STX_V1 => (MavlinkVersion::V1, V1_HEADER_LEN),
            STX_V2 => (MavlinkVersion::V2, V2_HEADER_LEN),
            _ => return Ok(Attempt::Bad(BadKind::Garbage)),
        };
        let prefix = if version == MavlinkVersion::V1 { 2 } else { 3 };
        if avail < TIMESTAMP_LEN + prefix {
            return Ok(Attempt::Bad(BadKind::Truncated {
                needed: TIMESTAMP_LEN + prefix,
                available: avail,
            }));
        }
        let payload_len = usize::from(self.buf[f + 1]);
        let mut signature_len = 0;
        if version == MavlinkVersion::V2 {
            let flags = self.buf[f + 2];
            if flags & !IFLAG_SIGNED != 0 {
                return Ok(Attempt::Bad(BadKind::UnsupportedFlags { flags }));
            }
            if flags & IFLAG_SIGNED != 0 {
                signature_len = SIGNATURE_LEN;
            }
        }
        let frame_len = header_len + payload_len + CRC_LEN + signature_len;
        let total = TIMESTAMP_LEN + frame_len;
        self.fill_to(i + total + TIMESTAMP_LEN + 1)?;
        let avail = self.buf.len() - i;
        if avail < total {
            return Ok(Attempt::Bad(BadKind::Truncated {
                needed: total,
                available: avail,
            }));
        }
        let frame = &self.buf[f..f + frame_len];
        let message_id = match version {
            MavlinkVersion::V1 => u32::from(frame[5]),
            MavlinkVersion::V2 => u32::from_le_bytes([frame[7], frame[8], frame[9], 0]),
        };
        if MavMessage::default_message_from_id(message_id).is_none() {
            // No CRC_EXTRA: the frame cannot be verified. In sync, trust its length if the
            // next record boundary looks right.
            let next = i + total;
            let boundary_ok = next == self.buf.len()
                || (self.buf.len() > next + TIMESTAMP_LEN
                    && matches!(self.buf[next + TIMESTAMP_LEN], STX_V1 | STX_V2));
            let kind = BadKind::UnknownMessage { message_id };
            if resync || !boundary_ok {
                return Ok(Attempt::Bad(kind));
            }
            return Ok(Attempt::Framed {
                len: total,
                item: TlogItem::Bad(BadRecord {
                    offset: self.base + i as u64,
                    len: total as u64,
                    timestamp_us: Some(timestamp_us),
                    kind,
                }),
            });
        }
        let crc_at = header_len + payload_len;
        let wire_crc = u16::from_le_bytes([frame[crc_at], frame[crc_at + 1]]);
        let crc = calculate_crc(&frame[1..crc_at], MavMessage::extra_crc(message_id));
        if crc != wire_crc {
            return Ok(Attempt::Bad(BadKind::Crc { message_id }));
        }
        if resync
            && let Some(last) = self.last_timestamp_us
            && timestamp_us.abs_diff(last) > RESYNC_WINDOW_US
        {
            return Ok(Attempt::Bad(BadKind::Garbage));
        }
        let header = match version {
            MavlinkVersion::V1 => MavHeader {
                sequence: frame[2],
                system_id: u32::from(frame[3]),
                component_id: frame[4],
            },
            MavlinkVersion::V2 => MavHeader {
                sequence: frame[4],
                system_id: u32::from(frame[5]),
                component_id: frame[6],
            },
        };
        let signature = (signature_len > 0).then(|| {
            let s = &frame[crc_at + CRC_LEN..];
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
        let payload = &frame[header_len..crc_at];
        let offset = self.base + i as u64;
        let item = match MavMessage::parse(version, message_id, payload) {
            Ok(message) => TlogItem::Record(TlogRecord {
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
            }),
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
        Ok(Attempt::Framed { len: total, item })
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
        self.fill_to(self.pos + 1)?;
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let start = self.pos;
        let kind = match self.try_at(start, false)? {
            Attempt::Framed { len, item } => {
                self.pos = start + len;
                return Ok(Some(item));
            }
            Attempt::Bad(kind) => kind,
        };
        // Resynchronise: scan for the next position holding a verified record.
        let start_abs = self.base + start as u64;
        let timestamp_us = (!matches!(kind, BadKind::Garbage)
            && self.buf.len() >= start + TIMESTAMP_LEN)
            .then(|| {
                let mut b = [0u8; TIMESTAMP_LEN];
                b.copy_from_slice(&self.buf[start..start + TIMESTAMP_LEN]);
                u64::from_be_bytes(b)
            });
        let mut scan = start + 1;
        let end_abs = loop {
            let shift = self.compact(scan);
            scan -= shift;
            self.fill_to(scan + TIMESTAMP_LEN + 1)?;
            let from = scan + TIMESTAMP_LEN;
            let found = self
                .buf
                .get(from..)
                .and_then(|tail| tail.iter().position(|&b| b == STX_V1 || b == STX_V2));
            match found {
                Some(k) => {
                    let q = from + k - TIMESTAMP_LEN;
                    match self.try_at(q, true)? {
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
                    self.fill_to(want)?;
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
