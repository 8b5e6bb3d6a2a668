//! Run-time assurance (the Simplex pattern of ASTM F3269): a monitor that bounds a complex
//! function — any [`Controller`], in practice a learned policy — with a simple recovery function,
//! by default the FAA/Boeing recovery procedure ([`RecoveryProcedure`]); a policy file may name
//! another fixed law as its recovery function in its metadata ([`RECOVERY_KEY`], one of
//! [`RECOVERY_SPECS`]), which belongs to its assurance case as its envelope does. The recovery
//! function runs alongside at every step so that its state (pitch schedule, α-rate filter,
//! pitch-loop integrator) is warm when it takes over. Pure: no I/O.
//!
//! From the windshear warning on, at every control step, in this order:
//!
//! 1. **Envelope.** The observation, in the policy's layout, is checked against the envelope the
//!    policy was trained on ([`Envelope`]). Outside it (any input), control passes to the
//!    recovery function (all four controls). It is handed back only after every input has been
//!    inside the envelope shrunk by `return_margin_fraction` of each range's width on every
//!    side, continuously for `return_dwell_s`: a hysteresis in value and in time, so that an
//!    input at the edge does not chatter.
//! 2. **α protection** (an α limiter on the elevator of the policy; under a recovery
//!    function whose own pitch limit aims at the shaker — the procedure, the laws — only the
//!    stall warning; under the constant-pitch script, which has none, as for the policy). The α over the next second is predicted as
//!    `α̂ = α + T·max(α̇_f, 0)`, `T = horizon_s` = 1 s, `α̇_f` the α rate through a first-order
//!    filter of τ = 0.1 s (`alpha_rate_filter_s`; the 0.3 s of the procedure's pitch-limit
//!    indicator engages too late against a full nose-up elevator: measured 13.8° instead of
//!    11.5° on `approach-low-autopilot`). When `α̂ ≥ α_shaker − margin` (margin
//!    `alpha_margin_rad` = [`ALPHA_MARGIN_DEG`] = 2.5°: reference 10° for the 737's 12.5° shaker)
//!    the limiter engages and the elevator is the **more nose-down** of the one in command and
//!    an α-hold loop's. Elevator positive is trailing edge down, nose down
//!    (Cm_δe = −1.25 < 0 in `aircraft/b737-800.toml`), so "more nose-down" is the larger one.
//!    The α-hold loop, on the reference `α_ref = min(α_shaker − margin, θ_max − (θ − α))`:
//!    `δe = δe₀ + G·(α_ref − α₀) + s·(K_p·(α_L − α_ref) + K_d·α̇_f + K_q·q + K_i·∫(α_L − α_ref))`,
//!    - `α_L = α + w·(α̂ − α)`, a lead on a rising α whose weight `w` fades in with height
//!      from 0 at 150 m to 1 at 450 m ([`ALPHA_HOLD_LEAD_FADE_M`]): high up the elevator
//!      goes nose-down as the prediction nears the reference, not once α has; near the ground,
//!      where the α up to the reference is worth its height, the loop acts on α. Without the
//!      lead a recovery that holds its pitch at low airspeed in a sink (the short period is
//!      slow at half the approach's dynamic pressure) overshot the reference by 5° and
//!      stalled; with it on the paper-train validation draws every monitored controller
//!      survives 1–7 more (`policies/ops/campaigns/val30-lead-*`);
//!    - feed-forward from the last pre-warning state (α₀, δe₀) along the static elevator
//!      gradient `G = −Cm_α/Cm_δe = −0.96` rad/rad;
//!    - gains from the short period at the approach trim (M_δe ≈ −0.68 s⁻², ω_n 0.89 rad/s,
//!      ζ 0.51, see `contract::loops`): `K_p` = 2 raises ω_n to √(0.79 + 0.68·2) ≈ 1.47
//!      rad/s, `K_d` = 2 (on α̇_f) and `K_q` = 1 (on q) bring ζ to about 0.8; `K_i` = 0.5 removes
//!      the steady error left by the feed-forward (thrust moment, model error);
//!    - `s = (V₀/V)²` (1 to 4), the gain schedule for the elevator's moment ∝ dynamic pressure;
//!    - `θ_max` = 22° (`max_pitch_rad`), the attitude of a steady maximum-thrust climb at the
//!      reference α (≈ 10° + 12° of climb gradient at 64 t): above it the α reference comes
//!      down by the excess, because a zoom at held α trades away the airspeed the elevator
//!      needs (without it, a full nose-up policy reached 42° of pitch and stalled at 45 m/s).
//!
//!    **A stall warning always wins**: α ≥ α_shaker engages the limiter in any state, also
//!    under the recovery function. The limiter is released after `alpha_release_s` (1 s)
//!    without binding and with α̂ below the reference. Measured with a policy that holds full
//!    nose-up elevator and maximum thrust from the warning (the bare one stalls on all three):
//!    max α 12.70° on `paper-nominal`, 12.64° on `paper-severe`, 11.51° on
//!    `approach-low-autopilot` — at most 0.20° over the 12.5° shaker, 2.3° below the 15°
//!    stall; the test holds it to the shaker + 0.3°.
//! 3. **Thrust.** While the warning is active below `thrust_rule_height_m` (1,000 ft AGL), the
//!    throttle is never below maximum.
//!
//! [`RtaStats`] counts the interventions (entries into each kind, not steps) and the time under
//! the recovery function. With [`RtaMode::Off`] the wrapped controller's commands pass through
//! untouched (bit-identical to the bare controller; tested).

use super::procedure::RecoveryProcedure;
use crate::format::obs::ObsLayout;
use serde::{Deserialize, Serialize};
use shearguard_core::contract::{
    AssuranceCounts, ControlInput, Controller, EpisodeContext, Observation,
};
use shearguard_core::sim::actuators::Controls;
use shearguard_core::sim::aircraft::SurfaceLimits;

/// The thrust rule's height for a policy file with `metadata`: every height (`f64::INFINITY`)
/// when its training configuration (`train_config`) trained it under the rule at every height
/// (`env.thrust_rule_all_heights`, the operational policies: their throttle output was never
/// flown while the warning was active, so it must not be now), else 1,000 ft.
pub fn thrust_rule_height_of(metadata: &std::collections::BTreeMap<String, String>) -> f64 {
    let all = metadata
        .get("train_config")
        .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
        .and_then(|v| v["env"]["thrust_rule_all_heights"].as_bool())
        .unwrap_or(false);
    if all {
        f64::INFINITY
    } else {
        RtaParams::default().thrust_rule_height_m
    }
}

/// The metadata key saying who commands thrust while the warning is active: `policy` (the
/// network's throttle output was flown in training and is meant to be flown, bare or monitored)
/// or `rule` (the thrust rule overrode the throttle output in training, so the output is not a
/// command: the file is only flown under the run-time assurance monitor, whose thrust rule
/// supplies maximum thrust). Written by the trainer's exporter from the training environment;
/// files exported before the key existed do not carry it (flown as before).
pub const THRUST_AUTHORITY_KEY: &str = "thrust_authority";

/// Who commands thrust in the warning, as a policy file declares it ([`THRUST_AUTHORITY_KEY`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThrustAuthority {
    /// The policy's throttle output.
    Policy,
    /// The monitor's thrust rule (maximum thrust while the warning is active).
    Rule,
}

impl ThrustAuthority {
    /// The metadata value.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Policy => "policy",
            Self::Rule => "rule",
        }
    }

    /// The authority a metadata value names (`policy` or `rule`), if any.
    pub fn parse(value: &str) -> Option<Self> {
        [Self::Policy, Self::Rule]
            .into_iter()
            .find(|a| a.as_str() == value)
    }
}

/// The thrust authority a policy file's `metadata` declares: `Ok(None)` when the key is absent
/// (files exported before it existed).
///
/// # Errors
/// A value other than `policy` or `rule`, as a sentence naming the key.
pub fn thrust_authority_of(
    metadata: &std::collections::BTreeMap<String, String>,
) -> Result<Option<ThrustAuthority>, String> {
    match metadata.get(THRUST_AUTHORITY_KEY) {
        None => Ok(None),
        Some(v) => ThrustAuthority::parse(v).map(Some).ok_or_else(|| {
            format!("metadata `{THRUST_AUTHORITY_KEY}` is `{v}`; expected `policy` or `rule`")
        }),
    }
}

/// The metadata key naming the monitor's recovery function for a policy file: a controller spec
/// of [`RECOVERY_SPECS`] (`procedure`, the default when the key is absent, or one of the expert
/// laws, e.g. `toga-pitch:6`). The recovery function belongs to the policy's assurance case as
/// its envelope does: it is what flies when the policy leaves the states it was trained on.
pub const RECOVERY_KEY: &str = "rta_recovery";

/// The controllers a recovery function may be: fixed, simple laws without learned parts or
/// randomness (the Simplex pattern's "simple, verified" side).
pub const RECOVERY_SPECS: &str = "procedure, toga-pitch:DEG[:RATE_DEGPS], alpha-hold:MARGIN_DEG, gamma:GAMMA_REF_DEG:C, sgg:K, altitude:DH_M[:K_PER_S], zhao-bryson:VS_MPS[:VMIN_RATIO], guided:DEG[:shaker…][:speed-R…]";

