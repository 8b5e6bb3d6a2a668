//! Dynamics against independent references: closed-form ballistics and conservation laws,
//! Galilean invariance in a uniform wind, the paper's air-relative equations (wind-rate term)
//! against the inertial form, the specific-energy / F-factor relation, and the published
//! 737-800 facts of docs/aircraft.md#checks-against-published-facts (trim, stall speed, modes, TOGA response).

use crate::util::{assert_close, assert_within, scenario};
use nalgebra::{UnitQuaternion, Vector3};
use shearguard::contract::{ControlInput, Controller, Observation};
use shearguard::control::scripted::{Script, ScriptedController};
use shearguard::frames::{self, Euler};
use shearguard::scenario::Scenario;
use shearguard::sim::actuators::{ActuatorState, Controls};
use shearguard::sim::aircraft::Aircraft;
use shearguard::sim::eom::{self, EomForm, ForceSwitches};
use shearguard::sim::linear_modes as modes;
use shearguard::sim::run::{self, EpisodeConfig};
use shearguard::sim::trim::{self, TrimCondition, TrimUnknown};
use shearguard::sim::{Outcome, OutcomeRules, SimConfig, Simulator, Snapshot};
use shearguard::units::{G0_MPS2, mps_to_kt};
use shearguard::wind::{Calm, UniformWind, WindField};

fn free_config(ac: &Aircraft) -> SimConfig {
    let mut c = SimConfig::for_aircraft(ac);
    c.forces = ForceSwitches {
        aero: false,
        thrust: false,
    };
    c.rules = OutcomeRules {
        crash_height_m: -1e9,
        stall_alpha_rad: 10.0,
        terminate_on_stall: false,
        landing: None,
    };
    c
}

fn idle(ac: &Aircraft) -> (ActuatorState, Controls) {
    let c = Controls {
        throttle: 0.5,
        elevator_rad: 0.0,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
    };
    (ActuatorState::steady(&ac.profile, &c), c)
}

/// No aero, no thrust: the CG follows p0 + v0 t + ½ g t² exactly (RK4 is exact for a
/// quadratic), and a tumbling body conserves its angular momentum (in NED) and rotational
/// energy — independent checks of the translational and Euler equations with Ixz.
#[test]
fn free_flight_is_ballistic_and_conserves_angular_momentum() {
    let ac = Aircraft::b737_800("paper").unwrap();
    let cfg = free_config(&ac);
    let q0 = frames::ned_from_body(Euler {
        roll_rad: 0.3,
        pitch_rad: 0.2,
        yaw_rad: -0.7,
    });
    let v0_ned = Vector3::new(60.0, -20.0, -15.0);
    let omega0 = Vector3::new(0.4, -0.25, 0.3);
    let p0 = Vector3::new(100.0, -50.0, -3000.0);
    let x = eom::pack(&p0, &(q0.inverse() * v0_ned), &q0, &omega0, 0.0);
    let (act, cmd) = idle(&ac);
    let mut sim = Simulator::new(ac.clone(), cfg, x, act, cmd, 7.0, &Calm);
    let mass = eom::MassProperties::of(&ac);
    let h_ned = |s: &Simulator| s.attitude() * (mass.inertia_kgm2 * eom::omega(&s.x));
    let energy = |s: &Simulator| {
        let w = eom::omega(&s.x);
        0.5 * w.dot(&(mass.inertia_kgm2 * w))
    };
    let (h0, e0) = (h_ned(&sim), energy(&sim));
    let mut wind = Calm;
    for _ in 0..1000 {
        sim.step(&cmd, &mut wind);
    }
    let t = sim.t_s;
    assert_close("t", t, 10.0, 1e-9);
    let want = p0 + v0_ned * t + Vector3::new(0.0, 0.0, 0.5 * G0_MPS2 * t * t);
    let got = eom::position(&sim.x);
    assert!(
        (got - want).norm() < 1e-6,
        "position {got} vs closed form {want}"
    );
    let v_ned = sim.attitude() * eom::velocity(&sim.x);
    assert!((v_ned - (v0_ned + Vector3::new(0.0, 0.0, G0_MPS2 * t))).norm() < 1e-8);
    let dh = (h_ned(&sim) - h0).norm() / h0.norm();
    assert!(dh < 1e-8, "angular momentum drift {dh}");
    assert!(
        ((energy(&sim) - e0) / e0).abs() < 1e-8,
        "rotational energy drift"
    );
    assert!(
        sim.metrics.max_quaternion_norm_error < 1e-9,
        "quaternion norm error {}",
        sim.metrics.max_quaternion_norm_error
    );
}

