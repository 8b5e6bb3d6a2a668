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

/// Default staleness limit, s.
pub const DEFAULT_STALENESS_S: f64 = 0.5;
/// Default staleness limit of the WIND estimate, s.
pub const DEFAULT_WIND_STALENESS_S: f64 = 1.5;
/// Highest RC channel the daemon may override (ArduPilot reads 16 override channels).
pub const MAX_RC_CHANNEL: u8 = 16;
/// Default rate at which the daemon asks for its inputs, Hz (the guidance rate).
pub const DEFAULT_STREAM_RATE_HZ: f64 = 10.0;

/// A configuration that cannot be used.
/// The period the detector sees observations at, s: the guidance tick (`service::PERIOD_S`,
/// checked equal by a test there); a `detector.clear_after_s` below it is refused.
pub const DETECTOR_SAMPLE_PERIOD_S: f64 = 0.1;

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

// ---------------------------------------------------------------- raw file

/// The raw `[link]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLink {
    /// `udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpin:HOST:PORT`, `tcpout:HOST:PORT` or
    /// `serial:PATH:BAUD`.
    pub address: String,
    /// Our system id (default 1, the vehicle's).
    pub system_id: Option<i64>,
    /// Our component id (default 191, `MAV_COMP_ID_ONBOARD_COMPUTER`).
    pub component_id: Option<i64>,
    /// Target system of commands (default 1).
    pub target_system: Option<i64>,
    /// Target component of commands (default 1).
    pub target_component: Option<i64>,
    /// MAVLink 2 signing: file holding the 32-byte secret key.
    pub signing_key_file: Option<String>,
    /// MAVLink 2 signing link id (default 0; needs `signing_key_file`).
    pub signing_link_id: Option<i64>,
    /// Record a `.tlog` here.
    pub tlog: Option<String>,
    /// Ask the autopilot to stream the guidance inputs at this rate, Hz (default 10; 0: do not
    /// ask, take the streams as configured on the autopilot).
    pub stream_rate_hz: Option<f64>,
}

/// The raw `[guidance]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGuidance {
    /// `advisory` (default) or `command`.
    pub mode: Option<String>,
    /// Controller spec (default `procedure`): `procedure` or `onnx:PATH`.
    pub controller: Option<String>,
    /// Run-time assurance around the policy (default `on`): `on` (the policy bounded by the
    /// recovery procedure, `control::rta`) or `off` (the bare policy).
    pub rta: Option<String>,
    /// The distilled SOP (`policies/sop.toml`) whose steps are the advisory text.
    pub sop: Option<String>,
    /// What starts a guidance tick: `telemetry` (default) or `interval`.
    pub tick: Option<String>,
    /// Aircraft actuator profile of the embedded 737-800 (default `paper`).
    pub aircraft_profile: Option<String>,
    /// Telemetry older than this is stale, s (default 0.5).
    pub staleness_s: Option<f64>,
    /// WIND older than this is stale, s (default 1.5: a slow estimate, streamed at 1–2 Hz).
    pub wind_staleness_s: Option<f64>,
    /// Elevator around which the pitch hold works, deg (default 0).
    pub trim_elevator_deg: Option<f64>,
    /// Raise the warning as soon as the airborne gate opens and hold it (default false): for
    /// tests against a real autopilot (ArduPlane SITL) and demonstrations, never in service.
    pub forced_escape: Option<bool>,
}

/// The raw `[gate]` table: when the aircraft counts as airborne (warnings and commands only
/// then).
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGate {
    /// Height above home at or above which the gate opens, m (default 15.24 = 50 ft).
    pub min_height_m: Option<f64>,
    /// Airspeed at or above which the gate opens, m/s (default 40).
    pub min_airspeed_mps: Option<f64>,
}

/// The raw `[advisory]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAdvisory {
    /// NAMED_VALUE_FLOAT publication rate, Hz (default 2).
    pub rate_hz: Option<f64>,
    /// Repeat an unchanged active STATUSTEXT advisory this often, s (default 3).
    pub repeat_s: Option<f64>,
}

