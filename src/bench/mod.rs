//! Fixed, seeded workloads for `shearguard bench` (speed targets live here, never in tests).

pub mod daemon;
pub mod routing;
pub mod soak;

use crate::scenario;
use crate::sim::Outcome;
use crate::wind::dryden::Dryden;
use crate::wind::vortex_ring::{Core, Kernel, VortexRing};
use crate::wind::{WindField, WindStepContext, WindSum};
use nalgebra::Vector3;
use serde::Serialize;
use std::time::Instant;

/// Result of `bench sim`.
#[derive(Debug, Clone, Serialize)]
pub struct SimBench {
    /// What was stepped.
    pub workload: String,
    /// Kernel of the ring.
    pub kernel: String,
    /// RK4 steps taken.
    pub steps: u64,
    /// Episodes (restarts after each outcome or 40 s).
    pub episodes: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// RK4 steps per second, one thread.
    pub rk4_steps_per_s: f64,
    /// Ring (+ image) wind evaluations per second.
    pub ring_wind_evals_per_s: f64,
    /// Dryden advances per second.
    pub dryden_advances_per_s: f64,
    /// Machine description.
    pub machine: String,
    /// Git revision of the build.
    pub git_revision: String,
    /// Compiler.
    pub rustc: String,
}

use crate::host::machine;

