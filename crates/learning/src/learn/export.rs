//! From a trained [`Agent`] to the policy file's network ([`PolicyNet`]), and greedy evaluation
//! of an agent in the environment (pure: no I/O).

use super::ppo::{Agent, TrainConfig};
use crate::env::{self, Env, EpisodeSummary};
use shearguard_core::scenario::Scenario;
use shearguard_guidance::format::obs::{self, ACTION_FIELDS, ObsLayout};
use shearguard_guidance::format::policy::{Dense, PolicyNet};
use std::collections::BTreeMap;

/// The deterministic policy of `agent` as the policy file's network: the frozen observation
/// statistics, the actor MLP (without log σ), the clipped canonical action mapped to the
/// actuator profile's physical ranges.
pub fn policy_net(
    agent: &Agent,
    layout: ObsLayout,
    low: [f32; 4],
    high: [f32; 4],
    metadata: BTreeMap<String, String>,
) -> PolicyNet {
    let sizes = &agent.actor_sizes;
    let mut layers = Vec::new();
    let mut off = 0;
    for w in sizes.windows(2) {
        let (i, o) = (w[0], w[1]);
        layers.push(Dense {
            n_in: i,
            n_out: o,
            weight: agent.actor[off..off + i * o].to_vec(),
            bias: agent.actor[off + i * o..off + i * o + o].to_vec(),
        });
        off += i * o + o;
    }
    let output = layers.pop().expect("an actor has an output layer");
    PolicyNet {
        layout: layout.name().to_string(),
        obs_names: layout.fields().iter().map(|f| f.name.to_string()).collect(),
        obs_units: layout.fields().iter().map(|f| f.unit.to_string()).collect(),
        obs_mean: agent.obs_rms.mean.iter().map(|&v| v as f32).collect(),
        obs_var: agent.obs_rms.var.iter().map(|&v| v as f32).collect(),
        hidden: layers,
        output,
        action_low: low,
        action_high: high,
        metadata,
    }
}

/// Metadata of a trained policy (the exporter adds the layouts, git revision and version).
pub fn metadata(
    cfg: &TrainConfig,
    scenario: &str,
    extra: &[(&str, String)],
) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("algorithm".into(), cfg.algorithm.name().into());
    m.insert("scenarios".into(), scenario.into());
    m.insert("seed".into(), cfg.seed.to_string());
    m.insert("total_steps".into(), cfg.total_steps.to_string());
    m.insert(
        "action_order".into(),
        ACTION_FIELDS
            .iter()
            .map(|f| f.name)
            .collect::<Vec<_>>()
            .join(","),
    );
    m.insert(
        "train_config".into(),
        serde_json::to_string(cfg).expect("config serialises"),
    );
    for (k, v) in extra {
        m.insert((*k).to_string(), v.clone());
    }
    m
}

/// Fly the policy net's deterministic action through one encounter (`seed` for the draw, or
/// the scenario as written with `randomize = false`) from the warning, as the environment does.
///
/// # Errors
/// An environment error.
pub fn evaluate_net(
    net: &PolicyNet,
    scenario: &Scenario,
    layout: ObsLayout,
    seed: u64,
    randomize: bool,
) -> Result<EpisodeSummary, env::EnvError> {
    let cfg = env::EnvConfig {
        layout,
        ..Default::default()
    };
    evaluate_net_with(net, scenario, cfg, seed, randomize)
}

/// [`evaluate_net`] in an environment with the settings `cfg` (a run's own: its warning,
/// error forms and thrust rule).
///
/// # Errors
/// An environment error.
pub fn evaluate_net_with(
    net: &PolicyNet,
    scenario: &Scenario,
    cfg: env::EnvConfig,
    seed: u64,
    randomize: bool,
) -> Result<EpisodeSummary, env::EnvError> {
    let mut sc = scenario.clone();
    if !randomize {
        sc.randomize = None;
    }
    run_greedy(net, Env::new(&sc, cfg)?, seed)
}

/// The greedy policy on episode `seed` of a training mixture, in an environment with `cfg`.
///
/// # Errors
/// An environment error.
pub fn evaluate_net_in(
    net: &PolicyNet,
    mixture: &shearguard_core::scenario::TrainingMixture,
    cfg: env::EnvConfig,
    seed: u64,
) -> Result<EpisodeSummary, env::EnvError> {
    run_greedy(net, Env::with_mixture(mixture, cfg)?, seed)
}

fn run_greedy(net: &PolicyNet, mut e: Env, seed: u64) -> Result<EpisodeSummary, env::EnvError> {
    let mut obs = e.reset(seed)?;
    while !e.done() {
        let a = net.forward(&obs);
        e.step_controls(&obs::controls_of(&a));
        obs = e.obs_vector();
    }
    Ok(e.summary())
}