fn run_with(
    sc: &Scenario,
    wind: &mut dyn WindField,
    form: EomForm,
    script: &str,
    duration_s: f64,
) -> run::Episode {
    run_at(sc, wind, form, script, duration_s, sc.sim.dt_s, 0.1)
}

fn run_at(
    sc: &Scenario,
    wind: &mut dyn WindField,
    form: EomForm,
    script: &str,
    duration_s: f64,
    dt_s: f64,
    record_period_s: f64,
) -> run::Episode {
    let mut s = sc.clone();
    s.sim.form = form;
    s.sim.dt_s = dt_s;
    fly_script(
        &s,
        wind,
        script,
        s.encounter.warning_time_s,
        &EpisodeConfig {
            duration_s,
            control_period_s: 0.1,
            record_period_s,
        },
    )
}

/// An episode of `sc` from its trim, flown by the `script` (its warning at `warning_time_s`).
fn fly_script(
    sc: &Scenario,
    wind: &mut dyn WindField,
    script: &str,
    warning_time_s: f64,
    config: &EpisodeConfig,
) -> run::Episode {
    let mut sim = sc.simulator(wind);
    let mut ctl = ScriptedController::new(Script::parse(script).unwrap());
    let mut ctx = shearguard::episode::context(sc, 0);
    ctx.control_period_s = config.control_period_s;
    ctl.reset(&ctx);
    run::run_episode(&mut sim, wind, config, &mut |snap| {
        let obs = Observation::from_snapshot(snap);
        let warning_since_s = (snap.t_s + 1e-9 >= warning_time_s).then_some(warning_time_s);
        ctl.command(&ControlInput {
            obs,
            warning_since_s,
        })
    })
}

/// The recorded snapshots in overlapping triples (previous, current, next), for central
/// differences.
fn triples(ep: &run::Episode) -> impl Iterator<Item = (&Snapshot, &Snapshot, &Snapshot)> {
    ep.rows
        .windows(3)
        .map(|w| (&w[0].snapshot, &w[1].snapshot, &w[2].snapshot))
}

/// A uniform, steady, horizontal wind shifts the ground track by W·t and leaves the
/// air-relative motion unchanged (Galilean invariance; wind enters only through air data).
#[test]
fn uniform_wind_moves_the_track_but_not_the_air_relative_motion() {
    let sc = scenario("calm");
    let w = Vector3::new(12.0, -7.0, 0.0);
    for form in [EomForm::Inertial, EomForm::AirRelative] {
        let calm = run_with(&sc, &mut Calm, form, "toga-pitch:12", 30.0);
        let windy = run_with(
            &sc,
            &mut UniformWind { wind_ned_mps: w },
            form,
            "toga-pitch:12",
            30.0,
        );
        assert_eq!(calm.rows.len(), windy.rows.len());
        for (a, b) in calm.rows.iter().zip(&windy.rows) {
            let (a, b) = (&a.snapshot, &b.snapshot);
            assert_close("airspeed", b.airspeed_mps, a.airspeed_mps, 1e-8);
            assert_close("alpha", b.alpha_rad, a.alpha_rad, 1e-10);
            assert_close("pitch", b.euler.pitch_rad, a.euler.pitch_rad, 1e-10);
            assert_close("height", b.height_m, a.height_m, 1e-7);
            let shift = b.position_ned_m - a.position_ned_m - w * a.t_s;
            assert!(
                shift.norm() < 1e-6,
                "{form:?} t={}: track shift error {shift}",
                a.t_s
            );
        }
    }
}

