//! The windshear warning: a fixed time (the paper's t = 10 s), or a detector on the instruments —
//! the paper's energy-loss trigger (airspeed rate below a threshold while low) and the F-factor
//! (instantaneous and 1-km mean) — with hysteresis. Pure: no I/O, no clock.

use super::Observation;
use serde::{Deserialize, Serialize};

/// Detector thresholds. Defaults: the paper's root trigger (V̇ < −2 m/s² and h < 300 m) and the
/// F-factor levels of docs/physics.md#thresholds (1-km mean ≥ 0.105 warning — an assumption flagged there;
/// instantaneous ≥ 0.15 sustained), armed below 1500 ft radio altitude.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Energy-loss trigger: airspeed rate below this, m/s².
    pub airspeed_rate_below_mps2: f64,
    /// … while below this height, m.
    pub energy_trigger_height_below_m: f64,
    /// 1-km mean F at or above this triggers.
    pub f_mean_at_least: f64,
    /// Instantaneous F at or above this, for `f_instant_hold_s`, triggers.
    pub f_instant_at_least: f64,
    /// How long the instantaneous condition must hold, s.
    pub f_instant_hold_s: f64,
    /// Armed only below this height, m (1500 ft).
    pub armed_below_m: f64,
    /// Once triggered, clear only after every condition has been false for this long, s.
    pub clear_after_s: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            airspeed_rate_below_mps2: -2.0,
            energy_trigger_height_below_m: 300.0,
            f_mean_at_least: crate::wind::ffactor::F_WARNING_THRESHOLD,
            f_instant_at_least: 0.15,
            f_instant_hold_s: 1.0,
            armed_below_m: crate::units::ft_to_m(1500.0),
            clear_after_s: 5.0,
        }
    }
}

/// Why the warning fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trigger {
    /// The fixed warning time.
    FixedTime,
    /// Airspeed rate below threshold while low.
    EnergyLoss,
    /// 1-km mean F.
    FFactorMean,
    /// Sustained instantaneous F.
    FFactorInstant,
}

/// The warning source of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Warning {
    /// At a fixed time, s.
    Fixed {
        /// Time, s.
        t_s: f64,
    },
    /// From the detector.
    Detector(DetectorConfig),
}

/// The warning state machine.
#[derive(Debug, Clone)]
pub struct WarningState {
    source: Warning,
    since_s: Option<f64>,
    trigger: Option<Trigger>,
    instant_since_s: Option<f64>,
    quiet_since_s: Option<f64>,
}

impl WarningState {
    /// A fresh state for `source`.
    pub fn new(source: Warning) -> Self {
        Self {
            source,
            since_s: None,
            trigger: None,
            instant_since_s: None,
            quiet_since_s: None,
        }
    }

    /// Time the current warning started, s.
    pub fn since_s(&self) -> Option<f64> {
        self.since_s
    }

    /// What fired the current (or last) warning.
    pub fn trigger(&self) -> Option<Trigger> {
        self.trigger
    }

