//! The windshear warning: a fixed time (the paper's t = 10 s), or a detector on the instruments —
//! an energy-loss term (by default inertially compensated: the airspeed rate minus the
//! along-path inertial acceleration, so that the crew's own manoeuvres cancel out; or the
//! paper's trigger, the airspeed rate alone, for the reproduction) and the F-factor
//! (instantaneous and 1-km mean) — with hysteresis. Pure: no I/O, no clock.
//!
//! Time between observations counts towards a hold or a clear only up to
//! [`MAX_COUNTED_STEP_S`] per observation, and an observation not newer than the last is
//! ignored: a burst of missing or out-of-order telemetry never creates or clears a warning on
//! its own.

use super::Observation;
use serde::{Deserialize, Serialize};

/// The most time one observation step counts towards a hold or a clear, s (a longer gap is
/// missing data, not evidence).
pub const MAX_COUNTED_STEP_S: f64 = 0.25;

/// Which energy-loss term the detector uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EnergyLossTerm {
    /// The airspeed rate less the along-path inertial acceleration
    /// ([`Observation::compensated_airspeed_rate_mps2`], `−Ẇx`): what the air mass takes, zero
    /// in any manoeuvre in a steady wind (reactive systems, TSO-C117a).
    #[default]
    Compensated,
    /// The paper's trigger: the airspeed rate alone (a pull-up, rotation or go-around low down
    /// trips it); for the paper reproduction.
    AirspeedRate,
}

impl EnergyLossTerm {
    /// Its name in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Compensated => "compensated",
            Self::AirspeedRate => "airspeed-rate",
        }
    }

    /// The term's value in `obs`, m/s².
    pub fn of(self, obs: &Observation) -> f64 {
        match self {
            Self::Compensated => obs.compensated_airspeed_rate_mps2,
            Self::AirspeedRate => obs.airspeed_rate_mps2,
        }
    }
}

/// Detector thresholds. Defaults: the pick of the stated search on training flights
/// (`shearguard alerts-tune`, policies/ops/detector/chosen.toml,
/// docs/algorithms.md#choosing-the-detectors-settings): the energy-loss term compensated,
/// with the paper's root trigger levels (below −2 m/s² and h < 300 m) held 2 s; the 1-km mean
/// F ≥ 0.105 of docs/physics.md#thresholds (an assumption flagged there); the instantaneous F
/// at a gust-adaptive level 0.08 + 0.75 σ (σ over τ = 120 s) held 2 s; the smoothed F
/// (τ = 10 s) ≥ 0.1 held 1 s; armed below 1500 ft radio altitude. The fixed levels before
/// the search are [`DetectorConfig::fixed_levels`]; the paper's trigger is
/// [`DetectorConfig::paper`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// The energy-loss term: `compensated` (default) or `airspeed-rate` (the paper's).
    pub energy_loss: EnergyLossTerm,
    /// Energy-loss trigger: the term below this, m/s².
    pub airspeed_rate_below_mps2: f64,
    /// … while below this height, m.
    pub energy_trigger_height_below_m: f64,
    /// … held for this long, s (0: the paper's, at once; default 2 s: the term is a
    /// difference of two noisy rates).
    pub energy_hold_s: f64,
    /// 1-km mean F at or above this (plus `f_mean_noise_gain · max(0, σ −
    /// f_mean_noise_deadband)`), for `f_mean_hold_s`, triggers.
    pub f_mean_at_least: f64,
    /// How long the 1-km mean condition must hold, s (0: at once, the published alert).
    pub f_mean_hold_s: f64,
    /// Gust-adaptive part of the 1-km mean term's level (0: off, the fixed published level):
    /// its level is `f_mean_at_least + f_mean_noise_gain · max(0, σ − f_mean_noise_deadband)`,
    /// the same σ as the instantaneous term's (`f_noise_gain`, over `f_noise_filter_s`). The
    /// *sensed* 1-km mean includes the turbulence's along-track wind rate, whose 1-km average
    /// in severe turbulence reaches the published level without any shear
    /// (docs/algorithms.md).
    pub f_mean_noise_gain: f64,
    /// A dead band on σ for the 1-km mean term's gust-adaptive part, in σ's units (F): σ up
    /// to this leaves the level at `f_mean_at_least`, above it the level rises by
    /// `f_mean_noise_gain · (σ − f_mean_noise_deadband)`. σ is not zero in calm air (sensor
    /// noise, and the burst's own fluctuation below its smoothed F), so without a dead band
    /// the gain raises the level against a marginal calm-air hazard too. 0 (the default): no
    /// dead band, the level as before the key existed.
    pub f_mean_noise_deadband: f64,
    /// Instantaneous F at or above this, for `f_instant_hold_s`, triggers.
    pub f_instant_at_least: f64,
    /// How long the instantaneous condition must hold, s.
    pub f_instant_hold_s: f64,
    /// Time constant of a first-order low-pass filter on the instantaneous F before its
    /// threshold, s (0: none). Turbulence puts most of its wind-rate variance at high
    /// frequency; a shear that endangers the aircraft lasts many seconds.
    pub f_instant_filter_s: f64,
    /// The same filter on the energy-loss term, s (0: none).
    pub energy_filter_s: f64,
    /// A second, smoothed F term: the instantaneous F low-passed with this time constant, s
    /// (a long average that sees a weaker but lasting shear)…
    pub f_smoothed_filter_s: f64,
    /// … at or above this (0: the term is off) …
    pub f_smoothed_at_least: f64,
    /// … for this long, s.
    pub f_smoothed_hold_s: f64,
    /// Gust-adaptive level of the instantaneous term (0: off): its level is
    /// `f_instant_at_least + f_noise_gain · σ`, with σ the running RMS of the F fluctuation
    /// about the smoothed F (a constant-false-alarm-rate threshold, as a radar's CFAR
    /// detector scales its threshold by the local noise estimate). σ comes from the
    /// fluctuation's *negative* part only (twice its mean square): turbulence is zero-mean,
    /// but a shear's rise is a positive fluctuation and would otherwise raise the level
    /// against itself.
    pub f_noise_gain: f64,
    /// Time constant of σ's running mean square, s.
    pub f_noise_filter_s: f64,
    /// Armed only below this height, m (1500 ft).
    pub armed_below_m: f64,
    /// Once triggered, clear only after every condition has been false for this long, s.
    pub clear_after_s: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            energy_loss: EnergyLossTerm::default(),
            airspeed_rate_below_mps2: -2.0,
            energy_trigger_height_below_m: 300.0,
            energy_hold_s: 2.0,
            f_mean_at_least: crate::wind::ffactor::F_WARNING_THRESHOLD,
            f_mean_hold_s: 0.0,
            f_mean_noise_gain: 0.0,
            f_mean_noise_deadband: 0.0,
            f_instant_at_least: 0.08,
            f_instant_hold_s: 2.0,
            f_instant_filter_s: 0.0,
            energy_filter_s: 0.0,
            f_smoothed_filter_s: 10.0,
            f_smoothed_at_least: 0.1,
            f_smoothed_hold_s: 1.0,
            f_noise_gain: 0.75,
            f_noise_filter_s: 120.0,
            armed_below_m: crate::units::ft_to_m(1500.0),
            clear_after_s: 5.0,
        }
    }
}

