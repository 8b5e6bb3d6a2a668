//! The daemon against injected faults (`shearguard::bench::soak`: the vehicle, the daemon and a
//! ground station on the paused clock, a loopback proxy between the daemon and the vehicle):
//! one scenario per fault, each with the recovery bound docs/daemon.md#faults states, then a
//! short soak with the faults at random (the CI's soak; `bench soak` runs the long one).

use crate::util::temp_dir;
use shearguard::bench::soak::proxy::Fault;
use shearguard::bench::soak::{self, Injected, Scheduled, SoakOptions, SoakReport};
use shearguard::daemon::Config;
use shearguard::daemon::replay::{self, Speed};
use shearguard::link::{TlogItem, TlogReader};
use std::path::Path;

/// The recovery bound of every link fault and of a reboot, s (docs/daemon.md#faults).
const RECOVERY_BOUND_S: f64 = 1.0;

/// Simulated seconds for one whole encounter of approach-low-severe (its `duration_s`, 75 s
/// since the go-around after the escape, plus the start): an encounter the soak counts must
/// be completed.
const ENCOUNTER_SIM_S: f64 = 80.0;

/// One encounter of approach-low-severe (its warning at about 15 s) with `what` at `at_s` for
/// `duration_s`, `sim_s` simulated seconds in all.
fn fly_with(tag: &str, what: Injected, at_s: f64, duration_s: f64, sim_s: f64) -> SoakReport {
    let dir = temp_dir(tag);
    let mut o = SoakOptions::new(sim_s, &dir);
    o.scenarios = vec!["approach-low-severe".into()];
    o.random_faults_every_s = None;
    o.schedule = vec![Scheduled {
        at_s,
        duration_s,
        what,
    }];
    let r = soak::run(&o).unwrap();
    // Whatever the fault: never a command on stale data or before the RC parameters are
    // read, never a warning twice, never one on a calm flight; the fault recovered in time.
    assert_eq!(r.stale_commands, 0, "{tag}: {r:#?}");
    assert_eq!(
        r.commands_before_rc_read, 0,
        "{tag}: {:?} {:?}",
        r.service.order, r.faults
    );
    assert_eq!(r.warnings_repeated, 0, "{tag}");
    assert_eq!(r.warnings_unexpected, 0, "{tag}");
    assert_eq!(r.faults.len(), 1);
    let rec = r.faults[0].recovery_s.expect("recovered");
    assert!(
        (0.0..=RECOVERY_BOUND_S).contains(&rec),
        "{tag}: recovery {rec} s"
    );
    assert!(r.commands > 0, "{tag}: the escape was commanded");
    r
}

fn link(fault: Fault) -> Injected {
    Injected::Link { fault }
}

#[test]
fn lost_frames_are_counted_and_the_warning_still_comes() {
    let r = fly_with(
        "f-drop",
        link(Fault::Drop { p: 0.5 }),
        12.0,
        4.0,
        ENCOUNTER_SIM_S,
    );
    assert!(r.proxy.dropped > 50, "{:?}", r.proxy);
    assert!(r.service.order.lost > 50, "{:?}", r.service.order);
    assert_eq!((r.warnings_raised, r.warnings_missed), (1, 0));
}

#[test]
fn delayed_frames_keep_the_guidance() {
    let r = fly_with(
        "f-delay",
        link(Fault::Delay { delay_s: 0.3 }),
        12.0,
        4.0,
        ENCOUNTER_SIM_S,
    );
    assert!(r.proxy.delayed > 50);
    assert_eq!((r.warnings_raised, r.warnings_missed), (1, 0));
}

#[test]
fn duplicated_frames_are_dropped_and_never_warn_twice() {
    // Through the trigger and the escape.
    let r = fly_with(
        "f-dup",
        link(Fault::Duplicate { p: 0.5 }),
        14.0,
        10.0,
        ENCOUNTER_SIM_S,
    );
    assert!(r.proxy.duplicated > 100);
    assert!(
        r.service.order.duplicates > 50,
        "the daemon counts the duplicates: {:?}",
        r.service.order
    );
    assert_eq!((r.warnings_raised, r.warnings_repeated), (1, 0));
}