/// Each recovery function of [`RECOVERY_SPECS`]: its name, whether it limits its own α at the
/// stick shaker (the procedure's pitch-limit indicator, the laws' α cap; the constant-pitch
/// script has none), and the least value of its first gain as a recovery function (a recovery
/// climbs or holds: pitch ≥ 0°, commanded altitude ≥ the warning height, vertical speed ≥ 0;
/// `None`: the law's own range).
const RECOVERY_FUNCTIONS: [(&str, bool, Option<f64>); 8] = [
    ("procedure", true, None),
    ("toga-pitch", false, Some(0.0)),
    ("alpha-hold", true, None),
    ("gamma", true, None),
    ("sgg", true, None),
    ("altitude", true, Some(0.0)),
    ("zhao-bryson", true, Some(0.0)),
    // `guided` limits its α only with the shaker cap: see `recovery_limits_alpha`.
    ("guided", false, Some(0.0)),
];

/// Whether the recovery function `spec` (one [`recovery_of`] accepted) limits its own α at the
/// stick shaker; under one that does not, the α limiter acts as for the policy.
pub fn recovery_limits_alpha(spec: &str) -> bool {
    let name = spec.split(':').next().unwrap_or("");
    if name == super::guidance_action::GUIDED_NAME {
        let args = spec.split_once(':').map_or("", |(_, a)| a);
        return super::guidance_action::GuidedPitch::parse(args).is_ok_and(|g| g.limits_alpha());
    }
    RECOVERY_FUNCTIONS
        .iter()
        .find(|(n, ..)| *n == name)
        .is_none_or(|(_, limits, _)| *limits)
}

/// The recovery spec a policy file's `metadata` declares ([`RECOVERY_KEY`]): `Ok(None)` when
/// absent (the procedure).
///
/// # Errors
/// A spec whose controller is not one of [`RECOVERY_SPECS`], or whose first gain would have the
/// recovery descend (a negative pitch, altitude offset or vertical speed), as a sentence naming
/// the key.
pub fn recovery_of(
    metadata: &std::collections::BTreeMap<String, String>,
) -> Result<Option<&str>, String> {
    let Some(v) = metadata.get(RECOVERY_KEY) else {
        return Ok(None);
    };
    let mut parts = v.split(':');
    let name = parts.next().unwrap_or("");
    let Some((_, _, least)) = RECOVERY_FUNCTIONS.iter().find(|(n, ..)| *n == name) else {
        return Err(format!(
            "metadata `{RECOVERY_KEY}` is `{v}`; expected one of {RECOVERY_SPECS}"
        ));
    };
    if let (Some(least), Some(first)) = (least, parts.next())
        && first.trim().parse::<f64>().is_ok_and(|g| g < *least)
    {
        return Err(format!(
            "metadata `{RECOVERY_KEY}` is `{v}`: a recovery function climbs or holds, so its \
             first gain is at least {least}"
        ));
    }
    Ok(Some(v.as_str()))
}

/// The metadata key of a policy file's training envelope: a JSON array of `[low, high]` per
/// observation input, in the file's observation layout (SI, as the layout's units).
pub const ENVELOPE_KEY: &str = "observation_envelope";

/// How many standard deviations of the training normalisation the fallback envelope spans on
/// each side of the mean, for policy files without [`ENVELOPE_KEY`].
pub const FALLBACK_SIGMAS: f64 = 5.0;

/// Per-input ranges of the observation a policy was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// The observation layout the ranges are in.
    pub layout: ObsLayout,
    /// Lower bounds, one per input.
    pub low: Vec<f64>,
    /// Upper bounds.
    pub high: Vec<f64>,
    /// Where the ranges come from (for STATUSTEXT and logs).
    pub source: String,
}

/// An envelope that cannot be built.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum EnvelopeError {
    /// Bad metadata.
    #[error("{field}: {reason}")]
    Invalid {
        /// The metadata field.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl Envelope {
    /// From explicit ranges.
    ///
    /// # Errors
    /// Wrong length, or a range with low > high or a NaN.
    pub fn new(
        layout: ObsLayout,
        low: Vec<f64>,
        high: Vec<f64>,
        source: &str,
    ) -> Result<Self, EnvelopeError> {
        let bad = |reason: String| EnvelopeError::Invalid {
            field: ENVELOPE_KEY.into(),
            reason,
        };
        if low.len() != layout.len() || high.len() != layout.len() {
            return Err(bad(format!(
                "{} ranges for the {} inputs of the `{}` layout",
                low.len().min(high.len()),
                layout.len(),
                layout.name()
            )));
        }
        for (i, (l, h)) in low.iter().zip(&high).enumerate() {
            if l.is_nan() || h.is_nan() || l > h {
                return Err(bad(format!(
                    "input {i} (`{}`): range [{l}, {h}]",
                    layout.fields()[i].name
                )));
            }
        }
        Ok(Self {
            layout,
            low,
            high,
            source: source.into(),
        })
    }

    /// The fallback for policy files that declare no envelope: the training normalisation's
    /// mean ± [`FALLBACK_SIGMAS`]·σ per input (the statistics are inside every policy graph).
    ///
    /// # Errors
    /// Wrong lengths or a negative variance.
    pub fn from_normalisation(
        layout: ObsLayout,
        mean: &[f32],
        var: &[f32],
    ) -> Result<Self, EnvelopeError> {
        if var.iter().any(|v| *v < 0.0) {
            return Err(EnvelopeError::Invalid {
                field: "obs_var".into(),
                reason: "negative variance".into(),
            });
        }
        let sd = |v: f32| FALLBACK_SIGMAS * f64::from(v).sqrt();
        Self::new(
            layout,
            mean.iter()
                .zip(var)
                .map(|(m, v)| f64::from(*m) - sd(*v))
                .collect(),
            mean.iter()
                .zip(var)
                .map(|(m, v)| f64::from(*m) + sd(*v))
                .collect(),
            "normalisation mean ± 5σ (no declared envelope)",
        )
    }

    /// The envelope declared in a policy file's metadata under [`ENVELOPE_KEY`], if any.
    ///
    /// # Errors
    /// A declared envelope that does not parse or fit the layout.
    pub fn from_metadata(
        layout: ObsLayout,
        metadata: &std::collections::BTreeMap<String, String>,
    ) -> Result<Option<Self>, EnvelopeError> {
        let Some(text) = metadata.get(ENVELOPE_KEY) else {
            return Ok(None);
        };
        let ranges: Vec<[f64; 2]> =
            serde_json::from_str(text).map_err(|e| EnvelopeError::Invalid {
                field: ENVELOPE_KEY.into(),
                reason: e.to_string(),
            })?;
        let source = match metadata
            .get(ENVELOPE_DERIVATION_KEY)
            .and_then(|d| serde_json::from_str::<EnvelopeDerivation>(d).ok())
        {
            Some(d) => format!(
                "declared training envelope (quantiles {}–{} % + {} % margin over {} observations, clamped to physical limits)",
                100.0 * d.rule.quantiles[0],
                100.0 * d.rule.quantiles[1],
                100.0 * d.rule.margin_fraction,
                d.samples
            ),
            None => "declared training envelope".to_string(),
        };
        Self::new(
            layout,
            ranges.iter().map(|r| r[0]).collect(),
            ranges.iter().map(|r| r[1]).collect(),
            &source,
        )
        .map(Some)
    }

    /// The metadata value of this envelope (for [`ENVELOPE_KEY`]).
    pub fn to_metadata(&self) -> String {
        let r: Vec<[f64; 2]> = self
            .low
            .iter()
            .zip(&self.high)
            .map(|(l, h)| [*l, *h])
            .collect();
        serde_json::to_string(&r).expect("finite ranges serialise")
    }

    /// The first input outside the envelope shrunk by `fraction` of each range's width on each
    /// side (0: the envelope itself), if any. NaN is outside.
    pub fn first_outside(&self, x: &[f32], fraction: f64) -> Option<usize> {
        x.iter().enumerate().position(|(i, v)| {
            let m = fraction * (self.high[i] - self.low[i]);
            let v = f64::from(*v);
            !(v >= self.low[i] + m && v <= self.high[i] - m)
        })
    }
}

/// The metadata key of how a policy file's [`ENVELOPE_KEY`] was derived: the JSON of an
/// [`EnvelopeDerivation`].
pub const ENVELOPE_DERIVATION_KEY: &str = "observation_envelope_derivation";

/// The 737-800's maximum operating speed V_MO, 340 kt, m/s: the airspeed envelope's ceiling.
pub const VMO_MPS: f64 = 340.0 * 1852.0 / 3600.0;

/// The airspeed envelope's floor, m/s (87 kt): 0.72 of the 120 kt V_SR of the landing
/// configuration at the scenarios' mass, so "stall-ish": below it no policy state is trusted.
pub const AIRSPEED_FLOOR_MPS: f64 = 45.0;

