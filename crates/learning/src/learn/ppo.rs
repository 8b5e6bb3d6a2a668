//! PPO for continuous control (MR-PPO: the seed's manual reward) and AR-PPO (the same PPO on a
//! learned linear reward `r_η = Σ sign_j η_j φ_j` whose weights follow the meta-gradient of the
//! sparse episodic objective).
//!
//! PPO, as CleanRL's `ppo_continuous_action.py` (`shared/reference/algorithms.md` §2): separate
//! actor and critic MLPs (2×64 tanh), orthogonal init (√2 hidden, 0.01 actor output, 1 critic
//! output), a state-independent log-σ, Gaussian actions sampled unbounded and clipped only by the
//! environment (the unclipped sample is stored), GAE(γ, λ), per-minibatch advantage
//! normalisation (unbiased std), the clipped surrogate, the clipped value loss, an entropy bonus,
//! one global gradient-norm clip over both networks, Adam (ε 1e-5), linear learning-rate
//! annealing, observation normalisation (running mean/var, clip ±10; exported in the graph) and
//! reward scaling by the running std of the discounted return. Two deviations, both for
//! bit-reproducible multi-threaded runs: the observation statistics are frozen during a rollout
//! and updated after it in a fixed order; minibatch gradients are computed in two fixed halves
//! on two threads and summed in order.
//!
//! Ablation switch `ppo.critic` ([`CriticInput`], issue 12 §1): with `privileged` both critics
//! (inner and meta) read the normalised observation followed by the normalised true state the
//! policy cannot see ([`env::Env::write_privileged`]: the wind and its rate, true height,
//! airspeed, α, γ, F, time since take-over), with its own running statistics frozen during a
//! rollout like the observation's; the truncation and rollout bootstraps use the privileged
//! input of that state. The actor — and so the exported policy — sees the observation only.
//! The default (`observation`) is bit-identical to the runs before the switch existed.
//!
//! AR-PPO (§1.4–1.8): η = η0 ⊙ exp(ζ), with η0 the manual weights (so AR-PPO starts as MR-PPO)
//! and ζ_alive frozen at 0 (the normalised advantage makes η's scale unidentifiable). After the
//! PPO update on batch B_k (θ_k → θ_{k+1}), the next batch B_{k+1} — an on-policy sample of
//! θ_{k+1} — gives the meta policy-gradient `g = (1/N) Σ Â^meta_t ∇θ log π_{θ_{k+1}}(a_t|s_t)`
//! with Â^meta from GAE on the sparse meta reward and its own critic (LIRPG's V_ex). The one-step
//! look-ahead's sensitivity is linear in η: `∇η J ≈ α/N Σ_t c_t ∂Â_t/∂η` on B_k, with
//! `c_t = (P ⊙ g)·∇θ log π_{θ_k}(a_t|s_t)` computed exactly by a forward-mode directional
//! derivative (P: Adam's frozen preconditioner, α: the learning rate × the number of minibatch
//! steps), and `∂Â_t/∂η` from the feature-GAE Ψ_t through the batch normalisation. ζ ascends
//! `η ⊙ ∇η J` with its own Adam, clipped, and bounded to ±3.

use super::nn::{Activation, Adam, MlpShape, Workspace, clip_global_norm};
use crate::env::{self, EnvConfig, EpisodeSummary, FEATURE_SIGNS, MANUAL_WEIGHTS, N_FEATURES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use shearguard_core::scenario::Scenario;

/// ½·ln(2π).
const HALF_LN_2PI: f64 = 0.918_938_533_204_672_8;

/// Which learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// PPO on the seed's fixed manual reward.
    MrPpo,
    /// PPO on the meta-learned reward.
    ArPpo,
}

impl Algorithm {
    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::MrPpo => "mr-ppo",
            Self::ArPpo => "ar-ppo",
        }
    }

    /// Parse `mr-ppo` / `ar-ppo`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "mr-ppo" => Some(Self::MrPpo),
            "ar-ppo" => Some(Self::ArPpo),
            _ => None,
        }
    }
}

/// What the critics (the inner and the meta critic) see. The actor, and so the policy file,
/// always sees the observation only.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriticInput {
    /// The policy's normalised observation (symmetric actor-critic; every run before issue 12).
    #[default]
    Observation,
    /// The asymmetric critic: the normalised observation followed by the normalised true state
    /// the policy cannot see ([`env::Env::write_privileged`], [`env::PRIVILEGED_FIELDS`]),
    /// with its own running statistics.
    Privileged,
}

impl CriticInput {
    /// Its name on the command line (`obs` / `privileged`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Observation => "obs",
            Self::Privileged => "privileged",
        }
    }

    /// Parse `obs` / `privileged`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "obs" | "observation" => Some(Self::Observation),
            "privileged" => Some(Self::Privileged),
            _ => None,
        }
    }

    /// Extra critic inputs beyond the observation.
    pub fn extra_len(self) -> usize {
        match self {
            Self::Observation => 0,
            Self::Privileged => env::PRIVILEGED_LEN,
        }
    }
}

/// PPO hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoConfig {
    /// Parallel environments.
    pub num_envs: usize,
    /// Steps per environment per rollout.
    pub num_steps: usize,
    /// Minibatch size.
    pub minibatch: usize,
    /// Epochs over each batch.
    pub epochs: usize,
    /// Discount.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Initial learning rate (annealed linearly to 0 over the run).
    pub learning_rate: f64,
    /// Clip ε (policy and value).
    pub clip: f64,
    /// Value-loss coefficient.
    pub vf_coef: f64,
    /// Entropy coefficient.
    pub ent_coef: f64,
    /// Global gradient-norm limit.
    pub max_grad_norm: f64,
    /// Hidden widths (both networks).
    pub hidden: Vec<usize>,
    /// Initial log σ of the canonical action (σ = e^this).
    pub init_log_std: f64,
    /// Scale rewards by the running std of the discounted return.
    pub normalize_reward: bool,
    /// Worker threads for rollouts and gradients.
    pub threads: usize,
    /// The hidden layers' tanh in training. New runs: `rational-tanh`; a configuration or
    /// checkpoint without the field (the shipped paper-protocol runs) means `libm-tanh`.
    #[serde(default = "Activation::legacy")]
    pub activation: Activation,
    /// What the critics see (absent in older configurations: the observation).
    #[serde(default)]
    pub critic: CriticInput,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            num_envs: 32,
            num_steps: 128,
            minibatch: 512,
            epochs: 5,
            gamma: 0.99,
            gae_lambda: 0.95,
            learning_rate: 3e-4,
            clip: 0.2,
            vf_coef: 0.5,
            ent_coef: 0.0,
            max_grad_norm: 0.5,
            hidden: vec![64, 64],
            init_log_std: -1.0,
            normalize_reward: true,
            threads: 2,
            activation: Activation::RationalTanh,
            critic: CriticInput::Observation,
        }
    }
}

/// AR-PPO's meta-learner settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetaConfig {
    /// Adam learning rate on ζ (η = η0·e^ζ).
    pub learning_rate: f64,
    /// Clip of ‖∇ζ‖.
    pub max_grad_norm: f64,
    /// |ζ_j| ≤ this.
    pub zeta_bound: f64,
    /// Discount of the meta critic.
    pub gamma: f64,
    /// GAE λ of the meta advantage.
    pub gae_lambda: f64,
}

impl Default for MetaConfig {
    fn default() -> Self {
        Self {
            learning_rate: 0.01,
            max_grad_norm: 0.5,
            zeta_bound: 3.0,
            gamma: 0.99,
            gae_lambda: 0.95,
        }
    }
}

/// Everything a run is defined by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Learner.
    pub algorithm: Algorithm,
    /// Environment.
    pub env: EnvConfig,
    /// PPO.
    pub ppo: PpoConfig,
    /// Meta-learner (AR-PPO).
    pub meta: MetaConfig,
    /// Seed of everything random.
    pub seed: u64,
    /// Environment steps to train for.
    pub total_steps: u64,
    /// Issue 12 §1: the behaviour-cloning warm start from the optimal bound (`None`: a fresh
    /// actor; absent from older checkpoints and files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warm_start: Option<super::bc::WarmStart>,
    /// Issue 12 §1: an easy-first curriculum over the burst intensity (`None`: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curriculum: Option<Curriculum>,
}

/// An easy-first curriculum over the burst intensity: while the run's progress (environment
/// steps over the total) is below `ramp_fraction`, an episode's draw is redrawn (seeded chain,
/// at most [`CURRICULUM_TRIES`] times) while its ring's axis downdraft exceeds
/// `start_mps + (end_mps − start_mps)·progress/ramp_fraction`; after that, the mixture as it
/// is. Draws without a ring (Oseguera–Bowles, Vicroy) are always kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Curriculum {
    /// The downdraft cap at the start, m/s.
    pub start_mps: f64,
    /// The cap at the end of the ramp, m/s.
    pub end_mps: f64,
    /// Fraction of the run over which the cap rises.
    pub ramp_fraction: f64,
}

impl Default for Curriculum {
    fn default() -> Self {
        Self {
            start_mps: 12.0,
            end_mps: 30.0,
            ramp_fraction: 0.3,
        }
    }
}

/// Redraws per episode the curriculum allows before keeping the draw.
pub const CURRICULUM_TRIES: u64 = 32;

impl Curriculum {
    /// The cap at `progress` ∈ [0, 1] (`None`: past the ramp).
    pub fn cap_mps(&self, progress: f64) -> Option<f64> {
        (progress < self.ramp_fraction).then(|| {
            self.start_mps + (self.end_mps - self.start_mps) * progress / self.ramp_fraction
        })
    }
}

/// Running mean and variance (Chan's parallel update, count starts at 1e-4 like gym's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean.
    pub mean: Vec<f64>,
    /// Variance.
    pub var: Vec<f64>,
    /// Count.
    pub count: f64,
    /// Smallest value seen per column (empty: none yet, or statistics from a checkpoint
    /// written before the field existed — then from the resumption on). The training
    /// envelope the exporter declares; no influence on the numerics.
    #[serde(default)]
    pub min: Vec<f64>,
    /// Largest value seen per column.
    #[serde(default)]
    pub max: Vec<f64>,
}

impl RunningMeanStd {
    /// Statistics of dimension `n`.
    pub fn new(n: usize) -> Self {
        Self {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 1e-4,
            min: Vec::new(),
            max: Vec::new(),
        }
    }

