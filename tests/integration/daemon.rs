//! The advisory daemon: the service loop on in-memory channels (paused clock: stale telemetry,
//! shutdown, heartbeat and stream requests), its input path under garbage and out-of-range
//! values (property test), the closed loop over MAVLink against the in-process flight, the
//! `daemon` binary under a fake systemd (READY / WATCHDOG / STOPPING, SIGTERM), bad configs,
//! the demo, and the systemd unit (`systemd-analyze`).

use crate::util::{self, exits_2, ok, s, scenario, temp_dir};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearguard::daemon::config::Config;
use shearguard::daemon::guidance::Guidance;
use shearguard::daemon::notify::Notifier;
use shearguard::daemon::service::{self, Pipeline, ServiceEnd, ServiceIo, ServiceStats};
use shearguard::demo::{self, LoopOptions};
use shearguard::episode::{self, WarningMode};
use shearguard::link::dialect::{MavSeverity, MavType};
use shearguard::link::{MavHeader, MavMessage, vehicle_header};
use shearguard::sim::Outcome;
use shearguard::vehicle::{ChannelMap, VehicleCore};
use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;
use tokio::sync::{mpsc, oneshot};
use tokio::time::Instant;

/// Daemon configuration on a dummy link (the loop tests use channels), with the scenario's
/// detector thresholds.
fn config(extra: &str, sc: &shearguard::scenario::Scenario) -> Config {
    Config::from_toml(
        &format!(
            "[link]\naddress = \"udpin:127.0.0.1:1\"\n{extra}\n{}",
            demo::detector_toml(&sc.detector)
        ),
        Path::new("<test>"),
    )
    .unwrap()
}

fn command_toml(stream: &str) -> String {
    format!(
        "{stream}\n[guidance]\nmode = \"command\"\n[command]\noutput = \"rc-override\"\nmodes = [\"MANUAL\"]\n"
    )
}

/// What the fake vehicle saw from the loop: (virtual time s, message).
type Outputs = Vec<(f64, MavMessage)>;

/// Fly paper-severe's vehicle core against `service::run` on channels, on the paused clock:
/// the vehicle's telemetry goes in until `feed_until_s` (simulated = virtual time), the loop's
/// commands are applied; after `stop_at_s` the shutdown future resolves. Returns the outputs
/// and the loop's statistics.
async fn fly_on_channels(
    cfg: Config,
    feed_until_s: f64,
    stop_at_s: f64,
    notifier: &Notifier,
    on_tick: &mut dyn FnMut(),
) -> (Outputs, ServiceStats, f64) {
    let sc = scenario("paper-severe");
    let mut core = VehicleCore::new(
        &sc,
        shearguard::control::build("hold").unwrap(),
        ChannelMap::default(),
    );
    let (in_tx, in_rx) = mpsc::channel::<(MavHeader, MavMessage)>(8192);
    let (out_tx, mut out_rx) = mpsc::channel(8192);
    let (stop_tx, stop_rx) = oneshot::channel::<()>();
    let io = ServiceIo {
        incoming: in_rx,
        outgoing: out_tx,
        state: None,
    };
    let pipeline = Pipeline::new(Guidance::new(cfg));
    let loop_fut = service::run(pipeline, io, notifier, async {
        let _ = stop_rx.await;
    });
    let t0 = Instant::now();
    let vehicle = async move {
        let mut out = Vec::new();
        let mut last_fed = 0.0;
        let mut stop_tx = Some(stop_tx);
        let mut tick = tokio::time::interval(Duration::from_millis(10));
        for m in core.initial_telemetry() {
            in_tx.send((vehicle_header(0), m)).await.unwrap();
        }
        loop {
            tokio::select! {
                biased;
                m = out_rx.recv() => {
                    let Some((h, m)) = m else { break };
                    let now = t0.elapsed().as_secs_f64();
                    // The endpoint's answers (PARAM_VALUE, COMMAND_ACK) go back to the loop.
                    for r in core.handle(&h, &m, now) {
                        in_tx.send((vehicle_header(0), r)).await.unwrap();
                    }
                    out.push((now, m));
                }
                _ = tick.tick() => {
                    on_tick();
                    let now = t0.elapsed().as_secs_f64();
                    if now < feed_until_s && !core.finished() {
                        while core.t_s() + 0.005 < now {
                            for m in core.step(now) {
                                in_tx.send((vehicle_header(0), m)).await.unwrap();
                                last_fed = now;
                            }
                        }
                    }
                    if now >= stop_at_s && let Some(s) = stop_tx.take() {
                        let _ = s.send(());
                    }
                }
            }
        }
        (out, last_fed)
    };
    let (stats, (out, last_fed)) = tokio::join!(loop_fut, vehicle);
    (out, stats, last_fed)
}

/// Guidance on the configuration's RC conventions (a pipeline alone has no autopilot to ask).
fn stated(mut g: Guidance) -> Guidance {
    g.assume_config_conventions();
    assert!(g.conventions().is_some());
    g
}

fn is_command(m: &MavMessage) -> bool {
    matches!(m, MavMessage::RC_CHANNELS_OVERRIDE(d) if d.chan3_raw != 0)
}

