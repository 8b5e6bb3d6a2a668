//! The SOP (`policies/sop.toml`, DESIGN.md "SOP file"): a trigger and ordered IF–THEN rules over
//! named flight-deck instruments in pilot units, with the action of each rule (thrust setting,
//! pitch target or pitch direction, wings level) and the provenance of the distillation.
//!
//! # File format (`format = "shearguard-sop/1"`)
//! ```toml
//! format = "shearguard-sop/1"
//! title = "Windshear escape"
//!
//! [trigger]
//! warning = true                     # the SOP starts at the windshear warning
//! source = "distilled: ..."          # optional
//! accuracy = 0.93                    # optional
//! if = { airspeed_rate_mps2 = { at_most = -1.0 } }   # optional, what the data show at the warning
//!
//! [[rule]]
//! id = 1
//! if = { airspeed_kt = { above = 130.0, at_most = 145.0 }, pitch_deg = { at_most = 12.5 } }
//! then = { thrust = "toga", pitch_target_deg = 15.0, roll = "wings-level" }
//! stats = { samples = 1234.0, share = 0.21, target_std_deg = 1.2, thrust_purity = 0.98, mode = "TOGA/UP" }
//!
//! [provenance]
//! source = "distilled"
//! ...
//! ```
//!
//! * Instruments (the keys of `if`, units in the key): `airspeed_kt` (true airspeed, as the
//!   observation carries it; at the paper's 500 m the indicated airspeed is about 2.5 % lower),
//!   `airspeed_rate_mps2` (its trend), `height_ft` (radio altitude), `vertical_speed_fpm`,
//!   `pitch_deg`, `roll_deg`, `alpha_deg` (needs an AoA indicator), `f_factor` (the windshear
//!   system's hazard index, dimensionless).
//! * An interval is `above < x ≤ at_most` (the tree's `x ≤ threshold` goes left), either bound
//!   optional; all of a rule's intervals must hold (AND).
//! * Rules are tried in order; the first that holds applies. Rules distilled from a tree
//!   partition the instrument space, so at most one holds (up to the rounding of thresholds to
//!   pilot precision, which is done once per tree node so the partition survives).
//! * Actions: `thrust` is `toga` (lever to the stop), `hold` (leave the lever), or `reduce` with
//!   `thrust_lever_pct` (lever to that percentage of its travel); exactly one of
//!   `pitch_target_deg` (fly the attitude to that target at a normal rate) or `pitch`
//!   (`up`/`hold`/`down`: a direction at the normal rate); `roll = "wings-level"`.
//!
//! Parsing is strict: unknown keys are refused (the error names the key), values are checked
//! against their ranges (the error names the field, e.g. `rule[2].then.pitch_target_deg`), and
//! all pilot text is ASCII with every advisory line ≤ 50 characters.

use serde::{Deserialize, Serialize};
use shearguard_core::contract::Observation;
use shearguard_core::units;
use std::fmt::Write as _;
use std::path::Path;

/// The format tag of this version of the file.
pub const FORMAT: &str = "shearguard-sop/1";
/// The longest advisory line (a MAVLink STATUSTEXT without chunking), characters.
pub const LINE_LEN: usize = 50;
/// The normal pitch rate a pilot rotates at (the FAA/Boeing "normal rate", 2.5°/s), deg/s.
pub const PILOT_PITCH_RATE_DEGPS: f64 = 2.5;
/// Pitch targets must lie in this range, deg.
pub const PITCH_TARGET_RANGE_DEG: [f64; 2] = [-10.0, 30.0];
/// The reduced-thrust lever setting must lie in this range, % of travel.
pub const LEVER_RANGE_PCT: [f64; 2] = [10.0, 100.0];
/// The most rules an SOP may have.
pub const MAX_RULES: usize = 16;

/// A malformed or unreadable SOP. Names the file and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SopError {
    /// The file cannot be read.
    #[error("{path}: cannot read: {cause}")]
    Io {
        /// The file.
        path: String,
        /// Cause (in the message, so that the follower's and the daemon's one-line errors carry
        /// it).
        cause: std::io::Error,
    },
    /// TOML syntax, an unknown key, a missing key or a wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// A value out of range or inconsistent.
    #[error("{path}: {field}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The field, e.g. `rule[2].then.pitch_target_deg`.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// A flight-deck instrument an SOP condition can name, with its pilot unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Instrument {
    /// True airspeed, kt.
    AirspeedKt,
    /// Airspeed trend, m/s².
    AirspeedRateMps2,
    /// Radio altitude, ft.
    HeightFt,
    /// Vertical speed, ft/min (positive up).
    VerticalSpeedFpm,
    /// Pitch attitude, deg.
    PitchDeg,
    /// Bank, deg (positive right).
    RollDeg,
    /// Angle of attack, deg.
    AlphaDeg,
    /// F-factor (dimensionless).
    FFactor,
}

impl Instrument {
    /// All instruments, in file order.
    pub const ALL: [Instrument; 8] = [
        Instrument::AirspeedKt,
        Instrument::AirspeedRateMps2,
        Instrument::HeightFt,
        Instrument::VerticalSpeedFpm,
        Instrument::PitchDeg,
        Instrument::RollDeg,
        Instrument::AlphaDeg,
        Instrument::FFactor,
    ];

