//! Expert windshear escape guidance laws from the literature, as controllers: the baselines a
//! learned policy must beat under the same run-time assurance monitor (docs/guidance-laws.md).
//!
//! Every law flies what the daemon has (the [`Observation`] and the [`EpisodeContext`]), holds
//! the trim until the warning, and from the warning commands **maximum (TOGA) thrust, wings
//! level, a yaw damper**, and a pitch-attitude reference flown by the pitch loop every other
//! controller uses ([`loops::PitchHold`], [`loops::aileron_rad`], [`loops::rudder_rad`]). The laws
//! differ only in how they move that pitch reference:
//!
//! - **constant pitch** — `toga-pitch:DEG` (see [`super::scripted`]): Miele, Wang & Melvin,
//!   "Maximum survival capability of an aircraft in a severe windshear", *J. Optimization Theory
//!   and Applications* 53(2), 1987, found it the best of six simple guidance schemes;
//! - **maximum α / α-hold** — `alpha-hold:MARGIN_DEG` ([`alpha`]): the maximum-α guidance of the
//!   same paper and of the CDC 1998 comparison below, α held at the stick shaker less a margin;
//! - **gamma guidance** — `gamma:GAMMA_REF_DEG:C` and **simplified gamma guidance** —
//!   `sgg:K` ([`gamma`]): Miele, Wang, Melvin & Bowles, "Gamma guidance schemes for flight
//!   in a windshear", *J. Guidance, Control, and Dynamics* 11(4), 1988;
//! - **altitude guidance** — `altitude:DH_M[:K_PER_S]` ([`altitude`]): the commanded altitude at
//!   the lowest value (the warning height plus `DH_M`), which the comparison of altitude,
//!   maximum-α and constant-pitch escape strategies on final approach (Proc. 37th IEEE Conference
//!   on Decision and Control, 1998, doi:10.1109/CDC.1998.761967) found the safest and most robust;
//! - **Zhao & Bryson** — `zhao-bryson:VS_MPS[:VMIN_RATIO]` ([`zhao_bryson`]): hold the nominal
//!   ground-referenced velocities subject to a minimum airspeed (Zhao & Bryson, "Optimal paths
//!   through downbursts", *J. Guidance, Control, and Dynamics* 13(5), 1990; "Aircraft control in
//!   a downburst on takeoff and landing", Proc. 29th IEEE CDC, 1990, doi:10.1109/CDC.1990.203688).
//!
//! **The shared path loop.** The flight-path laws command an (inertial) path inclination γ*;
//! the pitch reference is a PI law on the path error, `θ_ref = θ_i + K_p·(γ* − γ)`,
//! `θ̇_i = K_i·(γ* − γ)` (θ_i starts at the pitch at the warning; [`PATH_KP`] = 1 rad/rad,
//! [`PATH_KI_PER_S`] = 0.3 1/s), rate-limited to ±2.5°/s (the normal rotation rate of the
//! recovery procedure), with γ = asin(ḣ/V) from the vertical speed and the airspeed. The
//! attitude loop follows the reference within about 0.7 s and the path lags the attitude by
//! the path time constant (≈ 1.5 s at the approach trim); the proportional term damps the
//! path (the integral alone left a 10 s oscillation of ±3 m/s in the unit tests' level-off) and
//! the integral removes the steady error. When a limit binds the integral is recomputed from
//! the reference in force (back-calculation), so it does not wind up.
//!
//! **The α limit.** Every law caps its pitch reference at the attitude that puts α at the limit
//! on the current air path, `θ − α − τ·max(α̇, 0) + α_limit` (the pitch-limit indicator of the
//! recovery procedure, with its 1 s lead on a filtered (0.3 s) rising α): `α_limit` is the
//! stick-shaker α (the α-hold law: the shaker less its margin). The pitch reference stays within
//! −5°..25°.
//!
//! **Gains.** Each law has one or two gains with a stated range ([`Gain`]); a gain outside its
//! range, a non-number or a missing gain is an error naming the spec and the gain.

