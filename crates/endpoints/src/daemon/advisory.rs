//! The advisory a crew sees: STATUSTEXT lines (chunked per MAVLink) and NAMED_VALUE_FLOAT
//! targets.
//!
//! Until the distilled SOP exists the advisory is **the FAA/Boeing windshear recovery
//! procedure**, and says so in every escape line ("RECOVERY PROCEDURE (FAA/BOEING)"); it is
//! never called a distilled SOP. At the trigger a CRITICAL line "WINDSHEAR ESCAPE: TOGA, PITCH
//! 15, WINGS LVL" (complete within the first 50 bytes, for MAVLink 1 links and one-line HUDs),
//! then the current [`Step`] derived from the instruments and the procedure's state, in pilot
//! units (deg, kt, ft, fpm, suffixed).
//!
//! # STATUSTEXT chunking (docs/mavlink.md#statustext-advisories)
//! Text is ASCII (anything else becomes `?`, so a chunk never splits a character). Up to 50
//! bytes: one message, `id = 0` (a single complete message; exactly 50 bytes needs no NUL).
//! Longer: 50-byte chunks sharing one non-zero `id` (incrementing per long message, wrapping
//! past 0), `chunk_seq` 0, 1, 2…; the last chunk is shorter than 50 bytes, and when the text is
//! an exact multiple of 50 an empty terminating chunk follows. `chunk_seq` is a byte, so text
//! longer than [`MAX_CHUNKED_LEN`] (256 chunks) is cut to it, ending in "...".

use shearguard_core::units;
use shearguard_link::MavMessage;
use shearguard_link::dialect::{MavSeverity, NAMED_VALUE_FLOAT_DATA, STATUSTEXT_DATA};

/// STATUSTEXT `text` length, bytes.
pub const STATUSTEXT_LEN: usize = 50;
/// The longest text a chunked STATUSTEXT can carry: 255 full chunks and a short last one
/// (`chunk_seq` is a u8), bytes.
pub const MAX_CHUNKED_LEN: usize = 256 * STATUSTEXT_LEN - 1;
/// NAMED_VALUE_FLOAT `name` length, bytes.
pub const NAMED_VALUE_LEN: usize = 10;
/// The label every escape line carries.
pub const PROCEDURE_LABEL: &str = "RECOVERY PROCEDURE (FAA/BOEING)";

/// Names of the NAMED_VALUE_FLOAT values (≤ 10 characters).
pub mod names {
    /// 0 nominal, 1 degraded, 2 escape.
    pub const STATE: &str = "ws_state";
    /// Advised pitch, deg.
    pub const PITCH: &str = "ws_pitch";
    /// Advised throttle lever, 0–1.
    pub const THROTTLE: &str = "ws_thr";
    /// Instantaneous F-factor.
    pub const F: &str = "ws_f";
    /// 1-km mean F-factor.
    pub const F_1KM: &str = "ws_f1km";
    /// The alert level: 0 none, 1 caution (increasing-performance shear), 2 warning.
    pub const LEVEL: &str = "ws_level";
}

/// The caution level for increasing-performance shear (headwind or updraft): the 1-km mean F
/// at or below minus the warning level, while armed (TSO-C117a allows an amber caution).
pub const CAUTION_F_1KM: f64 = -shearguard_core::wind::ffactor::F_WARNING_THRESHOLD;

/// The caution line, WARNING severity (≤ 50 bytes): "WINDSHEAR CAUTION: INCREASING PERF F1KM -0.12".
pub fn caution_text(f_factor_1km: f64) -> String {
    format!("WINDSHEAR CAUTION: INCREASING PERF F1KM {f_factor_1km:+.2}")
}

/// The alert level (`ws_level`; docs/mavlink.md#alert-levels).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Increasing-performance shear (headwind, updraft): `ws_level` 1.
    Caution,
    /// Windshear warning (the escape): `ws_level` 2.
    Warning,
}

impl Level {
    /// The `ws_level` value.
    pub fn value(self) -> f64 {
        match self {
            Self::Caution => 1.0,
            Self::Warning => 2.0,
        }
    }

    /// Upper-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Caution => "CAUTION",
            Self::Warning => "WARNING",
        }
    }
}

