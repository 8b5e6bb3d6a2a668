//! Behaviour of the laws in the full 6-DOF model (the paper's approach at 500 m, 75 m/s, −3°)
//! against what each law is defined to do, and their specs' errors.

use super::*;
use crate::control::build;
use nalgebra::Vector3;
use shearguard_core::scenario::Scenario;
use shearguard_core::sim::run::{self, Episode, EpisodeConfig};
use shearguard_core::wind::UniformWind;

fn calm() -> Scenario {
    shearguard_core::scenario::load("calm").unwrap()
}

/// Fly `spec` from the start with the warning active from t = 0, in a uniform steady wind
/// (NED, m/s; z positive down: a downdraft).
fn fly_in(spec: &str, wind_ned_mps: [f64; 3], duration_s: f64) -> Episode {
    let sc = calm();
    let mut wind = UniformWind {
        wind_ned_mps: Vector3::from(wind_ned_mps),
    };
    let mut sim = sc.simulator(&wind);
    let mut c = build(spec).unwrap();
    c.reset(&crate::episode::context(&sc, 0));
    let cfg = EpisodeConfig {
        duration_s,
        control_period_s: sc.control_period_s,
        record_period_s: sc.control_period_s,
    };
    run::run_episode(&mut sim, &mut wind, &cfg, &mut |s| {
        c.command(&ControlInput {
            obs: Observation::from_snapshot(s),
            warning_since_s: Some(0.0),
        })
    })
}

fn rows_after(ep: &Episode, t_s: f64) -> impl Iterator<Item = &shearguard_core::sim::Snapshot> {
    ep.rows
        .iter()
        .map(|r| &r.snapshot)
        .filter(move |s| s.t_s >= t_s)
}

fn shaker_rad() -> f64 {
    calm().aircraft.stick_shaker_alpha_rad
}

#[test]
fn alpha_hold_holds_alpha_at_the_shaker_less_its_margin_in_a_steady_downdraft() {
    for margin_deg in [1.5, 2.5] {
        let ep = fly_in(&format!("alpha-hold:{margin_deg}"), [0.0, 0.0, 14.0], 60.0);
        assert!(ep.rows.last().unwrap().snapshot.t_s > 59.0, "ended early");
        let reference = shaker_rad() - f64::to_radians(margin_deg);
        // After the rotation, in the phugoid that a held α leaves undamped: α within 1.5° of
        // the reference while the pitch ceiling (25°) does not bind (the pitch loop's rate
        // damping offsets α by about 0.75 s × q), and on average within 0.5°.
        let late: Vec<_> = rows_after(&ep, 20.0).collect();
        for s in late
            .iter()
            .filter(|s| s.euler.pitch_rad < 24f64.to_radians())
        {
            assert!(
                (s.alpha_rad - reference).abs() < 1.5f64.to_radians(),
                "margin {margin_deg}: α {:.2}° at {:.1} s, reference {:.2}°",
                s.alpha_rad.to_degrees(),
                s.t_s,
                reference.to_degrees()
            );
        }
        let mean = late.iter().map(|s| s.alpha_rad).sum::<f64>() / late.len() as f64;
        assert!(
            (mean - reference).abs() < 0.5f64.to_radians(),
            "margin {margin_deg}: mean α {:.2}°",
            mean.to_degrees()
        );
        let max_alpha = ep
            .rows
            .iter()
            .map(|r| r.snapshot.alpha_rad)
            .fold(f64::MIN, f64::max);
        assert!(
            max_alpha < reference + 1.5f64.to_radians(),
            "{}",
            max_alpha.to_degrees()
        );
    }
}