    /// Fold in a batch of rows (row-major, `n` columns).
    pub fn update(&mut self, rows: &[f32]) {
        let n = self.mean.len();
        let m = rows.len() / n;
        if m == 0 {
            return;
        }
        if self.min.len() != n || self.max.len() != n {
            self.min = vec![f64::INFINITY; n];
            self.max = vec![f64::NEG_INFINITY; n];
        }
        for r in rows.chunks_exact(n) {
            for (i, &v) in r.iter().enumerate() {
                self.min[i] = self.min[i].min(f64::from(v));
                self.max[i] = self.max[i].max(f64::from(v));
            }
        }
        let mut bm = vec![0.0; n];
        for r in rows.chunks_exact(n) {
            for (a, &v) in bm.iter_mut().zip(r) {
                *a += f64::from(v);
            }
        }
        bm.iter_mut().for_each(|v| *v /= m as f64);
        let mut bv = vec![0.0; n];
        for r in rows.chunks_exact(n) {
            for ((a, &v), mu) in bv.iter_mut().zip(r).zip(&bm) {
                let d = f64::from(v) - mu;
                *a += d * d;
            }
        }
        bv.iter_mut().for_each(|v| *v /= m as f64);
        let bc = m as f64;
        let tot = self.count + bc;
        for i in 0..n {
            let delta = bm[i] - self.mean[i];
            let new_mean = self.mean[i] + delta * bc / tot;
            let m2 = self.var[i] * self.count + bv[i] * bc + delta * delta * self.count * bc / tot;
            self.mean[i] = new_mean;
            self.var[i] = m2 / tot;
        }
        self.count = tot;
    }

    /// Normalise one row into `out`: `clip((x − μ)/√(σ² + 1e-8), ±10)`, in f32 as the graph does.
    pub fn normalize(&self, x: &[f32], out: &mut [f32]) {
        for i in 0..x.len() {
            let s = (self.var[i] as f32 + shearguard_guidance::format::policy::OBS_VAR_EPS).sqrt();
            out[i] = ((x[i] - self.mean[i] as f32) / s).clamp(
                -shearguard_guidance::format::policy::OBS_CLIP,
                shearguard_guidance::format::policy::OBS_CLIP,
            );
        }
    }
}

/// One rollout's data, step-major (`t·E + e`).
#[derive(Debug, Clone, Default)]
struct Batch {
    obs: Vec<f32>,
    raw_obs: Vec<f32>,
    actions: Vec<f32>,
    logp: Vec<f32>,
    values: Vec<f32>,
    meta_values: Vec<f32>,
    /// The critics' normalised input rows (privileged critic only; else the critics read `obs`).
    critic_obs: Vec<f32>,
    /// The raw privileged rows (privileged critic only).
    raw_priv: Vec<f32>,
    features: Vec<[f64; N_FEATURES]>,
    meta_reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// V(final observation) for truncated steps (bootstrap), else 0.
    final_value: Vec<f32>,
    final_meta_value: Vec<f32>,
    /// Value of the observation after the last step (rollout bootstrap), per env.
    last_value: Vec<f32>,
    last_meta_value: Vec<f32>,
    episodes: Vec<(usize, EpisodeSummary, f64)>,
}

/// Per-environment state that survives across rollouts.
#[derive(Debug)]
struct Worker {
    env: env::Env,
    rng: ChaCha8Rng,
    obs_raw: Vec<f32>,
    episode_seed: u64,
    episodes_done: u64,
    actions_this_episode: Vec<[f32; 4]>,
    manual_return: f64,
    index: usize,
    run_seed: u64,
}

impl Worker {
    fn seed_for(&self) -> u64 {
        shearguard_core::wind::mix_seed(
            self.run_seed ^ ((self.index as u64) << 40) ^ self.episodes_done.wrapping_mul(0x9E37),
        )
    }

    /// The next episode's seed under the curriculum's cap (`None`: [`Self::seed_for`]).
    fn next_seed(&self, cap_mps: Option<f64>) -> u64 {
        let s0 = self.seed_for();
        let Some(cap) = cap_mps else {
            return s0;
        };
        for j in 0..CURRICULUM_TRIES {
            let s = if j == 0 {
                s0
            } else {
                shearguard_core::wind::mix_seed(s0 ^ j)
            };
            match self.env.draw_max_downdraft_mps(s) {
                Some(w) if w > cap => continue,
                _ => return s,
            }
        }
        s0
    }
}

/// The networks and the normaliser: everything the policy file needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Agent {
    /// Actor MLP widths.
    pub actor_sizes: Vec<usize>,
    /// Actor parameters: the MLP's, then log σ (4).
    pub actor: Vec<f32>,
    /// Critic widths.
    pub critic_sizes: Vec<usize>,
    /// Critic parameters (trained on the inner reward).
    pub critic: Vec<f32>,
    /// The meta critic (AR-PPO; trained on the sparse meta reward).
    pub meta_critic: Vec<f32>,
    /// Observation statistics.
    pub obs_rms: RunningMeanStd,
    /// The hidden layers' tanh (the run's `ppo.activation`; absent in older checkpoints:
    /// `libm-tanh`).
    #[serde(default = "Activation::legacy")]
    pub activation: Activation,
    /// Statistics of the privileged critic input (only with `ppo.critic = privileged`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub priv_rms: Option<RunningMeanStd>,
}

impl Agent {
    fn actor_shape(&self) -> MlpShape {
        MlpShape::new(&self.actor_sizes).with_activation(self.activation)
    }

    fn critic_shape(&self) -> MlpShape {
        MlpShape::new(&self.critic_sizes).with_activation(self.activation)
    }

    /// The deterministic (mean) canonical action for one raw observation.
    pub fn mean_action(&self, raw_obs: &[f32]) -> [f32; 4] {
        let mut o = vec![0.0; raw_obs.len()];
        self.obs_rms.normalize(raw_obs, &mut o);
        let shape = self.actor_shape();
        let mut ws = Workspace::default();
        let y = shape.forward(&self.actor[..shape.n_params()], &o, 1, &mut ws);
        [y[0], y[1], y[2], y[3]]
    }
}

/// Serde for f64 fields that may be NaN (JSON has no NaN): NaN ↔ `null`.
pub mod nan_null {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Serialise NaN as `null`.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_nan() {
            s.serialize_none()
        } else {
            s.serialize_f64(*v)
        }
    }

    /// Deserialise `null` as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// What an iteration reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationLog {
    /// Iteration number (from 1).
    pub iteration: u64,
    /// Environment steps so far.
    pub global_step: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Episodes finished in this iteration.
    pub episodes_now: usize,
    /// Mean manual-reward return of those episodes (the seed's return, for both algorithms).
    #[serde(with = "nan_null")]
    pub mean_manual_return: f64,
    /// Mean meta-objective of those episodes.
    #[serde(with = "nan_null")]
    pub mean_meta: f64,
    /// Survival rate of those episodes.
    #[serde(with = "nan_null")]
    pub survival: f64,
    /// Mean minimum height of those episodes, m.
    #[serde(with = "nan_null")]
    pub mean_min_height_m: f64,
    /// The reward weights in use (η).
    pub eta: [f64; N_FEATURES],
    /// ‖∇ζ‖ of the last meta step.
    #[serde(with = "nan_null")]
    pub meta_grad_norm: f64,
    /// Cosine between this and the previous meta-gradient.
    #[serde(with = "nan_null")]
    pub meta_grad_cos: f64,
    /// Policy loss, value loss, approx. KL, clip fraction, explained variance.
    #[serde(with = "nan_null")]
    pub policy_loss: f64,
    /// Value loss.
    #[serde(with = "nan_null")]
    pub value_loss: f64,
    /// Approximate KL.
    #[serde(with = "nan_null")]
    pub approx_kl: f64,
    /// Clip fraction.
    #[serde(with = "nan_null")]
    pub clip_fraction: f64,
    /// Explained variance of the critic.
    #[serde(with = "nan_null")]
    pub explained_variance: f64,
    /// Mean σ of the action distribution.
    pub action_std: f64,
    /// Learning rate used.
    pub learning_rate: f64,
}

/// What the meta step needs from the previous batch.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct MetaSnapshot {
    obs: Vec<f32>,
    actions: Vec<f32>,
    /// ∂Â_t/∂η, N × d.
    d_adv: Vec<[f64; N_FEATURES]>,
    actor: Vec<f32>,
    precond: Vec<f32>,
    alpha: f64,
}

/// Everything a run has learned and counted: the networks, the optimisers, the normalisers, the
/// meta-learner and the learning curve (the environments aside). It serialises as is, so a
/// checkpoint is this plus the environments' replay records.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Learner {
    /// The run's definition.
    pub cfg: TrainConfig,
    /// Networks and normaliser.
    pub agent: Agent,
    adam_actor: Adam,
    adam_critic: Adam,
    adam_meta_critic: Adam,
    ret_rms: RunningMeanStd,
    ret_acc: Vec<f64>,
    zeta: [f64; N_FEATURES],
    adam_zeta: Adam,
    prev_meta_grad: Option<[f64; N_FEATURES]>,
    pending: Option<MetaSnapshot>,
    /// Iterations done.
    pub iteration: u64,
    /// Environment steps done.
    pub global_step: u64,
    /// Episodes done.
    pub episodes: u64,
    /// Learning-curve rows.
    pub log: Vec<IterationLog>,
}

/// A training run: the learner, the environments and the minibatch RNG.
#[derive(Debug)]
pub struct Trainer {
    /// What the run has learned so far.
    pub learner: Learner,
    workers: Vec<Worker>,
    rng: ChaCha8Rng,
}

/// `log N(a; μ, diag σ²)` summed over the channels (f64).
pub fn gaussian_logp(a: &[f32], mu: &[f32], log_std: &[f32]) -> f64 {
    let mut lp = 0.0;
    for i in 0..a.len() {
        let s = f64::from(log_std[i]).exp();
        let z = (f64::from(a[i]) - f64::from(mu[i])) / s;
        lp += -0.5 * z * z - f64::from(log_std[i]) - HALF_LN_2PI;
    }
    lp
}

impl Trainer {
    /// A fresh run on `scenario` (its `[randomize]` ranges are the training distribution).
    ///
    /// # Errors
    /// An environment error.
    pub fn new(scenario: &Scenario, cfg: TrainConfig) -> Result<Self, env::EnvError> {
        Self::with_mixture(
            &shearguard_core::scenario::TrainingMixture::single(scenario),
            cfg,
        )
    }

