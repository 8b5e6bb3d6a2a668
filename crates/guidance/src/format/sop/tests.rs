use super::*;

pub(crate) const HAND: &str = r#"
format = "shearguard-sop/1"
title = "TOGA and pitch 15"

[trigger]
warning = true

[[rule]]
id = 1
if = {}
then = { thrust = "toga", pitch_target_deg = 15.0, roll = "wings-level" }
"#;

fn obs() -> Observation {
    Observation {
        t_s: 12.0,
        airspeed_mps: 70.0,
        airspeed_rate_mps2: -1.5,
        compensated_airspeed_rate_mps2: 0.0,
        height_m: 450.0,
        vertical_speed_mps: -4.0,
        pitch_rad: 10f64.to_radians(),
        roll_rad: 0.0,
        yaw_rad: 0.0,
        rates_body_radps: [0.0; 3],
        alpha_rad: 9f64.to_radians(),
        beta_rad: 0.0,
        throttle: 1.0,
        elevator_rad: 0.0,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
        f_factor: 0.12,
        f_factor_1km: 0.1,
    }
}

fn two_rules() -> Sop {
    let mut c1 = Conditions::default();
    *c1.slot_mut(Instrument::AirspeedKt) = Some(Interval {
        above: None,
        at_most: Some(135.0),
    });
    *c1.slot_mut(Instrument::PitchDeg) = Some(Interval {
        above: Some(12.5),
        at_most: None,
    });
    Sop {
        format: FORMAT.into(),
        title: "Test SOP".into(),
        pitch_limit: None,
        trigger: Trigger {
            warning: true,
            source: Some("test".into()),
            accuracy: Some(0.9),
            when: {
                let mut c = Conditions::default();
                *c.slot_mut(Instrument::AirspeedRateMps2) = Some(Interval {
                    above: None,
                    at_most: Some(-1.0),
                });
                c
            },
        },
        rules: vec![
            Rule {
                id: 1,
                when: c1,
                then: Action {
                    thrust: Thrust::Toga,
                    thrust_lever_pct: None,
                    pitch_target_deg: Some(8.5),
                    pitch: None,
                    roll: Roll::WingsLevel,
                },
                stats: Some(RuleStats {
                    samples: 120.0,
                    share: 0.25,
                    target_std_deg: Some(1.25),
                    thrust_purity: Some(1.0),
                    mode: Some("TOGA/DOWN".into()),
                    mode_purity: Some(0.7),
                }),
            },
            Rule {
                id: 2,
                when: Conditions::default(),
                then: Action {
                    thrust: Thrust::Reduce,
                    thrust_lever_pct: Some(60.0),
                    pitch_target_deg: None,
                    pitch: Some(PitchDirection::Up),
                    roll: Roll::WingsLevel,
                },
                stats: None,
            },
        ],
        provenance: Some(Provenance {
            source: "hand-written".into(),
            policy_sha256: Some("ab".repeat(32)),
            teacher: Some("onnx-bare:p.onnx".into()),
            features: Some(vec!["airspeed_mps".into()]),
            closed_loop: vec![ClosedLoopRow {
                controller: "sop".into(),
                suite: "x \"quoted\"".into(),
                runs: 3,
                survival: 2.0 / 3.0,
                min_height_mean_m: 400.123456789,
                min_height_worst_m: 300.0,
            }],
            open_loop: Some(OpenLoop {
                teacher_states_pitch_mae_deg: 0.1,
                teacher_states_thrust_agreement: 0.99,
                teacher_states_mode_accuracy: 0.8,
                sop_states_pitch_mae_deg: 0.2,
                sop_states_thrust_agreement: 0.95,
            }),
            ..Default::default()
        }),
    }
}

#[test]
fn toml_round_trip_is_exact() {
    let s = two_rules();
    let text = s.to_toml_string();
    let back = Sop::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(back, s, "{text}");
    // And the serde serialiser's form reads back too (the format is the data model).
    let via_serde = toml::to_string(&s).unwrap();
    assert_eq!(Sop::from_toml_str(&via_serde).unwrap(), s);
}

#[test]
fn step_picks_the_first_rule_that_holds() {
    let s = two_rules();
    let mut o = obs();
    // 70 m/s = 136.1 kt > 135: rule 1 fails, rule 2 (always) applies.
    let st = s.step(&o).unwrap();
    assert_eq!(st.rule, 2);
    assert_eq!(st.text, "R2: THRUST 60%, PITCH UP, WINGS LEVEL");
    assert_eq!(st.targets[0], ("throttle".to_string(), 0.6));
    assert!((st.targets[1].1 - 2.5f64.to_radians()).abs() < 1e-15);
    o.airspeed_mps = 69.0; // 134.1 kt
    o.pitch_rad = 13f64.to_radians();
    let st = s.step(&o).unwrap();
    assert_eq!(st.rule, 1);
    assert_eq!(st.text, "R1: TOGA, PITCH 8.5 DEG, WINGS LEVEL");
    assert!((st.targets[1].1 - 8.5f64.to_radians()).abs() < 1e-15);
    // Boundaries: `at_most` is inclusive, `above` exclusive.
    o.pitch_rad = 12.5f64.to_radians();
    assert_eq!(s.step(&o).unwrap().rule, 2);
}

