//! Message-interval bookkeeping (pure): which telemetry message is due when, and what
//! SET_MESSAGE_INTERVAL / MAV_CMD_SET_MESSAGE_INTERVAL do to it. Times are the vehicle's
//! stream clock in seconds (simulation time while flying).

use shearguard_link::TelemetryKind;

/// The MAVLink message id of a telemetry kind.
pub fn message_id(kind: TelemetryKind) -> u32 {
    match kind {
        TelemetryKind::Heartbeat => 0,
        TelemetryKind::SysStatus => 1,
        TelemetryKind::Attitude => 30,
        TelemetryKind::LocalPositionNed => 32,
        TelemetryKind::GlobalPositionInt => 33,
        TelemetryKind::VfrHud => 74,
        TelemetryKind::HighresImu => 105,
        TelemetryKind::Wind => 168,
        TelemetryKind::AoaSsa => 11020,
    }
}

/// The telemetry kind with MAVLink message id `id`, if the vehicle streams it.
pub fn kind_of(id: u32) -> Option<TelemetryKind> {
    TelemetryKind::ALL
        .into_iter()
        .find(|&k| message_id(k) == id)
}

/// Default rates, Hz: attitude and IMU 25, position and air data 10, AoA 10, wind 2, status
/// and heartbeat 1 (an ArduPlane-like stream with SRx rates raised for a fast-loop consumer).
pub fn default_rate_hz(kind: TelemetryKind) -> f64 {
    match kind {
        TelemetryKind::Heartbeat | TelemetryKind::SysStatus => 1.0,
        TelemetryKind::Attitude | TelemetryKind::HighresImu => 25.0,
        TelemetryKind::GlobalPositionInt
        | TelemetryKind::LocalPositionNed
        | TelemetryKind::VfrHud
        | TelemetryKind::AoaSsa => 10.0,
        TelemetryKind::Wind => 2.0,
    }
}

/// What a SET_MESSAGE_INTERVAL did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntervalChange {
    /// The message now streams every this many seconds.
    Set(f64),
    /// The message is off.
    Disabled,
    /// Refused: the vehicle does not stream that message id.
    Unsupported,
    /// Refused: a negative interval other than −1.
    Invalid,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    kind: TelemetryKind,
    interval_s: Option<f64>,
    next_due_s: f64,
}

/// Per-message intervals and due times.
#[derive(Debug, Clone)]
pub struct Schedule {
    entries: Vec<Entry>,
    /// The shortest interval accepted, s (the physics step: nothing changes faster).
    pub min_interval_s: f64,
}

impl Schedule {
    /// Every kind at its default rate, all due at `t0_s`.
    pub fn new(t0_s: f64, min_interval_s: f64) -> Self {
        Self {
            entries: TelemetryKind::ALL
                .into_iter()
                .map(|kind| Entry {
                    kind,
                    interval_s: Some(1.0 / default_rate_hz(kind)),
                    next_due_s: t0_s,
                })
                .collect(),
            min_interval_s,
        }
    }

    /// The current interval of `kind`, s (`None` = off).
    pub fn interval_s(&self, kind: TelemetryKind) -> Option<f64> {
        self.entries
            .iter()
            .find(|e| e.kind == kind)
            .and_then(|e| e.interval_s)
    }

    /// The MESSAGE_INTERVAL value for message `id`, µs: the interval, −1 if off, 0 if the
    /// vehicle does not stream it.
    pub fn interval_us(&self, id: u32) -> i32 {
        match kind_of(id) {
            None => 0,
            Some(k) => self
                .interval_s(k)
                .map_or(-1, |s| (s * 1e6).round().min(f64::from(i32::MAX)) as i32),
        }
    }

    /// Apply SET_MESSAGE_INTERVAL(`id`, `interval_us`) at `now_s`: −1 disables, 0 restores
    /// the default, a positive value sets the interval (raised to [`Self::min_interval_s`]).
    /// A changed message is next due at `now_s`.
    pub fn set_interval(&mut self, id: u32, interval_us: f64, now_s: f64) -> IntervalChange {
        let Some(kind) = kind_of(id) else {
            return IntervalChange::Unsupported;
        };
        let new = if interval_us == -1.0 {
            None
        } else if interval_us == 0.0 {
            Some(1.0 / default_rate_hz(kind))
        } else if interval_us > 0.0 && interval_us.is_finite() {
            Some((interval_us * 1e-6).max(self.min_interval_s))
        } else {
            return IntervalChange::Invalid;
        };
        let e = self
            .entries
            .iter_mut()
            .find(|e| e.kind == kind)
            .expect("every kind has an entry");
        e.interval_s = new;
        e.next_due_s = now_s;
        new.map_or(IntervalChange::Disabled, IntervalChange::Set)
    }

