//! Observation layouts and the action map: the contract between the environment, the trainer,
//! the exported ONNX policy (its `observation_layout` / `action_layout` metadata) and the
//! controllers that run a policy.
//!
//! Every observation is SI (m, m/s, rad, rad/s, normalised lever); the normalisation lives inside
//! the policy. Heading enters as the deviation from a reference heading (the approach course)
//! wrapped to (−π, π], so the policy does not depend on the runway's direction.

use serde::{Deserialize, Serialize};
use shearguard_core::contract::Observation;
use shearguard_core::frames::wrap_pi;
use shearguard_core::sim::aircraft::ActuatorProfile;

/// One named, unit-stated observation or action channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ObsField {
    /// Name (SI, unit-suffixed).
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
}

const fn f(name: &'static str, unit: &'static str) -> ObsField {
    ObsField { name, unit }
}

const PAPER: [ObsField; 5] = [
    f("airspeed_mps", "m/s"),
    f("height_m", "m"),
    f("pitch_rad", "rad"),
    f("yaw_deviation_rad", "rad"),
    f("roll_rad", "rad"),
];

const INSTRUMENTS: [ObsField; 16] = [
    f("airspeed_mps", "m/s"),
    f("height_m", "m"),
    f("pitch_rad", "rad"),
    f("yaw_deviation_rad", "rad"),
    f("roll_rad", "rad"),
    f("vertical_speed_mps", "m/s"),
    f("airspeed_rate_mps2", "m/s^2"),
    f("alpha_rad", "rad"),
    f("beta_rad", "rad"),
    f("roll_rate_radps", "rad/s"),
    f("pitch_rate_radps", "rad/s"),
    f("yaw_rate_radps", "rad/s"),
    f("throttle", "1"),
    f("elevator_rad", "rad"),
    f("rudder_rad", "rad"),
    f("aileron_rad", "rad"),
];

/// The instruments plus the F-factor a reactive windshear system computes (from
/// inertial and air data; the sensor model's estimate when observations go through it) and its
/// trailing 1-km mean.
const OPERATIONAL: [ObsField; 18] = [
    INSTRUMENTS[0],
    INSTRUMENTS[1],
    INSTRUMENTS[2],
    INSTRUMENTS[3],
    INSTRUMENTS[4],
    INSTRUMENTS[5],
    INSTRUMENTS[6],
    INSTRUMENTS[7],
    INSTRUMENTS[8],
    INSTRUMENTS[9],
    INSTRUMENTS[10],
    INSTRUMENTS[11],
    INSTRUMENTS[12],
    INSTRUMENTS[13],
    INSTRUMENTS[14],
    INSTRUMENTS[15],
    f("f_factor", "1"),
    f("f_factor_1km", "1"),
];

/// The four actions, in the order of the policy's output: throttle lever (normalised), elevator,
/// rudder, aileron (rad; elevator positive trailing edge down, so a pull-up is negative).
pub const ACTION_FIELDS: [ObsField; 4] = [
    f("throttle", "1"),
    f("elevator_rad", "rad"),
    f("rudder_rad", "rad"),
    f("aileron_rad", "rad"),
];

/// The four actions of a guidance-space policy ([`ActionSpace::Guidance`]), in the order of its
/// output, each a reference for the loop that flies the surface of the same place in
/// [`ACTION_FIELDS`]: the throttle lever (TOGA: its range is the profile's maximum alone), the
/// pitch-attitude reference (rad, for the shared pitch hold), the rudder added to the yaw damper
/// (rad) and the bank-angle reference (rad, for the roll loop).
pub const GUIDANCE_ACTION_FIELDS: [ObsField; 4] = [
    f("throttle", "1"),
    f("pitch_reference_rad", "rad"),
    f("rudder_over_yaw_damper_rad", "rad"),
    f("bank_reference_rad", "rad"),
];

/// The metadata key of a policy file's action space ([`ActionSpace::name`]); a file without it
/// commands the surfaces.
pub const ACTION_SPACE_KEY: &str = "action_space";

/// Half the range of a guidance policy's pitch reference about its centre, rad (10°).
pub const GUIDANCE_PITCH_HALF_RANGE_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// The largest bank reference of a guidance policy, rad (15°: the escape is flown wings level or
/// nearly; the procedure allows no turn).
pub const GUIDANCE_MAX_BANK_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// The largest rudder a guidance policy adds to the yaw damper, rad (5°).
pub const GUIDANCE_MAX_RUDDER_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// What a policy's four outputs command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ActionSpace {
    /// The throttle and the three surfaces directly ([`ACTION_FIELDS`]).
    #[default]
    Surfaces,
    /// References for the guidance laws' own loops ([`GUIDANCE_ACTION_FIELDS`]): TOGA, a pitch
    /// reference (rate-limited and flown by the shared pitch hold), a bank reference and a
    /// rudder over the yaw damper. The pitch range is `pitch_centre_rad` ± 10°, so a network
    /// whose output is zero flies constant pitch at the centre (`toga-pitch:CENTRE`): the
    /// learning starts from the law and keeps its inner loops.
    Guidance {
        /// The centre of the pitch reference's range, rad.
        pitch_centre_rad: f64,
        /// The loops cap the pitch reference by the recovery procedure's pitch-limit indicator
        /// (the attitude that puts α at the stick shaker on the current air path, with a 1 s
        /// lead on a rising α: [`crate::control::procedure::PitchLimit`]), as the procedure does,
        /// so that the policy cannot command beyond the shaker (metadata `guidance-shaker`);
        /// `false` (files and runs before it): no cap.
        #[serde(default)]
        shaker_cap: bool,
        /// With the cap: how far below the shaker it aims ([`CapMargin`]; zero: at the shaker,
        /// the procedure's indicator; `guidance:DEG:shaker-M[@LO-HI]`, metadata
        /// `guidance-shaker-M[@LO-HI]`). Files and runs before it: zero.
        #[serde(default)]
        shaker_margin: CapMargin,
        /// Speed protection of the pitch reference ([`SpeedFloor`]; `…:speed-R[@LO-HI]`,
        /// metadata suffix `:speed-R[@LO-HI]`). Files and runs before it: none.
        #[serde(default)]
        speed_floor: SpeedFloor,
    },
}