#[test]
fn simplified_gamma_guidance_levels_off_within_the_alpha_limit() {
    // Calm air and a steady 6 m/s downdraft (which needs a climb through the air of 4.6° to
    // hold the height): γ → 0 from the −3° approach, α never above the shaker.
    for (w, h_floor) in [(0.0, 485.0), (6.0, 450.0)] {
        let ep = fly_in("sgg:1", [0.0, 0.0, w], 40.0);
        // Within 1.5 m/s (1° at 90 m/s: the loop's lag behind the accelerating TOGA flight).
        for s in rows_after(&ep, 15.0) {
            assert!(
                s.vertical_speed_mps.abs() < 1.5,
                "downdraft {w}: ḣ {:.2} m/s at {:.1} s",
                s.vertical_speed_mps,
                s.t_s
            );
        }
        let max_alpha = ep
            .rows
            .iter()
            .map(|r| r.snapshot.alpha_rad)
            .fold(f64::MIN, f64::max);
        assert!(max_alpha <= shaker_rad() + 0.2f64.to_radians());
        // The transition is quick: the height lost is the arrest of the descent (3.9 m/s, and
        // 9.9 m/s in the downdraft), not a sustained sink.
        let h_min = ep
            .rows
            .iter()
            .map(|r| r.snapshot.height_m)
            .fold(f64::MAX, f64::min);
        assert!(h_min > h_floor, "downdraft {w}: lowest {h_min:.1} m");
    }
}

#[test]
fn simplified_gamma_guidance_in_a_downdraft_beyond_its_power_keeps_alpha_within_the_limit() {
    // A 20 m/s downdraft needs a climb through the air of ~15°, more than TOGA sustains for
    // long: the law trades airspeed for the level path until the α limit (the shaker) holds
    // the attitude; α never passes the shaker.
    let ep = fly_in("sgg:1", [0.0, 0.0, 20.0], 40.0);
    let max_alpha = ep
        .rows
        .iter()
        .map(|r| r.snapshot.alpha_rad)
        .fold(f64::MIN, f64::max);
    assert!(
        max_alpha <= shaker_rad() + 0.3f64.to_radians(),
        "max α {:.2}°",
        max_alpha.to_degrees()
    );
    // It does arrest most of the 24 m/s initial sink.
    assert!(rows_after(&ep, 12.0).all(|s| s.vertical_speed_mps > -8.0));
}

#[test]
fn gamma_guidance_follows_its_reference_less_the_f_factor() {
    // The target law: γ* = clamp(γ_ref − C·F, 0, γ_ref).
    let g = gamma::GammaGuidance::parse("gamma:3:1", "3:1").unwrap();
    assert!((g.gamma_target_rad(0.0) - 3f64.to_radians()).abs() < 1e-12);
    assert!((g.gamma_target_rad(0.02) - (3f64.to_radians() - 0.02)).abs() < 1e-12);
    assert_eq!(g.gamma_target_rad(0.1), 0.0);
    assert_eq!(g.gamma_target_rad(-0.1), 3f64.to_radians());
    // Flown: in a steady downdraft w, F = w/V, so γ → γ_ref − w/V (calm air: γ_ref); within
    // 0.6° (the loop's lag behind the accelerating TOGA flight).
    for w in [0.0, 4.0] {
        let ep = fly_in("gamma:3:1", [0.0, 0.0, w], 50.0);
        for s in rows_after(&ep, 25.0) {
            let gamma = (s.vertical_speed_mps / s.airspeed_mps).asin();
            let expected = (3f64.to_radians() - w / s.airspeed_mps).max(0.0);
            assert!(
                (gamma - expected).abs() < 0.6f64.to_radians(),
                "downdraft {w}: γ {:.2}° at {:.1} s, expected {:.2}°",
                gamma.to_degrees(),
                s.t_s,
                expected.to_degrees()
            );
        }
    }
}

#[test]
fn altitude_guidance_holds_the_commanded_height() {
    for (dh, w) in [(0.0, 0.0), (0.0, 6.0), (30.0, 6.0)] {
        let ep = fly_in(&format!("altitude:{dh}"), [0.0, 0.0, w], 50.0);
        let h_cmd = 500.0 + dh;
        for s in rows_after(&ep, 30.0) {
            assert!(
                (s.height_m - h_cmd).abs() < 8.0,
                "ΔH {dh}, downdraft {w}: h {:.1} m at {:.1} s",
                s.height_m,
                s.t_s
            );
        }
        // The vertical-speed command is bounded: never faster than its limit (plus the loop's
        // overshoot) once the descent is arrested.
        for s in rows_after(&ep, 8.0) {
            assert!(s.vertical_speed_mps.abs() < altitude::VS_LIMIT_MPS + 1.5);
        }
    }
}