#[test]
fn advisory_lines_are_short_ascii() {
    let s = two_rules();
    let lines = s.advisory_lines();
    assert!(lines.len() >= 5);
    for l in &lines {
        assert!(l.len() <= LINE_LEN && l.is_ascii(), "{l}");
    }
    assert!(
        lines
            .iter()
            .any(|l| l == "R1 IF SPD<=135KT AND PITCH>12.5DEG")
    );
    assert!(
        lines
            .iter()
            .any(|l| l == "R1 THEN TOGA, PITCH 8.5 DEG, WINGS LEVEL")
    );
    assert_eq!(s.trigger_text(), "AT WINDSHEAR WARNING (SPD TREND<=-1M/S2)");
    // Many conditions wrap onto continuation lines.
    let mut c = Conditions::default();
    for i in Instrument::ALL {
        *c.slot_mut(i) = Some(Interval {
            above: Some(-1234.5),
            at_most: Some(12345.5),
        });
    }
    let mut out = Vec::new();
    push_conditions(&mut out, "R1 IF ", &c.text());
    assert!(out.len() > 2);
    assert!(out.iter().all(|l| l.len() <= LINE_LEN), "{out:?}");
    assert!(out[1].starts_with("   AND "));
    assert_eq!(wrap_words(&"X".repeat(120)).len(), 3);
}

#[test]
fn hand_written_sop_parses() {
    let s = Sop::from_toml_str(HAND).unwrap();
    assert_eq!(s.rules.len(), 1);
    assert_eq!(
        s.step(&obs()).unwrap().text,
        "R1: TOGA, PITCH 15 DEG, WINGS LEVEL"
    );
    assert_eq!(s.trigger_text(), "AT WINDSHEAR WARNING");
}

#[test]
fn strict_errors_name_the_field() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "title = \"TOGA and pitch 15\"",
            "title = \"x\"\ncolour = 1",
            "colour",
        ),
        ("warning = true", "warning = true\nlevel = 2", "level"),
        (
            "if = {}",
            "if = { airspeed_mph = { at_most = 1.0 } }",
            "airspeed_mph",
        ),
        ("if = {}", "if = { height_ft = { below = 1.0 } }", "below"),
        (
            "roll = \"wings-level\"",
            "roll = \"bank-left\"",
            "bank-left",
        ),
        ("thrust = \"toga\"", "thrust = \"max\"", "max"),
        (
            "pitch_target_deg = 15.0",
            "pitch_target_deg = 45.0",
            "rule[1].then.pitch_target_deg",
        ),
        (
            "pitch_target_deg = 15.0",
            "pitch = \"up\", pitch_target_deg = 15.0",
            "rule[1].then",
        ),
        (
            "thrust = \"toga\"",
            "thrust = \"reduce\"",
            "rule[1].then.thrust_lever_pct",
        ),
        ("id = 1", "id = 2", "rule[1].id"),
        (
            "if = {}",
            "if = { pitch_deg = { above = 5.0, at_most = 2.0 } }",
            "rule[1].if.pitch_deg",
        ),
        ("if = {}", "if = { pitch_deg = {} }", "rule[1].if.pitch_deg"),
        (
            "format = \"shearguard-sop/1\"",
            "format = \"sop/0\"",
            "format",
        ),
        ("warning = true", "warning = false", "trigger.warning"),
    ];
    for (from, to, needle) in cases {
        assert!(HAND.contains(from), "{from}");
        let text = HAND.replacen(from, to, 1);
        let e = Sop::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.contains(needle), "`{to}`: {e}");
    }
    let e = Sop::from_toml_str(
        "format = \"shearguard-sop/1\"\ntitle = \"x\"\n[trigger]\nwarning = true\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("rule"), "{e}");
    let e = Sop::load("/nonexistent/sop.toml").unwrap_err().to_string();
    assert!(e.contains("/nonexistent/sop.toml"), "{e}");
}

#[test]
fn instruments_convert_both_ways() {
    for i in Instrument::ALL {
        let v = 1.2345;
        assert!((i.to_si(i.from_si(v)) - v).abs() < 1e-12, "{i:?}");
    }
    assert!((Instrument::AirspeedKt.from_si(75.0) - 145.788).abs() < 1e-3);
    assert!((Instrument::VerticalSpeedFpm.from_si(-5.08) + 1000.0).abs() < 1e-9);
    assert_eq!(round_to(0.1 + 0.2, 0.1), 0.3);
    assert_eq!(Instrument::HeightFt.round(1604.9), 1600.0);
    assert_eq!(Instrument::PitchDeg.round(12.74), 12.5);
    assert_eq!(num_text(-0.0001), "0");
    assert_eq!(num_text(12.5), "12.5");
}

/// The pitch limit round-trips through the file (both writers), is said on the advisory and in
/// the pilots' text, and an unknown limit is refused naming the field.
#[test]
fn the_pitch_limit_round_trips_and_is_said() {
    let mut s = two_rules();
    s.pitch_limit = Some(PitchLimit::StickShaker);
    let text = s.to_toml_string();
    assert!(text.contains("pitch_limit = \"stick-shaker\""), "{text}");
    assert_eq!(Sop::from_toml_str(&text).unwrap(), s);
    assert_eq!(
        Sop::from_toml_str(&toml::to_string(&s).unwrap()).unwrap(),
        s
    );
    assert!(
        s.advisory_lines()
            .iter()
            .any(|l| l == "ALL RULES: NEVER BEYOND STICK SHAKER")
    );
    assert!(
        s.render_markdown()
            .contains("never beyond the stick shaker")
    );
    assert!(!two_rules().to_toml_string().contains("pitch_limit"));
    let bad = text.replace("\"stick-shaker\"", "\"shaker\"");
    let e = Sop::from_toml_str(&bad).unwrap_err().to_string();
    assert!(e.contains("pitch_limit"), "{e}");
}