    /// The key in the file (pilot unit in the name).
    pub fn key(self) -> &'static str {
        match self {
            Instrument::AirspeedKt => "airspeed_kt",
            Instrument::AirspeedRateMps2 => "airspeed_rate_mps2",
            Instrument::HeightFt => "height_ft",
            Instrument::VerticalSpeedFpm => "vertical_speed_fpm",
            Instrument::PitchDeg => "pitch_deg",
            Instrument::RollDeg => "roll_deg",
            Instrument::AlphaDeg => "alpha_deg",
            Instrument::FFactor => "f_factor",
        }
    }

    /// The SI name of the same quantity inside the program.
    pub fn si_name(self) -> &'static str {
        match self {
            Instrument::AirspeedKt => "airspeed_mps",
            Instrument::AirspeedRateMps2 => "airspeed_rate_mps2",
            Instrument::HeightFt => "height_m",
            Instrument::VerticalSpeedFpm => "vertical_speed_mps",
            Instrument::PitchDeg => "pitch_rad",
            Instrument::RollDeg => "roll_rad",
            Instrument::AlphaDeg => "alpha_rad",
            Instrument::FFactor => "f_factor",
        }
    }

    /// The cockpit abbreviation for advisory text.
    pub fn short(self) -> &'static str {
        match self {
            Instrument::AirspeedKt => "SPD",
            Instrument::AirspeedRateMps2 => "SPD TREND",
            Instrument::HeightFt => "HT",
            Instrument::VerticalSpeedFpm => "VS",
            Instrument::PitchDeg => "PITCH",
            Instrument::RollDeg => "BANK",
            Instrument::AlphaDeg => "AOA",
            Instrument::FFactor => "F",
        }
    }

    /// The unit as advisory text (empty for F).
    pub fn unit_text(self) -> &'static str {
        match self {
            Instrument::AirspeedKt => "KT",
            Instrument::AirspeedRateMps2 => "M/S2",
            Instrument::HeightFt => "FT",
            Instrument::VerticalSpeedFpm => "FPM",
            Instrument::PitchDeg | Instrument::RollDeg | Instrument::AlphaDeg => "DEG",
            Instrument::FFactor => "",
        }
    }

    /// The unit as Markdown/prose text.
    pub fn unit_prose(self) -> &'static str {
        match self {
            Instrument::AirspeedKt => "kt",
            Instrument::AirspeedRateMps2 => "m/s²",
            Instrument::HeightFt => "ft",
            Instrument::VerticalSpeedFpm => "ft/min",
            Instrument::PitchDeg | Instrument::RollDeg | Instrument::AlphaDeg => "°",
            Instrument::FFactor => "",
        }
    }

    /// A readable name for prose.
    pub fn prose(self) -> &'static str {
        match self {
            Instrument::AirspeedKt => "airspeed",
            Instrument::AirspeedRateMps2 => "airspeed trend",
            Instrument::HeightFt => "radio altitude",
            Instrument::VerticalSpeedFpm => "vertical speed",
            Instrument::PitchDeg => "pitch",
            Instrument::RollDeg => "bank",
            Instrument::AlphaDeg => "angle of attack",
            Instrument::FFactor => "F-factor",
        }
    }

    /// The SI value → the pilot unit.
    pub fn from_si(self, v: f64) -> f64 {
        match self {
            Instrument::AirspeedKt => units::mps_to_kt(v),
            Instrument::HeightFt => units::m_to_ft(v),
            Instrument::VerticalSpeedFpm => v / units::MPS_PER_FPM,
            Instrument::PitchDeg | Instrument::RollDeg | Instrument::AlphaDeg => v.to_degrees(),
            Instrument::AirspeedRateMps2 | Instrument::FFactor => v,
        }
    }

    /// The pilot unit → SI.
    pub fn to_si(self, v: f64) -> f64 {
        match self {
            Instrument::AirspeedKt => units::kt_to_mps(v),
            Instrument::HeightFt => units::ft_to_m(v),
            Instrument::VerticalSpeedFpm => v * units::MPS_PER_FPM,
            Instrument::PitchDeg | Instrument::RollDeg | Instrument::AlphaDeg => v.to_radians(),
            Instrument::AirspeedRateMps2 | Instrument::FFactor => v,
        }
    }

    /// The SI reading of the instrument.
    pub fn read_si(self, o: &Observation) -> f64 {
        match self {
            Instrument::AirspeedKt => o.airspeed_mps,
            Instrument::AirspeedRateMps2 => o.airspeed_rate_mps2,
            Instrument::HeightFt => o.height_m,
            Instrument::VerticalSpeedFpm => o.vertical_speed_mps,
            Instrument::PitchDeg => o.pitch_rad,
            Instrument::RollDeg => o.roll_rad,
            Instrument::AlphaDeg => o.alpha_rad,
            Instrument::FFactor => o.f_factor,
        }
    }

    /// The reading in the pilot unit.
    pub fn read(self, o: &Observation) -> f64 {
        self.from_si(self.read_si(o))
    }

    /// The precision a pilot reads the instrument to (thresholds are rounded to it).
    pub fn precision(self) -> f64 {
        match self {
            Instrument::AirspeedKt => 1.0,
            Instrument::AirspeedRateMps2 => 0.1,
            Instrument::HeightFt => 10.0,
            Instrument::VerticalSpeedFpm => 50.0,
            Instrument::PitchDeg => 0.5,
            Instrument::RollDeg => 1.0,
            Instrument::AlphaDeg => 0.5,
            Instrument::FFactor => 0.01,
        }
    }

    /// `v` rounded to the instrument's precision (and cleaned of binary noise).
    pub fn round(self, v: f64) -> f64 {
        round_to(v, self.precision())
    }
}

/// `v` rounded to a multiple of `step`, printed cleanly (`0.30000000000000004` → `0.3`).
pub fn round_to(v: f64, step: f64) -> f64 {
    let k = (v / step).round();
    // Re-parse through a decimal string with the step's decimals to drop binary noise.
    let decimals = decimals_of(step);
    format!("{:.*}", decimals, k * step)
        .parse::<f64>()
        .unwrap_or(k * step)
}

fn decimals_of(step: f64) -> usize {
    let mut d = 0;
    let mut s = step;
    while d < 6 && (s - s.round()).abs() > 1e-9 {
        s *= 10.0;
        d += 1;
    }
    d
}

/// `above < x ≤ at_most`, either bound optional.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interval {
    /// Exclusive lower bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub above: Option<f64>,
    /// Inclusive upper bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_most: Option<f64>,
}

impl Interval {
    /// Whether `x` lies in the interval.
    pub fn contains(&self, x: f64) -> bool {
        self.above.is_none_or(|a| x > a) && self.at_most.is_none_or(|b| x <= b)
    }

    /// Whether no value can satisfy it.
    pub fn is_empty(&self) -> bool {
        matches!((self.above, self.at_most), (Some(a), Some(b)) if a >= b)
    }

    /// The intersection with `x ≤ thr` (`le`) or `x > thr`.
    pub fn restrict(&mut self, le: bool, thr: f64) {
        if le {
            self.at_most = Some(self.at_most.map_or(thr, |b| b.min(thr)));
        } else {
            self.above = Some(self.above.map_or(thr, |a| a.max(thr)));
        }
    }
}

/// The conditions of a rule or of the trigger: one optional interval per instrument (AND).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Conditions {
    /// True airspeed, kt.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub airspeed_kt: Option<Interval>,
    /// Airspeed trend, m/s².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub airspeed_rate_mps2: Option<Interval>,
    /// Radio altitude, ft.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_ft: Option<Interval>,
    /// Vertical speed, ft/min.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertical_speed_fpm: Option<Interval>,
    /// Pitch, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_deg: Option<Interval>,
    /// Bank, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_deg: Option<Interval>,
    /// Angle of attack, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_deg: Option<Interval>,
    /// F-factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f_factor: Option<Interval>,
}

impl Conditions {
    /// The interval on `i`, if any.
    pub fn get(&self, i: Instrument) -> Option<Interval> {
        *self.slot(i)
    }

    fn slot(&self, i: Instrument) -> &Option<Interval> {
        match i {
            Instrument::AirspeedKt => &self.airspeed_kt,
            Instrument::AirspeedRateMps2 => &self.airspeed_rate_mps2,
            Instrument::HeightFt => &self.height_ft,
            Instrument::VerticalSpeedFpm => &self.vertical_speed_fpm,
            Instrument::PitchDeg => &self.pitch_deg,
            Instrument::RollDeg => &self.roll_deg,
            Instrument::AlphaDeg => &self.alpha_deg,
            Instrument::FFactor => &self.f_factor,
        }
    }

    /// The interval slot of `i`, to set or restrict.
    pub fn slot_mut(&mut self, i: Instrument) -> &mut Option<Interval> {
        match i {
            Instrument::AirspeedKt => &mut self.airspeed_kt,
            Instrument::AirspeedRateMps2 => &mut self.airspeed_rate_mps2,
            Instrument::HeightFt => &mut self.height_ft,
            Instrument::VerticalSpeedFpm => &mut self.vertical_speed_fpm,
            Instrument::PitchDeg => &mut self.pitch_deg,
            Instrument::RollDeg => &mut self.roll_deg,
            Instrument::AlphaDeg => &mut self.alpha_deg,
            Instrument::FFactor => &mut self.f_factor,
        }
    }