fn is_release(m: &MavMessage) -> bool {
    matches!(m, MavMessage::RC_CHANNELS_OVERRIDE(d)
        if (d.chan1_raw, d.chan2_raw, d.chan3_raw, d.chan4_raw) == (0, 0, 0, 0))
}

fn text(m: &MavMessage) -> Option<(MavSeverity, String)> {
    match m {
        MavMessage::STATUSTEXT(d) => Some((d.severity, d.text.to_str().unwrap_or("").to_string())),
        _ => None,
    }
}

#[tokio::test(start_paused = true)]
async fn stale_telemetry_stops_commands_within_half_a_second() {
    let sc = scenario("paper-severe");
    let cfg = config(&command_toml("stream_rate_hz = 0"), &sc);
    // The escape starts about 12.7 s in; the telemetry stops at 16 s.
    let (out, stats, last_fed) =
        fly_on_channels(cfg, 16.0, 19.0, &Notifier::disabled(), &mut || {}).await;
    let commands: Vec<f64> = out
        .iter()
        .filter(|(_, m)| is_command(m))
        .map(|(t, _)| *t)
        .collect();
    assert!(commands.len() > 20, "commands flowed: {}", commands.len());
    let last_command = *commands.last().unwrap();
    assert!(
        last_command - last_fed <= 0.5 + 1e-6,
        "last command {last_command:.3} s, last telemetry {last_fed:.3} s"
    );
    assert!(
        last_command > last_fed,
        "the loop ticked on after the telemetry stopped"
    );
    // The RC override is handed back and a degraded advisory raised, once, right after.
    let release = out
        .iter()
        .find(|(t, m)| *t > last_fed && is_release(m))
        .expect("a release");
    assert!(
        release.0 - last_fed <= 0.6 + 1e-6,
        "released at {:.3}",
        release.0
    );
    let degraded: Vec<_> = out
        .iter()
        .filter(|(t, _)| *t > last_fed)
        .filter_map(|(t, m)| text(m).map(|x| (*t, x)))
        .filter(|(_, (sev, s))| {
            *sev == MavSeverity::MAV_SEVERITY_ERROR
                && s.starts_with("WS GUIDANCE UNAVAILABLE: STALE")
        })
        .collect();
    assert_eq!(degraded.len(), 1, "{degraded:?}");
    assert!(degraded[0].0 - last_fed <= 0.6 + 1e-6);
    // It kept ticking on the interval (10 Hz) while the telemetry was gone.
    assert!(stats.interval_ticks >= 25, "{stats:?}");
    assert_eq!(stats.end, Some(ServiceEnd::Shutdown));
    assert_eq!(stats.deadline_misses, 0);
}

