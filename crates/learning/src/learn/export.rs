//! From a trained [`Agent`] to the policy file's network ([`PolicyNet`]), and greedy evaluation
//! of an agent in the environment (pure: no I/O).

use super::ppo::{Agent, TrainConfig};
use crate::env::{self, Env, EpisodeSummary};
use shearguard_core::scenario::Scenario;
use shearguard_guidance::format::history::{self, ObsHistory};
use shearguard_guidance::format::obs::{self, ObsLayout};
use shearguard_guidance::format::policy::{Dense, PolicyNet};
use std::collections::BTreeMap;

/// The deterministic policy of `agent` as the policy file's network: the frozen observation
/// statistics, the actor MLP (without log σ), the clipped canonical action mapped to the
/// actuator profile's physical ranges; with a `history`, every stacked input named and the
/// history stated under its metadata key ([`shearguard_guidance::format::history`]).
pub fn policy_net(
    agent: &Agent,
    layout: ObsLayout,
    history: Option<ObsHistory>,
    low: [f32; 4],
    high: [f32; 4],
    mut metadata: BTreeMap<String, String>,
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
    if let Some(h) = &history {
        let (k, v) = history::history_metadata(layout, h);
        metadata.insert(k, v);
    }
    let fields = history::input_fields(layout, history.as_ref());
    PolicyNet {
        layout: layout.name().to_string(),
        obs_names: fields.iter().map(|f| f.0.clone()).collect(),
        obs_units: fields.iter().map(|f| f.1.to_string()).collect(),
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
        cfg.env
            .action_space
            .fields()
            .iter()
            .map(|f| f.name)
            .collect::<Vec<_>>()
            .join(","),
    );
    // Who commands thrust in the warning: the thrust rule overrides the throttle output in
    // training whenever it is on, so such a file's throttle output is not a command.
    m.insert(
        shearguard_guidance::control::rta::THRUST_AUTHORITY_KEY.into(),
        if cfg.env.thrust_rule {
            shearguard_guidance::control::rta::ThrustAuthority::Rule
        } else {
            shearguard_guidance::control::rta::ThrustAuthority::Policy
        }
        .as_str()
        .into(),
    );
    if cfg.env.action_space != obs::ActionSpace::Surfaces {
        m.insert(obs::ACTION_SPACE_KEY.into(), cfg.env.action_space.name());
    }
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
        history: history::history_of(&net.metadata, layout).ok().flatten(),
        action_space: net.action_space().unwrap_or_default(),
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
        e.step_physical(&a);
        obs = e.obs_vector();
    }
    Ok(e.summary())
}

/// Greedy episodes of a training mixture the envelope is derived over by default (with
/// [`ENVELOPE_EPISODES`] draws of about 300 decisions each, the 0.1 % quantile is about the
/// 80th most extreme of 80,000 observations).
pub const ENVELOPE_EPISODES: usize = 256;

/// The draw seeds of the envelope's episodes: `n` seeds from `seed`'s own stream
/// (`0xE4E1_0000_0000 + seed·2²⁰ + k`, k = 1..=n), apart from the training's and the
/// evaluation's (`0xE7A1_0000 + k`).
pub fn envelope_seeds(seed: u64, n: usize) -> Vec<u64> {
    (1..=n as u64)
        .map(|k| {
            0xE4E1_0000_0000u64
                .wrapping_add(seed.wrapping_shl(20))
                .wrapping_add(k)
        })
        .collect()
}

