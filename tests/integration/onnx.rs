//! Policy files through ONNX Runtime (`ort`, the onnxruntime 1.31.1 library): the exported graph
//! against the Rust forward pass, metadata as the runtime reads it, the batch dimension, layout
//! and profile checks, corrupted files, and the `onnx:PATH` controller in an episode.
//!
//! These tests need the runtime library (`bash scripts/setup-onnxruntime.sh`, which
//! `tests/run.sh` runs first). Without it they are skipped with a message, except under CI
//! (`CI` set and not `false`/`0`), where a missing library fails them.

use crate::util::{self, temp_dir};
use rand::{Rng, SeedableRng};
use shearguard::contract::{ControlInput, Controller, EpisodeContext};
use shearguard::control::onnx_policy::{NetPolicy, OnnxPolicy};
use shearguard::episode::{self, WarningMode};
use shearguard::format::obs::{ObsLayout, action_bounds};
use shearguard::format::onnx::{read_metadata, to_model, to_onnx_bytes, write_onnx};
use shearguard::format::policy::{PolicyError, PolicyNet, random_for_layout};
use shearguard::onnx_runtime::{self, PolicySession};
use shearguard::sim::actuators::Controls;
use shearguard::sim::aircraft::Aircraft;
use std::io::Write;
use std::path::Path;

/// Whether the runtime is there; a loud skip without it, a failure under CI. A library that is
/// there but does not load is always a failure.
pub(crate) fn runtime_or_skip(test: &str) -> bool {
    match onnx_runtime::locate() {
        Ok(path) => {
            if let Err(e) = onnx_runtime::environment() {
                panic!("{test}: {} is there but does not load: {e}", path.display());
            }
            true
        }
        Err(e) => {
            let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0");
            assert!(
                !ci,
                "{test}: CI requires the runtime library: {e} (tests/run.sh runs `{}` first)",
                onnx_runtime::SETUP_COMMAND
            );
            // Straight to the stderr stream, past the test harness's capture: a skip is loud.
            let _ = writeln!(
                std::io::stderr(),
                "\n*** SKIPPED {test}: {e}\n*** run `{}` to enable the ONNX Runtime tests\n",
                onnx_runtime::SETUP_COMMAND
            );
            false
        }
    }
}

fn net(layout: ObsLayout, hidden: &[usize], profile: &str, seed: u64) -> PolicyNet {
    let (lo, hi) = action_bounds(&Aircraft::b737_800(profile).unwrap().profile);
    random_for_layout(layout, hidden, lo, hi, seed)
}

/// Observations spread to ±15 σ around the normaliser's mean (the ±10 clip is exercised).
fn observations(net: &PolicyNet, n: usize, seed: u64) -> Vec<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let std = net.obs_std();
    (0..n * net.n_obs())
        .map(|i| {
            let j = i % net.n_obs();
            net.obs_mean[j] + rng.random_range(-15.0f32..15.0) * std[j]
        })
        .collect()
}

#[test]
fn onnx_runtime_matches_the_rust_forward_on_random_observations() {
    if !runtime_or_skip("onnx_runtime_matches_the_rust_forward_on_random_observations") {
        return;
    }
    let n = 1500;
    for (layout, hidden, seed) in [
        (ObsLayout::Instruments, vec![64, 64], 1),
        (ObsLayout::Paper, vec![16], 2),
        (ObsLayout::Instruments, vec![128, 128, 32], 3),
        (ObsLayout::Paper, vec![], 4),
    ] {
        let p = net(layout, &hidden, "paper", seed);
        let bytes = to_onnx_bytes(&p).unwrap();
        let mut s = PolicySession::from_bytes(&bytes, p.n_obs()).unwrap();
        let obs = observations(&p, n, 100 + seed);
        let got = s.run(&obs, n).unwrap();
        let want = p.forward_batch(&obs, n);
        assert_eq!(got.len(), n);
        let mut max = 0.0f32;
        let mut interior = 0;
        for (a, b) in got.iter().zip(&want) {
            for i in 0..4 {
                max = max.max((a[i] - b[i]).abs());
                if b[i] > p.action_low[i] + 1e-6 && b[i] < p.action_high[i] - 1e-6 {
                    interior += 1;
                }
            }
        }
        assert!(
            max <= 1e-5,
            "{layout:?} {hidden:?}: max |ORT − Rust| = {max:e}"
        );
        // Not a vacuous comparison of saturated actions.
        assert!(
            interior > n,
            "{layout:?} {hidden:?}: only {interior} of {} actions unsaturated",
            4 * n
        );
        // The batch dimension: one at a time gives the batch's rows.
        for k in 0..40 {
            let d = p.n_obs();
            let one = s.run(&obs[k * d..(k + 1) * d], 1).unwrap();
            for i in 0..4 {
                assert!((one[0][i] - got[k][i]).abs() <= 1e-6, "row {k} channel {i}");
            }
        }
        // A wrong batch size is an error, not a panic.
        assert!(matches!(
            s.run(&obs[..p.n_obs() + 1], 1),
            Err(PolicyError::Runtime { .. })
        ));
    }
}

