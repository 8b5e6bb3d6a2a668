//! The autopilot's RC conventions, read at connect (pure: no tokio, no I/O).
//!
//! RC_CHANNELS_OVERRIDE replaces the autopilot's *pilot inputs*, so what a PWM means is the
//! autopilot's own configuration: which channel is which axis (`RCMAP_ROLL`, `RCMAP_PITCH`,
//! `RCMAP_THROTTLE`, `RCMAP_YAW`), each channel's `RCn_MIN`, `RCn_TRIM`, `RCn_MAX`,
//! `RCn_REVERSED` (ArduPlane, "Controlling Input Throw, Trim and Reversal",
//! <https://ardupilot.org/plane/docs/rc-throw-trim.html>), whom it takes overrides from
//! (`MAV_GCS_SYSID`, default 255: ArduPilot drops RC_CHANNELS_OVERRIDE from any other system
//! id), how long an override lasts (`RC_OVERRIDE_TIME`, default 3 s; 0 disables overrides,
//! −1 never times out) and the attitude limits that scale the sticks in FBWA
//! (`PTCH_LIM_MAX_DEG`, `PTCH_LIM_MIN_DEG`, `ROLL_LIMIT_DEG`; ArduPlane `mode_fbwa.cpp`: a
//! full stick demands the limit).
//!
//! # Parameter names by firmware
//! ArduPilot 4.7 (2025) moved the MAVLink parameters into the `MAV_` namespace
//! (`SYSID_MYGCS` → `MAV_GCS_SYSID`, `SYSID_THISMAV` → `MAV_SYSID`; the conversion table of
//! `ArduPlane/Parameters.cpp`), and 4.5/4.6 moved the attitude limits from centidegrees
//! (`LIM_PITCH_MAX`, `LIM_PITCH_MIN`, `LIM_ROLL_CD`) to degrees. A firmware has only one of
//! each pair and does not answer a PARAM_REQUEST_READ for a name it lacks, so each
//! [`Alternates`] is asked by **both** names at once; the first answer decides which name
//! the firmware uses (said in [`Conventions::names`] and on STATUSTEXT). Neither answering:
//! an unknown firmware, commands stay off.
//!
//! # The client
//! [`ParamClient`] asks with PARAM_REQUEST_READ by name (MAVLink parameter protocol), first
//! the RCMAP_* with the GCS system id, RC_OVERRIDE_TIME and the attitude limits, then the
//! four `RCn_*` of each mapped channel. A parameter without an answer is asked again every
//! [`RETRY_S`] (1 s), at most [`ATTEMPTS`] (5) times: after about 5 s without it the read has
//! **timed out** and command mode stays off (the advisory goes on); a reconnect or an
//! autopilot reboot starts a new read.
//!
//! # Resolving
//! [`resolve`]: the parameters → an [`RcMap`] (in `daemon::direct`'s terms), the system id
//! to send overrides as, and the time-out; every value the configuration states is compared
//! with the autopilot's, and a difference is a [`ConventionError::Mismatch`] naming the
//! parameter. Refused: an RC_OVERRIDE_TIME of 0 (the autopilot ignores overrides), negative
//! (−1: an override that never times out would hold the sticks for ever if the daemon died
//! or its link broke) or shorter than two command periods (0.2 s: the 10 Hz re-send could
//! not keep it alive), a channel outside 1–16 or used twice, a PWM range that is not
//! `min < trim < max` in 800–2200 µs (the throttle's trim may sit at its minimum, as
//! ArduPlane's `RC3_TRIM` default does), attitude limits that are not positive.

use super::config::{Config, PwmRange, RcChannel, RcMap, RcSource, RcStated};
use crate::vehicle::params::{param_id, param_name};
use shearguard_link::MavMessage;
use shearguard_link::dialect::{PARAM_REQUEST_READ_DATA, PARAM_VALUE_DATA};
use std::collections::BTreeMap;

