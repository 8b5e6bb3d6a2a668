//! The attitude peaks of [`Metrics`] (|pitch|, |roll|, |heading change|) without the Euler
//! angles of every physics step.
//!
//! The peaks are maxima, so a step whose three angles are surely below the peaks changes
//! nothing. "Surely" is decided from the rotation matrix, without trigonometry: each angle is
//! compared with the step that set its peak through a monotone quantity (|sin θ| for the pitch,
//! the tangent as a ratio of matrix entries for the roll and the heading change), with a relative
//! margin of 10⁻⁶ that is ten thousand times the rounding of both computations (a few 10⁻¹⁶
//! rad), and only while the peak lies in [10⁻⁵, 1.5] rad (away from 0, ±90° and the heading
//! wrap). Every other step computes the angles exactly as before, so the peaks are bit for bit
//! those of `max(peak, |euler_of(q).angle|)` every step (tested against that reference).

use super::Metrics;
use nalgebra::UnitQuaternion;
use std::f64::consts::{PI, TAU};

/// Relative margin on the monotone quantities.
const MARGIN: f64 = 1e-6;
/// The skip is used only while the peak (rad) is in this range.
const PEAK_RANGE_RAD: std::ops::RangeInclusive<f64> = 1e-5..=1.5;

/// The step that set one peak: the peak's bits and its monotone quantity `num / den`.
#[derive(Debug, Clone, Copy, Default)]
struct Reference {
    peak_bits: u64,
    num: f64,
    den: f64,
    valid: bool,
}

impl Reference {
    /// Whether `num / den` (`den` > 0) is surely below this reference and `peak` is still the
    /// peak it set.
    #[inline]
    fn surely_below(&self, peak: f64, num: f64, den: f64) -> bool {
        self.valid
            && self.peak_bits == peak.to_bits()
            && PEAK_RANGE_RAD.contains(&peak)
            && den > 0.0
            && num * self.den < self.num * den * (1.0 - MARGIN)
    }

    fn set(peak: f64, num: f64, den: f64) -> Self {
        Self {
            peak_bits: peak.to_bits(),
            num,
            den,
            valid: den > 0.0 && num.is_finite() && den.is_finite(),
        }
    }
}

/// Tracks the attitude peaks of a flight (see the module documentation).
#[derive(Debug, Clone, Copy)]
pub(crate) struct AttitudePeaks {
    initial_yaw_rad: f64,
    cos_yaw0: f64,
    sin_yaw0: f64,
    pitch: Reference,
    roll: Reference,
    yaw: Reference,
}

impl AttitudePeaks {
    /// A tracker for a flight that started at heading `initial_yaw_rad`.
    pub(crate) fn new(initial_yaw_rad: f64) -> Self {
        Self {
            initial_yaw_rad,
            cos_yaw0: initial_yaw_rad.cos(),
            sin_yaw0: initial_yaw_rad.sin(),
            pitch: Reference::default(),
            roll: Reference::default(),
            yaw: Reference::default(),
        }
    }