#[test]
fn zhao_bryson_holds_the_vertical_velocity_and_gives_it_up_below_the_airspeed_floor() {
    let ep = fly_in("zhao-bryson:2", [0.0, 0.0, 12.0], 60.0);
    for s in rows_after(&ep, 40.0) {
        assert!(
            (s.vertical_speed_mps - 2.0).abs() < 0.3,
            "ḣ {:.2} at {:.1}",
            s.vertical_speed_mps,
            s.t_s
        );
    }
    // The command: ḣ_nom above the floor, 1 m/s less per m/s below it.
    let z = zhao_bryson::ZhaoBryson::parse("zhao-bryson:2:0.8", "2:0.8").unwrap();
    let w = AtWarning {
        height_m: 300.0,
        airspeed_mps: 75.0,
    };
    assert_eq!(z.vertical_speed_command_mps(70.0, &w), 2.0);
    assert!((z.vertical_speed_command_mps(55.0, &w) - (2.0 - 5.0)).abs() < 1e-12);
    // A downdraft too strong to climb in: a higher airspeed floor gives up vertical velocity
    // sooner and keeps more airspeed.
    let min_v = |spec: &str| {
        let ep = fly_in(spec, [0.0, 0.0, 20.0], 30.0);
        rows_after(&ep, 10.0)
            .map(|s| s.airspeed_mps)
            .fold(f64::MAX, f64::min)
    };
    let (high, low) = (min_v("zhao-bryson:2:1"), min_v("zhao-bryson:2:0.7"));
    assert!(
        high > low + 1.0,
        "floor 1.0: {high:.1} m/s, floor 0.7: {low:.1} m/s"
    );
}

#[test]
fn laws_hold_the_trim_before_the_warning_and_command_toga_wings_level_from_it() {
    let sc = calm();
    let wind = UniformWind {
        wind_ned_mps: Vector3::zeros(),
    };
    let sim = sc.simulator(&wind);
    let obs = Observation::from_snapshot(&sim.snapshot(&wind));
    for spec in [
        "alpha-hold:2",
        "gamma:3:1",
        "sgg:1",
        "altitude:0",
        "zhao-bryson:0",
        "guided:6:shaker:speed-0.9@150-450",
    ] {
        let mut c = build(spec).unwrap();
        assert_eq!(c.name(), spec);
        c.reset(&crate::episode::context(&sc, 0));
        let before = c.command(&ControlInput {
            obs,
            warning_since_s: None,
        });
        assert_eq!(before, sc.initial.trim.controls, "{spec}");
        let after = c.command(&ControlInput {
            obs,
            warning_since_s: Some(obs.t_s),
        });
        assert_eq!(after.throttle, sc.aircraft.profile.throttle_max, "{spec}");
        assert!(after.aileron_rad.abs() < 1e-9, "{spec}");
    }
}

#[test]
fn bad_gains_name_the_spec_and_the_gain() {
    let err = |spec: &str| build(spec).err().expect(spec).to_string();
    // Outside the range.
    let e = err("alpha-hold:9");
    assert!(
        e.contains("alpha-hold:9") && e.contains("margin_deg") && e.contains("0..5"),
        "{e}"
    );
    let e = err("gamma:3:4");
    assert!(
        e.contains("gamma:3:4") && e.contains("`c`") && e.contains("0..3"),
        "{e}"
    );
    let e = err("sgg:0.1");
    assert!(e.contains("`k`") && e.contains("0.2..4"), "{e}");
    let e = err("altitude:500");
    assert!(e.contains("dh_m") && e.contains("-60..150"), "{e}");
    let e = err("altitude:0:5");
    assert!(e.contains("k_per_s"), "{e}");
    let e = err("zhao-bryson:2:0.5");
    assert!(e.contains("vmin_ratio") && e.contains("0.7..1"), "{e}");
    // Not a number (NaN and infinity are not numbers here either).
    for spec in ["alpha-hold:abc", "alpha-hold:NaN", "sgg:inf"] {
        let e = err(spec);
        assert!(e.contains(spec) && e.contains("not a number"), "{e}");
    }
    // Missing.
    let e = err("alpha-hold");
    assert!(e.contains("margin_deg") && e.contains("missing"), "{e}");
    let e = err("gamma:3");
    assert!(e.contains("`c`") && e.contains("missing"), "{e}");
    let e = err("zhao-bryson");
    assert!(e.contains("vs_mps") && e.contains("missing"), "{e}");
    // Too many.
    let e = err("sgg:0.5:1");
    assert!(e.contains("at most 1"), "{e}");
    // Defaults and bounds inclusive.
    assert!(build("altitude:0").is_ok() && build("zhao-bryson:-4:1").is_ok());
    assert!(build("alpha-hold:0").is_ok() && build("alpha-hold:5").is_ok());
    // Under the monitor, the same errors.
    let e = err("rta:alpha-hold:9");
    assert!(e.contains("margin_deg"), "{e}");
}

