//! Synergistic control modes: the reconstructed (W-MSSA) commands discretised into what a pilot
//! does — thrust {TOGA, reduce, hold} × pitch {up, hold, down} — run-length encoded into mode
//! sequences and mined with PrefixSpan (docs/algorithms.md#control-modes-and-prefixspan).
//!
//! # Discretisation (documented choice; the paper's exact scheme is not published)
//! * **Rate symbols** (§5): the forward difference `(u[i+1] − u[i])/dt` of a channel is `+`
//!   above `+enter`, `−` below `−enter`, `0` otherwise. With **hysteresis** a `+` (or `−`) is
//!   kept while the rate stays beyond `exit` (`exit ≤ enter`), and a **minimum dwell** merges
//!   every run shorter than `min_dwell` samples into the run before it (the first run into the
//!   one after it). With `exit = enter` and `min_dwell = 1` this is the plain §5 scheme; its
//!   example `u = [0, .1, .25, .3, .3, .3, .2, .1, .1]` at 10 Hz with a 0.05/s deadband gives
//!   `+ + + 0 0 − − 0` and the run-length encoding `[+, 0, −, 0]`.
//! * **Thrust** from the reconstructed throttle lever: `TOGA` from the moment the lever is
//!   within `toga_band` (0.05) of its maximum or advancing faster than `throttle.enter`
//!   (0.05 /s: on its way to the stop), and then **until it is retarded** (a `−` rate symbol):
//!   a pilot leaves TOGA only by pulling the levers back, and the reconstruction's ripple
//!   around the stop (the W-MSSA of a lever step overshoots and sags a little at the end of the
//!   record) is not a thrust change; `REDUCE` while it retards faster than `throttle.enter`,
//!   `HOLD` otherwise; hysteresis and dwell as above.
//! * **Pitch** from the rate of the reconstructed pitch attitude (the attitude is what a pilot
//!   commands and sees move; the elevator's own rate mostly reflects the attitude loop's damping):
//!   `UP` above +0.5°/s, `DOWN` below −0.5°/s, `HOLD` otherwise, leaving `UP`/`DOWN` only when
//!   the rate falls back inside ±0.25°/s, minimum dwell 5 samples (0.5 s).
//! * A mode is the pair, written `TOGA/UP`, `HOLD/HOLD`, …; nine at most.

use super::prefixspan::{self, Pattern};
use serde::{Deserialize, Serialize};

/// A rate symbol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Sym {
    /// Decreasing.
    Minus,
    /// Steady.
    Zero,
    /// Increasing.
    Plus,
}

impl Sym {
    /// `+`, `0` or `−` (ASCII `-`).
    pub fn as_char(self) -> char {
        match self {
            Sym::Minus => '-',
            Sym::Zero => '0',
            Sym::Plus => '+',
        }
    }
}

/// Deadband, hysteresis and dwell of a rate symboliser.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Symbolizer {
    /// Rate beyond which a `+`/`−` starts, units/s.
    pub enter: f64,
    /// Rate inside which a `+`/`−` ends, units/s (≤ `enter`).
    pub exit: f64,
    /// Shortest run kept, samples (≥ 1).
    pub min_dwell: usize,
}

impl Symbolizer {
    /// The plain §5 scheme: a symmetric deadband, no hysteresis, no dwell.
    pub fn deadband(tau: f64) -> Self {
        Self {
            enter: tau,
            exit: tau,
            min_dwell: 1,
        }
    }

    /// Symbols of the rates `rates` (units/s).
    pub fn symbols_of_rates(&self, rates: &[f64]) -> Vec<Sym> {
        let mut out = Vec::with_capacity(rates.len());
        let mut s = Sym::Zero;
        for &r in rates {
            s = match s {
                Sym::Plus if r > self.exit => Sym::Plus,
                Sym::Minus if r < -self.exit => Sym::Minus,
                _ if r > self.enter => Sym::Plus,
                _ if r < -self.enter => Sym::Minus,
                _ => Sym::Zero,
            };
            out.push(s);
        }
        apply_dwell(&mut out, self.min_dwell);
        out
    }

