//! The flare and the touch-down: an approach flown by an approach mode ends `landed` when the
//! aircraft touches down on the runway within the landing rule (gear down, sink ≤ 10 ft/s,
//! pitch 0–10°, bank ≤ 6°, on the paved surface), and `crashed` on any other ground contact.
//! References: the autoland's exponential flare (engaged at 50 ft, aimed at 2 ft/s) and the
//! touch-down zone of a precision runway (ICAO Annex 14: the first 900 m past the threshold).

use crate::util::calm_ils_text;
use shearguard::approach::{self, reference_speeds};
use shearguard::control;
use shearguard::episode::{self, WarningMode};
use shearguard::scenario::{self, Scenario, ScenarioFile};
use shearguard::sim::aircraft::Aircraft;
use shearguard::sim::atmosphere;
use shearguard::sim::{Outcome, Snapshot};
use std::path::Path;

fn resolve_text(text: &str) -> Result<Scenario, scenario::ScenarioError> {
    let path = Path::new("scenarios/test-landing.toml");
    let file = ScenarioFile::parse(text, path)?;
    scenario::resolve(file, path)
}

/// A calm ILS approach from 300 m on the glidepath at V_app, flown by `mode` with no warning
/// until the ground; `extra` is appended to the file.
fn calm_final(mode: &str, extra: &str) -> String {
    calm_final_from(300.0, mode, extra)
}

/// [`calm_final`] from `h` metres on the glidepath.
fn calm_final_from(h: f64, mode: &str, extra: &str) -> String {
    let ac = Aircraft::b737_800("paper").unwrap();
    let v_app = reference_speeds(&ac).v_app_mps;
    let tas = v_app / atmosphere::isa(h).sigma().sqrt();
    let north = approach::DEFAULT_TCH_M / 3f64.to_radians().tan() - h / 3f64.to_radians().tan();
    calm_ils_text(mode, h, north, 0.0, tas, 150.0) + extra
}

fn fly(sc: &Scenario, seed: Option<u64>) -> (Outcome, Vec<Snapshot>) {
    let mut c = control::build_for("hold", sc).unwrap();
    let f = episode::fly(sc, c.as_mut(), WarningMode::Fixed, seed);
    (
        f.episode.outcome,
        f.episode.rows.iter().map(|r| r.snapshot).collect(),
    )
}

#[test]
fn the_autopilot_flares_and_lands_in_the_touchdown_zone() {
    let sc = resolve_text(&calm_final("autopilot", "")).unwrap();
    assert!(sc.sim.rules.landing.is_some(), "an approach mode lands");
    let (outcome, rows) = fly(&sc, None);
    assert_eq!(outcome, Outcome::Landed);
    assert!(outcome.is_survival());
    let td = rows.last().unwrap();
    let r = &sc.approach.runway;
    let along = r.along_m(&td.position_ned_m);
    // The glidepath meets the ground 291 m past the threshold; the flare floats a little.
    assert!(
        (200.0..=900.0).contains(&along),
        "touch-down {along:.0} m past the threshold"
    );
    assert!(r.cross_m(&td.position_ned_m).abs() < 3.0);
    // Aimed at 2 ft/s (0.61 m/s); the last row is the control instant before contact.
    let sink = -td.vertical_speed_mps;
    assert!(
        (0.2..=1.5).contains(&sink),
        "sink at touch-down {sink:.2} m/s"
    );
    let pitch = td.euler.pitch_rad.to_degrees();
    assert!(
        (0.0..=8.0).contains(&pitch),
        "pitch at touch-down {pitch:.1} deg"
    );
    // Before the flare: on the glidepath at its nominal sink (3° at V_app: ≈ 3.7 m/s).
    let at_100 = rows.iter().find(|s| s.height_m <= 100.0).unwrap();
    assert!((-at_100.vertical_speed_mps - 3.7).abs() < 0.6);
    // The throttle commanded to idle at touch-down (retard at 27 ft).
    let idle = sc.aircraft.profile.throttle_min;
    assert!(
        (td.commands.throttle - idle).abs() < 1e-9,
        "throttle {} at touch-down",
        td.commands.throttle
    );
}

#[test]
fn the_pilot_flown_approach_lands_too() {
    let sc = resolve_text(&calm_final("pilot", "")).unwrap();
    for seed in [1, 2, 3] {
        let (outcome, rows) = fly(&sc, Some(seed));
        let td = rows.last().unwrap();
        assert_eq!(
            outcome,
            Outcome::Landed,
            "seed {seed}: sink {:.2} m/s, pitch {:.1} deg",
            -td.vertical_speed_mps,
            td.euler.pitch_rad.to_degrees()
        );
    }
}

#[test]
fn without_the_landing_rule_every_ground_contact_is_a_crash() {
    // `[outcome] landing = false`: the paper's rule, the same flare ends crashed.
    let sc = resolve_text(&calm_final("autopilot", "[outcome]\nlanding = false\n")).unwrap();
    assert!(sc.sim.rules.landing.is_none());
    assert_eq!(fly(&sc, None).0, Outcome::Crashed);
    // The paper's protocol (trim held, no approach mode) has no landing rule.
    let paper = resolve_text(&calm_final("trim-held", "")).unwrap();
    assert!(paper.sim.rules.landing.is_none());
    // Asking for it there is an error naming the field.
    let e = resolve_text(&calm_final("trim-held", "[outcome]\nlanding = true\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("outcome.landing") && e.contains("test-landing.toml"),
        "{e}"
    );
}

#[test]
fn an_unflared_contact_is_a_crash() {
    // The landing rule is on (an approach mode flies until the warning), but the fixed warning
    // at t = 0 hands over at once to a controller that holds the trim down the glidepath from
    // 100 m: 3.7 m/s at contact, beyond the gear's 10 ft/s.
    let text = calm_final_from(100.0, "autopilot", "")
        .replace("warning_time_s = 1000.0", "warning_time_s = 0.0");
    let sc = resolve_text(&text).unwrap();
    assert!(sc.sim.rules.landing.is_some());
    let (outcome, rows) = fly(&sc, None);
    let td = rows.last().unwrap();
    assert_eq!(
        outcome,
        Outcome::Crashed,
        "sink {:.2} m/s at contact",
        -td.vertical_speed_mps
    );
    assert!(-td.vertical_speed_mps > 3.05);
}