pub mod alpha;
pub mod altitude;
pub mod gamma;
pub mod zhao_bryson;

#[cfg(test)]
mod tests;

use super::ControllerError;
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext, Observation};
use shearguard_core::sim::actuators::Controls;

/// The laws' specs, for [`super::KNOWN`].
pub const LAW_SPECS: &str = "alpha-hold:MARGIN_DEG (maximum α: α at the stick shaker less MARGIN_DEG, 0..5), gamma:GAMMA_REF_DEG:C (Miele's gamma guidance: γ* = γ_ref − C·F, γ_ref 0..8 deg, C 0..3), sgg:K (simplified gamma guidance: γ* = 0, path gain K 0.2..4 rad/rad), altitude:DH_M[:K_PER_S] (altitude guidance to the warning height + DH_M, −60..150 m; K 0.02..1 1/s, default 0.2), zhao-bryson:VS_MPS[:VMIN_RATIO] (hold the vertical velocity VS_MPS, −4..8 m/s, above VMIN_RATIO × the warning airspeed, 0.7..1, default 0.85)";

/// The proportional gain of the shared path loop, rad of pitch reference per rad of path error.
pub const PATH_KP: f64 = 1.0;
/// The integral gain of the shared path loop, 1/s (pitch-reference rate per path error).
pub const PATH_KI_PER_S: f64 = 0.3;
/// The pitch reference's rate limit, rad/s (2.5°/s, the procedure's normal rotation rate).
pub const PITCH_RATE_LIMIT_RADPS: f64 = 2.5 * std::f64::consts::PI / 180.0;
/// The pitch reference's range, rad (−5°..25°).
pub const PITCH_RANGE_RAD: [f64; 2] = [
    -5.0 * std::f64::consts::PI / 180.0,
    25.0 * std::f64::consts::PI / 180.0,
];
/// The lead on a rising α of the α limit, s (as the procedure's pitch-limit indicator).
pub const ALPHA_LEAD_S: f64 = 1.0;
/// The α-rate filter's time constant, s.
pub const ALPHA_RATE_FILTER_S: f64 = 0.3;

/// One gain of a law: its name in messages and docs, its unit, its range (inclusive) and its
/// default (`None`: it must be given).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gain {
    /// Name (with its unit), e.g. `margin_deg`.
    pub name: &'static str,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// Default, if the gain may be left out.
    pub default: Option<f64>,
}

/// Parse `args` (colon-separated) into the values of `gains`, for the spec `spec`.
///
/// # Errors
/// [`ControllerError::Args`] naming the spec and the gain: missing, not a finite number, outside
/// its range, or too many arguments.
pub fn parse_gains(spec: &str, args: &str, gains: &[Gain]) -> Result<Vec<f64>, ControllerError> {
    let bad = |reason: String| ControllerError::Args {
        spec: spec.to_string(),
        reason,
    };
    let parts: Vec<&str> = if args.is_empty() {
        Vec::new()
    } else {
        args.split(':').collect()
    };
    let usage = gains
        .iter()
        .map(|g| match g.default {
            Some(_) => format!("[:{}]", g.name.to_uppercase()),
            None => format!(":{}", g.name.to_uppercase()),
        })
        .collect::<String>();
    if parts.len() > gains.len() {
        return Err(bad(format!(
            "{} arguments given, at most {} ({usage})",
            parts.len(),
            gains.len()
        )));
    }
    gains
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let Some(s) = parts.get(k) else {
                return g
                    .default
                    .ok_or_else(|| bad(format!("gain `{}` is missing ({usage})", g.name)));
            };
            let v = s
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("gain `{}` = `{s}` is not a number", g.name)))?;
            if !(g.min..=g.max).contains(&v) {
                return Err(bad(format!(
                    "gain `{}` = {v} outside its range {}..{}",
                    g.name, g.min, g.max
                )));
            }
            Ok(v)
        })
        .collect()
}