    /// A fresh run on a training mixture (a suite's parts, each with its draw).
    ///
    /// # Errors
    /// An environment error.
    pub fn with_mixture(
        mixture: &shearguard_core::scenario::TrainingMixture,
        cfg: TrainConfig,
    ) -> Result<Self, env::EnvError> {
        let n_obs = cfg.env.layout.len();
        let mut actor_sizes = vec![n_obs];
        actor_sizes.extend(&cfg.ppo.hidden);
        actor_sizes.push(4);
        let mut critic_sizes = vec![n_obs + cfg.ppo.critic.extra_len()];
        critic_sizes.extend(&cfg.ppo.hidden);
        critic_sizes.push(1);
        let a_shape = MlpShape::new(&actor_sizes).with_activation(cfg.ppo.activation);
        let c_shape = MlpShape::new(&critic_sizes).with_activation(cfg.ppo.activation);
        let s = cfg.seed;
        let mut actor =
            a_shape.init_orthogonal(2f32.sqrt(), 0.01, shearguard_core::wind::mix_seed(s ^ 1));
        actor.extend(std::iter::repeat_n(cfg.ppo.init_log_std as f32, 4));
        let critic =
            c_shape.init_orthogonal(2f32.sqrt(), 1.0, shearguard_core::wind::mix_seed(s ^ 2));
        let meta_critic =
            c_shape.init_orthogonal(2f32.sqrt(), 1.0, shearguard_core::wind::mix_seed(s ^ 3));
        let mut workers = Vec::with_capacity(cfg.ppo.num_envs);
        for i in 0..cfg.ppo.num_envs {
            let mut w = Worker {
                env: env::Env::with_mixture(mixture, cfg.env)?,
                rng: ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(
                    s ^ (1000 + i as u64),
                )),
                obs_raw: Vec::new(),
                episode_seed: 0,
                episodes_done: 0,
                actions_this_episode: Vec::new(),
                manual_return: 0.0,
                index: i,
                run_seed: s,
            };
            w.episode_seed = w.next_seed(cfg.curriculum.and_then(|c| c.cap_mps(0.0)));
            w.obs_raw = w.env.reset(w.episode_seed)?;
            workers.push(w);
        }
        let n_a = actor.len();
        let n_c = critic.len();
        Ok(Self {
            learner: Learner {
                agent: Agent {
                    actor_sizes,
                    actor,
                    critic_sizes,
                    critic,
                    meta_critic,
                    obs_rms: RunningMeanStd::new(n_obs),
                    activation: cfg.ppo.activation,
                    priv_rms: (cfg.ppo.critic == CriticInput::Privileged)
                        .then(|| RunningMeanStd::new(env::PRIVILEGED_LEN)),
                },
                adam_actor: Adam::new(n_a, 1e-5),
                adam_critic: Adam::new(n_c, 1e-5),
                adam_meta_critic: Adam::new(n_c, 1e-5),
                ret_rms: RunningMeanStd::new(1),
                ret_acc: vec![0.0; cfg.ppo.num_envs],
                zeta: [0.0; N_FEATURES],
                adam_zeta: Adam::new(N_FEATURES, 1e-5),
                prev_meta_grad: None,
                pending: None,
                iteration: 0,
                global_step: 0,
                episodes: 0,
                log: Vec::new(),
                cfg,
            },
            workers,
            rng: ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(s ^ 4)),
        })
    }

    /// Start from a warm-started actor: the MLP's parameters (log σ kept as configured) and the
    /// observation statistics they were fitted with.
    ///
    /// # Panics
    /// If `mlp` is not the actor MLP's size or the statistics not the observation's.
    pub fn warm_start(&mut self, mlp: &[f32], obs_rms: RunningMeanStd) {
        let n_ap = self.learner.agent.actor_shape().n_params();
        assert_eq!(mlp.len(), n_ap, "actor MLP size");
        assert_eq!(obs_rms.mean.len(), self.learner.agent.obs_rms.mean.len());
        self.learner.agent.actor[..n_ap].copy_from_slice(mlp);
        self.learner.agent.obs_rms = obs_rms;
    }

    /// Whether this iteration only trains the critics (the warm start's first iterations).
    fn actor_frozen(&self) -> bool {
        self.learner
            .cfg
            .warm_start
            .is_some_and(|w| self.learner.iteration < w.critic_warmup_iterations)
    }

    /// The reward weights in use: η = η0 ⊙ e^ζ (MR-PPO: η0).
    pub fn eta(&self) -> [f64; N_FEATURES] {
        let mut e = MANUAL_WEIGHTS;
        if self.learner.cfg.algorithm == Algorithm::ArPpo {
            for (w, z) in e.iter_mut().zip(&self.learner.zeta) {
                *w *= z.exp();
            }
        }
        e
    }

    /// Iterations the run will take.
    pub fn total_iterations(&self) -> u64 {
        let per = (self.learner.cfg.ppo.num_envs * self.learner.cfg.ppo.num_steps) as u64;
        self.learner.cfg.total_steps.div_ceil(per).max(1)
    }

    /// Whether the run is complete.
    pub fn finished(&self) -> bool {
        self.learner.iteration >= self.total_iterations()
    }

    fn rollout(&mut self) -> Batch {
        let p = &self.learner.cfg.ppo;
        let (t_n, e_n) = (p.num_steps, p.num_envs);
        let n_obs = self.learner.cfg.env.layout.len();
        let agent = &self.learner.agent;
        let a_shape = agent.actor_shape();
        let c_shape = agent.critic_shape();
        let n_ap = a_shape.n_params();
        let log_std: Vec<f32> = agent.actor[n_ap..].to_vec();
        let meta_on = self.learner.cfg.algorithm == Algorithm::ArPpo;
        // The privileged critic's statistics (None: the critics read the observation).
        let priv_rms = match p.critic {
            CriticInput::Observation => None,
            CriticInput::Privileged => Some(
                agent
                    .priv_rms
                    .as_ref()
                    .expect("a privileged-critic run has privileged statistics"),
            ),
        };
        let n_c = n_obs + p.critic.extra_len();
        let threads = p.threads.clamp(1, e_n);
        let per = e_n.div_ceil(threads);
        let eta0 = MANUAL_WEIGHTS;
        let progress = self.learner.global_step as f64 / self.learner.cfg.total_steps.max(1) as f64;
        let cap_mps = self
            .learner
            .cfg
            .curriculum
            .and_then(|c| c.cap_mps(progress));
        // Each thread steps its own contiguous block of environments for the whole rollout.
        let chunks: Vec<_> = std::thread::scope(|sc| {
            let handles: Vec<_> = self
                .workers
                .chunks_mut(per)
                .map(|ws| {
                    let a_shape = a_shape.clone();
                    let c_shape = c_shape.clone();
                    let log_std = log_std.clone();
                    sc.spawn(move || {
                        let m = ws.len();
                        let mut out = Batch::default();
                        let mut ws_a = Workspace::default();
                        let mut ws_c = Workspace::default();
                        let mut norm = vec![0.0f32; m * n_obs];
                        let mut cnorm = vec![0.0f32; if priv_rms.is_some() { m * n_c } else { 0 }];
                        let mut praw = vec![0.0f32; env::PRIVILEGED_LEN];
                        // The critic row of one environment's current state: its normalised
                        // observation, then its normalised privileged state.
                        let critic_row =
                            |e: &env::Env,
                             obs_norm: &[f32],
                             praw: &mut [f32],
                             row: &mut [f32],
                             rms: &RunningMeanStd| {
                                row[..n_obs].copy_from_slice(obs_norm);
                                e.write_privileged(praw);
                                rms.normalize(praw, &mut row[n_obs..]);
                            };
                        let value_of = |obs: &[f32],
                                        k: usize,
                                        ws_c: &mut Workspace,
                                        params: &[f32]|
                         -> Vec<f32> {
                            c_shape.forward(params, obs, k, ws_c).to_vec()
                        };
                        for _t in 0..t_n {
                            for (j, w) in ws.iter().enumerate() {
                                agent
                                    .obs_rms
                                    .normalize(&w.obs_raw, &mut norm[j * n_obs..(j + 1) * n_obs]);
                            }
                            let mu = a_shape
                                .forward(&agent.actor[..n_ap], &norm, m, &mut ws_a)
                                .to_vec();
                            if let Some(rms) = priv_rms {
                                for (j, w) in ws.iter().enumerate() {
                                    critic_row(
                                        &w.env,
                                        &norm[j * n_obs..(j + 1) * n_obs],
                                        &mut praw,
                                        &mut cnorm[j * n_c..(j + 1) * n_c],
                                        rms,
                                    );
                                    out.raw_priv.extend_from_slice(&praw);
                                }
                                out.critic_obs.extend_from_slice(&cnorm);
                            }
                            let cin = if priv_rms.is_some() { &cnorm } else { &norm };
                            let v = value_of(cin, m, &mut ws_c, &agent.critic);
                            let mv = if meta_on {
                                value_of(cin, m, &mut ws_c, &agent.meta_critic)
                            } else {
                                vec![0.0; m]
                            };
                            for (j, w) in ws.iter_mut().enumerate() {
                                let mut a = [0.0f32; 4];
                                for i in 0..4 {
                                    let z: f64 = StandardNormal.sample(&mut w.rng);
                                    a[i] = mu[j * 4 + i] + (f64::from(log_std[i]).exp() * z) as f32;
                                }
                                let lp = gaussian_logp(&a, &mu[j * 4..j * 4 + 4], &log_std);
                                out.obs.extend_from_slice(&norm[j * n_obs..(j + 1) * n_obs]);
                                out.raw_obs.extend_from_slice(&w.obs_raw);
                                out.actions.extend_from_slice(&a);
                                out.logp.push(lp as f32);
                                out.values.push(v[j]);
                                out.meta_values.push(mv[j]);
                                let r = w.env.step(&a);
                                w.actions_this_episode.push(a);
                                w.manual_return += env::reward(&eta0, &r.features);
                                out.features.push(r.features);
                                out.terminated.push(r.terminated);
                                out.truncated.push(r.truncated);
                                out.meta_reward.push(r.meta.unwrap_or(0.0));
                                if r.terminated || r.truncated {
                                    let mut fv = 0.0;
                                    let mut fmv = 0.0;
                                    if r.truncated {
                                        let o = w.env.obs_vector();
                                        let mut on = vec![0.0f32; n_obs];
                                        agent.obs_rms.normalize(&o, &mut on);
                                        if let Some(rms) = priv_rms {
                                            let mut row = vec![0.0f32; n_c];
                                            critic_row(&w.env, &on, &mut praw, &mut row, rms);
                                            on = row;
                                        }
                                        fv = value_of(&on, 1, &mut ws_c, &agent.critic)[0];
                                        if meta_on {
                                            fmv =
                                                value_of(&on, 1, &mut ws_c, &agent.meta_critic)[0];
                                        }
                                    }
                                    out.final_value.push(fv);
                                    out.final_meta_value.push(fmv);
                                    out.episodes
                                        .push((w.index, w.env.summary(), w.manual_return));
                                    w.episodes_done += 1;
                                    w.episode_seed = w.next_seed(cap_mps);
                                    w.actions_this_episode.clear();
                                    w.manual_return = 0.0;
                                    w.obs_raw = w
                                        .env
                                        .reset(w.episode_seed)
                                        .expect("a scenario that resolved once draws again");
                                } else {
                                    out.final_value.push(0.0);
                                    out.final_meta_value.push(0.0);
                                    w.obs_raw = w.env.obs_vector();
                                }
                            }
                        }
                        for (j, w) in ws.iter().enumerate() {
                            agent
                                .obs_rms
                                .normalize(&w.obs_raw, &mut norm[j * n_obs..(j + 1) * n_obs]);
                        }
                        if let Some(rms) = priv_rms {
                            for (j, w) in ws.iter().enumerate() {
                                critic_row(
                                    &w.env,
                                    &norm[j * n_obs..(j + 1) * n_obs],
                                    &mut praw,
                                    &mut cnorm[j * n_c..(j + 1) * n_c],
                                    rms,
                                );
                            }
                        }
                        let cin = if priv_rms.is_some() { &cnorm } else { &norm };
                        out.last_value = value_of(cin, m, &mut ws_c, &agent.critic);
                        out.last_meta_value = if meta_on {
                            value_of(cin, m, &mut ws_c, &agent.meta_critic)
                        } else {
                            vec![0.0; m]
                        };
                        (m, out)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("rollout thread"))
                .collect()
        });
        // Interleave the per-thread, env-major-within-step data into step-major order.
        let mut b = Batch::default();
        let mut offs = Vec::new();
        let mut o = 0;
        for (m, _) in &chunks {
            offs.push(o);
            o += m;
        }
        let n = t_n * e_n;
        b.obs = vec![0.0; n * n_obs];
        b.raw_obs = vec![0.0; n * n_obs];
        let n_p = p.critic.extra_len();
        if n_p > 0 {
            b.critic_obs = vec![0.0; n * n_c];
            b.raw_priv = vec![0.0; n * n_p];
        }
        b.actions = vec![0.0; n * 4];
        b.logp = vec![0.0; n];
        b.values = vec![0.0; n];
        b.meta_values = vec![0.0; n];
        b.features = vec![[0.0; N_FEATURES]; n];
        b.meta_reward = vec![0.0; n];
        b.terminated = vec![false; n];
        b.truncated = vec![false; n];
        b.final_value = vec![0.0; n];
        b.final_meta_value = vec![0.0; n];
        b.last_value = vec![0.0; e_n];
        b.last_meta_value = vec![0.0; e_n];
        for ((m, c), &off) in chunks.iter().zip(&offs) {
            for t in 0..t_n {
                for j in 0..*m {
                    let src = t * m + j;
                    let dst = t * e_n + off + j;
                    b.obs[dst * n_obs..(dst + 1) * n_obs]
                        .copy_from_slice(&c.obs[src * n_obs..(src + 1) * n_obs]);
                    b.raw_obs[dst * n_obs..(dst + 1) * n_obs]
                        .copy_from_slice(&c.raw_obs[src * n_obs..(src + 1) * n_obs]);
                    b.actions[dst * 4..dst * 4 + 4]
                        .copy_from_slice(&c.actions[src * 4..src * 4 + 4]);
                    if n_p > 0 {
                        b.critic_obs[dst * n_c..(dst + 1) * n_c]
                            .copy_from_slice(&c.critic_obs[src * n_c..(src + 1) * n_c]);
                        b.raw_priv[dst * n_p..(dst + 1) * n_p]
                            .copy_from_slice(&c.raw_priv[src * n_p..(src + 1) * n_p]);
                    }
                    b.logp[dst] = c.logp[src];
                    b.values[dst] = c.values[src];
                    b.meta_values[dst] = c.meta_values[src];
                    b.features[dst] = c.features[src];
                    b.meta_reward[dst] = c.meta_reward[src];
                    b.terminated[dst] = c.terminated[src];
                    b.truncated[dst] = c.truncated[src];
                    b.final_value[dst] = c.final_value[src];
                    b.final_meta_value[dst] = c.final_meta_value[src];
                }
            }
            for j in 0..*m {
                b.last_value[off + j] = c.last_value[j];
                b.last_meta_value[off + j] = c.last_meta_value[j];
            }
            b.episodes.extend(c.episodes.iter().cloned());
        }
        b
    }

    #[allow(clippy::too_many_arguments)]
    fn gae(
        &self,
        rewards: &[f64],
        values: &[f32],
        final_values: &[f32],
        last_values: &[f32],
        b: &Batch,
        gamma: f64,
        lambda: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        gae(
            rewards,
            values,
            final_values,
            last_values,
            &b.terminated,
            &b.truncated,
            self.learner.cfg.ppo.num_envs,
            gamma,
            lambda,
        )
    }

    fn weighted_logp_grad(
        &self,
        actor: &[f32],
        obs: &[f32],
        actions: &[f32],
        w: &[f64],
    ) -> Vec<f32> {
        weighted_logp_grad(
            &self.learner.agent.actor_shape(),
            actor,
            obs,
            actions,
            w,
            self.learner.cfg.ppo.threads,
        )
    }

    fn directional_logp(&self, actor: &[f32], u: &[f32], obs: &[f32], actions: &[f32]) -> Vec<f64> {
        directional_logp(
            &self.learner.agent.actor_shape(),
            actor,
            u,
            obs,
            actions,
            self.learner.cfg.ppo.threads,
        )
    }

    /// One iteration: rollout, (AR-PPO: meta step on the previous batch), advantages, PPO update.
    pub fn iterate(&mut self) -> IterationLog {
        let frac = 1.0 - self.learner.iteration as f64 / self.total_iterations() as f64;
        let lr = self.learner.cfg.ppo.learning_rate * frac;
        let b = self.rollout();
        let (t_n, e_n) = (
            self.learner.cfg.ppo.num_steps,
            self.learner.cfg.ppo.num_envs,
        );
        let n = t_n * e_n;
        self.learner.global_step += n as u64;
        self.learner.agent.obs_rms.update(&b.raw_obs);
        if let Some(rms) = self.learner.agent.priv_rms.as_mut() {
            rms.update(&b.raw_priv);
        }
        let meta_on = self.learner.cfg.algorithm == Algorithm::ArPpo;

        // Meta advantages (AR-PPO): GAE on the sparse meta reward with the meta critic.
        let (meta_adv, meta_ret) = if meta_on {
            let (a, r) = self.gae(
                &b.meta_reward,
                &b.meta_values,
                &b.final_meta_value,
                &b.last_meta_value,
                &b,
                self.learner.cfg.meta.gamma,
                self.learner.cfg.meta.gae_lambda,
            );
            (a, r)
        } else {
            (vec![0.0; n], vec![0.0; n])
        };
        let mut meta_grad_norm = 0.0;
        let mut meta_grad_cos = 0.0;
        if meta_on && let Some(snap) = self.learner.pending.take() {
            let w = normalized(&meta_adv);
            let wn: Vec<f64> = w.iter().map(|v| v / n as f64).collect();
            let g_meta =
                self.weighted_logp_grad(&self.learner.agent.actor, &b.obs, &b.actions, &wn);
            let u: Vec<f32> = g_meta
                .iter()
                .zip(&snap.precond)
                .map(|(g, p)| g * p)
                .collect();
            let c = self.directional_logp(&snap.actor, &u, &snap.obs, &snap.actions);
            let grad_eta = meta_gradient(&c, &snap.d_adv, snap.alpha);
            let eta = self.eta();
            let mut gz: Vec<f32> = (0..N_FEATURES)
                .map(|j| {
                    if j == 0 {
                        0.0
                    } else {
                        (eta[j] * grad_eta[j]) as f32
                    }
                })
                .collect();
            meta_grad_norm =
                clip_global_norm(&mut [&mut gz], self.learner.cfg.meta.max_grad_norm as f32) as f64;
            let gzf: [f64; N_FEATURES] = std::array::from_fn(|j| f64::from(gz[j]));
            if let Some(prev) = self.learner.prev_meta_grad {
                let dot: f64 = (0..N_FEATURES).map(|j| prev[j] * gzf[j]).sum();
                let na: f64 = prev.iter().map(|v| v * v).sum::<f64>().sqrt();
                let nb: f64 = gzf.iter().map(|v| v * v).sum::<f64>().sqrt();
                meta_grad_cos = if na > 0.0 && nb > 0.0 {
                    dot / (na * nb)
                } else {
                    0.0
                };
            }
            self.learner.prev_meta_grad = Some(gzf);
            // Ascent: Adam descends, so feed −∇.
            let mut z: Vec<f32> = self.learner.zeta.iter().map(|&v| v as f32).collect();
            let neg: Vec<f32> = gz.iter().map(|g| -g).collect();
            self.learner
                .adam_zeta
                .step(&mut z, &neg, self.learner.cfg.meta.learning_rate as f32);
            let bnd = self.learner.cfg.meta.zeta_bound;
            for (zeta, &zj) in self.learner.zeta.iter_mut().zip(&z).skip(1) {
                *zeta = f64::from(zj).clamp(-bnd, bnd);
            }
            self.learner.zeta[0] = 0.0;
        }

        // Inner rewards with the current η, scaled by the running std of the discounted return.
        let eta = self.eta();
        let raw_r: Vec<f64> = b
            .features
            .iter()
            .map(|phi| env::reward(&eta, phi))
            .collect();
        let mut scale = 1.0;
        if self.learner.cfg.ppo.normalize_reward {
            let mut rets = Vec::with_capacity(n);
            for t in 0..t_n {
                for e in 0..e_n {
                    let i = t * e_n + e;
                    self.learner.ret_acc[e] =
                        self.learner.ret_acc[e] * self.learner.cfg.ppo.gamma + raw_r[i];
                    rets.push(self.learner.ret_acc[e] as f32);
                    if b.terminated[i] || b.truncated[i] {
                        self.learner.ret_acc[e] = 0.0;
                    }
                }
            }
            self.learner.ret_rms.update(&rets);
            scale = 1.0 / (self.learner.ret_rms.var[0] + 1e-8).sqrt();
        }
        let rewards: Vec<f64> = raw_r
            .iter()
            .map(|r| (r * scale).clamp(-10.0, 10.0))
            .collect();
        let (adv, ret) = self.gae(
            &rewards,
            &b.values,
            &b.final_value,
            &b.last_value,
            &b,
            self.learner.cfg.ppo.gamma,
            self.learner.cfg.ppo.gae_lambda,
        );

        // The meta snapshot of this batch: ∂Â/∂η through the batch normalisation.
        let n_minibatch_steps =
            (self.learner.cfg.ppo.epochs * n.div_ceil(self.learner.cfg.ppo.minibatch)) as f64;
        if meta_on && !self.actor_frozen() {
            let psi = feature_gae(
                &b.features,
                &b.terminated,
                &b.truncated,
                e_n,
                self.learner.cfg.ppo.gamma * self.learner.cfg.ppo.gae_lambda,
            );
            let d_adv = advantage_jacobian(&adv, &psi, scale);
            self.learner.pending = Some(MetaSnapshot {
                obs: b.obs.clone(),
                actions: b.actions.clone(),
                d_adv,
                actor: self.learner.agent.actor.clone(),
                precond: self.learner.adam_actor.preconditioner(),
                alpha: lr * n_minibatch_steps,
            });
        }

        let stats = self.update(&b, &adv, &ret, &meta_ret, lr);

        // Episode statistics.
        let k = b.episodes.len();
        self.learner.episodes += k as u64;
        let mean = |f: &dyn Fn(&(usize, EpisodeSummary, f64)) -> f64| {
            if k == 0 {
                f64::NAN
            } else {
                b.episodes.iter().map(f).sum::<f64>() / k as f64
            }
        };
        self.learner.iteration += 1;
        let n_ap = self.learner.agent.actor_shape().n_params();
        let log = IterationLog {
            iteration: self.learner.iteration,
            global_step: self.learner.global_step,
            episodes: self.learner.episodes,
            episodes_now: k,
            mean_manual_return: mean(&|e| e.2),
            mean_meta: mean(&|e| e.1.meta),
            survival: mean(&|e| if e.1.success() { 1.0 } else { 0.0 }),
            mean_min_height_m: mean(&|e| e.1.min_height_m),
            eta: self.eta(),
            meta_grad_norm,
            meta_grad_cos,
            policy_loss: stats[0],
            value_loss: stats[1],
            approx_kl: stats[2],
            clip_fraction: stats[3],
            explained_variance: explained_variance(&b.values, &ret),
            action_std: self.learner.agent.actor[n_ap..]
                .iter()
                .map(|&l| f64::from(l).exp())
                .sum::<f64>()
                / 4.0,
            learning_rate: lr,
        };
        self.learner.log.push(log.clone());
        log
    }

    /// PPO epochs over the batch. Returns [policy loss, value loss, approx KL, clip fraction].
    fn update(
        &mut self,
        b: &Batch,
        adv: &[f64],
        ret: &[f64],
        meta_ret: &[f64],
        lr: f64,
    ) -> [f64; 4] {
        let p = self.learner.cfg.ppo.clone();
        let n = adv.len();
        let meta_on = self.learner.cfg.algorithm == Algorithm::ArPpo;
        let actor_frozen = self.actor_frozen();
        let a_shape = self.learner.agent.actor_shape();
        let c_shape = self.learner.agent.critic_shape();
        let n_obs = a_shape.n_in();
        let n_c = c_shape.n_in();
        let privileged = p.critic == CriticInput::Privileged;
        let n_ap = a_shape.n_params();
        let mut idx: Vec<usize> = (0..n).collect();
        let mut acc = [0.0f64; 4];
        let mut count = 0.0;
        for _ in 0..p.epochs {
            // Fisher–Yates with the run's RNG.
            for i in (1..n).rev() {
                let j = self.rng.random_range(0..=i);
                idx.swap(i, j);
            }
            for mb in idx.chunks(p.minibatch) {
                let bsz = mb.len();
                let mb_adv: Vec<f64> = mb.iter().map(|&i| adv[i]).collect();
                let mb_adv = normalized(&mb_adv);
                let ranges = split_ranges(bsz, p.threads.max(1));
                let agent = &self.learner.agent;
                let parts: Vec<GradParts> = std::thread::scope(|sc| {
                    let hs: Vec<_> = ranges
                        .iter()
                        .map(|r| {
                            let (a_shape, c_shape) = (a_shape.clone(), c_shape.clone());
                            let r = r.clone();
                            let mb_adv = &mb_adv;
                            sc.spawn(move || {
                                let k = r.len();
                                let mut ga = vec![0.0f32; agent.actor.len()];
                                let mut gc = vec![0.0f32; agent.critic.len()];
                                let mut gm =
                                    vec![0.0f32; if meta_on { agent.meta_critic.len() } else { 0 }];
                                let mut st = [0.0f64; 4];
                                if k == 0 {
                                    return (ga, gc, gm, st);
                                }
                                let ids = &mb[r.clone()];
                                let mut x = Vec::with_capacity(k * n_obs);
                                for &i in ids {
                                    x.extend_from_slice(&b.obs[i * n_obs..(i + 1) * n_obs]);
                                }
                                // The critics' rows (privileged: their own input).
                                let mut xc = Vec::new();
                                if privileged {
                                    xc.reserve(k * n_c);
                                    for &i in ids {
                                        xc.extend_from_slice(&b.critic_obs[i * n_c..(i + 1) * n_c]);
                                    }
                                }
                                let mut ws = Workspace::default();
                                let mu = a_shape
                                    .forward(&agent.actor[..n_ap], &x, k, &mut ws)
                                    .to_vec();
                                let ls = &agent.actor[n_ap..];
                                let mut d_mu = vec![0.0f32; k * 4];
                                let mut d_ls = [0.0f64; 4];
                                let eps = p.clip;
                                for (jj, &i) in ids.iter().enumerate() {
                                    let a = &b.actions[i * 4..i * 4 + 4];
                                    let lp = gaussian_logp(a, &mu[jj * 4..jj * 4 + 4], ls);
                                    let log_ratio = lp - f64::from(b.logp[i]);
                                    let ratio = log_ratio.exp();
                                    let ah = mb_adv[r.start + jj];
                                    let pg1 = -ah * ratio;
                                    let pg2 = -ah * ratio.clamp(1.0 - eps, 1.0 + eps);
                                    st[0] += pg1.max(pg2);
                                    st[2] += (ratio - 1.0) - log_ratio;
                                    if (ratio - 1.0).abs() > eps {
                                        st[3] += 1.0;
                                    }
                                    let g_lp = if pg1 >= pg2 {
                                        -ah * ratio / bsz as f64
                                    } else {
                                        0.0
                                    };
                                    for c in 0..4 {
                                        let s = f64::from(ls[c]).exp();
                                        let z = (f64::from(a[c]) - f64::from(mu[jj * 4 + c])) / s;
                                        d_mu[jj * 4 + c] = (g_lp * z / s) as f32;
                                        d_ls[c] += g_lp * (z * z - 1.0);
                                    }
                                }
                                a_shape.backward(
                                    &agent.actor[..n_ap],
                                    &mut ws,
                                    &d_mu,
                                    k,
                                    &mut ga[..n_ap],
                                );
                                for c in 0..4 {
                                    ga[n_ap + c] += d_ls[c] as f32;
                                }
                                // Value losses (inner critic; meta critic for AR-PPO).
                                let mut value_grad = |params: &[f32],
                                                      old: &[f32],
                                                      targets: &[f64],
                                                      g: &mut [f32]|
                                 -> f64 {
                                    let xin = if privileged { &xc } else { &x };
                                    let v = c_shape.forward(params, xin, k, &mut ws).to_vec();
                                    let mut dv = vec![0.0f32; k];
                                    let mut loss = 0.0;
                                    for (jj, &i) in ids.iter().enumerate() {
                                        let (vv, vo, rt) =
                                            (f64::from(v[jj]), f64::from(old[i]), targets[i]);
                                        let vc = vo + (vv - vo).clamp(-eps, eps);
                                        let (l1, l2) = ((vv - rt).powi(2), (vc - rt).powi(2));
                                        loss += 0.5 * l1.max(l2);
                                        let d = if l1 >= l2 {
                                            vv - rt
                                        } else if (vv - vo).abs() < eps {
                                            vc - rt
                                        } else {
                                            0.0
                                        };
                                        dv[jj] = (p.vf_coef * d / bsz as f64) as f32;
                                    }
                                    c_shape.backward(params, &mut ws, &dv, k, g);
                                    loss
                                };
                                st[1] += value_grad(&agent.critic, &b.values, ret, &mut gc);
                                if meta_on {
                                    value_grad(
                                        &agent.meta_critic,
                                        &b.meta_values,
                                        meta_ret,
                                        &mut gm,
                                    );
                                }
                                (ga, gc, gm, st)
                            })
                        })
                        .collect();
                    hs.into_iter()
                        .map(|h| h.join().expect("update thread"))
                        .collect()
                });
                let mut ga = vec![0.0f32; self.learner.agent.actor.len()];
                let mut gc = vec![0.0f32; self.learner.agent.critic.len()];
                let mut gm = vec![
                    0.0f32;
                    if meta_on {
                        self.learner.agent.meta_critic.len()
                    } else {
                        0
                    }
                ];
                for (a, c, m, st) in parts {
                    add_into(&mut ga, &a);
                    add_into(&mut gc, &c);
                    add_into(&mut gm, &m);
                    for q in 0..4 {
                        acc[q] += st[q];
                    }
                }
                count += bsz as f64;
                // Entropy bonus: −c_ent·H, ∂H/∂log σ_i = 1.
                for c in 0..4 {
                    ga[n_ap + c] -= p.ent_coef as f32;
                }
                clip_global_norm(&mut [&mut ga, &mut gc], p.max_grad_norm as f32);
                if !actor_frozen {
                    self.learner
                        .adam_actor
                        .step(&mut self.learner.agent.actor, &ga, lr as f32);
                }
                self.learner
                    .adam_critic
                    .step(&mut self.learner.agent.critic, &gc, lr as f32);
                if meta_on {
                    clip_global_norm(&mut [&mut gm], p.max_grad_norm as f32);
                    self.learner.adam_meta_critic.step(
                        &mut self.learner.agent.meta_critic,
                        &gm,
                        lr as f32,
                    );
                }
                // Keep σ in a sane range.
                for c in 0..4 {
                    self.learner.agent.actor[n_ap + c] =
                        self.learner.agent.actor[n_ap + c].clamp(-5.0, 1.0);
                }
            }
        }
        [
            acc[0] / count,
            acc[1] / count,
            acc[2] / count,
            acc[3] / count,
        ]
    }
}

/// One environment's resumable state: its episode is replayed from the seed and the actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorkerState {
    episode_seed: u64,
    episodes_done: u64,
    actions_this_episode: Vec<[f32; 4]>,
    manual_return: f64,
    rng_word_pos: u128,
}

/// Everything needed to resume a run exactly where it stopped (a checkpoint).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainerState {
    /// The learner.
    pub learner: Learner,
    workers: Vec<WorkerState>,
    rng_word_pos: u128,
}