/// The widest range an envelope may allow for an observation field, whatever the data: the
/// physical (or, for attitude, the upset) limits of the quantity. `None`: unbounded on that side.
///
/// - airspeed: [`AIRSPEED_FLOOR_MPS`] to [`VMO_MPS`];
/// - height: the ground (0 m) up;
/// - pitch: −10° to +25°, bank ±45°: the attitude limits beyond which the Airplane Upset
///   Recovery Training Aid calls the airplane upset;
/// - heading deviation ±180° (wrapped), α −10° to the 15° stall α, β ±20°;
/// - throttle 0 to 1; the rest (rates, surfaces, F-factor) only by the data.
pub fn physical_limits(field: &str) -> [Option<f64>; 2] {
    let d = f64::to_radians;
    match field {
        "airspeed_mps" => [Some(AIRSPEED_FLOOR_MPS), Some(VMO_MPS)],
        "height_m" => [Some(0.0), None],
        "pitch_rad" => [Some(d(-10.0)), Some(d(25.0))],
        "roll_rad" => [Some(d(-45.0)), Some(d(45.0))],
        "yaw_deviation_rad" => [Some(-std::f64::consts::PI), Some(std::f64::consts::PI)],
        "alpha_rad" => [Some(d(-10.0)), Some(d(15.0))],
        "beta_rad" => [Some(d(-20.0)), Some(d(20.0))],
        "throttle" => [Some(0.0), Some(1.0)],
        _ => [None, None],
    }
}

/// [`physical_limits`] of every field of `layout`, the surface and throttle positions bounded
/// by the policy's action bounds when given (`low`, `high` in [`ACTION_FIELDS`] order: throttle,
/// elevator, rudder, aileron).
///
/// [`ACTION_FIELDS`]: crate::format::obs::ACTION_FIELDS
pub fn physical_limits_of(
    layout: ObsLayout,
    actions: Option<([f32; 4], [f32; 4])>,
) -> Vec<[Option<f64>; 2]> {
    layout
        .fields()
        .iter()
        .map(|f| {
            let mut lim = physical_limits(f.name);
            let k = crate::format::obs::ACTION_FIELDS
                .iter()
                .position(|a| a.name == f.name);
            if let (Some((lo, hi)), Some(k)) = (actions, k) {
                let (l, h) = (f64::from(lo[k]), f64::from(hi[k]));
                lim[0] = Some(lim[0].map_or(l, |v| v.max(l)));
                lim[1] = Some(lim[1].map_or(h, |v| v.min(h)));
            }
            lim
        })
        .collect()
}

/// The smallest margin an envelope adds on each side of a field's quantile range, by unit (a
/// field the data hold constant, e.g. the throttle under the thrust rule, still gets room for
/// sensor noise): 1 m/s, 5 m, 2°, 1°/s, 0.5 m/s², 0.05 for a dimensionless field.
pub fn min_margin(unit: &str) -> f64 {
    match unit {
        "m/s" => 1.0,
        "m" => 5.0,
        "rad" => 2f64.to_radians(),
        "rad/s" => 1f64.to_radians(),
        "m/s^2" => 0.5,
        _ => 0.05,
    }
}

/// How an envelope is derived from the observations a policy acted on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeRule {
    /// The lower and upper quantiles of each field (0.001, 0.999: the 0.1 % and 99.9 %).
    pub quantiles: [f64; 2],
    /// The margin added on each side, as a fraction of the quantile range (0.1), at least
    /// [`min_margin`] of the field's unit.
    pub margin_fraction: f64,
}

impl Default for EnvelopeRule {
    fn default() -> Self {
        Self {
            quantiles: [0.001, 0.999],
            margin_fraction: 0.1,
        }
    }
}

/// How one envelope was derived (written beside it, under [`ENVELOPE_DERIVATION_KEY`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeDerivation {
    /// The method in words.
    pub method: String,
    /// The rule.
    pub rule: EnvelopeRule,
    /// Observations (rows) the quantiles are over.
    pub samples: usize,
    /// Per field: the quantile range of the data.
    pub quantile_ranges: Vec<[f64; 2]>,
    /// Per field: the physical limits it was clamped to ([`physical_limits`]).
    pub physical_limits: Vec<[Option<f64>; 2]>,
    /// The fields whose range a physical limit cut.
    pub clamped: Vec<String>,
    /// Where the observations come from (policy, draws, seeds, environment), filled by the
    /// caller.
    pub source: String,
    /// The git revision of the tree that derived it.
    pub git_revision: String,
}

impl Envelope {
    /// Derive the envelope from `rows` (row-major observations in `layout`, the states a policy
    /// acted on): per field the `rule`'s quantile range, widened on each side by
    /// `margin_fraction` of its width (at least [`min_margin`]), then clamped to
    /// `limits` (one per field: [`physical_limits_of`]). Non-finite values are left out of the
    /// quantiles.
    ///
    /// # Errors
    /// No rows, a field without a finite value, a bad rule, limits of the wrong length, or a
    /// field whose data lie wholly outside its physical limits.
    pub fn derive(
        layout: ObsLayout,
        rows: &[f32],
        rule: &EnvelopeRule,
        limits: &[[Option<f64>; 2]],
        source: &str,
    ) -> Result<(Self, EnvelopeDerivation), EnvelopeError> {
        let bad = |reason: String| EnvelopeError::Invalid {
            field: ENVELOPE_KEY.into(),
            reason,
        };
        let [q_lo, q_hi] = rule.quantiles;
        if !(0.0..=1.0).contains(&q_lo) || !(q_lo..=1.0).contains(&q_hi) {
            return Err(bad(format!("quantiles {:?}", rule.quantiles)));
        }
        if !(rule.margin_fraction >= 0.0 && rule.margin_fraction.is_finite()) {
            return Err(bad(format!("margin fraction {}", rule.margin_fraction)));
        }
        let n = layout.len();
        if limits.len() != n {
            return Err(bad(format!("{} limits for {n} inputs", limits.len())));
        }
        if rows.is_empty() || !rows.len().is_multiple_of(n) {
            return Err(bad(format!(
                "{} values are not whole rows of the {n} inputs of `{}`",
                rows.len(),
                layout.name()
            )));
        }
        let (mut low, mut high, mut qr, mut lims, mut clamped) =
            (vec![], vec![], vec![], vec![], vec![]);
        for (i, field) in layout.fields().iter().enumerate() {
            let mut col: Vec<f64> = rows
                .chunks_exact(n)
                .map(|r| f64::from(r[i]))
                .filter(|v| v.is_finite())
                .collect();
            if col.is_empty() {
                return Err(bad(format!("`{}`: no finite value", field.name)));
            }
            col.sort_by(f64::total_cmp);
            let (a, b) = (
                shearguard_core::stats::quantile(&col, q_lo),
                shearguard_core::stats::quantile(&col, q_hi),
            );
            let m = (rule.margin_fraction * (b - a)).max(min_margin(field.unit));
            let lim = limits[i];
            let (lo, hi) = (
                (a - m).max(lim[0].unwrap_or(f64::NEG_INFINITY)),
                (b + m).min(lim[1].unwrap_or(f64::INFINITY)),
            );
            if lo >= hi {
                return Err(bad(format!(
                    "`{}`: the data [{a}, {b}] lie outside the physical limits {lim:?}",
                    field.name
                )));
            }
            if lo > a - m || hi < b + m {
                clamped.push(field.name.to_string());
            }
            low.push(lo);
            high.push(hi);
            qr.push([a, b]);
            lims.push(lim);
        }
        let [p_lo, p_hi] = rule.quantiles.map(|q| 100.0 * q);
        let method = format!(
            "per field the {p_lo}–{p_hi} % quantiles of the observations, widened on each side by {} % of that range (at least 1 m/s, 5 m, 2°, 1°/s, 0.5 m/s², 0.05), clamped to the physical limits",
            100.0 * rule.margin_fraction
        );
        let env = Self::new(layout, low, high, &format!("derived envelope ({method})"))?;
        Ok((
            env,
            EnvelopeDerivation {
                method,
                rule: *rule,
                samples: rows.len() / n,
                quantile_ranges: qr,
                physical_limits: lims,
                clamped,
                source: source.to_string(),
                git_revision: shearguard_core::host::GIT_REVISION.to_string(),
            },
        ))
    }

    /// Write this envelope and its derivation into policy-file metadata (replacing both keys).
    pub fn stamp(
        &self,
        derivation: &EnvelopeDerivation,
        metadata: &mut std::collections::BTreeMap<String, String>,
    ) {
        metadata.insert(ENVELOPE_KEY.to_string(), self.to_metadata());
        metadata.insert(
            ENVELOPE_DERIVATION_KEY.to_string(),
            serde_json::to_string(derivation).expect("a derivation serialises"),
        );
    }
}

/// The heights over which the α-hold loop's lead on a rising α fades in, m: none at or below
/// 150 m, all of it at or above 450 m (the speed protection's schedule,
/// `guidance:…:speed-0.9@150-450`; see [`RtaParams::alpha_hold_lead_fade_m`]).
pub const ALPHA_HOLD_LEAD_FADE_M: [f64; 2] = [150.0, 450.0];

/// The default α margin below the stick shaker, degrees.
pub const ALPHA_MARGIN_DEG: f64 = 2.5;