    /// Symbols of the forward-difference rates of `u` sampled every `dt` s (`u.len() − 1`
    /// symbols).
    pub fn symbols(&self, u: &[f64], dt: f64) -> Vec<Sym> {
        self.symbols_of_rates(&forward_rates(u, dt))
    }
}

/// Forward differences `(u[i+1] − u[i])/dt`.
pub fn forward_rates(u: &[f64], dt: f64) -> Vec<f64> {
    u.windows(2).map(|w| (w[1] - w[0]) / dt).collect()
}

/// Merge every run shorter than `min_dwell` into the run before it (the first into the next),
/// until every run is long enough or only one run is left.
pub fn apply_dwell<T: Copy + PartialEq>(seq: &mut [T], min_dwell: usize) {
    if min_dwell <= 1 || seq.is_empty() {
        return;
    }
    loop {
        let runs = runs(seq);
        if runs.len() <= 1 {
            return;
        }
        let Some(k) = runs.iter().position(|&(_, len)| len < min_dwell) else {
            return;
        };
        let (start, len) = runs[k];
        let fill = if k > 0 {
            seq[start - 1]
        } else {
            seq[start + len]
        };
        for v in &mut seq[start..start + len] {
            *v = fill;
        }
    }
}

/// `(start, length)` of each run of equal values.
pub fn runs<T: PartialEq>(seq: &[T]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for (i, v) in seq.iter().enumerate() {
        match out.last_mut() {
            Some((s, l)) if seq[*s] == *v => *l += 1,
            _ => out.push((i, 1)),
        }
    }
    out
}

/// Run-length encoding: the values with consecutive repeats removed.
pub fn rle<T: Clone + PartialEq>(seq: &[T]) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for v in seq {
        if out.last() != Some(v) {
            out.push(v.clone());
        }
    }
    out
}

/// Thrust mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum ThrustMode {
    /// Levers at (or on their way to) the stop.
    Toga,
    /// Levers retarding.
    Reduce,
    /// Levers steady below the stop.
    Hold,
}

/// Pitch mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum PitchMode {
    /// Attitude increasing.
    Up,
    /// Attitude steady.
    Hold,
    /// Attitude decreasing.
    Down,
}

/// A synergistic control mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Mode {
    /// Thrust.
    pub thrust: ThrustMode,
    /// Pitch.
    pub pitch: PitchMode,
}

impl Mode {
    /// Number of distinct modes.
    pub const COUNT: usize = 9;

    /// Class index 0..9 (thrust-major).
    pub fn index(self) -> usize {
        let t = match self.thrust {
            ThrustMode::Toga => 0,
            ThrustMode::Reduce => 1,
            ThrustMode::Hold => 2,
        };
        let p = match self.pitch {
            PitchMode::Up => 0,
            PitchMode::Hold => 1,
            PitchMode::Down => 2,
        };
        3 * t + p
    }

    /// The mode of a class index.
    ///
    /// # Panics
    /// If `k ≥ 9`.
    pub fn from_index(k: usize) -> Self {
        assert!(k < Self::COUNT, "mode index {k}");
        Mode {
            thrust: [ThrustMode::Toga, ThrustMode::Reduce, ThrustMode::Hold][k / 3],
            pitch: [PitchMode::Up, PitchMode::Hold, PitchMode::Down][k % 3],
        }
    }

    /// `TOGA/UP`, `HOLD/HOLD`, …
    pub fn name(self) -> String {
        let t = match self.thrust {
            ThrustMode::Toga => "TOGA",
            ThrustMode::Reduce => "REDUCE",
            ThrustMode::Hold => "HOLD",
        };
        let p = match self.pitch {
            PitchMode::Up => "UP",
            PitchMode::Hold => "HOLD",
            PitchMode::Down => "DOWN",
        };
        format!("{t}/{p}")
    }