#[tokio::test(start_paused = true)]
async fn shutdown_releases_the_override_and_says_so() {
    let sc = scenario("paper-severe");
    let cfg = config(&command_toml("stream_rate_hz = 10"), &sc);
    let dir = temp_dir("notify");
    let sock_path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_nonblocking(true).unwrap();
    let notifier = Notifier::to_path(&sock_path, Some(Duration::from_secs(2)));
    let mut got = Vec::new();
    let mut buf = [0u8; 512];
    let mut drain = || {
        while let Ok(k) = sock.recv(&mut buf) {
            got.push(String::from_utf8_lossy(&buf[..k]).into_owned());
        }
    };
    let (out, stats, _) = fly_on_channels(cfg, 30.0, 15.0, &notifier, &mut drain).await;
    drain();
    assert_eq!(stats.end, Some(ServiceEnd::Shutdown));
    // In the escape at 15 s: commands, then at the shutdown the release and a WARNING.
    let n = out.len();
    // The release, the WARNING, then the release repeated (this endpoint sends no RC_CHANNELS
    // to confirm it by: five sends in all, 50 ms apart; `daemon::handback`).
    let tail: Vec<&MavMessage> = out[n.saturating_sub(7)..].iter().map(|(_, m)| m).collect();
    assert!(out.iter().any(|(_, m)| is_command(m)));
    let rel = tail.iter().position(|m| is_release(m)).expect("released");
    let warn = tail
        .iter()
        .position(|m| {
            text(m).is_some_and(|(sev, t)| {
                sev == MavSeverity::MAV_SEVERITY_WARNING && t.starts_with("WS GUIDANCE OFF")
            })
        })
        .expect("a 'guidance off' warning");
    assert!(rel < warn, "{tail:?}");
    assert_eq!(
        tail.iter().filter(|m| is_release(m)).count() as u32,
        shearguard::daemon::handback::UNCONFIRMABLE_REPEATS,
        "{tail:?}"
    );
    assert_eq!(
        stats.releases_sent,
        u64::from(shearguard::daemon::handback::UNCONFIRMABLE_REPEATS)
    );
    assert_eq!(stats.handbacks_unconfirmed, 1);
    // systemd heard STATUS lines, watchdog pings (every second of the 15) and STOPPING last.
    let pings = got.iter().filter(|g| *g == "WATCHDOG=1").count();
    assert!((14..=16).contains(&pings), "{pings} pings in 15 s at 1 Hz");
    assert_eq!(pings as u64, stats.watchdog_pings);
    assert_eq!(notifier.counts().1, 0, "no notification lost");
    assert!(
        got.last()
            .unwrap()
            .starts_with("STOPPING=1\nSTATUS=stopping"),
        "{got:?}"
    );
    assert!(
        got.iter()
            .any(|g| g.starts_with("STATUS=guidance WINDSHEAR ESCAPE"))
    );
    // Our HEARTBEAT: every field explicit; the stream requests at start.
    let hb = out
        .iter()
        .find_map(|(_, m)| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .expect("a heartbeat");
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
    assert!(hb.base_mode.is_empty());
    assert_eq!(hb.custom_mode, 0);
    let requests: Vec<(u32, f32)> = out
        .iter()
        .filter_map(|(_, m)| match m {
            MavMessage::COMMAND_LONG(c) => Some((c.param1 as u32, c.param2)),
            _ => None,
        })
        .collect();
    assert_eq!(
        requests,
        // The guidance inputs and RC_CHANNELS at 10 Hz, EXTENDED_SYS_STATE at 2 Hz (asked
        // once: the streams hold their rate here, so none is asked again).
        [
            (30, 100_000.0),
            (74, 100_000.0),
            (33, 100_000.0),
            (11020, 100_000.0),
            (168, 100_000.0),
            (65, 100_000.0),
            (245, 500_000.0)
        ],
        "SET_MESSAGE_INTERVAL at 10 Hz for the inputs"
    );
    // The vehicle honoured them: every tick came from a complete set.
    assert!(
        stats.telemetry_ticks > 100 && stats.interval_ticks <= 2,
        "{stats:?}"
    );
}

/// Telemetry the way the vehicle sends it, for the property test.
fn valid_stream(sc: &shearguard::scenario::Scenario, seconds: f64) -> Vec<(f64, MavMessage)> {
    let mut core = VehicleCore::new(
        sc,
        shearguard::control::build("procedure").unwrap(),
        ChannelMap::default(),
    );
    let mut out: Vec<(f64, MavMessage)> = core
        .initial_telemetry()
        .into_iter()
        .map(|m| (0.0, m))
        .collect();
    while core.t_s() < seconds && !core.finished() {
        let t = core.t_s();
        out.extend(core.step(t).into_iter().map(|m| (t, m)));
    }
    out
}

/// A copy of `m` with one value made non-finite or absurd (`how` picks which), if it is a
/// guidance input.
fn corrupt(m: &MavMessage, how: u32) -> Option<MavMessage> {
    let bad = match how % 4 {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => -1e9,
        _ => 1e6,
    };
    let mut m = m.clone();
    match &mut m {
        MavMessage::ATTITUDE(d) => match how % 3 {
            0 => d.roll = bad,
            1 => d.pitch = bad,
            _ => d.pitchspeed = bad,
        },
        MavMessage::VFR_HUD(d) => match how % 2 {
            0 => d.airspeed = bad,
            _ => d.climb = bad,
        },
        MavMessage::AOA_SSA(d) => d.AOA = bad,
        MavMessage::GLOBAL_POSITION_INT(d) => {
            d.relative_alt = i32::MIN;
            d.alt = i32::MAX;
        }
        _ => return None,
    }
    Some(m)
}

#[test]
fn garbage_and_out_of_range_telemetry_never_command() {
    let sc = scenario("paper-severe");
    let cfg = config(&command_toml("stream_rate_hz = 0"), &sc);
    // Positive control: the clean stream does command (so the checks below can fail).
    let stream = valid_stream(&sc, 20.0);
    let mut p = Pipeline::new(stated(Guidance::new(cfg.clone())));
    let mut commands = 0;
    for (t, m) in &stream {
        if p.ingest(&vehicle_header(0), m, *t) {
            commands += usize::from(p.tick(*t).command.is_some());
        }
    }
    assert!(commands > 30, "the clean stream commands: {commands}");
    let autopilot = vehicle_header(0);
    let inputs = ["ATTITUDE", "VFR_HUD", "AOA_SSA", "GLOBAL_POSITION_INT"];
    for case in 0..48u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(case);
        let mut p = Pipeline::new(stated(Guidance::new(cfg.clone())));
        // One guidance input is always corrupted; the rest pass unchanged, interleaved with
        // garbage datagrams, frames of other senders and random payloads of every id.
        let victim = inputs[(case % 4) as usize];
        let mut next_tick = 0.0;
        for (t, m) in &stream {
            let name = mavlink::Message::message_name(m);
            let m = if name == victim {
                corrupt(m, rng.random()).unwrap()
            } else {
                m.clone()
            };
            if rng.random_bool(0.05) {
                let n = rng.random_range(0..300);
                let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                for f in shearguard::link::framing::parse_frames(&bytes).0 {
                    p.ingest(&f.header, &f.message, *t);
                }
                // A random payload decoded as a random telemetry id, from the autopilot.
                let id = [30u32, 74, 33, 11020, 168, 0, 1][rng.random_range(0..7)];
                let payload: Vec<u8> = (0..rng.random_range(0..60)).map(|_| rng.random()).collect();
                if let Ok(r) = <MavMessage as mavlink::Message>::parse(
                    mavlink::MavlinkVersion::V2,
                    id,
                    &payload,
                ) && mavlink::Message::message_name(&r) != victim
                    && !inputs.contains(&mavlink::Message::message_name(&r))
                {
                    p.ingest(&autopilot, &r, *t);
                }
            }
            if rng.random_bool(0.02) {
                let other = MavHeader {
                    system_id: 7,
                    component_id: 1,
                    sequence: 0,
                };
                p.ingest(&other, &m, *t);
            }
            let complete = p.ingest(&autopilot, &m, *t);
            if complete || *t >= next_tick {
                next_tick = t + 0.1;
                let o = p.tick(*t);
                assert!(
                    o.command.is_none(),
                    "case {case}: a command with {victim} corrupted at t = {t}: {:?}",
                    o.command
                );
                for a in &o.advisories {
                    if let MavMessage::NAMED_VALUE_FLOAT(d) = a {
                        assert!(d.value.is_finite(), "case {case}: {d:?}");
                    }
                }
            }
        }
        assert!(p.counters.rejected > 100, "case {case}: {:?}", p.counters);
    }
}

