//! `shearguard replay`: determinism at two speeds on a short log, the timeline's contents, and
//! bad logs refused with the file and the byte offset named.

use crate::util::{exits_2, ok, s, temp_dir};
use shearguard::daemon::Config;
use shearguard::daemon::replay::{self, EventKind, Speed};
use shearguard::link::{MavHeader, TlogWriter, vehicle_header};
use shearguard::vehicle::{ChannelMap, VehicleCore};
use std::path::{Path, PathBuf};

/// Unix time of the first record, µs.
const T0_US: u64 = 1_765_000_000_000_000;

/// A short log: paper-severe flown by the vehicle core with the recovery procedure, recorded
/// from `from_s` to `to_s` on the simulation clock (what `vehicle --tlog` writes); a GCS
/// heartbeat every second from another sender (which guidance must ignore). Returns the
/// record offsets.
fn write_log(path: &Path, from_s: f64, to_s: f64) -> Vec<u64> {
    write_log_in(
        path,
        from_s,
        to_s,
        shearguard::link::dialect::PlaneMode::PLANE_MODE_MANUAL,
    )
}

/// A log of the vehicle reporting flight mode `mode` (MANUAL: RC overrides are surfaces;
/// GUIDED: attitude targets).
fn write_log_in(
    path: &Path,
    from_s: f64,
    to_s: f64,
    mode: shearguard::link::dialect::PlaneMode,
) -> Vec<u64> {
    let scenario = shearguard::scenario::load("paper-severe").unwrap();
    let controller = shearguard::control::build_for("procedure", &scenario).unwrap();
    let mut core = VehicleCore::new(&scenario, controller, ChannelMap::default());
    core.set_flight_mode(mode);
    let mut w = TlogWriter::create(path).unwrap();
    let mut offsets = Vec::new();
    let mut offset = 0u64;
    let mut seq = 0u8;
    let mut next_gcs_s = from_s;
    let mut put = |w: &mut TlogWriter<_>, ts: u64, h: MavHeader, m| {
        offsets.push(offset);
        offset += w.write_message(ts, h, &m).unwrap() as u64;
    };
    let _ = core.initial_telemetry();
    while core.t_s() < to_s && !core.finished() {
        let msgs = core.step(core.t_s());
        let t = core.t_s();
        if t < from_s {
            continue;
        }
        let ts = T0_US + ((t - from_s) * 1e6) as u64;
        if t >= next_gcs_s {
            next_gcs_s += 1.0;
            let hb =
                shearguard::daemon::service::heartbeat(&shearguard::daemon::GuidanceState::Nominal);
            let h = MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: 0,
            };
            put(&mut w, ts, h, hb);
        }
        for m in msgs {
            put(&mut w, ts, vehicle_header(seq), m);
            seq = seq.wrapping_add(1);
        }
    }
    w.flush().unwrap();
    offsets
}

fn command_config(output: &str) -> Config {
    Config::from_toml(
        &format!(
            "[link]\naddress = \"udpin:127.0.0.1:14550\"\n[guidance]\nmode = \"command\"\n[command]\noutput = \"{output}\"\n{modes}",
            modes = if output == "rc-override" {
                "modes = [\"MANUAL\"]\n"
            } else {
                ""
            }
        ),
        Path::new("replay-test.toml"),
    )
    .unwrap()
}

fn short_log(tag: &str) -> (crate::util::TempDir, PathBuf, Vec<u64>) {
    let dir = temp_dir(tag);
    let p = dir.join("short.tlog");
    // 14 s up to the trigger (the 1-km mean F-factor of the downburst, about 24 s in): the
    // detector's 1-km mean needs 1 km of track (about 13 s) of the log before it can fire.
    let offsets = write_log(&p, 11.0, 25.0);
    (dir, p, offsets)
}