/// Why an envelope could not be derived.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvelopeStampError {
    /// Flying an episode failed.
    #[error("flying the envelope's episodes: {0}")]
    Env(#[from] env::EnvError),
    /// The observations give no envelope.
    #[error("deriving the envelope: {0}")]
    Envelope(#[from] shearguard_guidance::control::rta::EnvelopeError),
    /// The network's layout is not one of the known ones.
    #[error("{0}")]
    Layout(#[from] shearguard_guidance::format::obs::UnknownLayout),
}

/// The observations the greedy policy acts on (row-major, from the warning to the episode's
/// end, the last state after the final action left out), flying draw `seeds` of `mixture` in
/// the environment `cfg`, on `threads` threads.
///
/// # Errors
/// An environment error.
pub fn reached_observations(
    net: &PolicyNet,
    mixture: &shearguard_core::scenario::TrainingMixture,
    cfg: env::EnvConfig,
    seeds: &[u64],
    threads: usize,
) -> Result<Vec<f32>, env::EnvError> {
    let one = |seed: u64| -> Result<Vec<f32>, env::EnvError> {
        let mut e = Env::with_mixture(mixture, cfg)?;
        let mut obs = e.reset(seed)?;
        let mut rows = Vec::new();
        while !e.done() {
            rows.extend_from_slice(&obs);
            let a = net.forward(&obs);
            e.step_physical(&a);
            obs = e.obs_vector();
        }
        Ok(rows)
    };
    let chunk = seeds.len().div_ceil(threads.max(1)).max(1);
    let parts: Vec<Result<Vec<f32>, env::EnvError>> = std::thread::scope(|sc| {
        let hs: Vec<_> = seeds
            .chunks(chunk)
            .map(|ch| {
                let one = &one;
                sc.spawn(move || {
                    let mut rows = Vec::new();
                    for &s in ch {
                        rows.extend(one(s)?);
                    }
                    Ok(rows)
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("envelope thread"))
            .collect()
    });
    let mut rows = Vec::new();
    for p in parts {
        rows.extend(p?);
    }
    Ok(rows)
}

/// Derive the envelope of `net` from the states it reaches flying `seeds` draws of `mixture`
/// (its training distribution) in `cfg` ([`reached_observations`],
/// [`Envelope::derive`](shearguard_guidance::control::rta::Envelope::derive) with `rule`) and
/// write it with its derivation into `net.metadata`.
///
/// # Errors
/// [`EnvelopeStampError`].
pub fn stamp_envelope(
    net: &mut PolicyNet,
    mixture: &shearguard_core::scenario::TrainingMixture,
    cfg: env::EnvConfig,
    seeds: &[u64],
    rule: &shearguard_guidance::control::rta::EnvelopeRule,
    threads: usize,
) -> Result<shearguard_guidance::control::rta::EnvelopeDerivation, EnvelopeStampError> {
    use shearguard_guidance::control::rta::Envelope;
    let layout = ObsLayout::parse(&net.layout)?;
    let mut rows = reached_observations(net, mixture, cfg, seeds, threads)?;
    if cfg.obs_len() != layout.len() {
        // With history the envelope bounds the newest frame (what the monitor checks).
        let (w, n) = (layout.len(), cfg.obs_len());
        rows = rows.chunks_exact(n).flat_map(|r| r[..w].to_vec()).collect();
    }
    let source = format!(
        "the greedy policy flying {} draws of `{}` (training draws; seeds {}..={}) in its training environment, from the warning on",
        seeds.len(),
        mixture.name,
        seeds.first().copied().unwrap_or_default(),
        seeds.last().copied().unwrap_or_default()
    );
    // The observed throttle and surfaces lie within the surfaces' bounds: the file's own for a
    // surfaces policy, the profile's for a guidance policy (whose outputs are references).
    let surfaces = match cfg.action_space {
        obs::ActionSpace::Surfaces => (net.action_low, net.action_high),
        obs::ActionSpace::Guidance { .. } => obs::action_bounds(&mixture.first().aircraft.profile),
    };
    let limits = shearguard_guidance::control::rta::physical_limits_of(layout, Some(surfaces));
    let (envelope, derivation) = Envelope::derive(layout, &rows, rule, &limits, &source)?;
    envelope.stamp(&derivation, &mut net.metadata);
    Ok(derivation)
}

/// The environment a policy file was trained in: its `train_config`'s `env` when the metadata
/// has one that parses, else the default environment with the file's `layout`.
pub fn training_env_of(metadata: &BTreeMap<String, String>, layout: ObsLayout) -> env::EnvConfig {
    metadata
        .get("train_config")
        .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
        .and_then(|v| serde_json::from_value::<env::EnvConfig>(v["env"].clone()).ok())
        .filter(|c| c.layout == layout)
        .unwrap_or(env::EnvConfig {
            layout,
            history: history::history_of(metadata, layout).ok().flatten(),
            ..Default::default()
        })
}