    /// The instruments with an interval, in file order.
    pub fn iter(&self) -> impl Iterator<Item = (Instrument, Interval)> + '_ {
        Instrument::ALL
            .into_iter()
            .filter_map(|i| self.get(i).map(|iv| (i, iv)))
    }

    /// No condition at all (always true).
    pub fn is_empty(&self) -> bool {
        self.iter().next().is_none()
    }

    /// Whether every interval holds for `obs`.
    pub fn holds(&self, obs: &Observation) -> bool {
        self.iter().all(|(i, iv)| iv.contains(i.read(obs)))
    }

    /// Whether some interval is empty (the conditions can never hold).
    pub fn is_unsatisfiable(&self) -> bool {
        self.iter().any(|(_, iv)| iv.is_empty())
    }

    /// The conditions as advisory text: `SPD<=139KT PITCH>12.5DEG` (empty: `ALWAYS`).
    pub fn text(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (i, iv) in self.iter() {
            let u = i.unit_text();
            match (iv.above, iv.at_most) {
                (Some(a), Some(b)) => {
                    out.push(format!("{} {}-{}{u}", i.short(), num_text(a), num_text(b)))
                }
                (Some(a), None) => out.push(format!("{}>{}{u}", i.short(), num_text(a))),
                (None, Some(b)) => out.push(format!("{}<={}{u}", i.short(), num_text(b))),
                (None, None) => {}
            }
        }
        out
    }

    /// The conditions in prose with units (`airspeed ≤ 139 kt and pitch > 12.5°`).
    pub fn prose(&self) -> String {
        let parts: Vec<String> = self
            .iter()
            .map(|(i, iv)| {
                let u = i.unit_prose();
                let sp = if u.is_empty() || u == "°" { "" } else { " " };
                match (iv.above, iv.at_most) {
                    (Some(a), Some(b)) => format!(
                        "{} > {}{sp}{u} and ≤ {}{sp}{u}",
                        i.prose(),
                        num_text(a),
                        num_text(b)
                    ),
                    (Some(a), None) => format!("{} > {}{sp}{u}", i.prose(), num_text(a)),
                    (None, Some(b)) => format!("{} ≤ {}{sp}{u}", i.prose(), num_text(b)),
                    (None, None) => String::new(),
                }
            })
            .collect();
        if parts.is_empty() {
            "always".into()
        } else {
            parts.join(" and ")
        }
    }
}

/// A number as short text (`15`, `12.5`, `-1.2`).
pub fn num_text(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// A thrust instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Thrust {
    /// Thrust levers to the stop (take-off/go-around).
    Toga,
    /// Leave the levers where they are.
    Hold,
    /// Levers back to `thrust_lever_pct`.
    Reduce,
}

/// A pitch direction (elevator sense): rotate at the normal rate, or hold the attitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PitchDirection {
    /// Nose up at the normal rate.
    Up,
    /// Hold the attitude.
    Hold,
    /// Nose down at the normal rate.
    Down,
}

/// A roll instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Roll {
    /// Wings level.
    WingsLevel,
}

/// What a rule tells the pilot to do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Action {
    /// Thrust.
    pub thrust: Thrust,
    /// Lever setting for `reduce`, % of travel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust_lever_pct: Option<f64>,
    /// Pitch attitude to fly, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_target_deg: Option<f64>,
    /// Pitch direction (instead of a target).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch: Option<PitchDirection>,
    /// Roll.
    pub roll: Roll,
}

impl Action {
    /// The action as advisory text: `TOGA, PITCH 15 DEG, WINGS LEVEL`.
    pub fn text(&self) -> String {
        let thrust = match self.thrust {
            Thrust::Toga => "TOGA".to_string(),
            Thrust::Hold => "HOLD THRUST".to_string(),
            Thrust::Reduce => format!(
                "THRUST {}%",
                num_text(self.thrust_lever_pct.unwrap_or(f64::NAN).round())
            ),
        };
        let pitch = match (self.pitch_target_deg, self.pitch) {
            (Some(p), _) => format!("PITCH {} DEG", num_text(p)),
            (None, Some(PitchDirection::Up)) => "PITCH UP".into(),
            (None, Some(PitchDirection::Hold)) => "HOLD PITCH".into(),
            (None, Some(PitchDirection::Down)) => "PITCH DOWN".into(),
            (None, None) => "HOLD PITCH".into(),
        };
        let roll = match self.roll {
            Roll::WingsLevel => "WINGS LEVEL",
        };
        format!("{thrust}, {pitch}, {roll}")
    }

    /// The action in prose.
    pub fn prose(&self) -> String {
        let thrust = match self.thrust {
            Thrust::Toga => "thrust levers to TOGA".to_string(),
            Thrust::Hold => "leave the thrust levers".to_string(),
            Thrust::Reduce => format!(
                "thrust levers back to {} %",
                num_text(self.thrust_lever_pct.unwrap_or(f64::NAN))
            ),
        };
        let pitch = match (self.pitch_target_deg, self.pitch) {
            (Some(p), _) => format!(
                "fly pitch {}° (at {PILOT_PITCH_RATE_DEGPS}°/s)",
                num_text(p)
            ),
            (None, Some(PitchDirection::Up)) => {
                format!("pitch up at {PILOT_PITCH_RATE_DEGPS}°/s")
            }
            (None, Some(PitchDirection::Down)) => {
                format!("pitch down at {PILOT_PITCH_RATE_DEGPS}°/s")
            }
            (None, _) => "hold the pitch attitude".into(),
        };
        format!("{thrust}; {pitch}; wings level")
    }
}

/// Statistics of a distilled rule (its tree leaf).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleStats {
    /// Training weight (samples) in the leaf.
    pub samples: f64,
    /// Share of all training weight.
    pub share: f64,
    /// Standard deviation of the teacher's pitch target in the leaf, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_std_deg: Option<f64>,
    /// Fraction of the leaf's weight whose thrust mode is the rule's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust_purity: Option<f64>,
    /// The majority synergistic control mode of the leaf (`TOGA/UP`, …).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    /// Fraction of the leaf's weight in that mode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode_purity: Option<f64>,
}

/// One IF–THEN rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// 1-based number, in order.
    pub id: usize,
    /// The conditions (empty: always).
    #[serde(rename = "if", default)]
    pub when: Conditions,
    /// The action.
    pub then: Action,
    /// Distillation statistics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stats: Option<RuleStats>,
}

impl Rule {
    /// The rule's step text: `R1: TOGA, PITCH 15 DEG, WINGS LEVEL`.
    pub fn step_text(&self) -> String {
        format!("R{}: {}", self.id, self.then.text())
    }
}

/// When the SOP starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trigger {
    /// The SOP starts at the windshear warning (the only mode of this version; must be `true`).
    pub warning: bool,
    /// Where the conditions come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// How well the conditions separate escape from approach in the data (fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy: Option<f64>,
    /// The conditions the data show at the trigger (the paper's root node).
    #[serde(rename = "if", default)]
    pub when: Conditions,
}

/// A closed-loop result carried in the provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosedLoopRow {
    /// Controller spec (`sop`, the teacher's, `procedure`, …).
    pub controller: String,
    /// Suite or scenario flown.
    pub suite: String,
    /// Runs.
    pub runs: usize,
    /// Survival fraction.
    pub survival: f64,
    /// Mean of the minimum height, m.
    pub min_height_mean_m: f64,
    /// Worst minimum height, m.
    pub min_height_worst_m: f64,
}

