//! Miele's gamma guidance and simplified gamma guidance (Miele, Wang, Melvin & Bowles, "Gamma
//! guidance schemes for flight in a windshear", *J. Guidance, Control, and Dynamics* 11(4),
//! 1988; the take-off study that motivates them: Miele, Wang & Melvin, "Maximum survival
//! capability of an aircraft in a severe windshear", *J. Optimization Theory and Applications*
//! 53(2), 1987). Both guide the absolute (inertial) path inclination γ with local information
//! only, within the α limit of [`super`]:
//!
//! - **gamma guidance** `gamma:GAMMA_REF_DEG:C` aims at the reference inclination `γ_ref` less
//!   `C` times the F-factor, `γ* = clamp(γ_ref − C·F, 0, γ_ref)`: `F = Ẇx/g − w_h/V` is the loss
//!   of sustainable climb gradient the shear imposes (rad), so with `C` = 1 the target follows
//!   what the aircraft can sustain, and in a severe shear (`C·F ≥ γ_ref`) it is level flight.
//!   `F` is the instantaneous F-factor of the observation (the reactive system's estimate with
//!   the sensor model), through a first-order filter of [`F_FILTER_S`]. Gains: `γ_ref` 0..8°,
//!   `C` 0..3; the path gain is the shared [`super::PATH_GAIN_PER_S`].
//! - **simplified gamma guidance** `sgg:K` is the limit of gamma guidance in a severe shear:
//!   `γ* = 0`, a quick transition to horizontal flight, flown with the path loop's gains scaled
//!   by `K` (0.2..4; `K` = 1 is the shared loop; Miele et al. study this feedback gain: larger
//!   ones help in a severe shear, too large ones excite the attitude). Miele et al. report its survival capability close to
//!   that of the optimal trajectory and better than constant pitch.

use super::{Gain, PATH_KI_PER_S, PATH_KP, Target, parse_gains};
use crate::control::ControllerError;
use shearguard_core::contract::Observation;

/// The spec name of gamma guidance.
pub const NAME: &str = "gamma";
/// The spec name of simplified gamma guidance.
pub const SIMPLIFIED_NAME: &str = "sgg";
/// The time constant of the F-factor filter, s.
pub const F_FILTER_S: f64 = 0.5;

/// The gains of gamma guidance.
pub const GAINS: [Gain; 2] = [
    Gain {
        name: "gamma_ref_deg",
        min: 0.0,
        max: 8.0,
        default: None,
    },
    Gain {
        name: "c",
        min: 0.0,
        max: 3.0,
        default: None,
    },
];

/// The gain of simplified gamma guidance.
pub const SIMPLIFIED_GAINS: [Gain; 1] = [Gain {
    name: "k",
    min: 0.2,
    max: 4.0,
    default: None,
}];

/// Gamma guidance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GammaGuidance {
    /// Reference path inclination, rad.
    pub gamma_ref_rad: f64,
    /// Weight of the F-factor, rad of γ per unit F.
    pub c: f64,
    f_filtered: Option<f64>,
}

impl GammaGuidance {
    /// From the spec's arguments.
    ///
    /// # Errors
    /// [`ControllerError::Args`] naming the spec and the gain.
    pub fn parse(spec: &str, args: &str) -> Result<Self, ControllerError> {
        let g = parse_gains(spec, args, &GAINS)?;
        Ok(Self {
            gamma_ref_rad: g[0].to_radians(),
            c: g[1],
            f_filtered: None,
        })
    }

    pub(super) fn reset(&mut self) {
        self.f_filtered = None;
    }

    /// The target path inclination for the F-factor `f` (unfiltered), rad.
    pub fn gamma_target_rad(&self, f: f64) -> f64 {
        (self.gamma_ref_rad - self.c * f).clamp(0.0, self.gamma_ref_rad)
    }

    pub(super) fn target(&mut self, o: &Observation, dt_s: f64) -> Target {
        let f = match self.f_filtered {
            None => o.f_factor,
            Some(f) => f + dt_s / (F_FILTER_S + dt_s) * (o.f_factor - f),
        };
        self.f_filtered = Some(f);
        Target::Gamma {
            gamma_rad: self.gamma_target_rad(f),
            kp: PATH_KP,
            ki_per_s: PATH_KI_PER_S,
        }
    }
}

/// Simplified gamma guidance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimplifiedGamma {
    /// Path gain: pitch reference per path error, rad/rad (the integral gain is
    /// `PATH_KI_PER_S / PATH_KP` times it).
    pub kp: f64,
}

impl SimplifiedGamma {
    /// From the spec's arguments.
    ///
    /// # Errors
    /// [`ControllerError::Args`] naming the spec and the gain.
    pub fn parse(spec: &str, args: &str) -> Result<Self, ControllerError> {
        let g = parse_gains(spec, args, &SIMPLIFIED_GAINS)?;
        Ok(Self { kp: g[0] })
    }

    pub(super) fn target(&self) -> Target {
        Target::Gamma {
            gamma_rad: 0.0,
            kp: self.kp,
            ki_per_s: PATH_KI_PER_S * self.kp,
        }
    }
}