/// The paper's air-relative equations with the wind-rate term Ẇ (from the ring's analytic
/// gradient) and the inertial form give the same trajectory through the downburst.
#[test]
fn seed_air_relative_form_equals_inertial_form_in_a_downburst() {
    let sc = scenario("paper-nominal");
    // 400 Hz so that the RK4 error (the two forms differ only by it) is negligible even where
    // the path grazes the ψ-Rankine core edge, whose gradient has a kink.
    let [a, b] = [EomForm::Inertial, EomForm::AirRelative].map(|form| {
        run_at(
            &sc,
            &mut sc.wind_field(None),
            form,
            "toga-pitch:15",
            40.0,
            0.0025,
            0.1,
        )
    });
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(a.rows.len(), b.rows.len());
    let mut worst: f64 = 0.0;
    for (x, y) in a.rows.iter().zip(&b.rows) {
        let (x, y) = (&x.snapshot, &y.snapshot);
        worst = worst.max((x.height_m - y.height_m).abs());
        assert_close("airspeed", y.airspeed_mps, x.airspeed_mps, 1e-4);
        assert_close("alpha", y.alpha_rad, x.alpha_rad, 1e-5);
        assert!(
            (x.position_ned_m - y.position_ned_m).norm() < 1e-3,
            "t={}",
            x.t_s
        );
    }
    assert!(worst < 1e-3, "height difference {worst} m");
    // The downburst is real: the wind along the path exceeded 10 m/s.
    assert!(a.rows.iter().any(|r| r.snapshot.wind_ned_mps.norm() > 10.0));
}

/// Ẇ along the path (J·v + ∂W/∂t, J analytic for the ring) equals a central finite difference
/// of the wind sampled along the recorded velocity, and the recorded 10 Hz positions agree with
/// it where the field is smooth.
#[test]
fn wind_rate_matches_finite_difference_along_the_path() {
    let sc = scenario("paper-nominal");
    let mut wind = sc.wind_field(None);
    let ep = run_with(&sc, &mut wind, EomForm::Inertial, "toga-pitch:15", 30.0);
    let mut checked = 0;
    for r in &ep.rows {
        let c = &r.snapshot;
        if c.wind_rate_ned_mps2.norm() < 0.2 {
            continue;
        }
        let h = 0.005;
        let v = c.velocity_ned_mps;
        let fd = (wind.wind_ned_mps(&(c.position_ned_m + v * h), c.t_s + h)
            - wind.wind_ned_mps(&(c.position_ned_m - v * h), c.t_s - h))
            / (2.0 * h);
        let err = (fd - c.wind_rate_ned_mps2).norm();
        assert!(
            err < 1e-3 * c.wind_rate_ned_mps2.norm() + 1e-4,
            "t={}: Ẇ {} vs FD {}",
            c.t_s,
            c.wind_rate_ned_mps2,
            fd
        );
        checked += 1;
    }
    assert!(
        checked > 100,
        "only {checked} samples with a noticeable wind rate"
    );
    // Coarser, fully independent: differences of the wind at the recorded positions 0.2 s apart.
    let mut smooth = 0;
    for (p, c, n) in triples(&ep) {
        let fd = (wind.wind_ned_mps(&n.position_ned_m, n.t_s)
            - wind.wind_ned_mps(&p.position_ned_m, p.t_s))
            / (n.t_s - p.t_s);
        // Skip the core edge, where the ψ-Rankine core's gradient has a kink (docs/physics.md#stream-function).
        let curvature =
            (n.wind_rate_ned_mps2 - 2.0 * c.wind_rate_ned_mps2 + p.wind_rate_ned_mps2).norm();
        if c.wind_rate_ned_mps2.norm() < 0.2 || curvature > 0.1 * c.wind_rate_ned_mps2.norm() {
            continue;
        }
        assert!(
            (fd - c.wind_rate_ned_mps2).norm() < 0.05 * c.wind_rate_ned_mps2.norm() + 0.02,
            "t={}: Ẇ {} vs trajectory FD {}",
            c.t_s,
            c.wind_rate_ned_mps2,
            fd
        );
        smooth += 1;
    }
    assert!(smooth > 50, "only {smooth} smooth samples");
}