#[test]
fn replay_is_identical_at_max_and_ten_times() {
    let (_dir, p_manual, _) = short_log("replay-speeds");
    let p_guided = p_manual.with_file_name("guided.tlog");
    write_log_in(
        &p_guided,
        11.0,
        25.0,
        shearguard::link::dialect::PlaneMode::PLANE_MODE_GUIDED,
    );
    for output in ["rc-override", "attitude-target"] {
        let p = if output == "rc-override" {
            &p_manual
        } else {
            &p_guided
        };
        let mut live = Vec::new();
        let fast = replay::replay(p, command_config(output), Speed::Max, false, |e| {
            live.push(e.clone());
        })
        .unwrap();
        let paced = replay::replay(
            p,
            command_config(output),
            Speed::Factor(10.0),
            false,
            |_| {},
        )
        .unwrap();
        assert_eq!(fast.events, paced.events, "{output}: timelines differ");
        assert_eq!(live, fast.events, "the callback sees every event, in order");
        let (a, b) = (fast.summary, paced.summary);
        assert_eq!(
            (a.records, a.ticks, a.autopilot_messages, a.named_values),
            (b.records, b.ticks, b.autopilot_messages, b.named_values)
        );
        // Pacing: 14 s of log at 10x takes at least 1.4 s of wall time.
        assert!(b.wall_s >= 0.9 * a.duration_s / 10.0, "{b:?}");
        // The timeline has what the daemon would have done: degraded until the inputs are
        // complete, restored, the trigger, a CRITICAL advisory labelled as the procedure, and
        // commands from the trigger on (command mode).
        let kinds: Vec<EventKind> = fast.events.iter().map(|e| e.kind).collect();
        let first = |k| kinds.iter().position(|&x| x == k);
        let trig = first(EventKind::Trigger).expect("a trigger in the log");
        // The inputs complete within the start-up grace: no ERROR, so no "restored" either.
        assert!(first(EventKind::Degraded) <= first(EventKind::Restored));
        assert!(first(EventKind::Restored).is_none_or(|r| r < trig));
        let crit = fast
            .events
            .iter()
            .find(|e| e.kind == EventKind::Advisory && e.severity == Some("CRITICAL"))
            .unwrap();
        assert!(crit.text.starts_with("WINDSHEAR ESCAPE"), "{crit:?}");
        assert!(crit.text.contains("RECOVERY PROCEDURE (FAA/BOEING)"));
        let trig_t = fast.events[trig].t_s;
        let cmds: Vec<_> = fast
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Command)
            .collect();
        assert!(!cmds.is_empty());
        assert!(cmds.iter().all(|c| c.t_s >= trig_t));
        let name = if output == "rc-override" {
            "RC_CHANNELS_OVERRIDE"
        } else {
            "SET_ATTITUDE_TARGET"
        };
        assert!(
            cmds.iter().all(|c| c.text.starts_with(name)),
            "{:?}",
            cmds[0]
        );
        // The GCS heartbeats (255/190) never reached the telemetry.
        assert!(a.autopilot_messages < a.records);
    }
}

#[test]
fn advisory_mode_replays_without_commands_and_the_cli_writes_the_csv() {
    let (dir, p, _) = short_log("replay-cli");
    let out = dir.join("timeline.csv");
    let stdout = ok(&dir, &["replay", s(&p), "--speed", "max", "--out", s(&out)]);
    assert!(stdout.contains("TRIGGER"), "{stdout}");
    assert!(
        !stdout.contains("COMMAND"),
        "advisory mode by default: {stdout}"
    );
    let csv = std::fs::read_to_string(&out).unwrap();
    assert!(csv.starts_with("t_s,event,severity,text\n"));
    assert!(csv.contains(",ADVISORY,CRITICAL,"), "{csv}");
    // Same events with the library at max speed in advisory mode.
    let cfg = Config::from_toml(
        "[link]\naddress = \"udpin:127.0.0.1:14550\"\n",
        Path::new("x.toml"),
    )
    .unwrap();
    let r = replay::replay(&p, cfg, Speed::Max, false, |_| {}).unwrap();
    assert_eq!(csv.lines().count(), r.events.len() + 1);
    let stdout = ok(
        &dir,
        &["replay", s(&p), "--mode", "command", "--speed", "20"],
    );
    assert!(stdout.contains("COMMAND"), "{stdout}");
}