/// Open-loop fidelity carried in the provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoop {
    /// Mean absolute pitch-target error on the teacher's states, deg.
    pub teacher_states_pitch_mae_deg: f64,
    /// Thrust-setting agreement on the teacher's states (fraction).
    pub teacher_states_thrust_agreement: f64,
    /// Mode-tree accuracy on the teacher's states (fraction).
    pub teacher_states_mode_accuracy: f64,
    /// Mean absolute pitch-target error on the SOP's own states (teacher riding along), deg.
    pub sop_states_pitch_mae_deg: f64,
    /// Thrust agreement on the SOP's own states.
    pub sop_states_thrust_agreement: f64,
}

/// Where the SOP came from.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// `distilled` or `hand-written`.
    pub source: String,
    /// Program and version.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<String>,
    /// Git revision of the build.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_revision: Option<String>,
    /// The teacher: a policy file or a controller spec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<String>,
    /// SHA-256 of the policy file (hex), when the teacher is a file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_sha256: Option<String>,
    /// The teacher's controller spec as flown: `onnx:PATH` the policy under the run-time
    /// assurance monitor, `onnx-bare:PATH` the bare policy (absent in files distilled before
    /// the monitor existed, when `onnx:PATH` was the bare policy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher: Option<String>,
    /// The dataset in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset: Option<String>,
    /// Episodes flown by the teacher.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episodes: Option<usize>,
    /// Successful escapes kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episodes_kept: Option<usize>,
    /// Training samples of the selected tree (after aggregation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// Tree inputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features: Option<Vec<String>>,
    /// What the rules' tree predicts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rules_from: Option<String>,
    /// Depth of the rules' tree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tree_depth: Option<usize>,
    /// Leaves of the rules' tree.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tree_leaves: Option<usize>,
    /// W-MSSA settings in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wmssa: Option<String>,
    /// Mode discretisation in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modes: Option<String>,
    /// DAgger iterations run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dagger_iterations: Option<usize>,
    /// The iterate selected (0: behavioural cloning on the teacher's states).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dagger_selected: Option<usize>,
    /// Open-loop fidelity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub open_loop: Option<OpenLoop>,
    /// Closed-loop results.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub closed_loop: Vec<ClosedLoopRow>,
}

/// A standard operating procedure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sop {
    /// Must be [`FORMAT`].
    pub format: String,
    /// Title (ASCII, ≤ 45 characters).
    pub title: String,
    /// When it starts.
    pub trigger: Trigger,
    /// The rules, in order.
    #[serde(rename = "rule")]
    pub rules: Vec<Rule>,
    /// Where it came from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

/// Which rule applies now and what it asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct SopStep {
    /// The rule's id (1-based).
    pub rule: usize,
    /// Advisory text (≤ 50 characters, pilot units).
    pub text: String,
    /// Targets in SI: `("throttle", lever 0–1)` unless the thrust is held, and
    /// `("pitch_target_rad", θ)` or `("pitch_rate_radps", ±rate or 0)`.
    pub targets: Vec<(String, f64)>,
}