/// A speed protection in a guidance space's loops: while the airspeed is under the floor the
/// pitch reference is capped at `θ + (1 − w(h))·H − K·w(h)·(R·V_w − V̂)`
/// ([`SPEED_FLOOR_GAIN_RAD_PER_MPS`] = K, 0.5° per m/s; [`SPEED_FLOOR_FADE_HEADROOM_RAD`] = H,
/// 10°), V̂ the airspeed 1 s ahead on a falling airspeed (`V + min(V̇, 0)·1 s`), V_w the airspeed
/// at the warning and R the floor's ratio (`ratio`, 0.7–1; 0: no protection); at or above the
/// floor there is no cap. At full weight, under the floor, the reference stops at the attitude
/// (a pitch-up stops) and comes down below it in proportion to the deficit, so the nose comes
/// down and the airspeed is kept. `w(h)` is the height schedule (`fade_m = [LO, HI]`: none at or below LO m of radio
/// height, all of it at or above HI): near the ground the airspeed is worth trading for height
/// (the procedure's "follow the shaker"), high up it is the margin against a gust-driven α rise.
/// It acts with or without the shaker cap, and the lower of the caps binds. In a burst that it
/// cannot hold the floor against it pitches down for as long as the airspeed stays under it,
/// trading height; with a schedule, its weight falls to zero as the height falls to LO, so it
/// never trades the last LO m: there the shaker cap alone limits the pitch, as in the procedure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct SpeedFloor {
    /// The floor over the airspeed at the warning (0: none).
    pub ratio: f64,
    /// The height schedule `[LO, HI]`, m (`None`: at every height).
    #[serde(default)]
    pub fade_m: Option<[f64; 2]>,
}

/// The speed protection's gain, rad of pitch reference per m/s of airspeed below the floor.
pub const SPEED_FLOOR_GAIN_RAD_PER_MPS: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Where the speed protection's cap sits above the attitude at zero schedule weight, rad (10°:
/// more than the pitch reference, rate-limited to 2.5°/s, leads the attitude by), so that its
/// authority fades in with the weight instead of holding the attitude near LO.
pub const SPEED_FLOOR_FADE_HEADROOM_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// The speed protection's lead on a falling airspeed, s.
pub const SPEED_FLOOR_LEAD_S: f64 = 1.0;
/// The speed floor's ratios to the airspeed at the warning.
pub const SPEED_FLOOR_RATIO_RANGE: [f64; 2] = [0.7, 1.0];

impl SpeedFloor {
    /// The schedule's weight at radio height `height_m` (0..1).
    pub fn weight(self, height_m: f64) -> f64 {
        fade_weight(self.fade_m, height_m)
    }

    /// The pitch cap, rad, at observation `o` with `warning_airspeed_mps` the airspeed at the
    /// warning (`None`: no protection, or none at this height).
    pub fn cap_rad(
        self,
        o: &shearguard_core::contract::Observation,
        warning_airspeed_mps: f64,
    ) -> Option<f64> {
        let w = self.weight(o.height_m);
        if self.ratio <= 0.0 || w <= 0.0 {
            return None;
        }
        let predicted = o.airspeed_mps + SPEED_FLOOR_LEAD_S * o.airspeed_rate_mps2.min(0.0);
        let deficit = self.ratio * warning_airspeed_mps - predicted;
        // Above the floor: no cap at all (the shaker cap alone limits the pitch). Under it, the
        // authority fades with the weight: at zero weight the cap is the headroom above the
        // attitude, more than the rate-limited reference leads it by, so it never binds.
        (deficit > 0.0).then_some(
            o.pitch_rad + (1.0 - w) * SPEED_FLOOR_FADE_HEADROOM_RAD
                - SPEED_FLOOR_GAIN_RAD_PER_MPS * w * deficit,
        )
    }

    /// The spec's and the metadata's suffix (`""`, `:speed-R`, `:speed-R@LO-HI`).
    fn suffix(self) -> String {
        if self.ratio <= 0.0 {
            return String::new();
        }
        let r = (self.ratio * 1e6).round() / 1e6;
        match self.fade_m {
            None => format!(":speed-{r}"),
            Some([lo, hi]) => format!(":speed-{r}@{lo}-{hi}"),
        }
    }
}

