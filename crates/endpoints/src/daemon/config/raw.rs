//! The configuration file as written (strict TOML: unknown keys are errors), before any check.

use super::*;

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
    /// Controller spec (default `procedure`): `procedure`, `onnx:PATH`, or any controller spec a
    /// campaign accepts that flies onboard (a guidance law, `sop:PATH`, …; not `optimal`).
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
    /// `[log]`: rotation and limits of the `.tlog` and the text log.
    #[serde(default)]
    pub log: super::log::RawLog,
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