/// A detector threshold that cannot work: the key (as in the `[detector]` table) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`detector.{field}`: {reason}")]
pub struct DetectorConfigError {
    /// The key.
    pub field: &'static str,
    /// Why.
    pub reason: String,
}

impl DetectorConfig {
    /// The fixed levels the daemon used before the search: energy hold 1 s, instantaneous F
    /// ≥ 0.15 unfiltered held 1 s, no gust-adaptive part, no smoothed term, otherwise the
    /// defaults. Earlier in a strong burst in calm air, but it warns in severe turbulence
    /// (docs/algorithms.md#choosing-the-detectors-settings).
    pub fn fixed_levels() -> Self {
        Self {
            energy_hold_s: 1.0,
            f_instant_at_least: 0.15,
            f_instant_filter_s: 0.0,
            f_instant_hold_s: 1.0,
            f_noise_gain: 0.0,
            f_smoothed_at_least: 0.0,
            ..Self::default()
        }
    }

    /// The paper's trigger (the airspeed rate alone, at once) beside the fixed F-factor
    /// levels ([`DetectorConfig::fixed_levels`]: instantaneous F ≥ 0.15 unfiltered for 1 s,
    /// no smoothed term), otherwise the defaults.
    pub fn paper() -> Self {
        Self {
            energy_loss: EnergyLossTerm::AirspeedRate,
            energy_hold_s: 0.0,
            ..Self::fixed_levels()
        }
    }

    /// Refuse thresholds that cannot work for observations `sample_period_s` apart: a
    /// non-finite value, a non-negative energy-loss level, a height or F level not above
    /// zero, a negative hold time, a clear time shorter than the sample period.
    ///
    /// # Errors
    /// [`DetectorConfigError`] naming the first bad key.
    pub fn validate(&self, sample_period_s: f64) -> Result<(), DetectorConfigError> {
        let bad = |field, reason: String| Err(DetectorConfigError { field, reason });
        for (field, v) in [
            ("airspeed_rate_below_mps2", self.airspeed_rate_below_mps2),
            (
                "energy_trigger_height_below_m",
                self.energy_trigger_height_below_m,
            ),
            ("energy_hold_s", self.energy_hold_s),
            ("f_mean_at_least", self.f_mean_at_least),
            ("f_mean_hold_s", self.f_mean_hold_s),
            ("f_mean_noise_gain", self.f_mean_noise_gain),
            ("f_mean_noise_deadband", self.f_mean_noise_deadband),
            ("f_instant_at_least", self.f_instant_at_least),
            ("f_instant_hold_s", self.f_instant_hold_s),
            ("f_instant_filter_s", self.f_instant_filter_s),
            ("energy_filter_s", self.energy_filter_s),
            ("f_smoothed_filter_s", self.f_smoothed_filter_s),
            ("f_smoothed_at_least", self.f_smoothed_at_least),
            ("f_smoothed_hold_s", self.f_smoothed_hold_s),
            ("f_noise_gain", self.f_noise_gain),
            ("f_noise_filter_s", self.f_noise_filter_s),
            ("armed_below_m", self.armed_below_m),
            ("clear_after_s", self.clear_after_s),
        ] {
            if !v.is_finite() {
                return bad(field, format!("{v} is not a finite number"));
            }
        }
        if self.airspeed_rate_below_mps2 >= 0.0 {
            return bad(
                "airspeed_rate_below_mps2",
                format!(
                    "{} m/s² must be negative (a loss)",
                    self.airspeed_rate_below_mps2
                ),
            );
        }
        for (field, v) in [
            (
                "energy_trigger_height_below_m",
                self.energy_trigger_height_below_m,
            ),
            ("f_mean_at_least", self.f_mean_at_least),
            ("f_instant_at_least", self.f_instant_at_least),
            ("armed_below_m", self.armed_below_m),
        ] {
            if v <= 0.0 {
                return bad(field, format!("{v} must be above 0"));
            }
        }
        for (field, v) in [
            ("energy_hold_s", self.energy_hold_s),
            ("f_mean_hold_s", self.f_mean_hold_s),
            ("f_instant_hold_s", self.f_instant_hold_s),
            ("f_smoothed_hold_s", self.f_smoothed_hold_s),
        ] {
            if v < 0.0 {
                return bad(field, format!("{v} s: a hold time cannot be negative"));
            }
        }
        for (field, v) in [
            ("f_instant_filter_s", self.f_instant_filter_s),
            ("energy_filter_s", self.energy_filter_s),
            ("f_smoothed_filter_s", self.f_smoothed_filter_s),
        ] {
            if v < 0.0 {
                return bad(field, format!("{v} s: a time constant cannot be negative"));
            }
        }
        if self.f_smoothed_at_least < 0.0 {
            return bad(
                "f_smoothed_at_least",
                format!(
                    "{} must be above 0 (or 0: the term off)",
                    self.f_smoothed_at_least
                ),
            );
        }
        if self.f_noise_gain < 0.0 {
            return bad(
                "f_noise_gain",
                format!("{} must not be negative (0: off)", self.f_noise_gain),
            );
        }
        if self.f_mean_noise_gain < 0.0 {
            return bad(
                "f_mean_noise_gain",
                format!("{} must not be negative (0: off)", self.f_mean_noise_gain),
            );
        }
        if self.f_mean_noise_deadband < 0.0 {
            return bad(
                "f_mean_noise_deadband",
                format!(
                    "{} must not be negative (0: no dead band)",
                    self.f_mean_noise_deadband
                ),
            );
        }
        if (self.f_noise_gain > 0.0 || self.f_mean_noise_gain > 0.0) && self.f_noise_filter_s <= 0.0
        {
            return bad(
                "f_noise_filter_s",
                format!(
                    "{} s: the gust-adaptive level needs a time constant above 0",
                    self.f_noise_filter_s
                ),
            );
        }
        if !(sample_period_s.is_finite() && sample_period_s > 0.0) {
            return bad(
                "clear_after_s",
                format!("the sample period {sample_period_s} s is not a positive time"),
            );
        }
        if self.clear_after_s + 1e-9 < sample_period_s {
            return bad(
                "clear_after_s",
                format!(
                    "{} s is shorter than the sample period {sample_period_s} s",
                    self.clear_after_s
                ),
            );
        }
        Ok(())
    }
}