impl Sop {
    /// Read and validate an SOP file.
    ///
    /// # Errors
    /// [`SopError`] naming the file and the field.
    pub fn load(path: impl AsRef<Path>) -> Result<Sop, SopError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|cause| SopError::Io {
            path: path.display().to_string(),
            cause,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate SOP text (`<string>` in messages).
    ///
    /// # Errors
    /// [`SopError`].
    pub fn from_toml_str(text: &str) -> Result<Sop, SopError> {
        Self::parse(text, "<string>")
    }

    /// Parse and validate SOP text, naming `path` in messages.
    ///
    /// # Errors
    /// [`SopError`].
    pub fn parse(text: &str, path: &str) -> Result<Sop, SopError> {
        let sop: Sop = toml::from_str(text).map_err(|e| SopError::Parse {
            path: path.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        sop.validate(path)?;
        Ok(sop)
    }

    /// Check ranges and consistency.
    ///
    /// # Errors
    /// [`SopError::Invalid`] naming the field.
    pub fn validate(&self, path: &str) -> Result<(), SopError> {
        let bad = |field: String, reason: String| SopError::Invalid {
            path: path.to_string(),
            field,
            reason,
        };
        if self.format != FORMAT {
            return Err(bad(
                "format".into(),
                format!("`{}` is not `{FORMAT}`", self.format),
            ));
        }
        if self.title.trim().is_empty() || !self.title.is_ascii() || self.title.len() > 45 {
            return Err(bad(
                "title".into(),
                "must be non-empty ASCII of at most 45 characters".into(),
            ));
        }
        if !self.trigger.warning {
            return Err(bad(
                "trigger.warning".into(),
                "must be true (this version starts the SOP at the windshear warning)".into(),
            ));
        }
        if let Some(a) = self.trigger.accuracy
            && !(0.0..=1.0).contains(&a)
        {
            return Err(bad("trigger.accuracy".into(), format!("{a} outside 0..1")));
        }
        check_conditions(&self.trigger.when, "trigger.if", &bad)?;
        if self.rules.is_empty() {
            return Err(bad("rule".into(), "at least one rule is needed".into()));
        }
        if self.rules.len() > MAX_RULES {
            return Err(bad(
                "rule".into(),
                format!("{} rules; at most {MAX_RULES}", self.rules.len()),
            ));
        }
        for (k, r) in self.rules.iter().enumerate() {
            let f = |s: &str| format!("rule[{}].{s}", k + 1);
            if r.id != k + 1 {
                return Err(bad(
                    f("id"),
                    format!("is {}; rules are numbered 1, 2, … in order", r.id),
                ));
            }
            check_conditions(&r.when, &f("if"), &bad)?;
            let a = &r.then;
            match (a.thrust, a.thrust_lever_pct) {
                (Thrust::Reduce, Some(p)) => {
                    if !(p.is_finite() && (LEVER_RANGE_PCT[0]..=LEVER_RANGE_PCT[1]).contains(&p)) {
                        return Err(bad(
                            f("then.thrust_lever_pct"),
                            format!(
                                "{p} outside {}..{} %",
                                LEVER_RANGE_PCT[0], LEVER_RANGE_PCT[1]
                            ),
                        ));
                    }
                }
                (Thrust::Reduce, None) => {
                    return Err(bad(
                        f("then.thrust_lever_pct"),
                        "thrust = \"reduce\" needs a lever setting".into(),
                    ));
                }
                (_, Some(_)) => {
                    return Err(bad(
                        f("then.thrust_lever_pct"),
                        "only thrust = \"reduce\" takes a lever setting".into(),
                    ));
                }
                (_, None) => {}
            }
            match (a.pitch_target_deg, a.pitch) {
                (Some(_), Some(_)) => {
                    return Err(bad(
                        f("then"),
                        "give either pitch_target_deg or pitch, not both".into(),
                    ));
                }
                (None, None) => {
                    return Err(bad(
                        f("then"),
                        "needs pitch_target_deg or pitch (up/hold/down)".into(),
                    ));
                }
                (Some(p), None) => {
                    if !(p.is_finite()
                        && (PITCH_TARGET_RANGE_DEG[0]..=PITCH_TARGET_RANGE_DEG[1]).contains(&p))
                    {
                        return Err(bad(
                            f("then.pitch_target_deg"),
                            format!(
                                "{p} outside {}..{} deg",
                                PITCH_TARGET_RANGE_DEG[0], PITCH_TARGET_RANGE_DEG[1]
                            ),
                        ));
                    }
                }
                (None, Some(_)) => {}
            }
            if let Some(s) = &r.stats {
                if !(s.samples.is_finite() && s.samples >= 0.0) {
                    return Err(bad(f("stats.samples"), "must be ≥ 0".into()));
                }
                for (name, v) in [
                    ("share", Some(s.share)),
                    ("thrust_purity", s.thrust_purity),
                    ("mode_purity", s.mode_purity),
                ] {
                    if let Some(v) = v
                        && !(0.0..=1.0).contains(&v)
                    {
                        return Err(bad(
                            f(&format!("stats.{name}")),
                            format!("{v} outside 0..1"),
                        ));
                    }
                }
                if let Some(m) = &s.mode
                    && !m.is_ascii()
                {
                    return Err(bad(f("stats.mode"), "must be ASCII".into()));
                }
            }
            let t = r.step_text();
            if t.len() > LINE_LEN {
                return Err(bad(
                    f("then"),
                    format!("step text `{t}` is longer than {LINE_LEN} characters"),
                ));
            }
        }
        if let Some(p) = &self.provenance {
            if p.source.trim().is_empty() {
                return Err(bad("provenance.source".into(), "must not be empty".into()));
            }
            if let Some(h) = &p.policy_sha256
                && !(h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit()))
            {
                return Err(bad(
                    "provenance.policy_sha256".into(),
                    "must be 64 hexadecimal digits".into(),
                ));
            }
            for (k, row) in p.closed_loop.iter().enumerate() {
                if !(0.0..=1.0).contains(&row.survival) {
                    return Err(bad(
                        format!("provenance.closed_loop[{}].survival", k + 1),
                        format!("{} outside 0..1", row.survival),
                    ));
                }
            }
        }
        for (k, l) in self.advisory_lines().iter().enumerate() {
            if l.len() > LINE_LEN || !l.is_ascii() {
                return Err(bad(
                    format!("advisory line {}", k + 1),
                    format!("`{l}` is not ASCII of at most {LINE_LEN} characters"),
                ));
            }
        }
        Ok(())
    }

    /// The trigger as text: `WINDSHEAR WARNING` plus what the data show at it.
    pub fn trigger_text(&self) -> String {
        let c = self.trigger.when.text();
        if c.is_empty() {
            "AT WINDSHEAR WARNING".into()
        } else {
            format!("AT WINDSHEAR WARNING ({})", c.join(" AND "))
        }
    }

    /// The first rule whose conditions hold for `obs`, as a step.
    pub fn step(&self, obs: &Observation) -> Option<SopStep> {
        let r = self.rule_at(obs)?;
        Some(SopStep {
            rule: r.id,
            text: r.step_text(),
            targets: targets_of(&r.then),
        })
    }

    /// The first rule whose conditions hold for `obs`.
    pub fn rule_at(&self, obs: &Observation) -> Option<&Rule> {
        self.rules.iter().find(|r| r.when.holds(obs))
    }

    /// The whole SOP as advisory lines (ASCII, each ≤ 50 characters): the title, the trigger,
    /// then per rule its conditions (`R1 IF …`, continued on `   AND …` lines) and its action
    /// (`R1 THEN …`).
    pub fn advisory_lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        out.extend(wrap_words(&format!("SOP: {}", self.title.to_uppercase())));
        let trig = self.trigger.when.text();
        if trig.is_empty() {
            out.push("TRIGGER: WINDSHEAR WARNING".into());
        } else {
            out.push("TRIGGER: WINDSHEAR WARNING, SEEN AT IT:".into());
            push_conditions(&mut out, "  ", &trig);
        }
        for r in &self.rules {
            let c = r.when.text();
            if c.is_empty() {
                out.push(format!("R{} ALWAYS", r.id));
            } else {
                push_conditions(&mut out, &format!("R{} IF ", r.id), &c);
            }
            out.extend(wrap_words(&format!("R{} THEN {}", r.id, r.then.text())));
        }
        out
    }

    /// The SOP as TOML text (the format of the module documentation; [`Sop::from_toml_str`]
    /// reads it back to an equal value).
    pub fn to_toml_string(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Windshear escape SOP ({FORMAT}). Pilot units are in the keys; see policies/SOP.md."
        );
        let _ = writeln!(s, "format = {}", tstr(&self.format));
        let _ = writeln!(s, "title = {}", tstr(&self.title));
        let _ = writeln!(s, "\n[trigger]");
        let _ = writeln!(s, "warning = {}", self.trigger.warning);
        if let Some(src) = &self.trigger.source {
            let _ = writeln!(s, "source = {}", tstr(src));
        }
        if let Some(a) = self.trigger.accuracy {
            let _ = writeln!(s, "accuracy = {}", tnum(a));
        }
        if !self.trigger.when.is_empty() {
            let _ = writeln!(s, "if = {}", conditions_toml(&self.trigger.when));
        }
        for r in &self.rules {
            let _ = writeln!(s, "\n[[rule]]");
            let _ = writeln!(s, "id = {}", r.id);
            let _ = writeln!(s, "if = {}", conditions_toml(&r.when));
            let a = &r.then;
            let mut parts = vec![format!(
                "thrust = {}",
                tstr(match a.thrust {
                    Thrust::Toga => "toga",
                    Thrust::Hold => "hold",
                    Thrust::Reduce => "reduce",
                })
            )];
            if let Some(p) = a.thrust_lever_pct {
                parts.push(format!("thrust_lever_pct = {}", tnum(p)));
            }
            if let Some(p) = a.pitch_target_deg {
                parts.push(format!("pitch_target_deg = {}", tnum(p)));
            }
            if let Some(d) = a.pitch {
                parts.push(format!(
                    "pitch = {}",
                    tstr(match d {
                        PitchDirection::Up => "up",
                        PitchDirection::Hold => "hold",
                        PitchDirection::Down => "down",
                    })
                ));
            }
            parts.push(format!(
                "roll = {}",
                tstr(match a.roll {
                    Roll::WingsLevel => "wings-level",
                })
            ));
            let _ = writeln!(s, "then = {{ {} }}", parts.join(", "));
            if let Some(st) = &r.stats {
                let mut p = vec![
                    format!("samples = {}", tnum(st.samples)),
                    format!("share = {}", tnum(st.share)),
                ];
                if let Some(v) = st.target_std_deg {
                    p.push(format!("target_std_deg = {}", tnum(v)));
                }
                if let Some(v) = st.thrust_purity {
                    p.push(format!("thrust_purity = {}", tnum(v)));
                }
                if let Some(v) = &st.mode {
                    p.push(format!("mode = {}", tstr(v)));
                }
                if let Some(v) = st.mode_purity {
                    p.push(format!("mode_purity = {}", tnum(v)));
                }
                let _ = writeln!(s, "stats = {{ {} }}", p.join(", "));
            }
        }
        if let Some(p) = &self.provenance {
            let _ = writeln!(s, "\n[provenance]");
            let _ = writeln!(s, "source = {}", tstr(&p.source));
            let opt_s = |s: &mut String, k: &str, v: &Option<String>| {
                if let Some(v) = v {
                    let _ = writeln!(s, "{k} = {}", tstr(v));
                }
            };
            let opt_n = |s: &mut String, k: &str, v: Option<usize>| {
                if let Some(v) = v {
                    let _ = writeln!(s, "{k} = {v}");
                }
            };
            opt_s(&mut s, "generator", &p.generator);
            opt_s(&mut s, "git_revision", &p.git_revision);
            opt_s(&mut s, "policy", &p.policy);
            opt_s(&mut s, "policy_sha256", &p.policy_sha256);
            opt_s(&mut s, "teacher", &p.teacher);
            opt_s(&mut s, "dataset", &p.dataset);
            opt_n(&mut s, "episodes", p.episodes);
            opt_n(&mut s, "episodes_kept", p.episodes_kept);
            opt_n(&mut s, "samples", p.samples);
            if let Some(f) = &p.features {
                let names: Vec<String> = f.iter().map(|x| tstr(x)).collect();
                let _ = writeln!(s, "features = [{}]", names.join(", "));
            }
            opt_s(&mut s, "rules_from", &p.rules_from);
            opt_n(&mut s, "tree_depth", p.tree_depth);
            opt_n(&mut s, "tree_leaves", p.tree_leaves);
            opt_s(&mut s, "wmssa", &p.wmssa);
            opt_s(&mut s, "modes", &p.modes);
            opt_n(&mut s, "dagger_iterations", p.dagger_iterations);
            opt_n(&mut s, "dagger_selected", p.dagger_selected);
            if let Some(o) = &p.open_loop {
                let _ = writeln!(s, "\n[provenance.open_loop]");
                let _ = writeln!(
                    s,
                    "teacher_states_pitch_mae_deg = {}",
                    tnum(o.teacher_states_pitch_mae_deg)
                );
                let _ = writeln!(
                    s,
                    "teacher_states_thrust_agreement = {}",
                    tnum(o.teacher_states_thrust_agreement)
                );
                let _ = writeln!(
                    s,
                    "teacher_states_mode_accuracy = {}",
                    tnum(o.teacher_states_mode_accuracy)
                );
                let _ = writeln!(
                    s,
                    "sop_states_pitch_mae_deg = {}",
                    tnum(o.sop_states_pitch_mae_deg)
                );
                let _ = writeln!(
                    s,
                    "sop_states_thrust_agreement = {}",
                    tnum(o.sop_states_thrust_agreement)
                );
            }
            for row in &p.closed_loop {
                let _ = writeln!(s, "\n[[provenance.closed_loop]]");
                let _ = writeln!(s, "controller = {}", tstr(&row.controller));
                let _ = writeln!(s, "suite = {}", tstr(&row.suite));
                let _ = writeln!(s, "runs = {}", row.runs);
                let _ = writeln!(s, "survival = {}", tnum(row.survival));
                let _ = writeln!(s, "min_height_mean_m = {}", tnum(row.min_height_mean_m));
                let _ = writeln!(s, "min_height_worst_m = {}", tnum(row.min_height_worst_m));
            }
        }
        s
    }

