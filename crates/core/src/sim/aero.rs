//! Air data (the only gateway through which wind reaches the forces) and the aerodynamic
//! coefficient build-up of the flaps-30 737-800.
//!
//! Axes: body FRD. α = atan2(w_a, u_a), β = asin(v_a/V) of the air-relative body velocity.
//! Lift and drag act in stability axes; side force along body y. The lateral-directional
//! derivatives are applied in stability axes (roll and yaw rates rotated by α, moments rotated
//! back), as their sources define them. Moments about the CG (at the aerodynamic reference,
//! 25 % MAC). Rate derivatives use the body rates: rotational gusts from wind gradients are not
//! modelled (documented assumption).

use super::aircraft::Aircraft;
use super::atmosphere::Atmosphere;
use nalgebra::Vector3;

/// Air data of one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AirData {
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Angle of attack, rad.
    pub alpha_rad: f64,
    /// Sideslip, rad (positive: air from the right).
    pub beta_rad: f64,
    /// Dynamic pressure ½ρV², Pa.
    pub qbar_pa: f64,
    /// Mach number.
    pub mach: f64,
    /// Density ratio ρ/ρ0.
    pub sigma: f64,
    /// ln σ (thrust lapse).
    pub ln_sigma: f64,
    /// sin α and cos α (from the velocity components, no trigonometry).
    pub sin_alpha: f64,
    /// cos α.
    pub cos_alpha: f64,
}

/// Air data from the air-relative velocity in body axes (m/s) and the atmosphere.
#[inline]
pub fn air_data(air_velocity_body_mps: &Vector3<f64>, atmosphere: &Atmosphere) -> AirData {
    let v = air_velocity_body_mps.norm();
    let (u, w) = (air_velocity_body_mps.x, air_velocity_body_mps.z);
    let v_xz = (u * u + w * w).sqrt();
    let (alpha_rad, beta_rad, sin_alpha, cos_alpha) = if v > 1e-9 && v_xz > 1e-12 {
        (
            w.atan2(u),
            (air_velocity_body_mps.y / v).clamp(-1.0, 1.0).asin(),
            w / v_xz,
            u / v_xz,
        )
    } else {
        (0.0, 0.0, 0.0, 1.0)
    };
    AirData {
        airspeed_mps: v,
        alpha_rad,
        beta_rad,
        qbar_pa: 0.5 * atmosphere.density_kgpm3 * v * v,
        mach: v / atmosphere.speed_of_sound_mps,
        sigma: atmosphere.sigma(),
        ln_sigma: atmosphere.ln_sigma,
        sin_alpha,
        cos_alpha,
    }
}

/// Control-surface positions seen by the aerodynamics, rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfacePositions {
    /// Elevator, rad, positive trailing edge down.
    pub elevator_rad: f64,
    /// Aileron, rad, positive rolls right.
    pub aileron_rad: f64,
    /// Rudder, rad, positive trailing edge left (nose left).
    pub rudder_rad: f64,
    /// Stabiliser incidence, rad (negative = nose-up trim).
    pub stabilizer_rad: f64,
}

/// Aerodynamic coefficients at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coefficients {
    /// Lift coefficient (stability axes).
    pub cl: f64,
    /// Drag coefficient.
    pub cd: f64,
    /// Side-force coefficient (body y).
    pub cy: f64,
    /// Rolling-moment coefficient (body x).
    pub c_roll: f64,
    /// Pitching-moment coefficient.
    pub cm: f64,
    /// Yawing-moment coefficient.
    pub cn: f64,
}

/// Static wing-body lift curve with the stall model: linear, C¹-rounded to `cl_max` at
/// `alpha_cl_max_rad`, a smooth post-stall drop, then a plateau at `plateau_ratio · cl_max`.
#[inline]
pub fn cl_static(ac: &Aircraft, alpha_rad: f64) -> f64 {
    let a = &ac.aero;
    let peak = ac.alpha_cl_max_rad;
    let width = ac.stall_rounding_width_rad;
    if alpha_rad <= peak - width {
        return a.cl0 + a.cl_alpha_per_rad * alpha_rad;
    }
    if alpha_rad <= peak {
        let d = peak - alpha_rad;
        return ac.cl_max - a.cl_alpha_per_rad / (2.0 * width) * d * d;
    }
    let x = alpha_rad - peak;
    let after_drop = ac.cl_max - ac.post_stall_drop_cl;
    if x <= ac.post_stall_drop_width_rad {
        return ac.cl_max - ac.post_stall_drop_cl * smoothstep(x / ac.post_stall_drop_width_rad);
    }
    let plateau = ac.post_stall_plateau_ratio * ac.cl_max;
    let y = x - ac.post_stall_drop_width_rad;
    if y <= ac.post_stall_plateau_blend_rad {
        return after_drop
            + (plateau - after_drop) * smoothstep(y / ac.post_stall_plateau_blend_rad);
    }
    plateau
}

