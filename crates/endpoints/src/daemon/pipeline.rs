//! The daemon loop's pure part ([`Pipeline`]): received frames → the order check
//! ([`super::sequence`]) → the telemetry; ticks → the guidance's output. No I/O: the service
//! loop (`daemon::service`) and replay (`daemon::replay`) drive the same code.

use super::guidance::{Guidance, GuidanceOutput};
use serde::Serialize;
use shearguard_link::convert::{GeoOrigin, Telemetry, UpdateOutcome};
use shearguard_link::{MavHeader, MavMessage};
use tracing::debug;

/// The guidance period, s (10 Hz).
pub const PERIOD_S: f64 = 0.1;
/// With telemetry ticks, at least this fraction of the period separates two ticks.
pub const MIN_TICK_FRACTION: f64 = 0.9;

/// The guidance inputs whose arrival completes a set (telemetry ticks).
const INPUT_ATTITUDE: u8 = 1;
const INPUT_AIR: u8 = 2;
const INPUT_POSITION: u8 = 4;
const INPUT_AOA: u8 = 8;
const INPUT_ALL: u8 = INPUT_ATTITUDE | INPUT_AIR | INPUT_POSITION | INPUT_AOA;

/// Counters of [`Pipeline::ingest`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct IngestCounters {
    /// Messages received.
    pub messages: u64,
    /// From the autopilot (the configured target system and component).
    pub from_autopilot: u64,
    /// From anyone else (not telemetry to us; ignored).
    pub other_senders: u64,
    /// Autopilot messages accepted into the telemetry.
    pub accepted: u64,
    /// Autopilot messages rejected (a non-finite or out-of-range value; nothing changed).
    pub rejected: u64,
}

/// The loop's pure part: received messages → telemetry; ticks → guidance output.
pub struct Pipeline {
    pub(super) guidance: Guidance,
    pub(super) telemetry: Telemetry,
    origin_set: bool,
    inputs_since_tick: u8,
    last_tick_boot_s: Option<f64>,
    order: super::sequence::OrderGuard,
    /// Counters.
    pub counters: IngestCounters,
}

impl Pipeline {
    /// A pipeline around `guidance`.
    pub fn new(guidance: Guidance) -> Self {
        // The NED origin is taken from the first position report (home = where the aircraft
        // reports its height from); until then any valid origin will do.
        let origin = GeoOrigin::new(0.0, 0.0, 0.0).expect("a valid origin");
        Self {
            guidance,
            telemetry: Telemetry::new(origin),
            origin_set: false,
            inputs_since_tick: 0,
            last_tick_boot_s: None,
            order: super::sequence::OrderGuard::new(),
            counters: IngestCounters::default(),
        }
    }

    /// The order check of one received frame ([`super::sequence`]), before [`Self::ingest`]:
    /// the autopilot's frames are judged (another sender's pass); a frame found late — reordered
    /// or replayed, including clock-back candidates a current sample then showed to be
    /// replays — is counted for the guidance's out-of-order notice
    /// ([`Guidance::old_frame_dropped`]). Only [`Verdict::Accept`] and [`Verdict::Reboot`]
    /// frames may go on to [`Self::ingest`]; the live loop and replay both call this, so a
    /// replay drops what the daemon dropped.
    ///
    /// [`Verdict::Accept`]: super::sequence::Verdict::Accept
    /// [`Verdict::Reboot`]: super::sequence::Verdict::Reboot
    pub fn admit(
        &mut self,
        header: &MavHeader,
        msg: &MavMessage,
        recv_s: f64,
    ) -> super::sequence::Verdict {
        let cfg = self.guidance.config();
        if header.system_id != u32::from(cfg.target_system)
            || header.component_id != cfg.target_component
        {
            return super::sequence::Verdict::Accept;
        }
        let late_before = self.order.counters.late;
        let v = self.order.check(header, msg, recv_s);
        for _ in late_before..self.order.counters.late {
            self.guidance.old_frame_dropped();
        }
        v
    }

    /// Whether the order check sees a new autopilot clock it has not confirmed yet (no command
    /// goes out meanwhile).
    pub fn reboot_suspected(&self) -> bool {
        self.order.reboot_suspected()
    }

    /// The counters of the order check ([`Self::admit`]).
    pub fn order_counters(&self) -> super::sequence::OrderCounters {
        self.order.counters
    }

    /// The guidance.
    pub fn guidance(&self) -> &Guidance {
        &self.guidance
    }

    /// The telemetry view.
    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    /// Take one received message at local time `now_s`. Returns whether it completed a new set
    /// of inputs at least 90 % of a period after the last tick's on the autopilot's clock
    /// (ATTITUDE `time_boot_ms`, immune to the link's jitter; a clock going back, a reboot,
    /// counts as new): a telemetry tick is due.
    pub fn ingest(&mut self, header: &MavHeader, msg: &MavMessage, now_s: f64) -> bool {
        self.counters.messages += 1;
        let cfg = self.guidance.config();
        if header.system_id != u32::from(cfg.target_system)
            || header.component_id != cfg.target_component
        {
            self.counters.other_senders += 1;
            return false;
        }
        self.counters.from_autopilot += 1;
        let mut outcome = self.telemetry.update(msg, now_s);
        if !self.origin_set
            && outcome == UpdateOutcome::Accepted
            && let (MavMessage::GLOBAL_POSITION_INT(_), Some(p)) =
                (msg, self.telemetry.global_position)
            && let Ok(o) = GeoOrigin::new(p.lat_deg, p.lon_deg, p.alt_amsl_m - p.height_m)
        {
            // Home below the first fix; decode the fix again about it.
            self.origin_set = true;
            self.telemetry.origin = o;
            self.telemetry.counters.accepted -= 1;
            outcome = self.telemetry.update(msg, now_s);
        }
        match outcome {
            UpdateOutcome::Accepted => {
                self.counters.accepted += 1;
                self.inputs_since_tick |= match msg {
                    MavMessage::ATTITUDE(_) => INPUT_ATTITUDE,
                    MavMessage::VFR_HUD(_) => INPUT_AIR,
                    MavMessage::GLOBAL_POSITION_INT(_) => INPUT_POSITION,
                    MavMessage::AOA_SSA(_) => INPUT_AOA,
                    _ => 0,
                };
            }
            UpdateOutcome::Rejected(r) => {
                self.counters.rejected += 1;
                debug!(message = r.message, field = r.field, value = r.value, kind = ?r.kind, "telemetry rejected");
            }
            UpdateOutcome::Ignored => {}
        }
        if self.inputs_since_tick != INPUT_ALL {
            return false;
        }
        let boot = self.telemetry.attitude.map(|a| a.time_boot_s);
        !matches!((boot, self.last_tick_boot_s),
            (Some(b), Some(l)) if b >= l && b - l < MIN_TICK_FRACTION * PERIOD_S - 1e-9)
    }

    /// One guidance tick at local time `now_s`.
    pub fn tick(&mut self, now_s: f64) -> GuidanceOutput {
        self.inputs_since_tick = 0;
        self.last_tick_boot_s = self.telemetry.attitude.map(|a| a.time_boot_s);
        self.guidance.tick(&self.telemetry, now_s)
    }

    /// Put `guidance` in place of the running one (a reload); the telemetry stays.
    pub fn replace_guidance(&mut self, guidance: Guidance) -> Guidance {
        std::mem::replace(&mut self.guidance, guidance)
    }

    /// Shutting down: what to send last ([`Guidance::stop`]).
    pub fn stop(&mut self) -> Vec<MavMessage> {
        self.guidance.stop()
    }
}
