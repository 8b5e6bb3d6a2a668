//! Behaviour-cloning warm start: before PPO, the actor's mean is regressed onto
//! the optimal bound's commands, flown through the very environment the policy trains in.
//!
//! The teacher is [`shearguard_guidance::control::optimal::OptimalBound`] (it knows the wind: a pitch-attitude
//! schedule optimised per draw with the episode's own warning source), flown in the training
//! [`Env`] on draws of the training mixture with their own seeds ([`DEMO_SEED_BASE`] + k:
//! disjoint from the training episodes' seeds and from `evaluate --draws`), so the demonstrations
//! are the states the policy will see (the sensor model's observation in the run's layout) and
//! the teacher's commands there, mapped to the canonical action. The regression is least
//! squares on the actor's mean (its log σ is left as configured), with Adam and a seeded
//! shuffle. PPO then starts from that actor, with only the critics learning for the first
//! [`WarmStart::critic_warmup_iterations`] iterations (so the untrained critic's advantages do
//! not undo the warm start).
//!
//! In the guidance action space the teacher plans in the policy's own class instead
//! ([`super::teacher`]): a pitch-reference schedule within the policy's pitch range, flown
//! through the environment's guidance loops with TOGA and planned in the training environment
//! itself from the take-over; the labels are its references. A teacher with an α margin
//! (`teacher_alpha_margin_deg`) is planned so in either space.
//!
//! Limitation stated (surface space): the teacher plans with the sensor model as `episode::fly` seeds it, the
//! environment with its own episode seed, so a detector that fires at a slightly different
//! instant shifts the schedule by that much; the demonstrations remain the teacher's commands on
//! the states actually flown.

use super::nn::{Adam, MlpShape, Workspace, clip_global_norm};
use super::teacher::Teacher;
use crate::env::{Env, EnvConfig, EnvError};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use shearguard_core::contract::{ControlInput, Controller};
use shearguard_core::scenario::TrainingMixture;
use shearguard_guidance::control::optimal::{OptimalBound, OptimalOptions};
use shearguard_guidance::format::obs::ActionSpace;

/// The demonstrations' episode seeds are `mix_seed(DEMO_SEED_BASE + k)`.
pub const DEMO_SEED_BASE: u64 = 0xBC00_0000;

/// The warm start's settings (part of the run's definition, so of its checkpoint and its file's
/// `train_config`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    /// Teacher episodes (draws of the training mixture).
    pub draws: usize,
    /// The optimal bound's objective evaluations per draw.
    pub teacher_evaluations: usize,
    /// Passes over the demonstrations.
    pub epochs: usize,
    /// Adam learning rate of the regression.
    pub learning_rate: f64,
    /// Minibatch of the regression.
    pub minibatch: usize,
    /// PPO iterations at the start of the run in which only the critics learn.
    pub critic_warmup_iterations: u64,
    /// DAgger after the behaviour-cloning fit (`learn/dagger.rs`): the student flies, the bound
    /// re-planned from the states it reaches labels them, the rows are aggregated and the actor
    /// refitted; `None` (the default, and what a configuration without the field means): the
    /// behaviour-cloning fit alone.
    #[serde(default)]
    pub dagger: Option<Dagger>,
    /// The teacher's α margin ([`super::teacher::TeacherAlpha`]), degrees below the stick
    /// shaker: its plans are charged for the true α above `shaker − margin`, so that they leave
    /// a student that cannot see the wind ahead that much room; `None` (the default, and what a
    /// configuration without the field means): the bound's own stall rule alone.
    #[serde(default)]
    pub teacher_alpha_margin_deg: Option<f64>,
}

impl Default for WarmStart {
    fn default() -> Self {
        Self {
            draws: 128,
            teacher_evaluations: 400,
            epochs: 40,
            learning_rate: 1e-3,
            minibatch: 256,
            critic_warmup_iterations: 10,
            dagger: None,
            teacher_alpha_margin_deg: None,
        }
    }
}

/// DAgger's settings (part of the warm start, so of the run's definition; see
/// the DAgger module (`learn/dagger.rs`), which flies them; defined here so that the warm start's definition does not
/// import the module that uses it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dagger {
    /// Iterations (student flights, labels, aggregation, refit) after the behaviour-cloning fit.
    pub iterations: usize,
    /// Student episodes per iteration.
    pub student_draws: usize,
    /// Re-planning interval after the take-over, s.
    pub branch_every_s: f64,
    /// Objective evaluations per re-plan.
    pub evaluations: usize,
}

