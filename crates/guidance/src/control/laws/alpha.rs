//! Maximum-α guidance (α-hold at a stick-shaker margin): from the warning, TOGA thrust and the
//! nose raised at the normal rotation rate until α reaches the stick shaker less a margin, then
//! α held there (the pitch reference is the α limit of [`super`]: `θ − α − τ·max(α̇, 0) +
//! α_shaker − margin`, so the pitch loop becomes an α loop). The "maximum angle of attack
//! guidance" of Miele, Wang & Melvin, "Maximum survival capability of an aircraft in a severe
//! windshear", *J. Optimization Theory and Applications* 53(2), 1987 (one of their six simple
//! schemes), and of the 1998 CDC comparison of altitude, maximum-α and constant-pitch escape
//! strategies (doi:10.1109/CDC.1998.761967). It trades all the airspeed above the one at the α
//! limit for height, early.
//!
//! Spec `alpha-hold:MARGIN_DEG`, the margin below the shaker in 0..5° (required).

use super::{Gain, parse_gains};
use crate::control::ControllerError;

/// The spec name.
pub const NAME: &str = "alpha-hold";

/// The gains.
pub const GAINS: [Gain; 1] = [Gain {
    name: "margin_deg",
    min: 0.0,
    max: 5.0,
    default: None,
}];

/// Maximum-α guidance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaHold {
    /// Margin below the stick-shaker α, rad.
    pub margin_rad: f64,
}

impl AlphaHold {
    /// From the spec's arguments.
    ///
    /// # Errors
    /// [`ControllerError::Args`] naming the spec and the gain.
    pub fn parse(spec: &str, args: &str) -> Result<Self, ControllerError> {
        let g = parse_gains(spec, args, &GAINS)?;
        Ok(Self {
            margin_rad: g[0].to_radians(),
        })
    }
}
