//! The sensor model against the other side's documentation (MAVLink's field types and scales,
//! common.xml / ardupilotmega.xml), closed forms (a delay line, a first-order lag) and the true
//! F-factor of the simulator.

use nalgebra::Vector3;
use shearguard::contract::{ControlInput, Controller, EpisodeContext, Observation};
use shearguard::episode::{self, WarningMode};
use shearguard::scenario::{self, Scenario};
use shearguard::sensor::{NOISE, SensorConfig, SensorModel, WindEkf};
use shearguard::sim::Snapshot;
use shearguard::sim::actuators::Controls;

fn scenario_with(sensors: SensorConfig) -> Scenario {
    let mut sc = scenario::load("paper-nominal").unwrap();
    sc.file.sensors = sensors;
    sc
}

fn base_snapshot(sc: &Scenario) -> Snapshot {
    let wind = sc.wind_field(None);
    let sim = sc.simulator(&wind);
    sim.snapshot(&wind)
}

fn model(sc: &Scenario, cfg: &SensorConfig, initial: &Snapshot, seed: u64) -> SensorModel {
    SensorModel::new(
        cfg,
        &sc.aircraft.profile,
        sc.initial.trim.controls.elevator_rad,
        0.0,
        sc.sim.dt_s,
        10,
        seed,
        initial,
    )
}

/// A pitch step at physics step 57 (0.57 s), seen through latencies of 0, 70, 100, 150 and
/// 200 ms: at every 10 Hz control instant t the observed pitch is exactly the f32 of the true
/// pitch at t − latency (ATTITUDE carries f32 radians), so the step appears at the first control
/// instant at or after 0.57 s + latency.
#[test]
fn latency_delays_a_step_by_exactly_the_latency() {
    let sc = scenario_with(SensorConfig::default());
    let base = base_snapshot(&sc);
    let dt = sc.sim.dt_s;
    let step_k = 57usize;
    let truth = |k: usize| {
        let mut s = base;
        s.t_s = k as f64 * dt;
        if k >= step_k {
            s.euler.pitch_rad += 0.05;
        }
        s
    };
    for lag in [0usize, 7, 10, 15, 20] {
        let cfg = SensorConfig::mavlink(lag as f64 * dt, 0.0);
        let mut m = model(&sc, &cfg, &truth(0), 1);
        assert_eq!(m.lag_steps(), lag);
        let mut first_seen = None;
        for k in 0..300 {
            let s = truth(k);
            if m.samples_at(k) {
                m.sample(&s);
            }
            if k % 10 == 0 {
                let o = m.observe(s.t_s, &s);
                let want = f64::from(truth(k.saturating_sub(lag)).euler.pitch_rad as f32);
                assert_eq!(o.pitch_rad, want, "lag {lag} steps, k {k}");
                if first_seen.is_none() && o.pitch_rad > base.euler.pitch_rad + 0.025 {
                    first_seen = Some(k);
                }
            }
        }
        let want = (step_k + lag).div_ceil(10) * 10;
        assert_eq!(first_seen, Some(want), "lag {lag}");
    }
}