    /// All class names, in index order.
    pub fn class_names() -> Vec<String> {
        (0..Self::COUNT)
            .map(|k| Self::from_index(k).name())
            .collect()
    }
}

/// The discretisation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeConfig {
    /// Throttle-lever rate symboliser, lever fraction per s.
    pub throttle: Symbolizer,
    /// TOGA band below the lever's maximum.
    pub toga_band: f64,
    /// Pitch-attitude rate symboliser, rad/s.
    pub pitch: Symbolizer,
}

impl Default for ModeConfig {
    fn default() -> Self {
        Self {
            throttle: Symbolizer {
                enter: 0.05,
                exit: 0.025,
                min_dwell: 5,
            },
            toga_band: 0.05,
            pitch: Symbolizer {
                enter: 0.5f64.to_radians(),
                exit: 0.25f64.to_radians(),
                min_dwell: 5,
            },
        }
    }
}

impl ModeConfig {
    /// A one-line description for provenance.
    pub fn describe(&self) -> String {
        format!(
            "thrust TOGA (lever within {} of the stop or advancing > {}/s, until retarded) / REDUCE (retarding > {}/s) / HOLD; \
             pitch UP/DOWN beyond ±{:.2} deg/s of the reconstructed attitude (leaving inside ±{:.2} deg/s) / HOLD; \
             minimum dwell {} and {} samples",
            self.toga_band,
            self.throttle.enter,
            self.throttle.enter,
            self.pitch.enter.to_degrees(),
            self.pitch.exit.to_degrees(),
            self.throttle.min_dwell,
            self.pitch.min_dwell
        )
    }

    /// The mode at every sample of one episode from the reconstructed throttle lever and pitch
    /// attitude (rad), sampled every `dt` s, with the lever's maximum `throttle_max`. The last
    /// sample repeats the rate of the one before.
    pub fn modes(
        &self,
        throttle: &[f64],
        pitch_rad: &[f64],
        dt: f64,
        throttle_max: f64,
    ) -> Vec<Mode> {
        let n = throttle.len().min(pitch_rad.len());
        if n == 0 {
            return Vec::new();
        }
        let extend = |mut v: Vec<Sym>| {
            let last = v.last().copied().unwrap_or(Sym::Zero);
            v.resize(n, last);
            v
        };
        // Thrust: the rate symbols, with the TOGA band overriding, then the dwell once more on
        // the combined symbol.
        let raw = Symbolizer {
            min_dwell: 1,
            ..self.throttle
        };
        let t_sym = extend(raw.symbols(&throttle[..n], dt));
        let mut state = ThrustMode::Hold;
        let mut thrust: Vec<ThrustMode> = (0..n)
            .map(|i| {
                state = if t_sym[i] == Sym::Minus {
                    ThrustMode::Reduce
                } else if state == ThrustMode::Toga
                    || throttle[i] >= throttle_max - self.toga_band
                    || t_sym[i] == Sym::Plus
                {
                    ThrustMode::Toga
                } else {
                    ThrustMode::Hold
                };
                state
            })
            .collect();
        apply_dwell(&mut thrust, self.throttle.min_dwell);
        let p_sym = extend(self.pitch.symbols(&pitch_rad[..n], dt));
        (0..n)
            .map(|i| Mode {
                thrust: thrust[i],
                pitch: match p_sym[i] {
                    Sym::Plus => PitchMode::Up,
                    Sym::Zero => PitchMode::Hold,
                    Sym::Minus => PitchMode::Down,
                },
            })
            .collect()
    }
}

/// A mined pattern with its support as a fraction of the sequences and its confidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinedPattern {
    /// The modes, in order.
    pub modes: Vec<String>,
    /// Sequences containing it.
    pub support: usize,
    /// `support / sequences`.
    pub support_fraction: f64,
    /// Confidence of "prefix then last": `sup(pattern)/sup(pattern without its last mode)`
    /// (1 for a single mode).
    pub confidence: f64,
    /// No super-pattern of equal support among the frequent ones.
    pub closed: bool,
}