/// Specific-energy rate in the downburst: d(h + V²/2g)/dt from the recorded trajectory equals
/// the exact energy equation Ė = [T cos α cos β − D cos β + Y sin β] V/W + W_up − v_air·Ẇ/g, and the F-factor
/// form (T − D)V/W − F·V within its small-angle error.
#[test]
fn specific_energy_rate_follows_the_f_factor_relation() {
    let sc = scenario("paper-nominal");
    let mut wind = sc.wind_field(None);
    let ep = run_at(
        &sc,
        &mut wind,
        EomForm::Inertial,
        "toga-pitch:10",
        40.0,
        sc.sim.dt_s,
        sc.sim.dt_s,
    );
    let weight = sc.aircraft.mass_kg * G0_MPS2;
    let e = |s: &Snapshot| s.height_m + s.airspeed_mps * s.airspeed_mps / (2.0 * G0_MPS2);
    let mut diffs = Vec::new();
    let mut max_rate = 0.0f64;
    for (p, c, nx) in triples(&ep) {
        if (nx.t_s - p.t_s - 0.02).abs() > 1e-9 {
            continue;
        }
        // Central difference over ±0.01 s: O(1e-4 s²·Ë) error.
        let e_dot_fd = (e(nx) - e(p)) / (nx.t_s - p.t_s);
        let v = c.airspeed_mps;
        let air_ned = c.velocity_ned_mps - c.wind_ned_mps;
        let (cb, sb) = (c.beta_rad.cos(), c.beta_rad.sin());
        let exact = (c.thrust_n * v * c.alpha_rad.cos() * cb - c.drag_n * v * cb
            + c.side_force_n * v * sb)
            / weight
            - c.wind_ned_mps.z
            - air_ned.dot(&c.wind_rate_ned_mps2) / G0_MPS2;
        // Samples straddling the
        // ψ-Rankine core edge (the gradient, hence Ẇ, jumps there) are skipped.
        let kink = (nx.wind_rate_ned_mps2 - p.wind_rate_ned_mps2).norm() > 1.0;
        assert!(
            kink || (e_dot_fd - exact).abs() < 0.04 + 0.005 * exact.abs(),
            "t={}: Edot {e_dot_fd:.4} vs exact {exact:.4}",
            c.t_s
        );
        let f_form = (c.thrust_n - c.drag_n) * v / weight - c.f_factor * v;
        // F's derivation assumes a small air-relative path angle and neglects the vertical wind
        // acceleration's share V sin γ_a Ẇ_d/g: valid in the downdraft column and outflow, not
        // inside the vortex core, where Ẇ_d reaches tens of m/s².
        if c.air_path_angle_rad.abs() < 6f64.to_radians() && c.wind_rate_ned_mps2.z.abs() < 1.0 {
            diffs.push((e_dot_fd - f_form).abs());
        }
        max_rate = max_rate.max(e_dot_fd.abs());
    }
    assert!(
        max_rate > 5.0,
        "the encounter must drain energy fast (max |Edot| {max_rate})"
    );
    // The F form neglects the thrust inclination (T V (1 − cos α)/W ≈ 0.2 m/s at 8°) and the
    // air-path-angle projections of Ẇ: small on average against |Ė| up to 20+ m/s.
    diffs.sort_by(f64::total_cmp);
    assert!(
        diffs.len() > 1000,
        "{} samples outside the core",
        diffs.len()
    );
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let p90 = diffs[diffs.len() * 9 / 10];
    assert!(
        mean < 0.5 && p90 < 1.0,
        "F-form error: mean {mean:.3}, 90th percentile {p90:.3} m/s (max |Edot| {max_rate:.1})"
    );
}

/// The trim condition at `airspeed_mps` on the flight path angle `gamma_deg`, 500 m above a
/// sea-level field, with the stabiliser at `stabilizer_units` and `unknown` solved for.
fn at_500_m(
    airspeed_mps: f64,
    gamma_deg: f64,
    stabilizer_units: f64,
    unknown: TrimUnknown,
) -> TrimCondition {
    TrimCondition {
        airspeed_mps,
        flight_path_angle_rad: gamma_deg.to_radians(),
        height_m: 500.0,
        field_elevation_m: 0.0,
        stabilizer_units,
        unknown,
    }
}

