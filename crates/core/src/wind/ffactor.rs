//! The Bowles F-factor windshear hazard index and its 1-km along-track average.
//!
//! ```text
//! F = Ẇx/g − W_h/V
//! ```
//!
//! (docs/physics.md#definition): `W_x` is the horizontal wind along the aircraft's
//! horizontal **air-velocity** direction (m/s, positive for a tailwind), `Ẇx` its rate of change
//! as the aircraft experiences it (the total derivative along the path, m/s²), `W_h` the
//! vertical wind (m/s, positive **up**, `= −wind_D`), `V` the true airspeed (m/s) and
//! `g` = 9.80665 m/s². `F > 0` is a loss of performance: the potential climb rate drops by
//! `F·V` (see [`climb_rate_loss_mps`]).
//!
//! `Ẇx` is `Ẇ·x̂` with `Ẇ = J·v_ground + ∂W/∂t` from
//! [`WindField::wind_rate_along_path_ned_mps2`] and `x̂` the current horizontal unit vector of
//! the air velocity; the term `W·dx̂/dt` from the turning of `x̂` is neglected, as in the
//! standard definition (zero in straight flight).
//!
//! The hazard metric of forward-looking systems is F averaged over 1 km of track:
//! [`forward_mean_f_factor`] integrates it over a straight segment ahead (a predictive look),
//! and [`TrailingMeanF`] keeps the samples of the last 1 km of ground track actually flown (for
//! time-stepped simulation and the advisory daemon). The thresholds [`F_WARNING_THRESHOLD`]
//! (0.105) and [`F_SEVERE_THRESHOLD`] (0.13) are **assumptions** from the literature (best
//! recollection, not confirmed against TSO-C117a, AC 25-12 or RTCA DO-220; §4.2); they are
//! gathered in [`FFactorThresholds`] so they can be configured.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::WindField;
use crate::units::G0_MPS2;

/// Assumed 1-km-mean F at which a forward-looking system must warn (dimensionless). An
/// assumption (§4.2), not a certified value.
pub const F_WARNING_THRESHOLD: f64 = 0.105;
/// Assumed 1-km-mean F for a severe warning (dimensionless). An assumption (§4.2).
pub const F_SEVERE_THRESHOLD: f64 = 0.13;
/// Along-track averaging length of the standard hazard metric, m.
pub const F_AVERAGING_LENGTH_M: f64 = 1000.0;
/// Airspeed below which `V` is clamped in `W_h/V`, m/s (keeps F finite at rest; irrelevant in
/// flight).
pub const MIN_AIRSPEED_MPS: f64 = 1.0;

/// One instantaneous F-factor evaluation and its ingredients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FFactorSample {
    /// F, dimensionless (positive: performance-decreasing).
    pub f: f64,
    /// `W_x`: wind along the horizontal air-velocity direction, m/s (tailwind positive).
    pub wind_along_track_mps: f64,
    /// `Ẇx`: its total rate of change along the path, m/s² (increasing tailwind positive).
    pub wind_rate_along_track_mps2: f64,
    /// `W_h`: vertical wind, m/s (up positive).
    pub wind_up_mps: f64,
    /// True airspeed `V` used, m/s (clamped below at [`MIN_AIRSPEED_MPS`]).
    pub airspeed_mps: f64,
}

/// `F = Ẇx/g − W_h/V` from its components: `wind_rate_along_track_mps2` (m/s², tailwind
/// increasing positive), `wind_up_mps` (m/s, up positive), `airspeed_mps` (m/s, clamped below
/// at [`MIN_AIRSPEED_MPS`]).
#[inline]
pub fn f_factor_from_components(
    wind_rate_along_track_mps2: f64,
    wind_up_mps: f64,
    airspeed_mps: f64,
) -> f64 {
    wind_rate_along_track_mps2 / G0_MPS2 - wind_up_mps / airspeed_mps.max(MIN_AIRSPEED_MPS)
}

/// Loss of potential climb rate `F·V`, m/s, for F (dimensionless) at true airspeed
/// `airspeed_mps` (m/s). Over a time `t` at constant F the altitude cost is `F·V·t`.
#[inline]
pub fn climb_rate_loss_mps(f: f64, airspeed_mps: f64) -> f64 {
    f * airspeed_mps
}