/// Seconds between two requests of a parameter still unanswered.
pub const RETRY_S: f64 = 1.0;
/// Requests of one parameter before the read times out.
pub const ATTEMPTS: u32 = 5;
/// The daemon's command period, s (10 Hz): RC_OVERRIDE_TIME must be at least twice it.
pub const COMMAND_PERIOD_S: f64 = 0.1;

/// The RCMAP parameters, in `RcStated` order (roll = aileron, pitch = elevator, throttle,
/// yaw = rudder).
pub const RCMAP: [&str; 4] = ["RCMAP_ROLL", "RCMAP_PITCH", "RCMAP_THROTTLE", "RCMAP_YAW"];
/// The axes of [`RCMAP`], as the configuration names them.
pub const AXES: [&str; 4] = ["aileron", "elevator", "throttle", "rudder"];

/// One parameter known by two names: the current firmware's and the older one's, with the
/// factor from the older name's unit to the current one's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alternates {
    /// The name in current ArduPilot (4.7 and later for the MAVLink ids).
    pub current: &'static str,
    /// The name in older firmware.
    pub old: &'static str,
    /// Multiply an old-name value by this for the current unit (centidegrees → degrees: 0.01).
    pub old_scale: f32,
}

/// The GCS system id ArduPilot takes RC overrides from.
pub const GCS_SYSID: Alternates = Alternates {
    current: "MAV_GCS_SYSID",
    old: "SYSID_MYGCS",
    old_scale: 1.0,
};
/// FBWA's nose-up limit, deg (full back stick).
pub const PITCH_MAX: Alternates = Alternates {
    current: "PTCH_LIM_MAX_DEG",
    old: "LIM_PITCH_MAX",
    old_scale: 0.01,
};
/// FBWA's nose-down limit, deg (negative; full forward stick).
pub const PITCH_MIN: Alternates = Alternates {
    current: "PTCH_LIM_MIN_DEG",
    old: "LIM_PITCH_MIN",
    old_scale: 0.01,
};
/// FBWA's bank limit, deg (full stick).
pub const ROLL_LIMIT: Alternates = Alternates {
    current: "ROLL_LIMIT_DEG",
    old: "LIM_ROLL_CD",
    old_scale: 0.01,
};
/// Every parameter read by either of two names.
pub const ALTERNATES: [Alternates; 4] = [GCS_SYSID, PITCH_MAX, PITCH_MIN, ROLL_LIMIT];

/// The attitude limits that scale the sticks in FBWA (ArduPlane `ModeFBWA::update`: roll
/// demand = stick · roll limit; pitch demand = stick · max limit nose-up, stick · |min limit|
/// nose-down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeLimits {
    /// Nose-up limit, rad (> 0).
    pub pitch_max_rad: f64,
    /// Nose-down limit, rad (< 0).
    pub pitch_min_rad: f64,
    /// Bank limit, rad (> 0).
    pub roll_rad: f64,
}

/// Which name of each [`Alternates`] the firmware answered to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParamNames {
    /// The GCS system id's name.
    pub gcs_sysid: &'static str,
    /// The pitch limits' names are the current ones (`PTCH_LIM_*_DEG`), else the old.
    pub limits_current: bool,
}

/// Why the conventions cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConventionError {
    /// The configuration states a value the autopilot does not have.
    #[error("{param} = {autopilot} on the autopilot, but the config says {config} ({field})")]
    Mismatch {
        /// The autopilot's parameter.
        param: String,
        /// Its value.
        autopilot: f32,
        /// The configuration's value.
        config: f32,
        /// The configuration's field.
        field: String,
    },
    /// A parameter value that cannot be used.
    #[error("{param} = {value}: {reason}")]
    Unusable {
        /// The parameter.
        param: String,
        /// Its value.
        value: f32,
        /// Why.
        reason: String,
    },
    /// No answer after [`ATTEMPTS`] requests.
    #[error("{param}: no PARAM_VALUE after {attempts} requests ({seconds:.0} s)")]
    TimedOut {
        /// The first missing parameter.
        param: String,
        /// Requests sent.
        attempts: u32,
        /// Seconds.
        seconds: f64,
    },
}