/// The line said (ERROR, one message of at most 50 bytes) when telemetry goes stale or invalid
/// while an alert is in force: the alert is held, neither cleared nor raised again, until fresh
/// data come back. `reason` is the degradation ([`super::staleness::Degradation`]'s text):
/// "WS DATA STALE: WINDSHEAR WARNING HELD" (a missing or old sample) or "WS DATA INVALID: …".
pub fn held_text(level: Level, reason: &str) -> String {
    let what = if reason.starts_with("STALE") || reason.starts_with("NO ") {
        "STALE"
    } else {
        "INVALID"
    };
    format!("WS DATA {what}: WINDSHEAR {} HELD", level.name())
}

/// The out-of-order notice (NOTICE, at most 50 bytes): `n` of the autopilot's frames came
/// late (reordered or replayed, or an unconfirmed clock going back) and were dropped.
pub fn old_frames_text(n: u64) -> String {
    format!("WS OLD TELEMETRY DROPPED: {} OUT OF ORDER", n.min(99_999))
}

/// Splits advisory text into STATUSTEXT messages and numbers the long ones.
#[derive(Debug, Clone)]
pub struct StatusTextEncoder {
    next_id: u16,
}

impl Default for StatusTextEncoder {
    fn default() -> Self {
        Self { next_id: 1 }
    }
}

impl StatusTextEncoder {
    /// The id the next long message will get.
    pub fn next_id(&self) -> u16 {
        self.next_id
    }

    /// `text` as STATUSTEXT messages of `severity`.
    pub fn encode(&mut self, severity: MavSeverity, text: &str) -> Vec<MavMessage> {
        let bytes: Vec<u8> = text
            .chars()
            .map(|c| if c.is_ascii() { c as u8 } else { b'?' })
            .collect();
        let msg = |chunk: &[u8], id: u16, chunk_seq: u8| {
            let mut data = [0u8; STATUSTEXT_LEN];
            data[..chunk.len()].copy_from_slice(chunk);
            MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: data.into(),
                id,
                chunk_seq,
            })
        };
        if bytes.len() <= STATUSTEXT_LEN {
            return vec![msg(&bytes, 0, 0)];
        }
        let id = self.next_id;
        self.next_id = self.next_id.checked_add(1).unwrap_or(1);
        // chunk_seq is a u8: at most 256 chunks, the last one short. Longer text is cut and
        // ends in "..." (never a wrapped, ambiguous chunk_seq).
        let mut bytes = bytes;
        if bytes.len() > MAX_CHUNKED_LEN {
            bytes.truncate(MAX_CHUNKED_LEN - 3);
            bytes.extend_from_slice(b"...");
        }
        let mut out: Vec<MavMessage> = bytes
            .chunks(STATUSTEXT_LEN)
            .enumerate()
            .map(|(k, c)| msg(c, id, u8::try_from(k).expect("at most 256 chunks")))
            .collect();
        if bytes.len().is_multiple_of(STATUSTEXT_LEN) {
            out.push(msg(&[], id, out.len() as u8));
        }
        out
    }
}

/// NAMED_VALUE_FLOAT `name = value`, or `None` if `value` is non-finite or the name too long.
pub fn named_value(name: &str, value: f64, time_boot_ms: u32) -> Option<MavMessage> {
    (value.is_finite() && name.len() <= NAMED_VALUE_LEN && name.is_ascii()).then(|| {
        MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
            time_boot_ms,
            value: value as f32,
            name: name.into(),
        })
    })
}

/// The instruments an advisory quotes, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instruments {
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Indicated (equivalent) airspeed, m/s.
    pub ias_mps: f64,
    /// Its rate, m/s².
    pub airspeed_rate_mps2: f64,
    /// The compensated energy-loss term (airspeed rate less the along-path inertial
    /// acceleration), m/s².
    pub compensated_airspeed_rate_mps2: f64,
    /// Radio height, m.
    pub height_m: f64,
    /// Vertical speed, m/s up.
    pub vertical_speed_mps: f64,
    /// α, rad.
    pub alpha_rad: f64,
    /// Throttle lever, 0–1.
    pub throttle: f64,
    /// 1-km mean F.
    pub f_factor_1km: f64,
}

impl Instruments {
    /// "PITCH 8 DEG IAS 135 KT H 820 FT VS -1500 FPM".
    pub fn text(&self) -> String {
        format!(
            "PITCH {:.0} DEG IAS {:.0} KT H {:.0} FT VS {:.0} FPM",
            self.pitch_rad.to_degrees(),
            units::mps_to_kt(self.ias_mps),
            units::m_to_ft(self.height_m),
            self.vertical_speed_mps / units::MPS_PER_FPM,
        )
    }
}

