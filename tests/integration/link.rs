//! The MAVLink links (`link::transport`, `link::framing`, `link::signing`) on loopback: ports
//! chosen by the OS, no fixed sleeps (every wait is a channel or socket event under a timeout).
//!
//! - UDP in/out round trip; udpin replies to the last accepted sender; udpout ignores others.
//! - TCP client ↔ server; the server goes away → the client reconnects with backoff and traffic
//!   resumes; the server serves one client at a time and the next after a drop.
//! - Serial over a pseudo-terminal pair (openpty).
//! - Signing matrix in both directions (right key, wrong key, unsigned, replayed).
//! - Garbage, truncated and bit-flipped frames are counted and never fatal, on UDP and TCP; a
//!   property test over seeded random mutations of valid frames, checked against rust-mavlink's
//!   independent reader.
//! - `bench routing` at a low rate for a fraction of a second: every frame arrives, routed ones
//!   through the hub (addressed ones at the receiver only, broadcasts at both peers of the
//!   receiver's link and at the hub's consumer), none back to the sender (no timings asserted).

use mavlink::Message;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearguard::link::address::LinkAddress;
use shearguard::link::dialect::{
    ATTITUDE_DATA, HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavSeverity, MavState, MavType,
    STATUSTEXT_DATA,
};
use shearguard::link::framing::{
    DecodeCounts, DecodedFrame, FrameDecoder, encode_frame, parse_frames,
};
use shearguard::link::signing::{Signer, SigningKey, SigningSetup, Verdict};
use shearguard::link::transport::{self, Incoming, LinkHandle, LinkOptions, LinkState};
use shearguard::link::{MavHeader, MavMessage, MavlinkVersion};
use std::time::Duration;
use tokio::net::UdpSocket;

const T: Duration = Duration::from_secs(5);

fn addr(s: &str) -> LinkAddress {
    LinkAddress::parse(s).unwrap()
}

fn hdr(sys: u32, comp: u8) -> MavHeader {
    MavHeader {
        system_id: sys,
        component_id: comp,
        sequence: 0,
    }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn attitude(t: u32) -> MavMessage {
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: t,
        roll: 0.25,
        pitch: -0.125,
        yaw: 1.0,
        rollspeed: 0.0,
        pitchspeed: 0.5,
        yawspeed: -0.5,
    })
}

fn time_of(m: &MavMessage) -> Option<u32> {
    match m {
        MavMessage::ATTITUDE(a) => Some(a.time_boot_ms),
        _ => None,
    }
}

/// The next incoming message satisfying `f`, within `T`.
async fn recv_match(link: &mut LinkHandle, mut f: impl FnMut(&Incoming) -> bool) -> Incoming {
    tokio::time::timeout(T, async {
        loop {
            let m = link.incoming.recv().await.expect("link open");
            if f(&m) {
                return m;
            }
        }
    })
    .await
    .expect("no matching message within the timeout")
}

async fn send(link: &LinkHandle, h: MavHeader, m: MavMessage) {
    link.outgoing.send((h, m)).await.expect("link open");
}

/// Wait for the link's state to satisfy `f`, within `T`.
async fn wait_state(link: &mut LinkHandle, f: impl FnMut(&LinkState) -> bool) -> LinkState {
    tokio::time::timeout(T, link.wait_state(f))
        .await
        .expect("state not reached within the timeout")
}

