//! The checked configuration's parts: modes, PWM ranges and RC maps, the gate, the controller spec, the tick, extra links.

use super::*;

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
    /// Any other controller spec a campaign accepts and that flies on what the daemon has (an
    /// expert guidance law, `toga-pitch:DEG`, `pid`, `sop:PATH`, … see `control::KNOWN`), built by
    /// `control::build`, under the daemon's monitor (`guidance.rta`): it commands the four
    /// controls, like a policy. `rta:SPEC` is SPEC (the daemon's monitor bounds it).
    Spec(String),
}

/// Specs a campaign accepts that the daemon refuses, and why.
const NOT_ONBOARD: &[(&str, &str)] = &[
    (
        "optimal",
        "the optimal bound optimises against the scenario's known wind, which no aircraft has: it needs a scenario",
    ),
    (
        "pilot",
        "a model of a human pilot's response, for simulation only, not guidance",
    ),
    (
        "hold",
        "holds the approach trim (stick and throttle fixed) through the warning: a simulation baseline, not an escape",
    ),
];

/// The controller names that fly a pitch attitude reference (the expert guidance laws and
/// `guided`): an attitude-flying autopilot can be given it.
pub const ATTITUDE_LAWS: [&str; 7] = [
    "toga-pitch",
    "alpha-hold",
    "gamma",
    "sgg",
    "altitude",
    "zhao-bryson",
    shearguard_guidance::control::guidance_action::GUIDED_NAME,
];

impl ControllerSpec {
    /// Parse a controller spec: `procedure`, `onnx:PATH`, or any other spec
    /// `control::build` accepts (checked here: the gains of a law, the file of an SOP), except
    /// those that need a scenario (`optimal`) or make no sense onboard (`pilot`, `hold`);
    /// `onnx-bare:PATH` is `onnx:PATH` with `guidance.rta = "off"`.
    ///
    /// # Errors
    /// What is wrong with it.
    pub fn parse(s: &str) -> Result<Self, String> {
        let inner = s.strip_prefix("rta:").unwrap_or(s);
        let (name, args) = inner.split_once(':').unwrap_or((inner, ""));
        if let Some((_, why)) = NOT_ONBOARD.iter().find(|(n, _)| *n == name) {
            return Err(format!("`{s}`: not flown onboard: {why}"));
        }
        match (name, args) {
            ("procedure", "") => Ok(Self::Procedure),
            ("onnx", path) if !path.trim().is_empty() => Ok(Self::Onnx(PathBuf::from(path))),
            ("onnx", _) => Err(format!("`{s}`: empty policy path")),
            (shearguard_guidance::control::BARE_ONNX, _) => Err(format!(
                "`{s}`: write `onnx:PATH` with `guidance.rta = \"off\"` for the bare policy"
            )),
            ("rta", _) => Err(format!(
                "`{s}`: one `rta:` is enough (the daemon's monitor bounds the controller)"
            )),
            _ => match shearguard_guidance::control::build(inner) {
                Ok(_) => Ok(Self::Spec(inner.to_string())),
                Err(e) => Err(format!(
                    "`{s}`: {e}; expected `procedure` (the FAA/Boeing recovery procedure), `onnx:PATH` (a policy file) or another controller spec of a campaign"
                )),
            },
        }
    }

    /// Whether the controller flies a pitch attitude that an attitude-flying autopilot (FBWA's
    /// stick demands, GUIDED's SET_ATTITUDE_TARGET) can be given
    /// ([`Controller::pitch_reference_rad`](shearguard_core::contract::Controller::pitch_reference_rad)):
    /// the procedure, the expert laws ([`ATTITUDE_LAWS`]) with or without `rta:`, and a policy
    /// file of a guidance action space. A policy of the surface space, `pid`, an SOP follower,
    /// or a file that cannot be read are not.
    pub fn flies_attitudes(&self) -> bool {
        match self {
            Self::Procedure => true,
            Self::Spec(s) => {
                let name = s.split(':').next().unwrap_or("");
                ATTITUDE_LAWS.contains(&name)
            }
            Self::Onnx(p) => shearguard_guidance::format::onnx::read_onnx(p).is_ok_and(|n| {
                n.metadata
                    .get(shearguard_guidance::format::obs::ACTION_SPACE_KEY)
                    .is_some_and(|v| v.starts_with("guidance"))
            }),
        }
    }

    /// Whether the controller commands the four controls without a pitch attitude (not
    /// [`flies_attitudes`](Self::flies_attitudes)): only MANUAL's stick-as-surface override can
    /// carry it.
    pub fn commands_surfaces(&self) -> bool {
        !self.flies_attitudes()
    }
}

impl fmt::Display for ControllerSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Procedure => write!(f, "procedure"),
            Self::Onnx(p) => write!(f, "onnx:{}", p.display()),
            Self::Spec(s) => write!(f, "{s}"),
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