    /// The SOP for pilots as Markdown (`policies/SOP.md`).
    pub fn render_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# {}\n", self.title);
        let src = self
            .provenance
            .as_ref()
            .map(|p| p.source.as_str())
            .unwrap_or("unknown");
        let _ = writeln!(
            s,
            "Standard operating procedure for a windshear (microburst) encounter on final \
             approach, Boeing 737-800 model, {src} (`{FORMAT}`).\n"
        );
        let _ = writeln!(s, "## When\n");
        let _ = writeln!(
            s,
            "At the **windshear warning** (do not wait for the instruments below: they describe \
             what the training data showed when the warning came)."
        );
        if !self.trigger.when.is_empty() {
            let _ = writeln!(
                s,
                "\nIn the data the warning came with {}{}.",
                self.trigger.when.prose(),
                self.trigger
                    .accuracy
                    .map(|a| format!(
                        " (this condition separates escape from approach samples with {:.0} % accuracy)",
                        100.0 * a
                    ))
                    .unwrap_or_default()
            );
        }
        let _ = writeln!(s, "\n## What to do\n");
        let _ = writeln!(
            s,
            "Check the rules from the top; fly the first one whose conditions hold, and \
             re-check as the instruments change. Move the attitude at the normal rate \
             ({PILOT_PITCH_RATE_DEGPS}°/s); no configuration change.\n"
        );
        let _ = writeln!(s, "| rule | if | then | share of the data |");
        let _ = writeln!(s, "|---|---|---|---|");
        for r in &self.rules {
            let share = r
                .stats
                .as_ref()
                .map(|st| format!("{:.0} %", 100.0 * st.share))
                .unwrap_or_else(|| "—".into());
            let _ = writeln!(
                s,
                "| R{} | {} | **{}** ({}) | {share} |",
                r.id,
                r.when.prose(),
                r.then.text(),
                r.then.prose()
            );
        }
        let _ = writeln!(
            s,
            "\nAirspeed is true airspeed (at the paper's 500 m the indicated airspeed is about \
             2.5 % lower); height is the radio altitude; the airspeed trend is in m/s² \
             (1 m/s² ≈ 1.9 kt/s)."
        );
        let _ = writeln!(
            s,
            "\n## Advisory lines (STATUSTEXT, ≤ {LINE_LEN} characters)\n"
        );
        let _ = writeln!(s, "```");
        for l in self.advisory_lines() {
            let _ = writeln!(s, "{l}");
        }
        let _ = writeln!(s, "```");
        if let Some(p) = &self.provenance {
            let _ = writeln!(s, "\n## Provenance\n");
            let kv = |s: &mut String, k: &str, v: Option<String>| {
                if let Some(v) = v {
                    let _ = writeln!(s, "- {k}: {v}");
                }
            };
            kv(&mut s, "source", Some(p.source.clone()));
            kv(&mut s, "teacher", p.policy.clone());
            kv(&mut s, "teacher SHA-256", p.policy_sha256.clone());
            kv(&mut s, "teacher flown as", p.teacher.clone());
            kv(&mut s, "dataset", p.dataset.clone());
            kv(
                &mut s,
                "episodes (kept)",
                p.episodes
                    .map(|e| format!("{e} ({})", p.episodes_kept.unwrap_or(0))),
            );
            kv(&mut s, "samples", p.samples.map(|n| n.to_string()));
            kv(&mut s, "inputs", p.features.as_ref().map(|f| f.join(", ")));
            kv(&mut s, "rules from", p.rules_from.clone());
            kv(
                &mut s,
                "tree",
                p.tree_depth
                    .map(|d| format!("depth {d}, {} leaves", p.tree_leaves.unwrap_or(0))),
            );
            kv(&mut s, "signal reconstruction", p.wmssa.clone());
            kv(&mut s, "control modes", p.modes.clone());
            kv(
                &mut s,
                "closed-loop distillation",
                p.dagger_iterations.map(|k| {
                    format!(
                        "{k} DAgger iterations, iterate {} selected",
                        p.dagger_selected.unwrap_or(0)
                    )
                }),
            );
            kv(&mut s, "generator", p.generator.clone());
            kv(&mut s, "git revision", p.git_revision.clone());
            if let Some(o) = &p.open_loop {
                let _ = writeln!(s, "\nOpen-loop fidelity (agreement with the teacher):\n");
                let _ = writeln!(s, "| states | pitch target MAE | thrust agreement |");
                let _ = writeln!(s, "|---|---|---|");
                let _ = writeln!(
                    s,
                    "| teacher's | {:.2}° | {:.1} % |",
                    o.teacher_states_pitch_mae_deg,
                    100.0 * o.teacher_states_thrust_agreement
                );
                let _ = writeln!(
                    s,
                    "| SOP's own | {:.2}° | {:.1} % |",
                    o.sop_states_pitch_mae_deg,
                    100.0 * o.sop_states_thrust_agreement
                );
                let _ = writeln!(
                    s,
                    "\nMode tree accuracy on the teacher's states: {:.1} %.",
                    100.0 * o.teacher_states_mode_accuracy
                );
            }
            if !p.closed_loop.is_empty() {
                let _ = writeln!(s, "\nClosed loop:\n");
                let _ = writeln!(
                    s,
                    "| controller | suite | runs | survival | min height mean / worst |"
                );
                let _ = writeln!(s, "|---|---|---|---|---|");
                for r in &p.closed_loop {
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {:.1} % | {:.0} / {:.0} ft ({:.1} / {:.1} m) |",
                        r.controller,
                        r.suite,
                        r.runs,
                        100.0 * r.survival,
                        units::m_to_ft(r.min_height_mean_m),
                        units::m_to_ft(r.min_height_worst_m),
                        r.min_height_mean_m,
                        r.min_height_worst_m
                    );
                }
            }
        }
        s
    }
}