/// Wait until a counter condition holds (polling the atomics on the link's own progress: each
/// iteration yields to the runtime for one message interval at most).
async fn wait_until(what: &str, mut f: impl FnMut() -> bool) {
    tokio::time::timeout(T, async {
        while !f() {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
    })
    .await
    .unwrap_or_else(|_| panic!("{what}: not within the timeout"));
}

/// Receive datagrams on a raw socket and decode them until `f` matches (within `T`).
async fn raw_recv(
    sock: &UdpSocket,
    signer: Option<&mut Signer>,
    counts: &mut DecodeCounts,
    mut f: impl FnMut(&DecodedFrame) -> bool,
) -> Option<DecodedFrame> {
    let mut signer = signer;
    let mut buf = vec![0u8; 65_536];
    tokio::time::timeout(T, async {
        loop {
            let (n, _) = sock.recv_from(&mut buf).await.ok()?;
            let mut out = Vec::new();
            FrameDecoder::new().decode(&buf[..n], true, signer.as_deref_mut(), counts, &mut out);
            if let Some(x) = out.into_iter().find(|d| f(d)) {
                return Some(x);
            }
        }
    })
    .await
    .ok()
    .flatten()
}

fn frame(m: &MavMessage, seq: u8, signer: Option<&mut Signer>) -> Vec<u8> {
    let mut h = hdr(255, 190);
    h.sequence = seq;
    encode_frame(MavlinkVersion::V2, &h, m, signer).unwrap()
}

#[tokio::test]
async fn udp_in_out_round_trip() {
    let mut a = transport::open(&addr("udpin:127.0.0.1:0"), LinkOptions::default())
        .await
        .unwrap();
    let port = a.local_addr.unwrap().port();
    let mut b = transport::open(
        &addr(&format!("udpout:127.0.0.1:{port}")),
        LinkOptions::default(),
    )
    .await
    .unwrap();
    assert_eq!(a.state.borrow().clone(), LinkState::Connecting);
    // Nobody has sent to A yet: its output is dropped and counted.
    send(&a, hdr(1, 1), attitude(0)).await;
    wait_until("no_peer", || a.stats().no_peer == 1).await;
    for k in 0..20 {
        send(&b, hdr(255, 190), attitude(k)).await;
    }
    for k in 0..20 {
        let m = recv_match(&mut a, |_| true).await;
        assert_eq!(time_of(&m.message), Some(k));
        assert_eq!((m.header.system_id, m.header.component_id), (255, 190));
        assert_eq!(m.header.sequence, k as u8, "the link numbers per sender");
        assert!(!m.signed && m.version == MavlinkVersion::V2);
    }
    let peer = b.local_addr.unwrap().to_string();
    let st = wait_state(&mut a, |s| matches!(s, LinkState::Connected { .. })).await;
    assert_eq!(st, LinkState::Connected { peer });
    send(&a, hdr(1, 1), attitude(77)).await;
    let m = recv_match(&mut b, |_| true).await;
    assert_eq!(time_of(&m.message), Some(77));
    let (sa, sb) = (a.close().await, b.close().await);
    assert_eq!((sa.frames_in, sa.frames_out, sa.no_peer), (20, 1, 1));
    assert_eq!((sb.frames_in, sb.frames_out), (1, 20));
    assert_eq!(sa.rejected() + sb.rejected(), 0);
}

#[tokio::test]
async fn udpin_sends_to_every_peer_heard_and_forgets_silent_ones() {
    let opts = LinkOptions {
        peer_timeout: Duration::from_millis(600),
        ..LinkOptions::default()
    };
    let mut a = transport::open(&addr("udpin:127.0.0.1:0"), opts)
        .await
        .unwrap();
    let to = a.local_addr.unwrap();
    let c1 = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let c2 = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let c3 = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut c = DecodeCounts::default();
    c1.send_to(&frame(&heartbeat(), 0, None), to).await.unwrap();
    let m1 = recv_match(&mut a, |_| true).await;
    send(&a, hdr(1, 1), attitude(1)).await;
    assert!(raw_recv(&c1, None, &mut c, |_| true).await.is_some());
    // Garbage from c3: counted on its own peer entry, never sent to.
    c3.send_to(b"\xfd\x05not mavlink", to).await.unwrap();
    wait_until("bad frame", || a.stats().bad_frame == 1).await;
    c2.send_to(&frame(&heartbeat(), 0, None), to).await.unwrap();
    let m2 = recv_match(&mut a, |_| true).await;
    assert_ne!(m1.peer, m2.peer, "each address is its own peer");
    let (p1, p2, p3) = (
        c1.local_addr().unwrap().to_string(),
        c2.local_addr().unwrap().to_string(),
        c3.local_addr().unwrap().to_string(),
    );
    let both = format!("{p1}, {p2}");
    wait_state(&mut a, |s| {
        *s == LinkState::Connected { peer: both.clone() }
    })
    .await;
    // Both peers get the whole stream (not split between them).
    for k in 2..12 {
        send(&a, hdr(1, 1), attitude(k)).await;
    }
    for sock in [&c1, &c2] {
        let mut seen = Vec::new();
        while seen.len() < 10 {
            let got = raw_recv(sock, None, &mut c, |_| true).await.unwrap();
            seen.push(time_of(&got.message).unwrap());
        }
        assert_eq!(seen, (2..12).collect::<Vec<_>>());
    }
    let peers = a.peers();
    assert_eq!(peers.len(), 3, "{peers:?}");
    let by = |v: &[transport::PeerStats], addr: &str| {
        v.iter().find(|p| p.address == addr).unwrap().clone()
    };
    let (s1, s2, s3) = (by(&peers, &p1), by(&peers, &p2), by(&peers, &p3));
    assert_eq!((s1.frames_in, s1.frames_out, s1.rejected), (1, 11, 0));
    assert_eq!((s2.frames_in, s2.frames_out, s2.rejected), (1, 10, 0));
    assert_eq!((s3.frames_in, s3.frames_out, s3.rejected), (0, 0, 1));
    assert!(s1.active && s2.active && !s3.active);
    // c2 keeps talking, c1 falls silent: after the time-out only c2 is sent to.
    let end = tokio::time::Instant::now() + Duration::from_millis(1500);
    while tokio::time::Instant::now() < end {
        c2.send_to(&frame(&heartbeat(), 0, None), to).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    wait_state(&mut a, |s| *s == LinkState::Connected { peer: p2.clone() }).await;
    send(&a, hdr(1, 1), attitude(99)).await;
    let got = raw_recv(&c2, None, &mut c, |d| time_of(&d.message) == Some(99)).await;
    assert!(got.is_some());
    let peers = a.peers();
    assert_eq!(by(&peers, &p1).frames_out, 11);
    assert!(!by(&peers, &p1).active);
    assert_eq!(by(&peers, &p2).frames_out, 11);
    let stats = a.close().await;
    assert_eq!(
        stats.frames_out, 12,
        "one per message, whatever the number of peers"
    );
    assert!(stats.peer_changes >= 3, "{stats:?}");
}

#[tokio::test]
async fn udpout_accepts_only_its_peer() {
    let peer = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let p = peer.local_addr().unwrap();
    let mut b = transport::open(&addr(&format!("udpout:{p}")), LinkOptions::default())
        .await
        .unwrap();
    let b_addr = b.local_addr.unwrap();
    let other = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    other
        .send_to(&frame(&attitude(1), 0, None), b_addr)
        .await
        .unwrap();
    wait_until("foreign", || b.stats().foreign_datagrams == 1).await;
    peer.send_to(&frame(&attitude(2), 0, None), b_addr)
        .await
        .unwrap();
    let m = recv_match(&mut b, |_| true).await;
    assert_eq!(time_of(&m.message), Some(2));
}

#[tokio::test]
async fn tcp_client_reconnects_after_the_server_drops() {
    let mut server = transport::open(&addr("tcpin:127.0.0.1:0"), LinkOptions::default())
        .await
        .unwrap();
    let sa = server.local_addr.unwrap();
    let opts = LinkOptions {
        reconnect: transport::Backoff {
            initial: Duration::from_millis(20),
            max: Duration::from_millis(200),
            factor: 2.0,
        },
        ..LinkOptions::default()
    };
    let mut client = transport::open(&addr(&format!("tcpout:{sa}")), opts)
        .await
        .unwrap();
    wait_state(&mut client, |s| matches!(s, LinkState::Connected { .. })).await;
    send(&client, hdr(255, 190), attitude(1)).await;
    assert_eq!(
        time_of(&recv_match(&mut server, |_| true).await.message),
        Some(1)
    );
    send(&server, hdr(1, 1), attitude(2)).await;
    assert_eq!(
        time_of(&recv_match(&mut client, |_| true).await.message),
        Some(2)
    );
    // The server goes away: the client notices and retries.
    server.close().await;
    wait_state(&mut client, |s| matches!(s, LinkState::Reconnecting { .. })).await;
    // A new server on the same port: the client comes back and traffic resumes.
    let mut server = transport::open(&addr(&format!("tcpin:{sa}")), LinkOptions::default())
        .await
        .unwrap();
    wait_state(&mut client, |s| matches!(s, LinkState::Connected { .. })).await;
    send(&client, hdr(255, 190), attitude(3)).await;
    assert_eq!(
        time_of(&recv_match(&mut server, |_| true).await.message),
        Some(3)
    );
    send(&server, hdr(1, 1), attitude(4)).await;
    assert_eq!(
        time_of(&recv_match(&mut client, |_| true).await.message),
        Some(4)
    );
    let stats = client.close().await;
    assert_eq!(stats.reconnects, 1, "{stats:?}");
    assert_eq!((stats.frames_out, stats.frames_in), (2, 2));
}

/// The next frame a TCP client reads (within `T`): its ATTITUDE time.
async fn read_one(s: &mut tokio::net::TcpStream) -> Option<u32> {
    use tokio::io::AsyncReadExt;
    let mut d = FrameDecoder::new();
    let mut b = [0u8; 256];
    let mut out = Vec::new();
    let mut c = DecodeCounts::default();
    tokio::time::timeout(T, async {
        while out.is_empty() {
            let n = s.read(&mut b).await.unwrap();
            assert!(n > 0);
            d.decode(&b[..n], false, None, &mut c, &mut out);
        }
    })
    .await
    .unwrap();
    time_of(&out[0].message)
}

#[tokio::test]
async fn tcp_server_serves_several_clients() {
    use tokio::io::AsyncWriteExt;
    let mut server = transport::open(&addr("tcpin:127.0.0.1:0"), LinkOptions::default())
        .await
        .unwrap();
    let sa = server.local_addr.unwrap();
    let mut first = tokio::net::TcpStream::connect(sa).await.unwrap();
    // Garbage then a frame, split across writes: resynchronised, counted, delivered.
    let f = frame(&attitude(5), 0, None);
    first.write_all(b"\x00\x01garbage\xfd").await.unwrap();
    first.write_all(&f[..7]).await.unwrap();
    first.write_all(&f[7..]).await.unwrap();
    let m = recv_match(&mut server, |_| true).await;
    assert_eq!(time_of(&m.message), Some(5));
    assert!(server.stats().bad_frame >= 1);
    // A second client at the same time: served too, its frames its own (a frame split
    // between the clients' streams would not decode).
    let mut second = tokio::net::TcpStream::connect(sa).await.unwrap();
    let g = frame(&attitude(7), 1, None);
    second.write_all(&g[..5]).await.unwrap();
    first
        .write_all(&frame(&attitude(8), 1, None))
        .await
        .unwrap();
    second.write_all(&g[5..]).await.unwrap();
    let mut got = Vec::new();
    for _ in 0..2 {
        let m = recv_match(&mut server, |_| true).await;
        got.push((m.peer, time_of(&m.message).unwrap()));
    }
    got.sort_by_key(|x| x.1);
    assert_eq!(got[1].1, 8);
    assert_eq!(got[1].0, m.peer, "attitude 8 came from the first client");
    assert_ne!(got[0].0, m.peer, "attitude 7 from the second");
    wait_until("two peers", || {
        server.peers().iter().filter(|p| p.active).count() == 2
    })
    .await;
    // Both get what the server sends.
    send(&server, hdr(1, 1), attitude(6)).await;
    assert_eq!(read_one(&mut first).await, Some(6));
    assert_eq!(read_one(&mut second).await, Some(6));
    // The first leaves; the second stays served, a third joins.
    drop(first);
    wait_until("one left", || {
        server.peers().iter().filter(|p| p.active).count() == 1
    })
    .await;
    let mut third = tokio::net::TcpStream::connect(sa).await.unwrap();
    wait_until("two again", || {
        server.peers().iter().filter(|p| p.active).count() == 2
    })
    .await;
    send(&server, hdr(1, 1), attitude(9)).await;
    assert_eq!(read_one(&mut second).await, Some(9));
    assert_eq!(read_one(&mut third).await, Some(9));
    let peers = server.peers();
    assert_eq!(peers.len(), 3);
    assert!(
        peers[0].rejected >= 1 && peers[1].rejected == 0,
        "{peers:?}"
    );
    assert_eq!(
        peers.iter().map(|p| p.frames_in).collect::<Vec<_>>(),
        [2, 1, 0]
    );
    let stats = server.close().await;
    assert_eq!(stats.reconnects, 2, "clients after the first");
    assert_eq!(stats.rejected_clients, 0);
}

/// A pseudo-terminal pair: the link opens the slave path, the test talks on the master.
#[cfg(target_os = "linux")]
mod pty {
    use std::fs::File;
    use std::os::fd::FromRawFd;

    pub struct Pty {
        pub master: File,
        pub _slave: File,
        pub path: String,
    }

    pub fn open() -> Pty {
        let (mut m, mut s) = (0, 0);
        // SAFETY: openpty writes two fds into the given ints; null name/termios/winsize are
        // allowed.
        let rc = unsafe {
            libc::openpty(
                &mut m,
                &mut s,
                std::ptr::null_mut(),
                std::ptr::null(),
                std::ptr::null(),
            )
        };
        assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
        let path = std::fs::read_link(format!("/proc/self/fd/{s}"))
            .unwrap()
            .to_string_lossy()
            .into_owned();
        // SAFETY: both fds were just returned by openpty and are owned here only.
        let (master, slave) = unsafe { (File::from_raw_fd(m), File::from_raw_fd(s)) };
        Pty {
            master,
            _slave: slave,
            path,
        }
    }
}

#[cfg(target_os = "linux")]
#[tokio::test]
async fn serial_over_a_pty() {
    use std::io::{Read, Write};
    let p = pty::open();
    let mut link = transport::open(
        &addr(&format!("serial:{}:57600", p.path)),
        LinkOptions::default(),
    )
    .await
    .unwrap();
    wait_state(&mut link, |s| matches!(s, LinkState::Connected { .. })).await;
    let mut reader = p.master.try_clone().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut d = FrameDecoder::new();
        let mut c = DecodeCounts::default();
        let mut b = [0u8; 512];
        while let Ok(n) = reader.read(&mut b) {
            if n == 0 {
                break;
            }
            let mut out = Vec::new();
            d.decode(&b[..n], false, None, &mut c, &mut out);
            for f in out {
                if tx.send(f).is_err() {
                    return;
                }
            }
        }
    });
    let mut master = p.master;
    let mut bytes = b"noise\xfe\x03".to_vec();
    for k in 0..10 {
        bytes.extend(frame(&attitude(k), k as u8, None));
    }
    master.write_all(&bytes).unwrap();
    for k in 0..10 {
        let m = recv_match(&mut link, |_| true).await;
        assert_eq!(time_of(&m.message), Some(k));
    }
    for k in 100..105 {
        send(&link, hdr(1, 1), attitude(k)).await;
    }
    // Wait off the runtime thread (the link task runs on it).
    let got = tokio::task::spawn_blocking(move || {
        (0..5)
            .map(|_| rx.recv_timeout(T).map(|f| time_of(&f.message).unwrap()))
            .collect::<Result<Vec<u32>, _>>()
    })
    .await
    .unwrap()
    .unwrap_or_else(|e| panic!("frames on the master side: {e}; {:?}", link.stats()));
    assert_eq!(got, vec![100, 101, 102, 103, 104]);
    let stats = link.close().await;
    assert_eq!(
        (stats.frames_in, stats.frames_out, stats.bad_frame),
        (10, 5, 1)
    );
}