/// The conventions to command with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conventions {
    /// Channels and PWM.
    pub map: RcMap,
    /// The system id the overrides are sent as (`MAV_GCS_SYSID` / `SYSID_MYGCS`).
    pub gcs_sysid: u8,
    /// How long an override lasts, s (`None`: not known, the configuration's conventions).
    pub override_time_s: Option<f64>,
    /// FBWA's stick scaling (`None`: not read, the configuration's conventions).
    pub limits: Option<AttitudeLimits>,
    /// The names the firmware answered to (`None`: the configuration's conventions).
    pub names: Option<ParamNames>,
}

/// The conventions the configuration states (`source = "config"`; the autopilot's, when it
/// answers, are still checked): the validated map, `command.gcs_sysid` (else our own system
/// id) and no known time-out.
pub fn from_config(cfg: &Config, map: RcMap) -> Conventions {
    Conventions {
        map,
        gcs_sysid: cfg.rc_stated.gcs_sysid.unwrap_or(cfg.system_id),
        override_time_s: None,
        limits: None,
        names: None,
    }
}

/// The value of `a` under whichever name was read (converted to the current unit), and the
/// name used.
pub fn alternate(params: &BTreeMap<String, f32>, a: &Alternates) -> Option<(f32, &'static str)> {
    params
        .get(a.current)
        .map(|v| (*v, a.current))
        .or_else(|| params.get(a.old).map(|v| (*v * a.old_scale, a.old)))
}

