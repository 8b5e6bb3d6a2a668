//! A human-pilot model for the paper's human comparison: a trained pilot flying the recovery
//! procedure ([`super::procedure`]) with human limitations —
//!
//! * **reaction delay** to the warning, drawn from U(1.0, 1.5) s (the range the issue and the
//!   seed give for an unexpected alert); nothing changes before it;
//! * **perception delay** of 0.25 s on the instruments (the effective time delay of McRuer's
//!   crossover model of manual control, 0.2–0.4 s); with 10 Hz instruments the pilot sees the
//!   newest sample at least 0.25 s old, i.e. 0.3 s;
//! * **zero-order-hold staircase inputs**: the stick and the levers move only at discrete
//!   decision instants spaced U(0.25, 0.5) s apart, and are held in between;
//! * **over-control**: the pilot applies the procedure's stick deviation from trim times a gain
//!   drawn from U(1.0, 1.3), which with the delays gives the over-control and
//!   pilot-induced-oscillation tendency the paper describes (with the first draft's
//!   U(0.4, 0.8) s staircase and U(1.1, 1.5) gain the loop diverged into PIO even in still air,
//!   which a trained crew does not do; those ranges were narrowed to keep still-air flight
//!   stable, not tuned on the encounters);
//! * the pitch ceiling is taken 1° below the stick shaker (a pilot backs off at the first
//!   shaker);
//! * throttle pushed to the stop at the first decision after the reaction delay.
//!
//! Every draw comes from a ChaCha8 stream seeded by the episode seed (plus `seed_offset`), so the
//! same seed flies the same pilot. The parameters are documented assumptions, not a fit: **the
//! paper's flight-data-recorder trace of its human pilot is private**, and no data are
//! invented here.

use super::procedure::RecoveryProcedure;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::sim::actuators::Controls;
use std::collections::VecDeque;

/// Ranges of the pilot's random parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PilotParams {
    /// Reaction delay range, s.
    pub reaction_delay_s: [f64; 2],
    /// Perception delay, s.
    pub perception_delay_s: f64,
    /// Interval between stick adjustments, s.
    pub decision_interval_s: [f64; 2],
    /// Over-control gain range on the stick deviation from trim.
    pub overcontrol_gain: [f64; 2],
    /// The pilot aims this far below the stick-shaker α, rad (1°: backing off at the first
    /// shaker, as trained).
    pub shaker_margin_rad: f64,
}

impl Default for PilotParams {
    fn default() -> Self {
        Self {
            reaction_delay_s: [1.0, 1.5],
            perception_delay_s: 0.25,
            decision_interval_s: [0.25, 0.5],
            overcontrol_gain: [1.0, 1.3],
            shaker_margin_rad: 0.0175,
        }
    }
}

/// The pilot model.
#[derive(Debug, Clone, Default)]
pub struct PilotModel {
    /// Parameter ranges.
    pub params: PilotParams,
    /// Added to the episode seed (to fly several pilots on one seed).
    pub seed_offset: u64,
    inner: RecoveryProcedure,
    ctx: Option<EpisodeContext>,
    rng: Option<ChaCha8Rng>,
    reaction_s: f64,
    gain: f64,
    history: VecDeque<ControlInput>,
    next_decision_s: f64,
    held: Option<Controls>,
}

impl PilotModel {
    /// The reaction delay and over-control gain drawn for the current episode.
    pub fn drawn(&self) -> (f64, f64) {
        (self.reaction_s, self.gain)
    }
}

impl Controller for PilotModel {
    fn name(&self) -> String {
        "pilot".into()
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        let mut rng = ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(
            ctx.seed.wrapping_add(self.seed_offset),
        ));
        let p = &self.params;
        self.reaction_s = rng.random_range(p.reaction_delay_s[0]..=p.reaction_delay_s[1]);
        self.gain = rng.random_range(p.overcontrol_gain[0]..=p.overcontrol_gain[1]);
        self.rng = Some(rng);
        self.inner.params.shaker_margin_rad = p.shaker_margin_rad;
        self.inner.reset(ctx);
        self.ctx = Some(ctx.clone());
        self.history.clear();
        self.next_decision_s = f64::NEG_INFINITY;
        self.held = None;
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let trim = ctx.trim;
        self.history.push_back(*i);
        let p = self.params;
        // What the pilot perceives: the instruments `perception_delay_s` ago.
        while self.history.len() > 1
            && self.history[1].obs.t_s <= i.obs.t_s - p.perception_delay_s + 1e-9
        {
            self.history.pop_front();
        }
        let perceived = self.history[0];
        let acting = i
            .warning_since_s
            .is_some_and(|w| i.obs.t_s + 1e-9 >= w + self.reaction_s);
        if !acting {
            return self.held.unwrap_or(trim);
        }
        // The pilot flies the procedure on the perceived instruments (warning already known).
        let target = self.inner.command(&ControlInput {
            obs: perceived.obs,
            warning_since_s: i.warning_since_s,
        });
        if i.obs.t_s + 1e-9 < self.next_decision_s {
            return self.held.unwrap_or(trim);
        }
        let rng = self.rng.as_mut().expect("reset before command");
        self.next_decision_s =
            i.obs.t_s + rng.random_range(p.decision_interval_s[0]..=p.decision_interval_s[1]);
        let prof = &ctx.profile;
        let c = Controls {
            throttle: prof.throttle_max,
            elevator_rad: prof
                .elevator
                .clip(trim.elevator_rad + self.gain * (target.elevator_rad - trim.elevator_rad)),
            aileron_rad: prof.aileron.clip(self.gain * target.aileron_rad),
            rudder_rad: prof.rudder.clip(target.rudder_rad),
        };
        self.held = Some(c);
        c
    }
}
