//! `shearguard replay`: a recorded `.tlog` through the daemon's own pipeline
//! ([`Pipeline`]: the same telemetry checks, detector, guidance and advisory code as
//! `shearguard daemon`), with the **log's timestamps as the clock**, so the timeline is the
//! same at any speed: `--speed` only paces the wall clock (`max`: as fast as possible; `N`: N
//! log seconds per wall second).
//!
//! # Clock and ticks
//! The clock is the record timestamp (µs since the Unix epoch, MAVProxy's link bits masked
//! off) minus the first record's, in seconds; a timestamp going backwards is held at the
//! latest (merged or re-sorted logs). Every record is offered to [`Pipeline::ingest`] at its
//! time (only the autopilot's messages, `link.target_system`/`target_component`, reach the
//! telemetry); ticks follow the daemon's rules on that clock ([`super::service`]): with
//! `tick = "telemetry"`, a tick when a complete new set of inputs has arrived and at least half
//! a period has passed since the last telemetry tick, and the 10 Hz interval's ticks (at
//! multiples of [`PERIOD_S`] from the first record) when no telemetry tick has run for
//! [`FALLBACK_PERIODS`] periods; with `tick = "interval"`, every interval tick.
//!
//! # Timeline
//! Per tick, in the daemon's send order: the command (command mode), the RC release, the
//! advisories. Events: guidance state changes ([`EventKind::Trigger`], `Clear`, `Degraded`,
//! `Restored`), each STATUSTEXT advisory reassembled from its chunks with its severity
//! ([`EventKind::Advisory`]), each command ([`EventKind::Command`]: the RC channels or the
//! attitude target in pilot units) and release. NAMED_VALUE_FLOATs are counted, not listed.
//!
//! # Bad logs
//! Records of message ids the dialect does not know, or that do not decode, are skipped and
//! counted (other dialects' messages in MAVProxy logs). Anything else the reader has to skip
//! (garbage, a CRC mismatch, a record cut short) is an error naming the file and the byte
//! offset, unless `skip_bad` (then counted). A log with no record at all is an error.

use super::advisory::statustext_of;
use super::config::{Config, TickMode};
use super::guidance::{Guidance, GuidanceOutput, GuidanceState};
use super::service::{FALLBACK_PERIODS, PERIOD_S, Pipeline};
use shearguard_link::MavMessage;
use shearguard_link::dialect::MavSeverity;
use shearguard_link::tlog::{BadKind, TlogError, TlogItem, TlogReader};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// Wall pacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// As fast as possible.
    Max,
    /// Log seconds per wall second (> 0).
    Factor(f64),
}

impl std::str::FromStr for Speed {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "max" {
            return Ok(Self::Max);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 && f <= 1e6 => Ok(Self::Factor(f)),
            _ => Err(format!(
                "--speed `{s}`: expected `max` or a factor in (0, 1e6]"
            )),
        }
    }
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventKind {
    /// Windshear warning: escape guidance active.
    Trigger,
    /// The warning cleared.
    Clear,
    /// Guidance unavailable (stale or invalid telemetry).
    Degraded,
    /// Guidance available again.
    Restored,
    /// A STATUSTEXT advisory.
    Advisory,
    /// A direct command (command mode).
    Command,
    /// The RC override handed back.
    Release,
}

impl EventKind {
    /// The name in the timeline.
    pub fn name(self) -> &'static str {
        match self {
            Self::Trigger => "TRIGGER",
            Self::Clear => "CLEAR",
            Self::Degraded => "DEGRADED",
            Self::Restored => "RESTORED",
            Self::Advisory => "ADVISORY",
            Self::Command => "COMMAND",
            Self::Release => "RELEASE",
        }
    }
}

/// One timeline entry.
#[derive(Debug, Clone, PartialEq)]
pub struct TimelineEvent {
    /// Log time, s since the first record.
    pub t_s: f64,
    /// What.
    pub kind: EventKind,
    /// STATUSTEXT severity (`CRITICAL`, …), advisories only.
    pub severity: Option<&'static str>,
    /// Text: the advisory, the command, the degraded reason.
    pub text: String,
}

impl TimelineEvent {
    /// One line for the terminal.
    pub fn line(&self) -> String {
        format!(
            "{:9.2} s  {:<9} {:<9} {}",
            self.t_s,
            self.kind.name(),
            self.severity.unwrap_or(""),
            self.text
        )
    }
}

