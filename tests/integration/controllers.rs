//! Baseline controllers: signs, limits and rates, timing from the warning, determinism, and the
//! behaviour that distinguishes them (the procedure's stick-shaker ceiling against the PID's
//! attitude hold).

use crate::util::{assert_within, scenario};
use shearguard::contract::Controller;
use shearguard::control;
use shearguard::episode::{self, Flight, WarningMode};
use shearguard::scenario::Scenario;
use shearguard::sim::Outcome;

fn fly(sc: &Scenario, spec: &str, seed: Option<u64>) -> Flight {
    let mut c: Box<dyn Controller> = control::build_for(spec, sc).unwrap();
    episode::fly(sc, c.as_mut(), WarningMode::Fixed, seed)
}

const SPECS: [&str; 6] = [
    "hold",
    "toga-pitch:15",
    "pid",
    "procedure",
    "pilot",
    "optimal:60",
];

/// Commands and positions respect the actuator profile: commanded surfaces within travel,
/// positions within travel and moving no faster than the rate limits, throttle within the lever
/// range; before the warning every controller holds the trim.
#[test]
fn every_controller_respects_limits_and_holds_trim_before_the_warning() {
    let sc = scenario("paper-severe");
    let p = &sc.aircraft.profile;
    let trim = sc.initial.trim.controls;
    for spec in SPECS {
        let f = fly(&sc, spec, Some(3));
        let rows: Vec<_> = f.episode.rows.iter().map(|r| r.snapshot).collect();
        for w in rows.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let dt = b.t_s - a.t_s;
            if dt <= 0.0 {
                continue;
            }
            for (what, pa, pb, lim) in [
                (
                    "elevator",
                    a.actuators.elevator_rad,
                    b.actuators.elevator_rad,
                    &p.elevator,
                ),
                (
                    "aileron",
                    a.actuators.aileron_rad,
                    b.actuators.aileron_rad,
                    &p.aileron,
                ),
                (
                    "rudder",
                    a.actuators.rudder_rad,
                    b.actuators.rudder_rad,
                    &p.rudder,
                ),
            ] {
                assert!(
                    (pb - pa).abs() <= lim.rate_radps * dt + 1e-12,
                    "{spec}: {what} rate at t={}",
                    b.t_s
                );
                assert!(
                    pb >= lim.min_rad - 1e-12 && pb <= lim.max_rad + 1e-12,
                    "{spec}: {what} travel at t={}",
                    b.t_s
                );
            }
        }
        for s in &rows {
            let c = s.commands;
            assert!(
                c.throttle >= p.throttle_min - 1e-12 && c.throttle <= p.throttle_max + 1e-12,
                "{spec}: throttle {}",
                c.throttle
            );
            for (what, v, lim) in [
                ("elevator", c.elevator_rad, &p.elevator),
                ("aileron", c.aileron_rad, &p.aileron),
                ("rudder", c.rudder_rad, &p.rudder),
            ] {
                assert!(
                    v >= lim.min_rad - 1e-12 && v <= lim.max_rad + 1e-12,
                    "{spec}: {what} command {v} outside travel"
                );
            }
            // The commands recorded at t are those applied over the step that ended at t.
            if s.t_s > 0.05 && s.t_s < sc.encounter.warning_time_s - 0.05 {
                assert_eq!(
                    c, trim,
                    "{spec}: not holding trim before the warning at t={}",
                    s.t_s
                );
            }
        }
    }
}

