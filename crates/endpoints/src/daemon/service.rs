//! The daemon's service loop (tokio): link input → [`Telemetry`] → the guidance tick → the
//! advisories, commands and our own HEARTBEAT → link output; sd_notify and shutdown.
//!
//! # Layers
//! - [`Pipeline`] (no tokio, no I/O): what the loop does with one received message
//!   ([`Pipeline::ingest`]: only the autopilot's messages, `link.target_system` /
//!   `link.target_component`, reach the [`Telemetry`], which checks every value) and with one
//!   tick ([`Pipeline::tick`] → [`Guidance::tick`]). Property tests drive it directly.
//! - [`run`]: the loop over channels (`incoming`, `outgoing`, the link state), so tests use
//!   in-memory channels and the daemon the link's ([`shearguard_link::transport`]).
//! - [`run_daemon`] / [`run_blocking`]: config → link → guidance → loop, with SIGTERM/SIGINT.
//!
//! # Ticks and the 10 Hz deadline
//! Guidance ticks on the local monotonic clock (tokio's, seconds since the loop started, the
//! clock every `received_s` is on). With `tick = "telemetry"` (the default) a tick runs as soon
//! as a complete new set of inputs has arrived — ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT and
//! AOA_SSA each received since the last tick — and at least 90 % of the period (100 ms) has
//! passed since the last tick on the autopilot's clock (ATTITUDE `time_boot_ms`, so the
//! link's jitter does not skip a set; at most 20 Hz on the local clock), so a command goes out on the newest data with no added sampling delay (this is the
//! telemetry-in → command-out path `bench latency` measures). A tokio interval at 10 Hz
//! (`MissedTickBehavior::Skip`) is the deadline: when no telemetry tick has run for 1.5
//! periods (the telemetry stopped or is incomplete) it ticks every period, so guidance keeps running, sees
//! the samples age, stops commands within the staleness limit and raises the degraded
//! advisory. With `tick = "interval"` every interval tick runs guidance (a free-running loop;
//! commands then act on data up to one period old).
//!
//! A **deadline miss** is the loop's own lateness: an interval tick skipped (the loop was busy
//! for more than a period), a tick that started more than one period after what triggered it
//! (the completing message's arrival at the link, or the interval's instant), or a tick that
//! took longer than a period. They are counted in [`ServiceStats::deadline_misses`] (a gap in
//! the telemetry is not a miss: it is degraded input, reported as such).
//!
//! # Output
//! Per tick, in this order: the command (command mode, escape active), the RC release, then the
//! STATUSTEXT chunks and NAMED_VALUE_FLOATs. Our HEARTBEAT goes out at 1 Hz as
//! `MAV_TYPE_ONBOARD_CONTROLLER`, `MAV_AUTOPILOT_INVALID`, `base_mode` empty (never
//! `Default`: its bitflags default to SAFETY_ARMED), `custom_mode` 0, `system_status` ACTIVE
//! while guidance is available and STANDBY while it is degraded. Output never waits for the
//! link: a full outgoing queue drops the message and counts it (a stalled link must not stall
//! the ticks that stop commands on stale data).
//!
//! # Our component
//! Messages addressed to us (our system and component 191, or component 0) are answered at
//! once, between ticks: the parameter protocol from our read-only configuration
//! ([`super::params`]) and the command protocol ([`super::commands`]: one COMMAND_ACK per
//! COMMAND_LONG / COMMAND_INT, to its sender; a command for another component, such as the
//! autopilot's, is left alone).
//!
//! # Streams
//! When `link.stream_rate_hz` is set (default 10 Hz) the loop asks the autopilot with
//! MAV_CMD_SET_MESSAGE_INTERVAL for ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT, AOA_SSA and WIND
//! at that rate, at start and again whenever the link (re)connects (ArduPilot's intervals are
//! per link and lost on reboot; docs/mavlink.md#stream-requests).
//!
//! # RC conventions (command mode with `rc-override`)
//! The loop reads the autopilot's RCMAP_*, RCn_MIN/TRIM/MAX/REVERSED, SYSID_MYGCS and
//! RC_OVERRIDE_TIME with PARAM_REQUEST_READ ([`super::conventions::ParamClient`]: retried
//! every 1 s, timed out after 5 requests) at start and on every reconnect. No RC override
//! goes out until they are known (`source = "autopilot"`) — or, with `source = "config"`,
//! until the autopilot contradicts the file; a mismatch or an unusable value stops RC
//! commands, and each change is said on STATUSTEXT and in the log. Overrides (and their
//! release) are sent as system `SYSID_MYGCS` (ArduPilot drops them from any other system id),
//! re-sent every tick (10 Hz), well inside RC_OVERRIDE_TIME (at least 0.2 s is required).
//!
//! # systemd
//! READY=1 after the link is open and the guidance (policy) loaded; WATCHDOG=1 at half of
//! `WatchdogSec` while the loop is healthy (a tick within the last three periods and the link
//! task alive), so a stuck loop gets restarted; STATUS= at 1 Hz; STOPPING=1 on shutdown.
//!
//! # Shutdown
//! The `shutdown` future (SIGTERM/SIGINT in the daemon): STOPPING=1, the RC override handed
//! back if one is in force, a WARNING "guidance off" advisory; once the link has taken them
//! from the queue (at most 1 s) the link is closed, which flushes the `.tlog`; exit status 0.

use super::config::{CommandOutput, Config, ConfigError, Mode, RcSource, TickMode};
use super::conventions::{ParamClient, ReadState};
use super::guidance::{Guidance, GuidanceState};
use super::handback::{self, HandBack};
use super::notify::Notifier;
use super::streams::{self, StreamMonitor};
use serde::Serialize;
use shearguard_link::dialect::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavModeFlag, MavSeverity, MavState,
    MavType,
};
use shearguard_link::signing::SigningSetup;
use shearguard_link::transport::{self, Incoming, LinkOptions, LinkState, LinkStats};
use shearguard_link::{MavHeader, MavMessage};
use std::future::Future;
use std::time::Duration;
use tokio::sync::{mpsc, watch};
use tokio::time::{Instant, MissedTickBehavior};
use tracing::{debug, error, info, warn};

pub use super::pipeline::{MIN_TICK_FRACTION, PERIOD_S};
/// Our HEARTBEAT period, s.
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// With telemetry ticks, the interval ticks when none has run for this many periods.
pub const FALLBACK_PERIODS: f64 = 1.5;
/// MAVLink message ids the loop asks the autopilot to stream at `link.stream_rate_hz`: the
/// guidance inputs (ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT, AOA_SSA, WIND) and RC_CHANNELS
/// (the hand-back's confirmation).
pub const STREAMED_IDS: [u32; 6] = [30, 74, 33, 11020, 168, 65];
/// EXTENDED_SYS_STATE (the autopilot's landed state, for the airborne gate), asked at
/// [`LANDED_STATE_RATE_HZ`].
pub const LANDED_STATE_ID: u32 = 245;
/// The rate EXTENDED_SYS_STATE is asked at, Hz.
pub const LANDED_STATE_RATE_HZ: f64 = 2.0;
/// At shutdown, the longest wait for the RC override's hand-back to be confirmed, s.
pub const SHUTDOWN_HANDBACK_S: f64 = 1.5;

