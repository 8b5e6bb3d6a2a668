use super::*;
use crate::distill::control_modes::PitchMode;
use shearguard_core::contract::Observation;

fn obs(pitch_deg: f64, airspeed_mps: f64) -> Observation {
    Observation {
        t_s: 12.0,
        airspeed_mps,
        airspeed_rate_mps2: 0.0,
        compensated_airspeed_rate_mps2: 0.0,
        height_m: 450.0,
        vertical_speed_mps: 0.0,
        pitch_rad: pitch_deg.to_radians(),
        roll_rad: 0.0,
        yaw_rad: 0.0,
        rates_body_radps: [0.0; 3],
        alpha_rad: 0.1,
        beta_rad: 0.0,
        throttle: 1.0,
        elevator_rad: 0.0,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
        f_factor: 0.1,
        f_factor_1km: 0.1,
    }
}

/// Samples on a pitch grid with the target `target(pitch_deg)` (deg) and thrust `TOGA`.
fn samples(target: impl Fn(f64) -> f64) -> Samples {
    let mut s = Samples::new(vec![Instrument::PitchDeg, Instrument::AirspeedKt]);
    for k in 0..200 {
        let p = 0.1 * k as f64;
        let o = obs(p, 70.0 + (k % 3) as f64);
        s.x.push(s.row(&o));
        s.obs.push(o);
        s.pitch_target_rad.push(target(p).to_radians());
        s.throttle.push(1.0);
        s.mode.push(Mode {
            thrust: ThrustMode::Toga,
            pitch: PitchMode::Hold,
        });
        s.episode.push(0);
        s.iteration.push(0);
        s.t_s.push(0.1 * k as f64);
        s.weight.push(1.0);
    }
    s
}

fn tree(s: &Samples) -> Tree {
    let p = TreeParams {
        max_depth: 4,
        min_samples_split: 2,
        min_samples_leaf: 1,
        max_leaf_nodes: Some(8),
    };
    Tree::fit_regressor(&s.x, &s.pitch_target_rad, None, &p).unwrap()
}

#[test]
fn a_step_becomes_two_rules_in_pilot_units() {
    // 15° up to 10.03° of pitch, 5° beyond: one split, midway between the grid's 10.0 and
    // 10.1 (10.05°), rounded to the pilot's 0.5° → 10°.
    let s = samples(|p| if p <= 10.03 { 15.0 } else { 5.0 });
    let t = tree(&s);
    assert_eq!(t.n_leaves(), 2);
    let rules = rules_of_tree(&t, RulesFrom::PitchTarget, &s, 1.0);
    assert_eq!(rules.len(), 2);
    let (r1, p1) = &rules[0];
    assert_eq!(
        r1.when.get(Instrument::PitchDeg),
        Some(Interval {
            above: None,
            at_most: Some(10.0)
        })
    );
    assert_eq!(p1, &vec![(Instrument::PitchDeg, true, 10.0)]);
    assert_eq!(r1.then.pitch_target_deg, Some(15.0));
    assert_eq!(r1.then.thrust, Thrust::Toga);
    let st = r1.stats.as_ref().unwrap();
    assert_eq!(st.samples, 101.0);
    assert_eq!(st.thrust_purity, Some(1.0));
    assert_eq!(st.mode.as_deref(), Some("TOGA/HOLD"));
    assert_eq!(rules[1].0.then.pitch_target_deg, Some(5.0));
    assert_eq!(
        rules[1].0.when.get(Instrument::PitchDeg).unwrap().above,
        Some(10.0)
    );
    // The SOP built from them agrees with the labels exactly.
    let sop = make_sop(
        rules.into_iter().map(|r| r.0).collect(),
        &Conditions::default(),
        1.0,
        "test",
    );
    sop.validate("test").unwrap();
    let f = fidelity(&sop, &s);
    assert_eq!(f.samples, 200);
    assert!(f.pitch_mae_deg < 1e-9, "{}", f.pitch_mae_deg);
    assert_eq!((f.thrust_agreement, f.coverage), (1.0, 1.0));
}

#[test]
fn leaves_with_equal_rounded_actions_merge() {
    // 15.1° and 14.9° both round to 15°: the leaves (two, or more where the variance of a
    // constant leaf is not exactly zero in floating point and sklearn's best-first growth
    // splits it at no gain) become one unconditional rule.
    let s = samples(|p| if p <= 10.03 { 15.1 } else { 14.9 });
    let t = tree(&s);
    assert!(t.n_leaves() >= 2);
    let rules = rules_of_tree(&t, RulesFrom::PitchTarget, &s, 1.0);
    assert_eq!(rules.len(), 1);
    assert!(rules[0].0.when.is_empty());
    assert!(rules[0].1.is_empty());
    assert_eq!(rules[0].0.then.pitch_target_deg, Some(15.0));
    assert_eq!(rules[0].0.stats.as_ref().unwrap().samples, 200.0);
}

#[test]
fn teacher_specs_and_hashes() {
    let t = Teacher::parse("policies/ar-ppo.onnx");
    assert_eq!(t.spec, "onnx:policies/ar-ppo.onnx");
    assert_eq!(t.file, Some(PathBuf::from("policies/ar-ppo.onnx")));
    assert_eq!(t.monitored(), Some(true));
    let t = Teacher::parse("onnx:policies/ar-ppo.onnx");
    assert_eq!(t.file, Some(PathBuf::from("policies/ar-ppo.onnx")));
    assert_eq!(t.monitored(), Some(true));
    let t = Teacher::parse("onnx-bare:policies/ar-ppo.onnx");
    assert_eq!(t.spec, "onnx-bare:policies/ar-ppo.onnx");
    assert_eq!(t.file, Some(PathBuf::from("policies/ar-ppo.onnx")));
    assert_eq!(t.monitored(), Some(false));
    let t = Teacher::parse("rta:onnx-bare:p/x.onnx");
    assert_eq!(t.file, Some(PathBuf::from("p/x.onnx")));
    assert_eq!(t.monitored(), Some(true));
    let t = Teacher::parse("sop:a/b.toml:1.5");
    assert_eq!(t.monitored(), None);
    assert_eq!(t.file, Some(PathBuf::from("a/b.toml")));
    let t = Teacher::parse("optimal:100");
    assert_eq!((t.spec.as_str(), t.file), ("optimal:100", None));
    // FIPS 180-2 test vector.
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}

#[test]
fn bad_settings_are_refused() {
    let mut c = DistillConfig::new(Teacher::parse("procedure"), "F");
    c.max_leaves = 9;
    assert!(c.check().unwrap_err().to_string().contains("leaves"));
    c.max_leaves = 8;
    c.max_depth = 5;
    assert!(c.check().unwrap_err().to_string().contains("depth"));
}
