//! `shearguard.toml`: the raw file (serde, unknown keys are errors) → a validated [`Config`] in
//! SI. Every error names the file and the field (`command.channels.elevator: channel 17 outside
//! 1..=16`); every number is checked finite and in range.

use serde::Deserialize;
use shearguard_core::contract::detector::DetectorConfig;
use shearguard_core::sim::aircraft::{ActuatorProfile, Aircraft};
use shearguard_core::wind::ffactor::FFactorThresholds;
use shearguard_link::address::LinkAddress;
use shearguard_link::signing::Signing;
use std::fmt;
use std::path::{Path, PathBuf};

pub mod log;
mod raw;
mod values;
pub use raw::*;
pub use values::*;
#[cfg(test)]
mod tests;

/// Default staleness limit, s.
pub const DEFAULT_STALENESS_S: f64 = 0.5;
/// Default staleness limit of the WIND estimate, s.
pub const DEFAULT_WIND_STALENESS_S: f64 = 1.5;
/// Highest RC channel the daemon may override (ArduPilot reads 16 override channels).
pub const MAX_RC_CHANNEL: u8 = 16;
/// Default rate at which the daemon asks for its inputs, Hz (the guidance rate).
pub const DEFAULT_STREAM_RATE_HZ: f64 = 10.0;
/// The period the detector sees observations at, s: the guidance tick (`service::PERIOD_S`,
/// checked equal by a test there); a `detector.clear_after_s` below it is refused.
pub const DETECTOR_SAMPLE_PERIOD_S: f64 = 0.1;

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{file}: {cause}")]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// Not TOML, or keys unknown / of the wrong type (toml's message names the key).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// toml's message.
        message: String,
    },
    /// A field with a bad value.
    #[error("{file}: {field}: {reason}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted field path.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    /// The dotted field of an [`ConfigError::Invalid`].
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
}

/// The validated configuration, SI.
#[derive(Debug, Clone)]
pub struct Config {
    /// Where the file came from.
    pub file: PathBuf,
    /// Link.
    pub link: LinkAddress,
    /// Our system id.
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
    /// Target system of commands.
    pub target_system: u8,
    /// Target component of commands.
    pub target_component: u8,
    /// Signing, if configured.
    pub signing: Option<Signing>,
    /// `.tlog` path, if any.
    pub tlog: Option<PathBuf>,
    /// Further links (`[[link]]` after the first), routed with the first.
    pub extra_links: Vec<ExtraLink>,
    /// Mode.
    pub mode: Mode,
    /// Command output.
    pub command: CommandOutput,
    /// Where the RC conventions come from.
    pub rc_source: RcSource,
    /// What the file states of them.
    pub rc_stated: RcStated,
    /// Controller.
    pub controller: ControllerSpec,
    /// Run-time assurance around a policy (`guidance.rta`).
    pub rta: shearguard_guidance::control::rta::RtaMode,
    /// The distilled SOP file, if any (the advisory text; else the recovery procedure).
    pub sop: Option<PathBuf>,
    /// What starts a guidance tick.
    pub tick: TickMode,
    /// Rate at which to ask the autopilot for the guidance inputs, Hz (`None`: do not ask).
    pub stream_rate_hz: Option<f64>,
    /// Profile name.
    pub aircraft_profile: String,
    /// Actuator limits.
    pub profile: ActuatorProfile,
    /// Stick-shaker α, rad.
    pub stick_shaker_alpha_rad: f64,
    /// Elevator around which the pitch hold works, rad.
    pub trim_elevator_rad: f64,
    /// Staleness limit, s.
    pub staleness_s: f64,
    /// Staleness limit of WIND, s.
    pub wind_staleness_s: f64,
    /// Detector thresholds, SI.
    pub detector: DetectorConfig,
    /// F-factor thresholds.
    pub f_factor: FFactorThresholds,
    /// NAMED_VALUE_FLOAT rate, Hz.
    pub advisory_rate_hz: f64,
    /// STATUSTEXT repeat interval, s.
    pub advisory_repeat_s: f64,
    /// The flight modes commanded in (`command.modes`).
    pub command_modes: Vec<CommandMode>,
    /// Pitch-demand rate, rad/s (`command.demand_rate_dps`).
    pub demand_rate_radps: f64,
    /// The airborne gate (`[gate]`).
    pub gate: GateConfig,
    /// `guidance.forced_escape`.
    pub forced_escape: bool,
    /// `[log]`.
    pub log: self::log::LogConfig,
}