/// Whether the monitor acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RtaMode {
    /// The monitor bounds the policy.
    #[default]
    On,
    /// The bare policy (for measuring it).
    Off,
}

impl RtaMode {
    /// Parse `on` / `off`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "on" => Some(Self::On),
            "off" => Some(Self::Off),
            _ => None,
        }
    }
}

/// The monitor's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RtaParams {
    /// The α limiter engages when the predicted α reaches the stick shaker less this margin,
    /// and then holds α at that reference, rad.
    pub alpha_margin_rad: f64,
    /// The α-hold loop: elevator per α error, rad/rad (positive: α above the reference →
    /// nose down).
    pub alpha_hold_p: f64,
    /// … per filtered α rate, rad/(rad/s).
    pub alpha_hold_d: f64,
    /// … per pitch rate, rad/(rad/s) (short-period damping).
    pub alpha_hold_q: f64,
    /// … per integrated α error, rad/(rad s).
    pub alpha_hold_i: f64,
    /// Integrator clamp, rad s.
    pub alpha_hold_i_limit: f64,
    /// The steady elevator gradient, rad of elevator per rad of α (`−Cm_α/Cm_δe`, negative:
    /// more α needs more nose-up elevator), for the feed-forward from the pre-warning state.
    pub elevator_per_alpha: f64,
    /// The pitch-attitude ceiling of the limiter, rad (22°, a steady maximum-thrust climb at
    /// the reference α): above it the α reference comes down by the excess.
    pub max_pitch_rad: f64,
    /// The limiter is released after it has not bound for this long with the predicted α
    /// below the reference, s.
    pub alpha_release_s: f64,
    /// Prediction horizon, s (1 s).
    pub horizon_s: f64,
    /// The α-hold loop's lead: its error is `α + w·(α̂ − α) − α_ref`, a lead on a rising α,
    /// with the weight `w` fading in with height from LO to HI m (`[LO, HI]`: 0 at or below LO,
    /// 1 at or above HI): high up the elevator starts nose-down as the prediction nears the
    /// reference, near the ground, where the α up to the reference is worth its height, as
    /// α does. `None`: no lead (the loop on α alone, the monitor before 2026-12-25).
    pub alpha_hold_lead_fade_m: Option<[f64; 2]>,
    /// Time constant of the α-rate filter, s.
    pub alpha_rate_filter_s: f64,
    /// Below this height, while the warning is active, the throttle is at maximum, m
    /// (1,000 ft).
    pub thrust_rule_height_m: f64,
    /// Hand back only inside the envelope shrunk by this fraction of each range's width.
    pub return_margin_fraction: f64,
    /// … continuously for this long, s.
    pub return_dwell_s: f64,
}

impl Default for RtaParams {
    fn default() -> Self {
        Self {
            alpha_margin_rad: ALPHA_MARGIN_DEG.to_radians(),
            alpha_hold_p: 2.0,
            alpha_hold_d: 2.0,
            alpha_hold_q: 1.0,
            alpha_hold_i: 0.5,
            alpha_hold_i_limit: 1.0,
            elevator_per_alpha: -0.96,
            alpha_release_s: 1.0,
            max_pitch_rad: 22f64.to_radians(),
            horizon_s: 1.0,
            alpha_hold_lead_fade_m: Some(ALPHA_HOLD_LEAD_FADE_M),
            alpha_rate_filter_s: 0.1,
            thrust_rule_height_m: shearguard_core::units::ft_to_m(1000.0),
            return_margin_fraction: 0.05,
            return_dwell_s: 2.0,
        }
    }
}

/// What the monitor did in an episode.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RtaStats {
    /// Hand-overs to the recovery function (envelope exits).
    pub handovers: u32,
    /// Hand-backs to the policy.
    pub handbacks: u32,
    /// Entries into the α protection (stall warning or predicted α), counted once per
    /// contiguous run of limited steps.
    pub alpha_interventions: u32,
    /// Entries into the thrust rule (throttle raised to maximum), once per contiguous run.
    pub thrust_interventions: u32,
    /// Time under the recovery function (all controls), s.
    pub recovery_time_s: f64,
    /// Time with the elevator limited by the α protection (the policy in command, or a recovery
    /// function without an α limit of its own), s.
    pub alpha_limited_time_s: f64,
    /// Time with the throttle raised by the thrust rule, s.
    pub thrust_raised_time_s: f64,
}

impl From<RtaStats> for AssuranceCounts {
    fn from(s: RtaStats) -> Self {
        Self {
            interventions: s.interventions(),
            recovery_time_s: s.recovery_time_s,
            alpha_limited_time_s: s.alpha_limited_time_s,
            thrust_raised_time_s: s.thrust_raised_time_s,
        }
    }
}

impl RtaStats {
    /// All interventions: hand-overs, α and thrust.
    pub fn interventions(&self) -> u32 {
        self.handovers + self.alpha_interventions + self.thrust_interventions
    }
}

/// What the monitor decided at the last step (for STATUSTEXT and logs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtaStep {
    /// The recovery function has all controls.
    pub under_recovery: bool,
    /// This step handed over (with the input index that left the envelope).
    pub handed_over: Option<usize>,
    /// This step handed back.
    pub handed_back: bool,
    /// The α limiter is engaged (its elevator bounds the one in command).
    pub alpha_engaged: bool,
    /// The elevator was limited (the limiter's was more nose-down).
    pub alpha_limited: bool,
    /// The throttle was raised.
    pub thrust_raised: bool,
}

/// A controller bounded by a recovery function (the procedure unless
/// [`with_recovery`](Rta::with_recovery)).
pub struct Rta {
    inner: Box<dyn Controller>,
    recovery: Box<dyn Controller>,
    /// The recovery function limits its own α at the stick shaker (the procedure's pitch-limit
    /// indicator, the laws' α cap): under it the α limiter acts only on a stall warning.
    recovery_limits_alpha: bool,
    envelope: Option<Envelope>,
    /// Settings.
    pub params: RtaParams,
    mode: RtaMode,
    label: Option<String>,
    ctx: Option<EpisodeContext>,
    obs: Vec<f32>,
    last_t_s: Option<f64>,
    last_alpha_rad: Option<f64>,
    /// The pitch attitude at the last step, rad.
    last_pitch_rad: Option<f64>,
    alpha_rate_radps: f64,
    under_recovery: bool,
    inside_since_s: Option<f64>,
    /// The α, elevator and airspeed of the last step before the warning (the feed-forward's
    /// base and the gain schedule's reference).
    pre_warning: Option<(f64, f64, f64)>,
    alpha_hold: AlphaHold,
    last: RtaStep,
    stats: RtaStats,
}

/// The α-hold loop's state.
#[derive(Debug, Clone, Copy, Default)]
struct AlphaHold {
    engaged: bool,
    integral: f64,
    /// Since when the limiter has not bound with the predicted α below the reference.
    quiet_since_s: Option<f64>,
}