    /// The kinds due at `now_s` (in [`TelemetryKind::ALL`] order), advancing their due times.
    /// A message that fell more than one interval behind is rescheduled from `now_s` (no burst).
    pub fn due(&mut self, now_s: f64) -> Vec<TelemetryKind> {
        // Half a microsecond of slack absorbs the rounding of k·dt.
        const EPS: f64 = 5e-7;
        let mut out = Vec::new();
        for e in &mut self.entries {
            let Some(iv) = e.interval_s else { continue };
            if now_s + EPS >= e.next_due_s {
                out.push(e.kind);
                e.next_due_s += iv;
                if e.next_due_s + EPS < now_s {
                    e.next_due_s = now_s + iv;
                }
            }
        }
        out
    }

    /// Whether anything is due at `now_s` (without advancing).
    pub fn any_due(&self, now_s: f64) -> bool {
        self.entries
            .iter()
            .any(|e| e.interval_s.is_some() && now_s + 5e-7 >= e.next_due_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(s: &mut Schedule, kind: TelemetryKind, t_end: f64, dt: f64) -> usize {
        let n = (t_end / dt).round() as usize;
        (0..n)
            .filter(|&k| s.due(k as f64 * dt).contains(&kind))
            .count()
    }

    #[test]
    fn ids_round_trip() {
        for k in TelemetryKind::ALL {
            assert_eq!(kind_of(message_id(k)), Some(k));
        }
        assert_eq!(kind_of(148), None);
    }

    #[test]
    fn default_rates_over_ten_seconds() {
        let mut s = Schedule::new(0.0, 0.01);
        let n = (10.0f64 / 0.01).round() as usize;
        let mut counts = std::collections::HashMap::new();
        for k in 0..n {
            for kind in s.due(k as f64 * 0.01) {
                *counts.entry(kind).or_insert(0usize) += 1;
            }
        }
        assert_eq!(counts[&TelemetryKind::Attitude], 250);
        assert_eq!(counts[&TelemetryKind::GlobalPositionInt], 100);
        assert_eq!(counts[&TelemetryKind::Heartbeat], 10);
        assert_eq!(counts[&TelemetryKind::Wind], 20);
    }

    #[test]
    fn set_disable_default_and_refuse() {
        let mut s = Schedule::new(0.0, 0.01);
        assert_eq!(s.set_interval(30, 20_000.0, 0.0), IntervalChange::Set(0.02));
        assert_eq!(s.interval_us(30), 20_000);
        assert_eq!(count(&mut s, TelemetryKind::Attitude, 1.0, 0.01), 50);
        // Faster than the physics step is raised to it.
        assert_eq!(s.set_interval(30, 1_000.0, 1.0), IntervalChange::Set(0.01));
        assert_eq!(s.set_interval(33, -1.0, 1.0), IntervalChange::Disabled);
        assert_eq!(s.interval_us(33), -1);
        assert!(!s.due(1.0).contains(&TelemetryKind::GlobalPositionInt));
        assert_eq!(s.set_interval(33, 0.0, 1.0), IntervalChange::Set(0.1));
        assert!(s.due(1.0).contains(&TelemetryKind::GlobalPositionInt));
        assert_eq!(s.set_interval(148, 1e5, 1.0), IntervalChange::Unsupported);
        assert_eq!(s.set_interval(30, -5.0, 1.0), IntervalChange::Invalid);
        assert_eq!(s.interval_us(148), 0);
    }

    #[test]
    fn no_burst_after_a_gap() {
        let mut s = Schedule::new(0.0, 0.01);
        assert!(s.due(0.0).contains(&TelemetryKind::Attitude));
        // 10 s later: one message, then the normal spacing again.
        assert!(s.due(10.0).contains(&TelemetryKind::Attitude));
        assert!(!s.due(10.01).contains(&TelemetryKind::Attitude));
        assert!(s.due(10.04).contains(&TelemetryKind::Attitude));
        assert!(s.any_due(11.0));
    }
}
