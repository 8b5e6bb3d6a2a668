//! Altitude guidance with the lowest commanded altitude: from the warning, TOGA thrust and the
//! path steered to a commanded height, `h* = h_warning + ΔH`, through a vertical-speed command
//! `ḣ* = clamp(K·(h* − h), −ḣ_max, ḣ_max)` (ḣ_max = [`VS_LIMIT_MPS`]) and the shared path loop
//! of [`super`] (γ* = asin(ḣ*/V)), within the α limit. The comparison of altitude, maximum-α and
//! constant-pitch escape strategies for microburst encounters on final approach (Proc. 37th IEEE
//! Conference on Decision and Control, 1998, doi:10.1109/CDC.1998.761967) found altitude guidance
//! with the lowest possible commanded altitude the safest strategy and the most robust against
//! the microburst's size, strength and location: the aircraft does not trade airspeed for a
//! climb it does not need while it is in the shear, so it keeps the energy to hold its height
//! when the downdraft and the tailwind peak.
//!
//! Spec `altitude:DH_M[:K_PER_S]`: ΔH −60..150 m (0: hold the warning height), K 0.02..1 1/s
//! (default 0.2, a 5 s height time constant).

use super::{AtWarning, Gain, PATH_KI_PER_S, PATH_KP, Target, parse_gains};
use crate::control::ControllerError;
use shearguard_core::contract::Observation;

/// The spec name.
pub const NAME: &str = "altitude";
/// The vertical-speed command's limit, m/s.
pub const VS_LIMIT_MPS: f64 = 5.0;

/// The gains.
pub const GAINS: [Gain; 2] = [
    Gain {
        name: "dh_m",
        min: -60.0,
        max: 150.0,
        default: None,
    },
    Gain {
        name: "k_per_s",
        min: 0.02,
        max: 1.0,
        default: Some(0.2),
    },
];

/// Altitude guidance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AltitudeGuidance {
    /// Commanded height above the warning height, m.
    pub dh_m: f64,
    /// Vertical speed per height error, 1/s.
    pub k_per_s: f64,
}

impl AltitudeGuidance {
    /// From the spec's arguments.
    ///
    /// # Errors
    /// [`ControllerError::Args`] naming the spec and the gain.
    pub fn parse(spec: &str, args: &str) -> Result<Self, ControllerError> {
        let g = parse_gains(spec, args, &GAINS)?;
        Ok(Self {
            dh_m: g[0],
            k_per_s: g[1],
        })
    }

    /// The commanded height for a warning at `w`, m.
    pub fn commanded_height_m(&self, w: &AtWarning) -> f64 {
        w.height_m + self.dh_m
    }

    pub(super) fn target(&self, o: &Observation, w: &AtWarning) -> Target {
        let vs = (self.k_per_s * (self.commanded_height_m(w) - o.height_m))
            .clamp(-VS_LIMIT_MPS, VS_LIMIT_MPS);
        Target::Gamma {
            gamma_rad: (vs / o.airspeed_mps.max(1.0)).clamp(-1.0, 1.0).asin(),
            kp: PATH_KP,
            ki_per_s: PATH_KI_PER_S,
        }
    }
}