/// Horizontal unit vector of `v` (NED), or `None` if its horizontal part is below 1e-6 m/s.
#[inline]
fn horizontal_unit(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.x.hypot(v.y);
    (n > 1e-6).then(|| Vector3::new(v.x / n, v.y / n, 0.0))
}

/// Instantaneous F of `field` at `position_ned_m` (NED, m) and time `t_s` (s), for an aircraft
/// with ground velocity `ground_velocity_ned_mps` (NED, m/s; drives `Ẇ = J·v + ∂W/∂t`) and air
/// velocity `air_velocity_ned_mps` (NED, m/s; gives `V = |v_air|` and the along-track direction
/// `x̂`, falling back to the ground velocity's horizontal direction, then to zero `W_x`, `Ẇx`).
pub fn f_factor<W: WindField + ?Sized>(
    field: &W,
    position_ned_m: &Vector3<f64>,
    ground_velocity_ned_mps: &Vector3<f64>,
    air_velocity_ned_mps: &Vector3<f64>,
    t_s: f64,
) -> FFactorSample {
    let wind = field.wind_ned_mps(position_ned_m, t_s);
    let rate = field.wind_rate_along_path_ned_mps2(position_ned_m, ground_velocity_ned_mps, t_s);
    let x_hat =
        horizontal_unit(air_velocity_ned_mps).or_else(|| horizontal_unit(ground_velocity_ned_mps));
    let (wx, wx_rate) = x_hat.map_or((0.0, 0.0), |x| (wind.dot(&x), rate.dot(&x)));
    let v = air_velocity_ned_mps.norm().max(MIN_AIRSPEED_MPS);
    let wh = -wind.z;
    FFactorSample {
        f: f_factor_from_components(wx_rate, wh, v),
        wind_along_track_mps: wx,
        wind_rate_along_track_mps2: wx_rate,
        wind_up_mps: wh,
        airspeed_mps: v,
    }
}

/// Instantaneous F as [`f_factor`], with the air velocity taken as `v_ground − W(position)`.
pub fn f_factor_at<W: WindField + ?Sized>(
    field: &W,
    position_ned_m: &Vector3<f64>,
    ground_velocity_ned_mps: &Vector3<f64>,
    t_s: f64,
) -> FFactorSample {
    let air = ground_velocity_ned_mps - field.wind_ned_mps(position_ned_m, t_s);
    f_factor(field, position_ned_m, ground_velocity_ned_mps, &air, t_s)
}

/// Gauss–Legendre 5-point nodes on [−1, 1].
const GL5_X: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
];
/// Gauss–Legendre 5-point weights (sum 2).
const GL5_W: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// Default number of Gauss–Legendre panels of [`forward_mean_f_factor`] (50 m each over 1 km).
pub const DEFAULT_FORWARD_PANELS: usize = 20;

/// Mean F over a straight segment `length_m` (m of horizontal track) ahead of
/// `start_position_ned_m`, flown at constant ground velocity `ground_velocity_ned_mps` (NED,
/// m/s; its horizontal part sets the track, its vertical part the climb or descent along it).
/// The field is sampled at the single time `t_s` (a snapshot, as a forward-looking sensor sees
/// it); the air velocity at each point is `v_ground − W(p)`. Composite 5-point Gauss–Legendre
/// with [`DEFAULT_FORWARD_PANELS`] panels (exact for F polynomial of degree ≤ 9 along track).
/// With no horizontal ground speed or a non-positive length, returns the instantaneous F.
pub fn forward_mean_f_factor<W: WindField + ?Sized>(
    field: &W,
    start_position_ned_m: &Vector3<f64>,
    ground_velocity_ned_mps: &Vector3<f64>,
    t_s: f64,
    length_m: f64,
) -> f64 {
    forward_mean_f_factor_with_panels(
        field,
        start_position_ned_m,
        ground_velocity_ned_mps,
        t_s,
        length_m,
        DEFAULT_FORWARD_PANELS,
    )
}

