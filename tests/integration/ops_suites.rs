//! The frozen operational suites, suites with parts, the training mixture
//! and the operational environment.

use crate::util::temp_dir;
use shearguard::env::{Env, EnvConfig};
use shearguard::format::obs::ObsLayout;
use shearguard::scenario::{self, TrainingMixture};
use std::collections::{BTreeMap, BTreeSet};

const OPS_TEST: &str = "scenarios/suites/ops-test.toml";
const OPS_TRAIN: &str = "scenarios/suites/ops-train.toml";

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn ops_test_is_the_frozen_grid_and_every_case_resolves() {
    let path = root().join(OPS_TEST);
    let (suite, _) = scenario::load_suite(path.to_str().unwrap()).unwrap();
    let names: Vec<&str> = suite.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "app-ring",
            "app-ob",
            "app-vicroy",
            "takeoff",
            "turb",
            "mass",
            "model",
            "dynamics",
            "sensors"
        ]
    );
    let cases = suite.expand();
    // 120 + 18 + 18 + 24 + 24 + 12 + 32 + 16 + 8: the grid as committed.
    assert_eq!(cases.len(), 272);
    let ids: BTreeSet<&str> = cases.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids.len(), cases.len(), "case ids are unique");
    let mut phases = BTreeMap::new();
    let mut models = BTreeSet::new();
    for c in &cases {
        let sc = scenario::load_with(c.scenario_ref(), &c.overrides)
            .unwrap_or_else(|e| panic!("{}: {e}", c.id));
        assert!(
            !sc.file.sensors.model.name().is_empty() && sc.file.sensors.model.name() == "mavlink",
            "{}: every ops case observes through the sensor model",
            c.id
        );
        *phases
            .entry(shearguard::eval::campaign::phase_name(&sc))
            .or_insert(0) += 1;
        models.insert(shearguard::eval::campaign::burst_model_name(&sc));
    }
    assert_eq!(phases["takeoff"], 24);
    assert_eq!(phases["approach-pilot"], 60);
    assert_eq!(
        models,
        BTreeSet::from(["oseguera-bowles", "vicroy", "vortex-ring"])
    );
    // The turbulence seeds are the ones stated (disjoint from training's ChaCha8 draws).
    let seeds: BTreeSet<u64> = cases
        .iter()
        .filter_map(|c| c.overrides.turbulence_seed)
        .collect();
    assert_eq!(seeds, BTreeSet::from([90001, 90002]));
}

#[test]
fn ops_train_is_a_weighted_mixture_of_its_parts() {
    let path = root().join(OPS_TRAIN);
    let mix = scenario::load_training_mixture(path.to_str().unwrap()).unwrap();
    let names: Vec<&str> = mix.parts.iter().map(|p| p.0.as_str()).collect();
    assert_eq!(names, ["app-ring", "app-ob", "app-vicroy", "takeoff"]);
    let total: f64 = mix.parts.iter().map(|p| p.2).sum();
    let n = 4000;
    let mut counts = vec![0usize; mix.parts.len()];
    for seed in 0..n {
        counts[mix.pick(seed)] += 1;
    }
    for (i, p) in mix.parts.iter().enumerate() {
        let share = p.2 / total;
        let sd = (share * (1.0 - share) / n as f64).sqrt();
        let got = counts[i] as f64 / n as f64;
        assert!((got - share).abs() < 4.0 * sd, "{}: {got} vs {share}", p.0);
    }
    // Same seed, same encounter; the draw covers the stated ranges' kinds.
    let a = mix.sample(17).unwrap();
    let b = mix.sample(17).unwrap();
    assert_eq!(a.file, b.file);
    let mut takeoff = 0;
    for seed in 0..40 {
        let sc = mix.sample(seed).unwrap();
        if sc.approach.phase == shearguard::approach::Phase::Takeoff {
            takeoff += 1;
        }
        let m = sc.aircraft.mass_kg;
        assert!((48000.0..=79000.0).contains(&m), "mass {m}");
    }
    assert!(takeoff > 0 && takeoff < 40, "{takeoff}");
}

#[test]
fn a_single_scenario_mixture_draws_what_the_scenario_draws() {
    let sc = scenario::load("paper-nominal").unwrap();
    let mix = TrainingMixture::single(&sc);
    for seed in [0, 1, 99] {
        assert_eq!(
            mix.sample(seed).unwrap().file,
            sc.sample(seed).unwrap().file
        );
    }
}