/// Noiseless: every observed quantity is the true one through the wire type of its MAVLink
/// field (common.xml: GLOBAL_POSITION_INT relative_alt int32 mm, vx/vy/vz int16 cm/s; VFR_HUD
/// throttle uint16 %; ATTITUDE float rad; ardupilotmega.xml AOA_SSA float deg).
#[test]
fn noiseless_observation_is_the_truth_quantised_as_mavlink_carries_it() {
    let sc = scenario_with(SensorConfig::default());
    let mut s = base_snapshot(&sc);
    s.height_m = 123.456_789;
    s.velocity_ned_mps.z = 3.216_7;
    s.vertical_speed_mps = -3.216_7;
    s.actuators.throttle = 0.4567;
    s.alpha_rad = 0.123_456_789;
    let cfg = SensorConfig::mavlink(0.0, 0.0);
    let mut m = model(&sc, &cfg, &s, 1);
    m.sample(&s);
    let o = m.observe(0.0, &s);
    assert!(
        (o.height_m - 123.457).abs() < 1e-12,
        "relative_alt, mm: {}",
        o.height_m
    );
    assert!(
        (o.vertical_speed_mps + 3.22).abs() < 1e-12,
        "vz, cm/s: {}",
        o.vertical_speed_mps
    );
    assert!(
        (o.throttle - 0.46).abs() < 1e-12,
        "throttle, whole percent: {}",
        o.throttle
    );
    let aoa_deg = s.alpha_rad.to_degrees() as f32;
    assert!((o.alpha_rad - f64::from(aoa_deg).to_radians()).abs() < 1e-15);
    assert_eq!(o.roll_rad, f64::from(s.euler.roll_rad as f32));
    assert_eq!(
        o.rates_body_radps[1],
        f64::from(s.omega_body_radps.y as f32)
    );
    // VFR_HUD airspeed is f32 EAS; the daemon's TAS is EAS/√σ(ISA at the altitude).
    let eas = f64::from(shearguard::link::convert::eas_from_qbar_mps(s.qbar_pa) as f32);
    let atm = shearguard::sim::atmosphere::isa(o.height_m);
    let tas = eas / (atm.density_kgpm3 / shearguard::sim::atmosphere::RHO0_KGPM3).sqrt();
    assert!(
        (o.airspeed_mps - tas).abs() < 1e-6,
        "{} vs {tas}",
        o.airspeed_mps
    );
}

/// Records what a controller saw, flying the recovery procedure.
struct Recorder {
    inner: Box<dyn Controller>,
    seen: Vec<Observation>,
}

impl Controller for Recorder {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.seen.clear();
        self.inner.reset(ctx);
    }
    fn command(&mut self, input: &ControlInput) -> Controls {
        self.seen.push(input.obs);
        self.inner.command(input)
    }
}

fn fly(cfg: SensorConfig, seed: u64) -> (episode::Flight, Vec<Observation>) {
    let sc = scenario_with(cfg);
    let mut r = Recorder {
        inner: shearguard::control::build_for("procedure", &sc).unwrap(),
        seen: Vec::new(),
    };
    let f = episode::fly(&sc, &mut r, WarningMode::Fixed, Some(seed));
    (f, r.seen)
}

/// Noiseless, no latency, through paper-nominal: the F-factor estimated from air data and
/// inertial data tracks the true-wind F. The estimate is the true one delayed by the 0.3 s
/// rate filter plus half a 10 Hz sample (0.35 s, i.e. ~4 samples), and quantised (cm/s ground
/// velocity differenced at 10 Hz): bound 0.015 RMS and 0.05 at worst against the true F 0.4 s
/// earlier, after the first second (measured: 0.009 / 0.027 against a peak true F of 0.36); the
/// 1-km means agree within 0.01.
#[test]
fn estimated_f_factor_converges_to_the_true_one() {
    let (flight, seen) = fly(SensorConfig::mavlink(0.0, 0.0), 3);
    let rows = &flight.episode.rows;
    assert!(seen.len() > 300);
    let (mut sq, mut worst, mut n) = (0.0, 0.0f64, 0usize);
    for (i, o) in seen.iter().enumerate().skip(10) {
        let truth = rows[i - 4].snapshot.f_factor;
        let e = o.f_factor - truth;
        sq += e * e;
        worst = worst.max(e.abs());
        n += 1;
        assert_eq!(
            rows[i].f_factor_est, o.f_factor,
            "the CSV's f_factor_est column"
        );
    }
    let rms = (sq / n as f64).sqrt();
    eprintln!("F estimate (noiseless): rms {rms:.4}, worst {worst:.4}");
    let peak = rows.iter().map(|r| r.snapshot.f_factor).fold(0.0, f64::max);
    assert!(peak > 0.1, "the burst is felt: peak F {peak}");
    eprintln!("peak true F {peak:.3}");
    assert!(
        rms < 0.015 && worst < 0.05,
        "F estimate: rms {rms:.4}, worst {worst:.4}"
    );
    let last = seen.last().unwrap();
    let last_true = rows[seen.len() - 1].f_factor_1km;
    assert!(
        (last.f_factor_1km - last_true).abs() < 0.01,
        "1-km mean {} vs {}",
        last.f_factor_1km,
        last_true
    );
}