    /// Update with an observation; returns the start time of the active warning, if any.
    pub fn update(&mut self, obs: &Observation) -> Option<f64> {
        match self.source {
            Warning::Fixed { t_s } => {
                if self.since_s.is_none() && obs.t_s + super::TIME_TOLERANCE_S >= t_s {
                    self.since_s = Some(obs.t_s);
                    self.trigger = Some(Trigger::FixedTime);
                }
            }
            Warning::Detector(c) => {
                let armed = obs.height_m < c.armed_below_m;
                if armed && obs.f_factor >= c.f_instant_at_least {
                    self.instant_since_s.get_or_insert(obs.t_s);
                } else {
                    self.instant_since_s = None;
                }
                let energy = obs.airspeed_rate_mps2 < c.airspeed_rate_below_mps2
                    && obs.height_m < c.energy_trigger_height_below_m;
                let mean = obs.f_factor_1km >= c.f_mean_at_least;
                let instant = self
                    .instant_since_s
                    .is_some_and(|t| obs.t_s - t + 1e-9 >= c.f_instant_hold_s);
                let fired = if !armed {
                    None
                } else if energy {
                    Some(Trigger::EnergyLoss)
                } else if mean {
                    Some(Trigger::FFactorMean)
                } else if instant {
                    Some(Trigger::FFactorInstant)
                } else {
                    None
                };
                match (self.since_s, fired) {
                    (None, Some(t)) => {
                        self.since_s = Some(obs.t_s);
                        self.trigger = Some(t);
                        self.quiet_since_s = None;
                    }
                    (Some(_), Some(_)) => self.quiet_since_s = None,
                    (Some(_), None) => {
                        let q = *self.quiet_since_s.get_or_insert(obs.t_s);
                        if obs.t_s - q + 1e-9 >= c.clear_after_s {
                            self.since_s = None;
                            self.quiet_since_s = None;
                        }
                    }
                    (None, None) => {}
                }
            }
        }
        self.since_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(t: f64, h: f64, vdot: f64, f: f64, f1: f64) -> Observation {
        Observation {
            t_s: t,
            airspeed_mps: 70.0,
            airspeed_rate_mps2: vdot,
            height_m: h,
            vertical_speed_mps: -3.0,
            pitch_rad: 0.05,
            roll_rad: 0.0,
            yaw_rad: 0.0,
            rates_body_radps: [0.0; 3],
            alpha_rad: 0.12,
            beta_rad: 0.0,
            throttle: 0.2,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
            f_factor: f,
            f_factor_1km: f1,
        }
    }

    #[test]
    fn fixed_warning_starts_at_its_time_and_stays() {
        let mut w = WarningState::new(Warning::Fixed { t_s: 10.0 });
        assert_eq!(w.update(&obs(9.9, 400.0, 0.0, 0.0, 0.0)), None);
        assert_eq!(
            w.update(&obs(9.999_999_9, 400.0, 0.0, 0.0, 0.0)),
            Some(9.999_999_9)
        );
        assert_eq!(
            w.update(&obs(30.0, 400.0, 0.0, 0.0, 0.0)),
            Some(9.999_999_9)
        );
        assert_eq!(w.trigger(), Some(Trigger::FixedTime));
    }

    #[test]
    fn detector_triggers_holds_and_clears_with_hysteresis() {
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::default()));
        // Energy loss high up: the paper's trigger needs h < 300 m.
        assert_eq!(w.update(&obs(1.0, 400.0, -3.0, 0.0, 0.0)), None);
        assert_eq!(w.update(&obs(1.1, 250.0, -3.0, 0.0, 0.0)), Some(1.1));
        assert_eq!(w.trigger(), Some(Trigger::EnergyLoss));
        // Conditions gone: stays on for clear_after_s, then clears.
        assert_eq!(w.update(&obs(2.0, 250.0, 0.0, 0.0, 0.0)), Some(1.1));
        assert_eq!(w.update(&obs(6.9, 250.0, 0.0, 0.0, 0.0)), Some(1.1));
        assert_eq!(w.update(&obs(7.0, 250.0, 0.0, 0.0, 0.0)), None);
        // The 1-km mean F fires at 0.105, not below.
        assert_eq!(w.update(&obs(8.0, 400.0, 0.0, 0.0, 0.104)), None);
        assert_eq!(w.update(&obs(8.1, 400.0, 0.0, 0.0, 0.105)), Some(8.1));
        assert_eq!(w.trigger(), Some(Trigger::FFactorMean));
        // Not armed above 1500 ft.
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::default()));
        assert_eq!(w.update(&obs(1.0, 600.0, -5.0, 0.5, 0.5)), None);
        // Instantaneous F must be sustained.
        assert_eq!(w.update(&obs(2.0, 400.0, 0.0, 0.2, 0.0)), None);
        assert_eq!(w.update(&obs(2.5, 400.0, 0.0, 0.2, 0.0)), None);
        assert_eq!(w.update(&obs(3.0, 400.0, 0.0, 0.2, 0.0)), Some(3.0));
        assert_eq!(w.trigger(), Some(Trigger::FFactorInstant));
    }
}