    /// Raise the peaks in `m` to the attitude `q`'s |pitch|, |roll| and |heading change|
    /// (identical to doing it from `frames::euler_of(q)`).
    #[inline]
    pub(crate) fn update(&mut self, q: &UnitQuaternion<f64>, m: &mut Metrics) {
        let rot = q.to_rotation_matrix();
        let r = rot.matrix();
        let (r00, r10, r20, r21, r22) = (r[(0, 0)], r[(1, 0)], r[(2, 0)], r[(2, 1)], r[(2, 2)]);
        // The heading's sine and cosine relative to the initial heading (times cos θ > 0).
        let cross = r10 * self.cos_yaw0 - r00 * self.sin_yaw0;
        let dot = r00 * self.cos_yaw0 + r10 * self.sin_yaw0;
        if self
            .pitch
            .surely_below(m.peak_abs_pitch_rad, r20.abs(), 1.0)
            && self.roll.surely_below(m.peak_abs_roll_rad, r21.abs(), r22)
            && self
                .yaw
                .surely_below(m.peak_abs_yaw_change_rad, cross.abs(), dot)
        {
            return;
        }
        // nalgebra's `UnitQuaternion::euler_angles` is this rotation matrix's.
        let (roll, pitch, yaw) = rot.euler_angles();
        m.peak_abs_pitch_rad = m.peak_abs_pitch_rad.max(pitch.abs());
        m.peak_abs_roll_rad = m.peak_abs_roll_rad.max(roll.abs());
        let dyaw = (yaw - self.initial_yaw_rad + PI).rem_euclid(TAU) - PI;
        m.peak_abs_yaw_change_rad = m.peak_abs_yaw_change_rad.max(dyaw.abs());
        if pitch.abs() == m.peak_abs_pitch_rad {
            self.pitch = Reference::set(m.peak_abs_pitch_rad, r20.abs(), 1.0);
        }
        if roll.abs() == m.peak_abs_roll_rad {
            self.roll = Reference::set(m.peak_abs_roll_rad, r21.abs(), r22);
        }
        if dyaw.abs() == m.peak_abs_yaw_change_rad {
            self.yaw = Reference::set(m.peak_abs_yaw_change_rad, cross.abs(), dot);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The reference: every step's Euler angles, as the simulator computed them before.
    fn reference(q: &UnitQuaternion<f64>, yaw0: f64, m: &mut Metrics) {
        let e = frames::euler_of(q);
        m.peak_abs_pitch_rad = m.peak_abs_pitch_rad.max(e.pitch_rad.abs());
        m.peak_abs_roll_rad = m.peak_abs_roll_rad.max(e.roll_rad.abs());
        let dyaw = (e.yaw_rad - yaw0 + PI).rem_euclid(TAU) - PI;
        m.peak_abs_yaw_change_rad = m.peak_abs_yaw_change_rad.max(dyaw.abs());
    }

    fn bits(m: &Metrics) -> [u64; 3] {
        [
            m.peak_abs_pitch_rad.to_bits(),
            m.peak_abs_roll_rad.to_bits(),
            m.peak_abs_yaw_change_rad.to_bits(),
        ]
    }

    /// Random attitude walks (slow and fast, small and large angles, through ±90° pitch and the
    /// heading wrap, with the peaks reset now and then as a caller may): the tracked peaks equal
    /// the every-step reference to the bit after every step.
    #[test]
    fn peaks_equal_the_every_step_euler_angles_bit_for_bit() {
        let mut unchanged = 0usize;
        let mut total = 0usize;
        for seed in 0..40u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let yaw0: f64 = rng.random_range(-PI..PI);
            let rate: f64 = [1e-4, 1e-3, 1e-2, 0.1][seed as usize % 4];
            let mut q = UnitQuaternion::from_euler_angles(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                yaw0,
            );
            let mut tracker = AttitudePeaks::new(yaw0);
            let (mut a, mut b) = (Metrics::new(), Metrics::new());
            let mut w = Vector3::<f64>::zeros();
            for step in 0..3000 {
                // A slowly varying body rate, integrated.
                w += Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) * rate;
                w *= 0.999;
                let dq = UnitQuaternion::from_scaled_axis(w * 0.01);
                q = UnitQuaternion::from_quaternion(q.into_inner() * *dq);
                if step % 1000 == 999 {
                    a = Metrics::new();
                    b = Metrics::new();
                }
                let before = bits(&a);
                tracker.update(&q, &mut a);
                reference(&q, yaw0, &mut b);
                assert_eq!(bits(&a), bits(&b), "seed {seed} step {step}");
                total += 1;
                if bits(&a) == before {
                    unchanged += 1;
                }
            }
        }
        // Not a vacuous equality: the peaks moved, and the walks reached large angles.
        assert!(unchanged < total, "{unchanged} of {total}");
        // An attitude exactly at a peak, then exactly below and above it.
        let mut tracker = AttitudePeaks::new(0.0);
        let (mut a, mut b) = (Metrics::new(), Metrics::new());
        for &(r, p, y) in &[
            (0.1, 0.2, 0.3),
            (0.1, 0.2, 0.3),
            (0.0999999, 0.1999999, 0.2999999),
            (0.1000001, 0.2000001, 0.3000001),
            (-0.2, -0.3, -0.4),
            (3.0, std::f64::consts::FRAC_PI_2, 3.1),
            (0.0, 0.0, 0.0),
        ] {
            let q = UnitQuaternion::from_euler_angles(r, p, y);
            tracker.update(&q, &mut a);
            reference(&q, 0.0, &mut b);
            assert_eq!(bits(&a), bits(&b), "{r} {p} {y}");
        }
    }
}