#[test]
fn random_valid_values_give_bounded_commands() {
    // Every in-range value is legal: then any command must stay within the PWM map.
    let sc = scenario("paper-severe");
    let cfg = config(&command_toml("stream_rate_hz = 0"), &sc);
    let stream = valid_stream(&sc, 20.0);
    for case in 0..16u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + case);
        let mut p = Pipeline::new(stated(Guidance::new(cfg.clone())));
        for (t, m) in &stream {
            let mut m = m.clone();
            if let MavMessage::ATTITUDE(d) = &mut m
                && rng.random_bool(0.3)
            {
                d.pitch = rng.random_range(-1.5..1.5);
                d.roll = rng.random_range(-3.1..3.1);
                d.pitchspeed = rng.random_range(-30.0..30.0);
            }
            if let MavMessage::AOA_SSA(d) = &mut m
                && rng.random_bool(0.3)
            {
                d.AOA = rng.random_range(-89.0..89.0);
            }
            if p.ingest(&vehicle_header(0), &m, *t)
                && let Some(MavMessage::RC_CHANNELS_OVERRIDE(c)) = p.tick(*t).command
            {
                for v in [c.chan1_raw, c.chan2_raw, c.chan3_raw, c.chan4_raw] {
                    assert!((1000..=2000).contains(&v), "case {case}: {c:?}");
                }
                assert_eq!(c.chan5_raw, u16::MAX, "unmapped channels left alone");
            }
        }
    }
}

/// The daemon commanding the FAA/Boeing procedure over MAVLink against the same procedure
/// flown in-process, on paper-severe with the detector's warning (see [`closed_loop_matches`]
/// for what is checked). Measured: 355.8 m minimum height over MAVLink against 365.9 m
/// in-process, warning 12.6 s against 12.3 s.
#[test]
fn closed_loop_over_mavlink_matches_the_in_process_flight() {
    closed_loop_matches("procedure");
}

/// The daemon's paper-protocol detector policy (AR-PPO trained to take over at 10 s + U(0, 4) s)
/// through the same loop, as `onnx:` flies it on both sides: under the run-time assurance
/// monitor (the daemon's default `[guidance] rta = "on"`, and `onnx:PATH` in-process).
/// Measured: 321.4 m over MAVLink against 345.5 m in-process (24.1 m lower, inside the 25 m
/// tolerance), warning 12.6 s against 12.3 s.
#[test]
fn detector_policy_closed_loop_over_mavlink_matches_the_in_process_flight() {
    if crate::onnx::runtime_or_skip("detector_policy_closed_loop") {
        closed_loop_matches("onnx:policies/ar-ppo-detector.onnx");
    }
}

/// The paper-protocol AR-PPO policy (take-over at exactly 10 s) under the monitor on both
/// sides. Measured: it survives over MAVLink, 326.8 m against 348.4 m in-process, warning
/// 12.6 s against 12.3 s: the α protection keeps it off the stall that the bare policy meets
/// (next test).
#[test]
fn policy_closed_loop_over_mavlink_matches_the_in_process_flight() {
    if crate::onnx::runtime_or_skip("policy_closed_loop") {
        closed_loop_matches("onnx:policies/ar-ppo.onnx");
    }
}

/// An expert guidance law (Zhao & Bryson's velocity hold, the gains chosen on ops-train
/// validation draws) as the daemon's `[guidance] controller`, under the daemon's monitor, against
/// `rta:` the same law in-process: the daemon flies any controller spec a campaign accepts.
/// Measured: it survives paper-severe over MAVLink at 300.6 m minimum height against 323.4 m
/// in-process (22.8 m lower, inside the 25 m tolerance), warning 12.6 s against 12.3 s.
#[test]
fn guidance_law_closed_loop_over_mavlink_matches_the_in_process_flight() {
    closed_loop_matches("rta:zhao-bryson:6:0.85");
}

/// The same policy bare (`onnx-bare:` in-process, `[guidance] rta = "off"` in the daemon).
/// Ignored because it fails, and that is a finding (policies/REPORT.md): in-process with the
/// detector's warning the bare policy survives paper-severe with α peaking at 14.81° (0.19°
/// from the 15° stall rule); over MAVLink (the warning 0.3 s later, the airspeed rate a
/// filtered difference of VFR_HUD) it stalls. Run with `cargo test --release --test
/// integration -- --ignored bare_policy_closed_loop`.
#[test]
#[ignore = "the bare paper-protocol policy stalls over MAVLink (0.19 deg alpha margin in-process); see the doc comment"]
fn bare_policy_closed_loop_over_mavlink_matches_the_in_process_flight() {
    closed_loop_matches("onnx-bare:policies/ar-ppo.onnx");
}