/// [`forward_mean_f_factor`] with `panels` (≥ 1) Gauss–Legendre panels.
pub fn forward_mean_f_factor_with_panels<W: WindField + ?Sized>(
    field: &W,
    start_position_ned_m: &Vector3<f64>,
    ground_velocity_ned_mps: &Vector3<f64>,
    t_s: f64,
    length_m: f64,
    panels: usize,
) -> f64 {
    let vh = ground_velocity_ned_mps.x.hypot(ground_velocity_ned_mps.y);
    if vh <= 1e-6 || length_m <= 0.0 {
        return f_factor_at(field, start_position_ned_m, ground_velocity_ned_mps, t_s).f;
    }
    // Position per metre of horizontal track.
    let dp_ds = ground_velocity_ned_mps / vh;
    let panels = panels.max(1);
    let h = length_m / panels as f64;
    let mut sum = 0.0;
    for k in 0..panels {
        let mid = (k as f64 + 0.5) * h;
        for (x, w) in GL5_X.iter().zip(GL5_W) {
            let s = mid + 0.5 * h * x;
            let p = start_position_ned_m + dp_ds * s;
            sum += w * f_factor_at(field, &p, ground_velocity_ned_mps, t_s).f;
        }
    }
    // Σ over panels of (h/2) Σ w_i F_i, divided by the length.
    sum * 0.5 * h / length_m
}

#[derive(Debug, Clone, Copy)]
struct TrailSample {
    /// Cumulative ground-track distance, m.
    s: f64,
    /// F at `s`.
    f: f64,
    /// Cumulative trapezoid integral of F from the first sample ever kept, m.
    cum: f64,
}

/// Trailing along-track mean of F over the last `length_m` of **ground track** flown: a ring
/// buffer by distance. Each [`push`](Self::push) adds one F sample at the aircraft's current
/// position; the mean is the trapezoid integral of F over distance in the window
/// `[s − length, s]` (linearly interpolated at the window start), divided by the length.
/// Until `length_m` of track has been flown it is the mean over the track flown so far
/// ([`is_full`](Self::is_full) tells which). Distance is horizontal (ground track).
///
/// Samples closer than `min_spacing_m` (default 0.5 m) to the previous kept sample replace
/// the last one instead of being added, so memory is bounded by `length/min_spacing + 2`
/// samples even when the aircraft is slow or stopped; at zero distance travelled the last
/// sample is simply updated. Cost per push is O(1) amortized.
#[derive(Debug, Clone)]
pub struct TrailingMeanF {
    length_m: f64,
    min_spacing_m: f64,
    samples: VecDeque<TrailSample>,
    distance_m: f64,
    last_position_ned_m: Option<Vector3<f64>>,
}

impl TrailingMeanF {
    /// An empty filter averaging over the last `length_m` (m, > 0) of ground track.
    ///
    /// # Panics
    /// If `length_m` is not finite and positive.
    pub fn new(length_m: f64) -> Self {
        assert!(
            length_m.is_finite() && length_m > 0.0,
            "averaging length must be > 0 m"
        );
        Self {
            length_m,
            min_spacing_m: 0.5,
            samples: VecDeque::new(),
            distance_m: 0.0,
            last_position_ned_m: None,
        }
    }

    /// The same filter with a different minimum sample spacing, m (≥ 0; 0 keeps every
    /// sample with a positive distance step).
    pub fn with_min_spacing(mut self, min_spacing_m: f64) -> Self {
        self.min_spacing_m = min_spacing_m.max(0.0);
        self
    }

    /// Averaging length, m.
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Adds the F sample `f` taken at `position_ned_m` (NED, m); the distance step is the
    /// horizontal distance from the previous pushed position (0 for the first). Returns the
    /// updated mean.
    pub fn push(&mut self, position_ned_m: Vector3<f64>, f: f64) -> f64 {
        let ds = self.last_position_ned_m.map_or(0.0, |q| {
            (position_ned_m.x - q.x).hypot(position_ned_m.y - q.y)
        });
        self.last_position_ned_m = Some(position_ned_m);
        self.push_distance(ds, f)
    }