/// 3t² − 2t³ on [0, 1]: zero slope at both ends.
#[inline]
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Coefficients from air data, body rates (rad/s), the filtered-α rate (rad/s) and surfaces.
#[inline]
pub fn coefficients(
    ac: &Aircraft,
    air: &AirData,
    omega_body_radps: &Vector3<f64>,
    alpha_dot_radps: f64,
    s: &SurfacePositions,
) -> Coefficients {
    let a = &ac.aero;
    let v = air.airspeed_mps.max(1.0);
    let c_hat = ac.mac_m / (2.0 * v);
    let b_hat = ac.span_m / (2.0 * v);
    let (sa, ca) = (air.sin_alpha, air.cos_alpha);
    // Lateral-directional derivatives are stability-axis quantities (DATCOM, Roskam): rotate
    // the body roll and yaw rates into stability axes, and the moments back below.
    let p_hat = (omega_body_radps.x * ca + omega_body_radps.z * sa) * b_hat;
    let q_hat = omega_body_radps.y * c_hat;
    let r_hat = (omega_body_radps.z * ca - omega_body_radps.x * sa) * b_hat;
    let ad_hat = alpha_dot_radps * c_hat;
    let alpha = air.alpha_rad;
    let beta = air.beta_rad;

    let control_lift =
        a.cl_elevator_per_rad * s.elevator_rad + a.cl_stabilizer_per_rad * s.stabilizer_rad;
    let cl = cl_static(ac, alpha) + a.cl_q * q_hat + a.cl_alpha_dot * ad_hat + control_lift;
    let cl_attached = a.cl0 + a.cl_alpha_per_rad * alpha + control_lift;
    let cd = a.cd0 + a.induced_drag_k * cl_attached * cl_attached;
    let cy = a.cy_beta_per_rad * beta + a.cy_rudder_per_rad * s.rudder_rad;
    let c_roll = a.cl_beta_per_rad * beta
        + a.cl_p * p_hat
        + a.cl_r * r_hat
        + a.cl_aileron_per_rad * s.aileron_rad
        + a.cl_rudder_per_rad * s.rudder_rad;
    let post_stall = (alpha - ac.alpha_cl_max_rad).max(0.0);
    let cm = a.cm0
        + a.cm_alpha_per_rad * alpha
        + a.cm_q * q_hat
        + a.cm_alpha_dot * ad_hat
        + a.cm_elevator_per_rad * s.elevator_rad
        + a.cm_stabilizer_per_rad * s.stabilizer_rad
        + ac.post_stall_cm_per_rad * post_stall;
    let cn = a.cn_beta_per_rad * beta
        + a.cn_p * p_hat
        + a.cn_r * r_hat
        + a.cn_aileron_per_rad * s.aileron_rad
        + a.cn_rudder_per_rad * s.rudder_rad;
    // Stability-axis rolling and yawing moments to body axes.
    let (c_roll, cn) = (c_roll * ca - cn * sa, c_roll * sa + cn * ca);
    Coefficients {
        cl,
        cd,
        cy,
        c_roll,
        cm,
        cn,
    }
}