fn key(b: u8) -> SigningKey {
    SigningKey::from_bytes([b; 32])
}

/// The signing matrix, both directions, on udpin and udpout links: a raw socket with a
/// test-side signer plays the other end.
#[tokio::test]
async fn signing_matrix() {
    for link_addr in ["udpin:127.0.0.1:0", "udpout:PEER"] {
        let peer = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let a = link_addr.replace("PEER", &peer.local_addr().unwrap().to_string());
        let opts = LinkOptions {
            signing: Some(SigningSetup::strict(key(1), 7)),
            ..LinkOptions::default()
        };
        let mut link = transport::open(&addr(&a), opts).await.unwrap();
        let to = link.local_addr.unwrap();
        let mut right = Signer::new(SigningSetup::strict(key(1), 2));
        let mut wrong = Signer::new(SigningSetup::strict(key(9), 2));
        // Peer → link.
        let good = frame(&attitude(1), 0, Some(&mut right));
        let good2 = frame(&attitude(2), 1, Some(&mut right));
        let forged = frame(&attitude(66), 2, Some(&mut wrong));
        let unsigned = frame(&attitude(67), 3, None);
        let mut tampered = frame(&attitude(68), 4, Some(&mut right));
        tampered[12] ^= 0x40; // payload bit flipped, CRC recomputed: only the signature can tell
        let crc_end = tampered.len() - 13;
        let crc = mavlink::calculate_crc(&tampered[1..crc_end - 2], 39);
        tampered[crc_end - 2..crc_end].copy_from_slice(&crc.to_le_bytes());
        for d in [&good, &forged, &unsigned, &good, &tampered, &good2, &good] {
            peer.send_to(d, to).await.unwrap();
        }
        let m1 = recv_match(&mut link, |_| true).await;
        let m2 = recv_match(&mut link, |_| true).await;
        assert_eq!(
            (time_of(&m1.message), time_of(&m2.message)),
            (Some(1), Some(2)),
            "{a}"
        );
        assert!(m1.signed && m2.signed);
        wait_until("counted", || {
            let s = link.stats();
            s.replayed == 2 && s.bad_signature == 2 && s.unsigned_rejected == 1
        })
        .await;
        // Link → peer (udpin replies to the last accepted sender: the peer): signed with the
        // link's key and link id, verified by the peer.
        send(&link, hdr(1, 1), attitude(3)).await;
        let mut c = DecodeCounts::default();
        let mut verifier = Signer::new(SigningSetup::strict(key(1), 0));
        let got = raw_recv(&peer, Some(&mut verifier), &mut c, |_| true)
            .await
            .expect("a signed frame from the link");
        assert!(got.signed && time_of(&got.message) == Some(3));
        assert_eq!(got.raw[got.raw.len() - 13], 7, "our link id");
        // The same frame again is a replay; with another key it is forged; unverified it is
        // still delivered (signed).
        assert_eq!(verifier.verify(&got.raw, true, 30, 1, 1), Verdict::Replayed);
        let mut other = Signer::new(SigningSetup::strict(key(9), 0));
        assert_eq!(
            other.verify(&got.raw, true, 30, 1, 1),
            Verdict::BadSignature
        );
        let (plain, _) = parse_frames(&got.raw);
        assert!(plain[0].signed);
        let s = link.close().await;
        assert_eq!(s.frames_in, 2, "{a}: {s:?}");
    }
}

