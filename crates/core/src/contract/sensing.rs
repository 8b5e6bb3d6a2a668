//! What the controllers see, as a scenario states it (`[sensors]`): the true state (the paper's
//! idealisation, the default) or the sensor model of `shearguard_guidance::sensor` (what the daemon sees over
//! MAVLink), with its latency, noise scale and seed.

use serde::{Deserialize, Serialize};

/// What the controllers see.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorMode {
    /// The simulator's true state and the true-wind F-factor (the paper's idealisation).
    #[default]
    TrueState,
    /// The sensor model of this module.
    Mavlink,
}

impl SensorMode {
    /// Its name in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::TrueState => "true-state",
            Self::Mavlink => "mavlink",
        }
    }
}

/// `[sensors]` of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// `true-state` or `mavlink`.
    pub model: SensorMode,
    /// Latency from the state to the observation, s (rounded to the physics step).
    pub latency_s: f64,
    /// Noise: multiples of the σ of [`NOISE`] (0 = quantisation only).
    pub noise_scale: f64,
    /// Mixed with the episode's seed for the noise.
    pub seed: u64,
    /// Time constant of the EKF-like WIND estimate, s.
    pub wind_lag_s: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            model: SensorMode::TrueState,
            latency_s: 0.0,
            noise_scale: 1.0,
            seed: 0,
            wind_lag_s: DEFAULT_WIND_LAG_S,
        }
    }
}

/// Default time constant of the EKF-like WIND estimate, s ("lagged by seconds").
pub const DEFAULT_WIND_LAG_S: f64 = 3.0;
/// The largest latency accepted, s.
pub const MAX_LATENCY_S: f64 = 1.0;

/// A bad `[sensors]` value: the key and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}`: {reason}")]
pub struct SensorConfigError {
    /// The key.
    pub field: &'static str,
    /// Why.
    pub reason: String,
}

impl SensorConfig {
    /// The default: true state.
    pub fn is_true_state(&self) -> bool {
        *self == Self::default()
    }

    /// A MAVLink sensor model with this latency and noise scale.
    pub fn mavlink(latency_s: f64, noise_scale: f64) -> Self {
        Self {
            model: SensorMode::Mavlink,
            latency_s,
            noise_scale,
            ..Self::default()
        }
    }

    /// Check the ranges.
    ///
    /// # Errors
    /// [`SensorConfigError`] naming the key.
    pub fn validate(&self) -> Result<(), SensorConfigError> {
        let bad = |field, reason: &str| {
            Err(SensorConfigError {
                field,
                reason: reason.to_string(),
            })
        };
        if !(self.latency_s.is_finite() && (0.0..=MAX_LATENCY_S).contains(&self.latency_s)) {
            return bad("latency_s", "must be in [0, 1] s");
        }
        if !(self.noise_scale.is_finite() && (0.0..=10.0).contains(&self.noise_scale)) {
            return bad("noise_scale", "must be in [0, 10]");
        }
        if !(self.wind_lag_s.is_finite() && self.wind_lag_s > 0.0 && self.wind_lag_s <= 60.0) {
            return bad("wind_lag_s", "must be in (0, 60] s");
        }
        Ok(())
    }
}