/// PrefixSpan over mode sequences: every pattern of length ≤ `max_len` contained in at least
/// `min_support_fraction` of the sequences (at least one), with support fractions, confidences
/// and the closed flag; sorted by support (descending), then length (descending), then name.
pub fn mine(db: &[Vec<Mode>], min_support_fraction: f64, max_len: usize) -> Vec<MinedPattern> {
    let n = db.len();
    if n == 0 {
        return Vec::new();
    }
    let named: Vec<Vec<String>> = db
        .iter()
        .map(|s| s.iter().map(|m| m.name()).collect())
        .collect();
    let min_sup = ((min_support_fraction * n as f64).ceil() as usize).max(1);
    let pats: Vec<Pattern<String>> = prefixspan::prefixspan(&named, min_sup, max_len);
    let closed = prefixspan::closed(&pats);
    let sup_of = |items: &[String]| {
        pats.iter()
            .find(|p| p.items == items)
            .map(|p| p.support)
            .unwrap_or_else(|| prefixspan::support(&named, items, None))
    };
    let mut out: Vec<MinedPattern> = pats
        .iter()
        .map(|p| {
            let conf = if p.items.len() <= 1 {
                1.0
            } else {
                p.support as f64 / sup_of(&p.items[..p.items.len() - 1]).max(1) as f64
            };
            MinedPattern {
                modes: p.items.clone(),
                support: p.support,
                support_fraction: p.support as f64 / n as f64,
                confidence: conf,
                closed: closed.iter().any(|c| c.items == p.items),
            }
        })
        .collect();
    out.sort_by(|a, b| {
        b.support
            .cmp(&a.support)
            .then(b.modes.len().cmp(&a.modes.len()))
            .then(a.modes.cmp(&b.modes))
    });
    out
}

