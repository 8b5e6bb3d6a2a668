//! The take-off from the runway flown in calm air (and in turbulence) against its stated bounds:
//! the autopilot driven by hand over the simulator so that its stages and the configuration it
//! commands can be read at every control instant.

use super::{INITIAL_PITCH_RAD, Stage};
use crate::episode::autopilot::Autopilot;
use shearguard_core::scenario::{self, Overrides, Scenario};
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::configuration::{
    ConfigurationState, FLAPS_1_FRACTION, FLAPS_UP_FRACTION,
};
use shearguard_core::sim::{Outcome, Snapshot, gear};
use shearguard_core::units::{ft_to_m, kt_to_mps, mps_to_kt};
use shearguard_core::wind::WindField as _;

const BASE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scenarios/nuisance/takeoff-rotation.toml"
);

/// One control instant: the state, the stage and the configuration in force.
struct Row {
    s: Snapshot,
    stage: Stage,
    configuration: ConfigurationState,
    on_runway: bool,
}

fn fly(sc: &Scenario, seed: Option<u64>) -> (Vec<Row>, Outcome, Autopilot) {
    let mut wind = sc.wind_field(seed);
    if let Some(s) = seed {
        wind.reset(s);
    }
    let mut sim = sc.simulator(&wind);
    let mut ap = Autopilot::new(sc);
    let per = (sc.control_period_s / sc.sim.dt_s).round() as usize;
    let mut rows = Vec::new();
    while sim.t_s < sc.duration_s && !sim.outcome.is_terminal() {
        let s = sim.snapshot(&wind);
        let c = ap.command(&s);
        if let Some(cfg) = ap.configuration() {
            sim.set_configuration(cfg);
        }
        rows.push(Row {
            s,
            stage: ap.takeoff().unwrap().stage,
            configuration: sim.configuration_state(),
            on_runway: sim.is_on_runway(),
        });
        for _ in 0..per {
            sim.step(&c, &mut wind);
        }
    }
    (rows, sim.outcome, ap)
}

fn eas(s: &Snapshot) -> f64 {
    s.airspeed_mps
        * shearguard_core::sim::atmosphere::isa(s.height_m)
            .sigma()
            .sqrt()
}