/// A height schedule's weight at radio height `height_m`: 1 without one, else 0 at or below LO,
/// 1 at or above HI and linear between (the cap margin's and the speed floor's).
pub(crate) fn fade_weight(fade_m: Option<[f64; 2]>, height_m: f64) -> f64 {
    match fade_m {
        None => 1.0,
        Some([lo, hi]) => ((height_m - lo) / (hi - lo)).clamp(0.0, 1.0),
    }
}

/// The text after `speed-` of a speed protection: `R` or `R@LO-HI` (R in
/// [`SPEED_FLOOR_RATIO_RANGE`], 0 ≤ LO < HI ≤ [`MAX_CAP_FADE_HEIGHT_M`] m).
fn parse_speed(rest: &str) -> Option<SpeedFloor> {
    let (r, fade) = match rest.split_once('@') {
        None => (rest, None),
        Some((r, f)) => (r, Some(f)),
    };
    let r: f64 = r.parse().ok()?;
    if !(SPEED_FLOOR_RATIO_RANGE[0]..=SPEED_FLOOR_RATIO_RANGE[1]).contains(&r) {
        return None;
    }
    Some(SpeedFloor {
        ratio: r,
        fade_m: match fade {
            None => None,
            Some(f) => Some(parse_fade(f)?),
        },
    })
}

/// `LO-HI`: 0 ≤ LO < HI ≤ [`MAX_CAP_FADE_HEIGHT_M`], m.
fn parse_fade(f: &str) -> Option<[f64; 2]> {
    let (lo, hi) = f.split_once('-')?;
    let (lo, hi): (f64, f64) = (lo.parse().ok()?, hi.parse().ok()?);
    (lo >= 0.0 && lo < hi && hi <= MAX_CAP_FADE_HEIGHT_M).then_some([lo, hi])
}

/// How far below the stick shaker a guidance space's pitch cap aims: `margin_rad`, or with a
/// height schedule (`fade_m = [LO, HI]`, radio height, m) none at or below LO, all of it at or
/// above HI and linear between — near the ground the whole α down to the shaker is worth its
/// height (the procedure's "follow the shaker"), high up the margin trades height, which there
/// is to spare, for the room below the stall that a gust-driven α rise needs. A margin of the
/// run-time assurance monitor's own (2.5°, `control::rta`) or more keeps the policy's α, but
/// for the pitch loop's lag behind a gust, below the α protection's engagement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct CapMargin {
    /// The margin, rad (0 < M ≤ [`MAX_SHAKER_CAP_MARGIN_DEG`] in a spec).
    pub margin_rad: f64,
    /// The height schedule `[LO, HI]`, m (`None`: the margin at every height).
    #[serde(default)]
    pub fade_m: Option<[f64; 2]>,
}

impl CapMargin {
    /// The margin at radio height `height_m`, rad.
    pub fn at_height_rad(self, height_m: f64) -> f64 {
        self.margin_rad * fade_weight(self.fade_m, height_m)
    }

    /// The spec's and the metadata's suffix after `shaker` (`""`, `-M`, `-M@LO-HI`).
    fn suffix(self) -> String {
        if self.margin_rad == 0.0 {
            return String::new();
        }
        let m = round_deg(self.margin_rad);
        match self.fade_m {
            None => format!("-{m}"),
            Some([lo, hi]) => format!("-{m}@{lo}-{hi}"),
        }
    }
}

/// The largest radio height a cap margin's schedule may name, m.
pub const MAX_CAP_FADE_HEIGHT_M: f64 = 3000.0;

/// The largest margin below the stick shaker a guidance space's pitch cap may aim at, deg (the
/// 737's shaker is 12.5°: a cap at 7.5° α or above).
pub const MAX_SHAKER_CAP_MARGIN_DEG: f64 = 5.0;

/// `shaker` (margin 0), `shaker-M` (0 < M ≤ [`MAX_SHAKER_CAP_MARGIN_DEG`], deg) or
/// `shaker-M@LO-HI` (0 ≤ LO < HI ≤ [`MAX_CAP_FADE_HEIGHT_M`], m): the cap's margin.
fn parse_cap(cap: &str) -> Option<CapMargin> {
    if cap == "shaker" {
        return Some(CapMargin::default());
    }
    let rest = cap.strip_prefix("shaker-")?;
    let (m, fade) = match rest.split_once('@') {
        None => (rest, None),
        Some((m, fade)) => (m, Some(fade)),
    };
    let m: f64 = m.parse().ok()?;
    if !(m > 0.0 && m <= MAX_SHAKER_CAP_MARGIN_DEG) {
        return None;
    }
    let fade_m = match fade {
        None => None,
        Some(f) => Some(parse_fade(f)?),
    };
    Some(CapMargin {
        margin_rad: m.to_radians(),
        fade_m,
    })
}

/// An angle in degrees as a spec writes it: to 1e-6°, without trailing zeros (2.5, 3).
fn round_deg(rad: f64) -> f64 {
    (rad.to_degrees() * 1e6).round() / 1e6
}

/// An action-space spec that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "action space `{0}`: expected `surfaces` or `guidance:PITCH_CENTRE_DEG[:shaker[-MARGIN_DEG[@LO_M-HI_M]]][:speed-RATIO[@LO_M-HI_M]]` (centre 0..15 deg, margin 0..5 deg, ratio 0.7..1 of the warning airspeed, 0 <= LO < HI <= 3000 m)"
)]
pub struct BadActionSpace(pub String);