/// The autopilot's parameters → conventions, checked against what the configuration states
/// (`stated`; with `source = "config"` everything is stated).
///
/// # Errors
/// [`ConventionError`] naming the parameter.
pub fn resolve(
    params: &BTreeMap<String, f32>,
    stated: &RcStated,
) -> Result<Conventions, ConventionError> {
    let get = |name: &str| {
        params.get(name).copied().ok_or(ConventionError::Unusable {
            param: name.into(),
            value: f32::NAN,
            reason: "not read".into(),
        })
    };
    let unusable = |param: &str, value: f32, reason: &str| ConventionError::Unusable {
        param: param.into(),
        value,
        reason: reason.into(),
    };
    let mismatch = |param: &str, autopilot: f32, config: f32, field: String| {
        (autopilot != config).then(|| ConventionError::Mismatch {
            param: param.into(),
            autopilot,
            config,
            field,
        })
    };
    let mut chans = [0u8; 4];
    for (k, name) in RCMAP.iter().enumerate() {
        let v = get(name)?;
        if v.fract() != 0.0 || !(1.0..=16.0).contains(&v) {
            return Err(unusable(name, v, "not a channel 1..=16"));
        }
        if let Some(e) = stated.channels[k].and_then(|c| {
            mismatch(
                name,
                v,
                f32::from(c),
                format!("command.channels.{}", AXES[k]),
            )
        }) {
            return Err(e);
        }
        chans[k] = v as u8;
        if let Some(j) = chans[..k].iter().position(|&c| c == chans[k]) {
            return Err(unusable(
                name,
                v,
                &format!("channel already used by {}", RCMAP[j]),
            ));
        }
    }
    let mut out = [RcChannel {
        channel: 0,
        pwm: PwmRange::default(),
    }; 4];
    for k in 0..4 {
        let ch = chans[k];
        let name = |key: &str| format!("RC{ch}_{key}");
        let mut us = [0u16; 3];
        for (i, key) in ["MIN", "TRIM", "MAX"].iter().enumerate() {
            let p = name(key);
            let v = get(&p)?;
            if v.fract() != 0.0 || !(800.0..=2200.0).contains(&v) {
                return Err(unusable(&p, v, "not a PWM 800..=2200 µs"));
            }
            us[i] = v as u16;
        }
        let rev_name = name("REVERSED");
        let rev = get(&rev_name)?;
        if rev != 0.0 && rev != 1.0 {
            return Err(unusable(&rev_name, rev, "not 0 or 1"));
        }
        let [min, trim, max] = us;
        let throttle = k == 2;
        if !(min < max && (throttle || (min < trim && trim < max))) {
            return Err(unusable(
                &name("TRIM"),
                f32::from(trim),
                &format!("need MIN {min} < TRIM < MAX {max}"),
            ));
        }
        let sp = stated.pwm[k];
        let field = |key: &str| format!("command.pwm.{}.{key}", AXES[k]);
        for (p, a, c, key) in [
            (name("MIN"), min, sp.min, "min"),
            (name("TRIM"), trim, sp.trim, "trim"),
            (name("MAX"), max, sp.max, "max"),
        ] {
            if let Some(e) = c.and_then(|c| mismatch(&p, f32::from(a), f32::from(c), field(key))) {
                return Err(e);
            }
        }
        if let Some(e) = sp
            .reversed
            .and_then(|c| mismatch(&rev_name, rev, if c { 1.0 } else { 0.0 }, field("reversed")))
        {
            return Err(e);
        }
        // The throttle's trim is not used; keep the range valid when RC3_TRIM sits at an end.
        let trim = if throttle && !(min < trim && trim < max) {
            min + (max - min) / 2
        } else {
            trim
        };
        out[k] = RcChannel {
            channel: ch,
            pwm: PwmRange {
                min,
                trim,
                max,
                reversed: rev == 1.0,
            },
        };
    }
    let not_read = |a: &Alternates| ConventionError::Unusable {
        param: format!("{}/{}", a.current, a.old),
        value: f32::NAN,
        reason: "not read (neither name answered: unknown firmware)".into(),
    };
    let (gcs, gcs_name) = alternate(params, &GCS_SYSID).ok_or_else(|| not_read(&GCS_SYSID))?;
    if gcs.fract() != 0.0 || !(1.0..=255.0).contains(&gcs) {
        return Err(unusable(gcs_name, gcs, "not a system id 1..=255"));
    }
    if let Some(e) = stated
        .gcs_sysid
        .and_then(|c| mismatch(gcs_name, gcs, f32::from(c), "command.gcs_sysid".into()))
    {
        return Err(e);
    }
    let t = get("RC_OVERRIDE_TIME")?;
    if t == 0.0 {
        return Err(unusable(
            "RC_OVERRIDE_TIME",
            t,
            "0 disables RC overrides on the autopilot",
        ));
    }
    if t < 0.0 {
        return Err(unusable(
            "RC_OVERRIDE_TIME",
            t,
            "an override that never times out would hold if the daemon or its link died: set 1-5 s",
        ));
    }
    if !t.is_finite() || f64::from(t) < 2.0 * COMMAND_PERIOD_S {
        return Err(unusable(
            "RC_OVERRIDE_TIME",
            t,
            "shorter than two 0.1 s command periods: the overrides would time out between re-sends",
        ));
    }
    let override_time_s = Some(f64::from(t));
    let mut lim = [0.0f64; 3];
    let mut limits_current = true;
    for (k, (a, sign)) in [(PITCH_MAX, 1.0f32), (PITCH_MIN, -1.0), (ROLL_LIMIT, 1.0)]
        .iter()
        .enumerate()
    {
        let (v, name) = alternate(params, a).ok_or_else(|| not_read(a))?;
        if !(v * sign > 0.0 && v.abs() <= 90.0) {
            return Err(unusable(
                name,
                v,
                if *sign > 0.0 {
                    "an attitude limit must be above 0 and at most 90 deg"
                } else {
                    "the nose-down limit must be below 0 and at least -90 deg"
                },
            ));
        }
        limits_current &= name == a.current;
        lim[k] = f64::from(v).to_radians();
    }
    let [aileron, elevator, throttle, rudder] = out;
    Ok(Conventions {
        map: RcMap {
            aileron,
            elevator,
            throttle,
            rudder,
        },
        gcs_sysid: gcs as u8,
        override_time_s,
        limits: Some(AttitudeLimits {
            pitch_max_rad: lim[0],
            pitch_min_rad: lim[1],
            roll_rad: lim[2],
        }),
        names: Some(ParamNames {
            gcs_sysid: gcs_name,
            limits_current,
        }),
    })
}