fn approach_trim(ac: &Aircraft, gamma_deg: f64, v_mps: f64) -> trim::TrimResult {
    let c = at_500_m(v_mps, gamma_deg, ac.stabilizer.units, TrimUnknown::Elevator);
    trim::trim(ac, &c).unwrap()
}

/// docs/aircraft.md#checks-against-published-facts facts 2, 4, 5, 8, 9, 14: trim on the approach and level.
#[test]
fn trim_matches_published_facts() {
    let ac = Aircraft::b737_800("paper").unwrap();
    let t = approach_trim(&ac, -3.0, 75.0);
    for r in t.residuals {
        assert!(r.abs() < 1e-6, "residual {r}");
    }
    assert_within(
        "trim alpha deg (7.0 ± 1.5)",
        t.alpha_rad.to_degrees(),
        5.5,
        8.5,
    );
    assert_within(
        "trim pitch deg on -3 deg (4 ± 1.5)",
        t.pitch_rad.to_degrees(),
        2.5,
        5.5,
    );
    assert!(
        t.elevator_rad.abs() < 0.5 * ac.profile.elevator.max_rad,
        "elevator near saturation in trim"
    );
    assert_within("thrust on -3 deg, kN", t.thrust_n / 1e3, 25.0, 55.0);
    assert_within("L/D", t.lift_to_drag, 7.0, 10.0);
    let level = approach_trim(&ac, 0.0, 75.0);
    assert_within("level thrust, kN", level.thrust_n / 1e3, 60.0, 90.0);
    // Fact 2 (pure physics): q = 3283 Pa, CL required = W/(qS) = 1.534 level; the trim's CL is
    // lower by exactly the thrust's lift share T sin α /(qS).
    let atm = shearguard::sim::atmosphere::isa(500.0);
    let q = 0.5 * atm.density_kgpm3 * 75.0 * 75.0;
    assert_close("qbar", q, 3283.0, 1.5);
    let cl_req = ac.mass_kg * G0_MPS2 / (q * ac.wing_area_m2);
    assert_close("CL required", cl_req, 1.534, 0.003);
    assert_close(
        "level CL + thrust lift",
        level.cl + level.thrust_n * level.alpha_rad.sin() / (q * ac.wing_area_m2),
        cl_req,
        1e-6,
    );
    // Fact 5: the stabiliser that trims with zero elevator lies in 6-9 units.
    let st = trim::trim(&ac, &at_500_m(75.0, -3.0, 7.0, TrimUnknown::Stabilizer)).unwrap();
    assert_within("stabiliser units", st.stabilizer_units, 6.0, 9.0);
    assert_eq!(st.elevator_rad, 0.0);
    // Fact 14: TOGA thrust at 75 m/s, 500 m: 91 ± 5 kN per engine; decreasing with Mach.
    let per_engine = ac.max_thrust_n(atm.sigma(), 75.0 / atm.speed_of_sound_mps) / 2.0;
    assert_within("TOGA per engine kN", per_engine / 1e3, 86.0, 96.0);
    assert_close(
        "SLS per engine",
        ac.max_thrust_n(1.0, 0.0) / 2.0,
        116_990.0,
        1e-6,
    );
    let mut last = f64::INFINITY;
    for i in 0..=30 {
        let t = ac.max_thrust_n(1.0, i as f64 * 0.01);
        assert!(t < last);
        last = t;
    }
}

/// 1-g stall speed in level flight (published profile: its elevator does not limit first),
/// found as the lowest speed whose level trim stays at or below the CL peak.
fn stall_speed_eas_kt(mass_kg: f64) -> f64 {
    let ac = Aircraft::b737_800("published").unwrap().with_mass(mass_kg);
    let alpha_peak = ac.alpha_cl_max_rad;
    let ok = |v: f64| {
        trim::trim(
            &ac,
            &at_500_m(v, 0.0, ac.stabilizer.units, TrimUnknown::Elevator),
        )
        .map(|t| t.alpha_rad <= alpha_peak)
        .unwrap_or(false)
    };
    let (mut lo, mut hi) = (40.0, 75.0);
    assert!(ok(hi) && !ok(lo));
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if ok(mid) { hi = mid } else { lo = mid }
    }
    let atm = shearguard::sim::atmosphere::isa(500.0);
    mps_to_kt(shearguard::sim::atmosphere::eas_from_tas_mps(hi, &atm))
}