impl ActionSpace {
    /// The metadata value's name: `surfaces`, `guidance`, `guidance-shaker` or
    /// `guidance-shaker-M[@LO-HI]` (the cap's margin M below the shaker, deg, and its height
    /// schedule, m, as the spec writes them).
    pub fn name(self) -> String {
        match self {
            Self::Surfaces => "surfaces".into(),
            Self::Guidance {
                shaker_cap: false,
                speed_floor,
                ..
            } => format!("guidance{}", speed_floor.suffix()),
            Self::Guidance {
                shaker_margin,
                speed_floor,
                ..
            } => {
                format!(
                    "guidance-shaker{}{}",
                    shaker_margin.suffix(),
                    speed_floor.suffix()
                )
            }
        }
    }

    /// The speed protection (`None`: none, or the surface space).
    pub fn speed_floor(self) -> Option<SpeedFloor> {
        match self {
            Self::Guidance { speed_floor, .. } if speed_floor.ratio > 0.0 => Some(speed_floor),
            _ => None,
        }
    }

    /// The pitch cap's margin below the shaker (`None`: no cap).
    pub fn shaker_cap_margin(self) -> Option<CapMargin> {
        match self {
            Self::Guidance {
                shaker_cap: true,
                shaker_margin,
                ..
            } => Some(shaker_margin),
            _ => None,
        }
    }

    /// The channels, in output order.
    pub fn fields(self) -> &'static [ObsField; 4] {
        match self {
            Self::Surfaces => &ACTION_FIELDS,
            Self::Guidance { .. } => &GUIDANCE_ACTION_FIELDS,
        }
    }

    /// Parse `surfaces` or `guidance:PITCH_CENTRE_DEG[:shaker[-MARGIN_DEG[@LO-HI]]]` (centre
    /// 0..15°, the constant-pitch law's range of interest; `:shaker`: the pitch reference capped at the
    /// procedure's pitch-limit indicator; `:shaker-M`: capped M° below the shaker, 0 < M ≤ 5;
    /// `:shaker-M@LO-HI`: the margin faded in from LO to HI m of radio height, [`CapMargin`]).
    ///
    /// # Errors
    /// [`BadActionSpace`] naming the spec.
    pub fn parse(spec: &str) -> Result<Self, BadActionSpace> {
        let bad = || BadActionSpace(spec.to_string());
        match spec.split_once(':') {
            None if spec == "surfaces" => Ok(Self::Surfaces),
            Some(("guidance", rest)) => {
                let (rest, speed_floor) = match rest.split_once(":speed-") {
                    None => (rest, SpeedFloor::default()),
                    Some((head, speed)) => (head, parse_speed(speed).ok_or_else(bad)?),
                };
                let (deg, cap) = match rest.split_once(':') {
                    None => (rest, None),
                    Some((deg, cap)) => (deg, Some(cap)),
                };
                let d: f64 = deg.parse().map_err(|_| bad())?;
                if !(0.0..=15.0).contains(&d) {
                    return Err(bad());
                }
                let margin = match cap {
                    None => None,
                    Some(cap) => Some(parse_cap(cap).ok_or_else(bad)?),
                };
                Ok(Self::Guidance {
                    pitch_centre_rad: d.to_radians(),
                    shaker_cap: margin.is_some(),
                    shaker_margin: margin.unwrap_or_default(),
                    speed_floor,
                })
            }
            _ => Err(bad()),
        }
    }

    /// The physical bounds (low, high) of the four outputs under `profile`.
    pub fn bounds(self, profile: &ActuatorProfile) -> ([f32; 4], [f32; 4]) {
        match self {
            Self::Surfaces => action_bounds(profile),
            Self::Guidance {
                pitch_centre_rad, ..
            } => {
                let rudder = GUIDANCE_MAX_RUDDER_RAD.min(profile.rudder.max_rad);
                (
                    [
                        profile.throttle_max as f32,
                        (pitch_centre_rad - GUIDANCE_PITCH_HALF_RANGE_RAD) as f32,
                        -rudder as f32,
                        -GUIDANCE_MAX_BANK_RAD as f32,
                    ],
                    [
                        profile.throttle_max as f32,
                        (pitch_centre_rad + GUIDANCE_PITCH_HALF_RANGE_RAD) as f32,
                        rudder as f32,
                        GUIDANCE_MAX_BANK_RAD as f32,
                    ],
                )
            }
        }
    }

    /// The action space whose bounds under `profile` are `(low, high)`: the surfaces', or a
    /// guidance space's ([`ActionSpace::bounds`]) with its pitch centre the middle of the pitch
    /// channel (inside [`ActionSpace::parse`]'s 0..15°). Each bound agrees to 1e-6 relative (f32
    /// rounding), the tolerance the policy controller checks a file's bounds with. `None`:
    /// neither (bounds of another layout or another aircraft). The shaker cap does not change
    /// the bounds, so a guidance space found here is the uncapped one.
    pub fn of_bounds(low: &[f32; 4], high: &[f32; 4], profile: &ActuatorProfile) -> Option<Self> {
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-6 * b.abs().max(1.0);
        let fits = |space: Self| {
            let (lo, hi) = space.bounds(profile);
            (0..4).all(|i| close(low[i], lo[i]) && close(high[i], hi[i]))
        };
        let centre_rad = 0.5 * (f64::from(low[1]) + f64::from(high[1]));
        let centre_deg = centre_rad.to_degrees();
        // Bounds cannot tell the shaker cap or the speed protection (the same bounds): the
        // uncapped space; a capped policy is exported by naming its space.
        let guidance = Self::Guidance {
            pitch_centre_rad: centre_rad,
            shaker_cap: false,
            shaker_margin: CapMargin::default(),
            speed_floor: SpeedFloor::default(),
        };
        if fits(Self::Surfaces) {
            Some(Self::Surfaces)
        } else if (-1e-4..=15.0 + 1e-4).contains(&centre_deg) && fits(guidance) {
            Some(guidance)
        } else {
            None
        }
    }

    /// The space a policy file's metadata declares ([`ACTION_SPACE_KEY`]; absent: surfaces),
    /// with the guidance pitch centre read from the file's bounds (`pitch_low`, `pitch_high`:
    /// channel 1 of its `action_layout`).
    ///
    /// # Errors
    /// A message naming the key and the value.
    pub fn of_metadata(
        metadata: &std::collections::BTreeMap<String, String>,
        pitch_low: f32,
        pitch_high: f32,
    ) -> Result<Self, String> {
        let pitch_centre_rad = 0.5 * (f64::from(pitch_low) + f64::from(pitch_high));
        let value = metadata.get(ACTION_SPACE_KEY).map(String::as_str);
        let bad = |other: &str| {
            format!(
                "metadata `{ACTION_SPACE_KEY}` is `{other}`; expected `surfaces`, `guidance`, \
                 `guidance-shaker` or `guidance-shaker-MARGIN_DEG[@LO_M-HI_M]`, either with \
                 `:speed-RATIO[@LO_M-HI_M]` (0 < margin <= {MAX_SHAKER_CAP_MARGIN_DEG}, ratio \
                 0.7..1, 0 <= LO < HI <= {MAX_CAP_FADE_HEIGHT_M})"
            )
        };
        let (head, speed_floor) = match value.and_then(|v| v.split_once(":speed-")) {
            None => (value, SpeedFloor::default()),
            Some((head, speed)) => (
                Some(head),
                parse_speed(speed).ok_or_else(|| bad(value.unwrap_or("")))?,
            ),
        };
        let cap = |margin: Option<CapMargin>| Self::Guidance {
            pitch_centre_rad,
            shaker_cap: margin.is_some(),
            shaker_margin: margin.unwrap_or_default(),
            speed_floor,
        };
        match head {
            None | Some("surfaces") if speed_floor.ratio == 0.0 => Ok(Self::Surfaces),
            Some("guidance") => Ok(cap(None)),
            Some(other) => match other.strip_prefix("guidance-").and_then(parse_cap) {
                Some(margin) => Ok(cap(Some(margin))),
                None => Err(bad(value.unwrap_or(other))),
            },
            None => Err(bad(value.unwrap_or(""))),
        }
    }
}

