//! The fliers of the approach modes and **the switch point** ([`Handover`]): until the warning
//! (fixed time or the detector) the approach mode flies; from the warning the escape controller
//! does, for every controller alike. The campaign and the CLI ([`crate::episode::fly`]), the
//! training environment, the vehicle endpoint (which flies the approach mode until the first
//! command arrives) and the demo all go through it. Data types: [`shearguard_core::approach`].

use super::autopilot;
use super::pilot_flown as pilot;
use shearguard_core::approach::ApproachMode;
use shearguard_core::contract::detector::{Trigger, Warning, WarningState};
use shearguard_core::contract::{ControlInput, Controller, Observation};
use shearguard_core::sim::Snapshot;
use shearguard_core::sim::actuators::Controls;

/// Something that flies the aircraft before the warning.
#[derive(Debug, Clone)]
pub enum ApproachFlier {
    /// The AFDS and autothrottle.
    Autopilot(Box<autopilot::Autopilot>),
    /// The pilot model flying the same task.
    Pilot(Box<pilot::PilotFlown>),
}

impl ApproachFlier {
    /// The flier of `scenario`'s approach mode (`None` for `trim-held`), seeded with `seed`.
    pub fn of(scenario: &shearguard_core::scenario::Scenario, seed: u64) -> Option<Self> {
        let plan = scenario.approach;
        match plan.mode {
            ApproachMode::TrimHeld => None,
            ApproachMode::Autopilot => Some(Self::Autopilot(Box::new(autopilot::Autopilot::new(
                scenario,
            )))),
            ApproachMode::Pilot => Some(Self::Pilot(Box::new(pilot::PilotFlown::new(
                autopilot::Autopilot::new(scenario),
                seed,
            )))),
        }
    }

    /// The commands for this control instant.
    pub fn command(&mut self, s: &Snapshot) -> Controls {
        match self {
            Self::Autopilot(a) => a.command(s),
            Self::Pilot(p) => p.command(s),
        }
    }

    /// The autopilot (or the pilot's task).
    pub fn autopilot(&self) -> &autopilot::Autopilot {
        match self {
            Self::Autopilot(a) => a,
            Self::Pilot(p) => p.task(),
        }
    }

    /// Engage the go-around from the state `s`.
    pub fn engage_go_around(&mut self, s: &Snapshot) {
        match self {
            Self::Autopilot(a) => a.engage_go_around(s),
            Self::Pilot(p) => p.task_mut().engage_go_around(s),
        }
    }
}

/// The switch point: the approach mode until the warning, the escape controller from it.
#[derive(Debug, Clone)]
pub struct Handover {
    flier: Option<ApproachFlier>,
    state: WarningState,
    first: Option<(f64, Option<Trigger>)>,
    escape_ended_s: Option<f64>,
    escape_in_command: bool,
}

impl Handover {
    /// For `scenario` with the warning `warning`; `seed` seeds a pilot-flown approach.
    pub fn new(
        scenario: &shearguard_core::scenario::Scenario,
        warning: Warning,
        seed: u64,
    ) -> Self {
        Self {
            flier: ApproachFlier::of(scenario, seed),
            state: WarningState::new(warning),
            first: None,
            escape_ended_s: None,
            escape_in_command: false,
        }
    }

    /// Whether the last commands were the escape controller's (not the approach mode's).
    pub fn escape_in_command(&self) -> bool {
        self.escape_in_command
    }

    /// When the escape ended (the detector's warning cleared) and the go-around took over, s.
    pub fn escape_ended_s(&self) -> Option<f64> {
        self.escape_ended_s
    }

    /// The flaps and gear the approach mode commands (the go-around's schedule), if it moves
    /// them.
    pub fn configuration(&self) -> Option<shearguard_core::sim::configuration::ConfigurationState> {
        self.flier
            .as_ref()
            .and_then(|f| f.autopilot().configuration())
    }

    /// The approach mode's autopilot (or the pilot's task), if it has one.
    pub fn autopilot(&self) -> Option<&autopilot::Autopilot> {
        self.flier.as_ref().map(ApproachFlier::autopilot)
    }

    /// Engage the approach mode's go-around now (the vehicle endpoint, when the escape's
    /// commands stop); nothing without an approach mode.
    pub fn engage_go_around(&mut self, s: &Snapshot) {
        if let Some(f) = self.flier.as_mut() {
            f.engage_go_around(s);
        }
    }

    /// When the warning started, s.
    pub fn warning_since_s(&self) -> Option<f64> {
        self.first.map(|f| f.0)
    }

    /// What raised the warning.
    pub fn trigger(&self) -> Option<Trigger> {
        self.first.and_then(|f| f.1)
    }

    /// Whether an approach mode other than `trim-held` flies before the warning.
    pub fn has_approach_mode(&self) -> bool {
        self.flier.is_some()
    }

    /// The approach mode's commands at this instant, if it has one (the vehicle endpoint uses
    /// this until a command arrives).
    pub fn approach_command(&mut self, s: &Snapshot) -> Option<Controls> {
        self.flier.as_mut().map(|f| f.command(s))
    }

    /// One control instant: update the (latched) warning from the instruments, ask the escape
    /// controller (it always sees the instruments), and return the approach mode's commands
    /// before the warning and the escape controller's from it. With `trim-held` the escape
    /// controller's own commands are used throughout (they hold the trim until the warning).
    pub fn command(&mut self, s: &Snapshot, escape: &mut dyn Controller) -> Controls {
        self.command_obs(s, Observation::from_snapshot(s), escape)
    }

    /// [`Handover::command`] with the instruments `obs` the escape controller and the detector
    /// see (the sensor model's, or the true state's); the approach mode flies on `s`.
    pub fn command_obs(
        &mut self,
        s: &Snapshot,
        obs: Observation,
        escape: &mut dyn Controller,
    ) -> Controls {
        // The first warning hands over to the escape controller. With an approach mode
        // (autopilot, pilot) the escape ends when the detector's warning clears (its
        // hysteresis): the approach mode's go-around flies from then on, and a new warning
        // (the hazard criteria again) hands back to the escape. Without one (`trim-held`, the
        // paper's protocol) and with a fixed warning the escape is latched to the end.
        // A take-off from the runway arms the warning at rotation (TSO-C117a: take-off
        // warnings from rotation): nothing is taken, nor commanded, on the roll before it.
        let rolling = self
            .flier
            .as_ref()
            .and_then(|f| f.autopilot().takeoff())
            .is_some_and(|t| t.stage == autopilot::takeoff::Stage::Roll);
        if rolling && let Some(f) = self.flier.as_mut() {
            return f.command(s);
        }
        let active = self.state.update(&obs);
        if self.first.is_none()
            && let Some(t) = active
        {
            self.first = Some((t, self.state.trigger()));
        }
        let since = self.warning_since_s();
        if since.is_some()
            && active.is_none()
            && self.escape_ended_s.is_none()
            && let Some(f) = self.flier.as_mut()
        {
            f.engage_go_around(s);
            self.escape_ended_s = Some(s.t_s);
        }
        let c = escape.command(&ControlInput {
            obs,
            warning_since_s: since,
        });
        let approach_mode = match (&self.flier, since) {
            (Some(_), None) => true,
            (Some(_), Some(_)) => active.is_none() && self.escape_ended_s.is_some(),
            _ => false,
        };
        self.escape_in_command = !approach_mode;
        match &mut self.flier {
            Some(f) if approach_mode => f.command(s),
            _ => c,
        }
    }
}
