//! The per-tick decision, pure and deterministic: [`Telemetry`] at local time `now_s` →
//! a [`control::Observation`](shearguard_core::contract::Observation) (when every needed sample is fresh
//! and finite, see [`staleness`](super::staleness)) → the warning detector → the controller (the
//! FAA/Boeing recovery procedure) → STATUSTEXT / NAMED_VALUE_FLOAT advisories and, in command
//! mode during the escape only, one command.
//!
//! Observation from telemetry: [`shearguard_guidance::sensor::estimate`], the estimator the sensor model of
//! the campaign and the training environment shares: airspeed = VFR_HUD TAS, its rate a
//! first-order-filtered difference of successive samples; height = GLOBAL_POSITION_INT relative
//! altitude; vertical speed = −v_D; attitude and rates = ATTITUDE; α, β = AOA_SSA; throttle =
//! the VFR_HUD lever; surface positions estimated from the commands (below). F-factor:
//! `F = Ẇx/g − W_h/V` as a reactive windshear system computes it, from air data and inertial
//! data (the wind `v_ground − v_air` with `v_air` from TAS, attitude and the vanes; `Ẇx` a
//! filtered difference of its along-track component, `W_h` inertial against air-mass vertical
//! speed), and its trailing 1-km mean over the GLOBAL_POSITION_INT track. The WIND message (an
//! autopilot's EKF estimate: lagged, no vertical) is still required fresh but not used for F.
//!
//! Stale or invalid telemetry: no command (from the first tick at which a sample is older than
//! the limit), one degraded advisory per degraded period (not every tick), a release of the RC
//! override if one was active, the rate estimators reset; one "restored" notice when it ends.
//!
//! # Controllers
//! `procedure` (the default): the recovery procedure both commands (command mode) and gives the
//! advisory text. `onnx:PATH` ([`Guidance::load`] loads and checks the policy, see
//! `control::onnx_policy`): the policy's four controls are the commands (RC override), and the
//! advisory stays the recovery procedure, labelled as such. Any other controller spec a campaign
//! accepts and that flies on the daemon's observation (an expert guidance law of
//! `control::laws`, `toga-pitch:DEG`, `sop:PATH`, …) is built by `control::build` and flown as a
//! policy is, under the same monitor (`guidance.rta`).
//!
//! # Surface positions (ONNX policies)
//! A policy's observation layout includes the elevator, aileron and rudder positions, which no
//! telemetry message streams. Guidance estimates them: the last commanded surfaces (in advisory
//! mode: the last advised ones, as if followed) passed through the actuator model of the
//! configured profile — position limits, then the rate limit over the time since the previous
//! tick — starting from, and returning to after a release, the trim (`trim_elevator_deg`, zero
//! aileron and rudder). With a pure rate limiter as the surface model (the simulator's, see
//! `sim::actuators`) this is exact when the aircraft applies the commands at the tick; an
//! autopilot's servo lag or a pilot's own inputs make it an estimate.

use super::advisory::{self, Instruments, StatusTextEncoder, Step, StepLimits, names};
use super::config::ConfigError;
use super::config::DETECTOR_SAMPLE_PERIOD_S as PERIOD_S;
use super::config::{CommandMode, CommandOutput, Config, ControllerSpec, Mode, RcSource};
use super::conventions::{self, Conventions};
use super::direct::{self, Target};
use super::gate;
use super::staleness::{self, Fresh};
use shearguard_core::contract::detector::{Warning, WarningState};
use shearguard_core::contract::{ControlInput, Controller, EpisodeContext, Observation};
use shearguard_core::sim::actuators::Controls;
use shearguard_guidance::control::monitored_policy;
use shearguard_guidance::control::procedure::RecoveryProcedure;
use shearguard_guidance::control::rta::Rta;
use shearguard_guidance::format::sop::{Sop, SopStep};
use shearguard_guidance::sensor::estimate::{self, Estimator, Samples};
use shearguard_link::MavMessage;
use shearguard_link::convert::Telemetry;
use shearguard_link::dialect::MavSeverity;

/// Time constant of the airspeed-rate and wind-rate filters, s.
pub const RATE_FILTER_S: f64 = estimate::RATE_FILTER_S;
/// A gap between samples longer than this resets a rate estimate, s.
pub const RATE_MAX_GAP_S: f64 = estimate::RATE_MAX_GAP_S;
/// Minimum time between two step advisories, s (no flapping).
pub const STEP_MIN_GAP_S: f64 = 1.0;
/// Telemetry missing before, and this long after, the autopilot's first HEARTBEAT is not said
/// as an ERROR: the first streams take a moment to arrive (SET_MESSAGE_INTERVAL, a booting
/// autopilot coming up at its default 1 Hz), s. After it, a loss is said at once.
pub const STARTUP_GRACE_S: f64 = 5.0;
/// NAMED_VALUE_FLOAT of the pitch *demand* sent in FBWA (ramped toward `ws_pitch`), deg.
pub const DEMAND_PITCH: &str = "ws_dem";
/// At most one out-of-order notice ([`advisory::old_frames_text`]) per this many seconds.
pub const OLD_FRAMES_NOTICE_GAP_S: f64 = 10.0;