#[test]
fn reordered_frames_never_replace_newer_samples() {
    let r = fly_with(
        "f-reorder",
        link(Fault::Reorder { p: 0.3 }),
        14.0,
        10.0,
        ENCOUNTER_SIM_S,
    );
    assert!(r.proxy.reordered > 50);
    assert!(r.service.order.late > 10, "{:?}", r.service.order);
    assert_eq!(r.warnings_raised, 1);
}

#[test]
fn corrupted_frames_are_counted_and_dropped() {
    let r = fly_with(
        "f-corrupt",
        link(Fault::Corrupt { p: 0.3 }),
        12.0,
        4.0,
        ENCOUNTER_SIM_S,
    );
    let l = r.service.link.expect("link counters");
    assert!(r.proxy.corrupted > 50);
    // Every corrupted datagram the daemon received is rejected by its CRC or framing (a
    // flipped bit in a datagram of several frames spoils one).
    assert!(l.bad_crc + l.bad_frame + l.unknown_message > 30, "{l:?}");
    assert_eq!(r.warnings_raised, 1);
}

#[test]
fn replayed_frames_neither_warn_again_nor_look_like_a_reboot() {
    // Frames from 2 s back replayed through the trigger and the escape.
    let r = fly_with(
        "f-replay",
        link(Fault::Replay { p: 0.3, age_s: 2.0 }),
        14.0,
        12.0,
        ENCOUNTER_SIM_S,
    );
    assert!(r.proxy.replayed > 50);
    assert!(r.service.order.late > 20, "{:?}", r.service.order);
    // The only reboot is the power cycle after the encounter (the next one's start).
    assert_eq!(r.encounters, 2);
    assert_eq!(
        (r.service.autopilot_reboots, r.service.order.reboots),
        (1, 1),
        "no reboot seen but the power cycle: {:?}",
        r.service.order
    );
    assert_eq!((r.warnings_raised, r.warnings_repeated), (1, 0));
}

#[test]
fn a_cut_link_is_recovered_and_the_warning_comes_after_it() {
    let r = fly_with("f-cut", link(Fault::Cut), 11.0, 4.0, ENCOUNTER_SIM_S);
    assert!(r.proxy.dropped > 100);
    assert!(r.service.degraded_ticks > 20, "degraded while cut");
    assert_eq!((r.warnings_raised, r.warnings_missed), (1, 0));
}

#[test]
fn silent_telemetry_stops_commands_within_the_staleness_limit() {
    // In the escape: the daemon's commands still reach the vehicle, its telemetry does not.
    let r = fly_with(
        "f-silence",
        link(Fault::Silence),
        20.0,
        3.0,
        ENCOUNTER_SIM_S,
    );
    assert!(r.service.degraded_ticks > 15);
    assert_eq!(r.stale_commands, 0);
}

#[test]
fn an_autopilot_reboot_rereads_the_rc_conventions_before_commanding_again() {
    // In the escape: the vehicle restarts the encounter with a new boot time.
    let r = fly_with("f-reboot", Injected::Reboot, 20.0, 0.0, 55.0);
    assert_eq!(r.service.autopilot_reboots, 1, "{:?}", r.service.order);
    assert_eq!(r.service.order.reboots, 1);
    assert_eq!(r.commands_before_rc_read, 0);
    // The restarted encounter warns again (a new flight, not a repeat).
    assert_eq!(r.encounters, 2);
    assert!(r.service.param_requests_sent >= 2 * 9, "read twice");
}