/// Counts of a replay.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct ReplaySummary {
    /// Records read (good ones).
    pub records: u64,
    /// Records of unknown or undecodable messages, skipped.
    pub skipped_unknown: u64,
    /// Bad regions skipped (with `skip_bad` only).
    pub skipped_bad: u64,
    /// Messages from the autopilot that reached the telemetry.
    pub autopilot_messages: u64,
    /// Telemetry values rejected (non-finite or out of range).
    pub telemetry_rejected: u64,
    /// Guidance ticks.
    pub ticks: u64,
    /// NAMED_VALUE_FLOATs published.
    pub named_values: u64,
    /// Timeline events.
    pub events: u64,
    /// Log time covered, s.
    pub duration_s: f64,
    /// Wall time taken, s.
    pub wall_s: f64,
}

/// A NAMED_VALUE_FLOAT the replayed daemon published.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedValue {
    /// Log time, s since the first record.
    pub t_s: f64,
    /// The name (`ws_level`, `ws_f`, …).
    pub name: String,
    /// The value as sent.
    pub value: f32,
}

/// A replay's result.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The timeline.
    pub events: Vec<TimelineEvent>,
    /// Every NAMED_VALUE_FLOAT published, in send order (the timeline only counts them).
    pub values: Vec<NamedValue>,
    /// Counts.
    pub summary: ReplaySummary,
}

/// Errors of a replay.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// The log cannot be read.
    #[error(transparent)]
    Tlog(#[from] TlogError),
    /// A region the reader could not parse.
    #[error(
        "{file}: bad tlog at byte offset {offset}: {kind} ({len} bytes skipped to the next record; --skip-bad to go on)"
    )]
    Bad {
        /// The file.
        file: String,
        /// Byte offset.
        offset: u64,
        /// What is wrong.
        kind: String,
        /// Bytes in the bad region.
        len: u64,
    },
    /// Not a single record.
    #[error("{file}: no MAVLink record in {bytes} bytes (not a .tlog?)")]
    Empty {
        /// The file.
        file: String,
        /// Its size.
        bytes: u64,
    },
    /// Writing the timeline failed.
    #[error("{0}")]
    Output(String),
}

fn severity_name(s: MavSeverity) -> &'static str {
    match s {
        MavSeverity::MAV_SEVERITY_EMERGENCY => "EMERGENCY",
        MavSeverity::MAV_SEVERITY_ALERT => "ALERT",
        MavSeverity::MAV_SEVERITY_CRITICAL => "CRITICAL",
        MavSeverity::MAV_SEVERITY_ERROR => "ERROR",
        MavSeverity::MAV_SEVERITY_WARNING => "WARNING",
        MavSeverity::MAV_SEVERITY_NOTICE => "NOTICE",
        MavSeverity::MAV_SEVERITY_INFO => "INFO",
        MavSeverity::MAV_SEVERITY_DEBUG => "DEBUG",
    }
}

/// A command in pilot units.
pub fn command_text(m: &MavMessage) -> String {
    match m {
        MavMessage::RC_CHANNELS_OVERRIDE(d) => {
            let ch = [
                d.chan1_raw,
                d.chan2_raw,
                d.chan3_raw,
                d.chan4_raw,
                d.chan5_raw,
                d.chan6_raw,
                d.chan7_raw,
                d.chan8_raw,
                d.chan9_raw,
                d.chan10_raw,
                d.chan11_raw,
                d.chan12_raw,
                d.chan13_raw,
                d.chan14_raw,
                d.chan15_raw,
                d.chan16_raw,
                d.chan17_raw,
                d.chan18_raw,
            ];
            let set: Vec<String> = ch
                .iter()
                .enumerate()
                .filter(|&(k, &v)| v != u16::MAX && !(k >= 8 && v == 0))
                .map(|(k, v)| format!("ch{}={v}us", k + 1))
                .collect();
            format!("RC_CHANNELS_OVERRIDE {}", set.join(" "))
        }
        MavMessage::SET_ATTITUDE_TARGET(d) => {
            let [w, x, y, z] = d.q.map(f64::from);
            let q =
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
            let e = shearguard_core::frames::euler_of(&q);
            format!(
                "SET_ATTITUDE_TARGET pitch_deg={:.1} roll_deg={:.1} yaw_deg={:.1} thrust={:.2} type_mask={:#04x}",
                e.pitch_rad.to_degrees(),
                e.roll_rad.to_degrees(),
                e.yaw_rad.to_degrees(),
                d.thrust,
                d.type_mask.bits()
            )
        }
        other => format!("{other:?}"),
    }
}

/// Reassembles chunked STATUSTEXT (`id` ≠ 0: until a chunk shorter than 50 bytes).
#[derive(Debug, Default)]
struct TextAssembler {
    pending: HashMap<u16, (MavSeverity, String)>,
}