impl Config {
    /// Read and validate a file.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: path.to_path_buf(),
            cause: source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Parse and validate TOML text; `path` names it in errors.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Self::from_raw(raw, path)
    }

    /// Validate a raw file.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn from_raw(raw: RawConfig, path: &Path) -> Result<Self, ConfigError> {
        let bad = |field: &str, reason: String| ConfigError::Invalid {
            file: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        let id = |field: &str, v: Option<i64>, default: u8, lo: i64| -> Result<u8, ConfigError> {
            let v = v.unwrap_or(i64::from(default));
            if (lo..=255).contains(&v) {
                Ok(v as u8)
            } else {
                Err(bad(field, format!("{v} outside {lo}..=255")))
            }
        };
        let num = |field: &str, v: f64, lo: f64, hi: f64| -> Result<f64, ConfigError> {
            if !v.is_finite() {
                Err(bad(field, format!("{v} is not finite")))
            } else if v < lo || v > hi {
                Err(bad(field, format!("{v} outside {lo}..={hi}")))
            } else {
                Ok(v)
            }
        };

        // [link]
        let l = &raw.link;
        let link = LinkAddress::parse(&l.address).map_err(|r| bad("link.address", r))?;
        let system_id = id(
            "link.system_id",
            l.system_id,
            shearguard_link::VEHICLE_SYSTEM_ID,
            1,
        )?;
        let component_id = id(
            "link.component_id",
            l.component_id,
            shearguard_link::COMPANION_COMPONENT_ID,
            1,
        )?;
        let target_system = id(
            "link.target_system",
            l.target_system,
            shearguard_link::VEHICLE_SYSTEM_ID,
            1,
        )?;
        let target_component = id(
            "link.target_component",
            l.target_component,
            shearguard_link::AUTOPILOT_COMPONENT_ID,
            0,
        )?;
        let path_of = |field: &str, s: &str| -> Result<PathBuf, ConfigError> {
            if s.trim().is_empty() {
                Err(bad(field, "empty path".into()))
            } else {
                Ok(PathBuf::from(s))
            }
        };
        let signing = match (&l.signing_key_file, l.signing_link_id) {
            (None, None) => None,
            (None, Some(_)) => {
                return Err(bad(
                    "link.signing_link_id",
                    "given without link.signing_key_file".into(),
                ));
            }
            (Some(k), link_id) => Some(Signing {
                key_file: path_of("link.signing_key_file", k)?,
                link_id: id("link.signing_link_id", link_id, 0, 0)?,
            }),
        };
        let tlog = l
            .tlog
            .as_deref()
            .map(|t| path_of("link.tlog", t))
            .transpose()?;
        if let Some(why) = tlog.as_deref().and_then(self::log::path_problem) {
            return Err(bad("link.tlog", why));
        }
        let log = self::log::LogConfig::from_raw(&raw.log, path)?;
        let mut extra_links = Vec::new();
        for (i, e) in raw.link.0.iter().enumerate().skip(1) {
            let f = |k: &str| format!("link[{i}].{k}");
            for (k, given) in [
                ("system_id", e.system_id.is_some()),
                ("component_id", e.component_id.is_some()),
                ("target_system", e.target_system.is_some()),
                ("target_component", e.target_component.is_some()),
                ("tlog", e.tlog.is_some()),
                ("stream_rate_hz", e.stream_rate_hz.is_some()),
            ] {
                if given {
                    return Err(bad(
                        &f(k),
                        "only the first [[link]] (the autopilot's) takes it".into(),
                    ));
                }
            }
            let address = LinkAddress::parse(&e.address).map_err(|r| bad(&f("address"), r))?;
            let signing = match (&e.signing_key_file, e.signing_link_id) {
                (None, None) => None,
                (None, Some(_)) => {
                    return Err(bad(
                        &f("signing_link_id"),
                        format!("given without {}", f("signing_key_file")),
                    ));
                }
                (Some(k), link_id) => Some(Signing {
                    key_file: path_of(&f("signing_key_file"), k)?,
                    link_id: id(&f("signing_link_id"), link_id, 0, 0)?,
                }),
            };
            extra_links.push(ExtraLink { address, signing });
        }

        // [guidance]
        let g = &raw.guidance;
        let mode = match g.mode.as_deref().unwrap_or("advisory") {
            "advisory" => Mode::Advisory,
            "command" => Mode::Command,
            other => {
                return Err(bad(
                    "guidance.mode",
                    format!("`{other}`: expected `advisory` or `command`"),
                ));
            }
        };
        let controller = ControllerSpec::parse(g.controller.as_deref().unwrap_or("procedure"))
            .map_err(|r| bad("guidance.controller", r))?;
        // Once: for a policy file this reads the file (its action space).
        let commands_surfaces = controller.commands_surfaces();
        let rta_text = g.rta.as_deref().unwrap_or("on");
        let rta = shearguard_guidance::control::rta::RtaMode::parse(rta_text).ok_or_else(|| {
            bad(
                "guidance.rta",
                format!("`{rta_text}`: expected `on` or `off`"),
            )
        })?;
        let sop = g
            .sop
            .as_deref()
            .map(|p| path_of("guidance.sop", p))
            .transpose()?;
        let tick = match g.tick.as_deref().unwrap_or("telemetry") {
            "telemetry" => TickMode::Telemetry,
            "interval" => TickMode::Interval,
            other => {
                return Err(bad(
                    "guidance.tick",
                    format!("`{other}`: expected `telemetry` or `interval`"),
                ));
            }
        };
        let stream_rate_hz = match num(
            "link.stream_rate_hz",
            l.stream_rate_hz.unwrap_or(DEFAULT_STREAM_RATE_HZ),
            0.0,
            50.0,
        )? {
            0.0 => None,
            r if r < 1.0 => {
                return Err(bad(
                    "link.stream_rate_hz",
                    format!("{r} Hz: 0 (do not ask) or 1..=50"),
                ));
            }
            r => Some(r),
        };
        let aircraft_profile = g.aircraft_profile.clone().unwrap_or_else(|| "paper".into());
        let aircraft = Aircraft::b737_800(&aircraft_profile)
            .map_err(|e| bad("guidance.aircraft_profile", e.to_string()))?;
        let staleness_s = num(
            "guidance.staleness_s",
            g.staleness_s.unwrap_or(DEFAULT_STALENESS_S),
            0.01,
            10.0,
        )?;
        let wind_staleness_s = num(
            "guidance.wind_staleness_s",
            g.wind_staleness_s.unwrap_or(DEFAULT_WIND_STALENESS_S),
            0.01,
            10.0,
        )?;
        let p = &aircraft.profile;
        let trim_elevator_deg = num(
            "guidance.trim_elevator_deg",
            g.trim_elevator_deg.unwrap_or(0.0),
            p.elevator.min_rad.to_degrees(),
            p.elevator.max_rad.to_degrees(),
        )?;

        // [advisory]
        let a = &raw.advisory;
        let advisory_rate_hz = num("advisory.rate_hz", a.rate_hz.unwrap_or(2.0), 0.1, 50.0)?;
        let advisory_repeat_s = num("advisory.repeat_s", a.repeat_s.unwrap_or(3.0), 0.5, 60.0)?;

        // [detector]
        let d = raw.detector;
        num(
            "detector.airspeed_rate_below_mps2",
            d.airspeed_rate_below_mps2,
            -20.0,
            0.0,
        )?;
        num(
            "detector.energy_trigger_height_below_m",
            d.energy_trigger_height_below_m,
            0.0,
            3000.0,
        )?;
        num("detector.f_mean_at_least", d.f_mean_at_least, 0.01, 1.0)?;
        num("detector.f_mean_hold_s", d.f_mean_hold_s, 0.0, 30.0)?;
        num("detector.f_mean_noise_gain", d.f_mean_noise_gain, 0.0, 10.0)?;
        num(
            "detector.f_mean_noise_deadband",
            d.f_mean_noise_deadband,
            0.0,
            1.0,
        )?;
        num(
            "detector.f_instant_at_least",
            d.f_instant_at_least,
            0.01,
            1.0,
        )?;
        num("detector.f_instant_hold_s", d.f_instant_hold_s, 0.0, 30.0)?;
        num(
            "detector.f_instant_filter_s",
            d.f_instant_filter_s,
            0.0,
            30.0,
        )?;
        num("detector.energy_filter_s", d.energy_filter_s, 0.0, 30.0)?;
        num(
            "detector.f_smoothed_filter_s",
            d.f_smoothed_filter_s,
            0.0,
            60.0,
        )?;
        num(
            "detector.f_smoothed_at_least",
            d.f_smoothed_at_least,
            0.0,
            1.0,
        )?;
        num("detector.f_smoothed_hold_s", d.f_smoothed_hold_s, 0.0, 30.0)?;
        num("detector.f_noise_gain", d.f_noise_gain, 0.0, 10.0)?;
        num("detector.f_noise_filter_s", d.f_noise_filter_s, 0.0, 300.0)?;
        num("detector.armed_below_m", d.armed_below_m, 0.0, 3000.0)?;
        num("detector.clear_after_s", d.clear_after_s, 0.0, 120.0)?;
        d.validate(DETECTOR_SAMPLE_PERIOD_S)
            .map_err(|e| bad(&format!("detector.{}", e.field), e.reason))?;

        // [f_factor]
        let rf = raw.f_factor.unwrap_or_default();
        let dflt = FFactorThresholds::default();
        let f_factor = FFactorThresholds {
            warning: num(
                "f_factor.warning",
                rf.warning.unwrap_or(dflt.warning),
                0.01,
                1.0,
            )?,
            severe: num(
                "f_factor.severe",
                rf.severe.unwrap_or(dflt.severe),
                0.01,
                1.0,
            )?,
        };
        if f_factor.severe < f_factor.warning {
            return Err(bad(
                "f_factor.severe",
                format!(
                    "{} below f_factor.warning {}",
                    f_factor.severe, f_factor.warning
                ),
            ));
        }

        // [command]
        let c = &raw.command;
        let ch = c.channels.unwrap_or_default();
        let pwm = c.pwm.unwrap_or_default();
        let channel = |name: &str, v: Option<i64>, default: u8| -> Result<u8, ConfigError> {
            let v = v.unwrap_or(i64::from(default));
            if (1..=i64::from(MAX_RC_CHANNEL)).contains(&v) {
                Ok(v as u8)
            } else {
                Err(bad(
                    &format!("command.channels.{name}"),
                    format!("channel {v} outside 1..={MAX_RC_CHANNEL}"),
                ))
            }
        };
        let range = |name: &str, r: Option<RawPwm>| -> Result<PwmRange, ConfigError> {
            let r = r.unwrap_or_default();
            let d = PwmRange::default();
            let us = |key: &str, v: Option<i64>, dv: u16| -> Result<u16, ConfigError> {
                let v = v.unwrap_or(i64::from(dv));
                if (800..=2200).contains(&v) {
                    Ok(v as u16)
                } else {
                    Err(bad(
                        &format!("command.pwm.{name}.{key}"),
                        format!("{v} µs outside 800..=2200"),
                    ))
                }
            };
            let out = PwmRange {
                min: us("min", r.min, d.min)?,
                trim: us("trim", r.trim, d.trim)?,
                max: us("max", r.max, d.max)?,
                reversed: r.reversed.unwrap_or(false),
            };
            // The throttle has no centre: ArduPlane's RC3_TRIM defaults to RC3_MIN.
            let trim_ok = if name == "throttle" {
                out.min <= out.trim && out.trim < out.max
            } else {
                out.min < out.trim && out.trim < out.max
            };
            if !trim_ok {
                let rule = if name == "throttle" {
                    "need min <= trim < max"
                } else {
                    "need min < trim < max"
                };
                return Err(bad(
                    &format!("command.pwm.{name}"),
                    format!("{rule}, got {} / {} / {}", out.min, out.trim, out.max),
                ));
            }
            Ok(out)
        };
        let axes = ["aileron", "elevator", "throttle", "rudder"];
        let raw_ch = [ch.aileron, ch.elevator, ch.throttle, ch.rudder];
        let raw_pwm = [pwm.aileron, pwm.elevator, pwm.throttle, pwm.rudder];
        let mut rc_stated = RcStated::default();
        for k in 0..4 {
            rc_stated.channels[k] = raw_ch[k].map(|_| 0);
            let r = raw_pwm[k].unwrap_or_default();
            rc_stated.pwm[k] = StatedPwm {
                min: r.min.map(|_| 0),
                trim: r.trim.map(|_| 0),
                max: r.max.map(|_| 0),
                reversed: r.reversed,
            };
        }
        let map = RcMap {
            aileron: RcChannel {
                channel: channel("aileron", ch.aileron, 1)?,
                pwm: range("aileron", pwm.aileron)?,
            },
            elevator: RcChannel {
                channel: channel("elevator", ch.elevator, 2)?,
                pwm: range("elevator", pwm.elevator)?,
            },
            throttle: RcChannel {
                channel: channel("throttle", ch.throttle, 3)?,
                pwm: range("throttle", pwm.throttle)?,
            },
            rudder: RcChannel {
                channel: channel("rudder", ch.rudder, 4)?,
                pwm: range("rudder", pwm.rudder)?,
            },
        };
        let named = [
            ("aileron", map.aileron.channel),
            ("elevator", map.elevator.channel),
            ("throttle", map.throttle.channel),
            ("rudder", map.rudder.channel),
        ];
        for (i, (name, n)) in named.iter().enumerate() {
            if let Some((other, _)) = named[..i].iter().find(|(_, m)| m == n) {
                return Err(bad(
                    &format!("command.channels.{name}"),
                    format!("channel {n} already used by {other}"),
                ));
            }
        }
        // What was stated, with the validated values.
        for (k, chan) in [map.aileron, map.elevator, map.throttle, map.rudder]
            .iter()
            .enumerate()
        {
            let st = &mut rc_stated;
            st.channels[k] = st.channels[k].map(|_| chan.channel);
            let sp = &mut st.pwm[k];
            sp.min = sp.min.map(|_| chan.pwm.min);
            sp.trim = sp.trim.map(|_| chan.pwm.trim);
            sp.max = sp.max.map(|_| chan.pwm.max);
        }
        rc_stated.gcs_sysid = c
            .gcs_sysid
            .map(|v| id("command.gcs_sysid", Some(v), 255, 1))
            .transpose()?;
        let rc_source = match c.source.as_deref().unwrap_or("autopilot") {
            "autopilot" => RcSource::Autopilot,
            "config" => RcSource::Config,
            other => {
                return Err(bad(
                    "command.source",
                    format!("`{other}`: expected `autopilot` or `config`"),
                ));
            }
        };
        let output = c.output.as_deref().unwrap_or("attitude-target");
        if rc_source == RcSource::Config && output == "rc-override" {
            // Every convention stated: nothing may be silently defaulted.
            let missing = |f: String| {
                bad(
                    &f,
                    "must be stated with command.source = \"config\" (or use \"autopilot\")".into(),
                )
            };
            for (k, name) in axes.iter().enumerate() {
                if rc_stated.channels[k].is_none() {
                    return Err(missing(format!("command.channels.{name}")));
                }
                let sp = rc_stated.pwm[k];
                for (key, stated) in [
                    ("min", sp.min.is_some()),
                    ("trim", sp.trim.is_some()),
                    ("max", sp.max.is_some()),
                    ("reversed", sp.reversed.is_some()),
                ] {
                    if !stated {
                        return Err(missing(format!("command.pwm.{name}.{key}")));
                    }
                }
            }
        }
        let command = match output {
            "attitude-target" => CommandOutput::AttitudeTarget,
            "rc-override" => CommandOutput::RcOverride(map),
            other => {
                return Err(bad(
                    "command.output",
                    format!("`{other}`: expected `attitude-target` or `rc-override`"),
                ));
            }
        };
        if mode == Mode::Command && command == CommandOutput::AttitudeTarget && commands_surfaces {
            return Err(bad(
                "command.output",
                format!(
                    "`attitude-target` cannot carry the commands of `{controller}` (it commands the four controls without a pitch attitude: a policy of the surface action space, `pid`, an SOP, or a policy file that cannot be read): use `rc-override`"
                ),
            ));
        }
        let command_modes = match &c.modes {
            None => vec![match command {
                CommandOutput::RcOverride(_) => CommandMode::Fbwa,
                CommandOutput::AttitudeTarget => CommandMode::Guided,
            }],
            Some(list) => {
                let mut out = Vec::new();
                for (i, m) in list.iter().enumerate() {
                    let field = format!("command.modes[{i}]");
                    let cm = match m.to_ascii_uppercase().as_str() {
                        "MANUAL" => CommandMode::Manual,
                        "FBWA" => CommandMode::Fbwa,
                        "GUIDED" => CommandMode::Guided,
                        other => {
                            return Err(bad(
                                &field,
                                format!(
                                    "`{other}`: the daemon commands only in MANUAL, FBWA (rc-override) or GUIDED (attitude-target); ArduPlane ignores the sticks in AUTO, TAKEOFF, RTL and LOITER"
                                ),
                            ));
                        }
                    };
                    let fits = match command {
                        CommandOutput::RcOverride(_) => cm != CommandMode::Guided,
                        CommandOutput::AttitudeTarget => cm == CommandMode::Guided,
                    };
                    if !fits {
                        return Err(bad(
                            &field,
                            format!(
                                "`{}` does not take `{output}` commands (rc-override: MANUAL, FBWA; attitude-target: GUIDED)",
                                cm.name()
                            ),
                        ));
                    }
                    if cm == CommandMode::Fbwa && mode == Mode::Command && commands_surfaces {
                        return Err(bad(
                            &field,
                            format!(
                                "in FBWA the sticks are attitude demands and cannot carry the surface commands of `{controller}` (no pitch attitude: a policy of the surface action space, `pid`, an SOP, or a policy file that cannot be read): list MANUAL for it"
                            ),
                        ));
                    }
                    if !out.contains(&cm) {
                        out.push(cm);
                    }
                }
                if out.is_empty() {
                    return Err(bad(
                        "command.modes",
                        "empty: name at least one mode (or use guidance.mode = \"advisory\")"
                            .into(),
                    ));
                }
                out
            }
        };
        if c.modes.is_none()
            && mode == Mode::Command
            && commands_surfaces
            && matches!(command, CommandOutput::RcOverride(_))
        {
            return Err(bad(
                "command.modes",
                format!(
                    "not stated: the default FBWA takes attitude demands, which cannot carry the surface commands of `{controller}`: state modes = [\"MANUAL\"]"
                ),
            ));
        }
        let demand_rate_dps = num(
            "command.demand_rate_dps",
            c.demand_rate_dps.unwrap_or(DEFAULT_DEMAND_RATE_DPS),
            0.5,
            30.0,
        )?;
        let gd = GateConfig::default();
        let gate = GateConfig {
            min_height_m: num(
                "gate.min_height_m",
                raw.gate.min_height_m.unwrap_or(gd.min_height_m),
                0.0,
                1000.0,
            )?,
            min_airspeed_mps: num(
                "gate.min_airspeed_mps",
                raw.gate.min_airspeed_mps.unwrap_or(gd.min_airspeed_mps),
                0.0,
                150.0,
            )?,
        };
        let forced_escape = g.forced_escape.unwrap_or(false);

        Ok(Self {
            command_modes,
            demand_rate_radps: demand_rate_dps.to_radians(),
            gate,
            forced_escape,
            log,
            file: path.to_path_buf(),
            link,
            system_id,
            component_id,
            target_system,
            target_component,
            signing,
            tlog,
            extra_links,
            mode,
            command,
            rc_source,
            rc_stated,
            controller,
            rta,
            sop,
            tick,
            stream_rate_hz,
            aircraft_profile,
            stick_shaker_alpha_rad: aircraft.stick_shaker_alpha_rad,
            profile: aircraft.profile,
            trim_elevator_rad: trim_elevator_deg.to_radians(),
            staleness_s,
            wind_staleness_s,
            detector: d,
            f_factor,
            advisory_rate_hz,
            advisory_repeat_s,
        })
    }

    /// A minimal configuration (advisory mode, defaults) on `address`, for tests and tools.
    ///
    /// # Panics
    /// If `address` is not a valid link string.
    pub fn minimal(address: &str) -> Self {
        Self::from_toml(
            &format!("[link]\naddress = \"{address}\"\n"),
            Path::new("<minimal>"),
        )
        .expect("minimal config")
    }
}