/// Fly `spec` on paper-severe through the daemon over MAVLink (the vehicle simulating the
/// aircraft, the detector's warning, not in real time) and in-process, and check: the same
/// outcome, and both survive; the minimum height over MAVLink within 25 m of the in-process
/// one and the warning within 1 s (the daemon's detector sees the F-factor from the 10 Hz WIND
/// estimate and inputs up to one period old); the whole 40 s flown; more than 200 commands and
/// more than 200 RC_CHANNELS_OVERRIDE received by the vehicle; no missed 10 Hz deadline.
/// `onnx-bare:PATH` is flown by the daemon as `onnx:PATH` with `[guidance] rta = "off"`.
fn closed_loop_matches(spec: &str) {
    let sc = scenario("paper-severe");
    {
        let spec = spec.to_string();
        let daemon_toml = match spec.strip_prefix("onnx-bare:") {
            Some(path) => demo::demo_daemon_toml(&format!("onnx:{path}"), None, &sc).replacen(
                "[guidance]\n",
                "[guidance]\nrta = \"off\"\n",
                1,
            ),
            None => demo::demo_daemon_toml(&spec, None, &sc),
        };
        let lo = LoopOptions {
            daemon_toml,
            tlog: None,
            realtime: false,
            grace_s: 10.0,
        };
        let mut seen = Vec::new();
        let flown = demo::fly_over_mavlink(&sc, &lo, &mut |a| seen.push(a.clone())).unwrap();
        let mut c = shearguard::control::build_for(&spec, &sc).unwrap();
        let reference = episode::fly(&sc, c.as_mut(), WarningMode::Detector, None);
        let min = |h: &mut dyn Iterator<Item = f64>| h.fold(f64::INFINITY, f64::min);
        let h_loop = min(&mut flown.rows.iter().map(|s| s.height_m));
        let h_ref = min(&mut reference.episode.rows.iter().map(|r| r.snapshot.height_m));
        let warning = seen
            .iter()
            .find(|a| a.severity == "CRITICAL")
            .expect("a CRITICAL advisory")
            .t_s;
        eprintln!(
            "{spec}: over MAVLink {:?}, min height {h_loop:.1} m, warning {warning:.1} s; in-process {:?}, {h_ref:.1} m, warning {:?}",
            flown.outcome, reference.episode.outcome, reference.warning_s
        );
        // The same outcome; the same encounter within the stated tolerances (measured with
        // the procedure: 10.1 m lower and 0.3 s later over MAVLink, where the detector sees the
        // F-factor from the 10 Hz WIND estimate and the inputs are up to one period old).
        assert_eq!(flown.outcome, reference.episode.outcome, "{spec}");
        assert_eq!(flown.outcome, Outcome::Running, "{spec} survives");
        util::assert_close(&format!("{spec}: min height (m)"), h_loop, h_ref, 25.0);
        util::assert_close(
            &format!("{spec}: warning time (s)"),
            warning,
            reference.warning_s.expect("the detector fires"),
            1.0,
        );
        assert!(
            flown.rows.len() >= 400,
            "the whole 40 s: {}",
            flown.rows.len()
        );
        assert!(flown.service.commands_sent > 200, "{:?}", flown.service);
        assert_eq!(flown.service.deadline_misses, 0);
        assert!(
            flown
                .received
                .get("RC_CHANNELS_OVERRIDE")
                .copied()
                .unwrap_or(0)
                > 200
        );
    }
}