/// A received message as the loop sees it.
#[derive(Debug, Clone)]
pub struct Received {
    /// Sender.
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
    /// When the link read it (monotonic), if known: the start of its latency.
    pub received_at: Option<std::time::Instant>,
}

/// What the loop can take as input: the link's [`Incoming`] or a plain `(header, message)`.
pub trait Inbound: Send + 'static {
    /// As a [`Received`].
    fn into_received(self) -> Received;
}

impl Inbound for Incoming {
    fn into_received(self) -> Received {
        Received {
            header: self.header,
            message: self.message,
            received_at: Some(self.received_at),
        }
    }
}

impl Inbound for (MavHeader, MavMessage) {
    fn into_received(self) -> Received {
        Received {
            header: self.0,
            message: self.1,
            received_at: None,
        }
    }
}

pub use super::pipeline::{IngestCounters, Pipeline};

/// The STATUSTEXT (severity, text) that says what the RC conventions' `state` allows
/// (`source`: where the configuration takes them from; `own_system`: our system id, which
/// overrides go out as unless SYSID_MYGCS differs). The fixed ones fit one 50-byte STATUSTEXT;
/// an error's text is longer and goes out chunked.
pub fn rc_notice(state: &ReadState, source: RcSource, own_system: u32) -> (MavSeverity, String) {
    match state {
        ReadState::Known(c) => {
            let gcs = if u32::from(c.gcs_sysid) == own_system {
                String::new()
            } else {
                format!(" GCS {}", c.gcs_sysid)
            };
            let names = c
                .names
                .map_or(String::new(), |n| format!(" ({})", n.gcs_sysid));
            (
                MavSeverity::MAV_SEVERITY_NOTICE,
                format!("WS COMMANDS READY: RC PARAMS READ{names}{gcs}"),
            )
        }
        ReadState::Pending if source == RcSource::Config => (
            MavSeverity::MAV_SEVERITY_NOTICE,
            "WS COMMANDS READY: RC CONFIG, CHECKING AUTOPILOT".into(),
        ),
        ReadState::Pending => (
            MavSeverity::MAV_SEVERITY_WARNING,
            "WS COMMANDS OFF UNTIL RC PARAMS READ".into(),
        ),
        ReadState::Failed(e @ super::conventions::ConventionError::TimedOut { .. })
            if source == RcSource::Config =>
        {
            (
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("WS RC FROM CONFIG, UNCHECKED: {e}"),
            )
        }
        ReadState::Failed(e) => (
            MavSeverity::MAV_SEVERITY_ERROR,
            format!("WS COMMANDS OFF: {e}"),
        ),
    }
}

/// Our HEARTBEAT (every field explicit).
pub fn heartbeat(state: &GuidanceState) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: match state {
            GuidanceState::Degraded(_) => MavState::MAV_STATE_STANDBY,
            GuidanceState::Nominal | GuidanceState::Warning => MavState::MAV_STATE_ACTIVE,
        },
        mavlink_version: shearguard_link::convert::MAVLINK_VERSION,
    })
}

/// MAV_CMD_SET_MESSAGE_INTERVAL for each streamed input at `rate_hz`.
pub fn stream_requests(rate_hz: f64, target_system: u8, target_component: u8) -> Vec<MavMessage> {
    STREAMED_IDS
        .iter()
        .map(|&id| (id, rate_hz))
        .chain([(LANDED_STATE_ID, LANDED_STATE_RATE_HZ)])
        .map(|(id, hz)| {
            let interval_us = (1e6 / hz).round() as f32;
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: id as f32,
                param2: interval_us,
                param3: 0.0,
                param4: 0.0,
                param5: 0.0,
                param6: 0.0,
                param7: 0.0,
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                target_system,
                target_component,
                confirmation: 0,
            })
        })
        .collect()
}

/// What ended the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ServiceEnd {
    /// The shutdown future resolved (SIGTERM/SIGINT).
    Shutdown,
    /// The link's input channel closed (the link task ended).
    LinkClosed,
}

/// What the loop did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ServiceStats {
    /// Guidance ticks.
    pub ticks: u64,
    /// Ticks started by a complete set of inputs.
    pub telemetry_ticks: u64,
    /// Ticks started by the interval.
    pub interval_ticks: u64,
    /// Missed 10 Hz deadlines (see the module documentation).
    pub deadline_misses: u64,
    /// Longest time from a tick's trigger to its start, s.
    pub max_tick_lateness_s: f64,
    /// Longest tick, s.
    pub max_tick_compute_s: f64,
    /// Longest gap between consecutive ticks, s.
    pub max_tick_gap_s: f64,
    /// Commands sent.
    pub commands_sent: u64,
    /// RC releases sent.
    pub releases_sent: u64,
    /// STATUSTEXT and NAMED_VALUE_FLOAT messages sent.
    pub advisories_sent: u64,
    /// Our HEARTBEATs sent.
    pub heartbeats_sent: u64,
    /// SET_MESSAGE_INTERVAL requests sent.
    pub stream_requests_sent: u64,
    /// PARAM_VALUEs of our own configuration sent (component 191's parameters).
    pub own_param_values_sent: u64,
    /// COMMAND_ACKs sent for commands addressed to us (one per COMMAND_LONG / COMMAND_INT).
    pub command_acks_sent: u64,
    /// PARAM_REQUEST_READ sent (RC conventions).
    pub param_requests_sent: u64,
    /// PARAM_VALUE answers taken.
    pub param_values_received: u64,
    /// Whether RC commands were allowed at the end (the conventions known; `None`: not an
    /// RC-override command configuration).
    pub rc_conventions_known: Option<bool>,
    /// Messages dropped because the outgoing queue was full or closed.
    pub send_failures: u64,
    /// Streams asked again because a rate fell below the asked one.
    pub stream_rerequests: u64,
    /// Autopilot reboots detected (HEARTBEAT back after a gap, `time_boot_ms` going back).
    pub autopilot_reboots: u64,
    /// Commands not sent while a reboot was suspected and not yet confirmed
    /// (`daemon::sequence`).
    pub commands_held_reboot_suspected: u64,
    /// RC override hand-backs confirmed by RC_CHANNELS.
    pub handbacks_confirmed: u64,
    /// Hand-backs repeated to their bound without a confirmation.
    pub handbacks_unconfirmed: u64,
    /// WATCHDOG=1 sent.
    pub watchdog_pings: u64,
    /// Ticks whose guidance state was degraded.
    pub degraded_ticks: u64,
    /// Input counters.
    pub ingest: IngestCounters,
    /// Telemetry values rejected (non-finite, out of range).
    pub telemetry_rejected: u64,
    /// What ended the loop.
    pub end: Option<ServiceEnd>,
    /// The link's counters at the end (the daemon, all links added up; `None` with plain
    /// channels).
    pub link: Option<LinkStats>,
    /// The routing counters at the end (the daemon).
    pub routing: Option<shearguard_link::hub::HubStats>,
    /// The logs' counters at the end (`tlog`, `text`), and the state changes said.
    pub logs: std::collections::BTreeMap<&'static str, super::log::LogStats>,
    /// The autopilot's frames by order: duplicates, late (reordered, replayed) and lost ones,
    /// reboots (`daemon::sequence`).
    pub order: super::sequence::OrderCounters,
    /// SIGHUP reloads applied, refused and deferred (an escape in progress).
    pub reloads: super::reload::ReloadCounters,
}