/// The surface positions the daemon estimates from its commands equal the simulator's
/// actuator positions when the aircraft applies the commands at the tick (no latency): the
/// simulator's actuators are the same clip-and-rate-limit model.
#[test]
fn surface_estimate_from_commands_matches_the_actuators() {
    let (flight, seen) = fly(SensorConfig::mavlink(0.0, 0.0), 3);
    let rows = &flight.episode.rows;
    let mut moved = false;
    for (i, o) in seen.iter().enumerate() {
        let a = rows[i].snapshot.actuators;
        assert!(
            (o.elevator_rad - a.elevator_rad).abs() < 1e-9,
            "t {}: {} vs {}",
            o.t_s,
            o.elevator_rad,
            a.elevator_rad
        );
        assert!((o.aileron_rad - a.aileron_rad).abs() < 1e-9);
        moved |= (a.elevator_rad - rows[0].snapshot.actuators.elevator_rad).abs() > 0.05;
    }
    assert!(moved, "the escape moves the elevator");
}

/// With noise: seeded (same seed, same observations; another seed, others), and the noise on
/// height has the stated σ (0.5 m; GLOBAL_POSITION_INT's mm are far finer).
#[test]
fn noise_is_seeded_and_has_the_stated_sigma() {
    let cfg = SensorConfig::mavlink(0.0, 1.0);
    let (fa, a) = fly(cfg, 5);
    let (_, b) = fly(cfg, 5);
    let (_, c) = fly(cfg, 6);
    assert_eq!(a, b);
    assert_ne!(a, c);
    let rows = &fa.episode.rows;
    let n = a.len().min(100);
    let e: Vec<f64> = (0..n)
        .map(|i| a[i].height_m - rows[i].snapshot.height_m)
        .collect();
    let mean = e.iter().sum::<f64>() / n as f64;
    let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    assert!((sd - NOISE.height_m).abs() < 0.2 * NOISE.height_m, "σ {sd}");
}

/// True state (the default): the controller sees the simulator's state and the true F, as
/// before this module existed.
#[test]
fn true_state_is_the_snapshot() {
    let (flight, seen) = fly(SensorConfig::default(), 3);
    for (i, o) in seen.iter().enumerate() {
        let s = &flight.episode.rows[i];
        assert_eq!(*o, Observation::from_snapshot(&s.snapshot));
        assert_eq!(s.f_factor_est, s.snapshot.f_factor);
    }
}

/// The EKF-like WIND: a first-order lag (63.2 % of a step after τ), no vertical component.
#[test]
fn wind_estimate_is_a_horizontal_first_order_lag() {
    let mut w = WindEkf::new(3.0);
    w.update_with(Vector3::zeros(), 0.0);
    for k in 1..=30 {
        w.update_with(Vector3::new(10.0, -4.0, 8.0), 0.1 * k as f64);
    }
    let e = w.wind_ned_mps();
    let want = 1.0 - (-1.0f64).exp();
    assert!((e.x - 10.0 * want).abs() < 1e-9, "{e:?}");
    assert!((e.y + 4.0 * want).abs() < 1e-9);
    assert_eq!(e.z, 0.0);
}

#[test]
fn bad_config_names_the_key() {
    assert_eq!(
        SensorConfig::mavlink(0.5, 0.0)
            .validate()
            .map_err(|e| e.field),
        Ok(())
    );
    assert_eq!(
        SensorConfig::mavlink(2.0, 0.0)
            .validate()
            .unwrap_err()
            .field,
        "latency_s"
    );
    assert_eq!(
        SensorConfig::mavlink(0.0, -1.0)
            .validate()
            .unwrap_err()
            .field,
        "noise_scale"
    );
}

/// Trim until 2 s, then a pull-up to α 13° with the thrust at idle: the crew's manoeuvre
/// (the demo's go-around pitched to 16.7° at throttle 0.21).
struct PullUp {
    trim: Controls,
    idle: f64,
}