#[test]
fn demo_writes_its_outputs_and_says_what_it_flew() {
    let dir = temp_dir("demo");
    let out = dir.join("out");
    let stdout = ok(
        &dir,
        &[
            "demo",
            "--out",
            s(&out),
            "--policy",
            s(&dir.join("missing.onnx")),
            "--sop",
            s(&dir.join("missing.toml")),
        ],
    );
    // The default demo: the low autopilot approach (approach-low-severe); without a policy the
    // daemon commands the procedure, and nobody = the autopilot flying on into the burst.
    assert!(
        stdout.contains("== approach-low-severe: summary"),
        "{stdout}"
    );
    assert!(stdout.contains("daemon (procedure) over MAVLink") && stdout.contains("survived"));
    assert!(
        stdout.contains("nobody (the autopilot flies on)"),
        "{stdout}"
    );
    for f in [
        "demo.tlog",
        "assisted.csv",
        "unassisted.csv",
        "demo.png",
        "summary.json",
    ] {
        assert!(out.join(f).is_file(), "{f}: {:?}", util::files_in(&out));
    }
    let o = util::run_in(
        &dir,
        &[
            "demo",
            "--out",
            s(&out),
            "--policy",
            s(&dir.join("missing.onnx")),
            "--json",
        ],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        report["notes"][0]
            .as_str()
            .unwrap()
            .contains("the daemon flies the FAA/Boeing recovery procedure instead"),
        "{report:#}\n{stderr}"
    );
    assert_eq!(report["assisted"]["survived"], true);
    // The escape ends with the clear and the go-around: one trigger, one clear, no alert after.
    let adv = report["advisories"].as_array().unwrap();
    let text = |a: &serde_json::Value| a["text"].as_str().unwrap().to_string();
    let triggers: Vec<usize> = (0..adv.len())
        .filter(|&k| text(&adv[k]).starts_with("WINDSHEAR ESCAPE"))
        .collect();
    assert_eq!(triggers.len(), 1, "{adv:#?}");
    assert!(
        text(&adv[triggers[0]]).contains("| WARNING F1KM "),
        "{adv:#?}"
    );
    let clear = (0..adv.len())
        .find(|&k| text(&adv[k]).starts_with("WINDSHEAR CLEAR"))
        .expect("the escape clears");
    assert!(
        adv[clear + 1..]
            .iter()
            .all(|a| a["severity"] != "CRITICAL" && !text(a).starts_with("WINDSHEAR")),
        "{adv:#?}"
    );
    // The tlog holds both directions (MAVProxy's link bits: 3 = sent by the vehicle).
    let reader = shearguard::link::TlogReader::open(&out.join("demo.tlog")).unwrap();
    let (mut sent, mut got) = (0, 0);
    for r in reader.records() {
        let r = r.unwrap();
        if r.link() == 3 {
            sent += 1;
        } else {
            got += 1;
            assert_eq!(r.frame.header.component_id, 191);
        }
    }
    assert!(sent > 2000 && got > 500, "sent {sent}, received {got}");
}

#[test]
fn bad_daemon_configs_are_refused_naming_the_field() {
    let dir = temp_dir("daemon-config");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let link = "[link]\naddress = \"udpin:127.0.0.1:14550\"\n";
    let cases = [
        (
            format!("{link}[guidance]\nmode = \"autopilot\"\n"),
            "guidance.mode",
        ),
        (
            format!(
                "{link}[guidance]\ncontroller = \"onnx:{}\"\n",
                s(&dir.join("no.onnx"))
            ),
            "guidance.controller",
        ),
        (
            format!("{link}[guidance]\nsop = \"{}\"\n", s(&dir.join("no.toml"))),
            "guidance.sop",
        ),
        (
            format!("{link}signing_key_file = \"{}\"\n", s(&dir.join("no.key"))),
            "link.signing_key_file",
        ),
        ("[link]\naddress = \"udp:1\"\n".to_string(), "link.address"),
        (
            format!("{link}[command.channels]\nelevator = 99\n"),
            "command.channels.elevator",
        ),
    ];
    for (k, (text, field)) in cases.iter().enumerate() {
        let p = write(&format!("bad{k}.toml"), text);
        let e = exits_2(&dir, &["daemon", "--config", s(&p)]);
        assert!(e.contains(field) && e.contains(s(&p)), "{field}: {e}");
        // `--check` refuses what a start refuses.
        let e = exits_2(&dir, &["daemon", "--config", s(&p), "--check"]);
        assert!(
            e.contains(field) && e.contains(s(&p)),
            "--check, {field}: {e}"
        );
    }
    // Files only a start used to open: `--check` opens them too, naming the field.
    let file_cases = [
        (
            format!("{link}tlog = \"{}\"\n", s(&dir.join("no-dir/d.tlog"))),
            "link.tlog",
        ),
        (format!("{link}tlog = \"{}\"\n", s(&dir)), "link.tlog"),
        (
            format!(
                "[link]\naddress = \"serial:{}:57600\"\n",
                s(&dir.join("ttyNONE"))
            ),
            "link.address",
        ),
    ];
    for (k, (text, field)) in file_cases.iter().enumerate() {
        let p = write(&format!("badfile{k}.toml"), text);
        let e = exits_2(&dir, &["daemon", "--config", s(&p), "--check"]);
        assert!(
            e.contains(field) && e.contains(s(&p)),
            "--check, {field}: {e}"
        );
    }
    assert!(
        !dir.join("no-dir").exists(),
        "--check creates nothing: {:?}",
        util::files_in(&dir)
    );
    // A flag overrides the file, and is checked the same way.
    let good = write("good.toml", link);
    let e = exits_2(
        &dir,
        &["daemon", "--config", s(&good), "--link", "tcpout:host"],
    );
    assert!(e.contains("link.address"), "{e}");
    let o = ok(
        &dir,
        &[
            "daemon",
            "--config",
            s(&good),
            "--mode",
            "command",
            "--check",
        ],
    );
    assert!(
        o.contains("OK") && o.contains("Command") && o.contains("procedure"),
        "{o}"
    );
}