/// The SI targets of an action.
pub fn targets_of(a: &Action) -> Vec<(String, f64)> {
    let mut t = Vec::new();
    match a.thrust {
        Thrust::Toga => t.push(("throttle".to_string(), 1.0)),
        Thrust::Reduce => t.push((
            "throttle".to_string(),
            a.thrust_lever_pct.unwrap_or(100.0) / 100.0,
        )),
        Thrust::Hold => {}
    }
    match (a.pitch_target_deg, a.pitch) {
        (Some(p), _) => t.push(("pitch_target_rad".to_string(), p.to_radians())),
        (None, Some(d)) => {
            let r = PILOT_PITCH_RATE_DEGPS.to_radians();
            t.push((
                "pitch_rate_radps".to_string(),
                match d {
                    PitchDirection::Up => r,
                    PitchDirection::Hold => 0.0,
                    PitchDirection::Down => -r,
                },
            ));
        }
        (None, None) => t.push(("pitch_rate_radps".to_string(), 0.0)),
    }
    t
}

fn check_conditions(
    c: &Conditions,
    field: &str,
    bad: &dyn Fn(String, String) -> SopError,
) -> Result<(), SopError> {
    for (i, iv) in c.iter() {
        let f = format!("{field}.{}", i.key());
        if iv.above.is_none() && iv.at_most.is_none() {
            return Err(bad(f, "needs `above` or `at_most`".into()));
        }
        for (k, v) in [("above", iv.above), ("at_most", iv.at_most)] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(bad(format!("{f}.{k}"), format!("{v} is not finite")));
            }
        }
        if iv.is_empty() {
            return Err(bad(
                f,
                format!(
                    "empty interval ({} < x <= {})",
                    iv.above.unwrap_or(f64::NAN),
                    iv.at_most.unwrap_or(f64::NAN)
                ),
            ));
        }
    }
    Ok(())
}

/// Lines of conditions: `prefix` + as many as fit, then `   AND …` continuation lines.
fn push_conditions(out: &mut Vec<String>, prefix: &str, conds: &[String]) {
    let mut line = prefix.to_string();
    let mut first = true;
    for c in conds {
        let sep = if first { "" } else { " AND " };
        if line.len() + sep.len() + c.len() > LINE_LEN && !first {
            out.push(line);
            line = format!("   AND {c}");
        } else {
            line.push_str(sep);
            line.push_str(c);
        }
        first = false;
    }
    // A single condition longer than a line cannot occur (the longest is ~30 characters), but
    // wrap anyway so the bound always holds.
    out.extend(wrap_words(&line));
}

/// Split text at spaces into lines of at most [`LINE_LEN`] characters (ASCII; a word longer than
/// a line is cut).
pub fn wrap_words(text: &str) -> Vec<String> {
    let text: String = text
        .chars()
        .map(|c| if c.is_ascii() { c } else { '?' })
        .collect();
    let mut out = Vec::new();
    let mut line = String::new();
    for w in text.split(' ').filter(|w| !w.is_empty()) {
        let mut w = w.to_string();
        while w.len() > LINE_LEN {
            if !line.is_empty() {
                out.push(std::mem::take(&mut line));
            }
            let rest = w.split_off(LINE_LEN);
            out.push(w);
            w = rest;
        }
        if line.is_empty() {
            line = w;
        } else if line.len() + 1 + w.len() <= LINE_LEN {
            line.push(' ');
            line.push_str(&w);
        } else {
            out.push(std::mem::replace(&mut line, w));
        }
    }
    if !line.is_empty() {
        out.push(line);
    }
    out
}

