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
//!
//! A take-off from the runway ([`ConfigurationBlend::takeoff`]) starts from the file's flaps-5
//! configuration with the gear down (its `cd0` plus [`GEAR_CD0`]) and retracts to its `clean`
//! one (flaps up, gear up): `flap_fraction` goes on past 1 (flaps 5) to 2 (flaps up), flaps 1 at
//! [`FLAPS_1_FRACTION`]. Between flaps 5 and up the configuration numbers follow the flap's
//! lift share of [S3]'s flap table (flap-position-norm 0.375 at flaps 5, 0.125 at flaps 1, 0
//! up: flaps 1 keeps a third of the flaps-5 increment), an ESTIMATE as above.

use super::aircraft::Aircraft;
use serde::{Deserialize, Serialize};

/// The gear's zero-lift drag increment inside the landing configuration's `cd0` ([S4] 0.017).
pub const GEAR_CD0: f64 = 0.017;

/// Flaps 15 as a fraction of the flaps 30 → flaps 5 travel.
pub const FLAPS_15_FRACTION: f64 = 0.6;

/// The name of the retracted configuration in the aircraft file.
pub const RETRACTED: &str = "takeoff";

/// The name of the flaps-up configuration in the aircraft file.
pub const CLEAN: &str = "clean";

/// Flaps 1 on the `flap_fraction` scale (1: flaps 5, 2: flaps up; linear in degrees).
pub const FLAPS_1_FRACTION: f64 = 1.8;

/// Flaps up on the `flap_fraction` scale.
pub const FLAPS_UP_FRACTION: f64 = 2.0;

/// The share of the flaps-5 → up change of the configuration numbers at `flap_fraction` in
/// 1…2 ([S3]'s flap-position-norm: 0.375 at flaps 5, 0.125 at flaps 1, 0 up).
pub fn retraction_share(flap_fraction: f64) -> f64 {
    let deg = 5.0 - 5.0 * (flap_fraction.clamp(1.0, 2.0) - 1.0);
    let norm = if deg >= 1.0 {
        0.125 + 0.25 * (deg - 1.0) / 4.0
    } else {
        0.125 * deg
    };
    (0.375 - norm) / 0.375
}

/// Where the flaps and the gear are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConfigurationState {
    /// 0: flaps 30 (landing), 1: flaps 5 (take-off), 2: flaps up (a take-off's retraction,
    /// [`ConfigurationBlend::takeoff`]); in between a blend.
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

    /// Flaps 5, gear down: a take-off run.
    pub const TAKEOFF_RUN: Self = Self {
        flap_fraction: 1.0,
        gear_up: false,
    };

    /// The flap setting in degrees of the 737's detents (30 … 5 … 0).
    pub fn flaps_deg(&self) -> f64 {
        let f = self.flap_fraction.clamp(0.0, 2.0);
        if f <= 1.0 {
            30.0 - 25.0 * f
        } else {
            5.0 - 5.0 * (f - 1.0)
        }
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
    takeoff: bool,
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
            takeoff: false,
        })
    }

    /// For an aircraft in its flaps-5 take-off configuration whose file has the `clean` one:
    /// flaps 5 and the gear down (`flap_fraction` 1) to flaps up (2) (module docs); `None`
    /// otherwise.
    pub fn takeoff(ac: &Aircraft) -> Option<Self> {
        if ac.configuration != RETRACTED {
            return None;
        }
        let to = ac.clone().with_configuration(CLEAN)?;
        let mut from = Numbers::of(ac);
        // The file's flaps-5 drag is gear up; the blend's ends are gear down.
        from.cd0 += GEAR_CD0;
        let mut to = Numbers::of(&to);
        to.cd0 += GEAR_CD0;
        Some(Self {
            from,
            to,
            takeoff: true,
        })
    }

    /// Write the numbers of `state` into `ac`.
    pub fn apply(&self, ac: &mut Aircraft, state: ConfigurationState) {
        let f = if self.takeoff {
            retraction_share(state.flap_fraction)
        } else {
            state.flap_fraction.clamp(0.0, 1.0)
        };
        let lerp = |a: f64, b: f64| a + f * (b - a);
        let (a, b) = (&self.from, &self.to);
        ac.aero.cl0 = lerp(a.cl0, b.cl0);
        // Flap drag between the gear-down ends, then the gear's own increment (the landing
        // blend's retracted end is the file's gear-up flaps 5; the take-off blend's ends are
        // both gear down already).
        let to_cd0 = if self.takeoff {
            b.cd0
        } else {
            b.cd0 + GEAR_CD0
        };
        ac.aero.cd0 = lerp(a.cd0, to_cd0) - if state.gear_up { GEAR_CD0 } else { 0.0 };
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
        // A take-off aircraft is not blended as a landing one.
        assert!(ConfigurationBlend::new(&t).is_none());
    }

    /// The take-off blend: flaps 5 gear down is the file's flaps 5 plus the gear's drag;
    /// flaps up gear up is the file's `clean`; flaps 1 keeps a third of the flaps-5 lift
    /// increment ([S3]'s flap table).
    #[test]
    fn the_takeoff_blend_runs_from_flaps_5_gear_down_to_clean() {
        let t = Aircraft::b737_800("paper")
            .unwrap()
            .with_configuration(RETRACTED)
            .unwrap();
        let c = t.clone().with_configuration(CLEAN).unwrap();
        let b = ConfigurationBlend::takeoff(&t).expect("flaps 5 with a clean configuration");
        let mut x = t.clone();
        b.apply(&mut x, ConfigurationState::TAKEOFF_RUN);
        assert!((x.aero.cd0 - (t.aero.cd0 + GEAR_CD0)).abs() < 1e-12);
        assert!((x.aero.cl0 - t.aero.cl0).abs() < 1e-12);
        let up = |f: f64| ConfigurationState {
            flap_fraction: f,
            gear_up: true,
        };
        b.apply(&mut x, up(1.0));
        assert!((x.aero.cd0 - t.aero.cd0).abs() < 1e-12);
        b.apply(&mut x, up(FLAPS_UP_FRACTION));
        for (u, v) in [
            (x.aero.cl0, c.aero.cl0),
            (x.aero.cd0, c.aero.cd0),
            (x.cl_max, c.cl_max),
        ] {
            assert!((u - v).abs() < 1e-12, "{u} vs {v}");
        }
        b.apply(&mut x, up(FLAPS_1_FRACTION));
        let third = c.aero.cl0 + (t.aero.cl0 - c.aero.cl0) / 3.0;
        assert!((x.aero.cl0 - third).abs() < 1e-12, "{}", x.aero.cl0);
        assert_eq!(up(FLAPS_1_FRACTION).flaps_deg(), 1.0);
        assert_eq!(up(FLAPS_UP_FRACTION).flaps_deg(), 0.0);
        assert_eq!(up(1.0).flaps_deg(), 5.0);
        // A landing aircraft has no take-off blend.
        assert!(ConfigurationBlend::takeoff(&Aircraft::b737_800("paper").unwrap()).is_none());
    }
}