/// A link that requires signing learns nothing from an unsigned or wrongly keyed sender (no
/// message, no reply path), and counts each rejection; the other way round, a signed link
/// rejects the unsigned replies of a link without signing.
#[tokio::test]
async fn signed_and_unsigned_links_do_not_talk() {
    let opts = |k: Option<u8>| LinkOptions {
        signing: k.map(|k| SigningSetup::strict(key(k), k)),
        ..LinkOptions::default()
    };
    for kb in [None, Some(2u8)] {
        let a = transport::open(&addr("udpin:127.0.0.1:0"), opts(Some(1)))
            .await
            .unwrap();
        let port = a.local_addr.unwrap().port();
        let b = transport::open(&addr(&format!("udpout:127.0.0.1:{port}")), opts(kb))
            .await
            .unwrap();
        send(&b, hdr(255, 190), heartbeat()).await;
        wait_until("rejected at A", || a.stats().rejected() == 1).await;
        assert_eq!(*a.state.borrow(), LinkState::Connecting, "no reply path");
        let sa = a.close().await;
        assert_eq!(sa.frames_in, 0);
        match kb {
            None => assert_eq!(sa.unsigned_rejected, 1),
            Some(_) => assert_eq!(sa.bad_signature, 1),
        }
        b.close().await;
    }
    // B signs and requires signing; A has no signing: A accepts B's frame (unverified, marked
    // signed) and replies unsigned, which B rejects.
    let mut a = transport::open(&addr("udpin:127.0.0.1:0"), opts(None))
        .await
        .unwrap();
    let port = a.local_addr.unwrap().port();
    let b = transport::open(&addr(&format!("udpout:127.0.0.1:{port}")), opts(Some(1)))
        .await
        .unwrap();
    send(&b, hdr(255, 190), heartbeat()).await;
    assert!(recv_match(&mut a, |_| true).await.signed);
    send(&a, hdr(1, 1), attitude(1)).await;
    wait_until("rejected at B", || b.stats().unsigned_rejected == 1).await;
    assert_eq!(b.close().await.frames_in, 0);
}

