//! Zhao & Bryson's downburst control logic: hold the nominal horizontal and vertical velocities
//! with respect to the ground, subject to a minimum airspeed (Zhao & Bryson, "Optimal paths
//! through downbursts", *J. Guidance, Control, and Dynamics* 13(5), 1990; "Aircraft control in a
//! downburst on takeoff and landing", Proc. 29th IEEE Conference on Decision and Control, 1990,
//! doi:10.1109/CDC.1990.203688). In their logic thrust holds the horizontal ground speed and the
//! elevator the vertical velocity. Here thrust is TOGA from the warning, as for every law: in a
//! performance-decreasing shear (a growing tailwind, a downdraft) the horizontal-velocity loop
//! asks for more thrust than there is and saturates at the maximum, so what the law steers is
//! the vertical channel: the ground-referenced vertical velocity held at `ḣ_nom` while the
//! airspeed is above its floor `V_min = r·V_warning`; below it the vertical-velocity command is
//! lowered by [`AIRSPEED_GAIN`] m/s per m/s of airspeed deficit (the airspeed constraint wins,
//! trading height rate for airspeed). The command is flown by the shared path loop of [`super`]
//! (γ* = asin(ḣ*/V)) within the α limit.
//!
//! Spec `zhao-bryson:VS_MPS[:VMIN_RATIO]`: ḣ_nom −4..8 m/s (0: level; the approach's nominal
//! descent is about −4 m/s), r 0.7..1 (default 0.85).

use super::{AtWarning, Gain, PATH_KI_PER_S, PATH_KP, Target, parse_gains};
use crate::control::ControllerError;
use shearguard_core::contract::Observation;

/// The spec name.
pub const NAME: &str = "zhao-bryson";
/// Vertical-speed command given up per m/s of airspeed below the floor, (m/s)/(m/s).
pub const AIRSPEED_GAIN: f64 = 1.0;

/// The gains.
pub const GAINS: [Gain; 2] = [
    Gain {
        name: "vs_mps",
        min: -4.0,
        max: 8.0,
        default: None,
    },
    Gain {
        name: "vmin_ratio",
        min: 0.7,
        max: 1.0,
        default: Some(0.85),
    },
];

/// Zhao & Bryson's velocity hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZhaoBryson {
    /// Nominal vertical velocity, m/s, positive up.
    pub vs_mps: f64,
    /// Minimum airspeed as a fraction of the warning airspeed.
    pub vmin_ratio: f64,
}

impl ZhaoBryson {
    /// From the spec's arguments.
    ///
    /// # Errors
    /// [`ControllerError::Args`] naming the spec and the gain.
    pub fn parse(spec: &str, args: &str) -> Result<Self, ControllerError> {
        let g = parse_gains(spec, args, &GAINS)?;
        Ok(Self {
            vs_mps: g[0],
            vmin_ratio: g[1],
        })
    }

    /// The vertical-velocity command at airspeed `v_mps` for a warning at `w`, m/s.
    pub fn vertical_speed_command_mps(&self, v_mps: f64, w: &AtWarning) -> f64 {
        let deficit = (self.vmin_ratio * w.airspeed_mps - v_mps).max(0.0);
        self.vs_mps - AIRSPEED_GAIN * deficit
    }

    pub(super) fn target(&self, o: &Observation, w: &AtWarning) -> Target {
        let vs = self.vertical_speed_command_mps(o.airspeed_mps, w);
        Target::Gamma {
            gamma_rad: (vs / o.airspeed_mps.max(1.0)).clamp(-1.0, 1.0).asin(),
            kp: PATH_KP,
            ki_per_s: PATH_KI_PER_S,
        }
    }
}