/// Why the warning fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Trigger {
    /// The fixed warning time.
    FixedTime,
    /// The paper's trigger: airspeed rate below threshold while low.
    EnergyLoss,
    /// The compensated energy-loss term (airspeed rate less the along-path inertial
    /// acceleration) below threshold while low.
    CompensatedEnergyLoss,
    /// 1-km mean F.
    FFactorMean,
    /// Sustained instantaneous F.
    FFactorInstant,
    /// Sustained smoothed F (the long low-pass).
    FFactorSmoothed,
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
    /// How long the instantaneous-F condition has held (counted time), s.
    instant_for_s: Option<f64>,
    /// How long the smoothed-F condition has held (counted time), s.
    smoothed_for_s: Option<f64>,
    /// How long the 1-km mean condition has held (counted time), s.
    mean_for_s: Option<f64>,
    /// How long the energy-loss condition has held (counted time), s.
    energy_for_s: Option<f64>,
    /// How long every condition has been false during a warning (counted time), s.
    quiet_for_s: Option<f64>,
    last_t_s: Option<f64>,
    /// The filtered instantaneous F and energy-loss term.
    f_filtered: LowPass,
    f_smoothed: LowPass,
    energy_filtered: LowPass,
    /// Twice the running mean square of the negative F fluctuation about `f_smoothed`.
    f_noise_ms: LowPass,
}

/// A first-order low-pass filter fed at irregular times (the exact discretisation of
/// `τ ẏ = x − y` for a held input); `τ = 0` passes the input through. It starts from zero,
/// as the rate estimates do: one sample taken in a gust is not a shear that has lasted.
#[derive(Debug, Clone, Copy, Default)]
struct LowPass {
    y: Option<f64>,
}

impl LowPass {
    /// Feed `x` after `dt_s` of counted time with time constant `tau_s`; the output. A
    /// non-finite `x` is a missing value: the state stays as it was (one bad estimate must not
    /// poison a long filter, and with it a term, for the rest of the flight), and the output is
    /// `x` itself, so that no threshold is met on it.
    fn push(&mut self, x: f64, dt_s: f64, tau_s: f64) -> f64 {
        if !x.is_finite() {
            return x;
        }
        let y = if tau_s > 0.0 {
            let y = self.y.unwrap_or(0.0);
            y + (x - y) * (1.0 - (-dt_s / tau_s).exp())
        } else {
            x
        };
        self.y = Some(y);
        y
    }
}

impl WarningState {
    /// A fresh state for `source`.
    pub fn new(source: Warning) -> Self {
        Self {
            source,
            since_s: None,
            trigger: None,
            instant_for_s: None,
            smoothed_for_s: None,
            mean_for_s: None,
            energy_for_s: None,
            quiet_for_s: None,
            last_t_s: None,
            f_filtered: LowPass::default(),
            f_smoothed: LowPass::default(),
            energy_filtered: LowPass::default(),
            f_noise_ms: LowPass::default(),
        }
    }

    /// Time the current warning started, s.
    pub fn since_s(&self) -> Option<f64> {
        self.since_s
    }

    /// The instantaneous term's current level: `f_instant_at_least`, plus the gust-adaptive
    /// part when `f_noise_gain` is on (the fixed warning: `None`).
    pub fn f_instant_level(&self) -> Option<f64> {
        match self.source {
            Warning::Fixed { .. } => None,
            Warning::Detector(c) => Some(self.level_of(&c)),
        }
    }

    /// The 1-km mean term's current level: `f_mean_at_least`, plus the gust-adaptive part
    /// when `f_mean_noise_gain` is on (the fixed warning: `None`).
    pub fn f_mean_level(&self) -> Option<f64> {
        match self.source {
            Warning::Fixed { .. } => None,
            Warning::Detector(c) => Some(self.mean_level_of(&c)),
        }
    }

    /// σ, the RMS of the negative F fluctuation about the smoothed F (0 before any sample,
    /// and with both gains off).
    fn sigma(&self) -> f64 {
        self.f_noise_ms.y.unwrap_or(0.0).max(0.0).sqrt()
    }

    /// The instantaneous term's level under `c`: `f_instant_at_least + f_noise_gain · σ`.
    fn level_of(&self, c: &DetectorConfig) -> f64 {
        c.f_instant_at_least + c.f_noise_gain * self.sigma()
    }

    /// The 1-km mean term's level under `c`: `f_mean_at_least + f_mean_noise_gain · max(0,
    /// σ − f_mean_noise_deadband)`. With the dead band 0 this is `f_mean_at_least +
    /// f_mean_noise_gain · σ` bit for bit (σ ≥ 0, and `σ − 0.0` is σ).
    fn mean_level_of(&self, c: &DetectorConfig) -> f64 {
        c.f_mean_at_least + c.f_mean_noise_gain * (self.sigma() - c.f_mean_noise_deadband).max(0.0)
    }

    /// σ, the running RMS of the negative F fluctuation about the smoothed F that both
    /// gust-adaptive levels scale with (0 before any sample, and with both gains off; the
    /// fixed warning: `None`). For diagnostics: what the dead band and the gains act on.
    pub fn f_noise_sigma(&self) -> Option<f64> {
        match self.source {
            Warning::Fixed { .. } => None,
            Warning::Detector(_) => Some(self.sigma()),
        }
    }

    /// What fired the current (or last) warning.
    pub fn trigger(&self) -> Option<Trigger> {
        self.trigger
    }