#[tokio::test]
async fn garbage_truncated_and_flipped_frames_are_counted() {
    let mut a = transport::open(&addr("udpin:127.0.0.1:0"), LinkOptions::default())
        .await
        .unwrap();
    let to = a.local_addr.unwrap();
    let c = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let good = frame(&attitude(9), 0, None);
    let mut flipped = good.clone();
    flipped[14] ^= 0x08;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let noise: Vec<u8> = (0..600).map(|_| rng.random()).collect();
    let datagrams: Vec<Vec<u8>> = vec![
        b"hello".to_vec(),
        good[..good.len() - 3].to_vec(),
        flipped.clone(),
        noise,
        vec![],
        vec![0xfd; 300],
        [&flipped[..], &good[..]].concat(),
    ];
    for d in &datagrams {
        c.send_to(d, to).await.unwrap();
    }
    c.send_to(&good, to).await.unwrap();
    let m = recv_match(&mut a, |_| true).await;
    assert_eq!(time_of(&m.message), Some(9));
    let m = recv_match(&mut a, |_| true).await;
    assert_eq!(time_of(&m.message), Some(9));
    let s = a.close().await;
    assert_eq!(s.frames_in, 2, "{s:?}");
    // hello, truncated, flipped, noise (≥ 1 region), 0xfd run, flipped-then-good.
    assert!(s.bad_frame + s.bad_crc >= 6, "{s:?}");
    assert!(s.bad_crc >= 2, "two flipped frames: {s:?}");
}

