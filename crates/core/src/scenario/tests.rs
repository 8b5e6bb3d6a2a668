//! The take-off from the runway: its scenario keys (defaults, range checks naming the file and
//! the key) and the ground roll's start against the closed form.

use super::*;
use crate::sim::gear;

const BASE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../scenarios/nuisance/takeoff-rotation.toml"
);

fn text() -> String {
    std::fs::read_to_string(BASE).unwrap()
}

fn resolve_text(t: &str) -> Result<Scenario, ScenarioError> {
    let p = Path::new("takeoff-test.toml");
    resolve(ScenarioFile::parse(t, p)?, p)
}

/// The defaults: the run starts at 1,000 m at V_R − 10 kt, V_R = V2 − 6 kt, the manoeuvre
/// speeds V_ref(flaps 30) + 30/50/70 kt, the acceleration height 1,000 ft; the CG above the
/// runway on the gear.
#[test]
fn runway_start_defaults_and_speeds() {
    let t = text().replace("runway_start_along_m = 1000.0\n", "");
    let sc = resolve_text(&t).unwrap();
    let run = sc.approach.takeoff_run.unwrap();
    let kt = crate::units::kt_to_mps;
    assert_eq!(run.start_along_m, 1000.0);
    assert!((run.v_r_mps - (sc.approach.speeds.v2_mps - kt(6.0))).abs() < 1e-9);
    assert!((run.start_eas_mps - (run.v_r_mps - kt(10.0))).abs() < 1e-9);
    assert!((run.acceleration_height_m - 304.8).abs() < 1e-9);
    let landing = crate::sim::aircraft::Aircraft::b737_800("paper")
        .unwrap()
        .with_mass(79_000.0);
    let v_ref = approach::reference_speeds(&landing).v_ref_mps;
    for (v, add) in run.manoeuvre_speeds_mps.iter().zip([30.0, 50.0, 70.0]) {
        assert!((v - (v_ref + kt(add))).abs() < 1e-9);
    }
    assert_eq!(sc.initial.position_ned_m[0], 1000.0);
    let sim = sc.simulator(&sc.wind_field(None));
    assert!(sim.is_on_runway());
    assert!(
        (sim.height_m() - gear::CG_HEIGHT_STATIC_M).abs() < 0.2,
        "{}",
        sim.height_m()
    );
}

/// Bad values are refused with an error naming the file and the key.
#[test]
fn bad_runway_start_keys_are_refused_naming_the_key() {
    let base = text();
    let cases: Vec<(String, &str)> = vec![
        (
            base.replace(
                "runway_start_along_m = 1000.0",
                "runway_start_along_m = 2500.0",
            ),
            "initial.runway_start_along_m",
        ),
        (
            base.replace(
                "runway_start_along_m = 1000.0",
                "runway_start_along_m = -1.0",
            ),
            "initial.runway_start_along_m",
        ),
        (
            base.replace(
                "runway_start_along_m = 1000.0",
                "runway_start_along_m = 1000.0\nrunway_start_speed_kt = 200.0",
            ),
            "initial.runway_start_speed_kt",
        ),
        (
            base.replace(
                "runway_start_along_m = 1000.0",
                "runway_start_along_m = 1000.0\nrunway_start_speed_kt = nan",
            ),
            "initial.runway_start_speed_kt",
        ),
        (
            base.replace(
                "acceleration_height_ft = 1000.0",
                "acceleration_height_ft = 100.0",
            ),
            "approach.acceleration_height_ft",
        ),
        (
            base.replace("phase = \"takeoff\"", "phase = \"approach\""),
            "initial.start",
        ),
        (
            base.replace("configuration = \"takeoff\"", "configuration = \"landing\""),
            "initial.configuration",
        ),
        (
            base.replace("mode = \"autopilot\"", "mode = \"pilot\""),
            "approach.mode",
        ),
        (
            base.replace("start = \"runway\"", "start = \"runway\"\nheight_m = 10.0"),
            "initial.height_m",
        ),
        (
            base.replace("start = \"runway\"\n", "height_m = 10.0\n"),
            "initial.runway_start_along_m",
        ),
        (
            base.replace(
                "start = \"runway\"\nrunway_start_along_m = 1000.0\n",
                "height_m = 10.0\n",
            ),
            "approach.acceleration_height_ft",
        ),
    ];
    for (t, key) in cases {
        let e = resolve_text(&t).expect_err(key).to_string();
        assert!(e.contains(key), "{key}: {e}");
        assert!(e.contains("takeoff-test.toml"), "{e}");
    }
    // An unknown start is a parse error naming the key.
    let e = resolve_text(&base.replace("start = \"runway\"", "start = \"ramp\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("start"), "{e}");
}

/// The ground roll at its start against the closed form `a = (T − D − μ_r (W − L)) / m` along
/// the runway (the thrust and lift at the start's attitude, a fraction of a degree).
#[test]
fn ground_roll_acceleration_is_the_closed_form() {
    let sc = resolve_text(&text()).unwrap();
    let wind = sc.wind_field(None);
    let mut w = sc.wind_field(None);
    let mut sim = sc.simulator(&wind);
    let s0 = sim.snapshot(&wind);
    let m = sim.aircraft.mass_kg;
    let g = sc.sim.gravity_mps2;
    let th = s0.euler.pitch_rad;
    let lift = s0.qbar_pa * sim.aircraft.wing_area_m2 * s0.cl;
    // Lift and drag in the stability axes at α ≈ θ (calm, level runway): their horizontal parts.
    let a = s0.alpha_rad;
    let horizontal_aero = -s0.drag_n * (a - th).cos() + lift * (a - th).sin();
    let vertical_aero = lift * (a - th).cos() + s0.drag_n * (a - th).sin();
    let normal = m * g - vertical_aero - s0.thrust_n * th.sin();
    let expected = (s0.thrust_n * th.cos() + horizontal_aero - gear::ROLLING_FRICTION * normal) / m;
    let v0 = s0.velocity_ned_mps.x;
    let steps = 5;
    for _ in 0..steps {
        sim.step(&s0.commands, &mut w);
    }
    let s1 = sim.snapshot(&wind);
    let measured = (s1.velocity_ned_mps.x - v0) / (steps as f64 * sc.sim.dt_s);
    assert!(
        (measured - expected).abs() < 0.01 * expected,
        "{measured} vs {expected} m/s^2"
    );
    // A real take-off acceleration: 1.5–2.5 m/s² near V_R at MTOW.
    assert!((1.5..2.5).contains(&measured), "{measured}");
    // The gear carries what the lift does not.
    assert!(s0.height_m > 2.5 && s1.vertical_speed_mps.abs() < 0.05);
}