#[test]
fn guided_without_protections_is_the_constant_pitch_law() {
    // `guided:DEG` is the guidance loops at a constant reference; the independent reference is
    // `toga-pitch:DEG` (scripted.rs: its own ramp and hold). The reference passes through f32
    // as a network's output does, so the two agree to rounding, not bit for bit.
    for (deg, w) in [(8.0, 12.0), (15.0, 6.0)] {
        let a = fly_in(&format!("guided:{deg}"), [0.0, 0.0, w], 40.0);
        let b = fly_in(&format!("toga-pitch:{deg}"), [0.0, 0.0, w], 40.0);
        assert_eq!(a.rows.len(), b.rows.len());
        for (x, y) in a.rows.iter().zip(&b.rows) {
            assert!(
                (x.snapshot.height_m - y.snapshot.height_m).abs() < 0.05
                    && (x.snapshot.euler.pitch_rad - y.snapshot.euler.pitch_rad).abs() < 1e-4,
                "{deg} deg at {} s: {} against {} m",
                x.snapshot.t_s,
                x.snapshot.height_m,
                y.snapshot.height_m
            );
        }
    }
}

/// Fly `spec` through paper-severe (the paper's burst, warned at the fixed 10 s, 500 m up):
/// the peak α and the least airspeed after the warning.
fn through_paper_severe(spec: &str) -> (f64, f64) {
    let sc = shearguard_core::scenario::load("paper-severe").unwrap();
    let mut c = build(spec).unwrap();
    let f = crate::episode::fly(&sc, c.as_mut(), crate::episode::WarningMode::Fixed, None);
    let w = f.warning_s.expect("the paper's fixed warning");
    let after = || f.episode.rows.iter().filter(|r| r.snapshot.t_s >= w);
    (
        after()
            .map(|r| r.snapshot.alpha_rad)
            .fold(f64::MIN, f64::max),
        after()
            .map(|r| r.snapshot.airspeed_mps)
            .fold(f64::MAX, f64::min),
    )
}

#[test]
fn guided_with_the_shaker_cap_keeps_alpha_at_the_shaker_where_constant_pitch_stalls() {
    // 15° of pitch through the paper's severe burst: the constant-pitch law flies α through the
    // shaker; the same reference under the pitch-limit indicator stays within the cap's
    // measured lag (0.6° over the shaker on paper-severe, docs/guidance-laws.md).
    let shaker = shaker_rad();
    let (bare, _) = through_paper_severe("toga-pitch:15");
    let (capped, _) = through_paper_severe("guided:15:shaker");
    assert!(
        bare > shaker + 1.0_f64.to_radians(),
        "{}",
        bare.to_degrees()
    );
    assert!(
        capped < shaker + 0.7_f64.to_radians(),
        "{} deg against the shaker's {}",
        capped.to_degrees(),
        shaker.to_degrees()
    );
}

#[test]
fn guided_with_the_speed_protection_gives_up_pitch_for_airspeed() {
    // The same burst at 15°: constant pitch trades the airspeed away; the speed protection
    // (floor 0.9 × the warning airspeed, full authority at every height) keeps more of it.
    let (_, bare) = through_paper_severe("toga-pitch:15");
    let (_, floor) = through_paper_severe("guided:15:speed-0.9");
    assert!(floor > bare + 3.0, "{floor} against {bare} m/s");
}

#[test]
fn a_guided_spec_out_of_its_ranges_is_refused_naming_it() {
    for spec in [
        "guided",
        "guided:16",
        "guided:abc",
        "guided:6:shaker-9",
        "guided:6:speed-0.5",
        "guided:6:speed-0.9@500-100",
    ] {
        let e = build(spec).err().expect(spec).to_string();
        assert!(
            e.contains(spec) && e.contains("expected DEG"),
            "{spec}: {e}"
        );
    }
}