impl Trainer {
    /// The resumable state.
    pub fn state(&self) -> TrainerState {
        TrainerState {
            learner: self.learner.clone(),
            workers: self
                .workers
                .iter()
                .map(|w| WorkerState {
                    episode_seed: w.episode_seed,
                    episodes_done: w.episodes_done,
                    actions_this_episode: w.actions_this_episode.clone(),
                    manual_return: w.manual_return,
                    rng_word_pos: w.rng.get_word_pos(),
                })
                .collect(),
            rng_word_pos: self.rng.get_word_pos(),
        }
    }

    /// Resume from a checkpoint: every environment's episode in progress is re-flown from its
    /// seed with the recorded actions (the simulator is deterministic), so a resumed run is
    /// bit-identical to an uninterrupted one.
    ///
    /// # Errors
    /// An environment error, or a state that does not fit the configuration.
    pub fn restore(scenario: &Scenario, st: TrainerState) -> Result<Self, env::EnvError> {
        Self::restore_mixture(
            &shearguard_core::scenario::TrainingMixture::single(scenario),
            st,
        )
    }

    /// [`Trainer::restore`] on a training mixture.
    ///
    /// # Errors
    /// An environment error.
    pub fn restore_mixture(
        mixture: &shearguard_core::scenario::TrainingMixture,
        st: TrainerState,
    ) -> Result<Self, env::EnvError> {
        let mut t = Self::with_mixture(mixture, st.learner.cfg.clone())?;
        if st.workers.len() != t.workers.len() {
            return Err(env::EnvError::Checkpoint(format!(
                "{} environments in the checkpoint, {} in its configuration",
                st.workers.len(),
                t.workers.len()
            )));
        }
        for (w, s) in t.workers.iter_mut().zip(&st.workers) {
            w.episode_seed = s.episode_seed;
            w.episodes_done = s.episodes_done;
            w.obs_raw = w.env.reset(s.episode_seed)?;
            for a in &s.actions_this_episode {
                w.env.step(a);
                w.obs_raw = w.env.obs_vector();
            }
            w.actions_this_episode = s.actions_this_episode.clone();
            w.manual_return = s.manual_return;
            w.rng.set_word_pos(s.rng_word_pos);
        }
        let privileged = st.learner.cfg.ppo.critic == CriticInput::Privileged;
        if privileged != st.learner.agent.priv_rms.is_some()
            || st.learner.agent.critic_sizes.first() != t.learner.agent.critic_sizes.first()
        {
            return Err(env::EnvError::Checkpoint(format!(
                "the critic's input ({} inputs, privileged statistics {}) does not fit its \
                 configuration (critic = {})",
                st.learner.agent.critic_sizes.first().copied().unwrap_or(0),
                if st.learner.agent.priv_rms.is_some() {
                    "present"
                } else {
                    "absent"
                },
                st.learner.cfg.ppo.critic.name()
            )));
        }
        t.learner = st.learner;
        t.rng.set_word_pos(st.rng_word_pos);
        Ok(t)
    }
}