/// docs/aircraft.md#checks-against-published-facts facts 6 and 8: stall speeds 115/119/121.5 ± 4 kt EAS at 60/64/66.36 t;
/// V/VSR = 1.19 ± 0.05 at 75 m/s TAS, 500 m, 64 t.
#[test]
fn stall_speeds_match_published_facts() {
    for (m, want) in [(60_000.0, 115.0), (64_000.0, 119.0), (66_360.0, 121.5)] {
        let vs = stall_speed_eas_kt(m);
        assert_close(&format!("stall speed at {m} kg, kt EAS"), vs, want, 4.0);
    }
    let atm = shearguard::sim::atmosphere::isa(500.0);
    let v_eas_kt = mps_to_kt(shearguard::sim::atmosphere::eas_from_tas_mps(75.0, &atm));
    assert_close("V/VSR", v_eas_kt / stall_speed_eas_kt(64_000.0), 1.19, 0.05);
}

/// docs/aircraft.md#checks-against-published-facts facts 3, 10-13: the linear modes about the approach trim.
#[test]
fn modes_match_published_facts() {
    let ac = Aircraft::b737_800("paper").unwrap();
    for gamma in [0.0, -3.0] {
        let t = approach_trim(&ac, gamma, 75.0);
        let m = modes::modes(&ac, &t, 500.0, 0.0).unwrap();
        assert_within("phugoid period s", m.phugoid.period_s.unwrap(), 33.0, 42.0);
        assert_within("phugoid damping", m.phugoid.damping_ratio, 0.02, 0.12);
        // Lanchester's π√2 V/g = 34.0 s is the classic first estimate (within 25 %).
        let lanchester = std::f64::consts::PI * 2f64.sqrt() * 75.0 / G0_MPS2;
        assert_close("Lanchester", lanchester, 34.0, 0.05);
        assert!((m.phugoid.period_s.unwrap() / lanchester - 1.0).abs() < 0.25);
        assert_within(
            "short-period wn",
            m.short_period.natural_frequency_radps,
            0.8,
            1.3,
        );
        assert_within(
            "short-period damping",
            m.short_period.damping_ratio,
            0.4,
            0.7,
        );
        assert_within(
            "Dutch-roll period s",
            m.dutch_roll.period_s.unwrap(),
            5.0,
            8.0,
        );
        assert_within(
            "Dutch-roll damping (no yaw damper)",
            m.dutch_roll.damping_ratio,
            0.05,
            0.15,
        );
        assert_within(
            "roll time constant s",
            m.roll_subsidence.time_constant_s.unwrap(),
            0.5,
            1.2,
        );
        assert!(
            m.spiral.eigenvalue_re.abs() < 0.07,
            "spiral {}",
            m.spiral.eigenvalue_re
        );
        // The alpha-dot filter pole sits near -1/tau, far from the flight modes.
        assert!(m.other_longitudinal.iter().all(|(re, _)| *re < -10.0));
    }
}

