//! MAVLink 2 message signing (mavlink.io "Message signing"), pure (no I/O but reading the key
//! file, no tokio).
//!
//! - A signed frame sets incompat flag `0x01` and carries a 13-byte trailer after the CRC:
//!   `link_id` (1 byte), `timestamp` (6 bytes little-endian, units of 10 µs since
//!   2015-01-01 00:00 UTC) and `signature`, the first 6 bytes of
//!   `SHA-256(secret_key[32] ‖ frame from the STX to the CRC ‖ link_id ‖ timestamp)`.
//! - **Key file**: either exactly 32 bytes (the raw key), or 64 hexadecimal characters (the
//!   key in hex, upper or lower case) optionally surrounded by ASCII whitespace (a trailing
//!   newline). Anything else is refused with an error naming the file and what it holds. (The
//!   key is never logged: [`SigningKey`]'s `Debug` prints a fingerprint only.) MAVProxy's
//!   `signing setup PASSPHRASE` uses `SHA-256(passphrase)` as the key; write those 32 bytes.
//! - **Outgoing**: the timestamp is `max(previous + 1, wall clock, highest accepted)`, so it is
//!   monotonic and never repeats within a link, even if the wall clock steps back. It is not
//!   persisted across restarts (the spec recommends it; the wall clock must be sane at start).
//! - **Incoming** ([`Signer::verify`]): unsigned frames (and every MAVLink 1 frame) are
//!   accepted unless signing is required, except the message ids on the allow-list
//!   ([`SigningSetup::allow_unsigned_ids`], e.g. RADIO_STATUS 109 from a radio, as ArduPilot
//!   does). A signed frame is checked in this order: the signature with our key (else
//!   [`Verdict::BadSignature`]), then replay protection per stream `(link_id, sysid, compid)`:
//!   the timestamp must strictly increase, and a stream not seen before must be no more than
//!   one minute older than our own timestamp (else [`Verdict::Replayed`]). Checking the
//!   signature first means a forged frame counts as a bad signature whatever its timestamp,
//!   and only authentic frames move a stream's timestamp. A signed frame with a bad signature
//!   is rejected even when unsigned frames are accepted.
//!
//! rust-mavlink 0.21 has signing too, but it reports only accept/reject (no counters, no
//! distinction between forged and replayed frames, no per-message allow-list; see
//! docs/mavlink.md#signing), so this module implements the spec with `sha2`; its
//! output is checked against pymavlink (`tests/oracles/link_oracle.py`) and against
//! rust-mavlink's signature function (tests below).

use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Incompat flag: the frame is signed.
pub const IFLAG_SIGNED: u8 = 0x01;
/// Bytes of the signature trailer (link id, timestamp, signature).
pub const SIGNATURE_TRAILER_LEN: usize = 13;
/// Bytes of the signature value.
pub const SIGNATURE_VALUE_LEN: usize = 6;
/// The signing epoch, 2015-01-01 00:00:00 UTC, in seconds since the Unix epoch.
pub const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;
/// A new stream may be this much older than our timestamp, 10 µs units (one minute).
pub const NEW_STREAM_WINDOW: u64 = 60 * 100_000;
/// The largest 48-bit timestamp.
pub const TIMESTAMP_MAX: u64 = (1 << 48) - 1;

/// Errors of key loading.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SigningError {
    /// The key file cannot be read.
    #[error("signing key file {file}: {cause}")]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// The key file holds something else than a key.
    #[error(
        "signing key file {file}: {reason} (expected exactly 32 raw bytes, or 64 hexadecimal characters)"
    )]
    BadKey {
        /// The file.
        file: PathBuf,
        /// What it holds.
        reason: String,
    },
}

/// A 32-byte secret key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    /// A fingerprint (the first 4 bytes of SHA-256 of the key), never the key.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = Sha256::digest(self.0);
        write!(
            f,
            "SigningKey(sha256 {:02x}{:02x}{:02x}{:02x}…)",
            h[0], h[1], h[2], h[3]
        )
    }
}

impl SigningKey {
    /// A key from its bytes.
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// The key bytes.
    pub fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// Read a key file (32 raw bytes, or 64 hex characters with optional surrounding
    /// whitespace).
    ///
    /// # Errors
    /// [`SigningError`] naming the file.
    pub fn load(path: &Path) -> Result<Self, SigningError> {
        let bytes = std::fs::read(path).map_err(|source| SigningError::Read {
            file: path.to_path_buf(),
            cause: source,
        })?;
        Self::parse(&bytes, path)
    }