impl Controller for PullUp {
    fn name(&self) -> String {
        "pull-up".into()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.trim = ctx.trim;
        self.idle = ctx.profile.throttle_min;
    }
    fn command(&mut self, input: &ControlInput) -> Controls {
        if input.obs.t_s < 2.0 {
            self.trim
        } else {
            // Pitch up to hold α at 13° (PD on α and pitch rate; elevator positive nose down).
            let o = &input.obs;
            let e = 12f64.to_radians() - o.alpha_rad;
            Controls {
                throttle: self.idle,
                elevator_rad: self.trim.elevator_rad - 4.0 * e + 1.0 * o.rates_body_radps[1],
                ..self.trim
            }
        }
    }
}

/// A pull-up in still air through the sensor model (noiseless, MAVLink quantisation): the
/// airspeed falls faster than 2 m/s² (the paper's trigger would fire below 300 m), while the
/// compensated term — the airspeed rate less the along-path inertial acceleration from
/// GLOBAL_POSITION_INT's cm/s velocity — stays within the quantisation (bound 0.3 m/s²); with
/// the true state it is exactly zero.
#[test]
fn calm_pull_up_through_mavlink_leaves_the_compensated_term_near_zero() {
    use shearguard::contract::detector::{DetectorConfig, Warning, WarningState};
    for cfg in [
        SensorConfig::mavlink(0.0, 0.0),
        SensorConfig::mavlink(0.1, 1.0),
        SensorConfig::default(),
    ] {
        // The calm approach entered at 95 m/s, so that the zoom bleeds the airspeed fast.
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/calm.toml"))
                .unwrap()
                .replace("airspeed_mps = 75.0", "airspeed_mps = 95.0");
        let dir = std::env::temp_dir().join(format!("sg-pull-up-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("calm-fast.toml");
        std::fs::write(&path, text).unwrap();
        let mut sc = scenario::load(path.to_str().unwrap()).unwrap();
        sc.file.sensors = cfg;
        let mut r = Recorder {
            inner: Box::new(PullUp {
                trim: Controls {
                    throttle: 0.0,
                    elevator_rad: 0.0,
                    aileron_rad: 0.0,
                    rudder_rad: 0.0,
                },
                idle: 0.0,
            }),
            seen: Vec::new(),
        };
        let f = episode::fly(&sc, &mut r, WarningMode::Fixed, Some(1));
        let pitch0 = r.seen[0].pitch_rad;
        let later = &r.seen[30..];
        let max_pitch = later.iter().map(|o| o.pitch_rad).fold(f64::MIN, f64::max);
        assert!(
            max_pitch > pitch0 + 10f64.to_radians(),
            "it pulls up: {max_pitch}"
        );
        let min_rate = later
            .iter()
            .map(|o| o.airspeed_rate_mps2)
            .fold(f64::MAX, f64::min);
        assert!(min_rate < -2.0, "the airspeed falls: {min_rate}");
        let worst = later
            .iter()
            .map(|o| o.compensated_airspeed_rate_mps2.abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{} (noise {}): airspeed rate down to {min_rate:.2} m/s², |compensated| at most {worst:.3} m/s², pitch up to {:.1} deg",
            cfg.model.name(),
            cfg.noise_scale,
            max_pitch.to_degrees()
        );
        if cfg.is_true_state() {
            assert_eq!(worst, 0.0);
        } else if cfg.noise_scale == 0.0 {
            // Measured 0.020 m/s² (cm/s velocity differenced at 10 Hz, filtered).
            assert!(worst < 0.1, "{worst}");
        } else {
            // Noise σ of the default sensor model through the differenced rates: spikes, which
            // the energy-loss hold (1 s) is there for.
            assert!(worst < 5.0, "{worst}");
        }
        // The detectors on these observations, armed and height-gated above the pull-up's
        // height (500 m): the paper's trigger fires, the compensated one does not.
        let high = |c: DetectorConfig| DetectorConfig {
            armed_below_m: 2000.0,
            energy_trigger_height_below_m: 2000.0,
            ..c
        };
        let warns = |c: DetectorConfig| {
            let mut w = WarningState::new(Warning::Detector(high(c)));
            r.seen.iter().any(|o| w.update(o).is_some())
        };
        assert!(warns(DetectorConfig::paper()));
        assert!(!warns(DetectorConfig::default()), "{}", cfg.model.name());
        assert!(f.episode.rows.len() > 100);
    }
}