#[test]
fn bad_logs_are_refused_with_file_and_offset() {
    let (dir, p, offsets) = short_log("replay-bad");
    let good = std::fs::read(&p).unwrap();
    // A flipped payload byte in record 30: CRC mismatch at its offset.
    let k = 30;
    let mut bad = good.clone();
    bad[offsets[k] as usize + 8 + 12] ^= 0x55;
    let bp = dir.join("flipped.tlog");
    std::fs::write(&bp, &bad).unwrap();
    let cfg = || command_config("rc-override");
    let e = replay::replay(&bp, cfg(), Speed::Max, false, |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains(s(&bp)), "{e}");
    assert!(
        e.contains(&format!("byte offset {}", offsets[k])),
        "{e} (want offset {})",
        offsets[k]
    );
    assert!(e.contains("CRC mismatch"), "{e}");
    // With --skip-bad it goes on, counting one bad region and losing one record.
    let r = replay::replay(&bp, cfg(), Speed::Max, true, |_| {}).unwrap();
    assert_eq!(r.summary.skipped_bad, 1);
    assert_eq!(r.summary.records as usize, offsets.len() - 1);
    // Cut in the middle of the last record.
    let cut = dir.join("cut.tlog");
    let last = *offsets.last().unwrap() as usize;
    std::fs::write(&cut, &good[..last + 12]).unwrap();
    let e = replay::replay(&cut, cfg(), Speed::Max, false, |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("byte offset {last}")) && e.contains("cut short"),
        "{e}"
    );
    // Not a log at all: the CLI exits 2 naming the file and offset 0; an empty file has no
    // records.
    let junk = dir.join("junk.tlog");
    std::fs::write(&junk, b"this is not a telemetry log\n".repeat(20)).unwrap();
    let stderr = exits_2(&dir, &["replay", s(&junk)]);
    assert!(
        stderr.contains(s(&junk)) && stderr.contains("byte offset 0"),
        "{stderr}"
    );
    let empty = dir.join("empty.tlog");
    std::fs::write(&empty, b"").unwrap();
    let stderr = exits_2(&dir, &["replay", s(&empty)]);
    assert!(stderr.contains("no MAVLink record"), "{stderr}");
    let stderr = exits_2(&dir, &["replay", s(&dir.join("missing.tlog"))]);
    assert!(stderr.contains("missing.tlog"), "{stderr}");
}

/// An alert as (time s, severity, text): the warning's trigger line (with its level and the
/// 1-km F estimate), the caution, the clear.
type Alert = (f64, String, String);

fn is_alert(text: &str) -> bool {
    text.starts_with("WINDSHEAR ")
}

/// The daemon's NAMED_VALUE_FLOATs in a demo `.tlog` as the vehicle received them: (time s
/// since the first record, name, value) for `ws_level`, `ws_f`, `ws_f1km`, `ws_state`.
fn received_values(tlog: &Path) -> Vec<(f64, String, f32)> {
    let mut t0 = None;
    let mut out = Vec::new();
    for r in shearguard::link::TlogReader::open(tlog).unwrap().records() {
        let r = r.unwrap();
        let ts = r.timestamp_us & !3;
        let t0 = *t0.get_or_insert(ts);
        if r.link() == 3 || r.frame.header.component_id != 191 {
            continue;
        }
        if let shearguard::link::MavMessage::NAMED_VALUE_FLOAT(d) = &r.frame.message {
            let n = d.name.to_str().unwrap().to_string();
            if ["ws_level", "ws_f", "ws_f1km", "ws_state"].contains(&n.as_str()) {
                out.push(((ts - t0) as f64 * 1e-6, n, d.value));
            }
        }
    }
    out
}

/// Tolerance on an alert's time, live against replay: one 10 Hz tick, s.
const ALERT_TIME_TOL_S: f64 = 0.1;
/// Tolerance on an F estimate (`ws_f`, `ws_f1km`), live against replay (the same code on the
/// same samples; the clocks differ by a constant offset, so rounding may differ).
const F_TOL: f32 = 1e-3;

/// Two alert texts the same but for their numbers, each within 2 % (at least 0.002, the F
/// estimate's last digit) of the other: the replay may raise an alert a tick from the live
/// one, whose instrument readings (IAS, height, vertical speed, F) then differ by that tick.
fn same_text_within_a_tick(live: &str, replay: &str) {
    let split = |t: &str| -> (String, Vec<f64>) {
        let mut shape = String::new();
        let mut nums = Vec::new();
        let mut cur = String::new();
        for c in t.chars().chain(std::iter::once(' ')) {
            if c.is_ascii_digit() || (c == '.' && !cur.is_empty()) {
                cur.push(c);
            } else {
                if !cur.is_empty() {
                    nums.push(cur.parse::<f64>().unwrap());
                    shape.push('#');
                    cur.clear();
                }
                shape.push(c);
            }
        }
        (shape, nums)
    };
    let (ls, ln) = split(live);
    let (rs, rn) = split(replay);
    assert_eq!(ls, rs, "live {live:?}, replay {replay:?}");
    for (a, b) in ln.iter().zip(&rn) {
        assert!(
            (a - b).abs() <= (0.02 * a.abs()).max(0.002) + 1e-9,
            "live {live:?}, replay {replay:?}: {a} against {b}"
        );
    }
}