    /// Adds the F sample `f` after `distance_step_m` (m of ground track, its absolute value;
    /// non-finite counts as 0) since the previous sample. Returns the updated mean.
    pub fn push_distance(&mut self, distance_step_m: f64, f: f64) -> f64 {
        let ds = if distance_step_m.is_finite() {
            distance_step_m.abs()
        } else {
            0.0
        };
        self.distance_m += ds;
        let s_new = self.distance_m;
        // A provisional last sample too close to its predecessor is replaced by this one.
        let n = self.samples.len();
        if n >= 2 && self.samples[n - 1].s - self.samples[n - 2].s < self.min_spacing_m {
            self.samples.pop_back();
        }
        // Samples at the same distance are superseded.
        while self.samples.back().is_some_and(|b| b.s >= s_new) {
            self.samples.pop_back();
        }
        let cum = self
            .samples
            .back()
            .map_or(0.0, |b| b.cum + 0.5 * (b.f + f) * (s_new - b.s));
        self.samples.push_back(TrailSample { s: s_new, f, cum });
        // Keep exactly one sample at or before the window start.
        let start = s_new - self.length_m;
        while self.samples.len() >= 2 && self.samples[1].s <= start {
            self.samples.pop_front();
        }
        self.mean()
    }

    /// The current mean F (dimensionless): over the last `length_m` of track, or over the
    /// track flown so far if shorter; the last sample if no distance has been flown; 0 if
    /// empty.
    pub fn mean(&self) -> f64 {
        let Some(last) = self.samples.back() else {
            return 0.0;
        };
        let first = self.samples[0];
        let span = last.s - first.s;
        if span <= 0.0 {
            return last.f;
        }
        let start = last.s - self.length_m;
        if start <= first.s {
            return (last.cum - first.cum) / span;
        }
        let second = self.samples[1];
        let frac = (start - first.s) / (second.s - first.s);
        let f_start = first.f + (second.f - first.f) * frac;
        let head = 0.5 * (f_start + second.f) * (second.s - start);
        (last.cum - second.cum + head) / self.length_m
    }

    /// The integral of F over the last `length_m` of track divided by `length_m`, the track
    /// not yet flown counting as F = 0 (no evidence of a shear): [`mean`](Self::mean) once
    /// [`is_full`](Self::is_full), less before. A detector's 1-km mean: a few metres of a
    /// turbulent start are not a 1-km mean (the mean so far warned at start-up in gusts).
    pub fn mean_over_length(&self) -> f64 {
        match (self.samples.front(), self.samples.back()) {
            (Some(a), Some(b)) if b.s - a.s < self.length_m => (b.cum - a.cum) / self.length_m,
            (Some(_), Some(_)) => self.mean(),
            _ => 0.0,
        }
    }

    /// Whether at least `length_m` of track has been averaged.
    pub fn is_full(&self) -> bool {
        match (self.samples.front(), self.samples.back()) {
            (Some(a), Some(b)) => b.s - a.s >= self.length_m,
            _ => false,
        }
    }

    /// Track distance covered by the window, m (≤ `length_m`).
    pub fn covered_m(&self) -> f64 {
        match (self.samples.front(), self.samples.back()) {
            (Some(a), Some(b)) => (b.s - a.s).min(self.length_m),
            _ => 0.0,
        }
    }

    /// Number of samples held (for diagnostics).
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Forgets every sample and the last position.
    pub fn reset(&mut self) {
        self.samples.clear();
        self.distance_m = 0.0;
        self.last_position_ned_m = None;
    }
}

/// Hazard level of a 1-km-mean F against [`FFactorThresholds`].
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum FHazard {
    /// Below the warning threshold.
    None,
    /// At or above the warning threshold.
    Warning,
    /// At or above the severe threshold.
    Severe,
}

/// Configurable F̄ thresholds (dimensionless); the defaults are the **assumed** 0.105 / 0.13.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FFactorThresholds {
    /// Warning threshold on the 1-km-mean F.
    pub warning: f64,
    /// Severe-warning threshold on the 1-km-mean F.
    pub severe: f64,
}

impl Default for FFactorThresholds {
    fn default() -> Self {
        Self {
            warning: F_WARNING_THRESHOLD,
            severe: F_SEVERE_THRESHOLD,
        }
    }
}