#[test]
fn daemon_notifies_systemd_and_stops_cleanly_on_sigterm() {
    let dir = temp_dir("sd-notify");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let cfg = dir.join("shearguard.toml");
    std::fs::write(
        &cfg,
        format!("[link]\naddress = \"udpin:127.0.0.1:{port}\"\n"),
    )
    .unwrap();
    let sock_path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let tlog = dir.join("d.tlog");
    let child = Command::new(env!("CARGO_BIN_EXE_shearguard"))
        .args(["daemon", "--config", s(&cfg), "--tlog", s(&tlog)])
        .env("NOTIFY_SOCKET", &sock_path)
        .env("WATCHDOG_USEC", "200000")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut buf = [0u8; 512];
    let mut recv = || {
        let k = sock.recv(&mut buf).expect("a notification within 10 s");
        String::from_utf8_lossy(&buf[..k]).into_owned()
    };
    let first = recv();
    assert!(
        first.starts_with("READY=1\nSTATUS=link udpin:127.0.0.1:"),
        "{first}"
    );
    // Watchdog pings at half of WatchdogSec while the loop runs (interleaved with STATUS).
    let mut pings = 0;
    while pings < 3 {
        let m = recv();
        assert!(m == "WATCHDOG=1" || m.starts_with("STATUS="), "{m}");
        pings += usize::from(m == "WATCHDOG=1");
    }
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let stopping = loop {
        let m = recv();
        if m.starts_with("STOPPING=1") {
            break m;
        }
    };
    assert!(stopping.contains("stopping (signal)"), "{stopping}");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("daemon started") && stderr.contains("stopped"),
        "{stderr}"
    );
    assert!(tlog.is_file(), "the .tlog is flushed and closed");
}

/// The shipped example configuration: what `--check` passes, a start with the same
/// configuration and overrides gets to READY (before, `--check` said OK and the start exited 2 on
/// a signing key that did not exist); the state directory and the link are the test's.
#[test]
fn shipped_config_passes_check_and_then_starts() {
    let dir = temp_dir("shipped-config");
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("systemd/shearguard.toml");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let link = format!("udpin:127.0.0.1:{port}");
    let tlog = dir.join("d.tlog");
    let args = [
        "daemon",
        "--config",
        s(&cfg),
        "--link",
        &link,
        "--tlog",
        s(&tlog),
    ];
    let o = ok(&dir, &[&args[..], &["--check"]].concat());
    assert!(o.contains("OK"), "{o}");
    assert!(!tlog.exists(), "--check writes no .tlog");
    // Without the override the .tlog's directory (the unit's StateDirectory) is named.
    if !Path::new("/var/lib/shearguard").is_dir() {
        let e = exits_2(&dir, &["daemon", "--config", s(&cfg), "--check"]);
        assert!(
            e.contains("link.tlog") && e.contains("/var/lib/shearguard"),
            "{e}"
        );
    }
    let sock_path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_shearguard"))
        .args(args)
        .env("NOTIFY_SOCKET", &sock_path)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut buf = [0u8; 512];
    let first = match sock.recv(&mut buf) {
        Ok(k) => String::from_utf8_lossy(&buf[..k]).into_owned(),
        Err(e) => {
            let out = child.wait_with_output().unwrap();
            panic!("no READY ({e}): {}", String::from_utf8_lossy(&out.stderr));
        }
    };
    assert!(first.starts_with("READY=1"), "{first}");
    let st = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A unit setting's value (the first `KEY=` line).
fn unit_value<'a>(unit: &'a str, key: &str) -> Option<&'a str> {
    unit.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
        .map(str::trim)
}

/// Run the `sudo install …` lines of docs/systemd.md's first shell block into `root` (every
/// absolute destination under it; sources from the repository, `target/release/` the directory
/// of the binaries under test), after its `cargo build` line (run only when the daemon is not
/// built yet). Returns the install lines run.
fn install_as_documented(root: &Path) -> Vec<String> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(repo.join("docs/systemd.md")).unwrap();
    let block = doc
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("docs/systemd.md has an sh block");
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_shearguard"))
        .parent()
        .unwrap();
    // What every systemd host has.
    std::fs::create_dir_all(root.join("etc/systemd/system")).unwrap();
    let mut run = Vec::new();
    for line in block.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.first() == Some(&"cargo") {
            assert_eq!(
                line, "cargo build --release -p shearguard-endpoints --bin shearguard-daemon",
                "the documented build step"
            );
            // `cargo test --workspace` has built it; else build it as documented.
            if !bin_dir.join("shearguard-daemon").is_file() {
                let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
                let st = Command::new(cargo)
                    .args(&words[1..])
                    .current_dir(repo)
                    .status()
                    .unwrap();
                assert!(st.success(), "{line}");
            }
            continue;
        }
        assert_eq!(
            &words[..2],
            ["sudo", "install"],
            "an unexpected step: {line}"
        );
        let args: Vec<String> = words[2..]
            .iter()
            .map(|w| {
                if let Some(rest) = w.strip_prefix("target/release/") {
                    s(&bin_dir.join(rest)).to_string()
                } else if let Some(abs) = w.strip_prefix('/') {
                    s(&root.join(abs)).to_string()
                } else if w.starts_with('-') || w.chars().all(|c| c.is_ascii_digit()) {
                    (*w).to_string()
                } else {
                    s(&repo.join(w)).to_string()
                }
            })
            .collect();
        let st = Command::new("install").args(&args).status().unwrap();
        assert!(st.success(), "{line}");
        run.push(line.to_string());
    }
    run
}

fn mode_of(p: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o7777
}