#[test]
fn suites_with_parts_reject_bad_input_naming_the_field() {
    let d = temp_dir("suite-parts");
    let calm = scenario::EMBEDDED
        .iter()
        .find(|(n, _)| *n == "calm")
        .unwrap()
        .1;
    std::fs::write(d.join("calm.toml"), calm).unwrap();
    let good = "name = \"s\"\ndescription = \"d\"\n[[part]]\nname = \"a\"\nbase = \"calm.toml\"\n[part.grid]\nmax_downdraft_mps = [1.0]\n[[part]]\nname = \"b\"\nbase = \"calm.toml\"\n";
    let p = d.join("s.toml");
    std::fs::write(&p, good).unwrap();
    let (s, _) = scenario::load_suite(p.to_str().unwrap()).unwrap();
    let ids: Vec<String> = s.expand().into_iter().map(|c| c.id).collect();
    assert_eq!(ids, ["a_w1", "b"]);
    let err = |text: &str| {
        std::fs::write(&p, text).unwrap();
        scenario::load_suite(p.to_str().unwrap())
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let e = err(&good.replace("name = \"b\"", "name = \"a\""));
    assert!(e.contains("part[1].name") && e.contains("two parts"), "{e}");
    let e = err(&good.replace("name = \"b\"", "name = \"b c\""));
    assert!(e.contains("part[1].name"), "{e}");
    let e = err(&good.replace(
        "name = \"b\"\nbase = \"calm.toml\"",
        "name = \"b\"\nbase = \"missing.toml\"",
    ));
    assert!(e.contains("part[1].base"), "{e}");
    let e = err(&format!("base = \"calm\"\n{good}"));
    assert!(e.contains("`part`") && e.contains("not both"), "{e}");
    let e = err("name = \"s\"\ndescription = \"d\"\n");
    assert!(e.contains("`base`"), "{e}");
    let e = err(&good.replace("name = \"b\"\n", "name = \"b\"\nweight = -1.0\n"));
    assert!(e.contains("part[1].weight"), "{e}");
    // As a training mixture: calm has no [randomize], so a part without a draw is named.
    std::fs::write(&p, good).unwrap();
    let e = scenario::load_training_mixture(p.to_str().unwrap())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("part[0].randomize"), "{e}");
    // A draw that cannot be sampled names the part's randomize.
    std::fs::write(
        &p,
        good.replace(
            "[part.grid]\nmax_downdraft_mps = [1.0]\n",
            "[part.randomize]\nwarning_height_ft = [100.0, 90000.0]\n",
        ),
    )
    .unwrap();
    let e = scenario::load_training_mixture(p.to_str().unwrap())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("part[0].randomize"), "{e}");
}

fn ops_env(layout: ObsLayout) -> Env {
    let mix = scenario::load_training_mixture(root().join(OPS_TRAIN).to_str().unwrap()).unwrap();
    Env::with_mixture(&mix, EnvConfig::operational(layout)).unwrap()
}

#[test]
fn the_operational_env_takes_over_at_the_detector_and_holds_thrust_low() {
    let mut e = ops_env(ObsLayout::Operational);
    assert_eq!(e.obs_len(), 18);
    let mut takeovers = Vec::new();
    let mut low_checked = 0;
    for seed in 0..12 {
        let obs = e.reset(seed).unwrap();
        let sc = e.scenario().clone();
        let t0 = e.observation().t_s;
        // The take-over is the detector's, and never later than the fixed time + the fallback.
        assert!(
            t0 <= sc.encounter.warning_time_s + 6.0 + 0.11,
            "seed {seed}: {t0}"
        );
        takeovers.push(t0 - sc.encounter.warning_time_s);
        assert_eq!(obs.len(), 18);
        // The relative height error is zero at the take-over.
        let r = e.step(&[-1.0, 0.0, 0.0, 0.0]);
        assert!(!r.features.iter().any(|f| f.is_nan()));
        // An idle-thrust action below 1,000 ft is raised to maximum by the thrust rule.
        if e.policy_observation().height_m < 280.0 && !e.done() {
            let prof = &sc.aircraft.profile;
            e.step(&[-1.0, 0.0, 0.0, 0.0]);
            let cmd = e.simulator().commands;
            assert_eq!(cmd.throttle, prof.throttle_max, "seed {seed}");
            low_checked += 1;
        }
    }
    assert!(low_checked > 0, "some draws start below 1,000 ft");
    // The detector does not always fire at the fixed time.
    assert!(takeovers.iter().any(|d| d.abs() > 0.05), "{takeovers:?}");
}

#[test]
fn draw_cases_fly_exactly_the_training_draws() {
    let mix = scenario::load_training_mixture(root().join(OPS_TRAIN).to_str().unwrap()).unwrap();
    let cases = mix.draw_cases([3, 4, 5, 6, 7, 8]);
    for (c, seed) in cases.iter().zip(3u64..) {
        let part = &mix.parts[mix.pick(seed)].0;
        assert_eq!(c.id, format!("draw{seed}_{part}"));
        let flown = scenario::load_with(c.scenario_ref(), &c.overrides).unwrap();
        let drawn = mix.sample(seed).unwrap();
        // The campaign's case resolves to the very encounter training draws (the draw ranges
        // themselves, [part.randomize], are not part of the flown scenario).
        let mut a = flown.file.clone();
        let mut b = drawn.file.clone();
        a.randomize = None;
        b.randomize = None;
        assert_eq!(a, b, "{}", c.id);
        assert_eq!(flown.initial.trim, drawn.initial.trim, "{}", c.id);
    }
}