    /// Update with an observation; returns the start time of the active warning, if any. An
    /// observation not newer than the last changes nothing.
    pub fn update(&mut self, obs: &Observation) -> Option<f64> {
        match self.source {
            Warning::Fixed { t_s } => {
                if self.since_s.is_none() && obs.t_s + super::TIME_TOLERANCE_S >= t_s {
                    self.since_s = Some(obs.t_s);
                    self.trigger = Some(Trigger::FixedTime);
                }
            }
            Warning::Detector(c) => {
                if !obs.t_s.is_finite() || self.last_t_s.is_some_and(|t| obs.t_s <= t) {
                    return self.since_s;
                }
                // Time since the last observation that counts (a gap is not evidence).
                let step_s = self
                    .last_t_s
                    .map_or(0.0, |t| (obs.t_s - t).min(MAX_COUNTED_STEP_S));
                self.last_t_s = Some(obs.t_s);
                let armed = obs.height_m < c.armed_below_m;
                let f_instant = self
                    .f_filtered
                    .push(obs.f_factor, step_s, c.f_instant_filter_s);
                let energy_term =
                    self.energy_filtered
                        .push(c.energy_loss.of(obs), step_s, c.energy_filter_s);
                let f_smoothed = self
                    .f_smoothed
                    .push(obs.f_factor, step_s, c.f_smoothed_filter_s);
                if c.f_noise_gain > 0.0 || c.f_mean_noise_gain > 0.0 {
                    let below = (obs.f_factor - f_smoothed).min(0.0);
                    self.f_noise_ms
                        .push(2.0 * below * below, step_s, c.f_noise_filter_s);
                }
                let f_level = self.level_of(&c);
                if armed && obs.f_factor_1km >= self.mean_level_of(&c) {
                    self.mean_for_s = Some(self.mean_for_s.map_or(0.0, |s| s + step_s));
                } else {
                    self.mean_for_s = None;
                }
                if armed && c.f_smoothed_at_least > 0.0 && f_smoothed >= c.f_smoothed_at_least {
                    self.smoothed_for_s = Some(self.smoothed_for_s.map_or(0.0, |s| s + step_s));
                } else {
                    self.smoothed_for_s = None;
                }
                if armed && f_instant >= f_level {
                    self.instant_for_s = Some(self.instant_for_s.map_or(0.0, |s| s + step_s));
                } else {
                    self.instant_for_s = None;
                }
                if armed
                    && energy_term < c.airspeed_rate_below_mps2
                    && obs.height_m < c.energy_trigger_height_below_m
                {
                    self.energy_for_s = Some(self.energy_for_s.map_or(0.0, |s| s + step_s));
                } else {
                    self.energy_for_s = None;
                }
                let energy = self
                    .energy_for_s
                    .is_some_and(|s| s + 1e-9 >= c.energy_hold_s);
                let mean = self.mean_for_s.is_some_and(|s| s + 1e-9 >= c.f_mean_hold_s);
                let instant = self
                    .instant_for_s
                    .is_some_and(|s| s + 1e-9 >= c.f_instant_hold_s);
                let smoothed = self
                    .smoothed_for_s
                    .is_some_and(|s| s + 1e-9 >= c.f_smoothed_hold_s);
                let fired = if !armed {
                    None
                } else if energy {
                    Some(match c.energy_loss {
                        EnergyLossTerm::Compensated => Trigger::CompensatedEnergyLoss,
                        EnergyLossTerm::AirspeedRate => Trigger::EnergyLoss,
                    })
                } else if mean {
                    Some(Trigger::FFactorMean)
                } else if instant {
                    Some(Trigger::FFactorInstant)
                } else if smoothed {
                    Some(Trigger::FFactorSmoothed)
                } else {
                    None
                };
                match (self.since_s, fired) {
                    (None, Some(t)) => {
                        self.since_s = Some(obs.t_s);
                        self.trigger = Some(t);
                        self.quiet_for_s = None;
                    }
                    (Some(_), Some(_)) => self.quiet_for_s = None,
                    (Some(_), None) => {
                        let q = self.quiet_for_s.map_or(0.0, |s| s + step_s);
                        self.quiet_for_s = Some(q);
                        if q + 1e-9 >= c.clear_after_s {
                            self.since_s = None;
                            self.quiet_for_s = None;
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

    /// An observation: `vdot` the airspeed rate, `shear` the compensated term.
    fn obs_c(t: f64, h: f64, vdot: f64, shear: f64, f: f64, f1: f64) -> Observation {
        Observation {
            t_s: t,
            airspeed_mps: 70.0,
            airspeed_rate_mps2: vdot,
            compensated_airspeed_rate_mps2: shear,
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

    /// The fixed levels: 1-s holds and the instantaneous F at 0.15, no smoothed term (the
    /// mechanism tests: holds, gaps, the height gate).
    fn held_1s() -> DetectorConfig {
        DetectorConfig::fixed_levels()
    }

    /// An observation whose airspeed rate is all shear (the two terms equal).
    fn obs(t: f64, h: f64, vdot: f64, f: f64, f1: f64) -> Observation {
        obs_c(t, h, vdot, vdot, f, f1)
    }

    /// Feed `w` 10 Hz observations from `t0` (exclusive) to `t1` (inclusive) made by `o`;
    /// the warning after the last.
    fn feed(w: &mut WarningState, t0: f64, t1: f64, o: impl Fn(f64) -> Observation) -> Option<f64> {
        let n = ((t1 - t0) / 0.1).round() as usize;
        let mut out = w.since_s();
        for k in 1..=n {
            out = w.update(&o(t0 + 0.1 * k as f64));
        }
        out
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
    fn paper_trigger_holds_and_clears_with_hysteresis() {
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::paper()));
        // Energy loss high up: the paper's trigger needs h < 300 m.
        assert_eq!(w.update(&obs(1.0, 400.0, -3.0, 0.0, 0.0)), None);
        assert_eq!(w.update(&obs(1.1, 250.0, -3.0, 0.0, 0.0)), Some(1.1));
        assert_eq!(w.trigger(), Some(Trigger::EnergyLoss));
        // Conditions gone from 1.2 s: stays on for clear_after_s of samples, then clears.
        let quiet = |t| obs(t, 250.0, 0.0, 0.0, 0.0);
        assert_eq!(feed(&mut w, 1.1, 6.1, quiet), Some(1.1));
        assert_eq!(feed(&mut w, 6.1, 6.2, quiet), None);
        // The 1-km mean F fires at 0.105, not below.
        assert_eq!(w.update(&obs(8.0, 400.0, 0.0, 0.0, 0.104)), None);
        assert_eq!(w.update(&obs(8.1, 400.0, 0.0, 0.0, 0.105)), Some(8.1));
        assert_eq!(w.trigger(), Some(Trigger::FFactorMean));
        // Not armed above 1500 ft.
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::paper()));
        assert_eq!(w.update(&obs(1.0, 600.0, -5.0, 0.5, 0.5)), None);
        // Instantaneous F must be sustained.
        assert_eq!(w.update(&obs(2.0, 400.0, 0.0, 0.2, 0.0)), None);
        assert_eq!(
            feed(&mut w, 2.0, 2.9, |t| obs(t, 400.0, 0.0, 0.2, 0.0)),
            None
        );
        assert_eq!(w.update(&obs(3.0, 400.0, 0.0, 0.2, 0.0)), Some(3.0));
        assert_eq!(w.trigger(), Some(Trigger::FFactorInstant));
    }

    /// The crew's pull-up: the airspeed falls at 4 m/s² but the along-path inertial
    /// acceleration is the same, so the compensated term is zero. The paper's trigger fires on
    /// it, the compensated one does not; a real shear (the term at −3 m/s²) fires both.
    #[test]
    fn compensated_term_ignores_a_pull_up_and_fires_on_a_shear() {
        let pull_up = |t| obs_c(t, 200.0, -4.0, 0.0, 0.0, 0.0);
        let mut new = WarningState::new(Warning::Detector(held_1s()));
        let mut seed = WarningState::new(Warning::Detector(DetectorConfig::paper()));
        assert_eq!(feed(&mut new, 0.0, 5.0, pull_up), None);
        assert_eq!(feed(&mut seed, 0.0, 5.0, pull_up), Some(0.1));
        // A shear held for energy_hold_s (1 s) fires; held for less it does not (a noise
        // spike in a difference of two rates).
        let shear = |t| obs_c(t, 200.0, -1.0, -3.0, 0.0, 0.0);
        let mut new = WarningState::new(Warning::Detector(held_1s()));
        assert_eq!(feed(&mut new, 0.0, 1.0, shear), None);
        assert_eq!(feed(&mut new, 1.0, 1.1, shear), Some(1.1));
        assert_eq!(new.trigger(), Some(Trigger::CompensatedEnergyLoss));
        let mut new = WarningState::new(Warning::Detector(held_1s()));
        assert_eq!(feed(&mut new, 0.0, 0.9, shear), None);
        let calm = |t| obs_c(t, 200.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(feed(&mut new, 0.9, 1.0, calm), None);
        assert_eq!(feed(&mut new, 1.0, 1.9, shear), None);
        // The threshold is strict, and the height gate applies as to the paper's.
        let mut new = WarningState::new(Warning::Detector(held_1s()));
        assert_eq!(
            feed(&mut new, 0.0, 1.0, |t| obs_c(
                t, 200.0, -5.0, -2.0, 0.0, 0.0
            )),
            None
        );
        assert_eq!(
            feed(&mut new, 1.0, 2.0, |t| obs_c(
                t, 310.0, -5.0, -3.0, 0.0, 0.0
            )),
            None
        );
    }

    /// The demo's defect: after the clear, the go-around's pitch-up (airspeed rate −2.5 m/s²,
    /// no shear) raises no second warning with the compensated term; only a hazard does.
    #[test]
    fn after_the_clear_only_the_hazard_warns_again() {
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::default()));
        assert_eq!(
            feed(&mut w, 0.0, 1.0, |t| obs_c(t, 250.0, -3.0, -3.0, 0.2, 0.12)),
            Some(0.1)
        );
        // Quiet from 1.1 s: clear 5 s later.
        let t_clear = 6.1;
        let quiet = |t| obs_c(t, 250.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(feed(&mut w, 1.0, t_clear - 0.1, quiet), Some(0.1));
        assert_eq!(feed(&mut w, t_clear - 0.1, t_clear, quiet), None);
        let go_around = |t| obs_c(t, 200.0, -2.5, 0.1, -0.02, 0.01);
        assert_eq!(feed(&mut w, t_clear, t_clear + 10.0, go_around), None);
        let mut seed = WarningState::new(Warning::Detector(DetectorConfig::paper()));
        assert!(feed(&mut seed, t_clear, t_clear + 10.0, go_around).is_some());
        // The hazard again: the 1-km mean F.
        assert_eq!(
            w.update(&obs_c(t_clear + 10.1, 200.0, 0.0, 0.0, 0.0, 0.11)),
            Some(t_clear + 10.1)
        );
    }

    /// A burst of missing telemetry does not count as quiet time, nor as hold time; an
    /// observation older than the last changes nothing.
    #[test]
    fn missing_or_out_of_order_samples_neither_create_nor_clear() {
        let c = held_1s();
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::paper()));
        assert_eq!(w.update(&obs(1.0, 250.0, -3.0, 0.0, 0.0)), Some(1.0));
        // One quiet sample, then nothing for 10 s, then one quiet sample: still on.
        assert_eq!(w.update(&obs(1.1, 250.0, 0.0, 0.0, 0.0)), Some(1.0));
        assert_eq!(w.update(&obs(11.1, 250.0, 0.0, 0.0, 0.0)), Some(1.0));
        // A late sample from before the gap with the shear in it is ignored …
        assert_eq!(w.update(&obs(5.0, 250.0, -3.0, 0.0, 0.0)), Some(1.0));
        // … and the clear needs clear_after_s of samples (the gap counted as 0.25 s only).
        let quiet = |t| obs(t, 250.0, 0.0, 0.0, 0.0);
        assert_eq!(feed(&mut w, 11.1, 15.8, quiet), Some(1.0));
        assert_eq!(feed(&mut w, 15.8, 15.9, quiet), None);
        // The instantaneous-F hold: two samples 3 s apart are not 1 s of evidence.
        let mut w = WarningState::new(Warning::Detector(c));
        assert_eq!(w.update(&obs(1.0, 400.0, 0.0, 0.3, 0.0)), None);
        assert_eq!(w.update(&obs(4.0, 400.0, 0.0, 0.3, 0.0)), None);
        assert_eq!(
            feed(&mut w, 4.0, 4.7, |t| obs(t, 400.0, 0.0, 0.3, 0.0)),
            None
        );
        assert_eq!(w.update(&obs(4.8, 400.0, 0.0, 0.3, 0.0)), Some(4.8));
        // Nor of the energy-loss hold.
        let mut w = WarningState::new(Warning::Detector(c));
        assert_eq!(w.update(&obs(1.0, 250.0, -3.0, 0.0, 0.0)), None);
        assert_eq!(w.update(&obs(9.0, 250.0, -3.0, 0.0, 0.0)), None);
        assert_eq!(
            feed(&mut w, 9.0, 9.7, |t| obs(t, 250.0, -3.0, 0.0, 0.0)),
            None
        );
        assert_eq!(w.update(&obs(9.8, 250.0, -3.0, 0.0, 0.0)), Some(9.8));
        // An out-of-order sample never creates one.
        let mut w = WarningState::new(Warning::Detector(c));
        assert_eq!(w.update(&obs(2.0, 250.0, 0.0, 0.0, 0.0)), None);
        assert_eq!(w.update(&obs(1.9, 250.0, -5.0, 0.0, 0.5)), None);
        assert_eq!(w.update(&obs(f64::NAN, 250.0, -5.0, 0.0, 0.5)), None);
    }

    #[test]
    fn thresholds_that_cannot_work_are_refused_naming_the_field() {
        let d = DetectorConfig::default();
        assert_eq!(d.validate(0.1), Ok(()));
        assert_eq!(DetectorConfig::paper().validate(0.1), Ok(()));
        let cases: [(DetectorConfig, &str); 9] = [
            (
                DetectorConfig {
                    energy_hold_s: -0.5,
                    ..d
                },
                "energy_hold_s",
            ),
            (
                DetectorConfig {
                    f_instant_hold_s: -1.0,
                    ..d
                },
                "f_instant_hold_s",
            ),
            (
                DetectorConfig {
                    clear_after_s: 0.05,
                    ..d
                },
                "clear_after_s",
            ),
            (
                DetectorConfig {
                    clear_after_s: -2.0,
                    ..d
                },
                "clear_after_s",
            ),
            (
                DetectorConfig {
                    f_mean_at_least: f64::NAN,
                    ..d
                },
                "f_mean_at_least",
            ),
            (
                DetectorConfig {
                    airspeed_rate_below_mps2: 0.5,
                    ..d
                },
                "airspeed_rate_below_mps2",
            ),
            (
                DetectorConfig {
                    armed_below_m: f64::INFINITY,
                    ..d
                },
                "armed_below_m",
            ),
            (
                DetectorConfig {
                    energy_trigger_height_below_m: 0.0,
                    ..d
                },
                "energy_trigger_height_below_m",
            ),
            (
                DetectorConfig {
                    f_instant_at_least: -0.1,
                    ..d
                },
                "f_instant_at_least",
            ),
        ];
        for (c, field) in cases {
            let e = c.validate(0.1).expect_err(field);
            assert_eq!(e.field, field, "{c:?}");
            assert!(
                e.to_string().starts_with(&format!("`detector.{field}`")),
                "{e}"
            );
        }
        // The clear time at the sample period is enough; a bad period is refused.
        assert_eq!(
            DetectorConfig {
                clear_after_s: 0.1,
                ..d
            }
            .validate(0.1),
            Ok(())
        );
        assert_eq!(d.validate(f64::NAN).unwrap_err().field, "clear_after_s");
    }

    #[test]
    fn energy_loss_term_reads_from_toml_by_name() {
        let c: DetectorConfig =
            toml::from_str("energy_loss = \"airspeed-rate\"\nenergy_hold_s = 0.0\nf_instant_at_least = 0.15\nf_instant_hold_s = 1.0\nf_smoothed_at_least = 0.0\nf_noise_gain = 0.0").unwrap();
        assert_eq!(c, DetectorConfig::paper());
        assert_eq!(c.energy_loss.name(), "airspeed-rate");
        let c: DetectorConfig = toml::from_str("").unwrap();
        assert_eq!(c.energy_loss, EnergyLossTerm::Compensated);
        assert!(toml::from_str::<DetectorConfig>("energy_loss = \"guess\"").is_err());
    }

    /// The filtered instantaneous F against the closed form of a first-order lag: a step to
    /// F = 0.2 with τ = 10 s crosses 0.09 at τ·ln(0.2/0.11) = 5.98 s, then holds 1 s.
    #[test]
    fn the_instantaneous_f_filter_is_a_first_order_lag() {
        let c = DetectorConfig {
            f_instant_at_least: 0.09,
            f_instant_filter_s: 10.0,
            f_instant_hold_s: 1.0,
            ..DetectorConfig::default()
        };
        let mut w = WarningState::new(Warning::Detector(c));
        assert_eq!(w.update(&obs(0.0, 200.0, 0.0, 0.0, 0.0)), None);
        let cross = 10.0 * (0.2f64 / 0.11).ln();
        let fired = (1..=200)
            .map(|k| 0.1 * f64::from(k))
            .find(|&t| w.update(&obs(t, 200.0, 0.0, 0.2, 0.0)).is_some())
            .unwrap();
        assert!(
            (fired - (cross + 1.0)).abs() <= 0.1 + 1e-9,
            "fired at {fired} s, closed form {} s",
            cross + 1.0
        );
        assert_eq!(w.trigger(), Some(Trigger::FFactorInstant));
        // Unfiltered (τ = 0) the same step fires after the hold alone.
        let mut raw = WarningState::new(Warning::Detector(DetectorConfig {
            f_instant_filter_s: 0.0,
            ..c
        }));
        raw.update(&obs(0.0, 200.0, 0.0, 0.0, 0.0));
        let fired_raw = (1..=200)
            .map(|k| 0.1 * f64::from(k))
            .find(|&t| raw.update(&obs(t, 200.0, 0.0, 0.2, 0.0)).is_some())
            .unwrap();
        assert!((fired_raw - 1.1).abs() < 1e-9, "{fired_raw}");
    }

    /// Gusts: F alternating ±0.3 every 0.5 s (mean 0) trips the unfiltered level with a short
    /// hold, never the filtered one.
    #[test]
    fn the_filter_ignores_a_zero_mean_gust_train() {
        let gust = |t: f64| {
            if (t / 0.5).floor() as i64 % 2 == 0 {
                0.3
            } else {
                -0.3
            }
        };
        let base = DetectorConfig {
            f_instant_at_least: 0.09,
            f_instant_hold_s: 0.3,
            ..DetectorConfig::default()
        };
        for (tau, fires) in [(0.0, true), (10.0, false)] {
            let mut w = WarningState::new(Warning::Detector(DetectorConfig {
                f_instant_filter_s: tau,
                ..base
            }));
            let got = feed(&mut w, 0.0, 60.0, |t| obs(t, 200.0, 0.0, gust(t), 0.0)).is_some()
                || w.trigger().is_some();
            assert_eq!(got, fires, "tau {tau}");
        }
    }

    /// The smoothed term (the defaults' τ and level): a step to F = 0.15 (below an
    /// instantaneous level of 0.2) crosses 0.1
    /// through the τ = 10 s lag at τ·ln(0.15/0.05) = 10.99 s, then holds 1 s; off at 0.
    #[test]
    fn the_smoothed_term_sees_a_weaker_lasting_shear() {
        let c = DetectorConfig {
            f_instant_at_least: 0.2,
            f_noise_gain: 0.0,
            ..DetectorConfig::default()
        };
        assert_eq!((c.f_smoothed_filter_s, c.f_smoothed_at_least), (10.0, 0.1));
        assert_eq!(DetectorConfig::fixed_levels().f_smoothed_at_least, 0.0);
        let first = |c: DetectorConfig| {
            let mut w = WarningState::new(Warning::Detector(c));
            w.update(&obs(0.0, 200.0, 0.0, 0.0, 0.0));
            let t = (1..=300)
                .map(|k| 0.1 * f64::from(k))
                .find(|&t| w.update(&obs(t, 200.0, 0.0, 0.15, 0.0)).is_some());
            (t, w.trigger())
        };
        let (t, trigger) = first(c);
        let closed = 10.0 * 3f64.ln() + 1.0;
        assert!(
            (t.unwrap() - closed).abs() <= 0.1 + 1e-9,
            "{t:?} vs {closed}"
        );
        assert_eq!(trigger, Some(Trigger::FFactorSmoothed));
        let off = DetectorConfig {
            f_smoothed_at_least: 0.0,
            ..c
        };
        assert_eq!(first(off), (None, None));
        assert_eq!(DetectorConfig::paper().f_smoothed_at_least, 0.0);
    }

    /// A zero-mean gust train of the instantaneous F (±0.25, 0.5 s each way) with the 1-km F at
    /// `f_1km`: 60 s above the armed height, then 60 s armed; the first warning, if any.
    fn gust_train(w: &mut WarningState, f_1km: f64) -> Option<f64> {
        let gust = |t: f64| {
            if (t / 0.5).floor() as i64 % 2 == 0 {
                0.25
            } else {
                -0.25
            }
        };
        feed(w, 0.0, 60.0, |t| obs(t, 600.0, 0.0, gust(t), f_1km));
        feed(w, 60.0, 120.0, |t| obs(t, 200.0, 0.0, gust(t), f_1km))
    }

    /// The gust-adaptive level: in a zero-mean gust train (F ±0.25, 0.5 s each way) σ of the
    /// negative fluctuation converges to about 0.25 (the smoothed F ~ 0, twice the mean square of
    /// the negative half), so the level 0.15 + 2σ = 0.65 is never reached, while the fixed
    /// level 0.15 held 0.3 s is. A shear's rise (F ramping to 0.25 in 5 s in calm air) is a
    /// positive fluctuation: it leaves σ at 0 and fires exactly when the fixed level does.
    #[test]
    fn the_gust_adaptive_level_rises_in_gusts_and_not_in_a_rising_shear() {
        let fixed = DetectorConfig {
            f_instant_hold_s: 0.3,
            ..DetectorConfig::fixed_levels()
        };
        let adaptive = DetectorConfig {
            f_noise_gain: 2.0,
            f_noise_filter_s: 10.0,
            ..fixed
        };
        // σ starts at 0 (the level at its most sensitive).
        let gusty = |w: &mut WarningState| gust_train(w, 0.0);
        let mut w = WarningState::new(Warning::Detector(fixed));
        assert!(gusty(&mut w).is_some() || w.trigger().is_some());
        let mut w = WarningState::new(Warning::Detector(adaptive));
        assert_eq!(gusty(&mut w), None);
        assert_eq!(w.trigger(), None);
        let level = w.f_instant_level().unwrap();
        assert!((level - (0.15 + 2.0 * 0.25)).abs() < 0.05, "level {level}");
        // The rising shear: the same first warning time with and without the adaptive level.
        let ramp = |t: f64| (0.05 * t).min(0.25);
        let first = |c: DetectorConfig| {
            let mut w = WarningState::new(Warning::Detector(c));
            w.update(&obs(0.0, 200.0, 0.0, 0.0, 0.0));
            (1..=200)
                .map(|k| 0.1 * f64::from(k))
                .find(|&t| w.update(&obs(t, 200.0, 0.0, ramp(t), 0.0)).is_some())
        };
        assert_eq!(first(adaptive), first(fixed));
        assert!(
            (first(fixed).unwrap() - 3.3).abs() < 1e-9,
            "{:?}",
            first(fixed)
        );
        assert_eq!(
            WarningState::new(Warning::Fixed { t_s: 1.0 }).f_instant_level(),
            None
        );
    }

    #[test]
    fn a_bad_gust_adaptive_level_is_refused_naming_its_key() {
        let d = DetectorConfig::fixed_levels();
        let e = DetectorConfig {
            f_noise_gain: -1.0,
            ..d
        }
        .validate(0.1)
        .unwrap_err();
        assert_eq!(e.field, "f_noise_gain");
        let e = DetectorConfig {
            f_noise_gain: 1.0,
            f_noise_filter_s: 0.0,
            ..d
        }
        .validate(0.1)
        .unwrap_err();
        assert_eq!(e.field, "f_noise_filter_s");
        assert!(
            DetectorConfig {
                f_noise_gain: f64::NAN,
                ..d
            }
            .validate(0.1)
            .is_err()
        );
        // Off (gain 0), the time constant is not used and may be 0.
        assert_eq!(
            DetectorConfig {
                f_noise_filter_s: 0.0,
                ..d
            }
            .validate(0.1),
            Ok(())
        );
    }

    /// The 1-km mean term's hold: a 1-km F above the level for 1.5 s does not warn with a 2-s
    /// hold, one that stays warns 2.0 s after its first sample above (the hold counted as the
    /// other terms' are); with no hold (the published alert) it warns at that first sample.
    #[test]
    fn the_1km_mean_term_waits_for_its_hold() {
        let at_once = DetectorConfig {
            f_instant_at_least: 0.9,
            ..DetectorConfig::fixed_levels()
        };
        let held = DetectorConfig {
            f_mean_hold_s: 2.0,
            ..at_once
        };
        let first = |c: DetectorConfig, f1: &dyn Fn(f64) -> f64| {
            let mut w = WarningState::new(Warning::Detector(c));
            (0..=200)
                .map(|k| 0.1 * f64::from(k))
                .find(|&t| w.update(&obs(t, 200.0, 0.0, 0.0, f1(t))).is_some())
        };
        let step = |t: f64| if t >= 5.0 - 1e-9 { 0.12 } else { 0.0 };
        let blip = |t: f64| {
            if (5.0 - 1e-9..6.5).contains(&t) {
                0.12
            } else {
                0.0
            }
        };
        let t = first(at_once, &step).expect("warns at once");
        assert!((t - 5.0).abs() < 1e-9, "{t}");
        let t = first(held, &step).expect("warns after the hold");
        assert!((t - 7.0).abs() < 1e-9, "{t}");
        assert_eq!(
            first(at_once, &blip).map(|t| (t * 10.0).round()),
            Some(50.0)
        );
        assert_eq!(first(held, &blip), None);
        // Above the arming height nothing is counted: armed at 7 s, the hold runs from there.
        let mut w = WarningState::new(Warning::Detector(held));
        let h = |t: f64| if t < 7.0 - 1e-9 { 600.0 } else { 200.0 };
        let t = (0..=200)
            .map(|k| 0.1 * f64::from(k))
            .find(|&t| w.update(&obs(t, h(t), 0.0, 0.0, step(t))).is_some());
        assert!(t.is_some_and(|t| (t - 9.0).abs() < 1e-9), "{t:?}");
        assert_eq!(w.trigger(), Some(Trigger::FFactorMean));
    }

    /// The 1-km mean term's gust-adaptive level: in a ±0.25 gust train of the instantaneous F
    /// σ ≈ 0.25, so a 1-km F of 0.15 stays below 0.105 + 0.5 σ ≈ 0.23 where the fixed 0.105
    /// warns at the first armed sample; in calm air (σ = 0) a rising 1-km F warns at the same
    /// sample with and without the gain.
    #[test]
    fn the_1km_mean_level_rises_in_gusts_and_not_in_calm_air() {
        let fixed = DetectorConfig {
            f_instant_at_least: 0.9,
            ..DetectorConfig::fixed_levels()
        };
        let adaptive = DetectorConfig {
            f_mean_noise_gain: 0.5,
            f_noise_filter_s: 10.0,
            ..fixed
        };
        let gusty = |w: &mut WarningState| gust_train(w, 0.15);
        let mut w = WarningState::new(Warning::Detector(fixed));
        assert_eq!(gusty(&mut w).map(|t| (t * 10.0).round()), Some(601.0));
        assert_eq!(w.trigger(), Some(Trigger::FFactorMean));
        assert_eq!(w.f_mean_level(), Some(0.105));
        let mut w = WarningState::new(Warning::Detector(adaptive));
        assert_eq!(gusty(&mut w), None);
        let level = w.f_mean_level().unwrap();
        assert!((level - (0.105 + 0.5 * 0.25)).abs() < 0.03, "level {level}");
        // The instantaneous term's level is not moved by the mean term's gain.
        assert_eq!(w.f_instant_level(), Some(0.9));
        // 0.105 at t = 10.47 s: the first sample above is 10.5 s.
        let ramp = |t: f64| 0.01 * t + 0.0003;
        let first = |c: DetectorConfig| {
            let mut w = WarningState::new(Warning::Detector(c));
            (0..=300)
                .map(|k| 0.1 * f64::from(k))
                .find(|&t| w.update(&obs(t, 200.0, 0.0, 0.0, ramp(t))).is_some())
        };
        assert_eq!(first(adaptive), first(fixed));
        assert!(
            (first(fixed).unwrap() - 10.5).abs() < 1e-9,
            "{:?}",
            first(fixed)
        );
        assert_eq!(
            WarningState::new(Warning::Fixed { t_s: 1.0 }).f_mean_level(),
            None
        );
    }

    /// The dead band against a hand computation. A gust train of ±a (0.5 s each way) with the
    /// smoothed F's τ = 10 s and σ's τ = 10 s brings σ near a; with the 1-km mean's gain 0.5:
    /// a dead band above σ leaves the level at the floor 0.105 exactly, one below it raises
    /// the level by 0.5 · (σ − dead band), and dead band 0 is the level without the key, bit
    /// for bit (`f_mean_at_least + f_mean_noise_gain · σ` from the same σ), with the same
    /// warnings on the same stream.
    #[test]
    fn the_1km_mean_dead_band_holds_the_floor_below_it_and_adds_the_excess_above() {
        let base = DetectorConfig {
            f_instant_at_least: 0.9,
            f_mean_noise_gain: 0.5,
            f_noise_filter_s: 10.0,
            ..DetectorConfig::fixed_levels()
        };
        let with_band = |db: f64| DetectorConfig {
            f_mean_noise_deadband: db,
            ..base
        };
        // σ after the train (band 0).
        let mut w = WarningState::new(Warning::Detector(base));
        assert_eq!(gust_train(&mut w, 0.0), None);
        let sigma = w.f_noise_sigma().unwrap();
        assert!((sigma - 0.25).abs() < 0.03, "σ {sigma}");
        assert_eq!(w.f_mean_level(), Some(0.105 + 0.5 * sigma));
        for (db, level) in [
            // Below the band: the floor, exactly.
            (sigma + 0.01, 0.105),
            (1.0, 0.105),
            // Above it: the floor plus the gain times the excess.
            (0.1, 0.105 + 0.5 * (sigma - 0.1)),
            (0.2, 0.105 + 0.5 * (sigma - 0.2)),
        ] {
            let mut w = WarningState::new(Warning::Detector(with_band(db)));
            assert_eq!(gust_train(&mut w, 0.0), None);
            // The band does not move σ itself.
            assert_eq!(w.f_noise_sigma(), Some(sigma), "band {db}");
            let got = w.f_mean_level().unwrap();
            assert!((got - level).abs() < 1e-12, "band {db}: {got} vs {level}");
        }
        // A 1-km F of 0.15 in the same gusts: over a band above σ the floor warns at the first
        // armed sample (60.1 s), as the fixed level does; over a band of 0.1 the level
        // 0.105 + 0.5 · (σ − 0.1) ≈ 0.18 is not reached.
        let mut w = WarningState::new(Warning::Detector(with_band(0.3)));
        assert_eq!(
            gust_train(&mut w, 0.15).map(|t| (t * 10.0).round()),
            Some(601.0)
        );
        assert_eq!(w.trigger(), Some(Trigger::FFactorMean));
        let mut w = WarningState::new(Warning::Detector(with_band(0.1)));
        assert_eq!(gust_train(&mut w, 0.15), None);
        // Band 0 is the level without the key: every sample of a stream that crosses it.
        let f1 = |t: f64| 0.1 + 0.15 * (0.05 * t).sin();
        let gust = |t: f64| 0.2 * (2.7 * t).sin() + 0.1 * (7.3 * t).cos();
        let mut a = WarningState::new(Warning::Detector(base));
        let mut b = WarningState::new(Warning::Detector(with_band(0.0)));
        let mut warned = 0;
        for k in 1..=3000 {
            let t = 0.1 * f64::from(k);
            let o = obs(t, 200.0, 0.0, gust(t), f1(t));
            let (wa, wb) = (a.update(&o), b.update(&o));
            assert_eq!(wa, wb, "t {t}");
            warned += usize::from(wa.is_some());
            let s = a.f_noise_sigma().unwrap();
            assert_eq!(a.f_mean_level(), Some(0.105 + 0.5 * s), "t {t}");
            assert_eq!(b.f_mean_level(), a.f_mean_level(), "t {t}");
        }
        assert!(
            warned > 0,
            "the stream must warn for the comparison to mean anything"
        );
        assert_eq!(
            WarningState::new(Warning::Fixed { t_s: 1.0 }).f_noise_sigma(),
            None
        );
    }

    #[test]
    fn a_bad_1km_mean_hold_or_gain_is_refused_naming_its_key() {
        let d = DetectorConfig::default();
        for (c, field) in [
            (
                DetectorConfig {
                    f_mean_hold_s: -1.0,
                    ..d
                },
                "f_mean_hold_s",
            ),
            (
                DetectorConfig {
                    f_mean_hold_s: f64::NAN,
                    ..d
                },
                "f_mean_hold_s",
            ),
            (
                DetectorConfig {
                    f_mean_noise_gain: -0.1,
                    ..d
                },
                "f_mean_noise_gain",
            ),
            (
                DetectorConfig {
                    f_mean_noise_gain: f64::INFINITY,
                    ..d
                },
                "f_mean_noise_gain",
            ),
            (
                DetectorConfig {
                    f_mean_noise_deadband: -0.01,
                    ..d
                },
                "f_mean_noise_deadband",
            ),
            (
                DetectorConfig {
                    f_mean_noise_deadband: f64::NAN,
                    ..d
                },
                "f_mean_noise_deadband",
            ),
            // The mean term's gain alone needs σ's time constant too.
            (
                DetectorConfig {
                    f_mean_noise_gain: 0.5,
                    f_noise_gain: 0.0,
                    f_noise_filter_s: 0.0,
                    ..d
                },
                "f_noise_filter_s",
            ),
        ] {
            let e = c.validate(0.1).expect_err(field);
            assert_eq!(e.field, field, "{c:?}");
        }
        // Read from a [detector] table by name; the defaults are the published alert.
        let c: DetectorConfig = toml::from_str(
            "f_mean_at_least = 0.12\nf_mean_hold_s = 1.5\nf_mean_noise_gain = 0.3\nf_mean_noise_deadband = 0.04",
        )
        .unwrap();
        assert_eq!(
            (
                c.f_mean_at_least,
                c.f_mean_hold_s,
                c.f_mean_noise_gain,
                c.f_mean_noise_deadband
            ),
            (0.12, 1.5, 0.3, 0.04)
        );
        assert_eq!(
            (
                d.f_mean_hold_s,
                d.f_mean_noise_gain,
                d.f_mean_noise_deadband
            ),
            (0.0, 0.0, 0.0)
        );
        // A dead band of 0 stated is the table without the key.
        let zero: DetectorConfig = toml::from_str("f_mean_noise_deadband = 0.0").unwrap();
        assert_eq!(zero, d);
        assert_eq!(d.f_mean_at_least, 0.105);
    }

    /// A non-finite F or energy-loss estimate meets no threshold and leaves the filters (the
    /// smoothed F, the gust-adaptive σ) as they were: the defaults still warn on the ramp after
    /// it, at the same sample as without it.
    #[test]
    fn a_non_finite_estimate_neither_warns_nor_disables_a_term() {
        let ramp = |t: f64| (0.02 * t).min(0.2);
        let first = |bad_at: Option<f64>| {
            let mut w = WarningState::new(Warning::Detector(DetectorConfig::default()));
            (0..=400).map(|k| 0.1 * f64::from(k)).find_map(|t| {
                let f = if bad_at.is_some_and(|b| (t - b).abs() < 1e-9) {
                    f64::NAN
                } else {
                    ramp(t)
                };
                let vdot = if f.is_nan() { f64::NAN } else { 0.0 };
                w.update(&obs(t, 200.0, vdot, f, 0.0)).map(|_| t)
            })
        };
        let clean = first(None).expect("the ramp warns");
        // A NaN at 1 s (inside the smoothed F's and σ's memory) changes nothing.
        assert_eq!(first(Some(1.0)), Some(clean));
        let mut w = WarningState::new(Warning::Detector(DetectorConfig::default()));
        for k in 0..100 {
            assert_eq!(
                w.update(&obs(0.1 * f64::from(k), 200.0, f64::NAN, f64::NAN, 0.0)),
                None
            );
        }
        assert_eq!(w.f_instant_level(), Some(0.08));
    }
}