/// Raw PWM of one channel.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPwm {
    /// µs at the negative end (throttle: idle).
    pub min: Option<i64>,
    /// µs at zero deflection.
    pub trim: Option<i64>,
    /// µs at the positive end (throttle: full).
    pub max: Option<i64>,
    /// Reverse the direction.
    pub reversed: Option<bool>,
}

/// Raw `[command.channels]`.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawChannels {
    /// Default 1.
    pub aileron: Option<i64>,
    /// Default 2.
    pub elevator: Option<i64>,
    /// Default 3.
    pub throttle: Option<i64>,
    /// Default 4.
    pub rudder: Option<i64>,
}

/// Raw `[command.pwm]`.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPwmTable {
    /// Aileron channel.
    pub aileron: Option<RawPwm>,
    /// Elevator channel.
    pub elevator: Option<RawPwm>,
    /// Throttle channel.
    pub throttle: Option<RawPwm>,
    /// Rudder channel.
    pub rudder: Option<RawPwm>,
}

/// The raw `[command]` table.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCommand {
    /// `attitude-target` (default) or `rc-override`.
    pub output: Option<String>,
    /// Where the RC conventions come from: `autopilot` (default: read at connect; what the
    /// file states is checked against it) or `config` (the file states them all).
    pub source: Option<String>,
    /// The system id the autopilot accepts RC overrides from (its `SYSID_MYGCS`); with
    /// `source = "autopilot"` checked against it.
    pub gcs_sysid: Option<i64>,
    /// RC channel map.
    pub channels: Option<RawChannels>,
    /// PWM per channel.
    pub pwm: Option<RawPwmTable>,
    /// The autopilot flight modes to command in (ArduPlane names; default `["FBWA"]` for
    /// `rc-override`, `["GUIDED"]` for `attitude-target`); in any other mode advisory only.
    pub modes: Option<Vec<String>>,
    /// How fast the pitch demand (FBWA, GUIDED) moves toward the escape's pitch target,
    /// deg/s (default 5).
    pub demand_rate_dps: Option<f64>,
}

/// The `[link]` table, or several `[[link]]` tables (the first is the link to the autopilot
/// and holds the identity, the stream rate and the `.tlog`; the others name only `address`
/// and their signing). Dereferences to the first.
#[derive(Debug, Clone)]
pub struct RawLinks(pub Vec<RawLink>);

impl<'de> Deserialize<'de> for RawLinks {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // A visitor rather than `#[serde(untagged)]`: the inner error (the key that is unknown
        // or of the wrong type) reaches the user instead of "did not match any variant".
        struct LinksVisitor;
        impl<'de> serde::de::Visitor<'de> for LinksVisitor {
            type Value = RawLinks;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [link] table or [[link]] tables")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<RawLinks, A::Error> {
                let one = RawLink::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(RawLinks(vec![one]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> Result<RawLinks, A::Error> {
                let v =
                    Vec::<RawLink>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))?;
                if v.is_empty() {
                    return Err(serde::de::Error::custom("at least one [[link]] is needed"));
                }
                Ok(RawLinks(v))
            }
        }
        d.deserialize_any(LinksVisitor)
    }
}

impl std::ops::Deref for RawLinks {
    type Target = RawLink;
    fn deref(&self) -> &RawLink {
        &self.0[0]
    }
}

impl std::ops::DerefMut for RawLinks {
    fn deref_mut(&mut self) -> &mut RawLink {
        &mut self.0[0]
    }
}

/// The whole raw file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// `[link]` (or `[[link]]` several times).
    pub link: RawLinks,
    /// `[guidance]`.
    #[serde(default)]
    pub guidance: RawGuidance,
    /// `[advisory]`.
    #[serde(default)]
    pub advisory: RawAdvisory,
    /// `[command]`.
    #[serde(default)]
    pub command: RawCommand,
    /// `[detector]`, SI (the scenario files' table).
    #[serde(default)]
    pub detector: DetectorConfig,
    /// `[f_factor]` thresholds on the 1-km mean.
    #[serde(default)]
    pub f_factor: Option<RawFFactor>,
    /// `[gate]`: when the aircraft counts as airborne.
    #[serde(default)]
    pub gate: RawGate,
}