    /// Parse the contents of a key file; `path` names it in errors.
    ///
    /// # Errors
    /// [`SigningError::BadKey`].
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Self, SigningError> {
        if bytes.len() == 32 {
            let mut k = [0u8; 32];
            k.copy_from_slice(bytes);
            return Ok(Self(k));
        }
        let bad = |reason: String| SigningError::BadKey {
            file: path.to_path_buf(),
            reason,
        };
        let text = bytes.trim_ascii();
        if text.len() != 64 {
            return Err(bad(format!(
                "{} bytes ({} after trimming whitespace)",
                bytes.len(),
                text.len()
            )));
        }
        let mut k = [0u8; 32];
        for (i, pair) in text.chunks(2).enumerate() {
            let hex = |c: u8| (c as char).to_digit(16);
            match (hex(pair[0]), hex(pair[1])) {
                (Some(h), Some(l)) => k[i] = (h * 16 + l) as u8,
                _ => {
                    return Err(bad(format!(
                        "64 characters, but not all hexadecimal (at character {})",
                        2 * i + 1
                    )));
                }
            }
        }
        Ok(Self(k))
    }
}

/// How a link signs and verifies.
#[derive(Debug, Clone)]
pub struct SigningSetup {
    /// The secret key.
    pub key: SigningKey,
    /// Our link id (the first byte of the trailer of what we sign).
    pub link_id: u8,
    /// Sign outgoing frames (MAVLink 2 only).
    pub sign_outgoing: bool,
    /// Reject unsigned incoming frames (and MAVLink 1 frames).
    pub require_signed: bool,
    /// Message ids accepted unsigned even when signing is required (e.g. 109 RADIO_STATUS).
    pub allow_unsigned_ids: Vec<u32>,
}

impl SigningSetup {
    /// Sign everything, require signed input, no exceptions.
    pub fn strict(key: SigningKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            sign_outgoing: true,
            require_signed: true,
            allow_unsigned_ids: Vec::new(),
        }
    }

    /// From the daemon's `[link]` configuration (the key file is read here).
    ///
    /// # Errors
    /// [`SigningError`] naming the key file.
    pub fn from_config(signing: &Signing, require_signed: bool) -> Result<Self, SigningError> {
        Ok(Self {
            require_signed,
            ..Self::strict(SigningKey::load(&signing.key_file)?, signing.link_id)
        })
    }
}

/// What [`Signer::verify`] says of an incoming frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Unsigned and accepted (signing not required, or an allow-listed message).
    AcceptedUnsigned,
    /// Signed with our key, fresh: accepted.
    AcceptedSigned,
    /// Unsigned while signing is required.
    RejectedUnsigned,
    /// Signed, but not with our key (or tampered with).
    BadSignature,
    /// Authentic, but its timestamp does not increase on its stream (or a new stream more
    /// than a minute old).
    Replayed,
}

impl Verdict {
    /// Whether the frame is delivered.
    pub fn accepted(self) -> bool {
        matches!(self, Self::AcceptedUnsigned | Self::AcceptedSigned)
    }
}

/// Signing state of one link: our timestamp and the timestamps of the streams we have seen.
#[derive(Debug, Clone)]
pub struct Signer {
    setup: SigningSetup,
    timestamp: u64,
    streams: HashMap<(u8, u8, u8), u64>,
}

/// Now in signing units (10 µs since 2015-01-01), 0 if the clock is before 2015.
pub fn timestamp_now() -> u64 {
    let us = crate::tlog::unix_time_us_now();
    (us.saturating_sub(SIGNING_EPOCH_UNIX_S * 1_000_000) / 10).min(TIMESTAMP_MAX)
}

/// The 6-byte signature of `frame` (a v2 frame from the STX to the CRC, signed flag set) with
/// `link_id` and `timestamp` (48 bits).
pub fn signature(key: &SigningKey, frame: &[u8], link_id: u8, timestamp: u64) -> [u8; 6] {
    let mut h = Sha256::new();
    h.update(key.0);
    h.update(frame);
    h.update([link_id]);
    h.update(&timestamp.to_le_bytes()[..6]);
    let d = h.finalize();
    let mut s = [0u8; 6];
    s.copy_from_slice(&d[..6]);
    s
}

impl Signer {
    /// A fresh state.
    pub fn new(setup: SigningSetup) -> Self {
        Self {
            setup,
            timestamp: 0,
            streams: HashMap::new(),
        }
    }

