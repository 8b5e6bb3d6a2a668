//! DAgger from the optimal bound: the student flies, the privileged teacher labels the states
//! the student reaches, the labels are aggregated and the student is fitted again (Ross, Gordon &
//! Bagnell, "A Reduction of Imitation Learning and Structured Prediction to No-Regret Online
//! Learning", AISTATS 2011). The teacher sees what the student cannot — the wind field of the
//! episode, turbulence realisation included — as the privileged agent of Chen et al., "Learning
//! by Cheating" (CoRL 2019) and the teacher of Lee et al., "Learning quadrupedal locomotion over
//! challenging terrain" (Science Robotics 2020); the student sees only the sensor model's
//! observation in the run's layout.
//!
//! The teacher is the optimal bound's control class ([`shearguard_guidance::control::optimal`]:
//! full thrust, wings level, a piecewise-linear pitch schedule tracked by the pitch loop, the
//! knots found by the seeded CMA-ES) **re-planned from the state the student reached**: the
//! student's episode is flown, then at every `branch_every_s` after the take-over the episode is
//! re-flown from its seed with the student's own recorded actions up to that instant (the
//! environment is deterministic in its seed and actions, as the checkpoint's resume relies on),
//! and the schedule from there on is optimised against the rest of the episode (objective: the
//! minimum true height after the branch; a crash or stall scores that minus 1000 m minus 50 m
//! per second short of the end, as the bound's). The label of each state the student flew
//! between two branch points is the re-planned follower's command on the student's observation
//! there, mapped to the canonical action — in the guidance action space, the re-planned
//! schedule's pitch reference there (the teacher plans in the student's own class:
//! [`super::teacher`]). Branches whose re-plan does not survive are not
//! labelled (a failed plan is not one to imitate), as in the behaviour-cloning warm start.
//!
//! Cost, stated: a re-plan re-flies the whole episode (approach included) per objective
//! evaluation, so an iteration costs `student_draws × branches × evaluations` episodes.

pub use super::bc::Dagger;
use super::bc::Demonstrations;
use super::nn::{MlpShape, Workspace};
use super::ppo::RunningMeanStd;
use super::teacher::Teacher;
use crate::env::{Env, EnvConfig, EnvError};
use serde::{Deserialize, Serialize};
use shearguard_core::contract::Observation;
use shearguard_core::scenario::TrainingMixture;

/// The student episodes' seeds are `mix_seed(STUDENT_SEED_BASE + 1000·iteration + k)`: disjoint
/// from the training episodes', the demonstrations' and `evaluate --draws`'.
pub const STUDENT_SEED_BASE: u64 = 0xDA66_0000;

/// What one iteration did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DaggerIteration {
    /// Student episodes flown (reaching the take-over).
    pub student_episodes: usize,
    /// Of which the student survived.
    pub student_survived: usize,
    /// The student's mean height lost from the take-over to the episode's minimum, m.
    pub student_mean_height_loss_m: f64,
    /// Re-plans made.
    pub branches: usize,
    /// Re-plans that survive (their states labelled).
    pub branches_labelled: usize,
    /// Rows added to the aggregate.
    pub rows_added: usize,
    /// Rows in the aggregate after the iteration.
    pub rows_total: usize,
    /// Mean squared error of the canonical action on the aggregate after the refit.
    pub mse_after: f64,
}

/// The student's deterministic action: the actor's mean on the normalised observation, clipped
/// to the canonical box.
pub struct Student<'a> {
    /// The actor MLP's shape.
    pub shape: &'a MlpShape,
    /// Its parameters (without log σ).
    pub params: &'a [f32],
    /// The observation normaliser.
    pub rms: &'a RunningMeanStd,
}

impl Student<'_> {
    fn act(&self, raw: &[f32], ws: &mut Workspace) -> [f32; 4] {
        let mut x = vec![0.0f32; raw.len()];
        self.rms.normalize(raw, &mut x);
        let mu = self.shape.forward(self.params, &x, 1, ws);
        std::array::from_fn(|i| mu[i].clamp(-1.0, 1.0))
    }
}