/// Independent check of a delivered frame: rust-mavlink's reader parses the same bytes, with
/// a valid CRC, into the same message.
fn check_with_rust_mavlink(f: &DecodedFrame) {
    let mut r = mavlink::MavlinkReader::new(&f.raw[..]);
    let raw = r
        .read_any_raw_message::<MavMessage>()
        .expect("rust-mavlink accepts the delivered frame");
    let version = if f.raw[0] == 0xFE {
        MavlinkVersion::V1
    } else {
        MavlinkVersion::V2
    };
    let m = MavMessage::parse(version, raw.message_id(), raw.payload()).unwrap();
    assert_eq!(m, f.message);
    assert_eq!(raw.system_id(), f.header.system_id);
}

fn messages(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vec<u8>> {
    (0..n)
        .map(|k| {
            let m = match rng.random_range(0..3) {
                0 => attitude(rng.random()),
                1 => heartbeat(),
                _ => MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                    severity: MavSeverity::MAV_SEVERITY_CRITICAL,
                    text: "WINDSHEAR ESCAPE \u{fd}\u{fe}".into(),
                    id: rng.random(),
                    chunk_seq: rng.random(),
                }),
            };
            let v = if rng.random_bool(0.2) {
                MavlinkVersion::V1
            } else {
                MavlinkVersion::V2
            };
            let h = MavHeader {
                sequence: k as u8,
                ..hdr(1, 1)
            };
            encode_frame(v, &h, &m, None).unwrap()
        })
        .collect()
}