    /// The setup.
    pub fn setup(&self) -> &SigningSetup {
        &self.setup
    }

    /// The last timestamp used or accepted (10 µs units since 2015).
    pub fn timestamp(&self) -> u64 {
        self.timestamp
    }

    /// The next outgoing timestamp: strictly above the previous one and at least the wall
    /// clock.
    pub fn next_timestamp(&mut self) -> u64 {
        self.timestamp = (self.timestamp + 1).max(timestamp_now()).min(TIMESTAMP_MAX);
        self.timestamp
    }

    /// The 13-byte trailer for `frame` (v2, STX to CRC, signed flag already set and the CRC
    /// computed over it).
    pub fn trailer(&mut self, frame: &[u8]) -> [u8; SIGNATURE_TRAILER_LEN] {
        let ts = self.next_timestamp();
        let link_id = self.setup.link_id;
        let sig = signature(&self.setup.key, frame, link_id, ts);
        let mut t = [0u8; SIGNATURE_TRAILER_LEN];
        t[0] = link_id;
        t[1..7].copy_from_slice(&ts.to_le_bytes()[..6]);
        t[7..].copy_from_slice(&sig);
        t
    }

    /// Judge a CRC-valid incoming frame: `frame` is the whole frame (trailer included when
    /// `signed`), `message_id` its id, `system_id`/`component_id` its sender.
    pub fn verify(
        &mut self,
        frame: &[u8],
        signed: bool,
        message_id: u32,
        system_id: u8,
        component_id: u8,
    ) -> Verdict {
        if !signed {
            return if !self.setup.require_signed
                || self.setup.allow_unsigned_ids.contains(&message_id)
            {
                Verdict::AcceptedUnsigned
            } else {
                Verdict::RejectedUnsigned
            };
        }
        if frame.len() < SIGNATURE_TRAILER_LEN {
            return Verdict::BadSignature;
        }
        let (body, trailer) = frame.split_at(frame.len() - SIGNATURE_TRAILER_LEN);
        let link_id = trailer[0];
        let mut ts = [0u8; 8];
        ts[..6].copy_from_slice(&trailer[1..7]);
        let ts = u64::from_le_bytes(ts);
        let sig = signature(&self.setup.key, body, link_id, ts);
        // Constant-time comparison (the MAC is short, but this costs nothing).
        let diff = sig
            .iter()
            .zip(&trailer[7..])
            .fold(0u8, |acc, (a, b)| acc | (a ^ b));
        if diff != 0 {
            return Verdict::BadSignature;
        }
        self.timestamp = self.timestamp.max(timestamp_now());
        let key = (link_id, system_id, component_id);
        let fresh = match self.streams.get(&key) {
            Some(&last) => ts > last,
            None => ts + NEW_STREAM_WINDOW >= self.timestamp,
        };
        if !fresh {
            return Verdict::Replayed;
        }
        self.streams.insert(key, ts);
        self.timestamp = self.timestamp.max(ts);
        Verdict::AcceptedSigned
    }
}