/// docs/aircraft.md#checks-against-published-facts facts 17-18 and 16: TOGA from the trimmed approach.
#[test]
fn toga_response_matches_published_facts() {
    let sc = scenario("calm");
    // Stick fixed: θ rises monotonically for ≥ 10 s, and the thrust line below the CG gives a
    // nose-up pitch rate within 2 s.
    let mut wind = Calm;
    let mut sim = sc.simulator(&wind);
    let toga = Controls {
        throttle: 1.0,
        ..sc.initial.trim.controls
    };
    let mut thetas = Vec::new();
    let mut q_positive_by_2s = false;
    for k in 0..1000 {
        sim.step(&toga, &mut wind);
        if k % 10 == 9 {
            thetas.push(frames::euler_of(&sim.attitude()).pitch_rad);
        }
        if sim.t_s <= 2.0 && eom::omega(&sim.x).y > 0.0 {
            q_positive_by_2s = true;
        }
    }
    assert!(q_positive_by_2s, "no nose-up pitch rate within 2 s of TOGA");
    assert!(
        thetas.windows(2).all(|w| w[1] > w[0]),
        "pitch not monotonic over 10 s: {thetas:?}"
    );

    // Pitch attitude held at its trim value (published profile: JSBSim spool; the paper's 2.5 s
    // lag is slower by design): γ crosses 0 within 4-10 s; after spool-up
    // dV/dt + g sin γ ≈ ΔT/m ≈ 2.2 m/s² ± 20 %.
    for profile in ["published", "paper"] {
        let mut file = sc.file.clone();
        file.profile = profile.into();
        let s2 = shearguard::scenario::resolve(file, std::path::Path::new(&sc.source)).unwrap();
        let pitch_deg = s2.initial.trim.pitch_rad.to_degrees();
        let ep = fly_script(
            &s2,
            &mut Calm,
            &format!("toga-pitch:{pitch_deg}"),
            0.0,
            &EpisodeConfig {
                duration_s: 20.0,
                ..Default::default()
            },
        );
        let cross = ep
            .rows
            .iter()
            .find(|r| r.snapshot.flight_path_angle_rad > 0.0)
            .map(|r| r.snapshot.t_s)
            .expect("never climbs");
        if profile == "published" {
            assert_within("gamma crosses 0 at (s)", cross, 4.0, 10.0);
        } else {
            assert_within("gamma crosses 0 at (s), 2.5 s lag", cross, 4.0, 14.0);
        }
        let max_t = s2.aircraft.max_thrust_n(0.95, 0.22);
        let after = ep
            .rows
            .iter()
            .find(|r| r.snapshot.thrust_n > 0.95 * max_t)
            .expect("never spools up");
        let k = ep
            .rows
            .iter()
            .position(|r| r.snapshot.t_s == after.snapshot.t_s)
            .unwrap();
        let (a, b) = (&ep.rows[k - 1].snapshot, &ep.rows[k + 1].snapshot);
        let dvdt = (b.airspeed_mps - a.airspeed_mps) / (b.t_s - a.t_s);
        // With drag unchanged, dV/dt = ΔT/m − g (sin γ − sin γ0) (§7.3: "dV/dt ≈ 2.25 if γ is
        // held at −3°").
        let gamma0 = s2.initial.trim.flight_path_angle_rad;
        let specific_excess =
            dvdt + G0_MPS2 * (after.snapshot.air_path_angle_rad.sin() - gamma0.sin());
        let delta_t = (after.snapshot.thrust_n - s2.initial.trim.thrust_n) / s2.aircraft.mass_kg;
        assert_close(
            &format!("{profile}: dV/dt + g sin γ vs 2.2"),
            specific_excess,
            2.2,
            0.44,
        );
        assert_close(&format!("{profile}: ΔT/m vs 2.2"), delta_t, 2.2, 0.44);
    }

    // Fact 16: steady TOGA climb at Vref30 (146.8 kt CAS ≈ 77.7 m/s TAS at 500 m): gradient
    // ≥ 3.2 % (14 CFR 25.119); 12-20 % expected.
    let ac = Aircraft::b737_800("paper").unwrap();
    let v = 77.7;
    let (mut lo, mut hi) = (0.0f64, 20.0f64);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        let thr = trim::trim(&ac, &at_500_m(v, mid, 7.0, TrimUnknown::Elevator))
            .map(|t| t.throttle)
            .unwrap_or(2.0);
        if thr < 1.0 { lo = mid } else { hi = mid }
    }
    let gradient = lo.to_radians().tan();
    assert_within("TOGA climb gradient", gradient, 0.12, 0.20);
}

/// The quaternion stays unit (RK4 drift per step < 1e-9 before renormalisation) through a
/// rolling, pitching downburst encounter.
#[test]
fn quaternion_stays_unit_in_a_maneuvering_encounter() {
    let sc = scenario("paper-nominal-turbulence");
    let mut wind = sc.wind_field(None);
    let ep = run_with(&sc, &mut wind, EomForm::Inertial, "toga-pitch:15", 40.0);
    assert!(
        ep.metrics.max_quaternion_norm_error < 1e-9,
        "{}",
        ep.metrics.max_quaternion_norm_error
    );
    assert!(
        ep.metrics.peak_abs_roll_rad > 1f64.to_radians(),
        "the encounter should roll the aircraft"
    );
    let q: UnitQuaternion<f64> = frames::ned_from_body(ep.rows.last().unwrap().snapshot.euler);
    assert!((q.quaternion().norm() - 1.0).abs() < 1e-12);
}