impl std::fmt::Debug for Rta {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rta")
            .field("inner", &self.inner.name())
            .field("recovery", &self.recovery.name())
            .field("mode", &self.mode)
            .field("envelope", &self.envelope)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Rta {
    /// Bound `inner` (without an envelope: α protection and the thrust rule only, unless
    /// [`with_envelope`](Self::with_envelope)).
    pub fn new(inner: Box<dyn Controller>, mode: RtaMode) -> Self {
        Self {
            inner,
            recovery: Box::new(RecoveryProcedure::default()),
            recovery_limits_alpha: true,
            params: RtaParams::default(),
            envelope: None,
            mode,
            label: None,
            ctx: None,
            obs: Vec::new(),
            last_t_s: None,
            last_alpha_rad: None,
            last_pitch_rad: None,
            alpha_rate_radps: 0.0,
            under_recovery: false,
            inside_since_s: None,
            pre_warning: None,
            alpha_hold: AlphaHold::default(),
            last: RtaStep::default(),
            stats: RtaStats::default(),
        }
    }

    /// Name the monitored controller `label` (the spec it was built from).
    pub fn named(mut self, label: &str) -> Self {
        self.label = Some(label.to_string());
        self
    }

    /// The thrust rule below `height_m` (`f64::INFINITY`: at every height while the warning is
    /// active, as a policy trained under that rule declares; see [`thrust_rule_height_of`]).
    pub fn with_thrust_rule_height(mut self, height_m: f64) -> Self {
        self.params.thrust_rule_height_m = height_m;
        self
    }

    /// Hand over to `recovery` (named `spec`) instead of the procedure. `limits_alpha`: it
    /// limits its own α at the stick shaker (the laws do; the constant-pitch script does not,
    /// and under it the α limiter then acts as for the policy).
    pub fn with_recovery(mut self, recovery: Box<dyn Controller>, limits_alpha: bool) -> Self {
        self.recovery = recovery;
        self.recovery_limits_alpha = limits_alpha;
        self
    }

    /// The recovery function's name.
    pub fn recovery_name(&self) -> String {
        self.recovery.name()
    }

    /// Check the observation against `envelope`.
    pub fn with_envelope(mut self, envelope: Envelope) -> Self {
        self.obs = vec![0.0; envelope.layout.len()];
        self.envelope = Some(envelope);
        self
    }

    /// The episode's counts so far.
    pub fn stats(&self) -> RtaStats {
        self.stats
    }

    /// What the last step decided.
    pub fn last_step(&self) -> RtaStep {
        self.last
    }

    /// Below this height the thrust rule holds maximum thrust in the warning, m (infinite:
    /// at every height).
    pub fn thrust_rule_height_m(&self) -> f64 {
        self.params.thrust_rule_height_m
    }

    /// The envelope in use.
    pub fn envelope(&self) -> Option<&Envelope> {
        self.envelope.as_ref()
    }

    /// The α limiter's elevator for this step, rad, or `None` while it is not engaged. Engages
    /// when the predicted α reaches the reference `α_shaker − margin` (for the policy) or α
    /// reaches the shaker (always, also under the recovery function); released after
    /// `alpha_release_s` without binding with the predicted α below the reference.
    fn alpha_limiter_rad(
        &mut self,
        o: &Observation,
        shaker: f64,
        trim_elevator_rad: f64,
        limits: SurfaceLimits,
        dt: f64,
    ) -> Option<f64> {
        let p = &self.params;
        let reference = shaker - p.alpha_margin_rad;
        let predicted = self.predicted_alpha_rad().unwrap_or(o.alpha_rad);
        let warn = o.alpha_rad >= shaker;
        let own_limit = self.under_recovery && self.recovery_limits_alpha;
        let trigger = warn || (!own_limit && predicted >= reference);
        let h = &mut self.alpha_hold;
        if trigger && !h.engaged {
            h.engaged = true;
            h.integral = 0.0;
            h.quiet_since_s = None;
        }
        if !h.engaged {
            return None;
        }
        // Feed-forward: the elevator that holds the reference α in steady flight, from the
        // last pre-warning state (or the trim) along the static elevator gradient.
        let (alpha0, elevator0, v0) =
            self.pre_warning
                .unwrap_or((o.alpha_rad, trim_elevator_rad, o.airspeed_mps));
        // The reference: the shaker less the margin, lowered so that the pitch attitude on the
        // current air path stays at or below the ceiling (no zoom that trades away the airspeed
        // the elevator needs).
        let reference = reference.min(p.max_pitch_rad - (o.pitch_rad - o.alpha_rad));
        let ff = elevator0 + p.elevator_per_alpha * (reference - alpha0);
        // Gain schedule: the elevator's pitching moment scales with the dynamic pressure, so the
        // loop gains scale with (V₀/V)², V₀ the pre-warning airspeed (capped at 4: half speed).
        let schedule = (v0 / o.airspeed_mps.max(1.0)).powi(2).clamp(1.0, 4.0);
        let lead = p.alpha_hold_lead_fade_m.map_or(0.0, |fade| {
            crate::format::obs::fade_weight(Some(fade), o.height_m)
        });
        let err = o.alpha_rad + lead * (predicted - o.alpha_rad) - reference;
        let raw = ff
            + schedule
                * (p.alpha_hold_p * err
                    + p.alpha_hold_d * self.alpha_rate_radps
                    + p.alpha_hold_q * o.rates_body_radps[1]);
        let ki = schedule * p.alpha_hold_i;
        let cmd = raw + ki * h.integral;
        // Integrate only while the command is not saturated in the error's direction.
        let saturated =
            (cmd >= limits.max_rad && err > 0.0) || (cmd <= limits.min_rad && err < 0.0);
        if !saturated {
            h.integral = (h.integral + err * dt).clamp(-p.alpha_hold_i_limit, p.alpha_hold_i_limit);
        }
        Some(limits.clip(raw + ki * h.integral))
    }

    /// The predicted α over the horizon after the last step, rad (`α + T·max(α̇_f, 0)`).
    pub fn predicted_alpha_rad(&self) -> Option<f64> {
        self.last_alpha_rad
            .map(|a| a + self.params.horizon_s * self.alpha_rate_radps.max(0.0))
    }
}

impl Controller for Rta {
    fn name(&self) -> String {
        match (self.mode, &self.label) {
            (RtaMode::On, Some(l)) => l.clone(),
            (RtaMode::On, None) => format!("{}+rta", self.inner.name()),
            (RtaMode::Off, _) => self.inner.name(),
        }
    }

    fn assurance(&self) -> Option<AssuranceCounts> {
        (self.mode == RtaMode::On).then(|| self.stats.into())
    }