/// A law: what it commands from the warning on, given the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// Maximum α: α held at the shaker less `margin_rad`.
    AlphaHold(alpha::AlphaHold),
    /// Miele's gamma guidance.
    Gamma(gamma::GammaGuidance),
    /// Miele's simplified gamma guidance.
    SimplifiedGamma(gamma::SimplifiedGamma),
    /// Altitude guidance.
    Altitude(altitude::AltitudeGuidance),
    /// Zhao & Bryson's velocity hold.
    ZhaoBryson(zhao_bryson::ZhaoBryson),
}

/// What a law asks of the path loop at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// A path inclination γ*, rad, flown at the path gain `k_per_s`.
    Gamma {
        /// γ*, rad.
        gamma_rad: f64,
        /// Pitch reference per path error, rad/rad.
        kp: f64,
        /// Pitch-reference rate per path error, 1/s.
        ki_per_s: f64,
    },
    /// Nose up at the rotation rate until the α limit holds the attitude (maximum α).
    MaxAlpha,
}

/// What a law knows at the warning: the height and airspeed then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtWarning {
    /// Height at the warning, m.
    pub height_m: f64,
    /// Airspeed at the warning, m/s.
    pub airspeed_mps: f64,
}

impl Law {
    /// Build the law of `name` from `args`; `None` if `name` is not a law.
    pub fn parse(name: &str, args: &str, spec: &str) -> Option<Result<Self, ControllerError>> {
        Some(match name {
            alpha::NAME => alpha::AlphaHold::parse(spec, args).map(Law::AlphaHold),
            gamma::NAME => gamma::GammaGuidance::parse(spec, args).map(Law::Gamma),
            gamma::SIMPLIFIED_NAME => {
                gamma::SimplifiedGamma::parse(spec, args).map(Law::SimplifiedGamma)
            }
            altitude::NAME => altitude::AltitudeGuidance::parse(spec, args).map(Law::Altitude),
            zhao_bryson::NAME => zhao_bryson::ZhaoBryson::parse(spec, args).map(Law::ZhaoBryson),
            _ => return None,
        })
    }

    /// The margin below the stick shaker of the law's α limit, rad.
    pub fn alpha_margin_rad(&self) -> f64 {
        match self {
            Law::AlphaHold(a) => a.margin_rad,
            _ => 0.0,
        }
    }

    /// The law's target at this step.
    pub fn target(&mut self, o: &Observation, w: &AtWarning, dt_s: f64) -> Target {
        match self {
            Law::AlphaHold(_) => Target::MaxAlpha,
            Law::Gamma(g) => g.target(o, dt_s),
            Law::SimplifiedGamma(g) => g.target(),
            Law::Altitude(a) => a.target(o, w),
            Law::ZhaoBryson(z) => z.target(o, w),
        }
    }

    fn reset(&mut self) {
        if let Law::Gamma(g) = self {
            g.reset();
        }
    }
}

/// The inertial path inclination from the vertical speed and the airspeed, rad.
pub fn path_inclination_rad(o: &Observation) -> f64 {
    (o.vertical_speed_mps / o.airspeed_mps.max(1.0))
        .clamp(-1.0, 1.0)
        .asin()
}

/// A running law: the law, the path loop, the α limit and the attitude loops.
#[derive(Debug, Clone)]
pub struct GuidanceLaw {
    spec: String,
    law: Law,
    gains: LoopGains,
    hold: PitchHold,
    ctx: Option<EpisodeContext>,
    pitch_ref_rad: Option<f64>,
    pitch_integral_rad: Option<f64>,
    at_warning: Option<AtWarning>,
    last_t_s: Option<f64>,
    last_alpha_rad: Option<f64>,
    alpha_rate_radps: f64,
}

impl GuidanceLaw {
    /// The law `law`, named `spec` in tables.
    pub fn new(spec: &str, law: Law) -> Self {
        Self {
            spec: spec.to_string(),
            law,
            gains: LoopGains::default(),
            hold: PitchHold::default(),
            ctx: None,
            pitch_ref_rad: None,
            pitch_integral_rad: None,
            at_warning: None,
            last_t_s: None,
            last_alpha_rad: None,
            alpha_rate_radps: 0.0,
        }
    }