/// An observation layout name that is not one of [`ObsLayout::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown observation layout `{0}` (known: paper, instruments, operational)")]
pub struct UnknownLayout(pub String);

/// Which instruments a policy sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ObsLayout {
    /// The paper's five states: airspeed, height, pitch, yaw (deviation), roll.
    Paper,
    /// Those plus what an air-data/inertial system and the surface/engine position sensors
    /// provide: vertical speed, airspeed rate, α, β, body rates, throttle and surface positions.
    #[default]
    Instruments,
    /// The instruments plus the F-factor and its 1-km mean.
    Operational,
}

impl ObsLayout {
    /// Every layout.
    pub const ALL: [ObsLayout; 3] = [
        ObsLayout::Paper,
        ObsLayout::Instruments,
        ObsLayout::Operational,
    ];

    /// Its name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Instruments => "instruments",
            Self::Operational => "operational",
        }
    }

    /// Parse a name.
    ///
    /// # Errors
    /// [`UnknownLayout`].
    pub fn parse(s: &str) -> Result<Self, UnknownLayout> {
        Self::ALL
            .into_iter()
            .find(|l| l.name() == s)
            .ok_or_else(|| UnknownLayout(s.to_string()))
    }

    /// The channels, in order.
    pub fn fields(self) -> &'static [ObsField] {
        match self {
            Self::Paper => &PAPER,
            Self::Instruments => &INSTRUMENTS,
            Self::Operational => &OPERATIONAL,
        }
    }

    /// Number of channels.
    pub fn len(self) -> usize {
        self.fields().len()
    }

    /// Never empty (for clippy's `len_without_is_empty`).
    pub fn is_empty(self) -> bool {
        false
    }

    /// Write the observation vector (f32, SI) into `out` (length [`len`](Self::len)).
    ///
    /// # Panics
    /// If `out` has the wrong length.
    pub fn write(self, obs: &Observation, reference_heading_rad: f64, out: &mut [f32]) {
        assert_eq!(out.len(), self.len(), "observation buffer length");
        let yaw_dev = wrap_pi(obs.yaw_rad - reference_heading_rad);
        let base = [
            obs.airspeed_mps,
            obs.height_m,
            obs.pitch_rad,
            yaw_dev,
            obs.roll_rad,
        ];
        for (o, v) in out.iter_mut().zip(base) {
            *o = v as f32;
        }
        if self != Self::Paper {
            let rest = [
                obs.vertical_speed_mps,
                obs.airspeed_rate_mps2,
                obs.alpha_rad,
                obs.beta_rad,
                obs.rates_body_radps[0],
                obs.rates_body_radps[1],
                obs.rates_body_radps[2],
                obs.throttle,
                obs.elevator_rad,
                obs.rudder_rad,
                obs.aileron_rad,
            ];
            for (o, v) in out[5..].iter_mut().zip(rest) {
                *o = v as f32;
            }
        }
        if self == Self::Operational {
            out[16] = obs.f_factor as f32;
            out[17] = obs.f_factor_1km as f32;
        }
    }

    /// The layout as the JSON list the ONNX metadata carries: `[{"name":…, "unit":…}, …]`.
    pub fn fields_json(self) -> String {
        serde_json::to_string(self.fields()).expect("static fields serialise")
    }
}