/// A reload during the escape waits for its end (the controller and the thresholds never
/// change under a running escape); a bad file meanwhile is refused naming the field, and drops
/// the deferred one (the running configuration stays); a good one after it applies once the
/// escape is over.
#[test]
fn a_reload_in_the_escape_is_deferred_to_its_end_and_a_bad_one_refused() {
    let dir = temp_dir("f-reload");
    let mut o = SoakOptions::new(ENCOUNTER_SIM_S, &dir);
    o.scenarios = vec!["approach-low-severe".into()];
    o.random_faults_every_s = None;
    o.reloads = vec![
        (18.0, "[advisory]\nrepeat_s = 5\n".into()),
        (19.0, "[advisory]\nbogus_key = 1\n".into()),
        (20.0, "[advisory]\nrepeat_s = 7\n".into()),
    ];
    let r = soak::run(&o).unwrap();
    assert_eq!((r.warnings_raised, r.warnings_repeated), (1, 0));
    let (first, last) = r.command_span_s.expect("the escape was commanded");
    assert!(
        first < 18.0 && last > 20.0,
        "commanding through the reloads: {first}..{last}"
    );
    let lines: Vec<(f64, &str)> = r
        .reload_lines
        .iter()
        .map(|(t, l)| (*t, l.as_str()))
        .collect();
    assert_eq!(lines.len(), 4, "{lines:?}");
    let said = |k: usize, what: &str, at: f64| {
        assert!(lines[k].1.starts_with(what), "{lines:?}");
        assert!((lines[k].0 - at).abs() < 0.5, "{lines:?}");
    };
    said(0, "WS RELOAD DEFERRED: ESCAPE IN PROGRESS", 18.0);
    said(1, "WS RELOAD REFUSED: BOGUS_KEY", 19.0);
    said(2, "WS RELOAD DEFERRED: ESCAPE IN PROGRESS", 20.0);
    assert!(lines[3].1.starts_with("WS CONFIG RELOADED"), "{lines:?}");
    // Applied only after the escape's last command, within the once-a-second check.
    assert!(
        lines[3].0 > last && lines[3].0 < last + 2.5,
        "applied at {} s, the escape's last command at {last} s",
        lines[3].0
    );
    let n = r.service.reloads;
    assert_eq!((n.deferred, n.refused, n.applied), (2, 1, 1), "{n:?}");
}

/// Every kept file of a `.tlog` set: whole records only, and `replay` takes it.
fn check_tlog_set(dir: &Path) -> (u64, u64) {
    let mut files = 0;
    let mut records = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "tlog") {
            continue;
        }
        files += 1;
        let mut n = 0;
        for item in TlogReader::open(&p).unwrap() {
            match item.unwrap() {
                TlogItem::Record(_) => n += 1,
                TlogItem::Bad(b) => panic!("{}: {b:?}", p.display()),
            }
        }
        assert!(n > 0, "{}", p.display());
        let cfg = Config::from_toml(
            "[link]\naddress = \"udpin:127.0.0.1:14550\"\n",
            Path::new("x.toml"),
        )
        .unwrap();
        let rp = replay::replay(&p, cfg, Speed::Max, false, |_| {}).unwrap();
        assert_eq!(rp.summary.records, n, "{}", p.display());
        records += n;
    }
    (files, records)
}