    /// The law.
    pub fn law(&self) -> &Law {
        &self.law
    }
}

/// Build the law controller of `name` from `args`; `None` if `name` is not a law.
pub fn build(
    name: &str,
    args: &str,
    spec: &str,
) -> Option<Result<Box<dyn Controller>, ControllerError>> {
    Law::parse(name, args, spec)
        .map(|r| r.map(|law| Box::new(GuidanceLaw::new(spec, law)) as Box<dyn Controller>))
}

impl Controller for GuidanceLaw {
    fn name(&self) -> String {
        self.spec.clone()
    }

    /// The pitch reference after the last step, rad (`None` before the warning).
    fn pitch_reference_rad(&self) -> Option<f64> {
        self.pitch_ref_rad
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.ctx = Some(ctx.clone());
        self.hold.reset();
        self.law.reset();
        self.pitch_ref_rad = None;
        self.pitch_integral_rad = None;
        self.at_warning = None;
        self.last_t_s = None;
        self.last_alpha_rad = None;
        self.alpha_rate_radps = 0.0;
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        let o = &i.obs;
        let dt = self.last_t_s.map_or(0.0, |t| (o.t_s - t).max(0.0));
        self.last_t_s = Some(o.t_s);
        // α rate, first-order filtered (also before the warning, so it is warm at it).
        if let Some(a0) = self.last_alpha_rad
            && dt > 0.0
        {
            let k = dt / (ALPHA_RATE_FILTER_S + dt);
            self.alpha_rate_radps += k * ((o.alpha_rad - a0) / dt - self.alpha_rate_radps);
        }
        self.last_alpha_rad = Some(o.alpha_rad);
        if i.warning_since_s.is_none() {
            return ctx.trim;
        }
        let w = *self.at_warning.get_or_insert(AtWarning {
            height_m: o.height_m,
            airspeed_mps: o.airspeed_mps,
        });
        let last_ref = *self.pitch_ref_rad.get_or_insert(o.pitch_rad);
        let integral = *self.pitch_integral_rad.get_or_insert(o.pitch_rad);
        let (wanted, integral) = match self.law.target(o, &w, dt) {
            Target::Gamma {
                gamma_rad,
                kp,
                ki_per_s,
            } => {
                let err = gamma_rad - path_inclination_rad(o);
                let integral = integral + ki_per_s * err * dt;
                (integral + kp * err, Some((integral, kp * err)))
            }
            Target::MaxAlpha => (f64::INFINITY, None),
        };
        let step = PITCH_RATE_LIMIT_RADPS * dt;
        let alpha_limit = ctx.stick_shaker_alpha_rad - self.law.alpha_margin_rad();
        let cap =
            o.pitch_rad - o.alpha_rad - ALPHA_LEAD_S * self.alpha_rate_radps.max(0.0) + alpha_limit;
        let theta_ref = wanted
            .clamp(last_ref - step, last_ref + step)
            .min(cap)
            .clamp(PITCH_RANGE_RAD[0], PITCH_RANGE_RAD[1]);
        // Anti-windup by back-calculation: when the rate limit, the α limit or the range binds,
        // the integral is set to what the reference in force implies.
        if let Some((i, p)) = integral {
            self.pitch_integral_rad = Some(if theta_ref == wanted {
                i
            } else {
                theta_ref - p
            });
        }
        self.pitch_ref_rad = Some(theta_ref);
        Controls {
            throttle: ctx.profile.throttle_max,
            elevator_rad: self.hold.elevator_rad(
                &self.gains,
                o,
                theta_ref,
                ctx.trim.elevator_rad,
                &ctx.profile.elevator,
            ),
            aileron_rad: loops::aileron_rad(&self.gains, o, None, &ctx.profile.aileron),
            rudder_rad: loops::rudder_rad(&self.gains, o, &ctx.profile.rudder),
        }
    }
}