/// What guidance is doing.
#[derive(Debug, Clone, PartialEq)]
pub enum GuidanceState {
    /// Monitoring, no warning.
    Nominal,
    /// Windshear warning: escape guidance active.
    Warning,
    /// Guidance unavailable (stale or invalid telemetry), with the reason.
    Degraded(String),
}

/// One tick's output.
#[derive(Debug, Clone, PartialEq)]
pub struct GuidanceOutput {
    /// STATUSTEXT chunks and NAMED_VALUE_FLOAT values, in send order.
    pub advisories: Vec<MavMessage>,
    /// The command of this tick (command mode, escape active, finite inputs only).
    pub command: Option<MavMessage>,
    /// Sent once when commanding stops: the RC override handed back to RC (none for
    /// SET_ATTITUDE_TARGET, which the autopilot times out).
    pub release: Option<MavMessage>,
    /// State after this tick.
    pub state: GuidanceState,
}

/// At most one α-protection or thrust-rule notice per this many seconds (hand-overs to the
/// procedure and back, which have their own hysteresis, are always said).
pub const RTA_TEXT_MIN_GAP_S: f64 = 5.0;

/// The run-time assurance monitor's notices, each one STATUSTEXT of at most 50 bytes (one
/// message, `id` 0: whole on a MAVLink 1 link and a one-line HUD).
pub mod rta_notice {
    /// Control passed to the recovery function (the procedure unless the policy file names
    /// another, `rta_recovery`): `what` (an input's name) left the training envelope.
    pub fn handed_over(what: &str) -> String {
        format!("RTA: RECOVERY: {what} OUT OF ENVELOPE")
    }
    /// Back to the policy.
    pub const HANDED_BACK: &str = "RTA: POLICY BACK IN COMMAND (IN ENVELOPE)";
    /// The α limiter started limiting the elevator.
    pub const ALPHA_ON: &str = "RTA: ALPHA PROTECTION ON: ALPHA HELD BELOW SHAKER";
    /// … and let go.
    pub const ALPHA_OFF: &str = "RTA: ALPHA PROTECTION RELEASED";
    /// The thrust rule raised the throttle to maximum (the rule's height, m; infinite: every
    /// height in the warning).
    pub fn thrust_raised(height_m: f64) -> String {
        if height_m.is_finite() {
            format!(
                "RTA: THRUST RULE: TOGA IN WARNING BELOW {:.0} FT",
                shearguard_core::units::m_to_ft(height_m)
            )
        } else {
            "RTA: THRUST RULE: TOGA IN WARNING".into()
        }
    }
}

/// The run-time assurance monitor's STATUSTEXT ([`rta_notice`]): a line when control passes to
/// the procedure (naming the input that left the training envelope) and back, when the α
/// protection starts limiting the elevator, when it is released, and when the thrust rule
/// raises the throttle.
#[derive(Debug, Clone, Default)]
struct RtaText {
    alpha_said: bool,
    thrust_raised: bool,
    last_minor_s: Option<f64>,
}

impl RtaText {
    /// The line to say after the monitor's step, if any.
    fn update(&mut self, rta: &Rta, now_s: f64) -> Option<String> {
        let st = rta.last_step();
        let mut major = None;
        if let Some(k) = st.handed_over {
            let what = rta
                .envelope()
                .and_then(|e| e.layout.fields().get(k).map(|f| f.name.to_string()))
                .unwrap_or_else(|| format!("INPUT {k}"));
            major = Some(rta_notice::handed_over(&what));
        } else if st.handed_back {
            major = Some(rta_notice::HANDED_BACK.into());
        }
        let due = self
            .last_minor_s
            .is_none_or(|t| now_s - t >= RTA_TEXT_MIN_GAP_S);
        let mut minor = None;
        // The α notices wait until due (the state is kept); a thrust notice not due is dropped.
        if st.alpha_limited && !self.alpha_said && due {
            self.alpha_said = true;
            minor = Some(rta_notice::ALPHA_ON.to_string());
        } else if !st.alpha_engaged && self.alpha_said && due {
            self.alpha_said = false;
            minor = Some(rta_notice::ALPHA_OFF.to_string());
        }
        if st.thrust_raised && !self.thrust_raised && minor.is_none() && due {
            minor = Some(rta_notice::thrust_raised(rta.thrust_rule_height_m()));
        }
        self.thrust_raised = st.thrust_raised;
        if major.is_some() {
            return major;
        }
        if minor.is_some() {
            self.last_minor_s = Some(now_s);
        }
        minor
    }
}