/// Raw `[f_factor]`.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFFactor {
    /// Warning level (default 0.105).
    pub warning: Option<f64>,
    /// Severe level (default 0.13).
    pub severe: Option<f64>,
}

// ---------------------------------------------------------------- validated

/// Advisory only, or also commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Publish the advisory only (the default).
    Advisory,
    /// Publish the advisory and command the vehicle during the escape.
    Command,
}

/// One RC channel's PWM, µs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PwmRange {
    /// µs at the negative end.
    pub min: u16,
    /// µs at zero.
    pub trim: u16,
    /// µs at the positive end.
    pub max: u16,
    /// Direction reversed.
    pub reversed: bool,
}

impl Default for PwmRange {
    fn default() -> Self {
        Self {
            min: 1000,
            trim: 1500,
            max: 2000,
            reversed: false,
        }
    }
}

/// One mapped RC channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RcChannel {
    /// 1-based channel number.
    pub channel: u8,
    /// PWM.
    pub pwm: PwmRange,
}

/// The RC channel map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RcMap {
    /// Aileron (roll).
    pub aileron: RcChannel,
    /// Elevator (pitch).
    pub elevator: RcChannel,
    /// Throttle.
    pub throttle: RcChannel,
    /// Rudder (yaw).
    pub rudder: RcChannel,
}

/// Where the RC conventions (channel roles, PWM ranges, reversal, the GCS system id) come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RcSource {
    /// Read from the autopilot's parameters at connect (`RCMAP_*`, `RCn_*`, `SYSID_MYGCS`,
    /// `RC_OVERRIDE_TIME`); values the file states are checked against them.
    Autopilot,
    /// Stated in the file, every one of them (the autopilot's parameters, if it answers, are
    /// still checked against them).
    Config,
}

/// What the file states of one channel's PWM (`None`: not stated).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StatedPwm {
    /// `min`.
    pub min: Option<u16>,
    /// `trim`.
    pub trim: Option<u16>,
    /// `max`.
    pub max: Option<u16>,
    /// `reversed`.
    pub reversed: Option<bool>,
}

/// What the file states of the RC conventions, in `RCMAP` order (roll = aileron, pitch =
/// elevator, throttle, yaw = rudder).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RcStated {
    /// `[command.channels]`.
    pub channels: [Option<u8>; 4],
    /// `[command.pwm.*]`.
    pub pwm: [StatedPwm; 4],
    /// `command.gcs_sysid`.
    pub gcs_sysid: Option<u8>,
}

/// How commands go out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandOutput {
    /// SET_ATTITUDE_TARGET (ArduPlane GUIDED, PX4 Offboard).
    AttitudeTarget,
    /// RC_CHANNELS_OVERRIDE with a channel map.
    RcOverride(RcMap),
}

/// What a command means in an autopilot flight mode (ArduPlane, `mode_*.cpp`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandMode {
    /// MANUAL: the sticks are the surfaces; the daemon's own attitude loops fly them.
    Manual,
    /// FBWA: the sticks are pitch and roll *demands*, scaled by the autopilot's limits
    /// (`PTCH_LIM_MAX_DEG`, `PTCH_LIM_MIN_DEG`, `ROLL_LIMIT_DEG`); throttle direct.
    Fbwa,
    /// GUIDED: SET_ATTITUDE_TARGET (attitude and thrust).
    Guided,
}

impl CommandMode {
    /// ArduPlane's `custom_mode` number.
    pub fn plane_mode(self) -> u32 {
        match self {
            Self::Manual => 0,
            Self::Fbwa => 5,
            Self::Guided => 15,
        }
    }

    /// The mode's ArduPlane name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Manual => "MANUAL",
            Self::Fbwa => "FBWA",
            Self::Guided => "GUIDED",
        }
    }

    /// From an ArduPlane `custom_mode` number (only the modes the daemon can command in).
    pub fn from_plane_mode(n: u32) -> Option<Self> {
        [Self::Manual, Self::Fbwa, Self::Guided]
            .into_iter()
            .find(|m| m.plane_mode() == n)
    }
}