struct Flight {
    seed: u64,
    actions: Vec<[f32; 4]>,
    rows: Vec<f32>,
    observations: Vec<Observation>,
    survived: bool,
    height_loss_m: f64,
}

fn fly_student(
    mixture: &TrainingMixture,
    cfg: EnvConfig,
    student: &Student,
    seed: u64,
) -> Result<Option<Flight>, EnvError> {
    let mut env = Env::with_mixture(mixture, cfg)?;
    env.reset(seed)?;
    if env.done() {
        return Ok(None);
    }
    let n_obs = env.obs_len();
    let takeover_height_m = env.takeover_height_m();
    let mut ws = Workspace::default();
    let mut row = vec![0.0f32; n_obs];
    let mut f = Flight {
        seed,
        actions: Vec::new(),
        rows: Vec::new(),
        observations: Vec::new(),
        survived: false,
        height_loss_m: 0.0,
    };
    while !env.done() {
        env.write_obs(&mut row);
        let a = student.act(&row, &mut ws);
        f.rows.extend_from_slice(&row);
        f.observations.push(*env.policy_observation());
        f.actions.push(a);
        env.step(&a);
    }
    let s = env.summary();
    f.survived = s.success();
    f.height_loss_m = takeover_height_m - s.min_height_m;
    Ok(Some(f))
}

/// What a re-plan needs besides the flight.
struct Replan<'a> {
    dagger: &'a Dagger,
    teacher: Teacher<'a>,
}

/// Re-plan from agent step `j` of `flight`; label the student's states `j..j_end` when the
/// plan survives.
fn relabel(p: &Replan, flight: &Flight, j: usize, j_end: usize) -> Option<Vec<[f32; 4]>> {
    let since = flight.observations[j].t_s;
    let remaining_s =
        (flight.observations.last()?.t_s - since).max(p.teacher.knot_spacing_s()) + 1.0;
    let (schedule, value) = p.teacher.plan(
        flight.seed,
        &flight.actions[..j],
        remaining_s,
        p.dagger.evaluations,
        shearguard_core::wind::mix_seed(flight.seed ^ (j as u64)),
    )?;
    // A surviving plan scores its minimum height (≥ 0); a failed one ≤ −500 m.
    if value < -250.0 {
        return None;
    }
    // The follower needs this draw's trim and limits (the context of the episode).
    let mut env = p.teacher.env().ok()?;
    env.reset(flight.seed).ok()?;
    let mut follower = p.teacher.follower(schedule, &env, since);
    Some(
        flight.observations[j..j_end]
            .iter()
            .map(|obs| follower.label(obs))
            .collect(),
    )
}