impl TextAssembler {
    fn push(&mut self, m: &MavMessage) -> Option<(MavSeverity, String)> {
        let (sev, text, id, _seq) = statustext_of(m)?;
        if id == 0 {
            return Some((sev, text));
        }
        let e = self
            .pending
            .entry(id)
            .or_insert_with(|| (sev, String::new()));
        let short = text.len() < super::advisory::STATUSTEXT_LEN;
        e.1.push_str(&text);
        short.then(|| self.pending.remove(&id).expect("just inserted"))
    }
}

struct Timeline {
    events: Vec<TimelineEvent>,
    texts: TextAssembler,
    state: Option<GuidanceState>,
    named: u64,
    values: Vec<NamedValue>,
}

impl Timeline {
    fn push(&mut self, t_s: f64, kind: EventKind, severity: Option<&'static str>, text: String) {
        self.events.push(TimelineEvent {
            t_s,
            kind,
            severity,
            text,
        });
    }

    fn tick(&mut self, t_s: f64, out: &GuidanceOutput) {
        let prev = self.state.replace(out.state.clone());
        match (&prev, &out.state) {
            (p, s) if p.as_ref() == Some(s) => {}
            (_, GuidanceState::Degraded(r)) => {
                self.push(t_s, EventKind::Degraded, None, r.clone());
            }
            (Some(GuidanceState::Degraded(_)), s) => {
                self.push(t_s, EventKind::Restored, None, String::new());
                if *s == GuidanceState::Warning {
                    self.push(t_s, EventKind::Trigger, None, String::new());
                }
            }
            (_, GuidanceState::Warning) => self.push(t_s, EventKind::Trigger, None, String::new()),
            (Some(GuidanceState::Warning), GuidanceState::Nominal) => {
                self.push(t_s, EventKind::Clear, None, String::new());
            }
            _ => {}
        }
        if let Some(c) = &out.command {
            self.push(t_s, EventKind::Command, None, command_text(c));
        }
        if let Some(r) = &out.release {
            self.push(t_s, EventKind::Release, None, command_text(r));
        }
        for m in &out.advisories {
            if let MavMessage::NAMED_VALUE_FLOAT(d) = m {
                self.named += 1;
                self.values.push(NamedValue {
                    t_s,
                    name: d.name.to_str().unwrap_or_default().to_string(),
                    value: d.value,
                });
            } else if let Some((sev, text)) = self.texts.push(m) {
                self.push(t_s, EventKind::Advisory, Some(severity_name(sev)), text);
            }
        }
    }
}