/// Step the paper-nominal encounter (vortex ring with `kernel` + moderate Dryden turbulence,
/// fixed seed) for `steps` RK4 steps on this thread, restarting every episode; then time the
/// ring and Dryden alone.
///
/// # Errors
/// A scenario error (the embedded scenario is valid).
pub fn sim(steps: u64, kernel: Kernel) -> Result<SimBench, scenario::ScenarioError> {
    let sc = scenario::load("paper-nominal-turbulence")?;
    // The scenario's components, with the ring's kernel switched as asked.
    let mut comps: Vec<Box<dyn WindField>> = Vec::new();
    for w in &sc.wind {
        match w {
            scenario::ResolvedWind::VortexRing { ring, .. } => {
                let mut r = *ring;
                r.kernel = kernel;
                if kernel != ring.kernel {
                    // Keep the same maximum downdraft with the other kernel.
                    let (target, _) = ring.axis_max_downdraft();
                    r.scale_to_max_downdraft(target).expect("valid ring");
                }
                comps.push(Box::new(r));
            }
            scenario::ResolvedWind::Dryden { w20_mps, .. } => {
                comps.push(Box::new(Dryden::new(*w20_mps, 7)))
            }
            _ => {}
        }
    }
    let mut wind = WindSum::new(comps);
    let trim = sc.initial.trim.controls;
    let episode_steps = (sc.duration_s / sc.sim.dt_s).round() as u64;
    let mut sim = sc.simulator(&wind);
    let mut done = 0u64;
    let mut episodes = 1u64;
    let mut k = 0u64;
    let t0 = Instant::now();
    while done < steps {
        let o = sim.step(&trim, &mut wind);
        done += 1;
        k += 1;
        if o != Outcome::Running || k >= episode_steps {
            wind.reset(episodes);
            sim = sc.simulator(&wind);
            episodes += 1;
            k = 0;
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    std::hint::black_box(&sim);

    let ring = VortexRing::new(
        600.0,
        360.0,
        2.4e4,
        kernel,
        Core::PsiRankine { radius_m: 150.0 },
    );
    let n_eval = 2_000_000u64;
    let t1 = Instant::now();
    let mut acc = Vector3::zeros();
    for i in 0..n_eval {
        let x = -900.0 + (i % 1800) as f64;
        let p = Vector3::new(x, 300.0, -400.0 + 0.05 * (i % 1000) as f64);
        acc += std::hint::black_box(&ring as &dyn WindField).wind_ned_mps(&p, 0.0);
    }
    std::hint::black_box(acc);
    let ring_rate = n_eval as f64 / t1.elapsed().as_secs_f64();
    let mut dryden = Dryden::new(crate::units::kt_to_mps(30.0), 3);
    let t2 = Instant::now();
    for i in 0..n_eval {
        let ctx = WindStepContext {
            t_s: i as f64 * 0.01,
            dt_s: 0.01,
            position_ned_m: Vector3::new(0.75 * i as f64, 0.0, -400.0 + 0.02 * (i % 10000) as f64),
            velocity_ned_mps: Vector3::new(75.0, 0.0, 3.9),
            airspeed_mps: 75.0 + (i % 100) as f64 * 0.05,
        };
        dryden.advance(&ctx);
    }
    std::hint::black_box(dryden.wind_ned_mps(&Vector3::zeros(), 0.0));
    let dryden_rate = n_eval as f64 / t2.elapsed().as_secs_f64();
    Ok(SimBench {
        workload: "paper-nominal-turbulence: vortex ring (psi-Rankine core) + ground image + Dryden W20 = 30 kt, trim controls held, 100 Hz RK4, inertial form".into(),
        kernel: format!("{kernel:?}").to_lowercase(),
        steps,
        episodes,
        wall_s,
        rk4_steps_per_s: steps as f64 / wall_s,
        ring_wind_evals_per_s: ring_rate,
        dryden_advances_per_s: dryden_rate,
        machine: machine(),
        git_revision: crate::host::GIT_REVISION.into(),
        rustc: crate::host::RUSTC_VERSION.into(),
    })
}

/// Result of `bench campaign`.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignBench {
    /// The suite.
    pub suite: String,
    /// Controller specs.
    pub controllers: Vec<String>,
    /// Cases of the suite.
    pub cases: usize,
    /// Runs flown (cases × controllers).
    pub runs: usize,
    /// Worker threads.
    pub jobs: usize,
    /// Wall time of the best repetition (resolving the cases and flying), s.
    pub wall_s: f64,
    /// Runs per second (best repetition).
    pub runs_per_s: f64,
    /// Repetitions timed.
    pub repeat: u32,
    /// Machine description.
    pub machine: String,
    /// Git revision of the build.
    pub git_revision: String,
}

/// Fly `controllers` over every case of `suite` (nothing written), `repeat` times; the best
/// wall time is reported.
///
/// # Errors
/// The suite, a case or a controller spec is bad.
pub fn campaign(
    suite: &str,
    controllers: &[String],
    jobs: usize,
    repeat: u32,
) -> Result<CampaignBench, crate::eval::campaign::CampaignError> {
    use crate::eval::campaign::{self, CampaignSpec};
    let (s, _) =
        scenario::load_suite(suite).map_err(|source| campaign::CampaignError::Scenario {
            case_id: "suite".into(),
            source: Box::new(source),
        })?;
    let cases = s.expand();
    let mut spec = CampaignSpec::new(controllers.to_vec(), cases.clone());
    spec.jobs = jobs;
    let mut best: Option<campaign::CampaignResult> = None;
    for _ in 0..repeat.max(1) {
        let r = campaign::run(&spec, false)?;
        if best.as_ref().is_none_or(|b| r.wall_s < b.wall_s) {
            best = Some(r);
        }
    }
    let b = best.expect("at least one repetition");
    Ok(CampaignBench {
        suite: suite.to_string(),
        controllers: controllers.to_vec(),
        cases: cases.len(),
        runs: b.rows.len(),
        jobs: b.jobs,
        wall_s: b.wall_s,
        runs_per_s: b.rows.len() as f64 / b.wall_s.max(1e-9),
        repeat: repeat.max(1),
        machine: machine(),
        git_revision: crate::host::GIT_REVISION.to_string(),
    })
}

/// Result of `bench detector`.
#[derive(Debug, Clone, Serialize)]
pub struct DetectorBench {
    /// What was replayed.
    pub workload: String,
    /// Observations fed to each detector.
    pub samples: u64,
    /// The default detector (compensated energy-loss term): ns per observation.
    pub default_ns_per_sample: f64,
    /// The paper's trigger: ns per observation.
    pub paper_ns_per_sample: f64,
    /// Warnings raised over the run by the default (one per replayed episode, a sanity check).
    pub default_warnings: u64,
    /// Machine description.
    pub machine: String,
    /// Git revision of the build.
    pub git_revision: String,
}

/// The detector's cost per sample: the observations of the demo's encounter
/// (`approach-low-severe`, the autopilot flying on into the burst) replayed through
/// `WarningState::update` for `samples` observations, one thread, each pass shifted in time.
///
/// # Errors
/// A scenario error (the embedded scenario is valid).
pub fn detector(samples: u64) -> Result<DetectorBench, scenario::ScenarioError> {
    use crate::contract::Observation;
    use crate::contract::detector::{DetectorConfig, Warning, WarningState};
    let mut sc = scenario::load("approach-low-severe")?;
    sc.encounter.warning_time_s = f64::INFINITY;
    let mut hold = crate::control::build("hold").expect("a built-in controller");
    let f = crate::episode::fly(&sc, hold.as_mut(), crate::episode::WarningMode::Fixed, None);
    let obs: Vec<Observation> = f
        .episode
        .rows
        .iter()
        .map(|r| Observation::from_snapshot(&r.snapshot))
        .collect();
    let span = obs.last().map_or(1.0, |o| o.t_s + 1.0);
    let run = |cfg: DetectorConfig| {
        let t0 = Instant::now();
        let (mut n, mut pass, mut warnings) = (0u64, 0u64, 0u64);
        while n < samples {
            let mut w = WarningState::new(Warning::Detector(cfg));
            let mut warned = false;
            for o in &obs {
                let mut o = *o;
                o.t_s += pass as f64 * span;
                warned |= std::hint::black_box(w.update(&o)).is_some();
                n += 1;
            }
            warnings += u64::from(warned);
            pass += 1;
        }
        (t0.elapsed().as_secs_f64() * 1e9 / n as f64, warnings)
    };
    let (d, default_warnings) = run(sc.detector);
    let (p, _) = run(DetectorConfig::paper());
    Ok(DetectorBench {
        workload: format!(
            "approach-low-severe flown on by the autopilot ({} observations a pass, true state)",
            obs.len()
        ),
        samples,
        default_ns_per_sample: d,
        paper_ns_per_sample: p,
        default_warnings,
        machine: machine(),
        git_revision: crate::host::GIT_REVISION.into(),
    })
}