/// The unit and its documented install (docs/systemd.md) agree: the steps install what
/// `ExecStart=` runs and `Documentation=` names; `/etc/shearguard` and what it holds are
/// readable by the transient user (systemd hands `ConfigurationDirectory=` to nobody, so that
/// user reads it as "others"); the signing key goes by `LoadCredential=`; the installed daemon
/// checks the installed configuration; `systemd-analyze verify` accepts the unit run against
/// the installed binary, and `security` scores it at most 2.
#[test]
fn systemd_unit_verifies_and_scores_at_most_2() {
    let analyze = ["/usr/bin/systemd-analyze", "/bin/systemd-analyze"]
        .into_iter()
        .find(|p| Path::new(p).is_file());
    let Some(analyze) = analyze else {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "systemd-analyze is not installed; CI must install it (apt-get install systemd)"
        );
        eprintln!("systemd-analyze not installed: unit check skipped (outside CI)");
        return;
    };
    let unit = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("systemd/shearguard.service"),
    )
    .unwrap();
    for line in [
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "DynamicUser=yes",
        "SupplementaryGroups=dialout",
        "ProtectSystem=strict",
        "ProtectHome=yes",
        "PrivateTmp=yes",
        "NoNewPrivileges=yes",
        "CapabilityBoundingSet=\n",
        "RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX",
        "SystemCallFilter=@system-service",
        "MemoryDenyWriteExecute=yes",
        "StateDirectory=shearguard",
        "ConfigurationDirectory=shearguard",
        "ExecStart=/usr/local/bin/shearguard-daemon --config /etc/shearguard/shearguard.toml",
        "# LoadCredential=signing.key:/etc/shearguard/signing.key",
    ] {
        assert!(unit.contains(line), "the unit lacks `{}`", line.trim());
    }
    // The documented install, into a scratch root.
    let dir = temp_dir("unit");
    let root = dir.join("root");
    let steps = install_as_documented(&root);
    let exec = unit_value(&unit, "ExecStart").unwrap();
    let mut exec_words = exec.split_whitespace();
    let bin = exec_words.next().unwrap();
    let installed_bin = root.join(bin.trim_start_matches('/'));
    assert!(
        mode_of(&installed_bin) & 0o111 == 0o111,
        "ExecStart's {bin} is not installed executable by: {steps:#?}"
    );
    for doc in unit_value(&unit, "Documentation")
        .unwrap()
        .split_whitespace()
    {
        if let Some(p) = doc.strip_prefix("file://") {
            assert!(
                root.join(p.trim_start_matches('/')).is_file(),
                "Documentation={doc} is not installed by: {steps:#?}"
            );
        } else {
            assert!(
                doc.starts_with("man:") || doc.starts_with("https://"),
                "{doc}"
            );
        }
    }
    assert!(
        root.join("etc/systemd/system/shearguard.service").is_file(),
        "the unit is not installed"
    );
    let conf_dir = root
        .join("etc")
        .join(unit_value(&unit, "ConfigurationDirectory").unwrap());
    let dir_mode =
        u32::from_str_radix(unit_value(&unit, "ConfigurationDirectoryMode").unwrap(), 8).unwrap();
    assert_eq!(
        mode_of(&conf_dir),
        dir_mode,
        "the installed mode is the unit's"
    );
    assert_eq!(
        dir_mode & 0o005,
        0o005,
        "ConfigurationDirectoryMode={dir_mode:o}: the transient user cannot enter it"
    );
    for e in std::fs::read_dir(&conf_dir).unwrap() {
        let p = e.unwrap().path();
        assert_eq!(
            mode_of(&p) & 0o004,
            0o004,
            "{} cannot be read by the transient user",
            p.display()
        );
    }
    // The daemon's --config is among them, and the installed daemon checks it.
    let config = exec_words
        .skip_while(|w| *w != "--config")
        .nth(1)
        .expect("ExecStart gives --config");
    let installed_config = root.join(config.trim_start_matches('/'));
    assert!(installed_config.starts_with(&conf_dir), "{config}");
    let tlog = dir.join("d.tlog");
    let check = Command::new(&installed_bin)
        .args([
            "--config",
            s(&installed_config),
            "--tlog",
            s(&tlog),
            "--check",
        ])
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    // Signing, when turned on, reads a root-only key through the unit's credentials.
    let toml = std::fs::read_to_string(&installed_config).unwrap();
    assert!(
        toml.contains("# signing_key_file = \"/run/credentials/shearguard.service/signing.key\""),
        "the example names the credential path, commented out"
    );
    // Verify against the installed binary.
    let path = dir.join("shearguard.service");
    std::fs::write(&path, unit.replace(bin, s(&installed_bin))).unwrap();
    let v = Command::new(analyze)
        .arg("verify")
        .arg(&path)
        .output()
        .unwrap();
    let verr = String::from_utf8_lossy(&v.stderr);
    assert!(
        v.status.success() && verr.trim().is_empty(),
        "verify: {verr}"
    );
    let sec = Command::new(analyze)
        .args(["security", "--offline=yes"])
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&sec.stdout);
    let level: f64 = text
        .lines()
        .find_map(|l| {
            l.split("Overall exposure level for shearguard.service:")
                .nth(1)
        })
        .and_then(|r| r.split_whitespace().next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no exposure level in:\n{text}"));
    eprintln!("systemd-analyze security: exposure {level}");
    assert!(level <= 2.0, "exposure {level} > 2.0:\n{text}");
}