/// Where a read stands.
#[derive(Debug, Clone, PartialEq)]
pub enum ReadState {
    /// Still asking.
    Pending,
    /// Every parameter read and usable.
    Known(Conventions),
    /// Timed out, unusable, or not what the configuration states.
    Failed(ConventionError),
}

/// The parameter client (see the module documentation).
#[derive(Debug, Clone)]
pub struct ParamClient {
    stated: RcStated,
    target: (u8, u8),
    values: BTreeMap<String, f32>,
    asked: BTreeMap<String, (u32, f64)>,
    started_s: Option<f64>,
    state: ReadState,
}

impl ParamClient {
    /// A client for the autopilot `target` (system, component), checking against `stated`.
    pub fn new(stated: RcStated, target: (u8, u8)) -> Self {
        Self {
            stated,
            target,
            values: BTreeMap::new(),
            asked: BTreeMap::new(),
            started_s: None,
            state: ReadState::Pending,
        }
    }

    /// Start (again, e.g. after a reconnect) at `now_s`.
    pub fn restart(&mut self, now_s: f64) {
        self.values.clear();
        self.asked.clear();
        self.started_s = Some(now_s);
        self.state = ReadState::Pending;
    }

    /// Where the read stands.
    pub fn state(&self) -> &ReadState {
        &self.state
    }

    /// The values read so far.
    pub fn values(&self) -> &BTreeMap<String, f32> {
        &self.values
    }

    /// The parameters needed now (the RCMAP set, then the mapped channels').
    fn wanted(&self) -> Vec<String> {
        let mut w: Vec<String> = RCMAP
            .iter()
            .map(|s| (*s).to_string())
            .chain(["RC_OVERRIDE_TIME".into()])
            .collect();
        for a in ALTERNATES {
            // Both names until the firmware answers to one of them.
            match (
                self.values.contains_key(a.current),
                self.values.contains_key(a.old),
            ) {
                (true, _) => w.push(a.current.into()),
                (false, true) => w.push(a.old.into()),
                (false, false) => {
                    w.push(a.current.into());
                    w.push(a.old.into());
                }
            }
        }
        if RCMAP.iter().all(|n| self.values.contains_key(*n)) {
            for n in RCMAP {
                let ch = self.values[n];
                if ch.fract() == 0.0 && (1.0..=16.0).contains(&ch) {
                    for key in ["MIN", "TRIM", "MAX", "REVERSED"] {
                        w.push(format!("RC{}_{key}", ch as u8));
                    }
                }
            }
        }
        w
    }