/// GAE over step-major data (`t·E + e`): terminated steps have no future, truncated steps
/// bootstrap with `final_values` (V of the final observation), the rollout's last step with
/// `last_values` (per environment). Returns (advantages, returns = A + V).
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f64],
    values: &[f32],
    final_values: &[f32],
    last_values: &[f32],
    terminated: &[bool],
    truncated: &[bool],
    e_n: usize,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let t_n = rewards.len() / e_n;
    let mut adv = vec![0.0; t_n * e_n];
    #[allow(clippy::needless_range_loop)] // e indexes the step-major layout, not just last_values
    for e in 0..e_n {
        let mut next_adv = 0.0;
        for t in (0..t_n).rev() {
            let i = t * e_n + e;
            let done = terminated[i] || truncated[i];
            let next_v = if terminated[i] {
                0.0
            } else if truncated[i] {
                f64::from(final_values[i])
            } else if t + 1 == t_n {
                f64::from(last_values[e])
            } else {
                f64::from(values[i + e_n])
            };
            let delta = rewards[i] + gamma * next_v - f64::from(values[i]);
            let carry = if done { 0.0 } else { next_adv };
            next_adv = delta + gamma * lambda * carry;
            adv[i] = next_adv;
        }
    }
    let ret = adv
        .iter()
        .zip(values)
        .map(|(a, &v)| a + f64::from(v))
        .collect();
    (adv, ret)
}