    /// The pitch reference of the controller in command (the recovery function after a
    /// hand-over), capped while the α protection is engaged at the attitude that puts the
    /// predicted α at its reference on the current air path (`θ − α̂ + α_shaker − margin`, as
    /// the limiter's own reference, within the pitch ceiling): an autopilot flying this
    /// attitude gets the α protection the elevator would have had.
    fn pitch_reference_rad(&self) -> Option<f64> {
        if self.mode == RtaMode::Off {
            return self.inner.pitch_reference_rad();
        }
        let active = if self.under_recovery {
            self.recovery.pitch_reference_rad()
        } else {
            self.inner.pitch_reference_rad()
        }?;
        match (
            self.alpha_hold.engaged,
            self.last_pitch_rad,
            self.predicted_alpha_rad(),
            &self.ctx,
        ) {
            (true, Some(theta), Some(alpha), Some(ctx)) => {
                let reference = ctx.stick_shaker_alpha_rad - self.params.alpha_margin_rad;
                Some(
                    active
                        .min(theta - alpha + reference)
                        .min(self.params.max_pitch_rad),
                )
            }
            _ => Some(active),
        }
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.inner.reset(ctx);
        self.recovery.reset(ctx);
        self.ctx = Some(ctx.clone());
        self.last_t_s = None;
        self.last_alpha_rad = None;
        self.last_pitch_rad = None;
        self.alpha_rate_radps = 0.0;
        self.under_recovery = false;
        self.inside_since_s = None;
        self.pre_warning = None;
        self.alpha_hold = AlphaHold::default();
        self.last = RtaStep::default();
        self.stats = RtaStats::default();
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let policy = self.inner.command(i);
        if self.mode == RtaMode::Off {
            return policy;
        }
        let recovery = self.recovery.command(i);
        let ctx = self.ctx.as_ref().expect("reset before command");
        let o = &i.obs;
        let dt = self.last_t_s.map_or(0.0, |t| (o.t_s - t).max(0.0));
        self.last_t_s = Some(o.t_s);
        if let Some(a0) = self.last_alpha_rad
            && dt > 0.0
        {
            let k = dt / (self.params.alpha_rate_filter_s + dt);
            self.alpha_rate_radps += k * ((o.alpha_rad - a0) / dt - self.alpha_rate_radps);
        }
        self.last_alpha_rad = Some(o.alpha_rad);
        self.last_pitch_rad = Some(o.pitch_rad);
        let was = self.last;
        let mut step = RtaStep::default();
        if i.warning_since_s.is_none() {
            self.pre_warning = Some((o.alpha_rad, o.elevator_rad, o.airspeed_mps));
            self.last = step;
            return policy;
        }
        // 1. Envelope, with hysteresis.
        if let Some(env) = &self.envelope {
            env.layout.write(o, ctx.initial_heading_rad, &mut self.obs);
            if !self.under_recovery {
                if let Some(k) = env.first_outside(&self.obs, 0.0) {
                    self.under_recovery = true;
                    self.inside_since_s = None;
                    self.stats.handovers += 1;
                    step.handed_over = Some(k);
                }
            } else if env
                .first_outside(&self.obs, self.params.return_margin_fraction)
                .is_none()
            {
                let since = *self.inside_since_s.get_or_insert(o.t_s);
                if o.t_s - since >= self.params.return_dwell_s - 1e-9 {
                    self.under_recovery = false;
                    self.inside_since_s = None;
                    self.stats.handbacks += 1;
                    step.handed_back = true;
                }
            } else {
                self.inside_since_s = None;
            }
        }
        let period = ctx.control_period_s;
        let mut out = if self.under_recovery {
            step.under_recovery = true;
            self.stats.recovery_time_s += period;
            recovery
        } else {
            policy
        };
        // 2. Stall warning and α protection (elevator positive = nose down).
        let (shaker, trim_elevator_rad, limits, throttle_max) = (
            ctx.stick_shaker_alpha_rad,
            ctx.trim.elevator_rad,
            ctx.profile.elevator,
            ctx.profile.throttle_max,
        );
        let limiter = self.alpha_limiter_rad(o, shaker, trim_elevator_rad, limits, dt);
        if let Some(limit) = limiter
            && limit > out.elevator_rad
        {
            out.elevator_rad = limit;
            step.alpha_limited = true;
            self.stats.alpha_limited_time_s += period;
            if !was.alpha_limited {
                self.stats.alpha_interventions += 1;
            }
        }
        if self.alpha_hold.engaged {
            let reference = shaker - self.params.alpha_margin_rad;
            let predicted = self.predicted_alpha_rad().unwrap_or(o.alpha_rad);
            if step.alpha_limited || predicted >= reference {
                self.alpha_hold.quiet_since_s = None;
            } else {
                let since = *self.alpha_hold.quiet_since_s.get_or_insert(o.t_s);
                if o.t_s - since >= self.params.alpha_release_s - 1e-9 {
                    self.alpha_hold = AlphaHold::default();
                }
            }
        }
        step.alpha_engaged = self.alpha_hold.engaged;
        // 3. Thrust: never below maximum inside the warning below 1,000 ft.
        if o.height_m < self.params.thrust_rule_height_m && out.throttle < throttle_max {
            out.throttle = throttle_max;
            step.thrust_raised = true;
            self.stats.thrust_raised_time_s += period;
            if !was.thrust_raised {
                self.stats.thrust_interventions += 1;
            }
        }
        self.last = step;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::scripted::{Script, ScriptedController};
    use crate::episode::{WarningMode, fly};

    /// A policy that commands fixed controls from the warning.
    struct Fixed {
        c: Controls,
        trim: Option<Controls>,
    }

    impl Controller for Fixed {
        fn name(&self) -> String {
            "fixed".into()
        }
        fn reset(&mut self, ctx: &EpisodeContext) {
            self.trim = Some(ctx.trim);
        }
        fn command(&mut self, i: &ControlInput) -> Controls {
            if i.warning_since_s.is_none() {
                self.trim.expect("reset")
            } else {
                self.c
            }
        }
    }

    fn base_obs(
        sc: &shearguard_core::scenario::Scenario,
    ) -> shearguard_core::contract::Observation {
        let wind = sc.wind_field(None);
        shearguard_core::contract::Observation::from_snapshot(&sc.simulator(&wind).snapshot(&wind))
    }

    fn pitch_up_policy(sc: &shearguard_core::scenario::Scenario) -> Box<dyn Controller> {
        let p = &sc.aircraft.profile;
        Box::new(Fixed {
            c: Controls {
                throttle: p.throttle_max,
                elevator_rad: p.elevator.min_rad,
                aileron_rad: 0.0,
                rudder_rad: 0.0,
            },
            trim: None,
        })
    }

    /// The α tolerance above the stick shaker the limiter is held to with a full nose-up
    /// policy (measured: see the module doc), rad.
    const SHAKER_TOLERANCE_DEG: f64 = 0.3;

    #[test]
    fn a_policy_that_pitches_up_into_a_stall_is_held_below_the_shaker() {
        for name in ["paper-nominal", "paper-severe", "approach-low-autopilot"] {
            let sc = shearguard_core::scenario::load(name).unwrap();
            let shaker = sc.aircraft.stick_shaker_alpha_rad;
            let mut bare = pitch_up_policy(&sc);
            let f = fly(&sc, bare.as_mut(), WarningMode::Fixed, None);
            assert!(
                f.episode.metrics.max_alpha_rad >= sc.sim.rules.stall_alpha_rad,
                "{name}: the bare policy stalls: α max {:.2}°",
                f.episode.metrics.max_alpha_rad.to_degrees()
            );
            let mut rta = Rta::new(pitch_up_policy(&sc), RtaMode::On);
            let f = fly(&sc, &mut rta, WarningMode::Fixed, None);
            let amax = f.episode.metrics.max_alpha_rad;
            eprintln!(
                "{name}: α max {:.2}° (shaker {:.2}°), outcome {:?}, min height {:.1} m, {:?}",
                amax.to_degrees(),
                shaker.to_degrees(),
                f.episode.outcome,
                f.episode.metrics.min_height_m,
                rta.stats()
            );
            assert!(
                amax < shaker + SHAKER_TOLERANCE_DEG.to_radians(),
                "{name}: held below the shaker: α max {:.2}° (shaker {:.2}°)",
                amax.to_degrees(),
                shaker.to_degrees()
            );
            assert_eq!(
                f.episode.outcome,
                shearguard_core::sim::Outcome::Running,
                "{name}: survives to the end"
            );
            let s = rta.stats();
            assert!(
                s.alpha_interventions >= 1 && s.alpha_limited_time_s > 0.0,
                "{name}: {s:?}"
            );
            assert_eq!(s.handovers, 0, "no envelope given");
        }
    }

    #[test]
    fn the_alpha_hold_leads_a_rising_alpha_high_up_and_not_near_the_ground() {
        // α ramps at 4°/s from 5°: the prediction reaches the 10° reference at α ≈ 6°. The
        // elevator of the step at α = 8° (limiter engaged, α still 2° under the reference),
        // with and without the lead, at 600 m (lead weight 1), 300 m (1/2) and 100 m (0).
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let elevator_at = |height_m: f64, lead: Option<[f64; 2]>| {
            let mut rta = Rta::new(Box::new(ScriptedController::new(Script::Hold)), RtaMode::On);
            rta.params.alpha_hold_lead_fade_m = lead;
            rta.reset(&crate::episode::context(&sc, 0));
            let mut obs = base_obs(&sc);
            obs.height_m = height_m;
            let mut out = None;
            for k in 0..=7 {
                obs.t_s = 10.0 + 0.1 * k as f64;
                obs.alpha_rad = (5.0 + 0.4 * k as f64).to_radians();
                let c = rta.command(&ControlInput {
                    obs,
                    warning_since_s: Some(10.0),
                });
                out = Some((c.elevator_rad, rta.last_step().alpha_engaged));
            }
            out.unwrap()
        };
        let lead = Some(ALPHA_HOLD_LEAD_FADE_M);
        let (with, engaged) = elevator_at(600.0, lead);
        let (without, _) = elevator_at(600.0, None);
        assert!(engaged, "the prediction has reached the reference");
        // Nose-down is positive: the lead adds K_p·s·w·(α̂ − α) (with α̂ − α ≈ 4° at 4°/s and
        // the filter still settling, several degrees) and its share of the integral.
        assert!(
            with > without + 2f64.to_radians(),
            "600 m: {:.2}° with the lead, {:.2}° without",
            with.to_degrees(),
            without.to_degrees()
        );
        let (half, _) = elevator_at(300.0, lead);
        assert!(
            half > without && half < with,
            "300 m: {:.2}° between {:.2}° and {:.2}°",
            half.to_degrees(),
            without.to_degrees(),
            with.to_degrees()
        );
        assert_eq!(
            elevator_at(100.0, lead).0,
            elevator_at(100.0, None).0,
            "no lead at or below 150 m: the loop on α alone, bit for bit"
        );
    }

    #[test]
    fn the_predictor_leads_a_rising_alpha_by_the_horizon() {
        // α ramps at 2°/s: after the filter settles (≫ 0.1 s) the prediction is α + 2°.
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let mut rta = Rta::new(Box::new(ScriptedController::new(Script::Hold)), RtaMode::On);
        rta.reset(&crate::episode::context(&sc, 0));
        let mut obs = base_obs(&sc);
        for k in 0..40 {
            obs.t_s = 10.0 + 0.1 * k as f64;
            obs.alpha_rad = (5.0 + 0.2 * k as f64).to_radians();
            rta.command(&ControlInput {
                obs,
                warning_since_s: Some(10.0),
            });
        }
        let pred = rta.predicted_alpha_rad().unwrap();
        assert!(
            (pred - obs.alpha_rad - 2f64.to_radians()).abs() < 0.01f64.to_radians(),
            "{} vs {}",
            pred.to_degrees(),
            obs.alpha_rad.to_degrees()
        );
        // A falling α predicts α itself.
        for k in 0..40 {
            obs.t_s = 14.0 + 0.1 * k as f64;
            obs.alpha_rad = (13.0 - 0.2 * k as f64).to_radians();
            rta.command(&ControlInput {
                obs,
                warning_since_s: Some(10.0),
            });
        }
        assert_eq!(rta.predicted_alpha_rad().unwrap(), obs.alpha_rad);
    }

    #[test]
    fn a_policy_that_cuts_thrust_in_the_warning_gets_max_thrust_below_1000_ft() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let p = sc.aircraft.profile.clone();
        let idle = || -> Box<dyn Controller> {
            Box::new(Fixed {
                c: Controls {
                    throttle: p.throttle_min,
                    elevator_rad: sc.initial.trim.controls.elevator_rad,
                    aileron_rad: 0.0,
                    rudder_rad: 0.0,
                },
                trim: None,
            })
        };
        let mut rta = Rta::new(idle(), RtaMode::On);
        let ctx = crate::episode::context(&sc, 0);
        rta.reset(&ctx);
        let mut obs = base_obs(&sc);
        for (k, (h, warn)) in [(500.0, true), (250.0, false), (250.0, true), (300.0, true)]
            .into_iter()
            .enumerate()
        {
            obs.t_s = 10.0 + 0.1 * k as f64;
            obs.height_m = h;
            let c = rta.command(&ControlInput {
                obs,
                warning_since_s: warn.then_some(10.0),
            });
            let want = if warn && h < 304.8 {
                p.throttle_max
            } else if warn {
                p.throttle_min
            } else {
                ctx.trim.throttle
            };
            assert_eq!(c.throttle, want, "h {h} warning {warn}");
        }
        assert_eq!(rta.stats().thrust_interventions, 1);
        // Over a whole flight: every step in the warning below 1,000 ft commands maximum thrust.
        let mut rta = Rta::new(idle(), RtaMode::On);
        let f = fly(&sc, &mut rta, WarningMode::Fixed, None);
        let mut low_rows = 0;
        for r in &f.episode.rows {
            let s = &r.snapshot;
            if s.t_s > 10.05 && s.height_m < 304.8 {
                assert_eq!(s.commands.throttle, p.throttle_max, "t {}", s.t_s);
                low_rows += 1;
            }
        }
        assert!(low_rows > 0, "the idle-thrust flight goes below 1,000 ft");
    }

