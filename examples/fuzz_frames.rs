//! A plain fuzz harness for the MAVLink parsing path (`link::framing`), for machines where
//! cargo-fuzz / libFuzzer cannot run: the same checks as `fuzz/fuzz_targets/frames.rs`, over
//! a seeded corpus of mutated valid frames (and any files given on the command line).
//!
//! ```text
//! cargo run --release --example fuzz_frames -- [--iterations N] [--seed S] [FILE...]
//! ```
//!
//! Checks per input: no panic; every delivered frame is accepted by rust-mavlink's independent
//! reader with a valid CRC and decodes to the same message; the datagram decoder and the stream
//! decoder (input split at seeded random points) deliver the same frames.

use shearguard::link::MavMessage;
use shearguard::link::dialect::{ATTITUDE_DATA, MavSeverity, STATUSTEXT_DATA};
use shearguard::link::framing::{DecodeCounts, FrameDecoder, check_input, encode_frame};
use shearguard::link::{MavHeader, MavlinkVersion};

/// A tiny deterministic generator (SplitMix64), so the harness needs no dependencies.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn corpus_frame(rng: &mut Rng, k: u8) -> Vec<u8> {
    let m = if rng.below(2) == 0 {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: rng.next() as u32,
            roll: 0.1,
            pitch: -0.2,
            yaw: 3.0,
            rollspeed: 0.0,
            pitchspeed: 0.0,
            yawspeed: 0.0,
        })
    } else {
        MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "WINDSHEAR ESCAPE".into(),
            id: 1,
            chunk_seq: k,
        })
    };
    let v = if rng.below(5) == 0 {
        MavlinkVersion::V1
    } else {
        MavlinkVersion::V2
    };
    let h = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: k,
    };
    encode_frame(v, &h, &m, None).expect("a valid frame")
}

fn mutate(rng: &mut Rng, mut b: Vec<u8>) -> Vec<u8> {
    for _ in 0..=rng.below(4) {
        if b.is_empty() {
            break;
        }
        let i = rng.below(b.len());
        match rng.below(6) {
            0 => b[i] ^= 1 << rng.below(8),
            1 => b[i] = rng.next() as u8,
            2 => b.truncate(i),
            3 => {
                let n = rng.below(32);
                let junk: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                b.splice(i..i, junk);
            }
            4 => {
                b.remove(i);
            }
            _ => b.insert(i, if rng.below(2) == 0 { 0xFD } else { 0xFE }),
        }
    }
    b
}

fn run_one(input: &[u8], rng: &mut Rng) -> DecodeCounts {
    let counts = check_input(input);
    // The stream decoder, split at random points, must agree with the datagram decoder.
    let (whole, _) = shearguard::link::framing::parse_frames(input);
    let mut d = FrameDecoder::new();
    let mut c = DecodeCounts::default();
    let mut out = Vec::new();
    let mut i = 0;
    while i < input.len() {
        let n = (1 + rng.below(64)).min(input.len() - i);
        d.decode(&input[i..i + n], false, None, &mut c, &mut out);
        i += n;
    }
    d.decode(&[], true, None, &mut c, &mut out);
    let raws = |v: &[shearguard::link::framing::DecodedFrame]| -> Vec<Vec<u8>> {
        v.iter().map(|f| f.raw.clone()).collect()
    };
    assert_eq!(
        raws(&out),
        raws(&whole),
        "stream and datagram decoders disagree"
    );
    counts
}

fn main() {
    let mut iterations = 20_000u64;
    let mut seed = 1u64;
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--iterations" => iterations = args.next().and_then(|v| v.parse().ok()).unwrap_or(0),
            "--seed" => seed = args.next().and_then(|v| v.parse().ok()).unwrap_or(1),
            f => files.push(f.to_string()),
        }
    }
    let mut rng = Rng(seed);
    let mut total = DecodeCounts::default();
    for f in &files {
        let bytes = std::fs::read(f).unwrap_or_else(|e| panic!("{f}: {e}"));
        total.add(&run_one(&bytes, &mut rng));
    }
    for _ in 0..iterations {
        let n = 1 + rng.below(8);
        let mut input = Vec::new();
        for k in 0..n {
            let f = corpus_frame(&mut rng, k as u8);
            input.extend(if rng.below(3) == 0 {
                mutate(&mut rng, f)
            } else {
                f
            });
        }
        if rng.below(4) == 0 {
            input = mutate(&mut rng, input);
        }
        total.add(&run_one(&input, &mut rng));
    }
    println!(
        "fuzz_frames: {} inputs (seed {seed}, {} files): {} frames delivered, {} rejected ({:?}); all checks passed",
        iterations + files.len() as u64,
        files.len(),
        total.frames,
        total.rejected(),
        total
    );
}