/// MAVLink 2 signing as configured (the daemon's `[link] signing_key_file`, `signing_link_id`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signing {
    /// File with the secret key.
    pub key_file: PathBuf,
    /// Link id.
    pub link_id: u8,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MavMessage;
    use crate::dialect::{MavSeverity, STATUSTEXT_DATA};
    use mavlink::{MAVLinkV2MessageRaw, MavHeader};

    fn key(b: u8) -> SigningKey {
        SigningKey::from_bytes([b; 32])
    }

    #[test]
    fn key_file_formats() {
        let p = Path::new("k.key");
        assert_eq!(SigningKey::parse(&[7u8; 32], p).unwrap(), key(7));
        let hex = "0707070707070707070707070707070707070707070707070707070707070707\n";
        assert_eq!(SigningKey::parse(hex.as_bytes(), p).unwrap(), key(7));
        let upper = "AB".repeat(32);
        assert_eq!(SigningKey::parse(upper.as_bytes(), p).unwrap(), key(0xab));
        for bad in [&b"short"[..], &[0u8; 33][..], &[b'z'; 64][..], &[][..]] {
            let e = SigningKey::parse(bad, p).unwrap_err().to_string();
            assert!(e.contains("k.key") && e.contains("32 raw bytes"), "{e}");
        }
        let e = SigningKey::load(Path::new("/nonexistent/k.key"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/k.key"), "{e}");
        // Debug never shows the key.
        assert!(!format!("{:?}", key(7)).contains("07, 07"));
    }

    /// Our signature equals rust-mavlink's independent implementation on the same frame.
    #[test]
    fn signature_matches_rust_mavlink() {
        let k = key(0x42);
        let msg = MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "WINDSHEAR".into(),
            id: 0,
            chunk_seq: 0,
        });
        let header = MavHeader {
            system_id: 1,
            component_id: 191,
            sequence: 9,
        };
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, &msg);
        *raw.signature_link_id_mut() = 3;
        let ts: u64 = 0x0123_4567_89ab;
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&ts.to_le_bytes()[..6]);
        let mut theirs = [0u8; 6];
        raw.calculate_signature(k.as_bytes(), &mut theirs);
        let bytes = raw.raw_bytes();
        let body = &bytes[..bytes.len() - SIGNATURE_TRAILER_LEN];
        assert_eq!(signature(&k, body, 3, ts), theirs);
    }

    fn signed_frame(signer: &mut Signer, sys: u8) -> Vec<u8> {
        // A minimal fake body: only the signature matters to `verify`.
        let mut f = vec![0xFD, 0, IFLAG_SIGNED, 0, 0, sys, 1, 0, 0, 0, 0xAA, 0xBB];
        let t = signer.trailer(&f);
        f.extend_from_slice(&t);
        f
    }

    #[test]
    fn verify_matrix() {
        let mut tx = Signer::new(SigningSetup::strict(key(1), 5));
        let mut rx = Signer::new(SigningSetup::strict(key(1), 6));
        let mut wrong = Signer::new(SigningSetup::strict(key(2), 5));
        let a = signed_frame(&mut tx, 1);
        let b = signed_frame(&mut tx, 1);
        assert_eq!(rx.verify(&a, true, 0, 1, 1), Verdict::AcceptedSigned);
        assert_eq!(rx.verify(&a, true, 0, 1, 1), Verdict::Replayed);
        assert_eq!(rx.verify(&b, true, 0, 1, 1), Verdict::AcceptedSigned);
        assert_eq!(rx.verify(&a, true, 0, 1, 1), Verdict::Replayed);
        // Another stream (sender) with the same timestamp is its own stream.
        assert_eq!(rx.verify(&a, true, 0, 1, 2), Verdict::AcceptedSigned);
        let w = signed_frame(&mut wrong, 1);
        assert_eq!(rx.verify(&w, true, 0, 1, 1), Verdict::BadSignature);
        // Tampered payload byte.
        let mut t = signed_frame(&mut tx, 1);
        t[10] ^= 1;
        assert_eq!(rx.verify(&t, true, 0, 1, 1), Verdict::BadSignature);
        assert_eq!(
            rx.verify(&[0xFD], false, 0, 1, 1),
            Verdict::RejectedUnsigned
        );
        // Allow-list and non-required signing.
        let mut lax = Signer::new(SigningSetup {
            allow_unsigned_ids: vec![109],
            ..SigningSetup::strict(key(1), 0)
        });
        assert_eq!(lax.verify(&[], false, 109, 1, 1), Verdict::AcceptedUnsigned);
        assert_eq!(lax.verify(&[], false, 30, 1, 1), Verdict::RejectedUnsigned);
        lax.setup.require_signed = false;
        assert_eq!(lax.verify(&[], false, 30, 1, 1), Verdict::AcceptedUnsigned);
        assert_eq!(lax.verify(&w, true, 0, 1, 1), Verdict::BadSignature);
    }

    #[test]
    fn old_new_stream_is_rejected_and_timestamps_increase() {
        let mut tx = Signer::new(SigningSetup::strict(key(1), 0));
        let mut rx = Signer::new(SigningSetup::strict(key(1), 0));
        // A frame signed two minutes ago.
        let mut f = vec![0xFD, 0, IFLAG_SIGNED, 0, 0, 1, 1, 0, 0, 0, 1, 2];
        let old = timestamp_now() - 2 * NEW_STREAM_WINDOW;
        let sig = signature(&tx.setup.key, &f, 0, old);
        f.push(0);
        f.extend_from_slice(&old.to_le_bytes()[..6]);
        f.extend_from_slice(&sig);
        assert_eq!(rx.verify(&f, true, 0, 1, 1), Verdict::Replayed);
        let mut last = 0;
        for _ in 0..1000 {
            let t = tx.next_timestamp();
            assert!(t > last);
            last = t;
        }
    }
}