impl FFactorThresholds {
    /// The hazard level of a mean F `f_mean` (NaN gives [`FHazard::None`]).
    pub fn classify(&self, f_mean: f64) -> FHazard {
        if f_mean >= self.severe {
            FHazard::Severe
        } else if f_mean >= self.warning {
            FHazard::Warning
        } else {
            FHazard::None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::{kt_to_mps, m_to_ft};
    use crate::wind::UniformWind;
    use crate::wind::oseguera_bowles::OsegueraBowles;

    /// `W_N = k·N`: a linear headwind-to-tailwind shear for a northbound aircraft.
    #[derive(Debug)]
    struct LinearShear {
        k_per_s: f64,
    }
    impl WindField for LinearShear {
        fn wind_ned_mps(&self, p: &Vector3<f64>, _t: f64) -> Vector3<f64> {
            Vector3::new(self.k_per_s * p.x, 0.0, 0.0)
        }
    }

    /// `W = d̂·k·s²/2` with `s = p·d̂` (`d̂` horizontal unit): F is linear in `s` for an aircraft
    /// tracking along `d̂` (`Ẇx = k s V_g`, and the air velocity stays along `d̂`).
    #[derive(Debug)]
    struct QuadraticShear {
        k_per_ms: f64,
        dir: Vector3<f64>,
    }
    impl QuadraticShear {
        fn north(k_per_ms: f64) -> Self {
            Self {
                k_per_ms,
                dir: Vector3::x(),
            }
        }
    }
    impl WindField for QuadraticShear {
        fn wind_ned_mps(&self, p: &Vector3<f64>, _t: f64) -> Vector3<f64> {
            let s = p.dot(&self.dir);
            self.dir * (0.5 * self.k_per_ms * s * s)
        }
    }

    #[test]
    fn constant_f_altitude_cost() {
        // §4.1: F = 0.15 for 24 s at 150 kt costs F·V·t ≈ 911 ft.
        let loss_ft = m_to_ft(climb_rate_loss_mps(0.15, kt_to_mps(150.0)) * 24.0);
        assert!((loss_ft - 911.0).abs() < 1.0, "{loss_ft}");
        // F = 0.1 at 150 kt ≈ 25 ft/s.
        assert!((m_to_ft(climb_rate_loss_mps(0.1, kt_to_mps(150.0))) - 25.3).abs() < 0.1);
    }

    #[test]
    fn uniform_wind_and_pure_downdraft() {
        let p = Vector3::new(100.0, 50.0, -300.0);
        let vg = Vector3::new(70.0, 5.0, 3.0);
        let uniform = UniformWind {
            wind_ned_mps: Vector3::new(-12.0, 7.0, 0.0),
        };
        assert_eq!(f_factor_at(&uniform, &p, &vg, 0.0).f, 0.0);
        // w = −5 m/s (down 5) at V = 75 m/s: F = 5/75 = 1/15.
        let down = UniformWind {
            wind_ned_mps: Vector3::new(0.0, 0.0, 5.0),
        };
        let air = Vector3::new(75.0, 0.0, 0.0);
        let s = f_factor(&down, &p, &(air + down.wind_ned_mps), &air, 0.0);
        assert!(
            (s.f - 1.0 / 15.0).abs() < 1e-15 && s.wind_up_mps == -5.0 && s.airspeed_mps == 75.0
        );
        let s2 = f_factor_at(&down, &p, &(air + down.wind_ned_mps), 0.0);
        assert!((s2.f - 1.0 / 15.0).abs() < 1e-15);
        assert!((f_factor_from_components(0.0, -5.0, 75.0) - 1.0 / 15.0).abs() < 1e-15);
    }

    #[test]
    fn linear_shear_gives_gradient_times_ground_speed() {
        // dW_x/dx = 4e-3 1/s, northbound at V_g = 70 m/s: F = 4e-3·70/g (tailwind increasing).
        let k = 4e-3;
        let field = LinearShear { k_per_s: k };
        let vg = Vector3::new(70.0, 0.0, 2.0);
        for n in [-800.0, 0.0, 600.0] {
            let s = f_factor_at(&field, &Vector3::new(n, 10.0, -200.0), &vg, 0.0);
            assert!((s.f - k * 70.0 / G0_MPS2).abs() < 1e-12, "{}", s.f);
            assert!((s.wind_along_track_mps - k * n).abs() < 1e-12);
        }
        // Southbound through the same field: the tailwind component is −W_N and it still
        // increases (W_N decreases along the path): same F.
        let s = f_factor_at(
            &field,
            &Vector3::new(0.0, 0.0, -200.0),
            &Vector3::new(-70.0, 0.0, 0.0),
            0.0,
        );
        assert!((s.f - k * 70.0 / G0_MPS2).abs() < 1e-12);
    }

    #[test]
    fn rate_matches_differencing_along_path() {
        // Independent Ẇx: central time difference of W·x̂ along a straight path through a burst.
        let b = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0);
        let vg = Vector3::new(72.0, 3.0, 3.8);
        for n in [-1500.0, -700.0, 0.0, 400.0, 1300.0] {
            let p = Vector3::new(n, 150.0, -120.0);
            let s = f_factor_at(&b, &p, &vg, 0.0);
            let air = vg - b.wind_ned_mps(&p, 0.0);
            let x = Vector3::new(air.x, air.y, 0.0).normalize();
            let dt = 1e-3;
            let rate = (b.wind_ned_mps(&(p + vg * dt), 0.0) - b.wind_ned_mps(&(p - vg * dt), 0.0))
                .dot(&x)
                / (2.0 * dt);
            let f_ref = rate / G0_MPS2 + b.wind_ned_mps(&p, 0.0).z / air.norm();
            assert!((s.f - f_ref).abs() < 1e-7, "{} vs {f_ref}", s.f);
        }
    }

    #[test]
    fn forward_mean_of_linear_f_is_midpoint_value() {
        let k = 1e-5;
        let field = QuadraticShear::north(k);
        let vg = Vector3::new(75.0, 0.0, 0.0);
        let p0 = Vector3::new(-200.0, 0.0, -150.0);
        let mean = forward_mean_f_factor(&field, &p0, &vg, 0.0, 1000.0);
        let mid = f_factor_at(&field, &Vector3::new(300.0, 0.0, -150.0), &vg, 0.0).f;
        assert!((mid - k * 300.0 * 75.0 / G0_MPS2).abs() < 1e-12);
        assert!((mean - mid).abs() < 1e-12, "{mean} vs {mid}");
        // A diagonal, descending track: 1 km of horizontal track, same midpoint rule.
        let dir = Vector3::new(0.8, 0.6, 0.0);
        let diag = QuadraticShear { k_per_ms: k, dir };
        let vg2 = Vector3::new(60.0, 45.0, 3.9);
        let mean2 = forward_mean_f_factor(&diag, &p0, &vg2, 0.0, 1000.0);
        let mid2 = f_factor_at(&diag, &(p0 + vg2 * (500.0 / 75.0)), &vg2, 0.0).f;
        let s_mid = (p0 + dir * 500.0).dot(&dir);
        assert!((mid2 - k * s_mid * 75.0 / G0_MPS2).abs() < 1e-12);
        assert!((mean2 - mid2).abs() < 1e-12, "{mean2} vs {mid2}");
        // Quadrature converged on a real burst: 20 vs 80 panels.
        let b = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0);
        let p = Vector3::new(-1500.0, 0.0, -150.0);
        let a = forward_mean_f_factor(&b, &p, &vg, 0.0, 1000.0);
        let c = forward_mean_f_factor_with_panels(&b, &p, &vg, 0.0, 1000.0, 80);
        assert!((a - c).abs() < 1e-10 && a > 0.0);
    }