/// The feature-GAE `Ψ_t = s⊙φ_t + γλ(1 − done_t)Ψ_{t+1}` (s: [`FEATURE_SIGNS`]): with the critic
/// held constant, the GAE advantage of the reward `Σ_j s_j η_j φ_j` is `η·Ψ_t + c_t`.
pub fn feature_gae(
    features: &[[f64; N_FEATURES]],
    terminated: &[bool],
    truncated: &[bool],
    e_n: usize,
    gamma_lambda: f64,
) -> Vec<[f64; N_FEATURES]> {
    let t_n = features.len() / e_n;
    let mut psi = vec![[0.0; N_FEATURES]; t_n * e_n];
    for e in 0..e_n {
        let mut next = [0.0; N_FEATURES];
        for t in (0..t_n).rev() {
            let i = t * e_n + e;
            let done = terminated[i] || truncated[i];
            for j in 0..N_FEATURES {
                let carry = if done { 0.0 } else { next[j] };
                next[j] = FEATURE_SIGNS[j] * features[i][j] + gamma_lambda * carry;
            }
            psi[i] = next;
        }
    }
    psi
}

/// `∂Â_t/∂η` of the batch-normalised advantage `Â = (A − m)/s` (unbiased s) when
/// `∂A_t/∂η = scale·Ψ_t`: `[(Ψ'_t − Ψ̄') − Â_t·Cov(A, Ψ')/s]/s` (algorithms.md §1.4).
pub fn advantage_jacobian(
    adv: &[f64],
    psi: &[[f64; N_FEATURES]],
    scale: f64,
) -> Vec<[f64; N_FEATURES]> {
    let n = adv.len() as f64;
    let m = adv.iter().sum::<f64>() / n;
    let s = (adv.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0)).sqrt() + 1e-8;
    let mut psi_mean = [0.0; N_FEATURES];
    for p in psi {
        for j in 0..N_FEATURES {
            psi_mean[j] += p[j] * scale / n;
        }
    }
    let mut cov = [0.0; N_FEATURES];
    for (a, p) in adv.iter().zip(psi) {
        for j in 0..N_FEATURES {
            cov[j] += (a - m) * (p[j] * scale - psi_mean[j]) / (n - 1.0);
        }
    }
    adv.iter()
        .zip(psi)
        .map(|(a, p)| {
            let ah = (a - m) / s;
            std::array::from_fn(|j| ((p[j] * scale - psi_mean[j]) - ah * cov[j] / s) / s)
        })
        .collect()
}

/// `∇η J = α/N Σ_t c_t ∂Â_t/∂η`.
pub fn meta_gradient(c: &[f64], d_adv: &[[f64; N_FEATURES]], alpha: f64) -> [f64; N_FEATURES] {
    let n = c.len() as f64;
    let mut g = [0.0; N_FEATURES];
    for (ct, da) in c.iter().zip(d_adv) {
        for j in 0..N_FEATURES {
            g[j] += alpha / n * ct * da[j];
        }
    }
    g
}