/// What the procedure asks for now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Thrust levers not at maximum.
    TogaThrust,
    /// Rotate to the initial pitch, wings level.
    Rotate {
        /// Initial pitch target, deg.
        pitch_deg: f64,
    },
    /// α at (or within a margin of) the stick shaker: hold the attitude that keeps it there.
    AtShaker {
        /// Pitch to hold, deg.
        pitch_deg: f64,
    },
    /// Still descending: increase pitch in small increments.
    IncreasePitch,
    /// Climbing: hold the pitch.
    HoldPitch {
        /// Pitch to hold, deg.
        pitch_deg: f64,
    },
}

/// Margins and targets of [`step_of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLimits {
    /// Maximum throttle lever (the profile's).
    pub throttle_max: f64,
    /// Stick-shaker α, rad.
    pub stick_shaker_alpha_rad: f64,
    /// Initial pitch target, rad.
    pub initial_pitch_rad: f64,
}

/// The current step from the instruments and the procedure's pitch reference (rad).
pub fn step_of(i: &Instruments, pitch_ref_rad: f64, lim: &StepLimits) -> Step {
    let shaker_margin = 1f64.to_radians();
    let pitch_ref_deg = pitch_ref_rad.to_degrees().round();
    if i.throttle < lim.throttle_max - 0.02 {
        Step::TogaThrust
    } else if i.alpha_rad >= lim.stick_shaker_alpha_rad - shaker_margin {
        Step::AtShaker {
            pitch_deg: pitch_ref_deg,
        }
    } else if i.pitch_rad < lim.initial_pitch_rad - 2f64.to_radians() && pitch_ref_rad > i.pitch_rad
    {
        Step::Rotate {
            pitch_deg: lim.initial_pitch_rad.to_degrees().round(),
        }
    } else if i.vertical_speed_mps < 0.0 {
        Step::IncreasePitch
    } else {
        Step::HoldPitch {
            pitch_deg: pitch_ref_deg,
        }
    }
}

impl Step {
    /// The instruction ("PITCH 15 DEG WINGS LEVEL").
    pub fn instruction(&self) -> String {
        match self {
            Self::TogaThrust => "TOGA THRUST".into(),
            Self::Rotate { pitch_deg } => format!("PITCH {pitch_deg:.0} DEG WINGS LEVEL"),
            Self::AtShaker { pitch_deg } => format!("AT SHAKER: HOLD PITCH {pitch_deg:.0} DEG"),
            Self::IncreasePitch => "DESCENDING: INCREASE PITCH 1 DEG".into(),
            Self::HoldPitch { pitch_deg } => format!("CLIMBING: HOLD PITCH {pitch_deg:.0} DEG"),
        }
    }
}

/// The trigger line, CRITICAL.
pub fn trigger_text(cause: &str, i: &Instruments) -> String {
    format!(
        "WINDSHEAR ESCAPE: TOGA, PITCH 15, WINGS LVL | {PROCEDURE_LABEL} | {cause} | {}",
        i.text()
    )
}

/// The cause of a trigger in pilot units.
pub fn cause_text(
    trigger: Option<shearguard_core::contract::detector::Trigger>,
    i: &Instruments,
) -> String {
    use shearguard_core::contract::detector::Trigger;
    // The level and the F estimate follow the cause: "… | WARNING F1KM +0.110".
    let level = format!("WARNING F1KM {:+.3}", i.f_factor_1km);
    let cause: String = match trigger {
        Some(Trigger::EnergyLoss) => format!(
            "ENERGY LOSS {:+.1} KT/S",
            units::mps_to_kt(i.airspeed_rate_mps2)
        ),
        Some(Trigger::CompensatedEnergyLoss) => format!(
            "SHEAR LOSS {:+.1} KT/S",
            units::mps_to_kt(i.compensated_airspeed_rate_mps2)
        ),
        Some(Trigger::FFactorMean) => format!("F-FACTOR 1KM {:.3}", i.f_factor_1km),
        Some(Trigger::FFactorInstant) => "F-FACTOR SUSTAINED".into(),
        Some(Trigger::FFactorSmoothed) => "F-FACTOR LASTING".into(),
        Some(Trigger::FixedTime) | None => "WARNING".into(),
    };
    format!("{cause} | {level}")
}