/// Calm air at 79 t: the rotation at V_R at 2–3.5°/s, lift-off within 20 kt of V_R below the
/// tail-strike pitch, the roll on the runway's centre line with no crash, gear up after a
/// positive climb, flaps 1 and up selected at or above the flaps-5 and flaps-1 manoeuvre
/// speeds, flaps up, and the climb going on at the flaps-up manoeuvre speed.
#[test]
fn calm_takeoff_rotates_lifts_off_retracts_and_climbs_within_the_stated_bounds() {
    let sc = scenario::load(BASE).unwrap();
    let run = sc.approach.takeoff_run.expect("a runway start");
    let (rows, outcome, ap) = fly(&sc, None);
    assert_eq!(outcome, Outcome::Running, "survives to the time limit");
    let to = ap.takeoff().unwrap();
    // The roll: on the gear, on the centre line, no crash (the outcome above), below V_R.
    let t_rot = to.rotation_s.expect("rotates");
    for r in rows.iter().filter(|r| r.s.t_s < t_rot) {
        assert!(r.on_runway && r.stage == Stage::Roll);
        assert!(r.s.position_ned_m.y.abs() < 0.5, "{:?}", r.s.position_ned_m);
        assert!(
            (r.s.height_m - gear::CG_HEIGHT_STATIC_M).abs() < 0.2,
            "{}",
            r.s.height_m
        );
        assert!(eas(&r.s) < run.v_r_mps);
    }
    let at_rot = rows.iter().find(|r| r.s.t_s >= t_rot).unwrap();
    assert!(
        (eas(&at_rot.s) - run.v_r_mps).abs() < kt_to_mps(1.0),
        "rotation at {} kt, V_R {} kt",
        mps_to_kt(eas(&at_rot.s)),
        mps_to_kt(run.v_r_mps)
    );
    // The rotation rate: the mean from 2° to 8° of pitch and the peak, within 2–3.5°/s (FCTM:
    // 2–3°/s).
    let t_at = |deg: f64| {
        rows.iter()
            .find(|r| r.s.euler.pitch_rad >= deg.to_radians())
            .unwrap()
            .s
            .t_s
    };
    let mean = 6.0 / (t_at(8.0) - t_at(2.0));
    let peak = rows
        .iter()
        .filter(|r| r.stage == Stage::Rotate)
        .map(|r| r.s.omega_body_radps.y.to_degrees())
        .fold(f64::MIN, f64::max);
    eprintln!(
        "V_R {:.1} kt, rotation mean {mean:.2} deg/s peak {peak:.2} deg/s",
        mps_to_kt(run.v_r_mps)
    );
    assert!(
        (2.0..=3.5).contains(&mean),
        "mean rotation rate {mean} deg/s"
    );
    assert!(
        (2.0..=3.5).contains(&peak),
        "peak rotation rate {peak} deg/s"
    );
    // Lift-off: V_LOF within 3–20 kt above V_R (this model has no ground effect: stated), the
    // pitch there below 12°.
    let lof = rows
        .iter()
        .find(|r| gear::main_wheel_height_m(r.s.height_m, r.s.euler.pitch_rad) > 0.0)
        .expect("lifts off");
    let dv = mps_to_kt(eas(&lof.s) - run.v_r_mps);
    eprintln!(
        "lift-off at {:.1} s, {:.1} kt (V_R + {dv:.1} kt), pitch {:.2} deg, {:.0} m from the start",
        lof.s.t_s,
        mps_to_kt(eas(&lof.s)),
        lof.s.euler.pitch_rad.to_degrees(),
        lof.s.position_ned_m.x - run.start_along_m
    );
    assert!((3.0..=20.0).contains(&dv), "V_LOF - V_R = {dv} kt");
    assert!(
        lof.s.euler.pitch_rad < 12f64.to_radians(),
        "{}",
        lof.s.euler.pitch_rad
    );
    // The gear: selected with a positive climb, after lift-off, up 8 s later.
    let t_gear = to.gear_selected_s.expect("gear selected");
    let g = rows.iter().find(|r| r.s.t_s >= t_gear).unwrap();
    assert!(
        t_gear >= to.lift_off_s.unwrap() + 1.0 - sc.control_period_s - 1e-9
            && g.s.vertical_speed_mps > 1.0,
        "gear at {t_gear} s, lift-off {:?} s, vs {}",
        to.lift_off_s,
        g.s.vertical_speed_mps
    );
    assert!(
        rows.iter()
            .filter(|r| r.s.t_s < t_gear + 7.9)
            .all(|r| !r.configuration.gear_up)
    );
    assert!(
        rows.iter()
            .filter(|r| r.s.t_s > t_gear + 8.1)
            .all(|r| r.configuration.gear_up)
    );
    // Nothing retracts below the acceleration height.
    let [v5, v1, v_up] = run.manoeuvre_speeds_mps;
    for r in &rows {
        if r.s.height_m < run.acceleration_height_m - 1.0 {
            assert_eq!(r.configuration.flap_fraction, 1.0);
        }
    }
    // Flaps 1 selected at or above the flaps-5 speed, up at or above the flaps-1 speed.
    let first = |f: &dyn Fn(&Row) -> bool| rows.iter().find(|r| f(r)).map(|r| eas(&r.s));
    let f1 = first(&|r| r.configuration.flap_fraction > 1.0).expect("flaps 1 selected");
    let fup = first(&|r| r.configuration.flap_fraction > FLAPS_1_FRACTION + 1e-9)
        .expect("flaps up selected");
    assert!(f1 >= v5 - 0.01, "{} vs {v5}", mps_to_kt(f1));
    assert!(fup >= v1 - 0.01, "{} vs {v1}", mps_to_kt(fup));
    let last = rows.last().unwrap();
    assert_eq!(last.configuration.flap_fraction, FLAPS_UP_FRACTION);
    assert_eq!(last.stage, Stage::Climb);
    // The climb goes on above 1,500 ft at the flaps-up speed (± 5 kt), climb thrust.
    assert!(last.s.height_m > ft_to_m(1500.0), "{}", last.s.height_m);
    let tail = rows.iter().filter(|r| r.s.t_s > sc.duration_s - 10.0);
    for r in tail {
        assert!(r.s.vertical_speed_mps > 1.0, "{}", r.s.vertical_speed_mps);
        assert!(r.s.euler.pitch_rad < INITIAL_PITCH_RAD);
    }
    eprintln!(
        "gear selected {t_gear:.1} s; flaps 1 at {:.1} kt (v5 {:.1}), up at {:.1} kt (v1 {:.1}); end {:.0} ft {:.1} kt (v_up {:.1})",
        mps_to_kt(f1),
        mps_to_kt(v5),
        mps_to_kt(fup),
        mps_to_kt(v1),
        last.s.height_m / 0.3048,
        mps_to_kt(eas(&last.s)),
        mps_to_kt(v_up)
    );
    assert!(
        (eas(&last.s) - v_up).abs() < kt_to_mps(5.0),
        "{}",
        mps_to_kt(eas(&last.s))
    );
    assert!(last.s.actuators.throttle < 0.95);
}