/// The guidance state machine.
pub struct Guidance {
    cfg: Config,
    warning: WarningState,
    procedure: RecoveryProcedure,
    policy: Option<Rta>,
    sop: Option<Sop>,
    rta_text: RtaText,
    estimator: Estimator,
    text: StatusTextEncoder,
    escape: Option<Escape>,
    degraded_reported: bool,
    caution: bool,
    commanding: bool,
    rc: Option<Conventions>,
    last_named_s: Option<f64>,
    first_tick_s: Option<f64>,
    gate_closed: Option<gate::Closed>,
    /// The advisory-only notice said in this escape (said once each).
    mode_said: Option<ModeNotice>,
    demand_pitch_rad: Option<f64>,
    last_tick_s: Option<f64>,
    /// Out-of-order frames dropped and not yet said, and when that was last said.
    old_frames: OldFrames,
}

/// The autopilot's out-of-order frames dropped before they reached the telemetry (see
/// [`Guidance::old_frame_dropped`]), said at most once per [`OLD_FRAMES_NOTICE_GAP_S`].
#[derive(Debug, Clone, Copy, Default)]
struct OldFrames {
    pending: u64,
    last_said_s: Option<f64>,
}

#[derive(Debug, Clone)]
struct Escape {
    heading_rad: f64,
    last_step: Option<StepKey>,
    last_step_s: f64,
}

/// Why an escape is advisory only in command mode (each said once per escape and cause).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ModeNotice {
    /// The flight mode (ArduPlane number; `None`: not known) is not in `command.modes`.
    NotListed(Option<u32>),
    /// FBWA, but the autopilot's attitude limits were not read.
    NoLimits,
}

/// What the current advisory step is, to tell a change from a repeat.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StepKey {
    /// A step of the recovery procedure.
    Procedure(Step),
    /// A rule of the SOP (its id).
    Sop(usize),
}