    /// paper-nominal's context and base observation, the observation in the instruments layout,
    /// and an envelope of ±10 around it with the height range `[low, high]` (NaN: ±10).
    fn height_envelope(height_m: [f64; 2]) -> (EpisodeContext, Observation, Vec<f32>, Envelope) {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let layout = ObsLayout::Instruments;
        let ctx = crate::episode::context(&sc, 0);
        let base = base_obs(&sc);
        let mut x = vec![0.0f32; layout.len()];
        layout.write(&base, ctx.initial_heading_rad, &mut x);
        let hi = layout
            .fields()
            .iter()
            .position(|f| f.name == "height_m")
            .unwrap();
        let mut low: Vec<f64> = x.iter().map(|v| f64::from(*v) - 10.0).collect();
        let mut high: Vec<f64> = x.iter().map(|v| f64::from(*v) + 10.0).collect();
        if !height_m[0].is_nan() {
            low[hi] = height_m[0];
        }
        if !height_m[1].is_nan() {
            high[hi] = height_m[1];
        }
        let env = Envelope::new(layout, low, high, "test").unwrap();
        (ctx, base, x, env)
    }

    #[test]
    fn a_declared_recovery_function_flies_after_the_handover() {
        // Hold the trim while inside; out of the envelope (height below 400 m) the recovery
        // function, here TOGA + 6° pitch, must be in command, bit for bit as flown alone (α far
        // below the limiter's reference, so it does not act).
        let (ctx, base, _, env) = height_envelope([400.0, f64::NAN]);
        let script = || Script::parse("toga-pitch:6").unwrap();
        let mut rta = Rta::new(Box::new(ScriptedController::new(Script::Hold)), RtaMode::On)
            .with_envelope(env)
            .with_recovery(Box::new(ScriptedController::new(script())), false);
        let mut alone = ScriptedController::new(script());
        assert_eq!(rta.recovery_name(), alone.name());
        rta.reset(&ctx);
        alone.reset(&ctx);
        for k in 0..30 {
            let mut o = base;
            o.t_s = 10.0 + 0.1 * f64::from(k);
            o.height_m = if k < 5 { 500.0 } else { 390.0 };
            let i = ControlInput {
                obs: o,
                warning_since_s: Some(10.0),
            };
            let got = rta.command(&i);
            let want = alone.command(&i);
            if k >= 5 {
                assert!(rta.last_step().under_recovery, "step {k}");
                assert!(!rta.last_step().alpha_limited, "step {k}");
                assert_eq!(got, want, "step {k}");
            } else {
                assert!(!rta.last_step().under_recovery, "step {k}");
            }
        }
        assert_eq!(rta.stats().handovers, 1);
        // The script has no α limit of its own: under it the limiter engages at the
        // reference (shaker − margin), not only at the shaker.
        let mut o = base;
        o.t_s = 13.1;
        o.height_m = 390.0;
        o.alpha_rad = ctx.stick_shaker_alpha_rad - ALPHA_MARGIN_DEG.to_radians() + 0.01;
        rta.command(&ControlInput {
            obs: o,
            warning_since_s: Some(10.0),
        });
        assert!(rta.last_step().alpha_engaged);
    }

    /// Records, at every step, whether the α protection is engaged, the monitor's pitch
    /// reference and the state it was computed from.
    struct Probe {
        rta: Rta,
        rows: Vec<(bool, Option<f64>, f64, f64)>,
    }

    impl Controller for Probe {
        fn name(&self) -> String {
            "probe".into()
        }
        fn reset(&mut self, ctx: &EpisodeContext) {
            self.rta.reset(ctx);
        }
        fn command(&mut self, i: &ControlInput) -> Controls {
            let c = self.rta.command(i);
            self.rows.push((
                self.rta.last_step().alpha_engaged,
                self.rta.pitch_reference_rad(),
                i.obs.pitch_rad,
                self.rta.predicted_alpha_rad().unwrap_or(i.obs.alpha_rad),
            ));
            c
        }
    }

    #[test]
    fn the_pitch_reference_is_the_laws_capped_by_the_alpha_protection() {
        // toga-pitch:15 through the paper's severe burst engages the α protection; while it is
        // engaged the reference an attitude-flying autopilot gets is at most the attitude that
        // puts the predicted α at the protection's reference, and otherwise the law's target.
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let law = crate::control::build("toga-pitch:15").unwrap();
        let mut probe = Probe {
            rta: Rta::new(law, RtaMode::On),
            rows: vec![],
        };
        fly(&sc, &mut probe, WarningMode::Fixed, None);
        let reference = sc.aircraft.stick_shaker_alpha_rad - ALPHA_MARGIN_DEG.to_radians();
        let engaged: Vec<_> = probe.rows.iter().filter(|r| r.0).collect();
        assert!(engaged.len() > 10, "{} engaged steps", engaged.len());
        for (_, r, theta, alpha) in &engaged {
            let r = r.expect("the law has a target in the warning");
            assert!(r <= theta - alpha + reference + 1e-12 && r <= 15f64.to_radians() + 1e-12);
        }
        let free: Vec<_> = probe
            .rows
            .iter()
            .filter(|r| !r.0 && r.1.is_some())
            .collect();
        assert!(free.iter().any(|r| r.1.unwrap() > 14.9f64.to_radians()));
        // Before the warning there is no reference.
        assert!(probe.rows[0].1.is_none());
    }

    #[test]
    fn only_fixed_laws_may_recover() {
        let md =
            |v: &str| std::collections::BTreeMap::from([(RECOVERY_KEY.to_string(), v.to_string())]);
        assert_eq!(recovery_of(&Default::default()), Ok(None));
        assert_eq!(recovery_of(&md("toga-pitch:6")), Ok(Some("toga-pitch:6")));
        assert_eq!(recovery_of(&md("procedure")), Ok(Some("procedure")));
        for bad in [
            "onnx:x.onnx",
            "onnx-bare:x.onnx",
            "rta:procedure",
            "pilot",
            "sop:x",
            "",
        ] {
            let e = recovery_of(&md(bad)).unwrap_err();
            assert!(
                e.contains(RECOVERY_KEY) && e.contains("expected"),
                "{bad}: {e}"
            );
        }
        // A recovery that descends is refused; climbing or holding is not.
        for bad in ["toga-pitch:-2", "altitude:-30", "zhao-bryson:-1:0.85"] {
            let e = recovery_of(&md(bad)).unwrap_err();
            assert!(
                e.contains(RECOVERY_KEY) && e.contains("at least 0"),
                "{bad}: {e}"
            );
        }
        for good in [
            "toga-pitch:0",
            "altitude:0:0.4",
            "zhao-bryson:2",
            "gamma:6:2",
            "guided:6:shaker:speed-0.9@150-450",
        ] {
            assert_eq!(recovery_of(&md(good)), Ok(Some(good)));
        }
        assert!(!recovery_limits_alpha("toga-pitch:6"));
        // The guidance loops limit their α only under the shaker cap.
        assert!(recovery_limits_alpha("guided:6:shaker-2@150-450:speed-0.9"));
        assert!(!recovery_limits_alpha("guided:6:speed-0.9"));
        assert!(recovery_limits_alpha("procedure") && recovery_limits_alpha("alpha-hold:0"));
    }

    #[test]
    fn out_of_envelope_hands_over_and_back_with_hysteresis() {
        // Ranges ±10 around the base observation; height 400–600 m.
        let (ctx, base, x, env) = height_envelope([400.0, 600.0]);
        let mut rta = Rta::new(Box::new(ScriptedController::new(Script::Hold)), RtaMode::On)
            .with_envelope(env);
        rta.reset(&ctx);
        // Height: inside, out (399), then oscillating about the edge (401/399/401…: must not
        // chatter), inside but within the 5 % return margin (405 < 410), then well inside for
        // 2 s → hand back.
        let mut heights = vec![500.0, 399.0];
        heights.extend((0..20).map(|k| if k % 2 == 0 { 401.0 } else { 399.0 }));
        heights.extend([405.0; 30]);
        heights.extend([450.0; 25]);
        let mut under = Vec::new();
        for (k, h) in heights.iter().enumerate() {
            let mut o = base;
            o.t_s = 10.0 + 0.1 * k as f64;
            o.height_m = *h;
            rta.command(&ControlInput {
                obs: o,
                warning_since_s: Some(10.0),
            });
            under.push(rta.last_step().under_recovery);
        }
        let s = rta.stats();
        assert_eq!((s.handovers, s.handbacks), (1, 1), "{s:?}");
        assert!(!under[0] && under[1], "hands over on leaving");
        let back = under.iter().rposition(|u| *u).unwrap() + 1;
        // Handed back after 2 s (20 steps + the first) inside the shrunk envelope.
        assert_eq!(back, 2 + 20 + 30 + 20, "{under:?}");
        assert!(under[1..back].iter().all(|u| *u), "no chatter");
        assert!((s.recovery_time_s - 0.1 * (back - 1) as f64).abs() < 1e-9);
        // NaN is outside.
        let e = rta.envelope().unwrap();
        let mut y = x.clone();
        y[0] = f32::NAN;
        assert_eq!(e.first_outside(&y, 0.0), Some(0));
    }

