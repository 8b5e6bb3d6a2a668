//! The autopilot's RC conventions, read at connect (pure: no tokio, no I/O).
//!
//! RC_CHANNELS_OVERRIDE replaces the autopilot's *pilot inputs*, so what a PWM means is the
//! autopilot's own configuration: which channel is which axis (`RCMAP_ROLL`, `RCMAP_PITCH`,
//! `RCMAP_THROTTLE`, `RCMAP_YAW`), each channel's `RCn_MIN`, `RCn_TRIM`, `RCn_MAX`,
//! `RCn_REVERSED` (ArduPlane, "Controlling Input Throw, Trim and Reversal",
//! <https://ardupilot.org/plane/docs/rc-throw-trim.html>), whom it takes overrides from
//! (`SYSID_MYGCS`, default 255: ArduPilot drops RC_CHANNELS_OVERRIDE from any other system
//! id) and how long an override lasts (`RC_OVERRIDE_TIME`, default 3 s; 0 disables
//! overrides, −1 never times out).
//!
//! # The client
//! [`ParamClient`] asks with PARAM_REQUEST_READ by name (MAVLink parameter protocol), first
//! the RCMAP_* with SYSID_MYGCS and RC_OVERRIDE_TIME, then the four `RCn_*` of each mapped
//! channel. A parameter without an answer is asked again every [`RETRY_S`] (1 s), at most
//! [`ATTEMPTS`] (5) times: after about 5 s without it the read has **timed out** and command
//! mode stays off (the advisory goes on); a reconnect starts a new read.
//!
//! # Resolving
//! [`resolve`]: the parameters → an [`RcMap`] (in `daemon::command`'s terms), the system id
//! to send overrides as, and the time-out; every value the configuration states is compared
//! with the autopilot's, and a difference is a [`ConventionError::Mismatch`] naming the
//! parameter. Refused: an RC_OVERRIDE_TIME of 0 (the autopilot ignores overrides) or shorter
//! than two command periods (0.2 s: the 10 Hz re-send could not keep it alive), a channel
//! outside 1–16 or used twice, a PWM range that is not `min < trim < max` in 800–2200 µs.

use super::config::{Config, PwmRange, RcChannel, RcMap, RcSource, RcStated};
use crate::link::MavMessage;
use crate::link::dialect::{PARAM_REQUEST_READ_DATA, PARAM_VALUE_DATA};
use crate::vehicle::params::{param_id, param_name};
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
    /// The system id overrides are sent as (`SYSID_MYGCS`).
    pub gcs_sysid: u8,
    /// How long an override lasts, s (`None`: until released; `RC_OVERRIDE_TIME = −1`).
    pub override_time_s: Option<f64>,
}

/// The conventions the configuration states (`source = "config"`; the autopilot's, when it
/// answers, are still checked): the validated map, `command.gcs_sysid` (else our own system
/// id) and no known time-out.
pub fn from_config(cfg: &Config, map: RcMap) -> Conventions {
    Conventions {
        map,
        gcs_sysid: cfg.rc_stated.gcs_sysid.unwrap_or(cfg.system_id),
        override_time_s: None,
    }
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
    let gcs = get("SYSID_MYGCS")?;
    if gcs.fract() != 0.0 || !(1.0..=255.0).contains(&gcs) {
        return Err(unusable("SYSID_MYGCS", gcs, "not a system id 1..=255"));
    }
    if let Some(e) = stated
        .gcs_sysid
        .and_then(|c| mismatch("SYSID_MYGCS", gcs, f32::from(c), "command.gcs_sysid".into()))
    {
        return Err(e);
    }
    let t = get("RC_OVERRIDE_TIME")?;
    let override_time_s = if t == -1.0 {
        None
    } else if t == 0.0 {
        return Err(unusable(
            "RC_OVERRIDE_TIME",
            t,
            "0 disables RC overrides on the autopilot",
        ));
    } else if !t.is_finite() || f64::from(t) < 2.0 * COMMAND_PERIOD_S {
        return Err(unusable(
            "RC_OVERRIDE_TIME",
            t,
            "shorter than two 0.1 s command periods: the overrides would time out between re-sends",
        ));
    } else {
        Some(f64::from(t))
    };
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
            .chain(["SYSID_MYGCS".into(), "RC_OVERRIDE_TIME".into()])
            .collect();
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
                self.state = ReadState::Failed(ConventionError::TimedOut {
                    param: name,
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
    use crate::link::dialect::MavParamType;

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
        m.insert("SYSID_MYGCS".into(), 255.0);
        m.insert("RC_OVERRIDE_TIME".into(), 3.0);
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
            ("RC2_REVERSED", 2.0, "0 or 1"),
            ("RC1_TRIM", 1950.0, "MIN"),
            ("RCMAP_YAW", 1.0, "already used"),
            ("SYSID_MYGCS", 0.0, "system id"),
        ] {
            let mut p = ardu_defaults();
            p.insert(name.into(), v);
            let e = resolve(&p, &RcStated::default()).unwrap_err().to_string();
            assert!(e.contains(want), "{name}={v}: {e}");
        }
        let mut p = ardu_defaults();
        p.insert("RC_OVERRIDE_TIME".into(), -1.0);
        assert_eq!(
            resolve(&p, &RcStated::default()).unwrap().override_time_s,
            None
        );
        let stated = RcStated {
            gcs_sysid: Some(1),
            ..RcStated::default()
        };
        assert!(
            resolve(&ardu_defaults(), &stated)
                .unwrap_err()
                .to_string()
                .contains("SYSID_MYGCS")
        );
    }

    #[test]
    fn client_asks_in_two_rounds_retries_and_times_out() {
        let mut c = ParamClient::new(RcStated::default(), (1, 1));
        c.restart(0.0);
        let first = names(&c.poll(0.0));
        assert_eq!(first.len(), 6);
        assert!(first.contains(&"RCMAP_PITCH".to_string()));
        assert!(c.poll(0.5).is_empty(), "no retry before 1 s");
        let p = ardu_defaults();
        for n in &first {
            assert!(c.on_value(&value(n, p[n])));
        }
        assert!(!c.on_value(&value("SOMETHING_ELSE", 1.0)));
        let second = names(&c.poll(0.6));
        assert_eq!(second.len(), 16);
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
        // A reconnect starts again; all answered → known.
        c.restart(20.0);
        let all: Vec<String> = names(&c.poll(20.0));
        for n in &all {
            c.on_value(&value(n, p[n]));
        }
        for n in names(&c.poll(20.1)) {
            c.on_value(&value(&n, p[&n]));
        }
        assert!(matches!(c.state(), ReadState::Known(k) if k.gcs_sysid == 255));
        // A changed value afterwards is re-checked.
        c.on_value(&value("RC2_REVERSED", 1.0));
        assert!(matches!(c.state(), ReadState::Known(k) if k.map.elevator.pwm.reversed));
    }
}