/// Seeded random mutations of valid frames: no panic; every delivered frame is genuine
/// (rust-mavlink agrees); every frame left untouched is delivered, in order, whatever happened
/// to its neighbours — as datagrams and as a stream split at random points.
#[test]
fn property_random_mutations() {
    for seed in 0..2000u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let frames = messages(&mut rng, 8);
        let mut bytes = Vec::new();
        let mut untouched = Vec::new();
        for f in &frames {
            let mut f = f.clone();
            let mutated = rng.random_bool(0.4);
            if mutated {
                match rng.random_range(0..6) {
                    0 => {
                        let i = rng.random_range(0..f.len());
                        f[i] ^= 1 << rng.random_range(0..8);
                    }
                    1 => {
                        let i = rng.random_range(0..f.len());
                        f[i] = rng.random();
                    }
                    2 => f.truncate(rng.random_range(0..f.len())),
                    3 => {
                        let i = rng.random_range(0..f.len());
                        let junk: Vec<u8> =
                            (0..rng.random_range(1..40)).map(|_| rng.random()).collect();
                        f.splice(i..i, junk);
                    }
                    4 => {
                        f.remove(rng.random_range(0..f.len()));
                    }
                    _ => f[1] = f[1].wrapping_add(rng.random_range(1..=255)),
                }
            } else {
                untouched.push(f.clone());
            }
            // Random garbage between frames sometimes, including marker bytes.
            if rng.random_bool(0.3) {
                let junk: Vec<u8> = (0..rng.random_range(1..30))
                    .map(|_| {
                        if rng.random_bool(0.2) {
                            0xFD
                        } else {
                            rng.random()
                        }
                    })
                    .collect();
                bytes.extend(junk);
            }
            bytes.extend(f);
        }
        let check = |got: &[DecodedFrame], how: &str| {
            for f in got {
                check_with_rust_mavlink(f);
            }
            let raws: Vec<&Vec<u8>> = got.iter().map(|f| &f.raw).collect();
            let mut it = raws.iter();
            for u in &untouched {
                assert!(
                    it.any(|r| *r == u),
                    "seed {seed} ({how}): an untouched frame {u:02x?} was not delivered in order; bytes {bytes:02x?}; got {raws:02x?}"
                );
            }
        };
        let (got, counts) = parse_frames(&bytes);
        check(&got, "datagram");
        assert_eq!(counts.frames as usize, got.len());
        // As a stream in random pieces, then the end.
        let mut d = FrameDecoder::new();
        let mut c = DecodeCounts::default();
        let mut out = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let n = rng.random_range(1..64).min(bytes.len() - i);
            d.decode(&bytes[i..i + n], false, None, &mut c, &mut out);
            i += n;
        }
        d.decode(&[], true, None, &mut c, &mut out);
        check(&out, "stream");
    }
}