/// The loop's channels.
pub struct ServiceIo<I> {
    /// Received messages.
    pub incoming: mpsc::Receiver<I>,
    /// Messages to send (`header`, message).
    pub outgoing: mpsc::Sender<(MavHeader, MavMessage)>,
    /// The link state, if there is a link.
    pub state: Option<watch::Receiver<LinkState>>,
}

struct Loop {
    own_params: super::params::DaemonParams,
    commands: super::command_protocol::CommandServer,
    pipeline: Pipeline,
    outgoing: mpsc::Sender<(MavHeader, MavMessage)>,
    header: MavHeader,
    stats: ServiceStats,
    t0: Instant,
    last_tick: Option<Instant>,
    last_telemetry_tick: Option<Instant>,
    state: GuidanceState,
    period: Duration,
    params: Option<ParamClient>,
    rc_source: RcSource,
    rc_said: Option<String>,
    streams: StreamMonitor,
    handback: Option<HandBack>,
    last_override: Option<shearguard_link::dialect::RC_CHANNELS_OVERRIDE_DATA>,
    rc_before: Option<shearguard_link::convert::RcChannels>,
    extras: Extras,
    pending_reload: Option<Box<super::reload::Reloaded>>,
}

impl Loop {
    fn now_s(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    fn send(&mut self, m: MavMessage) -> bool {
        let mut header = self.header;
        if let (MavMessage::RC_CHANNELS_OVERRIDE(_), Some(c)) =
            (&m, self.pipeline.guidance.conventions())
        {
            // ArduPilot takes RC overrides only from SYSID_MYGCS.
            header.system_id = u32::from(c.gcs_sysid);
        }
        let ok = self.outgoing.try_send((header, m)).is_ok();
        if !ok {
            self.stats.send_failures += 1;
        }
        ok
    }

    fn request_streams(&mut self) {
        let cfg = self.pipeline.guidance.config();
        let Some(rate) = cfg.stream_rate_hz else {
            return;
        };
        for m in stream_requests(rate, cfg.target_system, cfg.target_component) {
            if self.send(m) {
                self.stats.stream_requests_sent += 1;
            }
        }
        let now = self.now_s();
        self.streams.requested(now);
    }

    /// A command went out: remember it (the hand-back watches its values); the first of a
    /// commanding period also remembers the RC inputs before it.
    fn on_command_sent(&mut self, m: &MavMessage) {
        if let MavMessage::RC_CHANNELS_OVERRIDE(d) = m {
            if self.last_override.is_none() && self.handback.is_none() {
                self.rc_before = self.pipeline.telemetry.rc_channels;
            }
            self.last_override = Some(d.clone());
            // A new command supersedes a hand-back in progress.
            self.handback = None;
        }
    }

    /// A release went out: start confirming it.
    fn on_release_sent(&mut self, m: MavMessage) {
        let Some(c) = self.pipeline.guidance.conventions().copied() else {
            return;
        };
        let now = self.now_s();
        let confirmable = self.pipeline.telemetry.rc_channels.is_some();
        self.handback = Some(HandBack::new(
            m,
            self.last_override.as_ref(),
            self.rc_before.as_ref(),
            &c.map,
            confirmable,
            now,
        ));
        self.last_override = None;
    }

    /// Repeat a hand-back not yet confirmed; say how it ended.
    fn poll_handback(&mut self) {
        let now = self.now_s();
        let Some(h) = self.handback.as_mut() else {
            return;
        };
        if let Some(m) = h.due(now) {
            if self.send(m) {
                self.stats.releases_sent += 1;
            }
            return;
        }
        self.finish_handback();
    }

    fn finish_handback(&mut self) {
        let Some(h) = self.handback.as_ref() else {
            return;
        };
        match h.state() {
            handback::State::Pending => return,
            handback::State::Confirmed(dt) => {
                self.stats.handbacks_confirmed += 1;
                info!(
                    after_s = dt,
                    releases = h.sends(),
                    "RC override hand-back confirmed by RC_CHANNELS"
                );
            }
            handback::State::Unconfirmed { confirmable } => {
                self.stats.handbacks_unconfirmed += 1;
                let text = if confirmable {
                    "WS RC RELEASE NOT CONFIRMED BY RC_CHANNELS"
                } else {
                    "WS RC RELEASE SENT, NO RC_CHANNELS TO CONFIRM"
                };
                if confirmable {
                    warn!(releases = h.sends(), "{text}");
                    for m in self
                        .pipeline
                        .guidance
                        .statustext(MavSeverity::MAV_SEVERITY_WARNING, text)
                    {
                        if self.send(m) {
                            self.stats.advisories_sent += 1;
                        }
                    }
                } else {
                    info!(releases = h.sends(), "{text}");
                }
            }
        }
        self.handback = None;
    }

    /// Whether `h` is the autopilot's (the configured target system and component).
    fn is_autopilot(&self, h: &MavHeader) -> bool {
        let cfg = self.pipeline.guidance.config();
        h.system_id == u32::from(cfg.target_system) && h.component_id == cfg.target_component
    }

    /// A received message into the telemetry ([`Pipeline::ingest`]: returns whether a
    /// telemetry tick is due) and, if it is the autopilot's, its stream and hand-back watch.
    fn receive(&mut self, r: &Received, now_s: f64) -> bool {
        let mut rebooted = false;
        if self.is_autopilot(&r.header) {
            use super::sequence::Verdict;
            let v = self.pipeline.admit(&r.header, &r.message, now_s);
            self.stats.order = self.pipeline.order_counters();
            match v {
                Verdict::Accept => {}
                Verdict::Reboot => rebooted = true,
                v => {
                    debug!(verdict = ?v, "autopilot frame dropped (order)");
                    return false;
                }
            }
        }
        let complete = self.pipeline.ingest(&r.header, &r.message, now_s);
        if rebooted {
            // The order check confirmed it (the old clock stopped, a new one goes on): the
            // stream monitor takes the new clock without seeing the reboot a second time.
            let boot = super::sequence::boot_time_s(&r.message).map(|b| b.1);
            self.streams.clock_restarted(boot);
            self.on_autopilot_reboot();
        }
        if self.is_autopilot(&r.header) {
            self.watch_autopilot(&r.message);
        }
        complete
    }

    /// The autopilot rebooted: the warning state and estimates reset, the streams asked
    /// again, the RC conventions read again before any command.
    fn on_autopilot_reboot(&mut self) {
        self.stats.autopilot_reboots += 1;
        warn!("autopilot rebooted: streams and RC conventions asked again");
        self.pipeline.guidance.on_autopilot_reboot();
        for t in self.pipeline.guidance.statustext(
            MavSeverity::MAV_SEVERITY_WARNING,
            "WS AUTOPILOT REBOOT: STREAMS, RC PARAMS RE-READ",
        ) {
            if self.send(t) {
                self.stats.advisories_sent += 1;
            }
        }
        self.request_streams();
        self.restart_params();
    }

    /// An autopilot message: stream rates, reboots, the hand-back's confirmation.
    fn watch_autopilot(&mut self, m: &MavMessage) {
        let now = self.now_s();
        let (id, boot) = match m {
            MavMessage::ATTITUDE(d) => (30, Some(f64::from(d.time_boot_ms) / 1e3)),
            MavMessage::SYSTEM_TIME(d) => (2, Some(f64::from(d.time_boot_ms) / 1e3)),
            MavMessage::VFR_HUD(_) => (74, None),
            MavMessage::GLOBAL_POSITION_INT(d) => (33, Some(f64::from(d.time_boot_ms) / 1e3)),
            MavMessage::HEARTBEAT(_) => (0, None),
            MavMessage::RC_CHANNELS(_) => {
                if let (Some(h), Some(rc)) =
                    (self.handback.as_mut(), self.pipeline.telemetry.rc_channels)
                    && h.on_rc_channels(&rc)
                {
                    self.finish_handback();
                }
                (65, None)
            }
            _ => return,
        };
        let hb = matches!(m, MavMessage::HEARTBEAT(_));
        if let Some(streams::Action::Rebooted) = self.streams.on_message(id, boot, hb, now) {
            self.on_autopilot_reboot();
        }
    }

    /// About once a second: a stream below its rate is asked again (with a back-off).
    fn poll_streams(&mut self) {
        let now = self.now_s();
        if let Some(streams::Action::RequestAgain) = self.streams.poll(now) {
            self.stats.stream_rerequests += 1;
            let rates: Vec<String> = streams::WATCHED_IDS
                .iter()
                .map(|id| format!("{id}:{:.1}", self.streams.rate_hz(*id, now)))
                .collect();
            warn!(rates_hz = %rates.join(" "), "streams below the asked rate: asked again");
            self.request_streams();
        }
    }

    /// Ask for the RC parameters still missing (and time the read out).
    fn poll_params(&mut self) {
        let now = self.now_s();
        let Some(c) = self.params.as_mut() else {
            return;
        };
        let out = c.poll(now);
        for m in out {
            if self.send(m) {
                self.stats.param_requests_sent += 1;
            }
        }
        self.sync_conventions();
    }

    /// Start the RC parameter read again (start, reconnect).
    fn restart_params(&mut self) {
        let now = self.now_s();
        if let Some(c) = self.params.as_mut() {
            c.restart(now);
        }
        self.poll_params();
    }

    /// Take a PARAM_VALUE from the autopilot.
    fn on_param_value(&mut self, m: &MavMessage) {
        if let (MavMessage::PARAM_VALUE(v), Some(c)) = (m, self.params.as_mut())
            && c.on_value(v)
        {
            self.stats.param_values_received += 1;
            self.sync_conventions();
        }
    }

    /// Give guidance the conventions the read allows; say each change (log and STATUSTEXT).
    fn sync_conventions(&mut self) {
        let Some(client) = self.params.as_ref() else {
            return;
        };
        let cfg = self.pipeline.guidance.config();
        let configured = match cfg.command {
            CommandOutput::RcOverride(map) => Some(super::conventions::from_config(cfg, map)),
            CommandOutput::AttitudeTarget => None,
        };
        let source = self.rc_source;
        let state = client.state();
        let conv = match state {
            ReadState::Known(c) => Some(*c),
            ReadState::Pending if source == RcSource::Config => configured,
            ReadState::Failed(super::conventions::ConventionError::TimedOut { .. })
                if source == RcSource::Config =>
            {
                configured
            }
            _ => None,
        };
        let (severity, said) = rc_notice(state, source, self.header.system_id);
        if self.rc_said.as_deref() == Some(said.as_str()) {
            return;
        }
        match severity {
            MavSeverity::MAV_SEVERITY_ERROR => error!(conventions = ?conv, "{said}"),
            MavSeverity::MAV_SEVERITY_WARNING => warn!(conventions = ?conv, "{said}"),
            _ => info!(conventions = ?conv, "{said}"),
        }
        self.rc_said = Some(said.clone());
        if let Some(r) = self.pipeline.guidance.set_conventions(conv)
            && self.send(r)
        {
            self.stats.releases_sent += 1;
        }
        for m in self.pipeline.guidance.statustext(severity, &said) {
            if self.send(m) {
                self.stats.advisories_sent += 1;
            }
        }
    }

    /// Run one tick; `trigger_late` is how late it starts after what triggered it.
    fn tick(&mut self, trigger_late: Duration) {
        let start = Instant::now();
        if let Some(last) = self.last_tick {
            let gap = start.duration_since(last).as_secs_f64();
            self.stats.max_tick_gap_s = self.stats.max_tick_gap_s.max(gap);
        }
        self.last_tick = Some(start);
        let late = trigger_late.as_secs_f64();
        self.stats.max_tick_lateness_s = self.stats.max_tick_lateness_s.max(late);
        if trigger_late > self.period {
            self.stats.deadline_misses += 1;
        }
        let now_s = self.now_s();
        let out = self.pipeline.tick(now_s);
        self.stats.ticks += 1;
        if out.command.is_some() && self.pipeline.reboot_suspected() {
            // A new clock arrives, the old one has stopped: not confirmed yet, but nothing is
            // commanded on what was known before it.
            self.stats.commands_held_reboot_suspected += 1;
        } else if let Some(c) = out.command {
            self.on_command_sent(&c);
            if self.send(c) {
                self.stats.commands_sent += 1;
            }
        }
        if let Some(r) = out.release {
            if self.send(r.clone()) {
                self.stats.releases_sent += 1;
            }
            self.on_release_sent(r);
            info!(t_s = now_s, "RC override handed back (confirming)");
        }
        for m in out.advisories {
            if let MavMessage::STATUSTEXT(d) = &m
                && d.chunk_seq == 0
            {
                info!(t_s = now_s, severity = ?d.severity, text = %d.text.to_str().unwrap_or_default(), "advisory");
            }
            if self.send(m) {
                self.stats.advisories_sent += 1;
            }
        }
        if matches!(out.state, GuidanceState::Degraded(_)) {
            self.stats.degraded_ticks += 1;
        }
        if out.state != self.state {
            match &out.state {
                GuidanceState::Degraded(r) => warn!(t_s = now_s, reason = %r, "guidance degraded"),
                s => info!(t_s = now_s, state = ?s, "guidance state"),
            }
            self.state = out.state;
        }
        let compute = start.elapsed();
        self.stats.max_tick_compute_s = self.stats.max_tick_compute_s.max(compute.as_secs_f64());
        if compute > self.period {
            self.stats.deadline_misses += 1;
        }
    }

    /// Say `text` on STATUSTEXT at `severity`.
    fn say(&mut self, severity: MavSeverity, text: &str) {
        for m in self.pipeline.guidance.statustext(severity, text) {
            if self.send(m) {
                self.stats.advisories_sent += 1;
            }
        }
    }

    /// The logs' state changes, each said once (journal and STATUSTEXT); their counters.
    fn poll_logs(&mut self) {
        let logs = self.extras.logs.clone();
        for l in &logs {
            for e in l.take_events() {
                let (severity, text) = super::log::notice(&e);
                match &e {
                    super::log::LogEvent::Stopped { reason, .. } => {
                        warn!(log = l.name(), %reason, "{text} (guidance goes on)");
                    }
                    super::log::LogEvent::Resumed { lost, .. } => {
                        info!(log = l.name(), lost_records = lost, "{text}");
                    }
                }
                self.say(severity, &text);
            }
            self.stats.logs.insert(l.name(), l.stats());
        }
    }

    /// A reloaded configuration (SIGHUP): refused with its error, deferred while an escape is
    /// in progress, else applied.
    fn on_reload(&mut self, r: super::reload::Reload) {
        use super::reload;
        let new = match r {
            Err(e) => {
                self.stats.reloads.refused += 1;
                error!(error = %e.message, "configuration reload refused; the running one stays");
                // The file no longer passes: a reload still waiting for an escape's end is
                // older than it, and is not applied either.
                if self.pending_reload.take().is_some() {
                    warn!("the deferred reload is dropped: the file read since was refused");
                }
                self.say(MavSeverity::MAV_SEVERITY_ERROR, &reload::refused_text(&e));
                return;
            }
            Ok(n) => n,
        };
        if let Some(field) =
            reload::restart_only_change(self.pipeline.guidance.config(), &new.config)
        {
            self.stats.reloads.refused += 1;
            error!(
                field,
                "configuration reload refused: {field} changes only with a restart; the running one stays"
            );
            self.say(
                MavSeverity::MAV_SEVERITY_ERROR,
                &format!("WS RELOAD REFUSED: {field} NEEDS RESTART"),
            );
            return;
        }
        self.pending_reload = Some(new);
        if !self.apply_pending_reload() {
            self.stats.reloads.deferred += 1;
            info!("configuration reload deferred until the escape ends");
            self.say(
                MavSeverity::MAV_SEVERITY_NOTICE,
                "WS RELOAD DEFERRED: ESCAPE IN PROGRESS",
            );
        }
    }

    /// Apply a pending reload unless an escape is in progress; returns whether it did (or
    /// there was none).
    fn apply_pending_reload(&mut self) -> bool {
        if self.pending_reload.is_none() {
            return true;
        }
        if self.pipeline.guidance.is_commanding()
            || self.state == GuidanceState::Warning
            || self.handback.is_some()
        {
            return false;
        }
        let Some(new) = self.pending_reload.take() else {
            return true;
        };
        let super::reload::Reloaded { config, guidance } = *new;
        for l in &self.extras.logs {
            l.set_limits(config.log.limits);
        }
        self.own_params = super::params::DaemonParams::new(&config);
        self.pipeline.replace_guidance(guidance);
        // The conventions read from the autopilot carry over to the new guidance.
        self.rc_said = None;
        self.sync_conventions();
        self.stats.reloads.applied += 1;
        info!(file = %config.file.display(), "configuration reloaded");
        self.say(MavSeverity::MAV_SEVERITY_NOTICE, "WS CONFIG RELOADED");
        true
    }

    fn status_line(&self, link: &str) -> String {
        let state = match &self.state {
            GuidanceState::Nominal => "monitoring".to_string(),
            GuidanceState::Warning => "WINDSHEAR ESCAPE".to_string(),
            GuidanceState::Degraded(r) => format!("degraded ({r})"),
        };
        format!(
            "guidance {state}; link {link}; in {} msgs ({} autopilot, {} rejected); ticks {}, deadline misses {}; commands {}",
            self.stats.ingest.messages,
            self.stats.ingest.from_autopilot,
            self.stats.ingest.rejected,
            self.stats.ticks,
            self.stats.deadline_misses,
            self.stats.commands_sent,
        )
    }
}

fn describe(s: &LinkState) -> String {
    match s {
        LinkState::Connecting => "connecting".into(),
        LinkState::Connected { peer } => format!("up ({peer})"),
        LinkState::Reconnecting { attempt } => format!("reconnecting (attempt {attempt})"),
        LinkState::Closed => "closed".into(),
    }
}

/// What the loop watches besides its link: the logs (their state changes said on STATUSTEXT
/// and in the journal) and the SIGHUP reloads ([`super::reload`]).
#[derive(Debug, Default)]
pub struct Extras {
    /// The logs written for the daemon.
    pub logs: Vec<std::sync::Arc<super::log::LogHandle>>,
    /// Reloaded configurations (or why one was refused), as SIGHUP brings them.
    pub reload: Option<mpsc::Receiver<super::reload::Reload>>,
}

/// Run the loop until `shutdown` resolves or the input channel closes (see the module
/// documentation). The caller has opened the link and sent READY.
pub async fn run<I: Inbound>(
    pipeline: Pipeline,
    io: ServiceIo<I>,
    notifier: &Notifier,
    shutdown: impl Future<Output = ()>,
) -> ServiceStats {
    run_with(pipeline, io, notifier, shutdown, Extras::default()).await
}

/// [`run`] watching `extras` too.
pub async fn run_with<I: Inbound>(
    pipeline: Pipeline,
    io: ServiceIo<I>,
    notifier: &Notifier,
    shutdown: impl Future<Output = ()>,
    extras: Extras,
) -> ServiceStats {
    let mut extras = extras;
    let mut reload_rx = extras.reload.take();
    let ServiceIo {
        mut incoming,
        outgoing,
        mut state,
    } = io;
    let cfg = pipeline.guidance.config();
    let header = MavHeader {
        system_id: u32::from(cfg.system_id),
        component_id: cfg.component_id,
        sequence: 0,
    };
    let tick_mode = cfg.tick;
    let period = Duration::from_secs_f64(PERIOD_S);
    let params = (cfg.mode == Mode::Command && matches!(cfg.command, CommandOutput::RcOverride(_)))
        .then(|| ParamClient::new(cfg.rc_stated, (cfg.target_system, cfg.target_component)));
    let rc_source = cfg.rc_source;
    let own_params = super::params::DaemonParams::new(cfg);
    let commands = super::command_protocol::CommandServer::new(cfg.system_id, cfg.component_id);
    let mut lp = Loop {
        own_params,
        commands,
        params,
        rc_source,
        rc_said: None,
        streams: StreamMonitor::new(cfg.stream_rate_hz),
        handback: None,
        last_override: None,
        rc_before: None,
        state: GuidanceState::Degraded("STARTING".into()),
        pipeline,
        outgoing,
        header,
        stats: ServiceStats::default(),
        t0: Instant::now(),
        last_tick: None,
        last_telemetry_tick: None,
        period,
        extras,
        pending_reload: None,
    };
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut beat = tokio::time::interval(Duration::from_secs_f64(HEARTBEAT_PERIOD_S));
    beat.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let ping = notifier.ping_interval();
    let mut watchdog = tokio::time::interval(ping.unwrap_or(Duration::from_secs(3600)));
    watchdog.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut link_desc = state
        .as_ref()
        .map_or_else(|| "channels".to_string(), |s| describe(&s.borrow()));
    let mut prev_instant: Option<Instant> = None;
    lp.request_streams();
    lp.restart_params();
    tokio::pin!(shutdown);
    let end = loop {
        tokio::select! {
            biased;
            () = &mut shutdown => break ServiceEnd::Shutdown,
            at = interval.tick() => {
                if let Some(p) = prev_instant {
                    let skipped = (at.duration_since(p).as_secs_f64() / PERIOD_S).round() as u64;
                    lp.stats.deadline_misses += skipped.saturating_sub(1);
                }
                prev_instant = Some(at);
                lp.poll_params();
                lp.poll_handback();
                let due = match tick_mode {
                    TickMode::Interval => true,
                    TickMode::Telemetry => lp.last_telemetry_tick.is_none_or(|t| {
                        at.saturating_duration_since(t).as_secs_f64() >= FALLBACK_PERIODS * PERIOD_S - 1e-9
                    }),
                };
                if due {
                    lp.stats.interval_ticks += 1;
                    lp.tick(Instant::now().saturating_duration_since(at));
                }
            }
            r = async { reload_rx.as_mut().expect("guarded").recv().await }, if reload_rx.is_some() => {
                match r {
                    Some(r) => lp.on_reload(r),
                    None => reload_rx = None,
                }
            }
            _ = beat.tick() => {
                lp.poll_logs();
                lp.apply_pending_reload();
                lp.poll_streams();
                let hb = heartbeat(&lp.state);
                if lp.send(hb) {
                    lp.stats.heartbeats_sent += 1;
                }
                lp.stats.ingest = lp.pipeline.counters;
                notifier.status(&lp.status_line(&link_desc));
            }
            _ = watchdog.tick(), if ping.is_some() => {
                let healthy = lp.last_tick.is_some_and(|t| t.elapsed() <= 3 * period)
                    && !lp.outgoing.is_closed();
                if healthy {
                    notifier.watchdog();
                    lp.stats.watchdog_pings += 1;
                } else {
                    warn!("loop unhealthy: watchdog not pinged");
                }
            }
            changed = async { state.as_mut().expect("guarded").changed().await }, if state.is_some() => {
                match changed {
                    Ok(()) => {
                        let s = state.as_ref().expect("guarded").borrow().clone();
                        link_desc = describe(&s);
                        info!(link = %link_desc, "link state");
                        if matches!(s, LinkState::Connected { .. }) {
                            lp.request_streams();
                            lp.restart_params();
                        }
                    }
                    Err(_) => state = None,
                }
            }
            m = incoming.recv() => {
                let Some(m) = m else { break ServiceEnd::LinkClosed };
                let r = m.into_received();
                let now_s = lp.now_s();
                let complete = lp.receive(&r, now_s);
                for m in lp.own_params.answer(&r.message) {
                    if lp.send(m) {
                        lp.stats.own_param_values_sent += 1;
                    }
                }
                if let Some(reply) = lp.commands.answer(&r.header, &r.message) {
                    if lp.send(reply.ack) {
                        lp.stats.command_acks_sent += 1;
                    }
                    if reply.then_heartbeat && lp.send(heartbeat(&lp.state)) {
                        lp.stats.heartbeats_sent += 1;
                    }
                }
                if matches!(r.message, MavMessage::PARAM_VALUE(_)) && lp.is_autopilot(&r.header) {
                    lp.on_param_value(&r.message);
                }
                if complete && tick_mode == TickMode::Telemetry {
                    // The autopilot's clock spaces the ticks (see `Pipeline::ingest`); the local
                    // one caps them at twice the rate whatever that clock says.
                    let gap_ok = lp.last_telemetry_tick.is_none_or(|t| {
                        t.elapsed().as_secs_f64() >= 0.5 * PERIOD_S
                    });
                    if gap_ok {
                        lp.stats.telemetry_ticks += 1;
                        lp.last_telemetry_tick = Some(Instant::now());
                        let late = r.received_at.map_or(Duration::ZERO, |a| a.elapsed());
                        lp.tick(late);
                    }
                }
            }
        }
    };
    lp.stats.ingest = lp.pipeline.counters;
    lp.stats.telemetry_rejected =
        lp.pipeline.telemetry.counters.non_finite + lp.pipeline.telemetry.counters.out_of_range;
    lp.stats.end = Some(end);
    lp.poll_logs();
    lp.stats.rc_conventions_known = lp
        .params
        .as_ref()
        .map(|_| lp.pipeline.guidance.conventions().is_some());
    let status = match end {
        ServiceEnd::Shutdown => "stopping (signal)",
        ServiceEnd::LinkClosed => "stopping (link closed)",
    };
    notifier.stopping(status);
    let was_commanding = lp.pipeline.guidance.is_commanding();
    for m in lp.pipeline.stop() {
        let release = matches!(m, MavMessage::RC_CHANNELS_OVERRIDE(_));
        lp.send(m.clone());
        if release {
            lp.on_release_sent(m);
        }
    }
    if was_commanding {
        lp.stats.releases_sent += 1;
        info!("RC override handed back at shutdown (confirming)");
    }
    // The hand-back is repeated until RC_CHANNELS shows the override gone (or its bound),
    // reading the link meanwhile, before the link closes.
    if end == ServiceEnd::Shutdown {
        let until = Instant::now() + Duration::from_secs_f64(SHUTDOWN_HANDBACK_S);
        while lp.handback.is_some() && Instant::now() < until {
            tokio::select! {
                m = incoming.recv() => {
                    let Some(m) = m else { break };
                    let r = m.into_received();
                    let now_s = lp.now_s();
                    lp.receive(&r, now_s);
                }
                () = tokio::time::sleep(Duration::from_millis(10)) => lp.poll_handback(),
            }
        }
        if lp.handback.is_some() {
            lp.stats.handbacks_unconfirmed += 1;
            warn!("RC override hand-back not confirmed before shutdown");
        }
    }
    // Let the link take the last messages (the release, "guidance off") before the caller
    // drops the input channel, which ends the link task (at most 1 s).
    let drain_until = Instant::now() + Duration::from_secs(1);
    while lp.outgoing.capacity() < lp.outgoing.max_capacity() && Instant::now() < drain_until {
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    tokio::task::yield_now().await;
    match end {
        ServiceEnd::Shutdown => info!(status = %lp.status_line(&link_desc), "stopped"),
        ServiceEnd::LinkClosed => error!(status = %lp.status_line(&link_desc), "link closed"),
    }
    lp.stats
}

/// Errors of [`run_daemon`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DaemonError {
    /// The configuration (or the policy it names) cannot be used.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The link cannot be opened.
    #[error(transparent)]
    Link(#[from] transport::LinkError),
    /// The runtime cannot be built.
    #[error("tokio runtime: {0}")]
    Runtime(std::io::Error),
}

/// The link options of a configuration (signing key read here; unsigned input rejected when a
/// key is configured).
///
/// # Errors
/// [`ConfigError::Invalid`] naming `link.signing_key_file`.
pub fn link_options(cfg: &Config) -> Result<LinkOptions, ConfigError> {
    let signing = cfg
        .signing
        .as_ref()
        .map(|s| {
            SigningSetup::from_config(s, true).map_err(|e| ConfigError::Invalid {
                file: cfg.file.clone(),
                field: "link.signing_key_file".into(),
                reason: e.to_string(),
            })
        })
        .transpose()?;
    Ok(LinkOptions {
        signing,
        tlog: cfg.tlog.clone(),
        ..LinkOptions::default()
    })
}

/// Open every file a configuration names, as a start would, without starting: the signing keys
/// (read and parsed), the serial devices (present), the `.tlog` (its directory writable, the
/// file itself writable if it exists; nothing is created or truncated). The policy and the SOP
/// are loaded by [`Guidance::load`]. `shearguard daemon --check` runs both, so a check that
/// passes is a start that gets past its files.
///
/// # Errors
/// [`ConfigError::Invalid`] naming the field (`link.signing_key_file`,
/// `link[].signing_key_file`, `link.address`, `link[].address`, `link.tlog`).
pub fn check_files(cfg: &Config) -> Result<(), ConfigError> {
    let invalid = |field: &str, reason: String| ConfigError::Invalid {
        file: cfg.file.clone(),
        field: field.into(),
        reason,
    };
    link_options(cfg)?;
    for e in &cfg.extra_links {
        if let Some(s) = &e.signing {
            SigningSetup::from_config(s, true)
                .map_err(|err| invalid("link[].signing_key_file", err.to_string()))?;
        }
    }
    let serial = |field: &str, a: &shearguard_link::address::LinkAddress| {
        if let shearguard_link::address::LinkAddress::Serial { path, .. } = a {
            match std::fs::metadata(path) {
                Ok(m) if !m.is_dir() => {}
                Ok(_) => {
                    return Err(invalid(
                        field,
                        format!("serial device {path} is a directory"),
                    ));
                }
                Err(e) => return Err(invalid(field, format!("serial device {path}: {e}"))),
            }
        }
        Ok(())
    };
    serial("link.address", &cfg.link)?;
    for e in &cfg.extra_links {
        serial("link[].address", &e.address)?;
    }
    if let Some(t) = &cfg.tlog {
        check_writable(t).map_err(|reason| invalid("link.tlog", reason))?;
    }
    Ok(())
}

/// Whether `path` can be created or written, leaving it as it is: an existing file is opened
/// for writing (not truncated); else a probe file is created in its directory and removed.
fn check_writable(path: &std::path::Path) -> Result<(), String> {
    let shown = path.display();
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => return Err(format!("{shown} is a directory")),
        Ok(_) => {
            return std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map(drop)
                .map_err(|e| format!("{shown}: cannot be written: {e}"));
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(format!("{shown}: {e}")),
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    let probe = dir.join(format!(
        ".{}.check-{}",
        path.file_name()
            .map_or_else(|| "tlog".into(), |n| n.to_string_lossy().into_owned()),
        std::process::id()
    ));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(f) => {
            drop(f);
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(format!(
            "{shown}: cannot be created in {}: {e}",
            dir.display()
        )),
    }
}

/// Config → guidance (the policy loaded and checked) → link → READY → [`run`] until
/// `shutdown` → the link closed (the `.tlog` flushed). Runs inside a tokio runtime.
///
/// # Errors
/// [`DaemonError`] when guidance or the link cannot start (before READY).
pub async fn run_daemon(
    cfg: Config,
    notifier: &Notifier,
    shutdown: impl Future<Output = ()>,
) -> Result<ServiceStats, DaemonError> {
    run_daemon_with(cfg, notifier, shutdown, Extras::default()).await
}

/// [`run_daemon`] with `extras` (the text log, SIGHUP reloads); the `.tlog` (`link.tlog`) is
/// written by a [`super::log::LogHandle`] of its own, rotated by `[log]`.
///
/// # Errors
/// [`DaemonError`] when guidance or the link cannot start (before READY).
pub async fn run_daemon_with(
    cfg: Config,
    notifier: &Notifier,
    shutdown: impl Future<Output = ()>,
    mut extras: Extras,
) -> Result<ServiceStats, DaemonError> {
    let mut opts = link_options(&cfg)?;
    let tlog = match &cfg.tlog {
        Some(p) => Some(
            super::log::LogHandle::spawn("tlog", p, cfg.log.limits)
                .map_err(DaemonError::Runtime)?,
        ),
        None => None,
    };
    if let Some(h) = &tlog {
        opts.tlog = None;
        opts.tlog_sink = Some(h.clone() as std::sync::Arc<dyn transport::TlogSink>);
        extras.logs.insert(0, h.clone());
    }
    let mode = cfg.mode;
    let mut links = vec![(cfg.link.clone(), opts)];
    for e in &cfg.extra_links {
        let signing = e
            .signing
            .as_ref()
            .map(|s| {
                SigningSetup::from_config(s, true).map_err(|err| ConfigError::Invalid {
                    file: cfg.file.clone(),
                    field: "link[].signing_key_file".into(),
                    reason: err.to_string(),
                })
            })
            .transpose()?;
        links.push((
            e.address.clone(),
            LinkOptions {
                signing,
                ..LinkOptions::default()
            },
        ));
    }
    let hub_opts = shearguard_link::hub::HubOptions::new(cfg.system_id, cfg.component_id);
    let guidance = Guidance::load(cfg)?;
    let commander = guidance.commander();
    let hub = shearguard_link::hub::open(&links, hub_opts).await?;
    let description = hub
        .links
        .iter()
        .map(|l| l.description.clone())
        .collect::<Vec<_>>()
        .join(", ");
    info!(
        link = %description,
        local = ?hub.links.iter().map(|l| l.local_addr).collect::<Vec<_>>(),
        mode = ?mode,
        controller = %commander,
        "daemon started"
    );
    let mode_text = match mode {
        Mode::Advisory => "advisory",
        Mode::Command => "command",
    };
    notifier.ready(&format!(
        "link {description} open; {mode_text} mode; escape by {commander}"
    ));
    let shearguard_link::hub::Hub {
        incoming,
        outgoing,
        outgoing_to,
        links,
        state,
        counters,
        ..
    } = hub;
    drop(outgoing_to);
    let io = ServiceIo {
        incoming,
        outgoing,
        state: Some(state),
    };
    let logs = extras.logs.clone();
    let mut stats = run_with(Pipeline::new(guidance), io, notifier, shutdown, extras).await;
    // The loop dropped its channels: the hub and the links send what is queued, flush the
    // .tlog and end.
    let deadline = Instant::now() + Duration::from_secs(5);
    while links.iter().any(|l| *l.state.borrow() != LinkState::Closed) && Instant::now() < deadline
    {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    stats.link = Some(shearguard_link::hub::sum(
        &links.iter().map(|l| l.stats()).collect::<Vec<_>>(),
    ));
    stats.routing = Some(counters.snapshot());
    if let Some(h) = &tlog
        && !h.close(Duration::from_secs(2))
    {
        warn!("the .tlog's writer did not finish within 2 s");
    }
    for l in &logs {
        stats.logs.insert(l.name(), l.stats());
    }
    if let Some(l) = &stats.link {
        info!(
            frames_in = l.frames_in,
            frames_out = l.frames_out,
            rejected = l.rejected(),
            bad_crc = l.bad_crc,
            bad_frame = l.bad_frame,
            decode_errors = l.decode_errors,
            command_acks = stats.command_acks_sent,
            "link counters"
        );
    }
    Ok(stats)
}

/// SIGTERM or SIGINT. The handlers are installed when this is called (inside a runtime), not
/// when the future is first polled: a SIGTERM that comes right after READY, before the service
/// loop runs, is then caught (and the RC override handed back) instead of killing the process.
pub fn termination_signal() -> impl Future<Output = ()> {
    use tokio::signal::unix::{SignalKind, signal};
    let term = signal(SignalKind::terminate()).ok();
    let int = signal(SignalKind::interrupt()).ok();
    async move {
        match (term, int) {
            (Some(mut term), Some(mut int)) => {
                tokio::select! {
                    _ = term.recv() => {}
                    _ = int.recv() => {}
                }
            }
            (Some(mut term), None) => {
                term.recv().await;
            }
            (None, Some(mut int)) => {
                int.recv().await;
            }
            (None, None) => std::future::pending().await,
        }
    }
}

/// Build a current-thread runtime and run the daemon until SIGTERM/SIGINT.
///
/// # Errors
/// [`DaemonError`].
pub fn run_blocking(cfg: Config, notifier: &Notifier) -> Result<ServiceStats, DaemonError> {
    run_blocking_with(cfg, notifier, None, Vec::new())
}

/// [`run_blocking`] with SIGHUP reloads through `reload` (it reads and validates the file
/// again, the command line's overrides applied; `None`: SIGHUP is ignored) and `logs` (the
/// text log) watched.
///
/// # Errors
/// [`DaemonError`].
pub fn run_blocking_with(
    cfg: Config,
    notifier: &Notifier,
    reload: Option<std::sync::Arc<dyn Fn() -> Result<Config, ConfigError> + Send + Sync>>,
    logs: Vec<std::sync::Arc<super::log::LogHandle>>,
) -> Result<ServiceStats, DaemonError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(DaemonError::Runtime)?;
    rt.block_on(async {
        // Installed before READY (see `termination_signal`).
        let shutdown = termination_signal();
        let mut extras = Extras { logs, reload: None };
        if let Some(read) = reload {
            // The reload's file is read, validated and its files checked (`check_files`) off
            // the loop; the reload module only loads the guidance it names.
            let checked: std::sync::Arc<dyn Fn() -> Result<Config, ConfigError> + Send + Sync> =
                std::sync::Arc::new(move || {
                    let cfg = read()?;
                    check_files(&cfg)?;
                    Ok(cfg)
                });
            let (rx, task) = super::reload::on_hangup(checked);
            tokio::spawn(task);
            extras.reload = Some(rx);
        } else {
            // SIGHUP's default action would kill the daemon: take it and say it is ignored.
            let (rx, task) = super::reload::on_hangup(std::sync::Arc::new(|| {
                Err(ConfigError::Invalid {
                    file: "<none>".into(),
                    field: "reload".into(),
                    reason: "this daemon was started without a configuration file to reload".into(),
                })
            }));
            tokio::spawn(task);
            extras.reload = Some(rx);
        }
        run_daemon_with(cfg, notifier, shutdown, extras).await
    })
}

/// Install the `tracing` subscriber for the daemon: `RUST_LOG`-style filter (default `info`),
/// to stderr (journald adds the time stamps, so none are printed), JSON lines when `json`.
pub fn init_logging(json: bool) {
    init_logging_to(json, None);
}

/// [`init_logging`], each line also to the rotated text log `text` (`[log] text`, with the
/// time: a file has no journal to add it).
pub fn init_logging_to(json: bool, text: Option<std::sync::Arc<super::log::LogHandle>>) {
    use tracing_subscriber::EnvFilter;
    use tracing_subscriber::fmt::writer::MakeWriterExt;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_target(false);
    let _ = match (text, json) {
        (Some(t), true) => builder
            .with_writer(std::io::stderr.and(super::log::TextWriter(t)))
            .json()
            .try_init(),
        (Some(t), false) => builder
            .with_writer(std::io::stderr.and(super::log::TextWriter(t)))
            .with_ansi(false)
            .try_init(),
        (None, true) => builder
            .with_writer(std::io::stderr)
            .json()
            .without_time()
            .try_init(),
        (None, false) => builder
            .with_writer(std::io::stderr)
            .without_time()
            .with_ansi(false)
            .try_init(),
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The detector's sample period that the config validates `clear_after_s` against is the
    /// guidance tick.
    #[test]
    fn detector_sample_period_is_the_tick() {
        assert_eq!(super::super::config::DETECTOR_SAMPLE_PERIOD_S, PERIOD_S);
    }

    /// The handlers are in place as soon as `termination_signal` returns: a SIGTERM sent before
    /// its future is first polled (the window between READY and the service loop) is caught and
    /// ends the future, instead of killing the process.
    #[test]
    fn sigterm_before_the_first_poll_is_caught() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let shutdown = termination_signal();
            let st = std::process::Command::new("kill")
                .args(["-TERM", &std::process::id().to_string()])
                .status()
                .unwrap();
            assert!(st.success());
            tokio::time::timeout(Duration::from_secs(5), shutdown)
                .await
                .expect("the SIGTERM sent before the first poll ends the future");
        });
    }
}
