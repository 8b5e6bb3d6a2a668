//! The instruments an SOP reads (pilot units at the edge), intervals on them, the conditions of a rule.

use super::*;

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

pub(super) fn decimals_of(step: f64) -> usize {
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