#[test]
fn metadata_round_trips_through_onnx_runtime() {
    if !runtime_or_skip("metadata_round_trips_through_onnx_runtime") {
        return;
    }
    let mut p = net(ObsLayout::Instruments, &[8], "paper", 5);
    p.metadata.insert("algorithm".into(), "ar-ppo".into());
    p.metadata
        .insert("scenarios".into(), "paper-nominal,paper-severe".into());
    p.metadata
        .insert("note".into(), "ünïcode ✓, \"quoted\"".into());
    let bytes = to_onnx_bytes(&p).unwrap();
    let s = PolicySession::from_bytes(&bytes, 16).unwrap();
    let via_ort = s.custom_metadata().unwrap();
    assert_eq!(via_ort, read_metadata(&bytes).unwrap());
    assert_eq!(via_ort["algorithm"], "ar-ppo");
    assert_eq!(via_ort["scenarios"], "paper-nominal,paper-severe");
    assert_eq!(via_ort["note"], "ünïcode ✓, \"quoted\"");
    assert_eq!(via_ort["seed"], "5");
    assert_eq!(via_ort["shearguard_version"], env!("CARGO_PKG_VERSION"));
    assert!(!via_ort["git_revision"].is_empty());
    let ol: serde_json::Value = serde_json::from_str(&via_ort["observation_layout"]).unwrap();
    assert_eq!(ol["layout"], "instruments");
    assert_eq!(ol["fields"][13]["name"], "elevator_rad");
    assert_eq!(ol["fields"][13]["unit"], "rad");
    let al: serde_json::Value = serde_json::from_str(&via_ort["action_layout"]).unwrap();
    assert_eq!(al[3]["name"], "aileron_rad");
    assert_eq!(al[0]["low"].as_f64().unwrap() as f32, p.action_low[0]);
}

/// A recording of one flight: each control input and the command given.
struct Recorder<C: Controller> {
    inner: C,
    log: Vec<(ControlInput, Controls)>,
}

impl<C: Controller> Controller for Recorder<C> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.inner.reset(ctx);
    }
    fn command(&mut self, i: &ControlInput) -> Controls {
        let c = self.inner.command(i);
        self.log.push((*i, c));
        c
    }
}

#[test]
fn onnx_controller_flies_what_the_net_computes() {
    if !runtime_or_skip("onnx_controller_flies_what_the_net_computes") {
        return;
    }
    let dir = temp_dir("onnx-controller");
    let file = dir.join("p.onnx");
    let p = net(ObsLayout::Instruments, &[32, 32], "paper", 6);
    write_onnx(&p, &file).unwrap();
    let sc = util::scenario("paper-nominal");
    // Fly the Rust net, recording every decision; the ONNX controller built from the spec must
    // give the same commands for the same inputs.
    let mut rec = Recorder {
        inner: NetPolicy::new(p.clone(), Some(ObsLayout::Instruments)).unwrap(),
        log: Vec::new(),
    };
    let flight = episode::fly(&sc, &mut rec, WarningMode::Fixed, None);
    assert!(flight.warning_s.is_some());
    // The bare policy (`onnx:PATH` is it under the run-time assurance monitor).
    let spec = format!("onnx-bare:{}", file.display());
    let mut c = shearguard::control::build_for(&spec, &sc).unwrap();
    assert_eq!(c.name(), format!("onnx:{}", file.display()));
    c.reset(&episode::context(&sc, 0));
    let trim = episode::context(&sc, 0).trim;
    let (mut before, mut after) = (0, 0);
    for (input, want) in &rec.log {
        let got = c.command(input);
        if input.warning_since_s.is_none() {
            assert_eq!(got, trim, "the trim before the warning");
            before += 1;
        } else {
            for (g, w) in [
                (got.throttle, want.throttle),
                (got.elevator_rad, want.elevator_rad),
                (got.rudder_rad, want.rudder_rad),
                (got.aileron_rad, want.aileron_rad),
            ] {
                assert!(
                    (g - w).abs() <= 1e-5,
                    "t {}: {got:?} vs {want:?}",
                    input.obs.t_s
                );
            }
            after += 1;
        }
    }
    assert!(
        before > 50 && after > 5,
        "{before} before, {after} after the warning"
    );
}