/// ArduPlane's name of a `custom_mode` number (for notices), `MODE n` when unknown.
pub fn plane_mode_name(n: u32) -> String {
    let name = match n {
        0 => "MANUAL",
        1 => "CIRCLE",
        2 => "STABILIZE",
        3 => "TRAINING",
        4 => "ACRO",
        5 => "FBWA",
        6 => "FBWB",
        7 => "CRUISE",
        8 => "AUTOTUNE",
        10 => "AUTO",
        11 => "RTL",
        12 => "LOITER",
        13 => "TAKEOFF",
        14 => "AVOID_ADSB",
        15 => "GUIDED",
        16 => "INITIALISING",
        17 => "QSTABILIZE",
        18 => "QHOVER",
        19 => "QLOITER",
        20 => "QLAND",
        21 => "QRTL",
        22 => "QAUTOTUNE",
        23 => "QACRO",
        24 => "THERMAL",
        25 => "LOITER_ALT_QLAND",
        _ => return format!("MODE {n}"),
    };
    name.into()
}

/// When the aircraft counts as airborne (see `daemon::gate`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateConfig {
    /// Height above home at or above which the gate opens, m.
    pub min_height_m: f64,
    /// Airspeed at or above which the gate opens, m/s.
    pub min_airspeed_mps: f64,
}

impl Default for GateConfig {
    fn default() -> Self {
        Self {
            // TSO-C117a / RTCA DO-220-era reactive systems: warnings inhibited below 50 ft.
            min_height_m: shearguard_core::units::ft_to_m(50.0),
            min_airspeed_mps: DEFAULT_GATE_AIRSPEED_MPS,
        }
    }
}

/// The gate's default airspeed, m/s (≈ 78 kt: below any flying 737-800 speed, above a
/// taxi or the early take-off roll).
pub const DEFAULT_GATE_AIRSPEED_MPS: f64 = 40.0;
/// The default pitch-demand rate, deg/s.
pub const DEFAULT_DEMAND_RATE_DPS: f64 = 5.0;

/// Which controller flies the escape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControllerSpec {
    /// The FAA/Boeing recovery procedure.
    Procedure,
    /// An ONNX policy file (`policies/*.onnx`, see `control::onnx_policy`): it commands the
    /// four controls; the advisory text comes from the SOP, or the recovery procedure.
    Onnx(PathBuf),
}

impl ControllerSpec {
    /// Parse `procedure` or `onnx:PATH`.
    ///
    /// # Errors
    /// What is wrong with it.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.split_once(':') {
            None if s == "procedure" => Ok(Self::Procedure),
            Some(("onnx", path)) if !path.trim().is_empty() => Ok(Self::Onnx(PathBuf::from(path))),
            Some(("onnx", _)) => Err(format!("`{s}`: empty policy path")),
            _ => Err(format!(
                "`{s}`: expected `procedure` (the FAA/Boeing recovery procedure) or `onnx:PATH` (a policy file)"
            )),
        }
    }
}

impl fmt::Display for ControllerSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Procedure => write!(f, "procedure"),
            Self::Onnx(p) => write!(f, "onnx:{}", p.display()),
        }
    }
}

/// What starts a guidance tick (the service loop; both keep the 10 Hz interval as the deadline).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickMode {
    /// As soon as a complete new set of inputs has arrived (ATTITUDE, VFR_HUD,
    /// GLOBAL_POSITION_INT, AOA_SSA, each updated since the last tick) and at least 90 % of the
    /// period has passed; the 10 Hz interval ticks when no such tick has run for 1.5 periods.
    Telemetry,
    /// On every tick of the free-running 10 Hz interval.
    Interval,
}