/// Gradient of `Σ_t w_t log π(a_t|s_t)` with respect to the actor's parameters (the MLP's, then
/// log σ) at `actor`; the batch is split into `threads` fixed parts summed in order.
pub fn weighted_logp_grad(
    shape: &MlpShape,
    actor: &[f32],
    obs: &[f32],
    actions: &[f32],
    w: &[f64],
    threads: usize,
) -> Vec<f32> {
    let n_obs = shape.n_in();
    let n_ap = shape.n_params();
    let n = w.len();
    let parts_r = split_ranges(n, threads.max(1));
    let parts: Vec<Vec<f32>> = std::thread::scope(|sc| {
        let hs: Vec<_> = parts_r
            .iter()
            .map(|r| {
                let r = r.clone();
                sc.spawn(move || {
                    let k = r.len();
                    let mut g = vec![0.0f32; actor.len()];
                    if k == 0 {
                        return g;
                    }
                    let mut ws = Workspace::default();
                    let mu = shape
                        .forward(
                            &actor[..n_ap],
                            &obs[r.start * n_obs..r.end * n_obs],
                            k,
                            &mut ws,
                        )
                        .to_vec();
                    let log_std = &actor[n_ap..];
                    let mut d_mu = vec![0.0f32; k * 4];
                    let mut d_ls = [0.0f64; 4];
                    for (jj, j) in r.clone().enumerate() {
                        for i in 0..4 {
                            let s = f64::from(log_std[i]).exp();
                            let z = (f64::from(actions[j * 4 + i]) - f64::from(mu[jj * 4 + i])) / s;
                            d_mu[jj * 4 + i] = (w[j] * z / s) as f32;
                            d_ls[i] += w[j] * (z * z - 1.0);
                        }
                    }
                    shape.backward(&actor[..n_ap], &mut ws, &d_mu, k, &mut g[..n_ap]);
                    for i in 0..4 {
                        g[n_ap + i] += d_ls[i] as f32;
                    }
                    g
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("gradient thread"))
            .collect()
    });
    sum_parts(parts)
}

/// Exact `c_t = u·∇θ log π_θ(a_t|s_t)` for every sample, by one forward-mode pass; the batch
/// is split into `threads` fixed parts (each row's value does not depend on the split).
pub fn directional_logp(
    shape: &MlpShape,
    actor: &[f32],
    u: &[f32],
    obs: &[f32],
    actions: &[f32],
    threads: usize,
) -> Vec<f64> {
    let n_ap = shape.n_params();
    let n_obs = shape.n_in();
    let n = actions.len() / 4;
    let ls = &actor[n_ap..];
    let dls = &u[n_ap..];
    let parts: Vec<Vec<f64>> = std::thread::scope(|sc| {
        let hs: Vec<_> = split_ranges(n, threads.max(1))
            .into_iter()
            .map(|r| {
                sc.spawn(move || {
                    let k = r.len();
                    if k == 0 {
                        return Vec::new();
                    }
                    let (mu, dmu) = shape.jvp(
                        &actor[..n_ap],
                        &u[..n_ap],
                        &obs[r.start * n_obs..r.end * n_obs],
                        k,
                    );
                    (0..k)
                        .map(|tt| {
                            let t = r.start + tt;
                            let mut c = 0.0;
                            for i in 0..4 {
                                let s = f64::from(ls[i]).exp();
                                let z = (f64::from(actions[t * 4 + i]) - mu[tt * 4 + i]) / s;
                                c += z / s * dmu[tt * 4 + i] + (z * z - 1.0) * f64::from(dls[i]);
                            }
                            c
                        })
                        .collect()
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("meta-gradient thread"))
            .collect()
    });
    parts.concat()
}

/// One thread's share of a minibatch: actor, critic and meta-critic gradients, and the loss
/// statistics (policy loss, value loss, approx. KL, clipped count).
type GradParts = (Vec<f32>, Vec<f32>, Vec<f32>, [f64; 4]);

fn split_ranges(n: usize, parts: usize) -> Vec<std::ops::Range<usize>> {
    let per = n.div_ceil(parts.max(1));
    (0..parts)
        .map(|i| (i * per).min(n)..((i + 1) * per).min(n))
        .collect()
}

fn add_into(a: &mut [f32], b: &[f32]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += y;
    }
}

fn sum_parts(parts: Vec<Vec<f32>>) -> Vec<f32> {
    let mut it = parts.into_iter();
    let mut acc = it.next().unwrap_or_default();
    for p in it {
        add_into(&mut acc, &p);
    }
    acc
}

/// `(x − mean)/(std + 1e-8)` with the unbiased std (torch's, as CleanRL).
pub fn normalized(x: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    if x.len() < 2 {
        return x.iter().map(|_| 0.0).collect();
    }
    let m = x.iter().sum::<f64>() / n;
    let s = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt();
    x.iter().map(|v| (v - m) / (s + 1e-8)).collect()
}

fn explained_variance(values: &[f32], returns: &[f64]) -> f64 {
    let n = returns.len() as f64;
    let mr = returns.iter().sum::<f64>() / n;
    let var_r = returns.iter().map(|r| (r - mr).powi(2)).sum::<f64>() / n;
    let diff: Vec<f64> = returns
        .iter()
        .zip(values)
        .map(|(r, &v)| r - f64::from(v))
        .collect();
    let md = diff.iter().sum::<f64>() / n;
    let var_d = diff.iter().map(|d| (d - md).powi(2)).sum::<f64>() / n;
    if var_r == 0.0 {
        f64::NAN
    } else {
        1.0 - var_d / var_r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = (1_103_515_245u64.wrapping_mul(*seed) + 12_345) % (1 << 31);
        *seed as f64 / (1u64 << 31) as f64 - 0.5
    }

    #[test]
    fn gaussian_logp_matches_the_reference_value() {
        // algorithms.md §6.1 (verified in candle): μ = (0.2, −0.1), log σ = (0, −0.5),
        // a = (0.5, 0.3) → log p = −1.600339612686069.
        let lp = gaussian_logp(&[0.5, 0.3], &[0.2, -0.1], &[0.0, -0.5]);
        assert!((lp + 1.600_339_612_686_069).abs() < 1e-6, "{lp}");
    }

    #[test]
    fn gae_matches_a_direct_sum_with_termination_and_truncation() {
        // One environment, 6 steps: terminated at t = 2, truncated at t = 4, rollout ends at 5.
        let r = [1.0, -2.0, 0.5, 0.3, 0.7, -0.1];
        let v = [0.1f32, 0.2, -0.3, 0.4, 0.5, 0.6];
        let term = [false, false, true, false, false, false];
        let trunc = [false, false, false, false, true, false];
        let fv = [0.0f32, 0.0, 0.0, 0.0, 0.9, 0.0];
        let last = [0.8f32];
        let (g, l) = (0.9, 0.8);
        let (adv, ret) = gae(&r, &v, &fv, &last, &term, &trunc, 1, g, l);
        let v64: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
        // Direct sums of discounted TD errors within each segment.
        let d = |t: usize, next: f64| r[t] + g * next - v64[t];
        let d0 = d(0, v64[1]);
        let d1 = d(1, v64[2]);
        let d2 = d(2, 0.0);
        let d3 = d(3, v64[4]);
        let d4 = d(4, 0.9f32 as f64);
        let d5 = d(5, 0.8f32 as f64);
        let gl = g * l;
        let want = [
            d0 + gl * d1 + gl * gl * d2,
            d1 + gl * d2,
            d2,
            d3 + gl * d4,
            d4,
            d5,
        ];
        for t in 0..6 {
            assert!(
                (adv[t] - want[t]).abs() < 1e-12,
                "t = {t}: {} vs {}",
                adv[t],
                want[t]
            );
            assert!((ret[t] - (want[t] + v64[t])).abs() < 1e-12);
        }
    }

    /// The AR-PPO meta-gradient against central finite differences: η → inner step θ'(η)
    /// (GAE advantages of the reward η·φ, batch-normalised, one preconditioned policy-gradient
    /// step) → J(θ') (an importance-weighted objective on a second batch). The formula uses only
    /// first-order quantities: Ψ, ∂Â/∂η, the forward-mode c_t and g = ∇θ'J.
    #[test]
    fn meta_gradient_matches_central_finite_differences() {
        let mut seed = 12_345u64;
        let shape = MlpShape::new(&[3, 6, 4]);
        let mut actor = shape.init_orthogonal(1.2, 0.5, 9);
        actor.extend([-0.3f32, -0.6, 0.1, -0.2]);
        let (t_n, e_n) = (10, 2);
        let n = t_n * e_n;
        let obs: Vec<f32> = (0..n * 3).map(|_| (2.0 * lcg(&mut seed)) as f32).collect();
        let actions: Vec<f32> = (0..n * 4).map(|_| lcg(&mut seed) as f32).collect();
        let features: Vec<[f64; N_FEATURES]> = (0..n)
            .map(|_| std::array::from_fn(|_| lcg(&mut seed) + 0.5))
            .collect();
        let values: Vec<f32> = (0..n).map(|_| lcg(&mut seed) as f32).collect();
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        term[2 * e_n] = true;
        trunc[6 * e_n + 1] = true;
        let fv: Vec<f32> = (0..n).map(|i| if trunc[i] { 0.3 } else { 0.0 }).collect();
        let last = vec![0.2f32, -0.1];
        let (g, l) = (0.97, 0.9);
        let precond: Vec<f32> = (0..actor.len())
            .map(|_| (1.0 + lcg(&mut seed)) as f32)
            .collect();
        let alpha = 0.5;
        // Second batch for the outer objective.
        let obs2: Vec<f32> = (0..n * 3).map(|_| (2.0 * lcg(&mut seed)) as f32).collect();
        let act2: Vec<f32> = (0..n * 4).map(|_| lcg(&mut seed) as f32).collect();
        let w2: Vec<f64> = (0..n).map(|_| lcg(&mut seed)).collect();
        let eta0: [f64; N_FEATURES] = std::array::from_fn(|j| 0.5 + 0.1 * j as f64);

        let inner = |eta: &[f64; N_FEATURES]| -> (Vec<f32>, Vec<f64>) {
            let r: Vec<f64> = features.iter().map(|phi| env::reward(eta, phi)).collect();
            let (adv, _) = gae(&r, &values, &fv, &last, &term, &trunc, e_n, g, l);
            let ah = normalized(&adv);
            let w: Vec<f64> = ah.iter().map(|a| a / n as f64).collect();
            let gin = weighted_logp_grad(&shape, &actor, &obs, &actions, &w, 2);
            let th: Vec<f32> = actor
                .iter()
                .zip(&gin)
                .zip(&precond)
                .map(|((p, g), c)| p + (alpha as f32) * c * g)
                .collect();
            (th, adv)
        };
        let outer = |th: &[f32]| -> f64 {
            let n_ap = shape.n_params();
            let zero = vec![0.0f32; n_ap];
            let (mu, _) = shape.jvp(&th[..n_ap], &zero, &obs2, n);
            (0..n)
                .map(|t| {
                    let m: Vec<f32> = mu[t * 4..t * 4 + 4].iter().map(|&v| v as f32).collect();
                    w2[t] * gaussian_logp(&act2[t * 4..t * 4 + 4], &m, &th[n_ap..])
                })
                .sum()
        };
        // The formula.
        let (th, adv) = inner(&eta0);
        let gm = weighted_logp_grad(&shape, &th, &obs2, &act2, &w2, 1);
        let u: Vec<f32> = gm.iter().zip(&precond).map(|(a, b)| a * b).collect();
        let c = directional_logp(&shape, &actor, &u, &obs, &actions, 2);
        let psi = feature_gae(&features, &term, &trunc, e_n, g * l);
        let d_adv = advantage_jacobian(&adv, &psi, 1.0);
        let formula = meta_gradient(&c, &d_adv, alpha);
        // Central differences.
        let h = 2e-3;
        let mut max_rel = 0.0f64;
        for j in 0..N_FEATURES {
            let mut a = eta0;
            let mut b = eta0;
            a[j] += h;
            b[j] -= h;
            let fd = (outer(&inner(&a).0) - outer(&inner(&b).0)) / (2.0 * h);
            let scale = formula.iter().map(|v| v.abs()).fold(0.0, f64::max);
            max_rel = max_rel.max((fd - formula[j]).abs() / scale);
            assert!(
                (fd - formula[j]).abs() < 2e-3 * scale,
                "η_{j}: finite differences {fd:e}, formula {:e}",
                formula[j]
            );
        }
        // The gradient is not trivially zero (with V ≠ 0 the advantage is affine, not linear, in
        // η, so it is not orthogonal to η either).
        let norm: f64 = formula.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(norm > 1e-4, "meta-gradient norm {norm}");
        assert!(max_rel < 2e-3);
    }

    fn tiny(alg: Algorithm) -> TrainConfig {
        TrainConfig {
            algorithm: alg,
            env: EnvConfig::default(),
            ppo: PpoConfig {
                num_envs: 4,
                num_steps: 40,
                minibatch: 64,
                epochs: 2,
                ..Default::default()
            },
            meta: MetaConfig::default(),
            seed: 5,
            total_steps: 4 * 40 * 4,
            warm_start: None,
            curriculum: None,
        }
    }

    #[test]
    fn a_checkpoint_without_the_activation_means_libm_and_new_runs_default_to_rational() {
        assert_eq!(PpoConfig::default().activation, Activation::RationalTanh);
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut t = Trainer::new(&sc, tiny(Algorithm::MrPpo)).unwrap();
        t.iterate();
        let json = serde_json::to_string(&t.state()).unwrap();
        // What a checkpoint written before the field existed looks like.
        let old = json.replace(",\"activation\":\"rational-tanh\"", "");
        assert_eq!(
            json.matches("\"activation\"").count(),
            2,
            "config and agent"
        );
        assert!(!old.contains("activation"));
        let st: TrainerState = serde_json::from_str(&old).unwrap();
        assert_eq!(st.learner.cfg.ppo.activation, Activation::LibmTanh);
        assert_eq!(st.learner.agent.activation, Activation::LibmTanh);
        // The two forms give different (close) networks: the field is not ignored.
        let mut cfg = tiny(Algorithm::MrPpo);
        cfg.ppo.activation = Activation::LibmTanh;
        let mut l = Trainer::new(&sc, cfg).unwrap();
        l.iterate();
        assert_ne!(l.learner.agent.actor, t.learner.agent.actor);
        let d = l
            .learner
            .agent
            .actor
            .iter()
            .zip(&t.learner.agent.actor)
            .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(d < 1e-3, "one iteration apart by {d}");
    }

    #[test]
    fn same_seed_same_weights_and_checkpoint_resume_is_exact() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut a = Trainer::new(&sc, tiny(Algorithm::ArPpo)).unwrap();
        let mut b = Trainer::new(&sc, tiny(Algorithm::ArPpo)).unwrap();
        a.iterate();
        b.iterate();
        let st = b.state();
        let json = serde_json::to_string(&st).unwrap();
        let mut c = Trainer::restore(&sc, serde_json::from_str(&json).unwrap()).unwrap();
        a.iterate();
        a.iterate();
        b.iterate();
        b.iterate();
        c.iterate();
        c.iterate();
        assert_eq!(a.learner.agent, b.learner.agent, "same seed, same weights");
        assert_eq!(
            a.learner.agent, c.learner.agent,
            "resumed run equals the uninterrupted one"
        );
        assert_eq!(a.eta(), c.eta());
        assert_ne!(a.eta(), MANUAL_WEIGHTS, "AR-PPO moved η");
        let mut d = Trainer::new(
            &sc,
            TrainConfig {
                seed: 6,
                ..tiny(Algorithm::ArPpo)
            },
        )
        .unwrap();
        d.iterate();
        assert_ne!(d.learner.agent.actor, a.learner.agent.actor);
    }

    #[test]
    fn privileged_critic_same_seed_same_weights_and_checkpoint_resume_is_exact() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let cfg = || {
            let mut c = tiny(Algorithm::ArPpo);
            c.ppo.critic = CriticInput::Privileged;
            // Long enough rollouts that episodes end inside them (truncation bootstraps).
            c.ppo.num_steps = 160;
            c.total_steps = 4 * 160 * 4;
            c
        };
        let mut a = Trainer::new(&sc, cfg()).unwrap();
        let mut b = Trainer::new(&sc, cfg()).unwrap();
        let n_obs = a.learner.cfg.env.layout.len();
        assert_eq!(
            a.learner.agent.actor_sizes[0], n_obs,
            "the actor sees the observation"
        );
        assert_eq!(
            a.learner.agent.critic_sizes[0],
            n_obs + env::PRIVILEGED_LEN,
            "the critic sees the observation and the true state"
        );
        a.iterate();
        b.iterate();
        let json = serde_json::to_string(&b.state()).unwrap();
        assert!(json.contains("\"critic\":\"privileged\"") && json.contains("priv_rms"));
        let mut c = Trainer::restore(&sc, serde_json::from_str(&json).unwrap()).unwrap();
        for t in [&mut a, &mut b, &mut c] {
            t.iterate();
            t.iterate();
        }
        assert!(a.learner.episodes > 0, "episodes ended inside the rollouts");
        assert_eq!(a.learner.agent, b.learner.agent, "same seed, same weights");
        assert_eq!(
            a.learner.agent, c.learner.agent,
            "resumed run equals the uninterrupted one"
        );
        assert_eq!(a.eta(), c.eta());
        // The privileged statistics follow the rollouts (count: 3 batches of 640 rows).
        let rms = a.learner.agent.priv_rms.as_ref().unwrap();
        assert!(
            (rms.count - (3.0 * 640.0 + 1e-4)).abs() < 1e-6,
            "{}",
            rms.count
        );
        assert_eq!(rms.mean.len(), env::PRIVILEGED_LEN);
        // The switch is not ignored: the observation critic learns different weights.
        let mut o = Trainer::new(
            &sc,
            TrainConfig {
                ppo: PpoConfig {
                    critic: CriticInput::Observation,
                    ..cfg().ppo
                },
                ..cfg()
            },
        )
        .unwrap();
        for _ in 0..3 {
            o.iterate();
        }
        assert_ne!(o.learner.agent.actor, a.learner.agent.actor);
        assert!(o.learner.agent.priv_rms.is_none());
        // The policy file is observation-only either way.
        assert_export_is_the_mean_action(&a, &sc);
    }

    #[test]
    fn a_checkpoint_without_the_critic_field_means_the_observation_critic() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut t = Trainer::new(&sc, tiny(Algorithm::MrPpo)).unwrap();
        t.iterate();
        let json = serde_json::to_string(&t.state()).unwrap();
        assert_eq!(json.matches("\"critic\":\"observation\"").count(), 1);
        assert!(
            !json.contains("priv_rms"),
            "no privileged statistics written when off"
        );
        let old = json.replace(",\"critic\":\"observation\"", "");
        let st: TrainerState = serde_json::from_str(&old).unwrap();
        assert_eq!(st.learner.cfg.ppo.critic, CriticInput::Observation);
        assert!(Trainer::restore(&sc, st).is_ok());
        // A privileged configuration without its statistics is refused, not guessed.
        let mut bad: TrainerState = serde_json::from_str(&json).unwrap();
        bad.learner.cfg.ppo.critic = CriticInput::Privileged;
        assert!(Trainer::restore(&sc, bad).is_err());
    }

    #[test]
    fn a_warm_started_actor_is_held_while_the_critics_warm_up() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut cfg = tiny(Algorithm::ArPpo);
        cfg.total_steps *= 2;
        cfg.warm_start = Some(super::super::bc::WarmStart {
            critic_warmup_iterations: 2,
            ..Default::default()
        });
        let mut t = Trainer::new(&sc, cfg).unwrap();
        let n_ap = t.learner.agent.actor_shape().n_params();
        let mlp: Vec<f32> = (0..n_ap).map(|i| 0.01 * ((i % 7) as f32 - 3.0)).collect();
        let mut rms = RunningMeanStd::new(t.learner.agent.obs_rms.mean.len());
        rms.update(&vec![0.5f32; rms.mean.len() * 3]);
        t.warm_start(&mlp, rms.clone());
        assert_eq!(&t.learner.agent.actor[..n_ap], &mlp[..]);
        assert_eq!(t.learner.agent.obs_rms, rms);
        let (actor0, critic0) = (
            t.learner.agent.actor.clone(),
            t.learner.agent.critic.clone(),
        );
        t.iterate();
        t.iterate();
        assert_eq!(t.learner.agent.actor, actor0, "held for 2 iterations");
        assert_ne!(t.learner.agent.critic, critic0, "the critic learns");
        t.iterate();
        assert_ne!(t.learner.agent.actor, actor0, "then PPO moves it");
    }

    #[test]
    fn the_curriculum_caps_the_draws_then_lets_the_mixture_be() {
        let c = Curriculum {
            start_mps: 11.0,
            end_mps: 20.0,
            ramp_fraction: 0.5,
        };
        assert_eq!(c.cap_mps(0.0), Some(11.0));
        assert!((c.cap_mps(0.25).unwrap() - 15.5).abs() < 1e-12);
        assert_eq!(c.cap_mps(0.5), None);
        // approach-low-autopilot draws 10-20 m/s: under a cap of 11 m/s every first episode is
        // at most 11 m/s, and without the curriculum some are above it.
        let sc = shearguard_core::scenario::load("approach-low-autopilot").unwrap();
        let mut cfg = tiny(Algorithm::MrPpo);
        cfg.ppo.num_envs = 8;
        let plain = Trainer::new(&sc, cfg.clone()).unwrap();
        cfg.curriculum = Some(c);
        let capped = Trainer::new(&sc, cfg).unwrap();
        let drawn = |t: &Trainer| -> Vec<f64> {
            t.workers
                .iter()
                .map(|w| crate::env::max_downdraft_mps(w.env.scenario()).unwrap())
                .collect()
        };
        let (p, q) = (drawn(&plain), drawn(&capped));
        assert!(q.iter().all(|&w| w <= 11.0 + 1e-9), "{q:?}");
        assert!(p.iter().any(|&w| w > 11.0), "{p:?}");
        // Draws already under the cap are kept as they were.
        for (a, b) in p.iter().zip(&q) {
            if *a <= 11.0 {
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    fn smoke_training_runs_and_logs() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut t = Trainer::new(&sc, tiny(Algorithm::MrPpo)).unwrap();
        while !t.finished() {
            let l = t.iterate();
            assert!(l.policy_loss.is_finite() && l.value_loss.is_finite());
            assert_eq!(l.eta, MANUAL_WEIGHTS, "MR-PPO keeps the manual weights");
        }
        assert_eq!(t.learner.log.len(), 4);
        assert_eq!(t.learner.global_step, 640);
        assert!(t.learner.episodes > 0);
        assert_export_is_the_mean_action(&t, &sc);
    }

    /// The exported network's action equals the agent's mean action mapped to the limits.
    fn assert_export_is_the_mean_action(t: &Trainer, sc: &shearguard_core::scenario::Scenario) {
        let (lo, hi) = shearguard_guidance::format::obs::action_bounds(&sc.aircraft.profile);
        let net = super::super::export::policy_net(
            &t.learner.agent,
            t.learner.cfg.env.layout,
            lo,
            hi,
            Default::default(),
        );
        let mut e = env::Env::new(sc, EnvConfig::default()).unwrap();
        let o = e.reset(77).unwrap();
        let want = shearguard_guidance::format::obs::to_physical(
            &t.learner.agent.mean_action(&o),
            &lo,
            &hi,
        );
        let got = net.forward(&o);
        for i in 0..4 {
            assert!((want[i] - got[i]).abs() < 1e-5, "{want:?} vs {got:?}");
        }
    }
}
