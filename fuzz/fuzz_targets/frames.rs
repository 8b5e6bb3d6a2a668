//! libFuzzer target: arbitrary bytes through the links' frame decoder, as one datagram
//! ([`check_input`]: no panic, every delivered frame genuine per rust-mavlink's reader) and as
//! a stream cut in two at a point taken from the input (the stream decoder must deliver the
//! same frames).
#![no_main]

use libfuzzer_sys::fuzz_target;
use shearguard::link::framing::{DecodeCounts, FrameDecoder, check_input, parse_frames};

fuzz_target!(|data: &[u8]| {
    check_input(data);
    let cut = data
        .first()
        .map_or(0, |&b| usize::from(b) % (data.len() + 1));
    let (whole, _) = parse_frames(data);
    let mut d = FrameDecoder::new();
    let mut c = DecodeCounts::default();
    let mut out = Vec::new();
    d.decode(&data[..cut], false, None, &mut c, &mut out);
    d.decode(&data[cut..], false, None, &mut c, &mut out);
    d.decode(&[], true, None, &mut c, &mut out);
    let raws = |v: &[shearguard::link::framing::DecodedFrame]| -> Vec<Vec<u8>> {
        v.iter().map(|f| f.raw.clone()).collect()
    };
    assert_eq!(raws(&out), raws(&whole));
});