/// From the warning every escape controller goes to full throttle at once (the pilot model
/// only after its drawn 1.0–1.5 s reaction delay).
#[test]
fn escape_starts_with_toga_at_the_warning() {
    let sc = scenario("paper-nominal");
    let tw = sc.encounter.warning_time_s;
    let trim = sc.initial.trim.controls;
    for spec in ["toga-pitch:15", "pid", "procedure", "pilot", "optimal:60"] {
        let f = fly(&sc, spec, Some(1));
        let after: Vec<_> = f
            .episode
            .rows
            .iter()
            .map(|r| r.snapshot)
            .filter(|s| s.t_s > tw + 0.05)
            .collect();
        let first = after
            .iter()
            .find(|s| s.commands != trim)
            .unwrap_or_else(|| panic!("{spec} never acts"));
        assert_eq!(first.commands.throttle, 1.0, "{spec}: TOGA first");
        let react = first.t_s - tw;
        if spec == "pilot" {
            assert_within("pilot reaction (s)", react, 1.0, 1.5 + 0.2);
        } else {
            assert!(react <= 0.2, "{spec} reacts after {react} s");
        }
    }
}

/// A pull-up is negative elevator, a right-wing-down roll is corrected with negative aileron:
/// fed instruments that stay at 4° pitch and 10° right bank after the warning (so the pitch is
/// far below every escape target), each controller ends up commanding trailing-edge-up elevator
/// and left aileron.
#[test]
fn a_pull_up_is_negative_elevator_and_roll_is_opposed() {
    let sc = scenario("paper-nominal");
    let trim = sc.initial.trim.controls;
    let base = {
        let wind = sc.wind_field(None);
        shearguard::contract::Observation::from_snapshot(&sc.simulator(&wind).snapshot(&wind))
    };
    for spec in ["toga-pitch:15", "pid", "procedure", "pilot"] {
        let mut c = control::build_for(spec, &sc).unwrap();
        c.reset(&episode::context(&sc, 4));
        let mut last = trim;
        for k in 90..=160 {
            let t = k as f64 * 0.1;
            let obs = shearguard::contract::Observation {
                t_s: t,
                pitch_rad: 4f64.to_radians(),
                alpha_rad: 6f64.to_radians(),
                roll_rad: 10f64.to_radians(),
                rates_body_radps: [0.0; 3],
                ..base
            };
            last = c.command(&shearguard::contract::ControlInput {
                obs,
                warning_since_s: (t >= 10.0 - 1e-9).then_some(10.0),
            });
        }
        assert!(
            last.elevator_rad < trim.elevator_rad - 1f64.to_radians(),
            "{spec}: elevator {} deg is not a pull-up",
            last.elevator_rad.to_degrees()
        );
        assert!(
            last.aileron_rad < -1f64.to_radians(),
            "{spec}: aileron {} deg does not oppose a right bank",
            last.aileron_rad.to_degrees()
        );
        assert_eq!(last.throttle, sc.aircraft.profile.throttle_max, "{spec}");
    }
}

/// Wings level: the procedure's aileron opposes the roll (negative correlation over the
/// encounter); the yaw damper opposes the yaw rate (procedure and PID); the PID's heading hold
/// brings the heading back.
#[test]
fn lateral_loops_oppose_roll_and_yaw_rate() {
    let sc = scenario("paper-severe-turbulence");
    for spec in ["pid", "procedure"] {
        let f = fly(&sc, spec, Some(2));
        let rows: Vec<_> = f
            .episode
            .rows
            .iter()
            .map(|r| r.snapshot)
            .filter(|s| s.t_s > sc.encounter.warning_time_s + 1.0)
            .collect();
        let corr = |xs: Vec<f64>, ys: Vec<f64>| {
            let n = xs.len() as f64;
            let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
            let cov: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
            let vx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
            let vy: f64 = ys.iter().map(|y| (y - my).powi(2)).sum();
            cov / (vx * vy).sqrt()
        };
        if spec == "procedure" {
            let r_roll = corr(
                rows.iter().map(|s| s.euler.roll_rad).collect(),
                rows.iter().map(|s| s.commands.aileron_rad).collect(),
            );
            assert!(r_roll < -0.5, "{spec}: aileron/roll correlation {r_roll}");
        } else if f.episode.outcome == Outcome::Running {
            let last = rows.last().unwrap();
            let dpsi = shearguard::frames::wrap_pi(last.euler.yaw_rad - sc.initial.heading_rad);
            assert!(
                dpsi.abs() < 3f64.to_radians(),
                "{spec}: heading off by {} deg at the end",
                dpsi.to_degrees()
            );
        }
        let r_yaw = corr(
            rows.iter().map(|s| s.omega_body_radps.z).collect(),
            rows.iter().map(|s| s.commands.rudder_rad).collect(),
        );
        assert!(
            r_yaw > 0.9,
            "{spec}: the yaw damper must be positive rudder (nose left) for a positive yaw rate: {r_yaw}"
        );
    }
}

