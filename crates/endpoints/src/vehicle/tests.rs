//! Loopback test of the UDP endpoint: OS-chosen ports, no fixed sleeps (every wait is a
//! timeout on a received message).

use super::*;
use shearguard_link::dialect::{
    HEARTBEAT_DATA, MavAutopilot, MavModeFlag, MavState, MavType, RC_CHANNELS_OVERRIDE_DATA,
};
use std::time::Duration;
use tokio::net::UdpSocket;

async fn recv_until(
    sock: &UdpSocket,
    mut want: impl FnMut(&MavMessage) -> bool,
    limit: Duration,
) -> Option<MavMessage> {
    let mut buf = vec![0u8; 65_536];
    let mut c = LinkCounters::default();
    tokio::time::timeout(limit, async {
        loop {
            let (n, _) = sock.recv_from(&mut buf).await.ok()?;
            for (h, m, _) in parse_datagram(&buf[..n], &mut c) {
                assert_eq!((h.system_id, h.component_id), (1, 1));
                if want(&m) {
                    return Some(m);
                }
            }
        }
    })
    .await
    .ok()
    .flatten()
}

async fn send(sock: &UdpSocket, to: SocketAddr, m: &MavMessage) {
    let h = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let mut buf = Vec::new();
    mavlink::write_v2_msg(&mut buf, h, m).unwrap();
    sock.send_to(&buf, to).await.unwrap();
}

#[tokio::test]
async fn udp_stream_and_rc_override() {
    let scenario = shearguard_core::scenario::load("paper-nominal").unwrap();
    let core = VehicleCore::new(
        &scenario,
        shearguard_guidance::control::build("hold").unwrap(),
        ChannelMap::default(),
    );
    let opts = VehicleOptions::new(parse_link("udpin:127.0.0.1:0").unwrap());
    let v = Vehicle::bind(core, opts).await.unwrap();
    let addr = v.local_addr().unwrap();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(v.run_until(async {
        let _ = stop_rx.await;
    }));
    let client = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    // Garbage first: counted and dropped, never fatal.
    client.send_to(b"\xfd\x01garbage", addr).await.unwrap();
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    send(&client, addr, &hb).await;
    let t = Duration::from_secs(5);
    let h = recv_until(&client, |m| matches!(m, MavMessage::HEARTBEAT(_)), t).await;
    assert!(matches!(h, Some(MavMessage::HEARTBEAT(ref d))
        if d.mavtype == MavType::MAV_TYPE_FIXED_WING
            && d.autopilot == MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA));
    assert!(
        recv_until(&client, |m| matches!(m, MavMessage::ATTITUDE(_)), t)
            .await
            .is_some()
    );
    let gpi = recv_until(
        &client,
        |m| matches!(m, MavMessage::GLOBAL_POSITION_INT(_)),
        t,
    )
    .await;
    assert!(
        matches!(gpi, Some(MavMessage::GLOBAL_POSITION_INT(ref g)) if g.relative_alt > 300_000)
    );
    let before = recv_until(&client, |m| matches!(m, MavMessage::VFR_HUD(_)), t).await;
    let Some(MavMessage::VFR_HUD(before)) = before else {
        panic!("no VFR_HUD")
    };
    assert!(before.throttle < 90, "trim throttle {}", before.throttle);
    let rc = RC_CHANNELS_OVERRIDE_DATA {
        target_system: 1,
        target_component: 1,
        chan3_raw: 2000,
        ..Default::default()
    };
    let rc = MavMessage::RC_CHANNELS_OVERRIDE(rc);
    // Keep the override fresh while waiting for its effect.
    let risen = tokio::time::timeout(t, async {
        loop {
            send(&client, addr, &rc).await;
            if let Some(MavMessage::VFR_HUD(v)) = recv_until(
                &client,
                |m| matches!(m, MavMessage::VFR_HUD(_)),
                Duration::from_millis(300),
            )
            .await
                && v.throttle >= 99
            {
                return v.throttle;
            }
        }
    })
    .await;
    assert!(risen.is_ok(), "VFR_HUD throttle did not rise");
    stop_tx.send(()).unwrap();
    let summary = task.await.unwrap().unwrap();
    assert!(summary.link.bad_frame >= 1, "{summary:?}");
    assert!(summary.input.commands >= 1);
    assert!(!summary.finished);
}

#[test]
fn link_strings() {
    let l = parse_link("udpin:127.0.0.1:14550").unwrap();
    assert_eq!(l.to_string(), "udpin:127.0.0.1:14550");
    let l = parse_link("udpin:localhost:14551").unwrap();
    assert_eq!(l.to_string(), "udpin:127.0.0.1:14551");
    for good in [
        "udpout:127.0.0.1:1",
        "tcpin:0.0.0.0:5760",
        "tcpout:localhost:5760",
        "serial:/dev/ttyUSB0:57600",
    ] {
        assert_eq!(parse_link(good).unwrap().to_string(), good);
    }
    for bad in [
        "",
        "udp:1.2.3.4:5",
        "udpin:nohost",
        "udpin:127.0.0.1:99999",
        "udpout:1.2.3.4:0",
    ] {
        let e = parse_link(bad).unwrap_err().to_string();
        assert!(e.contains("bad --link"), "{bad}: {e}");
    }
}

#[test]
fn garbage_is_counted() {
    let mut c = LinkCounters::default();
    assert!(parse_datagram(b"hello world", &mut c).is_empty());
    assert!(parse_datagram(&[], &mut c).is_empty());
    assert_eq!(c.bad_datagrams, 2);
}