/// Replay `path` with `cfg` at `speed`; `on_event` sees each event as it happens (for a live
/// terminal at `--speed 1`).
///
/// # Errors
/// [`ReplayError`] naming the file (and the byte offset of a bad region).
pub fn replay(
    path: &Path,
    cfg: Config,
    speed: Speed,
    skip_bad: bool,
    mut on_event: impl FnMut(&TimelineEvent),
) -> Result<Replay, ReplayError> {
    let file = path.display().to_string();
    let reader = TlogReader::open(path)?;
    let tick_mode = cfg.tick;
    // A log has no autopilot to ask: the configuration's RC channel map is taken as stated.
    let mut guidance = Guidance::new(cfg);
    guidance.assume_config_conventions();
    let mut pipeline = Pipeline::new(guidance);
    let mut tl = Timeline {
        events: Vec::new(),
        texts: TextAssembler::default(),
        state: None,
        named: 0,
        values: Vec::new(),
    };
    let mut s = ReplaySummary::default();
    let wall0 = Instant::now();
    let mut t0_us: Option<u64> = None;
    let mut now_s = 0.0f64;
    let mut next_interval_k: u64 = 0;
    let mut last_telemetry_tick: Option<f64> = None;
    let mut emitted = 0;
    let run_tick = |pipeline: &mut Pipeline, tl: &mut Timeline, s: &mut ReplaySummary, t: f64| {
        let out = pipeline.tick(t);
        s.ticks += 1;
        tl.tick(t, &out);
    };
    for item in reader {
        let record = match item? {
            TlogItem::Record(r) => r,
            TlogItem::Bad(b) => {
                if matches!(
                    b.kind,
                    BadKind::UnknownMessage { .. } | BadKind::Decode { .. }
                ) {
                    s.skipped_unknown += 1;
                    continue;
                }
                if skip_bad {
                    s.skipped_bad += 1;
                    continue;
                }
                let kind = match &b.kind {
                    BadKind::Garbage => "no MAVLink frame where a record should start".into(),
                    BadKind::Crc { message_id } => {
                        format!("CRC mismatch (message id {message_id})")
                    }
                    BadKind::UnsupportedFlags { flags } => {
                        format!("unsupported MAVLink 2 incompat flags {flags:#04x}")
                    }
                    BadKind::Truncated { needed, available } => {
                        format!("record cut short ({available} of {needed} bytes)")
                    }
                    other => other.name().to_string(),
                };
                return Err(ReplayError::Bad {
                    file,
                    offset: b.offset,
                    kind,
                    len: b.len,
                });
            }
        };
        s.records += 1;
        let ts = record.timestamp_us & !3;
        let t0 = *t0_us.get_or_insert(ts);
        now_s = now_s.max(ts.saturating_sub(t0) as f64 * 1e-6);
        // The interval's ticks due before this record.
        loop {
            let at = next_interval_k as f64 * PERIOD_S;
            if at > now_s + 1e-9 {
                break;
            }
            next_interval_k += 1;
            let due = match tick_mode {
                TickMode::Interval => true,
                TickMode::Telemetry => {
                    last_telemetry_tick.is_none_or(|t| at - t >= FALLBACK_PERIODS * PERIOD_S - 1e-9)
                }
            };
            if due {
                run_tick(&mut pipeline, &mut tl, &mut s, at);
            }
        }
        if let Speed::Factor(f) = speed {
            let due = wall0 + Duration::from_secs_f64(now_s / f);
            let wait = due.saturating_duration_since(Instant::now());
            if !wait.is_zero() {
                std::thread::sleep(wait);
            }
        }
        let h = record.frame.header;
        // The daemon's order check first: what it would have dropped (late, replayed, an
        // unconfirmed clock going back) is dropped here too.
        use super::sequence::Verdict;
        if !matches!(
            pipeline.admit(&h, &record.frame.message, now_s),
            Verdict::Accept | Verdict::Reboot
        ) {
            continue;
        }
        let complete = pipeline.ingest(&h, &record.frame.message, now_s);
        if complete
            && tick_mode == TickMode::Telemetry
            && last_telemetry_tick.is_none_or(|t| now_s - t >= 0.5 * PERIOD_S - 1e-9)
        {
            last_telemetry_tick = Some(now_s);
            run_tick(&mut pipeline, &mut tl, &mut s, now_s);
        }
        for e in &tl.events[emitted..] {
            on_event(e);
        }
        emitted = tl.events.len();
    }
    if s.records == 0 {
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        return Err(ReplayError::Empty { file, bytes });
    }
    s.autopilot_messages = pipeline.counters.from_autopilot;
    let tc = pipeline.telemetry().counters;
    s.telemetry_rejected = tc.non_finite + tc.out_of_range;
    s.named_values = tl.named;
    s.events = tl.events.len() as u64;
    s.duration_s = now_s;
    s.wall_s = wall0.elapsed().as_secs_f64();
    Ok(Replay {
        events: tl.events,
        values: tl.values,
        summary: s,
    })
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Write the timeline as CSV (`t_s,event,severity,text`).
///
/// # Errors
/// The writer's error.
pub fn write_timeline_csv(events: &[TimelineEvent], w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "t_s,event,severity,text")?;
    for e in events {
        writeln!(
            w,
            "{:.3},{},{},{}",
            e.t_s,
            e.kind.name(),
            e.severity.unwrap_or(""),
            csv_field(&e.text)
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse() {
        assert_eq!("max".parse::<Speed>().unwrap(), Speed::Max);
        assert_eq!("10".parse::<Speed>().unwrap(), Speed::Factor(10.0));
        for bad in ["0", "-1", "fast", "nan", "inf"] {
            assert!(bad.parse::<Speed>().is_err(), "{bad}");
        }
    }

    #[test]
    fn chunked_text_is_reassembled() {
        let mut enc = super::super::advisory::StatusTextEncoder::default();
        let long = "X".repeat(120);
        let mut a = TextAssembler::default();
        let mut got = Vec::new();
        for m in enc
            .encode(MavSeverity::MAV_SEVERITY_CRITICAL, &long)
            .iter()
            .chain(&enc.encode(MavSeverity::MAV_SEVERITY_NOTICE, "SHORT"))
        {
            got.extend(a.push(m));
        }
        assert_eq!(
            got,
            vec![
                (MavSeverity::MAV_SEVERITY_CRITICAL, long),
                (MavSeverity::MAV_SEVERITY_NOTICE, "SHORT".into())
            ]
        );
    }

    #[test]
    fn csv_quotes() {
        let e = TimelineEvent {
            t_s: 1.0,
            kind: EventKind::Advisory,
            severity: Some("CRITICAL"),
            text: "A, \"B\"".into(),
        };
        let mut out = Vec::new();
        write_timeline_csv(&[e], &mut out).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "t_s,event,severity,text\n1.000,ADVISORY,CRITICAL,\"A, \"\"B\"\"\"\n"
        );
    }
}
