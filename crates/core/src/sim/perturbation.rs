//! Model uncertainty: one pure function that turns the aircraft file's nominal model into a
//! perturbed one (scale factors on CLα, Cmα, Cmq, CD0 and thrust, a CG shift, the engine lag and
//! the actuator rates), and the V_ref of a mass from the stall model. Scenario files name the
//! values in `[model]` (and draw them from `[randomize]` / suite `[grid]` axes, see
//! `scenario::uncertainty`); every consumer (campaign, training environment, vehicle) gets the
//! perturbed aircraft through [`ModelUncertainty::apply`], nowhere else.
//!
//! # The perturbations and their reasoning
//! * **Mass** `mass_kg`: the landing mass (inertias scaled with it when the file says so); a
//!   scenario keeps its airspeed at the same multiple of [`vref_eas_mps`].
//! * **Scale factors** multiply one coefficient each. A factor of exactly 1 multiplies by 1.0,
//!   which is exact in IEEE arithmetic: the nominal model is reproduced bit for bit.
//!   - `cl_alpha_scale` multiplies CLα. CLmax and the width of the C¹ rounding below the peak
//!     are kept (the stall is a property of the wing's maximum lift, not of the slope), so the
//!     α of the peak moves: α_peak' = (CLmax − CL0)/CLα' + Δ/2. A smaller slope means less lift
//!     at the same α and a later peak; the stall *rule* (α ≥ the profile's stall α) and the stick
//!     shaker stay α-based, as a vane-driven system is.
//!   - `cm_alpha_scale`, `cm_q_scale`, `cd0_scale` multiply Cmα, Cmq, CD0.
//!   - `thrust_scale` multiplies the maximum (static sea-level) thrust per engine; idle thrust is
//!     kept (the spread between models is in the available thrust, docs/aircraft.md#model-uncertainty-ranges).
//! * **CG shift** `cg_shift_mac` (positive aft, fraction of the MAC): the file's moments are
//!   about its reference CG. Moving the moment reference aft by Δh·c̄ adds the lift's arm:
//!   Cm' = Cm + Δh·CL (the normal force taken as the lift at these α), i.e. Cm0 += Δh·CL0,
//!   Cmα += Δh·CLα, Cm_δe += Δh·CL_δe, Cm_ih += Δh·CL_ih. An aft CG is a smaller static margin
//!   (Kn = −Cmα/CLα; nominal 0.218 MAC), i.e. a less stable, lighter-to-pitch aircraft. The tail
//!   arm's change of Cmq (Δh ≲ 0.1 against a tail arm of ≈ 4.5 MAC) is neglected (stated).
//!   Applied after the scale factors, with the scaled CLα.
//! * **Engine lag** `engine_time_constant_s`: the first-order engine time constant of the
//!   profile (the paper profile's 2.5 s); only for the `first-order-lag` engine law.
//! * **Actuator rates** `actuator_rate_scale` multiplies the elevator, aileron and rudder rate
//!   limits.

use super::aircraft::{Aircraft, EngineModel};
use crate::sim::atmosphere::RHO0_KGPM3;
use crate::units::G0_MPS2;
use serde::{Deserialize, Serialize};

/// V_ref = this × V_SR (14 CFR 25.125: V_REF ≥ 1.23 V_SR0).
pub const VREF_OVER_VSR: f64 = 1.23;

/// The perturbation of the aircraft model (identity by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelUncertainty {
    /// Mass, kg (`None`: the file's; the inertias follow as [`Aircraft::with_mass`] says).
    pub mass_kg: Option<f64>,
    /// CG shift from the file's reference, positive aft, fraction of the MAC.
    pub cg_shift_mac: f64,
    /// Factor on CLα.
    pub cl_alpha_scale: f64,
    /// Factor on Cmα.
    pub cm_alpha_scale: f64,
    /// Factor on Cmq.
    pub cm_q_scale: f64,
    /// Factor on CD0.
    pub cd0_scale: f64,
    /// Factor on the maximum thrust.
    pub thrust_scale: f64,
    /// First-order engine time constant, s (`None`: the profile's).
    pub engine_time_constant_s: Option<f64>,
    /// Factor on the elevator, aileron and rudder rate limits.
    pub actuator_rate_scale: f64,
}

