//! Flap and gear positions between the aircraft file's landing configuration (flaps 30, gear
//! down: the base) and its take-off configuration (flaps 5, gear up), for the go-around's
//! retraction schedule.
//!
//! The file has these two configurations only; flaps 15 (the go-around flap) and the flap
//! travel in between are a linear blend of the configuration-dependent numbers in the flap
//! position (`flap_fraction` 0 at flaps 30, 1 at flaps 5; flaps 15 is 0.6 of the 25° travel),
//! an ESTIMATE (flap lift and drag increments are close to linear in deflection between these
//! settings, [S3]'s flap table). The gear's drag is the [S4] increment inside the landing
//! `cd0` ([`GEAR_CD0`]), removed when the gear is up. The stabiliser is not retrimmed (the
//! autopilot's pitch loop carries the moment change). Model-error factors applied to the
//! scenario's landing numbers (e.g. `cd0_scale`) are not carried to the flaps-5 end: stated.

use super::aircraft::Aircraft;
use serde::{Deserialize, Serialize};

/// The gear's zero-lift drag increment inside the landing configuration's `cd0` ([S4] 0.017).
pub const GEAR_CD0: f64 = 0.017;

/// Flaps 15 as a fraction of the flaps 30 → flaps 5 travel.
pub const FLAPS_15_FRACTION: f64 = 0.6;

/// The name of the retracted configuration in the aircraft file.
pub const RETRACTED: &str = "takeoff";

/// Where the flaps and the gear are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConfigurationState {
    /// 0: flaps 30 (landing), 1: flaps 5 (take-off); in between a blend.
    pub flap_fraction: f64,
    /// Gear up.
    pub gear_up: bool,
}

impl ConfigurationState {
    /// Flaps 30, gear down.
    pub const LANDING: Self = Self {
        flap_fraction: 0.0,
        gear_up: false,
    };

    /// The flap setting in degrees of the 737's detents (30 … 5).
    pub fn flaps_deg(&self) -> f64 {
        30.0 - 25.0 * self.flap_fraction.clamp(0.0, 1.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Numbers {
    cl0: f64,
    cd0: f64,
    induced_drag_k: f64,
    cm0: f64,
    cl_max: f64,
    alpha_cl_max_rad: f64,
    stick_shaker_alpha_rad: f64,
    stall_alpha_rad: f64,
}

impl Numbers {
    fn of(a: &Aircraft) -> Self {
        Self {
            cl0: a.aero.cl0,
            cd0: a.aero.cd0,
            induced_drag_k: a.aero.induced_drag_k,
            cm0: a.aero.cm0,
            cl_max: a.cl_max,
            alpha_cl_max_rad: a.alpha_cl_max_rad,
            stick_shaker_alpha_rad: a.stick_shaker_alpha_rad,
            stall_alpha_rad: a.profile.stall_alpha_rad,
        }
    }
}

/// The two ends of the blend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigurationBlend {
    from: Numbers,
    to: Numbers,
}

impl ConfigurationBlend {
    /// For an aircraft in its landing configuration whose file has the retracted one; `None`
    /// otherwise (another configuration is not blended: a take-off stays as it is).
    pub fn new(ac: &Aircraft) -> Option<Self> {
        if ac.configuration != super::aircraft::LANDING {
            return None;
        }
        let to = ac.clone().with_configuration(RETRACTED)?;
        Some(Self {
            from: Numbers::of(ac),
            to: Numbers::of(&to),
        })
    }

    /// Write the numbers of `state` into `ac`.
    pub fn apply(&self, ac: &mut Aircraft, state: ConfigurationState) {
        let f = state.flap_fraction.clamp(0.0, 1.0);
        let lerp = |a: f64, b: f64| a + f * (b - a);
        let (a, b) = (&self.from, &self.to);
        ac.aero.cl0 = lerp(a.cl0, b.cl0);
        // Flap drag between the gear-down ends, then the gear's own increment.
        ac.aero.cd0 = lerp(a.cd0, b.cd0 + GEAR_CD0) - if state.gear_up { GEAR_CD0 } else { 0.0 };
        ac.aero.induced_drag_k = lerp(a.induced_drag_k, b.induced_drag_k);
        ac.aero.cm0 = lerp(a.cm0, b.cm0);
        ac.cl_max = lerp(a.cl_max, b.cl_max);
        ac.alpha_cl_max_rad = lerp(a.alpha_cl_max_rad, b.alpha_cl_max_rad);
        ac.stall_rounding_width_rad = super::aircraft::rounding_width(
            ac.aero.cl0,
            ac.aero.cl_alpha_per_rad,
            ac.cl_max,
            ac.alpha_cl_max_rad,
        );
        ac.stick_shaker_alpha_rad = lerp(a.stick_shaker_alpha_rad, b.stick_shaker_alpha_rad);
        ac.profile.stall_alpha_rad = lerp(a.stall_alpha_rad, b.stall_alpha_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ends_are_the_file_configurations_and_the_gear_is_its_increment() {
        let ac = Aircraft::b737_800("paper").unwrap();
        let b = ConfigurationBlend::new(&ac).expect("landing with a take-off configuration");
        let mut x = ac.clone();
        b.apply(&mut x, ConfigurationState::LANDING);
        assert_eq!(Numbers::of(&x), Numbers::of(&ac));
        assert_eq!(x.stall_rounding_width_rad, ac.stall_rounding_width_rad);
        let t = ac.clone().with_configuration(RETRACTED).unwrap();
        b.apply(
            &mut x,
            ConfigurationState {
                flap_fraction: 1.0,
                gear_up: true,
            },
        );
        let (n, m) = (Numbers::of(&x), Numbers::of(&t));
        for (u, v) in [
            (n.cl0, m.cl0),
            (n.cd0, m.cd0),
            (n.cl_max, m.cl_max),
            (n.stall_alpha_rad, m.stall_alpha_rad),
        ] {
            assert!((u - v).abs() < 1e-12, "{u} vs {v}");
        }
        // Gear up alone removes the [S4] 0.017 (landing cd0 0.080 → 0.063).
        b.apply(
            &mut x,
            ConfigurationState {
                flap_fraction: 0.0,
                gear_up: true,
            },
        );
        assert!((x.aero.cd0 - (ac.aero.cd0 - 0.017)).abs() < 1e-12);
        // Flaps 15: 60 % of the lift increment between flaps 30 and flaps 5.
        b.apply(
            &mut x,
            ConfigurationState {
                flap_fraction: FLAPS_15_FRACTION,
                gear_up: true,
            },
        );
        assert!((x.aero.cl0 - (ac.aero.cl0 + 0.6 * (t.aero.cl0 - ac.aero.cl0))).abs() < 1e-12);
        assert_eq!(
            ConfigurationState {
                flap_fraction: FLAPS_15_FRACTION,
                gear_up: true
            }
            .flaps_deg(),
            15.0
        );
        // A take-off aircraft is not blended.
        assert!(ConfigurationBlend::new(&t).is_none());
    }
}