/// Same seed, identical episode (including the pilot's random draws); another seed, another
/// pilot.
#[test]
fn controllers_are_deterministic_per_seed() {
    let sc = scenario("paper-nominal-turbulence");
    for spec in ["pid", "procedure", "pilot"] {
        assert_eq!(
            fly(&sc, spec, Some(5)).episode,
            fly(&sc, spec, Some(5)).episode,
            "{spec}"
        );
    }
    let a = fly(&sc, "pilot", Some(5)).episode;
    let b = fly(&sc, "pilot", Some(6)).episode;
    assert_ne!(
        a.rows
            .iter()
            .map(|r| r.snapshot.commands)
            .collect::<Vec<_>>(),
        b.rows
            .iter()
            .map(|r| r.snapshot.commands)
            .collect::<Vec<_>>()
    );
}

/// The procedure's stick-shaker ceiling is what keeps it out of the stall trap: on the severe
/// encounter the PID's 15° hold stalls while the procedure survives, its α never reaching the
/// stall; at the nominal intensity both survive.
#[test]
fn procedure_avoids_the_stall_trap_that_catches_the_pid() {
    let severe = scenario("paper-severe");
    let pid = fly(&severe, "pid", None).episode;
    let proc = fly(&severe, "procedure", None).episode;
    assert_eq!(pid.outcome, Outcome::Stalled);
    assert_eq!(proc.outcome, Outcome::Running);
    assert!(proc.metrics.max_alpha_rad < severe.sim.rules.stall_alpha_rad);
    assert!(
        proc.metrics.time_above_shaker_s > 0.0,
        "the procedure flies at the shaker"
    );
    let nominal = scenario("paper-nominal");
    for spec in ["pid", "procedure"] {
        assert_eq!(
            fly(&nominal, spec, None).episode.outcome,
            Outcome::Running,
            "{spec} at 15 m/s"
        );
    }
}

/// Specs: unknown names and bad arguments are errors naming the spec.
#[test]
fn controller_specs_are_checked() {
    let sc = scenario("calm");
    for bad in [
        "nope",
        "pid:abc",
        "pid:40",
        "pilot:x",
        "optimal:3",
        "toga-pitch",
        "procedure:1",
    ] {
        let e = control::build_for(bad, &sc)
            .err()
            .unwrap_or_else(|| panic!("{bad} accepted"));
        assert!(
            e.to_string().contains(bad.split(':').next().unwrap()),
            "{bad}: {e}"
        );
    }
    for good in SPECS {
        assert!(control::build_for(good, &sc).is_ok(), "{good}");
    }
}

/// The pilot model flies still air without pilot-induced oscillation: ten drawn pilots escape
/// from the calm approach with no stall (regression: a first draft diverged into PIO).
#[test]
fn pilot_model_is_stable_in_still_air() {
    let sc = scenario("calm");
    for seed in 0..10 {
        let f = fly(&sc, &format!("pilot:{seed}"), None).episode;
        assert_eq!(f.outcome, Outcome::Running, "pilot {seed}");
        assert!(
            f.metrics.max_alpha_rad < sc.aircraft.stick_shaker_alpha_rad + 2f64.to_radians(),
            "pilot {seed}: max alpha {}",
            f.metrics.max_alpha_rad.to_degrees()
        );
    }
}