impl Default for ModelUncertainty {
    fn default() -> Self {
        Self {
            mass_kg: None,
            cg_shift_mac: 0.0,
            cl_alpha_scale: 1.0,
            cm_alpha_scale: 1.0,
            cm_q_scale: 1.0,
            cd0_scale: 1.0,
            thrust_scale: 1.0,
            engine_time_constant_s: None,
            actuator_rate_scale: 1.0,
        }
    }
}

/// A perturbation that cannot be applied: the field (as in `[model]`) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` = {value}: {reason}")]
pub struct UncertaintyError {
    /// The key.
    pub field: &'static str,
    /// The value.
    pub value: f64,
    /// Why.
    pub reason: String,
}

fn err(field: &'static str, value: f64, reason: impl Into<String>) -> UncertaintyError {
    UncertaintyError {
        field,
        value,
        reason: reason.into(),
    }
}

impl ModelUncertainty {
    /// Whether this is the identity.
    pub fn is_identity(&self) -> bool {
        *self == Self::default()
    }

    /// Check the ranges (before applying).
    ///
    /// # Errors
    /// [`UncertaintyError`] naming the key.
    pub fn validate(&self) -> Result<(), UncertaintyError> {
        let scale = |field: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(err(field, v, format!("must be a factor in [{lo}, {hi}]")))
            }
        };
        scale("cl_alpha_scale", self.cl_alpha_scale, 0.5, 1.5)?;
        scale("cm_alpha_scale", self.cm_alpha_scale, 0.1, 3.0)?;
        scale("cm_q_scale", self.cm_q_scale, 0.1, 3.0)?;
        scale("cd0_scale", self.cd0_scale, 0.5, 2.0)?;
        scale("thrust_scale", self.thrust_scale, 0.5, 1.5)?;
        scale("actuator_rate_scale", self.actuator_rate_scale, 0.1, 5.0)?;
        if !(self.cg_shift_mac.is_finite() && self.cg_shift_mac.abs() <= 0.3) {
            return Err(err(
                "cg_shift_mac",
                self.cg_shift_mac,
                "must be in [-0.3, 0.3] (fraction of the MAC)",
            ));
        }
        if let Some(m) = self.mass_kg
            && !(m.is_finite() && (10_000.0..=200_000.0).contains(&m))
        {
            return Err(err("mass_kg", m, "must be in [10000, 200000] kg"));
        }
        if let Some(t) = self.engine_time_constant_s
            && !(t.is_finite() && t > 0.0 && t <= 20.0)
        {
            return Err(err("engine_time_constant_s", t, "must be in (0, 20] s"));
        }
        Ok(())
    }

    /// The perturbed aircraft (pure; the nominal one is not touched).
    ///
    /// # Errors
    /// [`UncertaintyError`] for an out-of-range value, an engine lag on a profile whose engine
    /// law has none, a CG so far aft that the aircraft is statically unstable, or a lift slope
    /// that moves the CL peak below the stick shaker.
    pub fn apply(&self, nominal: &Aircraft) -> Result<Aircraft, UncertaintyError> {
        self.validate()?;
        let mut ac = nominal.clone();
        if let Some(m) = self.mass_kg {
            ac = ac.with_mass(m);
        }
        let a = &mut ac.aero;
        a.cl_alpha_per_rad *= self.cl_alpha_scale;
        a.cm_alpha_per_rad *= self.cm_alpha_scale;
        a.cm_q *= self.cm_q_scale;
        a.cd0 *= self.cd0_scale;
        if self.cl_alpha_scale != 1.0 {
            // Keep CLmax and the rounding width; the peak's α follows the slope.
            ac.alpha_cl_max_rad =
                (ac.cl_max - a.cl0) / a.cl_alpha_per_rad + 0.5 * ac.stall_rounding_width_rad;
            if ac.alpha_cl_max_rad <= ac.stick_shaker_alpha_rad {
                return Err(err(
                    "cl_alpha_scale",
                    self.cl_alpha_scale,
                    format!(
                        "moves the CL peak to {:.2} deg, below the stick shaker ({:.2} deg)",
                        ac.alpha_cl_max_rad.to_degrees(),
                        ac.stick_shaker_alpha_rad.to_degrees()
                    ),
                ));
            }
        }
        if self.cg_shift_mac != 0.0 {
            let h = self.cg_shift_mac;
            a.cm0 += h * a.cl0;
            a.cm_alpha_per_rad += h * a.cl_alpha_per_rad;
            a.cm_elevator_per_rad += h * a.cl_elevator_per_rad;
            a.cm_stabilizer_per_rad += h * a.cl_stabilizer_per_rad;
        }
        if a.cm_alpha_per_rad >= 0.0 {
            return Err(err(
                "cg_shift_mac",
                self.cg_shift_mac,
                format!(
                    "leaves Cm_alpha = {:.3} /rad: statically unstable (the neutral point is {:.3} MAC aft of the reference CG)",
                    a.cm_alpha_per_rad,
                    -nominal.aero.cm_alpha_per_rad * self.cm_alpha_scale / a.cl_alpha_per_rad
                ),
            ));
        }
        ac.engine.static_thrust_sl_per_engine_n *= self.thrust_scale;
        if ac.engine.idle_thrust_per_engine_n >= ac.engine.static_thrust_sl_per_engine_n {
            return Err(err(
                "thrust_scale",
                self.thrust_scale,
                "leaves the maximum thrust at or below idle",
            ));
        }
        if let Some(t) = self.engine_time_constant_s {
            if ac.profile.engine_model != EngineModel::FirstOrderLag {
                return Err(err(
                    "engine_time_constant_s",
                    t,
                    format!(
                        "profile `{}` uses the {:?} engine law, which has no time constant",
                        ac.profile.name, ac.profile.engine_model
                    ),
                ));
            }
            ac.profile.engine_time_constant_s = t;
        }
        let r = self.actuator_rate_scale;
        ac.profile.elevator.rate_radps *= r;
        ac.profile.aileron.rate_radps *= r;
        ac.profile.rudder.rate_radps *= r;
        Ok(ac)
    }
}