    #[test]
    fn a_derived_envelope_leaves_out_rare_extremes_and_hands_over_to_the_procedure() {
        let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
        let layout = ObsLayout::Instruments;
        let ctx = crate::episode::context(&sc, 0);
        let base = base_obs(&sc);
        let n = layout.len();
        let idx = |name: &str| layout.fields().iter().position(|f| f.name == name).unwrap();
        let (iv, iroll) = (idx("airspeed_mps"), idx("roll_rad"));
        let mut x = vec![0.0f32; n];
        layout.write(&base, ctx.initial_heading_rad, &mut x);
        // 10,000 states about the base: airspeed ±10 m/s, roll ±5°; 5 of them (0.05 %) a stall's
        // end at 143 m/s and 180° of bank — what a min/max envelope would take in.
        let mut rows = Vec::new();
        for k in 0..10_000 {
            let u = (k as f32 / 9_999.0) * 2.0 - 1.0;
            let mut r = x.clone();
            r[iv] += 10.0 * u;
            r[iroll] += 5f32.to_radians() * u;
            if k % 2_000 == 7 {
                r[iv] = 143.0;
                r[iroll] = 3.1;
            }
            rows.extend(r);
        }
        let rule = EnvelopeRule::default();
        let limits = physical_limits_of(layout, None);
        let (env, d) = Envelope::derive(layout, &rows, &rule, &limits, "test").unwrap();
        assert_eq!(d.samples, 10_000);
        let v0 = f64::from(x[iv]);
        // 0.1–99.9 %: ±9.98 m/s; + 10 % of the range on each side.
        let (lo, hi) = (env.low[iv], env.high[iv]);
        assert!((lo - (v0 - 9.98 - 1.996)).abs() < 0.05, "{lo} vs {v0}");
        assert!((hi - (v0 + 9.98 + 1.996)).abs() < 0.05, "{hi} vs {v0}");
        assert!(env.high[iroll] < 7f64.to_radians(), "{}", env.high[iroll]);
        // A field held constant gets the unit's minimum margin; limits clamp (throttle ≤ 1).
        let ith = idx("throttle");
        assert!((env.high[ith] - (f64::from(x[ith]) + 0.05).min(1.0)).abs() < 1e-6);
        // Written and read back with its derivation.
        let mut m = std::collections::BTreeMap::new();
        env.stamp(&d, &mut m);
        let back = Envelope::from_metadata(layout, &m).unwrap().unwrap();
        assert_eq!((&back.low, &back.high), (&env.low, &env.high));
        assert!(
            back.source.contains("quantiles 0.1–99.9 %"),
            "{}",
            back.source
        );
        // Physical limits cut what the data would allow: every field's envelope inside them.
        let wide: Vec<f32> = rows
            .chunks_exact(n)
            .flat_map(|r| {
                let mut r = r.to_vec();
                r[iroll] *= 40.0;
                r
            })
            .collect();
        let (w, dw) = Envelope::derive(layout, &wide, &rule, &limits, "wide").unwrap();
        assert_eq!(w.high[iroll], 45f64.to_radians());
        assert!(
            dw.clamped.iter().any(|f| f == "roll_rad"),
            "{:?}",
            dw.clamped
        );
        // Surface positions within the policy's action bounds.
        let ie = idx("elevator_rad");
        let bounds = ([0.1, -0.01, -0.3, -0.3], [1.0, 0.01, 0.3, 0.3]);
        let tight = physical_limits_of(layout, Some(bounds));
        assert_eq!(
            tight[ie],
            [Some(f64::from(-0.01f32)), Some(f64::from(0.01f32))]
        );
        assert_eq!(tight[ith], [Some(f64::from(0.1f32)), Some(1.0)]);

        // In the loop: inside, the policy (hold: the trim) flies; 30° of bank or 130 m/s is
        // outside and the procedure takes all four controls, as the procedure alone would.
        let fly_steps = |states: &[Observation]| {
            let mut rta = Rta::new(Box::new(ScriptedController::new(Script::Hold)), RtaMode::On)
                .with_envelope(env.clone());
            let mut proc = RecoveryProcedure::default();
            rta.reset(&ctx);
            proc.reset(&ctx);
            let mut out = Vec::new();
            for (k, o) in states.iter().enumerate() {
                let mut o = *o;
                o.t_s = 10.0 + 0.1 * k as f64;
                let input = ControlInput {
                    obs: o,
                    warning_since_s: Some(10.0),
                };
                let c = rta.command(&input);
                let p = proc.command(&input);
                out.push((rta.last_step(), c, p));
            }
            (out, rta.stats())
        };
        let inside = vec![base; 5];
        let (steps, stats) = fly_steps(&inside);
        assert_eq!(stats.handovers, 0);
        assert!(steps.iter().all(|(s, _, _)| !s.under_recovery));
        for (name, f) in [
            (
                "bank 30°",
                &(|o: &mut Observation| o.roll_rad = 30f64.to_radians())
                    as &dyn Fn(&mut Observation),
            ),
            ("130 m/s", &|o: &mut Observation| o.airspeed_mps = 130.0),
        ] {
            let mut out = base;
            f(&mut out);
            let (steps, stats) = fly_steps(&[base, base, out, out]);
            assert_eq!(stats.handovers, 1, "{name}");
            assert!(!steps[1].0.under_recovery, "{name}");
            assert!(steps[2].0.handed_over.is_some(), "{name}");
            for (s, c, p) in &steps[2..] {
                assert!(s.under_recovery, "{name}");
                assert_eq!(
                    (c.elevator_rad, c.aileron_rad, c.rudder_rad),
                    (p.elevator_rad, p.aileron_rad, p.rudder_rad),
                    "{name}: the procedure's surfaces"
                );
                assert!(
                    c.throttle >= p.throttle,
                    "{name}: the procedure's thrust (or more)"
                );
            }
        }
    }

    #[test]
    fn rta_off_is_the_bare_policy_bit_for_bit() {
        let sc = shearguard_core::scenario::load("paper-severe").unwrap();
        let mut bare = pitch_up_policy(&sc);
        let a = fly(&sc, bare.as_mut(), WarningMode::Fixed, None);
        let mut off = Rta::new(pitch_up_policy(&sc), RtaMode::Off);
        let b = fly(&sc, &mut off, WarningMode::Fixed, None);
        assert_eq!(a.episode, b.episode);
        assert_eq!(off.stats(), RtaStats::default());
    }

    #[test]
    fn thrust_rule_height_follows_the_training_configuration() {
        let mut m = std::collections::BTreeMap::new();
        let low = shearguard_core::units::ft_to_m(1000.0);
        assert_eq!(thrust_rule_height_of(&m), low, "no train_config: 1,000 ft");
        m.insert(
            "train_config".to_string(),
            r#"{"env":{"thrust_rule":true}}"#.to_string(),
        );
        assert_eq!(thrust_rule_height_of(&m), low, "rule below 1,000 ft only");
        m.insert(
            "train_config".to_string(),
            r#"{"env":{"thrust_rule":true,"thrust_rule_all_heights":true}}"#.to_string(),
        );
        assert_eq!(thrust_rule_height_of(&m), f64::INFINITY);
        // The shipped files: the operational policy was trained under the rule at every height,
        // the paper-protocol ones not.
        let root = std::path::Path::new(shearguard_core::host::SOURCE_ROOT);
        let ops = crate::format::onnx::read_onnx(&root.join("policies/ar-ppo-ops.onnx")).unwrap();
        assert_eq!(thrust_rule_height_of(&ops.metadata), f64::INFINITY);
        let paper = crate::format::onnx::read_onnx(&root.join("policies/ar-ppo.onnx")).unwrap();
        assert_eq!(thrust_rule_height_of(&paper.metadata), low);
    }

    #[test]
    fn envelope_metadata_round_trip_and_fallback() {
        let layout = ObsLayout::Paper;
        let n = layout.len();
        let e = Envelope::from_normalisation(layout, &vec![1.0; n], &vec![4.0; n]).unwrap();
        assert_eq!((e.low[0], e.high[0]), (-9.0, 11.0));
        let mut m = std::collections::BTreeMap::new();
        assert_eq!(Envelope::from_metadata(layout, &m).unwrap(), None);
        m.insert(ENVELOPE_KEY.to_string(), e.to_metadata());
        let back = Envelope::from_metadata(layout, &m).unwrap().unwrap();
        assert_eq!((back.low, back.high), (e.low, e.high));
        m.insert(ENVELOPE_KEY.to_string(), "[[1, 0]]".into());
        assert!(Envelope::from_metadata(layout, &m).is_err());
    }
}