/// The short soak runs as its own process (`shearguard bench soak`): its RSS and file
/// descriptors are then the soak's alone, not those of the tests running beside it in this
/// binary's threads.
#[test]
fn a_short_soak_with_random_faults_keeps_memory_fds_and_disk_bounded() {
    let dir = temp_dir("soak");
    let (max_bytes, max_files, total_bytes) = (256u64 << 10, 6u64, 1u64 << 20);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_shearguard"))
        .args([
            "bench",
            "soak",
            "--hours",
            &(600.0 / 3600.0).to_string(),
            "--seed",
            "7",
            "--fault-every",
            "30",
            "--out",
            crate::util::s(&dir),
            "--max-bytes",
            &max_bytes.to_string(),
            "--max-files",
            &max_files.to_string(),
            "--total-bytes",
            &total_bytes.to_string(),
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let u = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{k}: {r:#}"));
    assert!(
        r["speedup"].as_f64().unwrap() >= 20.0,
        "accelerated time: {r:#}"
    );
    let faults = r["faults"].as_array().unwrap();
    assert!(faults.len() >= 10, "{}", faults.len());
    assert_eq!(u("stale_commands"), 0);
    // After every new boot (the power cycles between encounters, the injected reboots): no
    // command before the RC parameters are read again.
    assert_eq!(u("commands_before_rc_read"), 0, "{r:#}");
    assert_eq!(u("warnings_repeated"), 0);
    assert_eq!(u("warnings_unexpected"), 0);
    assert_eq!(
        u("warnings_missed") - u("warnings_missed_with_fault"),
        0,
        "no warning missed in a fault-free encounter"
    );
    assert!(
        u("expected_warnings") >= 5 && u("warnings_raised") >= 4,
        "{r:#}"
    );
    for f in faults {
        let rec = f["recovery_s"].as_f64();
        assert!(rec.is_some_and(|s| s <= RECOVERY_BOUND_S), "{f}");
    }
    // Bounded disk: the set never above its total (plus one record being written), old files
    // deleted; flat fds and memory.
    let t = &r["tlog"];
    assert!(
        t["files_deleted"].as_u64().unwrap() > 0 && t["rotations"].as_u64().unwrap() > 5,
        "{t}"
    );
    assert!(
        u("log_bytes_max") <= total_bytes + 300,
        "{}",
        u("log_bytes_max")
    );
    assert_eq!(
        t["dropped_queue"].as_u64().unwrap() + t["dropped_down"].as_u64().unwrap(),
        0
    );
    assert!(
        u("fds_end") <= u("fds_first") + 1,
        "{} → {}",
        u("fds_first"),
        u("fds_end")
    );
    assert!(
        u("rss_end_kib") <= u("rss_settled_kib") + 4096,
        "RSS {} → {} KiB",
        u("rss_settled_kib"),
        u("rss_end_kib")
    );
    let (files, records) = check_tlog_set(&dir);
    assert!((4..=max_files).contains(&files), "{files}");
    assert!(records > 10_000);
}

/// SIGHUP: a bad file (an unknown key, a zero log size) is refused naming the field and the
/// running configuration stays; a change that needs a restart is refused; a good one applies;
/// SIGTERM then stops it cleanly. A bad `[log]` at start exits 2 naming the field.
#[test]
fn sighup_reloads_refuses_bad_files_and_sigterm_stops_cleanly() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let dir = temp_dir("sighup");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let cfg = dir.join("shearguard.toml");
    let base = format!(
        "[link]\naddress = \"udpin:127.0.0.1:{port}\"\ntlog = {:?}\n",
        dir.join("logs/d.tlog").display().to_string()
    );
    std::fs::write(&cfg, format!("{base}[log]\nmax_bytes = 0\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_shearguard"))
        .args(["daemon", "--config", crate::util::s(&cfg)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("log.max_bytes"), "{err}");
    std::fs::write(&cfg, &base).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_shearguard"))
        .args(["daemon", "--config", crate::util::s(&cfg)])
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    let wait_for = |what: &str| -> String {
        let until = Instant::now() + Duration::from_secs(20);
        loop {
            let left = until.saturating_duration_since(Instant::now());
            let l = rx
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("no `{what}` in the daemon's log"));
            if l.contains(what) {
                return l;
            }
        }
    };
    let hup = |pid: u32| {
        assert!(
            Command::new("kill")
                .args(["-HUP", &pid.to_string()])
                .status()
                .unwrap()
                .success()
        );
    };
    wait_for("daemon started");
    std::fs::write(&cfg, format!("{base}[guidance]\nbogus_key = 1\n")).unwrap();
    hup(child.id());
    wait_for("reload refused");
    // toml's message spans lines: the key is named on one of the next.
    wait_for("bogus_key");
    std::fs::write(&cfg, format!("{base}[log]\nmax_files = 0\n")).unwrap();
    hup(child.id());
    let l = wait_for("reload refused");
    assert!(l.contains("log.max_files"), "{l}");
    std::fs::write(
        &cfg,
        base.replace(&format!(":{port}\""), &format!(":{}\"", port + 1)),
    )
    .unwrap();
    hup(child.id());
    let l = wait_for("reload refused");
    assert!(l.contains("link.address"), "{l}");
    std::fs::write(&cfg, format!("{base}[advisory]\nrepeat_s = 5\n")).unwrap();
    hup(child.id());
    wait_for("configuration reloaded");
    assert!(
        Command::new("kill")
            .args(["-TERM", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let t0 = Instant::now();
    let st = child.wait().unwrap();
    assert_eq!(st.code(), Some(0));
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "within TimeoutStopSec"
    );
    // The log directory was created; the .tlog is there.
    assert!(dir.join("logs/d.tlog").is_file());
}

/// What the daemon sent, in order, from its own `.tlog` (its frames: component 191): each
/// STATUSTEXT (chunks joined) and the `ws_state` / `ws_level` NAMED_VALUE_FLOATs.
#[derive(Debug, Clone, PartialEq)]
enum Said {
    Text(shearguard::link::dialect::MavSeverity, String),
    Value(String, f32),
}

fn daemon_said(dir: &Path) -> Vec<Said> {
    use shearguard::link::MavMessage;
    let mut out = Vec::new();
    let mut pending: std::collections::HashMap<u16, String> = Default::default();
    for r in TlogReader::open(&dir.join("daemon.tlog"))
        .unwrap()
        .records()
    {
        let r = r.unwrap();
        if r.frame.header.component_id != 191 {
            continue;
        }
        match &r.frame.message {
            MavMessage::STATUSTEXT(d) => {
                let text = d.text.to_str().unwrap_or_default().to_string();
                let short = text.len() < 50;
                if d.id == 0 {
                    out.push(Said::Text(d.severity, text));
                } else {
                    let e = pending.entry(d.id).or_default();
                    e.push_str(&text);
                    if short {
                        out.push(Said::Text(d.severity, pending.remove(&d.id).unwrap()));
                    }
                }
            }
            MavMessage::NAMED_VALUE_FLOAT(d) => {
                let n = d.name.to_str().unwrap_or_default();
                if n == "ws_state" || n == "ws_level" {
                    out.push(Said::Value(n.to_string(), d.value));
                }
            }
            _ => {}
        }
    }
    out
}

/// One encounter of `scenario` for `sim_s` simulated seconds with `what` at `at_s` for
/// `duration_s`: the soak's report and what the daemon said.
fn soak_with(
    tag: &str,
    scenario: &str,
    sim_s: f64,
    what: Injected,
    at_s: f64,
    duration_s: f64,
) -> (SoakReport, Vec<Said>) {
    let dir = temp_dir(tag);
    let mut o = SoakOptions::new(sim_s, &dir);
    o.scenarios = vec![scenario.into()];
    o.random_faults_every_s = None;
    o.log.max_bytes = 64 << 20;
    o.log.total_bytes = 64 << 20;
    o.schedule = vec![Scheduled {
        at_s,
        duration_s,
        what,
    }];
    let r = soak::run(&o).unwrap();
    assert_eq!(r.stale_commands, 0, "{tag}");
    assert_eq!(r.warnings_repeated, 0, "{tag}");
    assert_eq!(r.warnings_unexpected, 0, "{tag}");
    (r, daemon_said(&dir))
}

fn position(said: &[Said], what: impl Fn(&str) -> bool) -> Vec<usize> {
    (0..said.len())
        .filter(|&k| matches!(&said[k], Said::Text(_, t) if what(t)))
        .collect()
}

/// (a) and (c) of stale data in the warning: the telemetry silent for 3 s in the escape (the
/// daemon's commands still reach the vehicle) neither clears the warning nor raises it again.
/// Through the MAVLink loop and the fault proxy, from the daemon's own log: one trigger; the
/// stale data said (ERROR, "WS GUIDANCE UNAVAILABLE: STALE …", then "WS DATA STALE: WINDSHEAR
/// WARNING HELD"); `ws_state` 1 with `ws_level` 2 while stale; "WS GUIDANCE RESTORED" on fresh
/// data; the clear only after it, and `ws_level` 2 from the trigger to the clear.
#[test]
fn silent_telemetry_in_the_warning_holds_it_and_says_the_data_are_stale() {
    use shearguard::link::dialect::MavSeverity;
    let (r, said) = soak_with(
        "f-stale-hold",
        "approach-low-severe",
        ENCOUNTER_SIM_S,
        link(Fault::Silence),
        20.0,
        3.0,
    );
    assert_eq!((r.warnings_raised, r.warnings_missed), (1, 0));
    let trig = position(&said, |t| t.starts_with("WINDSHEAR ESCAPE"));
    assert_eq!(trig.len(), 1, "{said:#?}");
    let unavailable = position(&said, |t| t.starts_with("WS GUIDANCE UNAVAILABLE: STALE"));
    let held = position(&said, |t| t == "WS DATA STALE: WINDSHEAR WARNING HELD");
    let restored = position(&said, |t| t == "WS GUIDANCE RESTORED");
    let clear = position(&said, |t| t.starts_with("WINDSHEAR CLEAR"));
    assert_eq!((held.len(), clear.len()), (1, 1), "{said:#?}");
    assert!(
        unavailable.len() == 1 && restored.len() == 1,
        "one stale period: {said:#?}"
    );
    let (t, u, h, re, c) = (trig[0], unavailable[0], held[0], restored[0], clear[0]);
    assert!(t < u && u < h && h < re && re < c, "{t} {u} {h} {re} {c}");
    assert!(matches!(
        &said[h],
        Said::Text(MavSeverity::MAV_SEVERITY_ERROR, _)
    ));
    // While stale: degraded state, the warning's level.
    let between = &said[h..re];
    let states: Vec<f32> = between
        .iter()
        .filter_map(|s| match s {
            Said::Value(n, v) if n == "ws_state" => Some(*v),
            _ => None,
        })
        .collect();
    assert!(
        states.len() >= 4 && states.iter().all(|&v| v == 1.0),
        "{between:#?}"
    );
    // From the trigger to the clear every level sent is the warning's.
    assert!(
        said[t..c].iter().all(|s| match s {
            Said::Value(n, v) if n == "ws_level" => *v == 2.0,
            _ => true,
        }),
        "{said:#?}"
    );
}

/// (b) out-of-order and old frames in calm flight: frames reordered, then frames from 2 s back
/// replayed, through the proxy for 20 s of the calm approach: no warning, no caution, no reboot
/// seen, and the dropped frames said on STATUSTEXT (NOTICE, at most one per 10 s).
#[test]
fn reordered_and_replayed_frames_in_calm_flight_never_warn_and_are_said() {
    use shearguard::link::dialect::MavSeverity;
    for (tag, fault) in [
        ("f-calm-reorder", Fault::Reorder { p: 0.3 }),
        ("f-calm-replay", Fault::Replay { p: 0.3, age_s: 2.0 }),
    ] {
        // 38 s: calm's 40 s end with the harness's power cycle of the vehicle (a reboot).
        let (r, said) = soak_with(tag, "calm", 38.0, link(fault), 10.0, 20.0);
        // (The soak counts `calm` as a scenario that warns — its in-process reference flight
        // reports a warning time — and an encounter cut short is not counted: the evidence
        // here is what the daemon said.)
        assert_eq!(r.warnings_raised, 0, "{tag}");
        assert_eq!(r.service.autopilot_reboots, 0, "{tag}");
        assert!(r.service.order.late > 10, "{tag}: {:?}", r.service.order);
        assert!(
            position(&said, |t| t.starts_with("WINDSHEAR")).is_empty(),
            "{tag}: {said:#?}"
        );
        assert!(
            said.iter()
                .all(|s| !matches!(s, Said::Value(n, v) if n == "ws_level" && *v != 0.0)),
            "{tag}"
        );
        let notices = position(&said, |t| t.starts_with("WS OLD TELEMETRY DROPPED: "));
        assert!(
            (1..=3).contains(&notices.len()),
            "{tag}: 20 s of faults, one notice per 10 s at most: {said:#?}"
        );
        for k in notices {
            assert!(matches!(
                &said[k],
                Said::Text(MavSeverity::MAV_SEVERITY_NOTICE, _)
            ));
        }
    }
}