/// Aerodynamic force (body, N) and moment about the CG (body, N m).
#[inline]
pub fn forces_moments(
    ac: &Aircraft,
    air: &AirData,
    c: &Coefficients,
) -> (Vector3<f64>, Vector3<f64>) {
    let qs = air.qbar_pa * ac.wing_area_m2;
    let (sa, ca) = (air.sin_alpha, air.cos_alpha);
    let force = Vector3::new(
        qs * (-c.cd * ca + c.cl * sa),
        qs * c.cy,
        qs * (-c.cd * sa - c.cl * ca),
    );
    let moment = Vector3::new(
        qs * ac.span_m * c.c_roll,
        qs * ac.mac_m * c.cm,
        qs * ac.span_m * c.cn,
    );
    (force, moment)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lift_curve_is_c1_peaks_at_cl_max_and_breaks() {
        let ac = Aircraft::b737_800("paper").unwrap();
        let peak = ac.alpha_cl_max_rad;
        assert!((cl_static(&ac, peak) - ac.cl_max).abs() < 1e-12);
        // Continuity of value and slope at every junction.
        let joints = [
            peak - ac.stall_rounding_width_rad,
            peak,
            peak + ac.post_stall_drop_width_rad,
            peak + ac.post_stall_drop_width_rad + ac.post_stall_plateau_blend_rad,
        ];
        let h = 1e-7;
        for j in joints {
            let l = cl_static(&ac, j - h);
            let r = cl_static(&ac, j + h);
            assert!((l - r).abs() < 1e-5, "jump at {j}");
            let sl = (cl_static(&ac, j - h) - cl_static(&ac, j - 2.0 * h)) / h;
            let sr = (cl_static(&ac, j + 2.0 * h) - cl_static(&ac, j + h)) / h;
            assert!((sl - sr).abs() < 1e-2, "slope kink at {j}: {sl} vs {sr}");
        }
        // docs/aircraft.md#checks-against-published-facts fact 7: CL peaks between 13 and 17 deg and falls beyond the peak.
        let mut best = (0.0, f64::MIN);
        for i in 0..3000 {
            let a = (i as f64 * 0.01).to_radians();
            let cl = cl_static(&ac, a);
            if cl > best.1 {
                best = (a, cl);
            }
        }
        let peak_deg = best.0.to_degrees();
        assert!((13.0..=17.0).contains(&peak_deg), "peak at {peak_deg} deg");
        assert!(cl_static(&ac, (peak_deg + 3.0).to_radians()) < ac.cl_max - 0.2);
        assert!((cl_static(&ac, 0.6) - 0.8 * ac.cl_max).abs() < 1e-12);
    }

    #[test]
    fn control_signs_follow_the_jsbsim_convention() {
        let ac = Aircraft::b737_800("paper").unwrap();
        let air = AirData {
            airspeed_mps: 75.0,
            alpha_rad: 0.1,
            beta_rad: 0.0,
            qbar_pa: 3283.0,
            mach: 0.22,
            sigma: 0.95,
            ln_sigma: 0.95f64.ln(),
            sin_alpha: 0.1f64.sin(),
            cos_alpha: 0.1f64.cos(),
        };
        let w = Vector3::zeros();
        let base = coefficients(&ac, &air, &w, 0.0, &SurfacePositions::default());
        let d = |s: SurfacePositions| coefficients(&ac, &air, &w, 0.0, &s);
        // Trailing-edge-down elevator: nose-down moment.
        assert!(
            d(SurfacePositions {
                elevator_rad: 0.1,
                ..Default::default()
            })
            .cm < base.cm
        );
        // Positive aileron: roll right.
        assert!(
            d(SurfacePositions {
                aileron_rad: 0.1,
                ..Default::default()
            })
            .c_roll
                > base.c_roll
        );
        // Positive rudder (TE left): nose left.
        assert!(
            d(SurfacePositions {
                rudder_rad: 0.1,
                ..Default::default()
            })
            .cn < base.cn
        );
        // Pitch damping opposes the rate.
        assert!(
            coefficients(
                &ac,
                &air,
                &Vector3::new(0.0, 0.1, 0.0),
                0.0,
                &SurfacePositions::default()
            )
            .cm < base.cm
        );
        // Lift acts up (negative body z) at positive alpha; drag backwards.
        let (f, _) = forces_moments(&ac, &air, &base);
        assert!(f.z < 0.0);
        let zero_alpha = AirData {
            alpha_rad: 0.0,
            sin_alpha: 0.0,
            cos_alpha: 1.0,
            ..air
        };
        let (f0, _) = forces_moments(
            &ac,
            &zero_alpha,
            &coefficients(&ac, &zero_alpha, &w, 0.0, &SurfacePositions::default()),
        );
        assert!(f0.x < 0.0);
    }
}
