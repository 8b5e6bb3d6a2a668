//! The approach (or initial climb) flown by hand: the autopilot's task — glideslope, localizer,
//! V_app — flown through the human limitations of the existing pilot model
//! (`control::pilot`, same parameter ranges, [`PilotParams`]): the instruments perceived 0.25 s late,
//! stick and thrust levers moved only at decision instants U(0.25, 0.5) s apart and held in
//! between, and the stick's deviation from trim applied with an over-control gain U(1.0, 1.3).
//! No reaction delay: the pilot is flying already. Seeded by the episode seed.
//!
//! **Stick gain adapted to the dynamic pressure.** The stick's deviation from trim is also
//! scaled by `(V_e,trim / V_e)²` (the perceived EAS; within [`MIN_STICK_ADAPTATION`]…1): the
//! elevator's pitching moment grows with q̄, and a human operator adapts their gain to the
//! controlled element's so that the loop's crossover stays where it was (McRuer & Jex 1967,
//! the crossover model's adjustment rule; on the 737 the elevator feel computer's
//! airspeed-scheduled column forces give the same: 737 FCOM D6-27370, Flight Controls,
//! "Elevator Feel System"). Without it the attitude loop, whose
//! gains were chosen at the approach trim, carried the go-around's 1.5 times higher q̄
//! (at V_ref + 30 kt) times the over-control behind the delays and diverged into a pitch
//! oscillation (elevator stop to stop) that ended on the ground or in a stall. Slower than the trim the
//! gain stays the trim's. The delays, the staircase and the over-control are unchanged.

use super::autopilot::Autopilot;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;
use std::collections::VecDeque;

/// The least stick-gain adaptation, a bound (at 1.41 times the trim's EAS), far beyond the go-around's
/// V_ref + 30 kt (about 1.25 times V_app).
pub const MIN_STICK_ADAPTATION: f64 = 0.5;

/// The pilot model's ranges that the approach uses (the values of `control::pilot::PilotParams`,
/// a layer above; an integration test checks they agree).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotParams {
    /// Perception delay, s.
    pub perception_delay_s: f64,
    /// Interval between stick adjustments, s.
    pub decision_interval_s: [f64; 2],
    /// Over-control gain range on the stick deviation from trim.
    pub overcontrol_gain: [f64; 2],
}

impl Default for PilotParams {
    fn default() -> Self {
        Self {
            perception_delay_s: 0.25,
            decision_interval_s: [0.25, 0.5],
            overcontrol_gain: [1.0, 1.3],
        }
    }
}

/// A pilot flying the approach.
#[derive(Debug, Clone)]
pub struct PilotFlown {
    /// The pilot model's ranges (the reaction delay is not used).
    pub params: PilotParams,
    inner: Autopilot,
    rng: ChaCha8Rng,
    gain: f64,
    history: VecDeque<Snapshot>,
    next_decision_s: f64,
    held: Option<Controls>,
}

impl PilotFlown {
    /// The pilot flying `inner`'s task, seeded with `seed`.
    pub fn new(inner: Autopilot, seed: u64) -> Self {
        let params = PilotParams::default();
        let mut rng =
            ChaCha8Rng::seed_from_u64(shearguard_core::wind::mix_seed(seed ^ 0x4150_5052));
        let gain = rng.random_range(params.overcontrol_gain[0]..=params.overcontrol_gain[1]);
        Self {
            params,
            inner,
            rng,
            gain,
            history: VecDeque::new(),
            next_decision_s: f64::NEG_INFINITY,
            held: None,
        }
    }

    /// The task flown (the autopilot whose commands the pilot follows).
    pub fn task(&self) -> &Autopilot {
        &self.inner
    }

    /// The task flown, to change it (engage the go-around).
    pub fn task_mut(&mut self) -> &mut Autopilot {
        &mut self.inner
    }

    /// The over-control gain drawn for this episode.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// The pilot's stick-gain adaptation to the dynamic pressure perceived, `(V_e,trim /
    /// V_e)²` within [`MIN_STICK_ADAPTATION`]…1 (module docs): the elevator's pitching moment
    /// grows with q̄, and a pilot keeps the loop's crossover where it was by moving the stick
    /// less; slower than the trim the gain stays the trim's.
    pub fn stick_adaptation(&self, perceived: &Snapshot) -> f64 {
        let eas = self.inner.eas_mps(perceived).max(1.0);
        (self.inner.trim_eas_mps() / eas)
            .powi(2)
            .clamp(MIN_STICK_ADAPTATION, 1.0)
    }

    /// The commands for this control instant.
    pub fn command(&mut self, s: &Snapshot) -> Controls {
        self.history.push_back(*s);
        let p = self.params;
        while self.history.len() > 1 && self.history[1].t_s <= s.t_s - p.perception_delay_s + 1e-9 {
            self.history.pop_front();
        }
        let mut perceived = self.history[0];
        // The task's clock is the pilot's own (the perceived state is old, the time is now).
        perceived.t_s = s.t_s;
        let target = self.inner.command(&perceived);
        if let Some(h) = self.held
            && s.t_s + 1e-9 < self.next_decision_s
        {
            return h;
        }
        self.next_decision_s = s.t_s
            + self
                .rng
                .random_range(p.decision_interval_s[0]..=p.decision_interval_s[1]);
        let base = self.inner.trim_controls();
        let k_q = self.stick_adaptation(&perceived);
        let prof = self.inner.profile();
        let c = Controls {
            throttle: target.throttle,
            elevator_rad: prof.elevator.clip(
                base.elevator_rad + self.gain * k_q * (target.elevator_rad - base.elevator_rad),
            ),
            aileron_rad: prof.aileron.clip(self.gain * target.aileron_rad),
            rudder_rad: prof.rudder.clip(target.rudder_rad),
        };
        self.held = Some(c);
        c
    }
}
