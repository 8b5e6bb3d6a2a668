//! The SOP (`policies/sop.toml`, docs/physics.md#frames-units-and-sign-conventions "SOP file"): a trigger and ordered IF–THEN rules over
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

mod conditions;
mod text;
pub use conditions::*;
pub use text::*;
#[cfg(test)]
mod tests;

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

/// A limit on every rule's pitch attitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PitchLimit {
    /// Never beyond the stick shaker, as the FAA/Boeing recovery procedure says: the pitch
    /// target is capped by the procedure's pitch-limit indicator (the attitude that puts α at
    /// the shaker on the current air path, with a 1 s lead on a rising α).
    StickShaker,
}

/// A standard operating procedure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sop {
    /// Must be [`FORMAT`].
    pub format: String,
    /// Title (ASCII, ≤ 45 characters).
    pub title: String,
    /// A limit over every rule's pitch (`pitch_limit = "stick-shaker"`; absent: none, the rules'
    /// targets flown as written). Distilled from a teacher whose loops had the limit (a
    /// `guidance-shaker` policy), so that the SOP is flown as its teacher was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_limit: Option<PitchLimit>,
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
        if let Some(PitchLimit::StickShaker) = self.pitch_limit {
            out.push("ALL RULES: NEVER BEYOND STICK SHAKER".into());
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
        if let Some(PitchLimit::StickShaker) = self.pitch_limit {
            let _ = writeln!(s, "pitch_limit = \"stick-shaker\"");
        }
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
        if let Some(PitchLimit::StickShaker) = self.pitch_limit {
            let _ = writeln!(
                s,
                "**In every rule, never beyond the stick shaker**: lower the nose as the \
                 shaker nears, whatever the rule's target.\n"
            );
        }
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