/// Physical bounds of the four actions under an actuator profile: (low, high), in the order of
/// [`ACTION_FIELDS`].
pub fn action_bounds(profile: &ActuatorProfile) -> ([f32; 4], [f32; 4]) {
    (
        [
            profile.throttle_min as f32,
            profile.elevator.min_rad as f32,
            profile.rudder.min_rad as f32,
            profile.aileron.min_rad as f32,
        ],
        [
            profile.throttle_max as f32,
            profile.elevator.max_rad as f32,
            profile.rudder.max_rad as f32,
            profile.aileron.max_rad as f32,
        ],
    )
}

/// Canonical action in [−1, 1]⁴ (clipped) → physical controls: `low + (a + 1)(high − low)/2`.
pub fn to_physical(canonical: &[f32; 4], low: &[f32; 4], high: &[f32; 4]) -> [f32; 4] {
    let mut out = [0.0f32; 4];
    for i in 0..4 {
        let a = canonical[i].clamp(-1.0, 1.0);
        out[i] = low[i] + (a + 1.0) * (high[i] - low[i]) * 0.5;
    }
    out
}

/// Physical controls → the four controls of the simulator.
pub fn controls_of(physical: &[f32; 4]) -> shearguard_core::sim::actuators::Controls {
    shearguard_core::sim::actuators::Controls {
        throttle: f64::from(physical[0]),
        elevator_rad: f64::from(physical[1]),
        rudder_rad: f64::from(physical[2]),
        aileron_rad: f64::from(physical[3]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_core::sim::aircraft::Aircraft;

    /// Action-space specs, their metadata names and the metadata read back: the cap and its
    /// margin survive the round trip; bad margins are refused naming the spec or the key.
    #[test]
    fn action_space_specs_and_names_round_trip() {
        use std::collections::BTreeMap;
        let cases = [
            ("surfaces", "surfaces", None),
            ("guidance:6", "guidance", None),
            ("guidance:6:shaker", "guidance-shaker", Some(0.0)),
            ("guidance:6:shaker-2.5", "guidance-shaker-2.5", Some(2.5)),
            ("guidance:6:shaker-3", "guidance-shaker-3", Some(3.0)),
            ("guidance:6:shaker-5", "guidance-shaker-5", Some(5.0)),
            (
                "guidance:6:shaker-4@150-300",
                "guidance-shaker-4@150-300",
                Some(4.0),
            ),
            (
                "guidance:6:shaker-4@0-1000",
                "guidance-shaker-4@0-1000",
                Some(4.0),
            ),
        ];
        let (lo, hi) = (-4f32.to_radians(), 16f32.to_radians());
        for (spec, name, margin_deg) in cases {
            let space = ActionSpace::parse(spec).unwrap();
            assert_eq!(space.name(), name, "{spec}");
            let margin = space.shaker_cap_margin().map(|c| c.margin_rad.to_degrees());
            assert_eq!(
                margin.map(|m| (m * 1e9).round() / 1e9),
                margin_deg,
                "{spec}"
            );
            let meta = BTreeMap::from([(ACTION_SPACE_KEY.to_string(), name.to_string())]);
            let back = ActionSpace::of_metadata(&meta, lo, hi).unwrap();
            assert_eq!(back.name(), name, "{spec}");
            assert_eq!(
                back.shaker_cap_margin(),
                space.shaker_cap_margin(),
                "{spec}"
            );
        }
        for bad in [
            "guidance:6:shaker-0",
            "guidance:6:shaker-5.5",
            "guidance:6:shaker--1",
            "guidance:6:shaker-x",
            "guidance:6:shakers",
            "guidance:6:shaker-nan",
            "guidance:6:shaker-4@300-150",
            "guidance:6:shaker-4@-10-100",
            "guidance:6:shaker-4@100-5000",
            "guidance:6:shaker-4@100",
            "guidance:6:shaker@100-300",
        ] {
            let e = ActionSpace::parse(bad).unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
        let meta = BTreeMap::from([(
            ACTION_SPACE_KEY.to_string(),
            "guidance-shaker-9".to_string(),
        )]);
        let e = ActionSpace::of_metadata(&meta, lo, hi).unwrap_err();
        assert!(
            e.contains(ACTION_SPACE_KEY) && e.contains("guidance-shaker-9"),
            "{e}"
        );
        // The speed protection: with or without the cap, faded or not; round trip through the
        // metadata; bad ratios and schedules refused.
        for (spec, name, ratio) in [
            ("guidance:6:speed-0.85", "guidance:speed-0.85", 0.85),
            (
                "guidance:6:shaker:speed-0.9@150-450",
                "guidance-shaker:speed-0.9@150-450",
                0.9,
            ),
            (
                "guidance:6:shaker-4@150-450:speed-1",
                "guidance-shaker-4@150-450:speed-1",
                1.0,
            ),
        ] {
            let space = ActionSpace::parse(spec).unwrap();
            assert_eq!(space.name(), name, "{spec}");
            assert_eq!(space.speed_floor().map(|f| f.ratio), Some(ratio), "{spec}");
            let meta = BTreeMap::from([(ACTION_SPACE_KEY.to_string(), name.to_string())]);
            let back = ActionSpace::of_metadata(&meta, lo, hi).unwrap();
            assert_eq!(back.name(), name, "{spec}");
            assert_eq!(back.speed_floor(), space.speed_floor(), "{spec}");
            assert_eq!(
                back.shaker_cap_margin(),
                space.shaker_cap_margin(),
                "{spec}"
            );
        }
        assert_eq!(
            ActionSpace::parse("guidance:6:shaker")
                .unwrap()
                .speed_floor(),
            None
        );
        for bad in [
            "guidance:6:speed-0.5",
            "guidance:6:speed-1.2",
            "guidance:6:speed-x",
            "guidance:6:shaker:speed-0.9@450-150",
            "guidance:6:shaker:speed-",
            "surfaces:speed-0.9",
        ] {
            let e = ActionSpace::parse(bad).unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
        for bad in [
            "surfaces:speed-0.9",
            "guidance:speed-2",
            "guidance-shaker:speed-0.9@1-",
        ] {
            let meta = BTreeMap::from([(ACTION_SPACE_KEY.to_string(), bad.to_string())]);
            let e = ActionSpace::of_metadata(&meta, lo, hi).unwrap_err();
            assert!(e.contains(ACTION_SPACE_KEY) && e.contains(bad), "{e}");
        }
    }

    /// The speed protection's cap by hand: 0.5° of pitch below the attitude per m/s of the
    /// predicted airspeed under the floor, none above it, faded with height.
    #[test]
    fn the_speed_floor_caps_below_the_attitude_in_proportion_to_the_deficit() {
        let f = SpeedFloor {
            ratio: 0.85,
            fade_m: Some([150.0, 450.0]),
        };
        let mut o = Observation {
            t_s: 0.0,
            airspeed_mps: 60.0,
            airspeed_rate_mps2: -2.0,
            compensated_airspeed_rate_mps2: 0.0,
            height_m: 500.0,
            vertical_speed_mps: 0.0,
            pitch_rad: 0.3,
            roll_rad: 0.0,
            yaw_rad: 0.0,
            alpha_rad: 0.1,
            beta_rad: 0.0,
            rates_body_radps: [0.0; 3],
            throttle: 1.0,
            elevator_rad: 0.0,
            rudder_rad: 0.0,
            aileron_rad: 0.0,
            f_factor: 0.0,
            f_factor_1km: 0.0,
        };
        // Floor 0.85 × 80 = 68 m/s; predicted 60 − 2 = 58: 10 m/s under → 5° below the attitude.
        let cap = f.cap_rad(&o, 80.0).unwrap();
        assert!((cap - (0.3 - 5f64.to_radians())).abs() < 1e-12, "{cap}");
        // Half-way up the schedule: half of the headroom H = 10° above, half the gain.
        o.height_m = 300.0;
        let cap = f.cap_rad(&o, 80.0).unwrap();
        assert!(
            (cap - (0.3 + 5f64.to_radians() - 2.5f64.to_radians())).abs() < 1e-12,
            "{cap}"
        );
        // At or below LO: none; a rising airspeed gets no lead.
        o.height_m = 150.0;
        assert_eq!(f.cap_rad(&o, 80.0), None);
        o.height_m = 500.0;
        o.airspeed_rate_mps2 = 3.0;
        let cap = f.cap_rad(&o, 80.0).unwrap();
        assert!((cap - (0.3 - 4f64.to_radians())).abs() < 1e-12, "{cap}");
        // At or above the floor (predicted 68, 75 m/s): no cap at all, at every height.
        for (v, h) in [(68.0, 500.0), (75.0, 500.0), (75.0, 160.0)] {
            o.airspeed_mps = v;
            o.height_m = h;
            o.airspeed_rate_mps2 = 0.0;
            assert_eq!(f.cap_rad(&o, 80.0), None, "{v} m/s at {h} m");
        }
        assert_eq!(SpeedFloor::default().cap_rad(&o, 80.0), None);
    }

    #[test]
    fn layouts_parse_and_have_unique_names() {
        for l in ObsLayout::ALL {
            assert_eq!(ObsLayout::parse(l.name()).unwrap(), l);
            let mut names: Vec<_> = l.fields().iter().map(|f| f.name).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), l.len());
        }
        assert!(ObsLayout::parse("pixels").is_err());
        // The paper layout is a prefix of the instruments layout, which is one of the
        // operational layout.
        assert_eq!(&INSTRUMENTS[..5], &PAPER[..]);
        assert_eq!(&OPERATIONAL[..16], &INSTRUMENTS[..]);
    }

    #[test]
    fn action_map_hits_the_profile_limits() {
        let ac = Aircraft::b737_800("paper").unwrap();
        let (lo, hi) = action_bounds(&ac.profile);
        assert_eq!(to_physical(&[-1.0; 4], &lo, &hi), lo);
        assert_eq!(to_physical(&[5.0; 4], &lo, &hi), hi);
        let mid = to_physical(&[0.0; 4], &lo, &hi);
        assert!((mid[0] - 0.55).abs() < 1e-6, "throttle mid {}", mid[0]);
        assert!(mid[1].abs() < 1e-7, "elevator mid {}", mid[1]);
        assert!((hi[1] - 15f32.to_radians()).abs() < 1e-6);
        assert!((hi[2] - 20f32.to_radians()).abs() < 1e-6);
    }

    #[test]
    fn bounds_name_their_action_space_and_nothing_else() {
        let ac = Aircraft::b737_800("paper").unwrap();
        let p = &ac.profile;
        let (lo, hi) = action_bounds(p);
        assert_eq!(
            ActionSpace::of_bounds(&lo, &hi, p),
            Some(ActionSpace::Surfaces)
        );
        for deg in [0.0f32, 6.0, 8.5, 15.0] {
            let space = ActionSpace::parse(&format!("guidance:{deg}")).unwrap();
            let (lo, hi) = space.bounds(p);
            // By hand: TOGA alone, centre ± 10°, the rudder ± 5°, the bank ± 15°.
            assert_eq!((lo[0], hi[0]), (1.0, 1.0));
            assert!((lo[1] - (deg - 10.0f32).to_radians()).abs() < 1e-6);
            assert!((hi[1] - (deg + 10.0f32).to_radians()).abs() < 1e-6);
            assert!((hi[2] - 5f32.to_radians()).abs() < 1e-7 && lo[2] == -hi[2]);
            assert!((hi[3] - 15f32.to_radians()).abs() < 1e-7 && lo[3] == -hi[3]);
            match ActionSpace::of_bounds(&lo, &hi, p) {
                Some(ActionSpace::Guidance {
                    pitch_centre_rad, ..
                }) => {
                    assert!(
                        (pitch_centre_rad.to_degrees() - f64::from(deg)).abs() < 1e-5,
                        "{deg}"
                    );
                }
                other => panic!("guidance:{deg}: {other:?}"),
            }
        }
        let (glo, ghi) = ActionSpace::parse("guidance:6").unwrap().bounds(p);
        let broken: [(usize, bool, f32); 5] = [
            (0, true, 0.9),                 // throttle below TOGA
            (1, true, glo[1] + 0.01),       // a pitch range narrower than ± 10°
            (2, false, 0.2),                // more rudder than 5°
            (3, false, 0.5),                // more bank than 15°
            (1, false, 40f32.to_radians()), // centre outside 0..15°
        ];
        for (i, is_low, v) in broken {
            let (mut l, mut h) = (glo, ghi);
            if is_low {
                l[i] = v
            } else {
                h[i] = v
            }
            assert_eq!(ActionSpace::of_bounds(&l, &h, p), None, "channel {i} = {v}");
        }
        // A centre of 20° (± 10°) is outside the parse range.
        let far = ActionSpace::Guidance {
            pitch_centre_rad: 20f64.to_radians(),
            shaker_cap: false,
            shaker_margin: CapMargin::default(),
            speed_floor: SpeedFloor::default(),
        };
        let (l, h) = far.bounds(p);
        assert_eq!(ActionSpace::of_bounds(&l, &h, p), None);
    }

    #[test]
    fn heading_is_a_wrapped_deviation() {
        let mut o = Observation {
            t_s: 0.0,
            airspeed_mps: 75.0,
            airspeed_rate_mps2: -1.0,
            compensated_airspeed_rate_mps2: 0.0,
            height_m: 500.0,
            vertical_speed_mps: -3.0,
            pitch_rad: 0.1,
            roll_rad: 0.02,
            yaw_rad: 6.2,
            rates_body_radps: [0.01, 0.02, 0.03],
            alpha_rad: 0.12,
            beta_rad: 0.001,
            throttle: 0.4,
            elevator_rad: -0.02,
            aileron_rad: 0.003,
            rudder_rad: 0.004,
            f_factor: 0.0,
            f_factor_1km: 0.0,
        };
        let mut v = vec![0.0f32; ObsLayout::Instruments.len()];
        ObsLayout::Instruments.write(&o, 0.0, &mut v);
        assert!((v[3] - (6.2 - std::f32::consts::TAU)).abs() < 1e-5);
        assert_eq!(v[13], -0.02);
        assert_eq!(
            v[14], 0.004,
            "rudder before aileron, as in the action order"
        );
        o.yaw_rad = 0.5;
        let mut p = vec![0.0f32; 5];
        ObsLayout::Paper.write(&o, 0.4, &mut p);
        assert!((p[3] - 0.1).abs() < 1e-6);
        assert_eq!(&p[..3], &[75.0, 500.0, 0.1]);
        o.f_factor = 0.12;
        o.f_factor_1km = 0.08;
        let mut q = vec![0.0f32; ObsLayout::Operational.len()];
        ObsLayout::Operational.write(&o, 0.4, &mut q);
        let mut i = vec![0.0f32; ObsLayout::Instruments.len()];
        ObsLayout::Instruments.write(&o, 0.4, &mut i);
        assert_eq!(&q[..16], &i[..], "operational extends instruments");
        assert_eq!(&q[16..], &[0.12, 0.08]);
    }
}