/// Pure random bytes never panic and never deliver a frame rust-mavlink would reject.
#[test]
fn random_bytes_are_harmless() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut delivered = 0;
    for _ in 0..2000 {
        let n = rng.random_range(0..600);
        let bytes: Vec<u8> = (0..n)
            .map(|_| match rng.random_range(0..8) {
                0 => 0xFD,
                1 => 0xFE,
                _ => rng.random(),
            })
            .collect();
        let (got, c) = parse_frames(&bytes);
        for f in &got {
            check_with_rust_mavlink(f);
        }
        delivered += got.len();
        assert!(n == 0 || c.rejected() + c.frames > 0);
    }
    assert!(delivered < 5, "random bytes made {delivered} frames");
}

#[tokio::test]
async fn dropping_the_handle_ends_the_task_and_flushes_the_tlog() {
    let dir = crate::util::temp_dir("link-tlog");
    let path = dir.join("l.tlog");
    let mut a = transport::open(
        &addr("udpin:127.0.0.1:0"),
        LinkOptions {
            tlog: Some(path.clone()),
            ..LinkOptions::default()
        },
    )
    .await
    .unwrap();
    let to = a.local_addr.unwrap();
    let c = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    c.send_to(&frame(&heartbeat(), 0, None), to).await.unwrap();
    recv_match(&mut a, |_| true).await;
    send(&a, hdr(1, 1), attitude(5)).await;
    let mut cc = DecodeCounts::default();
    raw_recv(&c, None, &mut cc, |_| true).await.unwrap();
    let mut state = a.state.clone();
    let task = a.task;
    drop(a.incoming);
    tokio::time::timeout(T, task).await.unwrap().unwrap();
    assert_eq!(*state.borrow_and_update(), LinkState::Closed);
    let recs: Vec<_> = shearguard::link::TlogReader::open(&path)
        .unwrap()
        .records()
        .map(Result::unwrap)
        .collect();
    assert_eq!(recs.len(), 2);
    assert_eq!(
        (recs[0].link(), recs[1].link()),
        (0, 3),
        "received, then sent"
    );
    assert!(matches!(recs[0].frame.message, MavMessage::HEARTBEAT(_)));
    assert_eq!(time_of(&recs[1].frame.message), Some(5));
}

#[test]
fn routing_bench_forwards_every_frame_to_the_right_peers_only() {
    use shearguard::bench::routing::{RoutingOptions, routing};
    let b = routing(&RoutingOptions {
        rate_hz: 500.0,
        seconds: 0.4,
        broadcast_every: 4,
        slice_s: 0.1,
        bystander: true,
    })
    .unwrap();
    for (name, p) in [("direct", &b.direct), ("routed", &b.routed)] {
        // 2 slices of 50 frames per path; every 4th frame of the run is a broadcast.
        assert_eq!(p.sent, 200, "{name}");
        assert_eq!(p.sent_broadcast, 50, "{name}");
        assert_eq!((p.received, p.lost, p.duplicates), (200, 0, 0), "{name}");
        // Direct frames came from the sender's socket, routed ones from the hub's link 1.
        assert_eq!(p.wrong_source, 0, "{name}");
        assert!(p.p50_us.is_finite() && p.max_us >= p.p99_us, "{name}");
    }
    // Nothing of the benchmark came back to the sender; the receivers' HEARTBEATs (broadcast)
    // did reach it through the hub.
    assert_eq!(b.sender_got_back, 0);
    assert!(b.sender_heartbeats > 0);
    // The bystander (another system on the receiver's link) got every routed broadcast and
    // none of the frames addressed to the receiver; the hub's consumer got the broadcasts too.
    assert_eq!((b.bystander_addressed, b.bystander_broadcast), (0, 50));
    assert_eq!(b.local_delivered, 50);
    assert_eq!(b.hub.hub.forward_dropped, 0);
    // Link 1 sent the routed frames: 150 addressed + 50 broadcasts to two peers.
    let l1 = &b.hub.links[1];
    assert!(l1.stats.forwarded_out >= 200, "{:?}", l1.stats);
    let to_receiver = l1
        .peers
        .iter()
        .map(|p| p.frames_out)
        .max()
        .unwrap_or_default();
    assert!(to_receiver >= 200, "{:?}", l1.peers);
}