    #[test]
    fn trailing_mean_reproduces_spatial_mean() {
        let vg = Vector3::new(75.0, 0.0, 0.0);
        let dt = 0.01;
        let quad = QuadraticShear::north(1e-5);
        let burst = OsegueraBowles::from_peak_outflow(20.0, 1000.0, 60.0);
        for (field, tol) in [
            (&quad as &dyn WindField, 1e-12),
            (&burst as &dyn WindField, 1e-6),
        ] {
            let mut trail = TrailingMeanF::new(1000.0);
            let mut p = Vector3::new(-2500.0, 30.0, -150.0);
            let mut last = 0.0;
            let mut checked = 0;
            for k in 0..5000 {
                last = trail.push(p, f_factor_at(field, &p, &vg, 0.0).f);
                if k >= 1400 && k % 600 == 0 {
                    assert!(trail.is_full());
                    let fwd = forward_mean_f_factor(
                        field,
                        &(p - Vector3::new(1000.0, 0.0, 0.0)),
                        &vg,
                        0.0,
                        1000.0,
                    );
                    assert!((last - fwd).abs() < tol, "step {k}: {last} vs {fwd}");
                    checked += 1;
                }
                p += vg * dt;
            }
            assert!(checked >= 5 && last.is_finite());
            // Memory bounded by the window (0.75 m spacing → ~1335 samples).
            assert!(
                trail.len() <= (1000.0 / 0.75) as usize + 3,
                "{}",
                trail.len()
            );
        }
    }