fn tstr(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn tnum(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

fn conditions_toml(c: &Conditions) -> String {
    let parts: Vec<String> = c
        .iter()
        .map(|(i, iv)| {
            let mut b = Vec::new();
            if let Some(a) = iv.above {
                b.push(format!("above = {}", tnum(a)));
            }
            if let Some(m) = iv.at_most {
                b.push(format!("at_most = {}", tnum(m)));
            }
            format!("{} = {{ {} }}", i.key(), b.join(", "))
        })
        .collect();
    if parts.is_empty() {
        "{}".into()
    } else {
        format!("{{ {} }}", parts.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const HAND: &str = r#"
format = "shearguard-sop/1"
title = "TOGA and pitch 15"

[trigger]
warning = true

[[rule]]
id = 1
if = {}
then = { thrust = "toga", pitch_target_deg = 15.0, roll = "wings-level" }
"#;

    fn obs() -> Observation {
        Observation {
            t_s: 12.0,
            airspeed_mps: 70.0,
            airspeed_rate_mps2: -1.5,
            height_m: 450.0,
            vertical_speed_mps: -4.0,
            pitch_rad: 10f64.to_radians(),
            roll_rad: 0.0,
            yaw_rad: 0.0,
            rates_body_radps: [0.0; 3],
            alpha_rad: 9f64.to_radians(),
            beta_rad: 0.0,
            throttle: 1.0,
            elevator_rad: 0.0,
            aileron_rad: 0.0,
            rudder_rad: 0.0,
            f_factor: 0.12,
            f_factor_1km: 0.1,
        }
    }

    fn two_rules() -> Sop {
        let mut c1 = Conditions::default();
        *c1.slot_mut(Instrument::AirspeedKt) = Some(Interval {
            above: None,
            at_most: Some(135.0),
        });
        *c1.slot_mut(Instrument::PitchDeg) = Some(Interval {
            above: Some(12.5),
            at_most: None,
        });
        Sop {
            format: FORMAT.into(),
            title: "Test SOP".into(),
            trigger: Trigger {
                warning: true,
                source: Some("test".into()),
                accuracy: Some(0.9),
                when: {
                    let mut c = Conditions::default();
                    *c.slot_mut(Instrument::AirspeedRateMps2) = Some(Interval {
                        above: None,
                        at_most: Some(-1.0),
                    });
                    c
                },
            },
            rules: vec![
                Rule {
                    id: 1,
                    when: c1,
                    then: Action {
                        thrust: Thrust::Toga,
                        thrust_lever_pct: None,
                        pitch_target_deg: Some(8.5),
                        pitch: None,
                        roll: Roll::WingsLevel,
                    },
                    stats: Some(RuleStats {
                        samples: 120.0,
                        share: 0.25,
                        target_std_deg: Some(1.25),
                        thrust_purity: Some(1.0),
                        mode: Some("TOGA/DOWN".into()),
                        mode_purity: Some(0.7),
                    }),
                },
                Rule {
                    id: 2,
                    when: Conditions::default(),
                    then: Action {
                        thrust: Thrust::Reduce,
                        thrust_lever_pct: Some(60.0),
                        pitch_target_deg: None,
                        pitch: Some(PitchDirection::Up),
                        roll: Roll::WingsLevel,
                    },
                    stats: None,
                },
            ],
            provenance: Some(Provenance {
                source: "hand-written".into(),
                policy_sha256: Some("ab".repeat(32)),
                teacher: Some("onnx-bare:p.onnx".into()),
                features: Some(vec!["airspeed_mps".into()]),
                closed_loop: vec![ClosedLoopRow {
                    controller: "sop".into(),
                    suite: "x \"quoted\"".into(),
                    runs: 3,
                    survival: 2.0 / 3.0,
                    min_height_mean_m: 400.123456789,
                    min_height_worst_m: 300.0,
                }],
                open_loop: Some(OpenLoop {
                    teacher_states_pitch_mae_deg: 0.1,
                    teacher_states_thrust_agreement: 0.99,
                    teacher_states_mode_accuracy: 0.8,
                    sop_states_pitch_mae_deg: 0.2,
                    sop_states_thrust_agreement: 0.95,
                }),
                ..Default::default()
            }),
        }
    }

    #[test]
    fn toml_round_trip_is_exact() {
        let s = two_rules();
        let text = s.to_toml_string();
        let back = Sop::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(back, s, "{text}");
        // And the serde serialiser's form reads back too (the format is the data model).
        let via_serde = toml::to_string(&s).unwrap();
        assert_eq!(Sop::from_toml_str(&via_serde).unwrap(), s);
    }

    #[test]
    fn step_picks_the_first_rule_that_holds() {
        let s = two_rules();
        let mut o = obs();
        // 70 m/s = 136.1 kt > 135: rule 1 fails, rule 2 (always) applies.
        let st = s.step(&o).unwrap();
        assert_eq!(st.rule, 2);
        assert_eq!(st.text, "R2: THRUST 60%, PITCH UP, WINGS LEVEL");
        assert_eq!(st.targets[0], ("throttle".to_string(), 0.6));
        assert!((st.targets[1].1 - 2.5f64.to_radians()).abs() < 1e-15);
        o.airspeed_mps = 69.0; // 134.1 kt
        o.pitch_rad = 13f64.to_radians();
        let st = s.step(&o).unwrap();
        assert_eq!(st.rule, 1);
        assert_eq!(st.text, "R1: TOGA, PITCH 8.5 DEG, WINGS LEVEL");
        assert!((st.targets[1].1 - 8.5f64.to_radians()).abs() < 1e-15);
        // Boundaries: `at_most` is inclusive, `above` exclusive.
        o.pitch_rad = 12.5f64.to_radians();
        assert_eq!(s.step(&o).unwrap().rule, 2);
    }

    #[test]
    fn advisory_lines_are_short_ascii() {
        let s = two_rules();
        let lines = s.advisory_lines();
        assert!(lines.len() >= 5);
        for l in &lines {
            assert!(l.len() <= LINE_LEN && l.is_ascii(), "{l}");
        }
        assert!(
            lines
                .iter()
                .any(|l| l == "R1 IF SPD<=135KT AND PITCH>12.5DEG")
        );
        assert!(
            lines
                .iter()
                .any(|l| l == "R1 THEN TOGA, PITCH 8.5 DEG, WINGS LEVEL")
        );
        assert_eq!(s.trigger_text(), "AT WINDSHEAR WARNING (SPD TREND<=-1M/S2)");
        // Many conditions wrap onto continuation lines.
        let mut c = Conditions::default();
        for i in Instrument::ALL {
            *c.slot_mut(i) = Some(Interval {
                above: Some(-1234.5),
                at_most: Some(12345.5),
            });
        }
        let mut out = Vec::new();
        push_conditions(&mut out, "R1 IF ", &c.text());
        assert!(out.len() > 2);
        assert!(out.iter().all(|l| l.len() <= LINE_LEN), "{out:?}");
        assert!(out[1].starts_with("   AND "));
        assert_eq!(wrap_words(&"X".repeat(120)).len(), 3);
    }

    #[test]
    fn hand_written_sop_parses() {
        let s = Sop::from_toml_str(HAND).unwrap();
        assert_eq!(s.rules.len(), 1);
        assert_eq!(
            s.step(&obs()).unwrap().text,
            "R1: TOGA, PITCH 15 DEG, WINGS LEVEL"
        );
        assert_eq!(s.trigger_text(), "AT WINDSHEAR WARNING");
    }

    #[test]
    fn strict_errors_name_the_field() {
        let cases: &[(&str, &str, &str)] = &[
            (
                "title = \"TOGA and pitch 15\"",
                "title = \"x\"\ncolour = 1",
                "colour",
            ),
            ("warning = true", "warning = true\nlevel = 2", "level"),
            (
                "if = {}",
                "if = { airspeed_mph = { at_most = 1.0 } }",
                "airspeed_mph",
            ),
            ("if = {}", "if = { height_ft = { below = 1.0 } }", "below"),
            (
                "roll = \"wings-level\"",
                "roll = \"bank-left\"",
                "bank-left",
            ),
            ("thrust = \"toga\"", "thrust = \"max\"", "max"),
            (
                "pitch_target_deg = 15.0",
                "pitch_target_deg = 45.0",
                "rule[1].then.pitch_target_deg",
            ),
            (
                "pitch_target_deg = 15.0",
                "pitch = \"up\", pitch_target_deg = 15.0",
                "rule[1].then",
            ),
            (
                "thrust = \"toga\"",
                "thrust = \"reduce\"",
                "rule[1].then.thrust_lever_pct",
            ),
            ("id = 1", "id = 2", "rule[1].id"),
            (
                "if = {}",
                "if = { pitch_deg = { above = 5.0, at_most = 2.0 } }",
                "rule[1].if.pitch_deg",
            ),
            ("if = {}", "if = { pitch_deg = {} }", "rule[1].if.pitch_deg"),
            (
                "format = \"shearguard-sop/1\"",
                "format = \"sop/0\"",
                "format",
            ),
            ("warning = true", "warning = false", "trigger.warning"),
        ];
        for (from, to, needle) in cases {
            assert!(HAND.contains(from), "{from}");
            let text = HAND.replacen(from, to, 1);
            let e = Sop::from_toml_str(&text).unwrap_err().to_string();
            assert!(e.contains(needle), "`{to}`: {e}");
        }
        let e = Sop::from_toml_str(
            "format = \"shearguard-sop/1\"\ntitle = \"x\"\n[trigger]\nwarning = true\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("rule"), "{e}");
        let e = Sop::load("/nonexistent/sop.toml").unwrap_err().to_string();
        assert!(e.contains("/nonexistent/sop.toml"), "{e}");
    }

    #[test]
    fn instruments_convert_both_ways() {
        for i in Instrument::ALL {
            let v = 1.2345;
            assert!((i.to_si(i.from_si(v)) - v).abs() < 1e-12, "{i:?}");
        }
        assert!((Instrument::AirspeedKt.from_si(75.0) - 145.788).abs() < 1e-3);
        assert!((Instrument::VerticalSpeedFpm.from_si(-5.08) + 1000.0).abs() < 1e-9);
        assert_eq!(round_to(0.1 + 0.2, 0.1), 0.3);
        assert_eq!(Instrument::HeightFt.round(1604.9), 1600.0);
        assert_eq!(Instrument::PitchDeg.round(12.74), 12.5);
        assert_eq!(num_text(-0.0001), "0");
        assert_eq!(num_text(12.5), "12.5");
    }
}