#[test]
fn layout_and_profile_mismatches_are_refused_naming_file_and_field() {
    if !runtime_or_skip("layout_and_profile_mismatches_are_refused_naming_file_and_field") {
        return;
    }
    let dir = temp_dir("onnx-mismatch");
    let good = dir.join("good.onnx");
    write_onnx(&net(ObsLayout::Instruments, &[8], "paper", 7), &good).unwrap();
    assert!(OnnxPolicy::load(&good, Some(ObsLayout::Instruments)).is_ok());

    let e = OnnxPolicy::load(&good, Some(ObsLayout::Paper))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("good.onnx") && e.contains("observation_layout.layout") && e.contains("paper"),
        "{e}"
    );

    let mut p = net(ObsLayout::Instruments, &[8], "paper", 8);
    p.obs_units[7] = "deg".into();
    let units = dir.join("units.onnx");
    write_onnx(&p, &units).unwrap();
    let e = OnnxPolicy::load(&units, None).unwrap_err();
    assert!(matches!(e.root(), PolicyError::Layout { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("units.onnx")
            && e.contains("fields[7].unit")
            && e.contains("alpha_rad")
            && e.contains("`deg`")
            && e.contains("`rad`"),
        "{e}"
    );

    let mut p = net(ObsLayout::Paper, &[8], "paper", 9);
    p.obs_names.swap(0, 1);
    p.obs_units.swap(0, 1);
    let order = dir.join("order.onnx");
    write_onnx(&p, &order).unwrap();
    let e = OnnxPolicy::load(&order, None).unwrap_err().to_string();
    assert!(
        e.contains("order.onnx") && e.contains("fields[0].name") && e.contains("`height_m`"),
        "{e}"
    );

    // Bounds of another actuator profile: refused for this scenario's aircraft.
    let other = dir.join("published.onnx");
    write_onnx(&net(ObsLayout::Instruments, &[8], "published", 10), &other).unwrap();
    let sc = util::scenario("paper-nominal");
    let e = match shearguard::control::build_for(&format!("onnx:{}", other.display()), &sc) {
        Ok(_) => panic!("a policy for other actuator limits was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("published.onnx") && e.contains("action_layout[") && e.contains("expected"),
        "{e}"
    );
}

fn load_err(path: &Path) -> String {
    match OnnxPolicy::load(path, None) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn corrupted_files_give_clear_errors() {
    if !runtime_or_skip("corrupted_files_give_clear_errors") {
        return;
    }
    let dir = temp_dir("onnx-corrupt");
    let p = net(ObsLayout::Instruments, &[16], "paper", 11);
    let bytes = to_onnx_bytes(&p).unwrap();
    for (name, data) in [
        ("empty.onnx", Vec::new()),
        ("half.onnx", bytes[..bytes.len() / 2].to_vec()),
        ("last-byte.onnx", bytes[..bytes.len() - 1].to_vec()),
        ("text.onnx", b"definitely not protobuf".repeat(20)),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, &data).unwrap();
        let e = load_err(&f);
        assert!(e.contains(name), "{e}");
    }
    let e = load_err(&dir.join("missing.onnx"));
    assert!(e.contains("missing.onnx"), "{e}");

    // Readable metadata, but a graph ONNX Runtime refuses: the runtime's error, naming the file.
    let mut m = to_model(&p).unwrap();
    m.graph.as_mut().unwrap().node[3].op_type = "NoSuchOp".into();
    let f = dir.join("bad-op.onnx");
    std::fs::write(&f, protobuf::Message::write_to_bytes(&m).unwrap()).unwrap();
    let e = load_err(&f);
    assert!(
        e.contains("bad-op.onnx") && e.contains("ONNX Runtime") && e.contains("NoSuchOp"),
        "{e}"
    );
    // A graph with a different interface (another input name).
    let mut m = to_model(&p).unwrap();
    let g = m.graph.as_mut().unwrap();
    g.input[0].name = "state".into();
    g.node[0].input[0] = "state".into();
    let f = dir.join("renamed.onnx");
    std::fs::write(&f, protobuf::Message::write_to_bytes(&m).unwrap()).unwrap();
    let e = load_err(&f);
    assert!(e.contains("renamed.onnx") && e.contains("`obs`"), "{e}");
}

#[test]
fn cli_policy_commands() {
    let dir = temp_dir("onnx-cli");
    util::ok(
        &dir,
        &[
            "policy", "random", "--layout", "paper", "--hidden", "8,4", "--seed", "3", "--out",
            "p.onnx",
        ],
    );
    let show = util::ok(&dir, &["policy", "show", "p.onnx", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&show).unwrap();
    assert_eq!(v["observation_layout"]["layout"], "paper");
    assert_eq!(v["network"]["hidden"], serde_json::json!([8, 4]));
    assert_eq!(v["metadata"]["seed"], "3");
    let text = util::ok(&dir, &["policy", "show", "p.onnx"]);
    assert!(text.contains("yaw_deviation_rad"), "{text}");

    let p = shearguard::format::onnx::read_onnx(&dir.join("p.onnx")).unwrap();
    let obs = observations(&p, 20, 5);
    let mut csv = p.obs_names.join(",") + "\n";
    for row in obs.chunks(5) {
        csv += &row
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",");
        csv += "\n";
    }
    std::fs::write(dir.join("obs.csv"), csv).unwrap();
    util::ok(
        &dir,
        &[
            "policy", "eval", "p.onnx", "--in", "obs.csv", "--out", "act.csv",
        ],
    );
    let out = std::fs::read_to_string(dir.join("act.csv")).unwrap();
    let mut lines = out.lines();
    assert_eq!(
        lines.next(),
        Some("throttle,elevator_rad,rudder_rad,aileron_rad")
    );
    let want = p.forward_batch(&obs, 20);
    for (line, w) in lines.zip(&want) {
        let got: Vec<f32> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(got, w.to_vec(), "the Rust engine's values, exactly");
    }
    let e = util::exits_2(&dir, &["policy", "show", "obs.csv"]);
    assert!(
        e.contains("obs.csv") && e.contains("not an ONNX model"),
        "{e}"
    );
    let e = util::exits_2(
        &dir,
        &[
            "policy", "random", "--layout", "pixels", "--seed", "1", "--out", "x.onnx",
        ],
    );
    assert!(e.contains("pixels"), "{e}");
}

/// A small suite of low autopilot approaches into the burst, warned at several heights (the
/// scenario's fixed warning).
const LOW_APPROACHES: &str = r#"name = "low-approaches"
description = "approach-low-autopilot at four warning heights and two intensities."
base = "approach-low-autopilot"
seeds = [0]

[grid]
warning_height_ft = [300.0, 500.0, 700.0, 900.0]
max_downdraft_mps = [12.0, 18.0]
"#;

/// `onnx:PATH` is the policy under the run-time assurance monitor. Over the
/// whole suite's trajectories it never commands less than maximum thrust while the warning is
/// active below 1,000 ft (the campaign's `min_throttle_warning_low`); its runs carry the
/// monitor's counts, while the bare policy's (`onnx-bare:PATH`) and the procedure's do not —
/// and the bare policy does cut thrust there, so the rule is what holds it.
#[test]
fn the_monitored_policy_keeps_maximum_thrust_in_a_low_warning() {
    if !runtime_or_skip("the_monitored_policy_keeps_maximum_thrust_in_a_low_warning") {
        return;
    }
    use shearguard::eval::campaign::{self, CampaignSpec};
    let suite: shearguard::scenario::SuiteFile = toml::from_str(LOW_APPROACHES).unwrap();
    let on = "onnx:policies/ar-ppo-detector.onnx";
    let off = "onnx-bare:policies/ar-ppo-detector.onnx";
    // The warning at the stated heights (all below 1,000 ft).
    let spec = CampaignSpec::new(
        vec![on.into(), off.into(), "procedure".into()],
        suite.expand(),
    );
    let res = campaign::run_with(&spec, &|_, _| {}).unwrap();
    let max = util::scenario("approach-low-autopilot")
        .aircraft
        .profile
        .throttle_max;
    let (mut low_on, mut bare_cut) = (0, 0);
    for r in &res.rows {
        match r.controller.as_str() {
            c if c == on => {
                assert!(r.rta_interventions.is_some(), "{}: counts", r.case_id);
                assert!(r.rta_recovery_time_s.is_some());
                if let Some(t) = r.min_throttle_warning_low {
                    assert_eq!(t, max, "{}: throttle {t} below 1,000 ft", r.case_id);
                    low_on += 1;
                }
            }
            c if c == off => {
                assert_eq!(
                    r.rta_interventions, None,
                    "the bare policy is not monitored"
                );
                bare_cut += usize::from(r.min_throttle_warning_low.is_some_and(|t| t < max));
            }
            _ => {
                assert_eq!(r.rta_interventions, None, "the procedure is not monitored");
                assert_eq!(r.rta_recovery_time_s, None);
            }
        }
    }
    assert_eq!(res.rows.len(), 8 * 3);
    assert_eq!(low_on, 8, "every case warns below 1,000 ft");
    // Measured: the bare policy is below maximum thrust there in all 8 cases.
    assert!(
        bare_cut >= 1,
        "the bare policy never cut thrust: the rule was not tested"
    );
}

/// A policy file whose metadata says that thrust is the monitor's rule's (`thrust_authority =
/// rule`) is refused bare — `onnx-bare:PATH`, `--rta off` (via `with_rta`) and the daemon's
/// `monitored_policy` with the monitor off — with an error naming the file and the key; it flies
/// under the monitor. A `policy` file and a file without the key fly bare; an unknown value is
/// refused naming the key.
#[test]
fn a_file_whose_thrust_is_the_rules_is_refused_bare() {
    if !runtime_or_skip("a_file_whose_thrust_is_the_rules_is_refused_bare") {
        return;
    }
    use shearguard::control::{self, rta::RtaMode};
    let dir = temp_dir("onnx-thrust-authority");
    let sc = util::scenario("approach-low-autopilot");
    let profile = sc.aircraft.profile.clone();
    let write = |name: &str, value: Option<&str>| {
        let mut p = net(ObsLayout::Instruments, &[8], &profile.name, 21);
        if let Some(v) = value {
            p.metadata.insert("thrust_authority".into(), v.into());
        }
        let path = dir.join(name);
        write_onnx(&p, &path).unwrap();
        path
    };
    let err = |r: Result<Box<dyn Controller>, control::ControllerError>| match r {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    let rule = write("rule.onnx", Some("rule"));
    let spec = format!("onnx:{}", rule.display());
    for e in [
        err(control::build(&format!("onnx-bare:{}", rule.display()))),
        err(control::build_for(
            &control::with_rta(&spec, RtaMode::Off),
            &sc,
        )),
        err(control::build_for(
            &format!("onnx-bare:{}", rule.display()),
            &sc,
        )),
        control::monitored_policy(&rule, &profile, RtaMode::Off, 0.1)
            .map(|_| ())
            .unwrap_err()
            .to_string(),
    ] {
        assert!(
            e.contains("rule.onnx") && e.contains("thrust_authority") && e.contains("`rule`"),
            "{e}"
        );
    }
    // Monitored, it flies (the thrust rule supplies the thrust).
    assert!(control::build_for(&spec, &sc).is_ok());
    assert!(control::build(&format!("rta:onnx-bare:{}", rule.display())).is_ok());
    assert!(control::monitored_policy(&rule, &profile, RtaMode::On, 0.1).is_ok());
    // A policy that commands its own thrust, and a file from before the key, fly bare.
    for name in [("policy.onnx", Some("policy")), ("legacy.onnx", None)] {
        let p = write(name.0, name.1);
        assert!(control::build_for(&format!("onnx-bare:{}", p.display()), &sc).is_ok());
        assert!(control::monitored_policy(&p, &profile, RtaMode::Off, 0.1).is_ok());
    }
    let bogus = write("bogus.onnx", Some("autothrottle"));
    let e = err(control::build(&format!("onnx-bare:{}", bogus.display())));
    assert!(
        e.contains("bogus.onnx") && e.contains("thrust_authority") && e.contains("autothrottle"),
        "{e}"
    );
}

/// A policy file's declared recovery function (`rta_recovery`) is the monitor's, for campaigns
/// (`onnx:PATH`) and the daemon (`monitored_policy`) alike; a controller that may not recover
/// (a policy, a monitored spec, the random pilot) or bad gains are refused naming the file and
/// the key; without the key the recovery is the procedure.
#[test]
fn a_file_declares_its_recovery_function() {
    if !runtime_or_skip("a_file_declares_its_recovery_function") {
        return;
    }
    use shearguard::control::{self, rta::RtaMode};
    let dir = temp_dir("onnx-recovery");
    let sc = util::scenario("approach-low-autopilot");
    let profile = sc.aircraft.profile.clone();
    let write = |name: &str, value: Option<&str>| {
        let mut p = net(ObsLayout::Instruments, &[8], &profile.name, 22);
        if let Some(v) = value {
            p.metadata.insert("rta_recovery".into(), v.into());
        }
        let path = dir.join(name);
        write_onnx(&p, &path).unwrap();
        path
    };
    let toga = write("toga.onnx", Some("toga-pitch:6"));
    let m = control::monitored_policy(&toga, &profile, RtaMode::On, 0.1).unwrap();
    let alone = control::build("toga-pitch:6").unwrap();
    assert_eq!(m.recovery_name(), alone.name());
    assert!(control::build_for(&format!("onnx:{}", toga.display()), &sc).is_ok());
    let legacy = write("legacy.onnx", None);
    let m = control::monitored_policy(&legacy, &profile, RtaMode::On, 0.1).unwrap();
    assert_eq!(m.recovery_name(), "procedure");
    for (name, value) in [
        ("policy.onnx", "onnx:x.onnx"),
        ("monitored.onnx", "rta:procedure"),
        ("pilot.onnx", "pilot:3"),
        ("gains.onnx", "toga-pitch:40"),
        ("law-gains.onnx", "alpha-hold:9"),
    ] {
        let p = write(name, Some(value));
        for e in [
            control::build(&format!("onnx:{}", p.display()))
                .map(|_| ())
                .unwrap_err()
                .to_string(),
            control::monitored_policy(&p, &profile, RtaMode::On, 0.1)
                .map(|_| ())
                .unwrap_err()
                .to_string(),
        ] {
            assert!(
                e.contains(name) && e.contains("rta_recovery") && e.contains(value),
                "{value}: {e}"
            );
        }
    }
}

#[test]
fn a_guidance_file_flies_in_onnx_runtime_as_in_rust_and_refuses_a_wrong_range() {
    if !runtime_or_skip(
        "a_guidance_file_flies_in_onnx_runtime_as_in_rust_and_refuses_a_wrong_range",
    ) {
        return;
    }
    use shearguard::format::obs::{ACTION_SPACE_KEY, ActionSpace};
    let space = ActionSpace::parse("guidance:6").unwrap();
    let (lo, hi) = space.bounds(&Aircraft::b737_800("paper").unwrap().profile);
    let mut n = random_for_layout(ObsLayout::Operational, &[16], lo, hi, 9);
    n.metadata.insert(ACTION_SPACE_KEY.into(), space.name());
    let dir = temp_dir("guidance-file");
    let path = dir.join("g.onnx");
    write_onnx(&n, &path).unwrap();
    let meta = read_metadata(&std::fs::read(&path).unwrap()).unwrap();
    assert!(
        meta["action_layout"].contains("pitch_reference_rad"),
        "{}",
        meta["action_layout"]
    );
    let mut ort = OnnxPolicy::load(&path, None).unwrap();
    // The centre read back from the f32 bounds.
    assert!(
        matches!(ort.action_space(), ActionSpace::Guidance { pitch_centre_rad: c, shaker_cap: false, .. } if (c - 6f64.to_radians()).abs() < 1e-7)
    );
    let mut rust = NetPolicy::load(&path, None).unwrap();
    let sc = shearguard::scenario::load("paper-nominal").unwrap();
    let a = episode::fly(&sc, &mut ort, WarningMode::Fixed, None);
    let b = episode::fly(&sc, &mut rust, WarningMode::Fixed, None);
    assert_eq!(a.episode.outcome, b.episode.outcome);
    let worst = a.episode.max_height_difference_m(&b.episode);
    assert!(
        worst < 0.05,
        "{worst} m apart (f32 runtime vs Rust forward)"
    );
    // The throttle the file commands is TOGA at every step of the escape.
    let w = a.warning_s.unwrap();
    assert!(
        a.episode
            .rows
            .iter()
            .filter(|r| r.snapshot.t_s > w + 0.05)
            .all(|r| r.snapshot.commands.throttle == 1.0)
    );
    // A file whose pitch range is not ± 10° about its centre is refused at the profile check.
    let mut wide = n.clone();
    wide.action_low[1] -= 0.05;
    write_onnx(&wide, &path).unwrap();
    let p = OnnxPolicy::load(&path, None).unwrap();
    let e = p
        .check_profile(&Aircraft::b737_800("paper").unwrap().profile)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("g.onnx")
            && e.contains("action_layout[1].low")
            && e.contains("pitch_reference_rad"),
        "{e}"
    );
}