/// In turbulence (W20 15, 30 and 45 kt) and at 62 t the take-off survives, lifts off on the
/// runway (no excursion, no crash) and retracts to flaps up.
#[test]
fn takeoff_survives_turbulence_and_the_light_mass() {
    for (w20, mass) in [
        (15.0, 79_000.0),
        (30.0, 62_000.0),
        (45.0, 79_000.0),
        (0.0, 62_000.0),
    ] {
        let mut f = scenario::ScenarioFile::parse(
            &std::fs::read_to_string(BASE).unwrap(),
            std::path::Path::new(BASE),
        )
        .unwrap();
        f.mass_kg = Some(mass);
        f.apply(&Overrides {
            turbulence_w20_kt: Some(w20),
            ..Default::default()
        });
        let sc = scenario::resolve(f, std::path::Path::new(BASE)).unwrap();
        let (rows, outcome, ap) = fly(&sc, Some(91001));
        assert_eq!(outcome, Outcome::Running, "W20 {w20} kt, {mass} kg");
        let lof = rows.iter().position(|r| !r.on_runway).expect("lifts off");
        let to = ap.takeoff().unwrap();
        assert!(to.gear_selected_s.is_some());
        assert!(
            rows[..lof]
                .iter()
                .all(|r| r.s.position_ned_m.y.abs() < 22.5)
        );
        let last = rows.last().unwrap();
        assert_eq!(
            last.configuration.flap_fraction, FLAPS_UP_FRACTION,
            "W20 {w20} kt, {mass} kg"
        );
        assert!(last.s.height_m > ft_to_m(1200.0), "{}", last.s.height_m);
    }
}

/// A take-off from the runway arms the warning at rotation: the base file's fixed warning at
/// 2 s (on the roll) is taken only when the rotation starts, and nothing but the take-off
/// commands the aircraft before it.
#[test]
fn a_warning_is_not_taken_on_the_roll() {
    let sc = scenario::load(BASE).unwrap();
    let (_, _, ap) = fly(&sc, None);
    let t_rot = ap.takeoff().unwrap().rotation_s.unwrap();
    assert!(sc.encounter.warning_time_s < t_rot - 0.5);
    let mut c = Toga;
    let f = crate::episode::fly(&sc, &mut c, crate::episode::WarningMode::Fixed, None);
    let w = f.warning_s.expect("warns");
    assert!(w >= t_rot - 1e-9, "warning at {w} s, rotation at {t_rot} s");
    assert!(w < t_rot + 0.2, "warning at {w} s, rotation at {t_rot} s");
}

/// An escape stand-in: take-off thrust, surfaces neutral.
struct Toga;

impl shearguard_core::contract::Controller for Toga {
    fn name(&self) -> String {
        "toga".into()
    }
    fn reset(&mut self, _: &shearguard_core::contract::EpisodeContext) {}
    fn command(&mut self, _: &shearguard_core::contract::ControlInput) -> Controls {
        Controls {
            throttle: 1.0,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
        }
    }
}