/// A NaN in the state is reported as `Diverged`, never propagated.
#[test]
fn divergence_is_an_outcome() {
    let sc = scenario("calm");
    let mut wind = Calm;
    let mut sim = sc.simulator(&wind);
    sim.x[3] = f64::NAN;
    let o = sim.step(&sc.initial.trim.controls, &mut wind);
    assert_eq!(o, Outcome::Diverged);
    assert_eq!(
        sim.step(&sc.initial.trim.controls, &mut wind),
        Outcome::Diverged
    );
}

/// From `sc`'s trim in calm air, hold the elevator at `elevator_rad` and the throttle at
/// `throttle` (the rest at trim) for up to 20 000 steps, stopping at the first terminal outcome;
/// returns the last outcome and the simulator.
fn hold_until_terminal(sc: &Scenario, elevator_rad: f64, throttle: f64) -> (Outcome, Simulator) {
    let controls = Controls {
        elevator_rad,
        throttle,
        ..sc.initial.trim.controls
    };
    let mut wind = Calm;
    let mut sim = sc.simulator(&wind);
    let mut o = Outcome::Running;
    for _ in 0..20_000 {
        o = sim.step(&controls, &mut wind);
        if o.is_terminal() {
            break;
        }
    }
    (o, sim)
}

/// Crash and stall outcomes: the stick-fixed aircraft in the severe burst ends the episode,
/// and the stall rule fires at the profile's 15°.
#[test]
fn outcomes_crash_and_stall() {
    let sc = scenario("calm");
    // Push over: the aircraft dives into the ground.
    let (o, sim) = hold_until_terminal(&sc, 0.2, 0.1);
    assert_eq!(o, Outcome::Crashed);
    assert!(sim.height_m() <= 0.0 && sim.metrics.min_height_m <= 0.0);
    let (o, sim) = hold_until_terminal(&sc, -0.26, 0.1);
    assert_eq!(o, Outcome::Stalled);
    assert!(sim.metrics.max_alpha_rad >= 15f64.to_radians());
    assert!(sim.metrics.time_above_shaker_s > 0.0);
}

/// Prints the stall speeds (for the README's table); `cargo test --release -- --ignored --nocapture print_stall_speeds`.
#[test]
#[ignore]
fn print_stall_speeds() {
    for m in [60_000.0, 64_000.0, 66_360.0] {
        println!("stall speed at {m} kg: {:.2} kt EAS", stall_speed_eas_kt(m));
    }
}

/// Determinism and clean resets: the same seed gives a bit-identical trajectory through the
/// turbulent downburst, from fresh simulators and after re-seeding a used wind field; another
/// seed gives another trajectory.
#[test]
fn same_seed_same_trajectory_and_resets_leave_no_history() {
    let sc = scenario("paper-severe-turbulence");
    let fly = |wind: &mut shearguard::wind::WindSum| {
        fly_script(&sc, wind, "toga-pitch:10", 10.0, &EpisodeConfig::default())
    };
    let mut w1 = sc.wind_field(Some(11));
    w1.reset(11);
    let a = fly(&mut w1);
    // Re-use the same field object after a reset with the same seed.
    w1.reset(11);
    let b = fly(&mut w1);
    let mut w2 = sc.wind_field(Some(11));
    w2.reset(11);
    let c = fly(&mut w2);
    assert_eq!(a, b, "a reset left history behind");
    assert_eq!(a, c, "same seed, different trajectory");
    let mut w3 = sc.wind_field(Some(12));
    w3.reset(12);
    let d = fly(&mut w3);
    assert_ne!(
        a.rows.last().unwrap().snapshot.position_ned_m,
        d.rows.last().unwrap().snapshot.position_ned_m
    );
    // Turbulence is really there: the wind differs between seeds mid-encounter.
    let k = a.rows.len().min(d.rows.len()) / 2;
    assert!((a.rows[k].snapshot.wind_ned_mps - d.rows[k].snapshot.wind_ned_mps).norm() > 0.1);
}
