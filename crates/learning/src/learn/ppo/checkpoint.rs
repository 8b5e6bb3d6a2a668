//! A training run's resumable state: each environment replayed from its seed and actions, the learner, the iteration.

use super::*;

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