impl Default for Dagger {
    fn default() -> Self {
        Self {
            iterations: 2,
            student_draws: 32,
            branch_every_s: 7.5,
            evaluations: 100,
        }
    }
}

/// The teacher's demonstrations: rows of (observation, canonical action).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Demonstrations {
    /// Observation length.
    pub n_obs: usize,
    /// Raw observations, row-major.
    pub obs: Vec<f32>,
    /// Canonical actions (4 per row).
    pub actions: Vec<f32>,
    /// Episodes flown.
    pub episodes: usize,
    /// Episodes the teacher survived.
    pub survived: usize,
    /// Mean height lost from the take-over to the episode's minimum over every episode flown, m.
    pub mean_height_loss_m: f64,
}

impl Demonstrations {
    /// Rows.
    pub fn len(&self) -> usize {
        self.actions.len() / 4
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

pub use super::teacher::canonical_of;

/// One draw's outcome: its episode (`None`: it ended before the take-over) or the error.
type Flown = (usize, Result<Option<Episode>, EnvError>);

struct Episode {
    obs: Vec<f32>,
    actions: Vec<f32>,
    survived: bool,
    height_loss_m: f64,
}

fn demonstrate(
    mixture: &TrainingMixture,
    cfg: EnvConfig,
    ws: &WarmStart,
    k: usize,
) -> Result<Option<Episode>, EnvError> {
    let seed = shearguard_core::wind::mix_seed(DEMO_SEED_BASE + k as u64);
    let mut env = Env::with_mixture(mixture, cfg)?;
    env.reset(seed)?;
    if env.done() {
        return Ok(None);
    }
    if matches!(cfg.action_space, ActionSpace::Guidance { .. })
        || ws.teacher_alpha_margin_deg.is_some()
    {
        return demonstrate_planned(mixture, cfg, ws, seed, env).map(Some);
    }
    let mut ctx = env.context().clone();
    ctx.detector_warning = cfg.detector_warning;
    let mut teacher = OptimalBound::new(
        env.scenario().clone(),
        OptimalOptions {
            evaluations: ws.teacher_evaluations,
            ..OptimalOptions::default()
        },
    );
    teacher.reset(&ctx);
    let since = env.policy_observation().t_s;
    let takeover_height_m = env.takeover_height_m();
    let (low, high) = env.action_bounds();
    let n_obs = env.obs_len();
    let mut ep = Episode {
        obs: Vec::new(),
        actions: Vec::new(),
        survived: false,
        height_loss_m: 0.0,
    };
    let mut row = vec![0.0f32; n_obs];
    while !env.done() {
        let input = ControlInput {
            obs: *env.policy_observation(),
            warning_since_s: Some(since),
        };
        let c = teacher.command(&input);
        env.write_obs(&mut row);
        ep.obs.extend_from_slice(&row);
        ep.actions.extend_from_slice(&canonical_of(&c, &low, &high));
        env.step_controls(&c);
    }
    let s = env.summary();
    ep.survived = s.success();
    ep.height_loss_m = takeover_height_m - s.min_height_m;
    Ok(Some(ep))
}

/// A demonstration planned in the environment itself ([`super::teacher`]), from the take-over:
/// in the guidance space (in the policy's own class: a pitch-reference schedule in the policy's
/// range through the guidance loops, TOGA; the rows' labels are the plan's references), and in
/// the surface space when the teacher has an α margin. The teacher then flies its plan; the rows
/// are the states flown and its labels there.
fn demonstrate_planned(
    mixture: &TrainingMixture,
    cfg: EnvConfig,
    ws: &WarmStart,
    seed: u64,
    mut env: Env,
) -> Result<Episode, EnvError> {
    let teacher = Teacher::new(mixture, cfg)?.with_alpha_margin_deg(ws.teacher_alpha_margin_deg);
    let since = env.policy_observation().t_s;
    let takeover_height_m = env.takeover_height_m();
    let remaining_s = env.scenario().duration_s - since;
    let mut ep = Episode {
        obs: Vec::new(),
        actions: Vec::new(),
        survived: false,
        height_loss_m: 0.0,
    };
    // The CMA-ES is seeded by the draw's own seed.
    let plan = teacher.plan(seed, &[], remaining_s, ws.teacher_evaluations, seed);
    let Some((schedule, _)) = plan else {
        return Ok(ep);
    };
    let mut follower = teacher.follower(schedule, &env, since);
    let mut row = vec![0.0f32; env.obs_len()];
    while !env.done() {
        env.write_obs(&mut row);
        ep.obs.extend_from_slice(&row);
        ep.actions.extend_from_slice(&follower.step(&mut env));
    }
    let s = env.summary();
    ep.survived = s.success();
    ep.height_loss_m = takeover_height_m - s.min_height_m;
    Ok(ep)
}

/// Fly the optimal bound on `ws.draws` draws of `mixture` in the environment `cfg`, on
/// `threads` threads (the result does not depend on the split); the rows of the episodes it
/// survived are the demonstrations (a failed plan is not one to imitate).
///
/// # Errors
/// An environment error (a draw that does not resolve).
pub fn demonstrations(
    mixture: &TrainingMixture,
    cfg: EnvConfig,
    ws: &WarmStart,
    threads: usize,
) -> Result<Demonstrations, EnvError> {
    let n_obs = cfg.obs_len();
    let threads = threads.clamp(1, ws.draws.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut slots: Vec<Option<Result<Option<Episode>, EnvError>>> = Vec::new();
    slots.resize_with(ws.draws, || None);
    let results: Vec<Vec<Flown>> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..threads)
            .map(|_| {
                let next = &next;
                sc.spawn(move || {
                    let mut out = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= ws.draws {
                            break;
                        }
                        out.push((k, demonstrate(mixture, cfg, ws, k)));
                    }
                    out
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("demonstration thread"))
            .collect()
    });
    for (k, r) in results.into_iter().flatten() {
        slots[k] = Some(r);
    }
    let mut d = Demonstrations {
        n_obs,
        obs: Vec::new(),
        actions: Vec::new(),
        episodes: 0,
        survived: 0,
        mean_height_loss_m: 0.0,
    };
    let mut loss_sum = 0.0;
    for slot in slots {
        if let Some(ep) = slot.expect("every draw flown")? {
            d.episodes += 1;
            loss_sum += ep.height_loss_m;
            // Only the escapes the teacher survived are demonstrations.
            if ep.survived {
                d.survived += 1;
                d.obs.extend(ep.obs);
                d.actions.extend(ep.actions);
            }
        }
    }
    d.mean_height_loss_m = if d.episodes > 0 {
        loss_sum / d.episodes as f64
    } else {
        f64::NAN
    };
    Ok(d)
}

/// What the regression did.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// Mean squared error of the canonical action per epoch (on the data, before each epoch's
    /// updates for the first entry; after each epoch for the rest).
    pub mse_per_epoch: Vec<f64>,
}

fn mse(shape: &MlpShape, params: &[f32], x: &[f32], y: &[f32]) -> f64 {
    let n = y.len() / 4;
    if n == 0 {
        return f64::NAN;
    }
    let mut ws = Workspace::default();
    let mu = shape.forward(params, x, n, &mut ws);
    mu.iter()
        .zip(y)
        .map(|(m, t)| f64::from(m - t).powi(2))
        .sum::<f64>()
        / (n * 4) as f64
}

/// Regress the actor MLP `params` (of `shape`, without log σ) onto the demonstrations, with each
/// observation row normalised by `normalize(raw, out)` (the trainer's observation statistics).
/// Deterministic in `seed`.
pub fn fit(
    shape: &MlpShape,
    params: &mut [f32],
    normalize: &dyn Fn(&[f32], &mut [f32]),
    d: &Demonstrations,
    ws: &WarmStart,
    seed: u64,
) -> FitReport {
    let n = d.len();
    let n_obs = d.n_obs;
    let mut x = vec![0.0f32; n * n_obs];
    for i in 0..n {
        normalize(
            &d.obs[i * n_obs..(i + 1) * n_obs],
            &mut x[i * n_obs..(i + 1) * n_obs],
        );
    }
    let mut rng =
        rand_chacha::ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(seed ^ 0xBC));
    let mut adam = Adam::new(params.len(), 1e-8);
    let mut idx: Vec<usize> = (0..n).collect();
    let mut report = FitReport {
        mse_per_epoch: vec![mse(shape, params, &x, &d.actions)],
    };
    let mut wsp = Workspace::default();
    let mut xb = Vec::new();
    for _ in 0..ws.epochs {
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i);
            idx.swap(i, j);
        }
        for mb in idx.chunks(ws.minibatch.max(1)) {
            let k = mb.len();
            xb.clear();
            for &i in mb {
                xb.extend_from_slice(&x[i * n_obs..(i + 1) * n_obs]);
            }
            let mu = shape.forward(params, &xb, k, &mut wsp).to_vec();
            let mut d_mu = vec![0.0f32; k * 4];
            for (jj, &i) in mb.iter().enumerate() {
                for c in 0..4 {
                    d_mu[jj * 4 + c] = (mu[jj * 4 + c] - d.actions[i * 4 + c]) / k as f32;
                }
            }
            let mut g = vec![0.0f32; params.len()];
            shape.backward(params, &mut wsp, &d_mu, k, &mut g);
            clip_global_norm(&mut [&mut g], 1.0);
            adam.step(params, &g, ws.learning_rate as f32);
        }
        report
            .mse_per_epoch
            .push(mse(shape, params, &x, &d.actions));
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_core::sim::actuators::Controls;
    use shearguard_guidance::format::obs;

    #[test]
    fn canonical_of_inverts_the_physical_mapping() {
        let low = [0.0, -0.4, -0.3, -0.35];
        let high = [1.0, 0.3, 0.3, 0.35];
        for a in [[0.2f32, -0.7, 0.1, 0.9], [-1.0, 1.0, 0.0, -0.5]] {
            let c = obs::controls_of(&obs::to_physical(&a, &low, &high));
            let back = canonical_of(&c, &low, &high);
            for i in 0..4 {
                assert!(
                    (back[i] - a[i]).abs() < 1e-6,
                    "{i}: {} vs {}",
                    back[i],
                    a[i]
                );
            }
        }
        // Outside the bounds: clipped.
        let c = Controls {
            throttle: 2.0,
            elevator_rad: -1.0,
            rudder_rad: 0.0,
            aileron_rad: 0.0,
        };
        let a = canonical_of(&c, &low, &high);
        assert_eq!((a[0], a[1]), (1.0, -1.0));
    }

    #[test]
    fn demonstrations_are_the_teachers_full_thrust_escapes_and_do_not_depend_on_threads() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mixture = TrainingMixture::single(&sc);
        let cfg = EnvConfig::default();
        let ws = WarmStart {
            draws: 2,
            teacher_evaluations: 30,
            ..WarmStart::default()
        };
        let a = demonstrations(&mixture, cfg, &ws, 1).unwrap();
        let b = demonstrations(&mixture, cfg, &ws, 2).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.episodes, 2);
        assert_eq!(a.obs.len(), a.len() * cfg.obs_len());
        // Only survived episodes give rows; the escape runs to the end of the episode.
        assert!(a.survived >= 1, "the bound survives paper-nominal");
        assert_eq!(a.len(), a.survived * 300);
        // The bound flies full thrust (canonical +1 when the maximum is the bound's top), wings
        // level, and every action is inside the canonical box.
        assert!(a.actions.iter().all(|v| (-1.0..=1.0).contains(v)));
        assert!(a.actions.chunks_exact(4).all(|r| (r[0] - 1.0).abs() < 1e-6));
    }

    #[test]
    fn the_regression_fits_a_linear_teacher() {
        // A teacher linear in the observation is inside the MLP's reach: the error must fall by
        // two orders of magnitude, and the same seed gives the same weights.
        let n_obs = 3;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut d = Demonstrations {
            n_obs,
            obs: Vec::new(),
            actions: Vec::new(),
            episodes: 1,
            survived: 1,
            mean_height_loss_m: 0.0,
        };
        for _ in 0..2000 {
            let o: [f32; 3] = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
            d.obs.extend_from_slice(&o);
            d.actions.extend_from_slice(&[
                0.3 * o[0] - 0.1 * o[1],
                0.2 * o[2],
                -0.25 * o[0],
                0.1 * (o[1] + o[2]),
            ]);
        }
        let shape = MlpShape::new(&[3, 32, 32, 4]);
        // The observations are U(−2, 2): scaled to unit variance.
        let norm = |x: &[f32], out: &mut [f32]| {
            for (o, v) in out.iter_mut().zip(x) {
                *o = v * 3f32.sqrt() / 2.0;
            }
        };
        let ws = WarmStart {
            epochs: 30,
            learning_rate: 3e-3,
            minibatch: 64,
            ..WarmStart::default()
        };
        let p0 = shape.init_orthogonal(2f32.sqrt(), 0.01, 11);
        let mut p = p0.clone();
        let r = fit(&shape, &mut p, &norm, &d, &ws, 5);
        let (first, last) = (r.mse_per_epoch[0], *r.mse_per_epoch.last().unwrap());
        assert!(last < first / 100.0, "mse {first} → {last}");
        let mut q = p0;
        fit(&shape, &mut q, &norm, &d, &ws, 5);
        assert_eq!(p, q);
    }
}
