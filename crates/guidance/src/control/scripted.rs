//! Scripted controls: hold the trim, a timed control table, or TOGA + a pitch-attitude hold.

use serde::{Deserialize, Serialize};
use shearguard_core::contract::TIME_TOLERANCE_S;
use shearguard_core::contract::loops::{self, LoopGains, PitchHold};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext};
use shearguard_core::sim::actuators::Controls;
use std::path::Path;

/// A control table: commands at given times, held (zero-order hold) until the next row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlTable {
    /// Times, s, strictly increasing.
    pub t_s: Vec<f64>,
    /// Commands at those times.
    pub controls: Vec<Controls>,
}

/// A malformed control table.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControlTableError {
    /// Read error.
    #[error("{path}: cannot read: {cause}")]
    Io {
        /// The file.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// Bad content.
    #[error("{path}:{line}: {reason}")]
    Content {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
}

/// The header a control CSV must have.
pub const CONTROL_CSV_HEADER: [&str; 5] = [
    "t_s",
    "throttle",
    "elevator_deg",
    "rudder_deg",
    "aileron_deg",
];

impl ControlTable {
    /// Parse CSV text with the header `t_s,throttle,elevator_deg,rudder_deg,aileron_deg`
    /// (degrees at this edge, converted to radians). `path` is used in messages.
    ///
    /// # Errors
    /// [`ControlTableError::Content`] naming the line and column.
    pub fn parse(text: &str, path: &str) -> Result<Self, ControlTableError> {
        let err = |line: usize, reason: String| ControlTableError::Content {
            path: path.to_string(),
            line,
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((hl, header)) = lines.next() else {
            return Err(err(1, "empty file".into()));
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != CONTROL_CSV_HEADER {
            return Err(err(
                hl + 1,
                format!(
                    "header must be `{}`, found `{}`",
                    CONTROL_CSV_HEADER.join(","),
                    header.trim()
                ),
            ));
        }
        let mut t_s = Vec::new();
        let mut controls = Vec::new();
        for (i, line) in lines {
            let vals: Vec<&str> = line.split(',').map(str::trim).collect();
            if vals.len() != 5 {
                return Err(err(
                    i + 1,
                    format!("expected 5 values, found {}", vals.len()),
                ));
            }
            let mut v = [0.0; 5];
            for (k, s) in vals.iter().enumerate() {
                v[k] = s
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        err(
                            i + 1,
                            format!(
                                "column `{}`: `{s}` is not a finite number",
                                CONTROL_CSV_HEADER[k]
                            ),
                        )
                    })?;
            }
            if let Some(&last) = t_s.last()
                && v[0] <= last
            {
                return Err(err(
                    i + 1,
                    format!("column `t_s`: {} does not increase (previous {last})", v[0]),
                ));
            }
            if !(0.0..=1.0).contains(&v[1]) {
                return Err(err(
                    i + 1,
                    format!("column `throttle`: {} outside 0..1", v[1]),
                ));
            }
            for (k, limit) in [(2, 45.0), (3, 45.0), (4, 45.0)] {
                if v[k].abs() > limit {
                    return Err(err(
                        i + 1,
                        format!(
                            "column `{}`: {} beyond ±{limit} deg",
                            CONTROL_CSV_HEADER[k], v[k]
                        ),
                    ));
                }
            }
            t_s.push(v[0]);
            controls.push(Controls {
                throttle: v[1],
                elevator_rad: v[2].to_radians(),
                rudder_rad: v[3].to_radians(),
                aileron_rad: v[4].to_radians(),
            });
        }
        if t_s.is_empty() {
            return Err(err(hl + 1, "no data rows".into()));
        }
        Ok(Self { t_s, controls })
    }

    /// Load from a file.
    ///
    /// # Errors
    /// As [`ControlTable::parse`], or an I/O error naming the file.
    pub fn load(path: &Path) -> Result<Self, ControlTableError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ControlTableError::Io {
            path: path.display().to_string(),
            cause,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The command in force at `t_s` (the first row's before it starts). A row takes effect
    /// at its time to within 1 µs (simulation times are products of the step count and dt).
    pub fn at(&self, t_s: f64) -> Controls {
        let i = self.t_s.partition_point(|&t| t <= t_s + TIME_TOLERANCE_S);
        self.controls[i.saturating_sub(1)]
    }
}

/// A scripted control law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Script {
    /// Hold the trim commands (stick and throttle fixed).
    Hold,
    /// A timed table of commands (absolute times; the warning is ignored).
    Table(ControlTable),
    /// From the warning: throttle to maximum, rotate towards `pitch_rad` at `rate_radps` and hold
    /// it, wings level — TOGA + held pitch, with the loops of [`super::loops`].
    TogaPitch {
        /// Target pitch, rad.
        pitch_rad: f64,
        /// Rotation rate, rad/s.
        rate_radps: f64,
    },
}

impl Script {
    /// Parse a spec: `hold`, or `toga-pitch:PITCH_DEG[:RATE_DEGPS]` (rate default 2.5°/s).
    ///
    /// # Errors
    /// A message naming the bad part.
    pub fn parse(spec: &str) -> Result<Self, String> {
        let parts: Vec<&str> = spec.split(':').collect();
        match parts[0] {
            "hold" if parts.len() == 1 => Ok(Script::Hold),
            "toga-pitch" if (2..=3).contains(&parts.len()) => {
                let pitch: f64 = parts[1].parse().map_err(|_| {
                    format!("toga-pitch: pitch `{}` is not a number (deg)", parts[1])
                })?;
                let rate: f64 = match parts.get(2) {
                    Some(r) => r
                        .parse()
                        .map_err(|_| format!("toga-pitch: rate `{r}` is not a number (deg/s)"))?,
                    None => 2.5,
                };
                if !((-10.0..=30.0).contains(&pitch) && rate > 0.0 && rate <= 10.0) {
                    return Err(format!(
                        "toga-pitch: pitch {pitch} deg must be in [-10, 30] and rate {rate} deg/s in (0, 10]"
                    ));
                }
                Ok(Script::TogaPitch {
                    pitch_rad: pitch.to_radians(),
                    rate_radps: rate.to_radians(),
                })
            }
            _ => Err(format!(
                "unknown script `{spec}` (expected `hold` or `toga-pitch:PITCH_DEG[:RATE_DEGPS]`)"
            )),
        }
    }
}

/// A running scripted controller.
#[derive(Debug, Clone)]
pub struct ScriptedController {
    script: Script,
    gains: LoopGains,
    hold: PitchHold,
    ctx: Option<EpisodeContext>,
    start_pitch_rad: Option<f64>,
    /// The constant-pitch law's ramped target after the last command in the warning.
    target_rad: Option<f64>,
}

impl ScriptedController {
    /// A controller for `script`.
    pub fn new(script: Script) -> Self {
        Self {
            script,
            gains: LoopGains::default(),
            hold: PitchHold::default(),
            ctx: None,
            start_pitch_rad: None,
            target_rad: None,
        }
    }
}

impl Controller for ScriptedController {
    fn name(&self) -> String {
        match &self.script {
            Script::Hold => "hold".into(),
            Script::Table(_) => "table".into(),
            Script::TogaPitch { pitch_rad, .. } => {
                format!("toga-pitch:{:.0}", pitch_rad.to_degrees())
            }
        }
    }

    fn reset(&mut self, ctx: &EpisodeContext) {
        self.ctx = Some(ctx.clone());
        self.hold.reset();
        self.start_pitch_rad = None;
        self.target_rad = None;
    }

    fn pitch_reference_rad(&self) -> Option<f64> {
        self.target_rad
    }

    fn command(&mut self, i: &ControlInput) -> Controls {
        let ctx = self.ctx.as_ref().expect("reset before command");
        match &self.script {
            Script::Hold => ctx.trim,
            Script::Table(t) => t.at(i.obs.t_s),
            Script::TogaPitch {
                pitch_rad,
                rate_radps,
            } => {
                let Some(since) = i.warning_since_s else {
                    self.target_rad = None;
                    return ctx.trim;
                };
                let theta0 = *self.start_pitch_rad.get_or_insert(i.obs.pitch_rad);
                let target = loops::ramp(theta0, *pitch_rad, *rate_radps, i.obs.t_s - since);
                self.target_rad = Some(target);
                let g = &self.gains;
                Controls {
                    throttle: ctx.profile.throttle_max,
                    elevator_rad: self.hold.elevator_rad(
                        g,
                        &i.obs,
                        target,
                        ctx.trim.elevator_rad,
                        &ctx.profile.elevator,
                    ),
                    aileron_rad: loops::aileron_rad(g, &i.obs, None, &ctx.profile.aileron),
                    rudder_rad: loops::rudder_rad(g, &i.obs, &ctx.profile.rudder),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_table_parses_holds_and_rejects_bad_rows() {
        let t = ControlTable::parse(
            "t_s,throttle,elevator_deg,rudder_deg,aileron_deg\n0,0.3,0,0,0\n10,1.0,-5,0,1\n",
            "x.csv",
        )
        .unwrap();
        assert_eq!(t.at(-1.0).throttle, 0.3);
        assert_eq!(t.at(9.99).throttle, 0.3);
        assert_eq!(t.at(10.0).throttle, 1.0);
        assert!((t.at(50.0).elevator_rad + 5f64.to_radians()).abs() < 1e-15);
        let e = ControlTable::parse(
            "t_s,throttle,elevator_deg,rudder_deg,aileron_deg\n0,0.3,0,0,0\n0,1,0,0,0\n",
            "x.csv",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("x.csv:3") && e.to_string().contains("t_s"),
            "{e}"
        );
        let e = ControlTable::parse(
            "t_s,throttle,elevator_deg,rudder_deg,aileron_deg\n0,abc,0,0,0\n",
            "x.csv",
        )
        .unwrap_err();
        assert!(e.to_string().contains("throttle"), "{e}");
        let e = ControlTable::parse("time,throttle\n", "x.csv").unwrap_err();
        assert!(e.to_string().contains("header"), "{e}");
    }

    #[test]
    fn script_specs() {
        assert_eq!(Script::parse("hold").unwrap(), Script::Hold);
        assert!(matches!(
            Script::parse("toga-pitch:15").unwrap(),
            Script::TogaPitch { .. }
        ));
        assert!(Script::parse("toga-pitch:abc").is_err());
        assert!(Script::parse("fly").is_err());
    }
}