impl Guidance {
    /// Guidance for a validated configuration with the recovery procedure.
    ///
    /// # Panics
    /// If the configuration names a policy file that cannot be loaded (use [`Guidance::load`],
    /// which reports it).
    pub fn new(cfg: Config) -> Self {
        Self::load(cfg).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Guidance for a validated configuration, loading (and checking the layout of) the policy
    /// it names.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming `guidance.controller` when the policy cannot be loaded.
    pub fn load(cfg: Config) -> Result<Self, ConfigError> {
        let invalid = |field: &str, reason: String| ConfigError::Invalid {
            file: cfg.file.clone(),
            field: field.into(),
            reason,
        };
        let policy = match &cfg.controller {
            ControllerSpec::Procedure => None,
            // The policy's history stride (if any) must be whole ticks.
            ControllerSpec::Onnx(path) => Some(
                monitored_policy(path, &cfg.profile, cfg.rta, PERIOD_S)
                    .map_err(|e| invalid("guidance.controller", e.to_string()))?,
            ),
            // Any other spec: built here, bounded by the monitor as `guidance.rta` says.
            ControllerSpec::Spec(spec) => Some(
                shearguard_guidance::control::build(spec)
                    .map(|c| Rta::new(c, cfg.rta).named(spec))
                    .map_err(|e| invalid("guidance.controller", e.to_string()))?,
            ),
        };
        let sop = cfg
            .sop
            .as_deref()
            .map(|p| Sop::load(p).map_err(|e| invalid("guidance.sop", e.to_string())))
            .transpose()?;
        let mut g = Self::with_policy(cfg, None);
        g.policy = policy;
        g.sop = sop;
        Ok(g)
    }

    /// The SOP whose steps are the advisory, if one is loaded.
    pub fn sop(&self) -> Option<&Sop> {
        self.sop.as_ref()
    }

    /// Guidance whose commands come from `policy` (`None`: the recovery procedure), whatever
    /// `cfg.controller` says (tests, tools), under the run-time assurance monitor as
    /// `cfg.rta` says (without an envelope: α protection and the thrust rule).
    pub fn with_policy(cfg: Config, policy: Option<Box<dyn Controller>>) -> Self {
        let policy = policy.map(|p| Rta::new(p, cfg.rta));
        let warning = WarningState::new(Warning::Detector(cfg.detector));
        let rc = match (cfg.command, cfg.rc_source) {
            (CommandOutput::RcOverride(map), RcSource::Config) => {
                Some(conventions::from_config(&cfg, map))
            }
            _ => None,
        };
        Self {
            rc,
            estimator: Estimator::new(cfg.trim_elevator_rad),
            policy,
            sop: None,
            rta_text: RtaText::default(),
            cfg,
            warning,
            procedure: RecoveryProcedure::default(),
            text: StatusTextEncoder::default(),
            escape: None,
            degraded_reported: false,
            caution: false,
            commanding: false,
            last_named_s: None,
            first_tick_s: None,
            gate_closed: Some(gate::Closed::NoHeartbeat),
            mode_said: None,
            demand_pitch_rad: None,
            last_tick_s: None,
            old_frames: OldFrames::default(),
        }
    }

    /// Why the airborne gate is closed (`None`: open), as of the last fresh tick.
    pub fn gate_closed(&self) -> Option<gate::Closed> {
        self.gate_closed
    }

    /// The autopilot rebooted: what was accumulated about the flight before (the warning's
    /// state, the hazard and rate estimates) no longer describes it.
    pub fn on_autopilot_reboot(&mut self) {
        self.reset_warning();
        self.estimator.reset_hazard();
        self.estimator.reset_rates();
    }

    fn reset_warning(&mut self) {
        self.warning = WarningState::new(Warning::Detector(self.cfg.detector));
    }

    /// The RC conventions commands are built with (`None`: not known yet, or unusable: no RC
    /// override is sent).
    pub fn conventions(&self) -> Option<&Conventions> {
        self.rc.as_ref()
    }

    /// Use `c` from now on (`None`: stop commanding by RC override); returns the release of
    /// an override in force under the old conventions.
    pub fn set_conventions(&mut self, c: Option<Conventions>) -> Option<MavMessage> {
        if self.rc == c {
            return None;
        }
        let release = if c.is_none() { self.release() } else { None };
        self.rc = c;
        release
    }

    /// Take the configuration's channel map as the conventions, whatever its `source` (replay:
    /// a log has no autopilot to ask).
    pub fn assume_config_conventions(&mut self) {
        if let CommandOutput::RcOverride(map) = self.cfg.command {
            self.rc = Some(conventions::from_config(&self.cfg, map));
        }
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The name of what commands the escape (`procedure`, or the policy's name).
    pub fn commander(&self) -> String {
        self.policy
            .as_ref()
            .map_or_else(|| "procedure".into(), |p| p.name())
    }

    /// The estimated elevator, aileron and rudder positions, rad (throttle unused).
    pub fn surface_estimate(&self) -> Controls {
        self.estimator.surfaces.position
    }

    fn target(&self) -> Target {
        Target {
            system: self.cfg.target_system,
            component: self.cfg.target_component,
        }
    }

    /// STATUSTEXT chunks of `text` (the service's own notices, on the advisory's id sequence).
    pub fn statustext(&mut self, severity: MavSeverity, text: &str) -> Vec<MavMessage> {
        self.text.encode(severity, text)
    }

    fn say(&mut self, out: &mut Vec<MavMessage>, severity: MavSeverity, text: &str) {
        out.extend(self.text.encode(severity, text));
    }

    /// The observation from fresh samples (updates the rate estimators and the 1-km mean).
    fn observe(&mut self, f: &Fresh<'_>, now_s: f64) -> Option<Observation> {
        self.estimator.observe(
            &Samples {
                attitude: f.attitude,
                air: f.air,
                position: f.position,
                aoa: f.aoa,
            },
            now_s,
        )
    }

    fn release(&mut self) -> Option<MavMessage> {
        // Whoever flies now starts from where the surfaces are; the estimate relaxes to trim.
        self.estimator.release();
        if !std::mem::take(&mut self.commanding) {
            return None;
        }
        match (self.cfg.command, &self.rc) {
            (CommandOutput::RcOverride(_), Some(c)) => {
                Some(direct::rc_release(&c.map, self.target()))
            }
            _ => None,
        }
    }

    fn degraded(&mut self, reason: String, now_s: f64) -> GuidanceOutput {
        let mut advisories = Vec::new();
        // No ERROR for the first seconds after start while the first telemetry arrives.
        let in_grace = self
            .first_tick_s
            .is_none_or(|t| now_s.is_nan() || now_s - t < STARTUP_GRACE_S);
        if !self.degraded_reported && !in_grace {
            self.degraded_reported = true;
            self.say(
                &mut advisories,
                MavSeverity::MAV_SEVERITY_ERROR,
                &advisory::degraded_text(&reason),
            );
            // Stale or invalid data neither raise nor clear an alert: one in force is held
            // (the detector sees no sample until fresh data come back) and said so.
            if let Some(level) = self.held_level() {
                self.say(
                    &mut advisories,
                    MavSeverity::MAV_SEVERITY_ERROR,
                    &advisory::held_text(level, &reason),
                );
            }
        }
        self.estimator.reset_rates();
        // The level held and the degraded state at the advisory rate; no F estimate (none is
        // fresh).
        let level = self.held_level().map_or(0.0, |l| l.value());
        self.named_values(
            &mut advisories,
            now_s,
            vec![(names::STATE, 1.0), (names::LEVEL, level)],
        );
        GuidanceOutput {
            advisories,
            command: None,
            release: self.release(),
            state: GuidanceState::Degraded(reason),
        }
    }

    /// The alert level in force (`None`: none): the warning while an escape is active, else
    /// the caution.
    fn held_level(&self) -> Option<advisory::Level> {
        if self.escape.is_some() {
            Some(advisory::Level::Warning)
        } else if self.caution {
            Some(advisory::Level::Caution)
        } else {
            None
        }
    }

    /// NAMED_VALUE_FLOAT `values` into `out` if the advisory period has passed since the last
    /// ones (or the clock went back).
    fn named_values(&mut self, out: &mut Vec<MavMessage>, now_s: f64, values: Vec<(&str, f64)>) {
        let period = 1.0 / self.cfg.advisory_rate_hz;
        if self
            .last_named_s
            .is_none_or(|t| now_s - t + 1e-9 >= period || now_s < t)
        {
            self.last_named_s = Some(now_s);
            let time_boot_ms = time_boot_ms(now_s);
            out.extend(
                values
                    .into_iter()
                    .filter_map(|(n, v)| advisory::named_value(n, v, time_boot_ms)),
            );
        }
    }

    /// A frame of the autopilot's was dropped for its order (late: reordered or replayed; a
    /// clock going back not yet confirmed as a reboot, [`super::sequence`]): it reached neither
    /// the telemetry nor the detector. Said on STATUSTEXT at the next tick, at most once per
    /// [`OLD_FRAMES_NOTICE_GAP_S`].
    pub fn old_frame_dropped(&mut self) {
        self.old_frames.pending += 1;
    }

    /// The out-of-order notice, if one is due at `now_s`.
    fn old_frames_notice(&mut self, out: &mut Vec<MavMessage>, now_s: f64) {
        let o = self.old_frames;
        let due = o
            .last_said_s
            .is_none_or(|t| now_s - t >= OLD_FRAMES_NOTICE_GAP_S || now_s < t);
        if o.pending > 0 && due {
            self.old_frames = OldFrames {
                pending: 0,
                last_said_s: Some(now_s),
            };
            self.say(
                out,
                MavSeverity::MAV_SEVERITY_NOTICE,
                &advisory::old_frames_text(o.pending),
            );
        }
    }

    /// Whether a command has been sent and not yet released (RC override in force).
    pub fn is_commanding(&self) -> bool {
        self.commanding
    }

    /// The daemon is stopping: the RC override handed back if one is in force, then a WARNING
    /// that guidance is off (so its loss is never silent).
    pub fn stop(&mut self) -> Vec<MavMessage> {
        let mut out: Vec<MavMessage> = self.release().into_iter().collect();
        self.say(
            &mut out,
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!(
                "WS GUIDANCE OFF: DAEMON STOPPED | IF WINDSHEAR FLY {}",
                advisory::PROCEDURE_LABEL
            ),
        );
        out
    }

    /// One tick at local time `now_s` (s, the clock `received_s` is on).
    pub fn tick(&mut self, tel: &Telemetry, now_s: f64) -> GuidanceOutput {
        if now_s.is_finite() {
            self.estimator.surfaces.advance(now_s, &self.cfg.profile);
            // The start-up grace counts from the autopilot's first HEARTBEAT (a daemon
            // started before the autopilot waits for it; streams take a moment after).
            if tel.heartbeat.is_some() {
                self.first_tick_s.get_or_insert(now_s);
            }
        }
        let dt_s = self
            .last_tick_s
            .map_or(0.0, |t| (now_s - t).clamp(0.0, 0.2));
        self.last_tick_s = Some(now_s);
        let mut adv = Vec::new();
        self.old_frames_notice(&mut adv, now_s);
        let fresh = match staleness::check_with(
            tel,
            now_s,
            self.cfg.staleness_s,
            self.cfg.wind_staleness_s,
        ) {
            Ok(f) => f,
            Err(d) => return self.degraded(d.to_string(), now_s).after(adv),
        };
        let Some(obs) = self.observe(&fresh, now_s) else {
            return self.degraded("INVALID ESTIMATE".into(), now_s).after(adv);
        };
        if std::mem::take(&mut self.degraded_reported) {
            self.say(
                &mut adv,
                MavSeverity::MAV_SEVERITY_NOTICE,
                &advisory::restored_text(),
            );
        }
        let time_boot_ms = time_boot_ms(now_s);
        let instruments = Instruments {
            pitch_rad: obs.pitch_rad,
            roll_rad: obs.roll_rad,
            ias_mps: fresh.air.airspeed_eas_mps,
            airspeed_rate_mps2: obs.airspeed_rate_mps2,
            compensated_airspeed_rate_mps2: obs.compensated_airspeed_rate_mps2,
            height_m: obs.height_m,
            vertical_speed_mps: obs.vertical_speed_mps,
            alpha_rad: obs.alpha_rad,
            throttle: obs.throttle,
            f_factor_1km: obs.f_factor_1km,
        };
        // The airborne gate: no warning is raised, nor a command sent, on the ground.
        let verdict = gate::judge(tel, &obs, now_s, &self.cfg.gate);
        self.gate_closed = verdict.closed;
        let since = if self.escape.is_some() {
            if verdict.hold {
                self.warning.update(&obs)
            } else {
                self.reset_warning();
                None
            }
        } else if verdict.is_open() {
            if self.cfg.forced_escape && self.warning.since_s().is_none() {
                // Test and demonstration only (`guidance.forced_escape`): warn at once.
                self.warning = WarningState::new(Warning::Fixed {
                    t_s: f64::NEG_INFINITY,
                });
            }
            self.warning.update(&obs)
        } else {
            // Nothing accumulated on the ground counts once airborne.
            self.reset_warning();
            self.estimator.reset_hazard();
            None
        };
        let mut command = None;
        let mut release = None;
        let mut advised: Option<Vec<(&'static str, f64)>> = None;
        match (since, self.escape.is_some()) {
            (Some(_), false) => {
                let p = &self.cfg.profile;
                let ctx = EpisodeContext {
                    trim: Controls {
                        throttle: obs.throttle.clamp(p.throttle_min, p.throttle_max),
                        elevator_rad: self.cfg.trim_elevator_rad,
                        aileron_rad: 0.0,
                        rudder_rad: 0.0,
                    },
                    trim_pitch_rad: obs.pitch_rad,
                    initial_heading_rad: obs.yaw_rad,
                    profile: p.clone(),
                    stick_shaker_alpha_rad: self.cfg.stick_shaker_alpha_rad,
                    stall_alpha_rad: p.stall_alpha_rad,
                    control_period_s: PERIOD_S,
                    seed: 0,
                    wind_seed: None,
                    phase: Default::default(),
                    detector_warning: true,
                };
                self.procedure.reset(&ctx);
                if let Some(p) = self.policy.as_mut() {
                    p.reset(&ctx);
                }
                self.rta_text = RtaText::default();
                self.demand_pitch_rad = Some(obs.pitch_rad);
                self.mode_said = None;
                self.escape = Some(Escape {
                    heading_rad: obs.yaw_rad,
                    last_step: None,
                    last_step_s: f64::NEG_INFINITY,
                });
                let cause = advisory::cause_text(self.warning.trigger(), &instruments);
                let text = match &self.sop {
                    Some(sop) => sop_trigger_text(sop, &cause, &instruments),
                    None => advisory::trigger_text(&cause, &instruments),
                };
                self.say(&mut adv, MavSeverity::MAV_SEVERITY_CRITICAL, &text);
            }
            (None, true) => {
                self.escape = None;
                self.demand_pitch_rad = None;
                self.say(
                    &mut adv,
                    MavSeverity::MAV_SEVERITY_NOTICE,
                    &advisory::clear_text(),
                );
                release = self.release();
            }
            _ => {}
        }
        if let Some(esc) = self.escape.clone() {
            let input = ControlInput {
                obs,
                warning_since_s: since,
            };
            let procedure = self.procedure.command(&input);
            let controls = match self.policy.as_mut() {
                Some(p) => p.command(&input),
                None => procedure,
            };
            if let Some(p) = &self.policy
                && let Some(line) = self.rta_text.update(p, now_s)
            {
                self.say(&mut adv, MavSeverity::MAV_SEVERITY_WARNING, &line);
            }
            self.estimator.commanded(&controls);
            let pitch_ref = self
                .procedure
                .pitch_reference_rad()
                .unwrap_or(obs.pitch_rad);
            let lim = StepLimits {
                throttle_max: self.cfg.profile.throttle_max,
                stick_shaker_alpha_rad: self.cfg.stick_shaker_alpha_rad,
                initial_pitch_rad: self.procedure.params.initial_pitch_rad,
            };
            let procedure_step = advisory::step_of(&instruments, pitch_ref, &lim);
            // What an attitude-flying autopilot is given: the controller's own pitch reference
            // (a law's, a guidance policy's, the recovery function's after a hand-over, capped
            // by the α protection), the procedure's for a controller without one (a policy
            // that commands the surfaces). The advisory above stays the procedure's or the SOP's.
            let command_pitch_rad = self
                .policy
                .as_ref()
                .and_then(Controller::pitch_reference_rad)
                .filter(|r| r.is_finite())
                .unwrap_or(pitch_ref);
            let sop_step = self.sop.as_ref().and_then(|s| s.step(&obs));
            let (step, step_line) = match &sop_step {
                Some(st) => (StepKey::Sop(st.rule), sop_step_text(st, &instruments)),
                None => (
                    StepKey::Procedure(procedure_step),
                    advisory::step_text(&procedure_step, &instruments),
                ),
            };
            let changed = esc.last_step != Some(step);
            let due = if changed {
                now_s - esc.last_step_s >= STEP_MIN_GAP_S || esc.last_step.is_none()
            } else {
                now_s - esc.last_step_s >= self.cfg.advisory_repeat_s
            };
            if due {
                self.say(&mut adv, MavSeverity::MAV_SEVERITY_CRITICAL, &step_line);
                self.escape = Some(Escape {
                    last_step: Some(step),
                    last_step_s: now_s,
                    ..esc.clone()
                });
            }
            // The FBWA demand moves toward the escape's pitch target at the configured rate.
            let demand = {
                let d = self.demand_pitch_rad.unwrap_or(obs.pitch_rad);
                let step = self.cfg.demand_rate_radps * dt_s;
                let d = d + (command_pitch_rad - d).clamp(-step, step);
                let d = if d.is_finite() { d } else { command_pitch_rad };
                self.demand_pitch_rad = Some(d);
                d
            };
            if self.cfg.mode == Mode::Command {
                let mode = flight_mode(tel);
                let allowed = mode
                    .and_then(CommandMode::from_plane_mode)
                    .filter(|m| self.cfg.command_modes.contains(m));
                command = match (allowed, self.cfg.command) {
                    (None, _) => {
                        if self.mode_said != Some(ModeNotice::NotListed(mode)) {
                            self.mode_said = Some(ModeNotice::NotListed(mode));
                            let text = mode_notice(mode, &self.cfg.command_modes);
                            self.say(&mut adv, MavSeverity::MAV_SEVERITY_WARNING, &text);
                        }
                        None
                    }
                    // Only with the autopilot's conventions known (or stated): no guessing.
                    (Some(CommandMode::Manual), CommandOutput::RcOverride(_)) => {
                        self.rc.and_then(|c| {
                            direct::rc_override(&controls, &c.map, &self.cfg.profile, self.target())
                        })
                    }
                    (Some(CommandMode::Fbwa), CommandOutput::RcOverride(_)) => {
                        match self.rc.and_then(|c| c.limits.map(|l| (c, l))) {
                            Some((c, lim)) => direct::fbwa_override(
                                demand,
                                0.0,
                                controls.throttle,
                                &lim,
                                &c.map,
                                &self.cfg.profile,
                                self.target(),
                            ),
                            None => {
                                if self.rc.is_some() && self.mode_said != Some(ModeNotice::NoLimits)
                                {
                                    self.mode_said = Some(ModeNotice::NoLimits);
                                    self.say(
                                        &mut adv,
                                        MavSeverity::MAV_SEVERITY_WARNING,
                                        "WS ADVISORY ONLY: FBWA LIMITS NOT READ",
                                    );
                                }
                                None
                            }
                        }
                    }
                    (Some(_), CommandOutput::AttitudeTarget) => direct::attitude_target(
                        command_pitch_rad,
                        0.0,
                        esc.heading_rad,
                        controls.throttle,
                        time_boot_ms,
                        self.target(),
                    ),
                    (Some(_), CommandOutput::RcOverride(_)) => None,
                };
                if command.is_some() {
                    self.commanding = true;
                } else {
                    release = self.release();
                }
            }
            let mut targets = match &sop_step {
                Some(st) => sop_targets(st),
                None => vec![
                    (names::PITCH, pitch_ref.to_degrees()),
                    (names::THROTTLE, procedure.throttle),
                ],
            };
            if self.commanding && flight_mode(tel) == Some(CommandMode::Fbwa.plane_mode()) {
                targets.push((DEMAND_PITCH, demand.to_degrees()));
            }
            advised = Some(targets);
        }
        // The caution (increasing-performance shear), said once on entry; it clears at half
        // the level (hysteresis) or when a warning takes over.
        let armed = obs.height_m < self.cfg.detector.armed_below_m && verdict.is_open();
        if self.escape.is_none() && armed && obs.f_factor_1km <= advisory::CAUTION_F_1KM {
            if !self.caution {
                self.caution = true;
                let text = advisory::caution_text(obs.f_factor_1km);
                self.say(&mut adv, MavSeverity::MAV_SEVERITY_WARNING, &text);
            }
        } else if self.escape.is_some()
            || !armed
            || obs.f_factor_1km > 0.5 * advisory::CAUTION_F_1KM
        {
            self.caution = false;
        }
        // NAMED_VALUE_FLOAT at the advisory rate.
        let state = if advised.is_some() { 2.0 } else { 0.0 };
        let level = if advised.is_some() {
            advisory::Level::Warning.value()
        } else if self.caution {
            advisory::Level::Caution.value()
        } else {
            0.0
        };
        let mut values = vec![
            (names::STATE, state),
            (names::LEVEL, level),
            (names::F, obs.f_factor),
            (names::F_1KM, obs.f_factor_1km),
        ];
        if let Some(t) = advised {
            values.extend(t);
        }
        self.named_values(&mut adv, now_s, values);
        GuidanceOutput {
            advisories: adv,
            command,
            release,
            state: if self.escape.is_some() {
                GuidanceState::Warning
            } else {
                GuidanceState::Nominal
            },
        }
    }
}

/// A local time (s) as a `time_boot_ms` (clamped to 0…u32::MAX ms).
fn time_boot_ms(now_s: f64) -> u32 {
    (now_s.max(0.0) * 1000.0).round().min(f64::from(u32::MAX)) as u32
}

impl GuidanceOutput {
    /// `first` (advisories of this tick said before the ones in `self`), then `self`'s.
    fn after(mut self, mut first: Vec<MavMessage>) -> Self {
        first.append(&mut self.advisories);
        self.advisories = first;
        self
    }
}

/// The autopilot's flight mode (ArduPilot's `custom_mode`), from a HEARTBEAT of an ArduPilot
/// autopilot with the custom-mode flag; `None` otherwise (no command then).
pub fn flight_mode(tel: &Telemetry) -> Option<u32> {
    use shearguard_link::dialect::{MavAutopilot, MavModeFlag};
    tel.heartbeat
        .filter(|h| {
            h.autopilot == MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
                && h.base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        })
        .map(|h| h.custom_mode)
}

/// The WARNING said once when an escape would command but the flight mode does not take
/// commands (≤ 50 bytes): "WS ADVISORY ONLY IN AUTO: COMMANDS IN FBWA".
pub fn mode_notice(mode: Option<u32>, allowed: &[CommandMode]) -> String {
    let list = allowed
        .iter()
        .map(|m| m.name())
        .collect::<Vec<_>>()
        .join("/");
    match mode {
        Some(m) => format!(
            "WS ADVISORY ONLY IN {}: COMMANDS IN {list}",
            super::config::plane_mode_name(m)
        ),
        None => format!("WS ADVISORY ONLY: MODE UNKNOWN, CMDS IN {list}"),
    }
}

/// The trigger line with an SOP, CRITICAL: "WINDSHEAR ESCAPE: SOP {TITLE}" when that fits the
/// first 50-byte STATUSTEXT chunk, else "WINDSHEAR ESCAPE: FOLLOW SOP | {TITLE}" (so the first
/// chunk always holds a whole first clause); then the SOP's trigger, the cause and the
/// instruments.
pub fn sop_trigger_text(sop: &Sop, cause: &str, i: &Instruments) -> String {
    let title = sop.title.to_ascii_uppercase();
    let head = format!("WINDSHEAR ESCAPE: SOP {title}");
    let head = if head.len() <= advisory::STATUSTEXT_LEN {
        head
    } else {
        format!("WINDSHEAR ESCAPE: FOLLOW SOP | {title}")
    };
    format!("{head} | {} | {cause} | {}", sop.trigger_text(), i.text())
}

/// A step line with an SOP, CRITICAL: the rule's text (≤ 50 characters, so the first chunk is
/// complete), the rule id, the instruments.
pub fn sop_step_text(step: &SopStep, i: &Instruments) -> String {
    format!("{} | SOP R{} | {}", step.text, step.rule, i.text())
}

/// An SOP step's targets as NAMED_VALUE_FLOATs: `throttle` → `ws_thr` (lever 0–1),
/// `pitch_target_rad` → `ws_pitch` (deg), `pitch_rate_radps` → `ws_prate` (deg/s); other names
/// are not published.
pub fn sop_targets(step: &SopStep) -> Vec<(&'static str, f64)> {
    step.targets
        .iter()
        .filter_map(|(name, v)| match name.as_str() {
            "throttle" => Some((names::THROTTLE, *v)),
            "pitch_target_rad" => Some((names::PITCH, v.to_degrees())),
            "pitch_rate_radps" => Some((SOP_PITCH_RATE, v.to_degrees())),
            _ => None,
        })
        .collect()
}

/// NAMED_VALUE_FLOAT of an SOP's pitch-rate target, deg/s.
pub const SOP_PITCH_RATE: &str = "ws_prate";

#[cfg(test)]
mod tests;