/// Reference stall speed (1 g, the stall model's CLmax), equivalent airspeed, m/s:
/// V_SR = √(2 m g₀ / (ρ₀ S CLmax)).
pub fn vsr_eas_mps(ac: &Aircraft) -> f64 {
    (2.0 * ac.mass_kg * G0_MPS2 / (RHO0_KGPM3 * ac.wing_area_m2 * ac.cl_max)).sqrt()
}

/// V_ref = 1.23 V_SR, equivalent airspeed, m/s.
pub fn vref_eas_mps(ac: &Aircraft) -> f64 {
    VREF_OVER_VSR * vsr_eas_mps(ac)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::trim::{self, TrimCondition, TrimResult, TrimUnknown};

    fn nominal() -> Aircraft {
        Aircraft::b737_800("paper").unwrap()
    }

    fn approach_trim(ac: &Aircraft) -> TrimResult {
        trim::trim(
            ac,
            &TrimCondition {
                airspeed_mps: 75.0,
                flight_path_angle_rad: (-3.0f64).to_radians(),
                height_m: 500.0,
                field_elevation_m: 0.0,
                stabilizer_units: ac.stabilizer.units,
                unknown: TrimUnknown::Elevator,
            },
        )
        .unwrap()
    }

    #[test]
    fn identity_is_bit_for_bit() {
        let ac = nominal();
        let same = ModelUncertainty::default().apply(&ac).unwrap();
        assert_eq!(
            serde_json::to_string(&ac).unwrap(),
            serde_json::to_string(&same).unwrap()
        );
        assert!(ModelUncertainty::default().is_identity());
        // An explicit engine lag equal to the profile's is also the identity.
        let u = ModelUncertainty {
            engine_time_constant_s: Some(ac.profile.engine_time_constant_s),
            ..Default::default()
        };
        assert_eq!(
            serde_json::to_string(&u.apply(&ac).unwrap()).unwrap(),
            serde_json::to_string(&ac).unwrap()
        );
    }

    /// docs/aircraft.md#reference-speeds: V_ref30 at 64 t ≈ 146 kt (the Vref table interpolated: 142 at 60 t, 148
    /// at 65 t, giving 146.8 at 64 t); V_SR from the stall model's CLmax.
    #[test]
    fn vref_from_the_stall_model_matches_the_table() {
        let ac = nominal();
        let vref_kt = crate::units::mps_to_kt(vref_eas_mps(&ac));
        assert!((vref_kt - 146.8).abs() < 2.0, "V_ref {vref_kt:.1} kt");
        // √m scaling.
        let light = ac.clone().with_mass(48_000.0);
        let k = vref_eas_mps(&light) / vref_eas_mps(&ac);
        assert!((k - (48.0f64 / 64.0).sqrt()).abs() < 1e-12);
    }

    /// Thrust × s at the same flight condition: the same thrust is needed, so the first-order
    /// law's throttle (thrust = setting × maximum) goes as 1/s; nothing else moves.
    #[test]
    fn thrust_scale_moves_only_the_throttle() {
        let ac = nominal();
        let t0 = approach_trim(&ac);
        let pert = ModelUncertainty {
            thrust_scale: 0.85,
            ..Default::default()
        }
        .apply(&ac)
        .unwrap();
        let t1 = approach_trim(&pert);
        assert!((t1.thrust_n - t0.thrust_n).abs() < 1.0, "{t0:?} {t1:?}");
        assert!((t1.alpha_rad - t0.alpha_rad).abs() < 1e-6);
        assert!(
            (t1.throttle - t0.throttle / 0.85).abs() < 1e-4,
            "{} vs {}",
            t1.throttle,
            t0.throttle / 0.85
        );
    }

    /// CD0 × s: the drag rises by (s − 1)·CD0·q̄S at (nearly) the same α, and the thrust with
    /// it (T cos α ≈ D − W sin γ along the path).
    #[test]
    fn cd0_scale_raises_trim_thrust_by_the_drag_increment() {
        let ac = nominal();
        let t0 = approach_trim(&ac);
        let s = 1.3;
        let pert = ModelUncertainty {
            cd0_scale: s,
            ..Default::default()
        }
        .apply(&ac)
        .unwrap();
        let t1 = approach_trim(&pert);
        let atm = crate::sim::atmosphere::isa(500.0);
        let qbar = 0.5 * atm.density_kgpm3 * 75.0 * 75.0;
        let want = (s - 1.0) * ac.aero.cd0 * qbar * ac.wing_area_m2 / t0.alpha_rad.cos();
        let got = t1.thrust_n - t0.thrust_n;
        assert!(
            (got - want).abs() < 0.03 * want,
            "ΔT {got:.0} N, closed form {want:.0} N"
        );
    }

    /// Mass × k at the same TAS: CL_trim ∝ m, so Δα ≈ ΔCL/CLα with ΔCL = Δm g cos γ /(q̄ S).
    #[test]
    fn mass_moves_trim_alpha_by_the_lift_slope() {
        let ac = nominal();
        let t0 = approach_trim(&ac);
        let heavy = ac.clone().with_mass(66_000.0);
        let t1 = approach_trim(&heavy);
        let atm = crate::sim::atmosphere::isa(500.0);
        let qbar = 0.5 * atm.density_kgpm3 * 75.0 * 75.0;
        let dcl = 2000.0 * G0_MPS2 * (3.0f64).to_radians().cos() / (qbar * ac.wing_area_m2);
        let want = dcl / ac.aero.cl_alpha_per_rad;
        let got = t1.alpha_rad - t0.alpha_rad;
        assert!(
            (got - want).abs() < 0.1 * want,
            "Δα {:.3}°, closed form {:.3}°",
            got.to_degrees(),
            want.to_degrees()
        );
    }

    /// CLα × s with CL fixed (same weight): (α − α₀)·CLα is invariant, α₀ = −CL0/CLα.
    #[test]
    fn lift_slope_moves_trim_alpha_inversely() {
        let ac = nominal();
        let t0 = approach_trim(&ac);
        let s = 0.9;
        let pert = ModelUncertainty {
            cl_alpha_scale: s,
            ..Default::default()
        }
        .apply(&ac)
        .unwrap();
        let t1 = approach_trim(&pert);
        // Lift from α at trim: CL − CL0 (elevator lift and the thrust component are small and
        // nearly unchanged).
        let want = t0.alpha_rad / s;
        assert!(
            (t1.alpha_rad - want).abs() < 0.03 * want,
            "α {:.3}°, closed form {:.3}°",
            t1.alpha_rad.to_degrees(),
            want.to_degrees()
        );
        // The peak moved out, CLmax kept.
        assert!(pert.alpha_cl_max_rad > ac.alpha_cl_max_rad);
        assert_eq!(pert.cl_max, ac.cl_max);
    }

    /// CG aft by Δh: the pitching moment gains Δh·CL, so the elevator trims it:
    /// Δδe ≈ −Δh·CL/Cm_δe (α barely moves).
    #[test]
    fn cg_shift_is_trimmed_by_the_elevator() {
        let ac = nominal();
        let t0 = approach_trim(&ac);
        let h = 0.05;
        let pert = ModelUncertainty {
            cg_shift_mac: h,
            ..Default::default()
        }
        .apply(&ac)
        .unwrap();
        assert!((pert.aero.cm_alpha_per_rad - (ac.aero.cm_alpha_per_rad + h * 5.5)).abs() < 1e-12);
        let t1 = approach_trim(&pert);
        let want = -h * t0.cl / ac.aero.cm_elevator_per_rad;
        let got = t1.elevator_rad - t0.elevator_rad;
        assert!(
            (got - want).abs() < 0.1 * want.abs(),
            "Δδe {:.3}°, closed form {:.3}°",
            got.to_degrees(),
            want.to_degrees()
        );
    }

    #[test]
    fn rates_and_lag_and_bad_values() {
        let ac = nominal();
        let pert = ModelUncertainty {
            actuator_rate_scale: 0.5,
            engine_time_constant_s: Some(4.0),
            ..Default::default()
        }
        .apply(&ac)
        .unwrap();
        assert_eq!(
            pert.profile.elevator.rate_radps,
            0.5 * ac.profile.elevator.rate_radps
        );
        assert_eq!(pert.profile.engine_time_constant_s, 4.0);
        let bad = |u: ModelUncertainty| u.apply(&ac).unwrap_err().field;
        assert_eq!(
            bad(ModelUncertainty {
                cg_shift_mac: 0.29,
                ..Default::default()
            }),
            "cg_shift_mac"
        );
        assert_eq!(
            bad(ModelUncertainty {
                cd0_scale: f64::NAN,
                ..Default::default()
            }),
            "cd0_scale"
        );
        let published = Aircraft::b737_800("published").unwrap();
        let e = ModelUncertainty {
            engine_time_constant_s: Some(3.0),
            ..Default::default()
        }
        .apply(&published)
        .unwrap_err();
        assert_eq!(e.field, "engine_time_constant_s");
    }
}