/// The demo's `.tlog` replayed with the configuration the demo wrote (`OUT/daemon.toml`)
/// raises the alerts the live daemon raised — the same count, order, level and text (the
/// cause, the level and the F estimate are in it; the readings in it within a tick's
/// change), each within one tick of the live time —
/// and publishes the same `ws_level`, `ws_state` and F estimates. The default demo (a warning
/// and its clear) and paper-severe (a caution first).
#[test]
fn a_replay_of_the_demo_tlog_raises_the_same_alerts() {
    for scenario in [shearguard::demo::DEFAULT_SCENARIO, "paper-severe"] {
        let dir = temp_dir(&format!("demo-replay-{scenario}"));
        let opts = shearguard::demo::DemoOptions {
            scenario: scenario.into(),
            out: dir.join("out"),
            ..Default::default()
        };
        let report = shearguard::demo::run(&opts, &mut |_| {}).unwrap();
        let live: Vec<Alert> = report
            .advisories
            .iter()
            .filter(|a| is_alert(&a.text))
            .map(|a| (a.t_s, a.severity.clone(), a.text.clone()))
            .collect();
        // The demo's own story: a warning and its clear (and, on paper-severe, the caution
        // before them).
        let kinds: Vec<&str> = live
            .iter()
            .map(|a| a.2.split(':').next().unwrap())
            .collect();
        let want: &[&str] = if scenario == "paper-severe" {
            &["WINDSHEAR CAUTION", "WINDSHEAR ESCAPE", "WINDSHEAR CLEAR"]
        } else {
            &["WINDSHEAR ESCAPE", "WINDSHEAR CLEAR"]
        };
        assert_eq!(kinds, want, "{scenario}: {live:#?}");
        let tlog = opts.out.join("demo.tlog");
        let cfg = Config::load(&opts.out.join(shearguard::demo::DAEMON_TOML)).unwrap();
        let rp = replay::replay(&tlog, cfg, Speed::Max, false, |_| {}).unwrap();
        let replayed: Vec<Alert> = rp
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Advisory && is_alert(&e.text))
            .map(|e| (e.t_s, e.severity.unwrap().to_string(), e.text.clone()))
            .collect();
        assert_eq!(
            live.len(),
            replayed.len(),
            "{scenario}: {live:#?}\n{replayed:#?}"
        );
        for (l, r) in live.iter().zip(&replayed) {
            assert_eq!(&l.1, &r.1, "{scenario}");
            same_text_within_a_tick(&l.2, &r.2);
            assert!(
                (l.0 - r.0).abs() <= ALERT_TIME_TOL_S + 1e-9,
                "{scenario}: live {} s, replay {} s: {}",
                l.0,
                r.0,
                l.2
            );
        }
        // The levels and F estimates on NAMED_VALUE_FLOAT: the live ones (from the log) are
        // the replay's, value by value.
        let got = received_values(&tlog);
        // The log ends when the vehicle stops: what the replayed daemon published after the
        // last record the vehicle received (its final tick) cannot be in it.
        let end_s = got.last().map_or(0.0, |v| v.0);
        let again: Vec<(f64, String, f32)> = rp
            .values
            .iter()
            .filter(|v| v.t_s <= end_s + 1e-9)
            .filter(|v| ["ws_level", "ws_f", "ws_f1km", "ws_state"].contains(&v.name.as_str()))
            .map(|v| (v.t_s, v.name.clone(), v.value))
            .collect();
        assert!(got.len() > 100, "{scenario}: {}", got.len());
        assert_eq!(
            got.len(),
            again.len(),
            "{scenario}: live {:?} … {:?}\nreplay {:?} … {:?}",
            &got[..12],
            &got[got.len() - 12..],
            &again[..12],
            &again[again.len() - 12..]
        );
        for (l, r) in got.iter().zip(&again) {
            assert_eq!(l.1, r.1, "{scenario} at {} s", l.0);
            assert!((l.0 - r.0).abs() <= ALERT_TIME_TOL_S + 1e-9, "{l:?} {r:?}");
            if l.1 == "ws_level" || l.1 == "ws_state" {
                assert_eq!(l.2, r.2, "{scenario}: {l:?} {r:?}");
            } else {
                assert!((l.2 - r.2).abs() <= F_TOL, "{scenario}: {l:?} {r:?}");
            }
        }
        // Both levels were published, and 2 only between the trigger and the clear.
        let levels: Vec<f32> = got
            .iter()
            .filter(|v| v.1 == "ws_level")
            .map(|v| v.2)
            .collect();
        assert!(levels.contains(&2.0), "{scenario}");
        assert_eq!(
            levels.contains(&1.0),
            scenario == "paper-severe",
            "{scenario}"
        );
    }
}