/// A step line, CRITICAL.
pub fn step_text(step: &Step, i: &Instruments) -> String {
    format!("{} | {} | {PROCEDURE_LABEL}", step.instruction(), i.text())
}

/// The clear line, NOTICE.
pub fn clear_text() -> String {
    format!("WINDSHEAR CLEAR: ACCELERATE, NORMAL CLIMB | {PROCEDURE_LABEL}")
}

/// The degraded line, ERROR.
pub fn degraded_text(reason: &str) -> String {
    format!("WS GUIDANCE UNAVAILABLE: {reason} | IF WINDSHEAR FLY {PROCEDURE_LABEL}")
}

/// The restored line, NOTICE.
pub fn restored_text() -> String {
    "WS GUIDANCE RESTORED".into()
}

/// The text of one STATUSTEXT message.
pub fn statustext_of(m: &MavMessage) -> Option<(MavSeverity, String, u16, u8)> {
    match m {
        MavMessage::STATUSTEXT(d) => Some((
            d.severity,
            d.text.to_str().unwrap_or_default().to_string(),
            d.id,
            d.chunk_seq,
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(n: usize) -> String {
        (0..n).map(|k| char::from(b'A' + (k % 26) as u8)).collect()
    }

    fn parts(ms: &[MavMessage]) -> Vec<(String, u16, u8)> {
        ms.iter()
            .map(|m| {
                let (s, t, id, seq) = statustext_of(m).unwrap();
                assert_eq!(s, MavSeverity::MAV_SEVERITY_CRITICAL);
                (t, id, seq)
            })
            .collect()
    }

    #[test]
    fn chunking_exact_contents() {
        let mut e = StatusTextEncoder::default();
        let c = MavSeverity::MAV_SEVERITY_CRITICAL;
        assert_eq!(parts(&e.encode(c, "")), vec![(String::new(), 0, 0)]);
        assert_eq!(parts(&e.encode(c, &text(49))), vec![(text(49), 0, 0)]);
        assert_eq!(parts(&e.encode(c, &text(50))), vec![(text(50), 0, 0)]);
        let t51 = text(51);
        assert_eq!(
            parts(&e.encode(c, &t51)),
            vec![(t51[..50].to_string(), 1, 0), (t51[50..].to_string(), 1, 1)]
        );
        let t120 = text(120);
        assert_eq!(
            parts(&e.encode(c, &t120)),
            vec![
                (t120[..50].to_string(), 2, 0),
                (t120[50..100].to_string(), 2, 1),
                (t120[100..].to_string(), 2, 2)
            ]
        );
        let t100 = text(100);
        assert_eq!(
            parts(&e.encode(c, &t100)),
            vec![
                (t100[..50].to_string(), 3, 0),
                (t100[50..].to_string(), 3, 1),
                (String::new(), 3, 2)
            ],
            "an exact multiple of 50 ends with an empty chunk"
        );
        assert_eq!(e.next_id(), 4);
        // Raw bytes: a 50-byte chunk has no NUL, a short one is NUL-padded.
        let ms = e.encode(c, &t51);
        let MavMessage::STATUSTEXT(d) = &ms[0] else {
            panic!()
        };
        assert!(d.text.iter().all(|&b| b != 0));
        let MavMessage::STATUSTEXT(d) = &ms[1] else {
            panic!()
        };
        assert_eq!(d.text[1..], [0u8; 49]);
        // Non-ASCII is replaced, so byte chunks never split a character.
        let ms = e.encode(c, "WINDSHEAR — ESCAPE");
        assert_eq!(statustext_of(&ms[0]).unwrap().1, "WINDSHEAR ? ESCAPE");
        // Ids wrap past zero.
        let mut e = StatusTextEncoder { next_id: u16::MAX };
        assert_eq!(parts(&e.encode(c, &t51))[0].1, u16::MAX);
        assert_eq!(parts(&e.encode(c, &t51))[0].1, 1);
        // chunk_seq never wraps: 256 chunks at most, the last one short; longer text is cut
        // and ends in "...".
        let fits = text(MAX_CHUNKED_LEN);
        let p = parts(&e.encode(c, &fits));
        assert_eq!(p.len(), 256);
        assert_eq!(p[255].2, 255);
        assert_eq!(p[255].0.len(), 49);
        let p = parts(&e.encode(c, &text(40_000)));
        assert_eq!(p.len(), 256);
        let seqs: Vec<u8> = p.iter().map(|x| x.2).collect();
        assert_eq!(seqs, (0..=255).collect::<Vec<u8>>());
        assert!(p[255].0.ends_with("...") && p[255].0.len() == 49);
        let joined: String = p.iter().map(|x| x.0.as_str()).collect();
        assert_eq!(joined.len(), MAX_CHUNKED_LEN);
        assert_eq!(&joined[..100], &text(40_000)[..100]);
    }

    fn instruments() -> Instruments {
        Instruments {
            pitch_rad: 8f64.to_radians(),
            roll_rad: 0.0,
            ias_mps: units::kt_to_mps(135.0),
            airspeed_rate_mps2: -2.5,
            compensated_airspeed_rate_mps2: -2.4,
            height_m: units::ft_to_m(820.0),
            vertical_speed_mps: -1500.0 * units::MPS_PER_FPM,
            alpha_rad: 0.1,
            throttle: 1.0,
            f_factor_1km: 0.12,
        }
    }

    #[test]
    fn texts_are_labelled_and_in_pilot_units() {
        let i = instruments();
        assert_eq!(i.text(), "PITCH 8 DEG IAS 135 KT H 820 FT VS -1500 FPM");
        let t = trigger_text(
            &cause_text(
                Some(shearguard_core::contract::detector::Trigger::EnergyLoss),
                &i,
            ),
            &i,
        );
        assert!(
            t.starts_with("WINDSHEAR ESCAPE: TOGA, PITCH 15, WINGS LVL"),
            "{t}"
        );
        assert!(
            t.contains(PROCEDURE_LABEL) && t.contains("ENERGY LOSS -4.9 KT/S"),
            "{t}"
        );
        assert!(!t.to_ascii_uppercase().contains("SOP"));
        let lim = StepLimits {
            throttle_max: 1.0,
            stick_shaker_alpha_rad: 13f64.to_radians(),
            initial_pitch_rad: 15f64.to_radians(),
        };
        let s = step_of(&i, 10f64.to_radians(), &lim);
        assert_eq!(s, Step::Rotate { pitch_deg: 15.0 });
        assert_eq!(s.instruction(), "PITCH 15 DEG WINGS LEVEL");
        assert!(step_text(&s, &i).ends_with(PROCEDURE_LABEL));
        let low_thr = Instruments { throttle: 0.3, ..i };
        assert_eq!(step_of(&low_thr, 0.2, &lim).instruction(), "TOGA THRUST");
        let shaker = Instruments {
            alpha_rad: 12.5f64.to_radians(),
            ..i
        };
        assert_eq!(
            step_of(&shaker, 11f64.to_radians(), &lim).instruction(),
            "AT SHAKER: HOLD PITCH 11 DEG"
        );
        let up = Instruments {
            pitch_rad: 15f64.to_radians(),
            ..i
        };
        assert_eq!(
            step_of(&up, 15f64.to_radians(), &lim).instruction(),
            "DESCENDING: INCREASE PITCH 1 DEG"
        );
        let climbing = Instruments {
            vertical_speed_mps: 2.0,
            ..up
        };
        assert_eq!(
            step_of(&climbing, 16f64.to_radians(), &lim).instruction(),
            "CLIMBING: HOLD PITCH 16 DEG"
        );
        assert!(clear_text().starts_with("WINDSHEAR CLEAR: ACCELERATE"));
    }

    #[test]
    fn named_values() {
        for n in [
            names::STATE,
            names::PITCH,
            names::THROTTLE,
            names::F,
            names::F_1KM,
        ] {
            assert!(n.len() <= NAMED_VALUE_LEN);
        }
        let MavMessage::NAMED_VALUE_FLOAT(d) = named_value("ws_pitch", 15.0, 42).unwrap() else {
            panic!()
        };
        assert_eq!(
            (d.name.to_str().unwrap(), d.value, d.time_boot_ms),
            ("ws_pitch", 15.0, 42)
        );
        assert!(named_value("ws_pitch", f64::NAN, 0).is_none());
        assert!(named_value("much_too_long", 1.0, 0).is_none());
    }
}