/// One DAgger iteration: fly `d.student_draws` student episodes (iteration `it`'s seeds), re-plan
/// from every branch point, and append the labelled rows to `data`, on `threads` threads (the
/// result does not depend on the split).
///
/// # Errors
/// An environment error (a draw that does not resolve).
#[allow(clippy::too_many_arguments)] // the run's pieces, each used once
pub fn iterate(
    mixture: &TrainingMixture,
    cfg: EnvConfig,
    student: &Student,
    d: &Dagger,
    alpha_margin_deg: Option<f64>,
    it: usize,
    threads: usize,
    data: &mut Demonstrations,
) -> Result<DaggerIteration, EnvError> {
    let probe = Env::with_mixture(mixture, cfg)?;
    let period_s = probe.scenario().control_period_s;
    drop(probe);
    let replan = Replan {
        dagger: d,
        teacher: Teacher::new(mixture, cfg)?.with_alpha_margin_deg(alpha_margin_deg),
    };
    let every = ((d.branch_every_s / period_s).round() as usize).max(1);
    let seeds: Vec<u64> = (0..d.student_draws)
        .map(|k| shearguard_core::wind::mix_seed(STUDENT_SEED_BASE + 1000 * it as u64 + k as u64))
        .collect();
    // Each unit of work: one student flight and its branches.
    type Out = Result<Option<(Flight, Vec<Option<Vec<[f32; 4]>>>)>, EnvError>;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let work = |k: usize| -> Out {
        let Some(f) = fly_student(mixture, cfg, student, seeds[k])? else {
            return Ok(None);
        };
        let n = f.actions.len();
        let labels = (0..n)
            .step_by(every)
            .map(|j| relabel(&replan, &f, j, (j + every).min(n)))
            .collect();
        Ok(Some((f, labels)))
    };
    let threads = threads.clamp(1, d.student_draws.max(1));
    let n_draws = seeds.len();
    let mut results: Vec<(usize, Out)> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..threads)
            .map(|_| {
                let (next, work) = (&next, &work);
                sc.spawn(move || {
                    let mut out = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= n_draws {
                            break;
                        }
                        out.push((k, work(k)));
                    }
                    out
                })
            })
            .collect();
        hs.into_iter()
            .flat_map(|h| h.join().expect("DAgger thread"))
            .collect()
    });
    results.sort_by_key(|(k, _)| *k);
    let mut rep = DaggerIteration {
        student_episodes: 0,
        student_survived: 0,
        student_mean_height_loss_m: 0.0,
        branches: 0,
        branches_labelled: 0,
        rows_added: 0,
        rows_total: 0,
        mse_after: f64::NAN,
    };
    let n_obs = data.n_obs;
    let mut loss = 0.0;
    for (_, r) in results {
        let Some((f, labels)) = r? else { continue };
        rep.student_episodes += 1;
        rep.student_survived += usize::from(f.survived);
        loss += f.height_loss_m;
        for (b, l) in labels.into_iter().enumerate() {
            rep.branches += 1;
            let Some(l) = l else { continue };
            rep.branches_labelled += 1;
            let j = b * every;
            for (i, a) in l.iter().enumerate() {
                let row = &f.rows[(j + i) * n_obs..(j + i + 1) * n_obs];
                data.obs.extend_from_slice(row);
                data.actions.extend_from_slice(a);
                rep.rows_added += 1;
            }
        }
    }
    rep.student_mean_height_loss_m = if rep.student_episodes > 0 {
        loss / rep.student_episodes as f64
    } else {
        f64::NAN
    };
    rep.rows_total = data.len();
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Re-flying an episode from its seed with the student's recorded actions reaches the very
    /// state the student reached (what the re-plan's branch relies on), and a labelled branch
    /// labels exactly the student's states between two branch points, with full thrust.
    #[test]
    fn the_branch_replays_the_students_state_and_labels_its_states() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mixture = TrainingMixture::single(&sc);
        let cfg = EnvConfig::default();
        let shape = MlpShape::new(&[cfg.obs_len(), 8, 4]);
        let params = shape.init_orthogonal(2f32.sqrt(), 0.01, 3);
        let mut rms = RunningMeanStd::new(cfg.obs_len());
        let env = Env::with_mixture(&mixture, cfg).unwrap();
        rms.update(&env.obs_vector());
        let student = Student {
            shape: &shape,
            params: &params,
            rms: &rms,
        };
        let f = fly_student(&mixture, cfg, &student, 11).unwrap().unwrap();
        let j = f.actions.len() / 2;
        let mut replay = Env::with_mixture(&mixture, cfg).unwrap();
        replay.reset(11).unwrap();
        for a in &f.actions[..j] {
            replay.step(a);
        }
        assert_eq!(*replay.policy_observation(), f.observations[j]);
        // A plan from the start (j = 0) of the paper-nominal encounter survives; its labels are
        // the states 0..10, full thrust.
        let d = Dagger {
            evaluations: 30,
            ..Dagger::default()
        };
        let p = Replan {
            dagger: &d,
            teacher: Teacher::new(&mixture, cfg).unwrap(),
        };
        let l = relabel(&p, &f, 0, 10).expect("the bound survives paper-nominal from the warning");
        assert_eq!(l.len(), 10);
        assert!(l.iter().all(|a| (a[0] - 1.0).abs() < 1e-6));
    }
}