    fn request(&self, name: &str) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: self.target.0,
            target_component: self.target.1,
            param_id: param_id(name).into(),
        })
    }

    fn settle(&mut self) {
        if self.state != ReadState::Pending {
            return;
        }
        let wanted = self.wanted();
        if wanted.iter().all(|n| self.values.contains_key(n)) {
            // The RCMAP set may have grown the list: only final once all are in.
            self.state = match resolve(&self.values, &self.stated) {
                Ok(c) => ReadState::Known(c),
                Err(e) => ReadState::Failed(e),
            };
        }
    }

    /// Requests due at `now_s` (first asks and retries); moves to a time-out when a parameter
    /// has had [`ATTEMPTS`] requests and [`RETRY_S`] more without an answer.
    pub fn poll(&mut self, now_s: f64) -> Vec<MavMessage> {
        if self.state != ReadState::Pending {
            return Vec::new();
        }
        let started = *self.started_s.get_or_insert(now_s);
        let mut out = Vec::new();
        for name in self.wanted() {
            if self.values.contains_key(&name) {
                continue;
            }
            let (n, last) = self
                .asked
                .get(&name)
                .copied()
                .unwrap_or((0, f64::NEG_INFINITY));
            if now_s - last + 1e-9 < RETRY_S {
                continue;
            }
            if n >= ATTEMPTS {
                let param = ALTERNATES
                    .iter()
                    .find(|a| a.current == name || a.old == name)
                    .map_or(name, |a| {
                        format!("{} or {} (unknown firmware)", a.current, a.old)
                    });
                self.state = ReadState::Failed(ConventionError::TimedOut {
                    param,
                    attempts: n,
                    seconds: now_s - started,
                });
                return Vec::new();
            }
            self.asked.insert(name.clone(), (n + 1, now_s));
            out.push(self.request(&name));
        }
        out
    }

    /// A PARAM_VALUE from the autopilot; returns whether it was one we asked for.
    pub fn on_value(&mut self, v: &PARAM_VALUE_DATA) -> bool {
        let name = param_name(&v.param_id);
        if !self.wanted().contains(&name) {
            return false;
        }
        if self.state == ReadState::Pending {
            self.values.insert(name, v.param_value);
            self.settle();
        } else if let ReadState::Known(_) = self.state
            && self.values.get(&name) != Some(&v.param_value)
        {
            // A change after the read (someone set it): read everything again.
            self.values.insert(name, v.param_value);
            self.state = ReadState::Pending;
            self.settle();
        }
        true
    }

    /// Whether the conventions are the source-of-truth for commanding: with `source =
    /// "config"`, the configuration's own until the autopilot contradicts them.
    pub fn usable(&self, source: RcSource) -> bool {
        match (&self.state, source) {
            (ReadState::Known(_), _) => true,
            (ReadState::Pending | ReadState::Failed(ConventionError::TimedOut { .. }), s) => {
                s == RcSource::Config
            }
            (ReadState::Failed(_), _) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::dialect::MavParamType;

    fn ardu_defaults() -> BTreeMap<String, f32> {
        let mut m = BTreeMap::new();
        for (n, v) in RCMAP.iter().zip([1.0, 2.0, 3.0, 4.0]) {
            m.insert((*n).to_string(), v);
        }
        for ch in 1..=4 {
            m.insert(format!("RC{ch}_MIN"), 1100.0);
            m.insert(format!("RC{ch}_TRIM"), 1500.0);
            m.insert(format!("RC{ch}_MAX"), 1900.0);
            m.insert(format!("RC{ch}_REVERSED"), 0.0);
        }
        m.insert("MAV_GCS_SYSID".into(), 255.0);
        m.insert("RC_OVERRIDE_TIME".into(), 3.0);
        m.insert("PTCH_LIM_MAX_DEG".into(), 25.0);
        m.insert("PTCH_LIM_MIN_DEG".into(), -20.0);
        m.insert("ROLL_LIMIT_DEG".into(), 65.0);
        m
    }

    /// The same autopilot on firmware before 4.7 / 4.5: the old names, limits in centidegrees.
    fn old_firmware() -> BTreeMap<String, f32> {
        let mut m = ardu_defaults();
        for a in ALTERNATES {
            let v = m.remove(a.current).unwrap();
            m.insert(a.old.into(), v / a.old_scale);
        }
        m
    }

    fn value(name: &str, v: f32) -> PARAM_VALUE_DATA {
        PARAM_VALUE_DATA {
            param_value: v,
            param_count: 1,
            param_index: 0,
            param_id: param_id(name).into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }
    }

    fn names(out: &[MavMessage]) -> Vec<String> {
        out.iter()
            .map(|m| match m {
                MavMessage::PARAM_REQUEST_READ(r) => {
                    assert_eq!(r.param_index, -1);
                    assert_eq!((r.target_system, r.target_component), (1, 1));
                    param_name(&r.param_id)
                }
                other => panic!("{other:?}"),
            })
            .collect()
    }

    #[test]
    fn arduplane_defaults_resolve() {
        let c = resolve(&ardu_defaults(), &RcStated::default()).unwrap();
        assert_eq!(c.map.elevator.channel, 2);
        assert_eq!(
            c.map.elevator.pwm,
            PwmRange {
                min: 1100,
                trim: 1500,
                max: 1900,
                reversed: false
            }
        );
        assert_eq!(c.gcs_sysid, 255);
        assert_eq!(c.override_time_s, Some(3.0));
        let lim = c.limits.unwrap();
        assert!((lim.pitch_max_rad.to_degrees() - 25.0).abs() < 1e-9);
        assert!((lim.pitch_min_rad.to_degrees() + 20.0).abs() < 1e-9);
        assert!((lim.roll_rad.to_degrees() - 65.0).abs() < 1e-9);
        assert_eq!(c.names.unwrap().gcs_sysid, "MAV_GCS_SYSID");
        // Older firmware: the same conventions under the old names and units.
        let o = resolve(&old_firmware(), &RcStated::default()).unwrap();
        assert_eq!(o.map, c.map);
        assert_eq!(o.gcs_sysid, 255);
        let ol = o.limits.unwrap();
        assert!((ol.pitch_max_rad - lim.pitch_max_rad).abs() < 1e-6);
        assert!((ol.roll_rad - lim.roll_rad).abs() < 1e-6);
        assert_eq!(
            o.names.unwrap(),
            ParamNames {
                gcs_sysid: "SYSID_MYGCS",
                limits_current: false
            }
        );
        // Neither name: refused, both named.
        let mut none = ardu_defaults();
        none.remove("MAV_GCS_SYSID");
        let e = resolve(&none, &RcStated::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("MAV_GCS_SYSID/SYSID_MYGCS"), "{e}");
    }

    #[test]
    fn stock_arduplane_throttle_trim_at_minimum_is_accepted() {
        // ArduPlane's default RC3_TRIM is RC3_MIN (1000): the throttle has no centre.
        let mut p = ardu_defaults();
        p.insert("RC3_MIN".into(), 1000.0);
        p.insert("RC3_TRIM".into(), 1000.0);
        p.insert("RC3_MAX".into(), 2000.0);
        let c = resolve(&p, &RcStated::default()).unwrap();
        assert_eq!(
            (c.map.throttle.pwm.min, c.map.throttle.pwm.max),
            (1000, 2000)
        );
    }

    #[test]
    fn mismatch_and_unusable_values_name_the_parameter() {
        let mut stated = RcStated::default();
        stated.pwm[1].reversed = Some(false);
        let mut p = ardu_defaults();
        p.insert("RC2_REVERSED".into(), 1.0);
        let e = resolve(&p, &stated).unwrap_err();
        assert!(
            matches!(&e, ConventionError::Mismatch { param, field, .. }
                if param == "RC2_REVERSED" && field == "command.pwm.elevator.reversed"),
            "{e}"
        );
        let mut stated = RcStated::default();
        stated.channels[1] = Some(2);
        let mut p = ardu_defaults();
        p.insert("RCMAP_PITCH".into(), 6.0);
        for k in ["MIN", "TRIM", "MAX", "REVERSED"] {
            p.insert(format!("RC6_{k}"), p[&format!("RC2_{k}")]);
        }
        assert!(
            resolve(&p, &stated)
                .unwrap_err()
                .to_string()
                .contains("RCMAP_PITCH")
        );
        // Without a statement the autopilot's channel is taken.
        assert_eq!(
            resolve(&p, &RcStated::default())
                .unwrap()
                .map
                .elevator
                .channel,
            6
        );
        for (name, v, want) in [
            ("RC_OVERRIDE_TIME", 0.0, "disables"),
            ("RC_OVERRIDE_TIME", 0.1, "shorter"),
            ("RC_OVERRIDE_TIME", -1.0, "never times out"),
            ("PTCH_LIM_MAX_DEG", 0.0, "above 0"),
            ("PTCH_LIM_MIN_DEG", 5.0, "below 0"),
            ("ROLL_LIMIT_DEG", 120.0, "at most 90"),
            ("RC2_REVERSED", 2.0, "0 or 1"),
            ("RC1_TRIM", 1950.0, "MIN"),
            ("RCMAP_YAW", 1.0, "already used"),
            ("MAV_GCS_SYSID", 0.0, "system id"),
        ] {
            let mut p = ardu_defaults();
            p.insert(name.into(), v);
            let e = resolve(&p, &RcStated::default()).unwrap_err().to_string();
            assert!(e.contains(want), "{name}={v}: {e}");
        }
        let stated = RcStated {
            gcs_sysid: Some(1),
            ..RcStated::default()
        };
        assert!(
            resolve(&ardu_defaults(), &stated)
                .unwrap_err()
                .to_string()
                .contains("MAV_GCS_SYSID")
        );
    }

    #[test]
    fn client_asks_in_two_rounds_retries_and_times_out() {
        let mut c = ParamClient::new(RcStated::default(), (1, 1));
        c.restart(0.0);
        let first = names(&c.poll(0.0));
        // RCMAP ×4, RC_OVERRIDE_TIME, and both names of each of the four alternates.
        assert_eq!(first.len(), 13, "{first:?}");
        for a in ALTERNATES {
            assert!(first.contains(&a.current.to_string()) && first.contains(&a.old.to_string()));
        }
        assert!(c.poll(0.5).is_empty(), "no retry before 1 s");
        let p = ardu_defaults();
        // Current firmware: only the current names answer.
        for n in &first {
            if let Some(v) = p.get(n) {
                assert!(c.on_value(&value(n, *v)));
            }
        }
        assert!(!c.on_value(&value("SOMETHING_ELSE", 1.0)));
        let second = names(&c.poll(0.6));
        // The old names are no longer asked once the current ones answered.
        assert_eq!(second.len(), 16, "{second:?}");
        assert!(second.contains(&"RC2_REVERSED".to_string()));
        assert_eq!(*c.state(), ReadState::Pending);
        assert!(!c.usable(RcSource::Autopilot) && c.usable(RcSource::Config));
        for n in &second[..15] {
            c.on_value(&value(n, p[n]));
        }
        // The last one never answers: asked again each second, then a time-out.
        let mut asked = 1;
        for k in 1..10 {
            let t = 0.6 + f64::from(k);
            asked += c.poll(t).len();
        }
        assert_eq!(asked as u32, ATTEMPTS);
        assert!(
            matches!(c.state(), ReadState::Failed(ConventionError::TimedOut { param, .. }) if *param == second[15]),
            "{:?}",
            c.state()
        );
        // A reconnect starts again; an older firmware answers to the old names → known.
        let p = old_firmware();
        c.restart(20.0);
        let all: Vec<String> = names(&c.poll(20.0));
        for n in &all {
            if let Some(v) = p.get(n) {
                c.on_value(&value(n, *v));
            }
        }
        for n in names(&c.poll(20.1)) {
            c.on_value(&value(&n, p[&n]));
        }
        assert!(
            matches!(c.state(), ReadState::Known(k) if k.gcs_sysid == 255
                && k.names.unwrap().gcs_sysid == "SYSID_MYGCS"),
            "{:?}",
            c.state()
        );
        // A changed value afterwards is re-checked.
        c.on_value(&value("RC2_REVERSED", 1.0));
        assert!(matches!(c.state(), ReadState::Known(k) if k.map.elevator.pwm.reversed));
        // A firmware that knows neither name: the read times out naming both.
        let mut c = ParamClient::new(RcStated::default(), (1, 1));
        c.restart(0.0);
        let mut p = ardu_defaults();
        p.remove("MAV_GCS_SYSID");
        for k in 0..20 {
            for n in names(&c.poll(f64::from(k) * 0.5)) {
                if let Some(v) = p.get(&n) {
                    c.on_value(&value(&n, *v));
                }
            }
        }
        let ReadState::Failed(e) = c.state() else {
            panic!("{:?}", c.state())
        };
        let e = e.to_string();
        assert!(
            e.contains("MAV_GCS_SYSID or SYSID_MYGCS (unknown firmware)"),
            "{e}"
        );
    }
}