/// A link after the first.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraLink {
    /// Address.
    pub address: LinkAddress,
    /// Its signing, if any.
    pub signing: Option<Signing>,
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
        num(
            "detector.f_instant_at_least",
            d.f_instant_at_least,
            0.01,
            1.0,
        )?;
        num("detector.f_instant_hold_s", d.f_instant_hold_s, 0.0, 30.0)?;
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
        if mode == Mode::Command
            && command == CommandOutput::AttitudeTarget
            && matches!(controller, ControllerSpec::Onnx(_))
        {
            return Err(bad(
                "command.output",
                format!(
                    "`attitude-target` cannot carry the commands of `{controller}` (a policy commands the four controls, not an attitude): use `rc-override`"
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
                    if cm == CommandMode::Fbwa
                        && mode == Mode::Command
                        && matches!(controller, ControllerSpec::Onnx(_))
                    {
                        return Err(bad(
                            &field,
                            format!(
                                "in FBWA the sticks are attitude demands and cannot carry the surface commands of `{controller}`: list MANUAL for a policy"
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
            && matches!(controller, ControllerSpec::Onnx(_))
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

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("../../../../systemd/shearguard.toml");

    fn parse(text: &str) -> Result<Config, ConfigError> {
        Config::from_toml(text, Path::new("/etc/shearguard/shearguard.toml"))
    }

    #[test]
    fn example_config_parses() {
        let c = parse(EXAMPLE).unwrap();
        assert_eq!(c.link.to_string(), "udpin:0.0.0.0:14550");
        assert_eq!(c.component_id, 191);
        assert_eq!(c.system_id, 1);
        assert_eq!(c.mode, Mode::Advisory);
        assert_eq!(c.controller, ControllerSpec::Procedure);
        assert_eq!(c.staleness_s, 0.5);
        assert!(matches!(c.command, CommandOutput::RcOverride(_)));
        // Signing ships off (a key path that exists only once installed would fail a start);
        // the commented line names the unit's credential path (docs/systemd.md).
        assert!(c.signing.is_none());
        assert!(
            EXAMPLE.contains(
                "# signing_key_file = \"/run/credentials/shearguard.service/signing.key\""
            )
        );
        let signed = parse(&EXAMPLE.replace("# signing_key_file", "signing_key_file")).unwrap();
        assert!(signed.signing.is_some());
        assert!(c.tlog.is_some());
        let d = DetectorConfig::default();
        assert!((c.detector.armed_below_m - d.armed_below_m).abs() < 1e-9);
        assert_eq!(
            DetectorConfig {
                armed_below_m: d.armed_below_m,
                ..c.detector
            },
            d
        );
    }

    #[test]
    fn rc_source_autopilot_by_default_and_config_states_everything() {
        let c = parse(EXAMPLE).unwrap();
        assert_eq!(c.rc_source, RcSource::Autopilot);
        // The example states nothing: every convention comes from the autopilot.
        assert_eq!(c.rc_stated, RcStated::default());
        let base = "[link]\naddress = \"udpin:127.0.0.1:1\"\n[command]\noutput = \"rc-override\"\n";
        let c = parse(&format!(
            "{base}gcs_sysid = 255\n[command.pwm.elevator]\nreversed = true\ntrim = 1520\n"
        ))
        .unwrap();
        assert_eq!(c.rc_stated.pwm[1].reversed, Some(true));
        assert_eq!(c.rc_stated.pwm[1].trim, Some(1520));
        assert_eq!(c.rc_stated.pwm[1].min, None);
        assert_eq!(c.rc_stated.gcs_sysid, Some(255));
        let e = parse(&format!("{base}source = \"guess\"\n")).unwrap_err();
        assert_eq!(e.field(), Some("command.source"));
        // source = "config" with the elevator's `reversed` left out: refused, naming it.
        let mut t = format!(
            "{base}source = \"config\"\n[command.channels]\naileron = 1\nelevator = 2\nthrottle = 3\nrudder = 4\n"
        );
        for a in ["aileron", "elevator", "throttle", "rudder"] {
            let rev = if a == "elevator" {
                ""
            } else {
                "reversed = false\n"
            };
            t += &format!("[command.pwm.{a}]\nmin = 1100\ntrim = 1500\nmax = 1900\n{rev}");
        }
        let e = parse(&t).unwrap_err();
        assert_eq!(e.field(), Some("command.pwm.elevator.reversed"), "{e}");
        let c = parse(&t.replace(
            "[command.pwm.elevator]\n",
            "[command.pwm.elevator]\nreversed = false\n",
        ))
        .unwrap();
        assert_eq!(c.rc_source, RcSource::Config);
    }

    #[test]
    fn defaults_and_happy_path() {
        let c = parse("[link]\naddress = \"serial:/dev/ttyAMA0:921600\"\n").unwrap();
        assert_eq!(
            c.link,
            LinkAddress::Serial {
                path: "/dev/ttyAMA0".into(),
                baud: 921_600
            }
        );
        assert_eq!((c.system_id, c.component_id), (1, 191));
        assert_eq!((c.target_system, c.target_component), (1, 1));
        assert_eq!(c.mode, Mode::Advisory);
        assert_eq!(c.command, CommandOutput::AttitudeTarget);
        assert_eq!(c.staleness_s, DEFAULT_STALENESS_S);
        assert_eq!(c.wind_staleness_s, DEFAULT_WIND_STALENESS_S);
        assert!(c.signing.is_none() && c.tlog.is_none());
        assert_eq!(c.aircraft_profile, "paper");
        assert!(c.stick_shaker_alpha_rad > 0.1);
        assert_eq!(c.controller, ControllerSpec::Procedure);
        assert_eq!(c.tick, TickMode::Telemetry);
        assert_eq!(c.stream_rate_hz, Some(DEFAULT_STREAM_RATE_HZ));
        assert!(c.sop.is_none());
        // The airborne gate and the command modes by default.
        assert_eq!(c.gate, GateConfig::default());
        assert!((c.gate.min_height_m - 15.24).abs() < 1e-9);
        assert_eq!(c.command_modes, vec![CommandMode::Guided]);
        assert!(!c.forced_escape);
        let r = parse("[link]\naddress = \"udpin:0.0.0.0:1\"\n[command]\noutput = \"rc-override\"\n[command.pwm.throttle]\nmin = 1000\ntrim = 1000\nmax = 2000\n").unwrap();
        assert_eq!(r.command_modes, vec![CommandMode::Fbwa]);
        // ArduPlane's stock RC3 (trim at min) is accepted for the throttle.
        let CommandOutput::RcOverride(m) = r.command else {
            panic!()
        };
        assert_eq!((m.throttle.pwm.min, m.throttle.pwm.trim), (1000, 1000));

        let c = parse(
            "[link]\naddress = \"udpout:127.0.0.1:14550\"\nstream_rate_hz = 0\n[guidance]\nmode = \"command\"\ncontroller = \"onnx:policies/ar-ppo.onnx\"\nsop = \"policies/sop.toml\"\ntick = \"interval\"\n[command]\noutput = \"rc-override\"\nmodes = [\"manual\"]\n",
        )
        .unwrap();
        assert_eq!(c.command_modes, vec![CommandMode::Manual]);
        assert_eq!(
            c.controller,
            ControllerSpec::Onnx("policies/ar-ppo.onnx".into())
        );
        assert_eq!(c.controller.to_string(), "onnx:policies/ar-ppo.onnx");
        assert_eq!(c.sop.as_deref(), Some(Path::new("policies/sop.toml")));
        assert_eq!(c.tick, TickMode::Interval);
        assert_eq!(c.stream_rate_hz, None);
        // A policy in advisory mode needs no RC map.
        assert!(
            parse(
                "[link]\naddress = \"udpin:0.0.0.0:1\"\n[guidance]\ncontroller = \"onnx:a.onnx\"\n"
            )
            .is_ok()
        );

        let c = parse(
            r#"
[link]
address = "tcpout:127.0.0.1:5760"
system_id = 255
[guidance]
mode = "command"
staleness_s = 0.3
[command]
output = "rc-override"
[command.channels]
aileron = 5
elevator = 6
throttle = 7
rudder = 8
[command.pwm.elevator]
min = 1100
trim = 1520
max = 1900
reversed = true
[detector]
airspeed_rate_below_mps2 = -1.5
"#,
        )
        .unwrap();
        assert_eq!(c.mode, Mode::Command);
        assert_eq!(c.system_id, 255);
        assert_eq!(c.staleness_s, 0.3);
        assert_eq!(c.detector.airspeed_rate_below_mps2, -1.5);
        let CommandOutput::RcOverride(m) = c.command else {
            panic!()
        };
        assert_eq!(m.aileron.channel, 5);
        assert_eq!(m.rudder.channel, 8);
        assert_eq!(
            m.elevator.pwm,
            PwmRange {
                min: 1100,
                trim: 1520,
                max: 1900,
                reversed: true
            }
        );
        for s in [
            "udpin:0.0.0.0:14550",
            "udpout:10.0.0.2:14550",
            "tcpin:[::]:5760",
            "tcpout:localhost:5760",
            "serial:/dev/ttyUSB0:57600",
        ] {
            assert_eq!(LinkAddress::parse(s).unwrap().to_string(), s);
        }
    }

    #[test]
    fn bad_configs_name_the_field() {
        let link = "[link]\naddress = \"udpin:0.0.0.0:14550\"\n";
        let cases: Vec<(String, &str, &str)> = vec![
            (
                "[link]\naddress = \"udp:0.0.0.0:14550\"\n".into(),
                "link.address",
                "unknown scheme",
            ),
            (
                "[link]\naddress = \"udpin:0.0.0.0:99999\"\n".into(),
                "link.address",
                "port",
            ),
            (
                "[link]\naddress = \"serial:/dev/ttyS0:fast\"\n".into(),
                "link.address",
                "baud",
            ),
            (
                "[link]\naddress = \"tcpout::5760\"\n".into(),
                "link.address",
                "empty host",
            ),
            (
                format!("{link}component_id = 300\n"),
                "link.component_id",
                "outside",
            ),
            (
                format!("{link}system_id = 0\n"),
                "link.system_id",
                "outside",
            ),
            (
                format!("{link}signing_link_id = 3\n"),
                "link.signing_link_id",
                "without",
            ),
            (
                format!("{link}[guidance]\nmode = \"autopilot\"\n"),
                "guidance.mode",
                "expected",
            ),
            (
                format!("{link}[guidance]\ncontroller = \"pid\"\n"),
                "guidance.controller",
                "expected `procedure`",
            ),
            (
                format!("{link}[guidance]\ncontroller = \"onnx:\"\n"),
                "guidance.controller",
                "empty policy path",
            ),
            (
                format!(
                    "{link}[guidance]\nmode = \"command\"\ncontroller = \"onnx:p.onnx\"\n[command]\noutput = \"attitude-target\"\n"
                ),
                "command.output",
                "use `rc-override`",
            ),
            (
                format!("{link}[guidance]\nsop = \"\"\n"),
                "guidance.sop",
                "empty path",
            ),
            (
                format!("{link}[guidance]\ntick = \"often\"\n"),
                "guidance.tick",
                "expected `telemetry`",
            ),
            (
                format!("{link}stream_rate_hz = 0.5\n"),
                "link.stream_rate_hz",
                "0 (do not ask)",
            ),
            (
                format!("{link}stream_rate_hz = 100.0\n"),
                "link.stream_rate_hz",
                "outside",
            ),
            (
                format!("{link}[guidance]\nstaleness_s = nan\n"),
                "guidance.staleness_s",
                "not finite",
            ),
            (
                format!("{link}[guidance]\nstaleness_s = -1.0\n"),
                "guidance.staleness_s",
                "outside",
            ),
            (
                format!("{link}[guidance]\nwind_staleness_s = 20.0\n"),
                "guidance.wind_staleness_s",
                "outside",
            ),
            (
                format!("{link}[guidance]\naircraft_profile = \"ufo\"\n"),
                "guidance.aircraft_profile",
                "",
            ),
            (
                format!("{link}[command.channels]\nelevator = 17\n"),
                "command.channels.elevator",
                "channel 17 outside 1..=16",
            ),
            (
                format!("{link}[command.channels]\nrudder = 1\n"),
                "command.channels.rudder",
                "already used by aileron",
            ),
            (
                format!("{link}[command.pwm.aileron]\nmin = 1600\n"),
                "command.pwm.aileron",
                "min < trim < max",
            ),
            (
                format!("{link}[command.pwm.throttle]\nmin = 1600\n"),
                "command.pwm.throttle",
                "min <= trim < max",
            ),
            (
                format!("{link}[command]\noutput = \"rc-override\"\nmodes = [\"AUTO\"]\n"),
                "command.modes[0]",
                "ignores the sticks",
            ),
            (
                format!(
                    "{link}[command]\noutput = \"rc-override\"\nmodes = [\"FBWA\", \"GUIDED\"]\n"
                ),
                "command.modes[1]",
                "does not take",
            ),
            (
                format!("{link}[command]\noutput = \"rc-override\"\nmodes = []\n"),
                "command.modes",
                "empty",
            ),
            (
                format!(
                    "{link}[guidance]\nmode = \"command\"\ncontroller = \"onnx:p.onnx\"\n[command]\noutput = \"rc-override\"\n"
                ),
                "command.modes",
                "MANUAL",
            ),
            (
                format!(
                    "{link}[guidance]\nmode = \"command\"\ncontroller = \"onnx:p.onnx\"\n[command]\noutput = \"rc-override\"\nmodes = [\"FBWA\"]\n"
                ),
                "command.modes[0]",
                "attitude demands",
            ),
            (
                format!("{link}[command]\ndemand_rate_dps = 0.0\n"),
                "command.demand_rate_dps",
                "outside",
            ),
            (
                format!("{link}[gate]\nmin_height_m = -5.0\n"),
                "gate.min_height_m",
                "outside",
            ),
            (
                format!("{link}[gate]\nmin_airspeed_mps = nan\n"),
                "gate.min_airspeed_mps",
                "not finite",
            ),
            (
                format!("{link}[command.pwm.aileron]\nmax = 3000\n"),
                "command.pwm.aileron.max",
                "outside",
            ),
            (
                format!("{link}[command]\noutput = \"servo\"\n"),
                "command.output",
                "expected",
            ),
            (
                format!("{link}[detector]\nairspeed_rate_below_mps2 = inf\n"),
                "detector.airspeed_rate_below_mps2",
                "not finite",
            ),
            (
                format!("{link}[detector]\nclear_after_s = -2.0\n"),
                "detector.clear_after_s",
                "outside",
            ),
            (
                format!("{link}[detector]\nclear_after_s = 0.05\n"),
                "detector.clear_after_s",
                "shorter than the sample period 0.1 s",
            ),
            (
                format!("{link}[detector]\nenergy_hold_s = -1.0\n"),
                "detector.energy_hold_s",
                "cannot be negative",
            ),
            (
                format!("{link}[detector]\nf_instant_hold_s = nan\n"),
                "detector.f_instant_hold_s",
                "not finite",
            ),
            (
                format!("{link}[f_factor]\nwarning = 0.2\nsevere = 0.1\n"),
                "f_factor.severe",
                "below",
            ),
            (
                format!("{link}[advisory]\nrate_hz = 0.0\n"),
                "advisory.rate_hz",
                "outside",
            ),
            (format!("{link}tlog = \"  \"\n"), "link.tlog", "empty"),
        ];
        for (text, field, why) in &cases {
            let e = parse(text).expect_err(text);
            assert_eq!(e.field(), Some(*field), "{text}: {e}");
            let msg = e.to_string();
            assert!(
                msg.starts_with("/etc/shearguard/shearguard.toml: ")
                    && msg.contains(field)
                    && msg.contains(why),
                "{msg}"
            );
        }
        // Unknown keys and wrong types: toml names the key.
        for (text, key) in [
            (format!("{link}[guidance]\nmood = \"x\"\n"), "mood"),
            (format!("{link}[detector]\nthreshold = 1.0\n"), "threshold"),
            (
                format!("{link}[detector]\nenergy_loss = \"guess\"\n"),
                "energy_loss",
            ),
            (format!("{link}[command.channels]\nflaps = 5\n"), "flaps"),
            ("[link]\naddress = 5\n".to_string(), "address"),
            ("[guidance]\nmode = \"advisory\"\n".to_string(), "link"),
        ] {
            let e = parse(&text).expect_err(&text);
            assert!(matches!(e, ConfigError::Parse { .. }), "{e}");
            assert!(e.to_string().contains(key), "{e}");
        }
    }
}