/// The patterns as CSV (`pattern,length,support,support_fraction,confidence,closed`, modes
/// joined by ` > `).
pub fn patterns_csv(p: &[MinedPattern]) -> String {
    let mut s = String::from("pattern,length,support,support_fraction,confidence,closed\n");
    for m in p {
        s.push_str(&format!(
            "{},{},{},{:.4},{:.4},{}\n",
            m.modes.join(" > "),
            m.modes.len(),
            m.support,
            m.support_fraction,
            m.confidence,
            m.closed
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_example_discretises_and_encodes() {
        // docs/algorithms.md#control-modes-and-prefixspan: u at 10 Hz, deadband 0.05/s → + + + 0 0 − − 0 → RLE [+, 0, −, 0].
        let u = [0.0, 0.1, 0.25, 0.3, 0.3, 0.3, 0.2, 0.1, 0.1];
        let s = Symbolizer::deadband(0.05).symbols(&u, 0.1);
        let text: String = s.iter().map(|x| x.as_char()).collect();
        assert_eq!(text, "+++00--0");
        assert_eq!(rle(&s), vec![Sym::Plus, Sym::Zero, Sym::Minus, Sym::Zero]);
    }

    #[test]
    fn hysteresis_and_dwell_suppress_chatter() {
        // A rate hovering around the deadband: plain symbols chatter, hysteresis holds the `+`.
        let rates = [1.0, 0.9, 0.4, 0.6, 0.45, 0.55, 0.1, 0.0, -1.0, 0.0];
        let plain = Symbolizer::deadband(0.5).symbols_of_rates(&rates);
        assert_eq!(rle(&plain).len(), 8, "{plain:?}");
        let h = Symbolizer {
            enter: 0.5,
            exit: 0.3,
            min_dwell: 1,
        }
        .symbols_of_rates(&rates);
        assert_eq!(
            h,
            vec![
                Sym::Plus,
                Sym::Plus,
                Sym::Plus,
                Sym::Plus,
                Sym::Plus,
                Sym::Plus,
                Sym::Zero,
                Sym::Zero,
                Sym::Minus,
                Sym::Zero
            ]
        );
        // The single `−` sample is shorter than a 2-sample dwell: merged into the run before.
        let d = Symbolizer {
            enter: 0.5,
            exit: 0.3,
            min_dwell: 2,
        }
        .symbols_of_rates(&rates);
        assert_eq!(rle(&d), vec![Sym::Plus, Sym::Zero]);
        // A short first run merges into the next.
        let mut v = [1, 2, 2, 2, 3, 3, 3];
        apply_dwell(&mut v, 2);
        assert_eq!(v, [2, 2, 2, 2, 3, 3, 3]);
    }

    #[test]
    fn modes_of_a_toga_rotation() {
        // Lever 0.3 → 1.0 over 0.5 s at sample 10, attitude ramping at 2.5°/s from sample 12 to
        // 60, then held, then lowered at −1°/s.
        let n = 100;
        let dt = 0.1;
        let throttle: Vec<f64> = (0..n)
            .map(|i| {
                if i < 10 {
                    0.3
                } else if i < 15 {
                    0.3 + 0.14 * (i - 9) as f64
                } else {
                    1.0
                }
            })
            .collect();
        let mut theta = 4f64.to_radians();
        let pitch: Vec<f64> = (0..n)
            .map(|i| {
                if (12..60).contains(&i) {
                    theta += 2.5f64.to_radians() * dt;
                } else if i >= 80 {
                    theta -= 1f64.to_radians() * dt;
                }
                theta
            })
            .collect();
        let m = ModeConfig::default().modes(&throttle, &pitch, dt, 1.0);
        assert_eq!(m.len(), n);
        assert_eq!(m[0].name(), "HOLD/HOLD");
        assert_eq!(m[30].name(), "TOGA/UP");
        assert_eq!(m[70].name(), "TOGA/HOLD");
        assert_eq!(m[90].name(), "TOGA/DOWN");
        let names: Vec<String> = rle(&m).iter().map(|x| x.name()).collect();
        assert_eq!(
            names,
            [
                "HOLD/HOLD",
                "TOGA/HOLD",
                "TOGA/UP",
                "TOGA/HOLD",
                "TOGA/DOWN"
            ],
            "{names:?}"
        );
        for k in 0..Mode::COUNT {
            assert_eq!(Mode::from_index(k).index(), k);
        }
        // After TOGA, a slow sag below the band stays TOGA; retarding the lever is REDUCE, then
        // HOLD once it rests.
        let lever: Vec<f64> = (0..60)
            .map(|i| match i {
                0..10 => 1.0,
                10..30 => 1.0 - 0.002 * (i - 9) as f64,
                30..40 => 0.96 - 0.02 * (i - 29) as f64,
                _ => 0.76,
            })
            .collect();
        let m = ModeConfig::default().modes(&lever, &vec![0.1; 60], dt, 1.0);
        assert_eq!(m[25].thrust, ThrustMode::Toga, "sag at {}", lever[25]);
        assert_eq!(m[34].thrust, ThrustMode::Reduce);
        assert_eq!(m[55].thrust, ThrustMode::Hold);
    }

    #[test]
    fn mining_reports_support_fraction_and_confidence() {
        let a = Mode::from_index(0);
        let b = Mode::from_index(1);
        let c = Mode::from_index(2);
        let db = vec![vec![a, b, c], vec![a, b], vec![a, c], vec![b, c]];
        let p = mine(&db, 0.5, 3);
        let find = |names: &[Mode]| {
            let n: Vec<String> = names.iter().map(|m| m.name()).collect();
            p.iter().find(|x| x.modes == n).cloned()
        };
        let ab = find(&[a, b]).unwrap();
        assert_eq!(ab.support, 2);
        assert_eq!(ab.support_fraction, 0.5);
        // sup(a) = 3, so a → b has confidence 2/3.
        assert!((ab.confidence - 2.0 / 3.0).abs() < 1e-12);
        assert!(find(&[a, b, c]).is_none(), "support 1 < 2");
        assert_eq!(find(&[c]).unwrap().support, 3);
        assert!(find(&[a, c]).unwrap().closed);
        assert!(patterns_csv(&p).starts_with("pattern,length,support"));
    }
}