    #[test]
    fn trailing_mean_edge_cases() {
        let mut t = TrailingMeanF::new(100.0);
        assert_eq!(t.mean(), 0.0);
        assert!(t.is_empty());
        assert_eq!(t.push_distance(0.0, 0.2), 0.2);
        // Stopped: the sample is updated, nothing accumulates.
        for i in 0..1000 {
            t.push_distance(0.0, 0.3 + 1e-4 * i as f64);
        }
        assert_eq!(t.len(), 1);
        // Partial window: mean over the distance flown so far (linear 0 → 0.5 over 50 m).
        let mut t = TrailingMeanF::new(100.0);
        for i in 0..=50 {
            t.push_distance(if i == 0 { 0.0 } else { 1.0 }, 0.01 * i as f64);
        }
        assert!(!t.is_full() && (t.covered_m() - 50.0).abs() < 1e-12);
        assert!((t.mean() - 0.25).abs() < 1e-12);
        // Full window, linear F over distance s: mean = F(s − 50).
        for i in 51..=400 {
            t.push_distance(1.0, 0.01 * i as f64);
        }
        assert!(t.is_full() && (t.mean() - 0.01 * 350.0).abs() < 1e-10);
        // Window start falling between samples (uneven steps).
        let mut t = TrailingMeanF::new(10.0).with_min_spacing(0.0);
        let mut s = 0.0;
        t.push_distance(0.0, 0.0);
        for step in [3.0, 0.7, 4.1, 2.9, 1.3, 5.5, 0.2, 2.2] {
            s += step;
            t.push_distance(step, 2.0 * s);
        }
        assert!((t.mean() - 2.0 * (s - 5.0)).abs() < 1e-12);
        // Min spacing: tiny steps are merged, the mean of a linear F is still exact.
        let mut t = TrailingMeanF::new(10.0).with_min_spacing(0.5);
        let mut s = 0.0;
        t.push_distance(0.0, 0.0);
        for _ in 0..10_000 {
            s += 0.01;
            t.push_distance(0.01, s);
        }
        assert!(t.len() <= 10 * 2 + 3, "{}", t.len());
        assert!((t.mean() - (s - 5.0)).abs() < 1e-9);
        t.reset();
        assert!(t.is_empty() && t.mean() == 0.0);
        // push(position) uses the horizontal distance only.
        let mut t = TrailingMeanF::new(5.0);
        t.push(Vector3::new(0.0, 0.0, -100.0), 1.0);
        t.push(Vector3::new(3.0, 4.0, -50.0), 3.0);
        assert!(t.is_full() && (t.mean() - 2.0).abs() < 1e-15);
    }

    #[test]
    fn thresholds() {
        let th = FFactorThresholds::default();
        assert_eq!((th.warning, th.severe), (0.105, 0.13));
        assert_eq!(th.classify(0.1), FHazard::None);
        assert_eq!(th.classify(0.105), FHazard::Warning);
        assert_eq!(th.classify(0.2), FHazard::Severe);
        assert_eq!(th.classify(f64::NAN), FHazard::None);
    }
}
