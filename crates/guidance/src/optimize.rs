//! A seeded, deterministic, derivative-free optimizer: CMA-ES over a box.
//!
//! [`maximize`] (and [`minimize`]) run the covariance-matrix-adaptation evolution strategy of
//! Hansen (*The CMA Evolution Strategy: A Tutorial*, arXiv:1604.00772, the default parameters of
//! its Table 1) with
//!
//! * **box bounds by a periodic reflection.** The search runs in normalised coordinates
//!   `u = (x − lower)/(upper − lower)`; a sample `u` is evaluated at the reflection of `u` into
//!   `[0, 1]` (a triangle wave, linear inside the box), and the update uses the unreflected `u`
//!   (the genotype/phenotype split of pycma's `BoundTransform`). Every evaluated point lies in
//!   the box, the objective is never called outside it, and no penalty scale is needed;
//! * **an explicit evaluation budget.** Whole generations are evaluated while they fit in the
//!   budget; the start point counts as one evaluation. `evaluations ≤ budget` always;
//! * **restarts.** When a run converges (step size below `tol_x`, or the best values of the last
//!   `10 + ⌈30 n/λ⌉` generations within `tol_fun`) with budget left, it restarts from the best
//!   point found with the initial step size and twice the population (IPOP-style, but from the
//!   incumbent rather than a random point, so it refines), at most `max_restarts` times;
//! * **determinism.** One `ChaCha8` stream seeded with `seed` draws every sample in a fixed
//!   order; a generation's candidates are then evaluated in parallel on `threads` scoped threads
//!   (`std::thread::scope`), each writing its own slots, and ranked by (value, index). The result
//!   is bit-identical for a given seed whatever the thread count or timing. The objective must be
//!   a pure function of its argument for this to hold.
//!
//! `NaN` objective values rank as the worst possible value. The best point ever evaluated is
//! returned (not the final mean).

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

/// Options of [`maximize`] / [`minimize`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimizeOptions {
    /// Maximum number of objective evaluations (≥ 1; the start point is one of them).
    pub budget: usize,
    /// Seed of the sample stream.
    pub seed: u64,
    /// Initial step size as a fraction of each box side (e.g. 0.3).
    pub sigma0: f64,
    /// Population size λ of the first run; `None` is the default `4 + ⌊3 ln n⌋`.
    pub population: Option<usize>,
    /// Maximum number of restarts after convergence (each doubles λ).
    pub max_restarts: usize,
    /// Stop a run when `σ·√(max eigenvalue of C)` (normalised coordinates) falls below this.
    pub tol_x: f64,
    /// Stop a run when the best values of recent generations span less than this.
    pub tol_fun: f64,
    /// Threads evaluating a generation; 0 = `std::thread::available_parallelism()`.
    pub threads: usize,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        Self {
            budget: 10_000,
            seed: 1,
            sigma0: 0.3,
            population: None,
            max_restarts: 4,
            tol_x: 1e-11,
            tol_fun: 1e-11,
            threads: 0,
        }
    }
}

/// Why the optimizer stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The evaluation budget has no room for another generation.
    Budget,
    /// The last run converged and no restarts were left.
    Converged,
}

/// The result of [`maximize`] / [`minimize`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimizeResult {
    /// The best point evaluated (inside the box).
    pub x: Vec<f64>,
    /// Its objective value.
    pub value: f64,
    /// Objective evaluations used (≤ budget).
    pub evaluations: usize,
    /// Generations over all runs.
    pub generations: usize,
    /// Restarts performed.
    pub restarts: usize,
    /// Why it stopped.
    pub stop: StopReason,
    /// The best value so far after the start point and after each generation.
    pub history: Vec<f64>,
}

/// An invalid call of [`maximize`] / [`minimize`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptimizeError {
    /// `x0`, `lower` and `upper` differ in length, or are empty.
    #[error("dimension mismatch: x0 has {x0}, lower {lower}, upper {upper} components")]
    Dimension {
        /// `x0.len()`.
        x0: usize,
        /// `lower.len()`.
        lower: usize,
        /// `upper.len()`.
        upper: usize,
    },
    /// A bound is not finite, `lower > upper`, or `x0` is outside the box.
    #[error("component {index}: need finite lower ≤ x0 ≤ upper, got {lower} ≤ {x0} ≤ {upper}")]
    Bounds {
        /// The component.
        index: usize,
        /// Its lower bound.
        lower: f64,
        /// Its start value.
        x0: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// An option is out of range.
    #[error("option `{0}` is out of range")]
    Option(&'static str),
}

/// Maximize `f` over the box `[lower, upper]` from `x0` (see the module docs).
///
/// # Errors
/// [`OptimizeError`] for mismatched dimensions, invalid bounds or options.
pub fn maximize<F>(
    f: F,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    opts: &OptimizeOptions,
) -> Result<OptimizeResult, OptimizeError>
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    let mut r = minimize(|x| -f(x), x0, lower, upper, opts)?;
    r.value = -r.value;
    for v in &mut r.history {
        *v = -*v;
    }
    Ok(r)
}

/// Minimize `f` over the box `[lower, upper]` from `x0` (see the module docs).
///
/// # Errors
/// [`OptimizeError`] for mismatched dimensions, invalid bounds or options.
pub fn minimize<F>(
    f: F,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    opts: &OptimizeOptions,
) -> Result<OptimizeResult, OptimizeError>
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    let n = x0.len();
    if n == 0 || lower.len() != n || upper.len() != n {
        return Err(OptimizeError::Dimension {
            x0: n,
            lower: lower.len(),
            upper: upper.len(),
        });
    }
    for i in 0..n {
        let ok = lower[i].is_finite()
            && upper[i].is_finite()
            && x0[i].is_finite()
            && lower[i] <= x0[i]
            && x0[i] <= upper[i];
        if !ok {
            return Err(OptimizeError::Bounds {
                index: i,
                lower: lower[i],
                x0: x0[i],
                upper: upper[i],
            });
        }
    }
    if opts.budget == 0 {
        return Err(OptimizeError::Option("budget"));
    }
    if !(opts.sigma0.is_finite() && opts.sigma0 > 0.0) {
        return Err(OptimizeError::Option("sigma0"));
    }
    if opts.population.is_some_and(|p| p < 2) {
        return Err(OptimizeError::Option("population"));
    }
    if !(opts.tol_x >= 0.0 && opts.tol_fun >= 0.0) {
        return Err(OptimizeError::Option("tol_x/tol_fun"));
    }
    let threads = if opts.threads == 0 {
        std::thread::available_parallelism().map_or(1, |t| t.get())
    } else {
        opts.threads
    };

    let width: Vec<f64> = (0..n).map(|i| upper[i] - lower[i]).collect();
    let to_x = |u: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| (lower[i] + width[i] * reflect(u[i])).clamp(lower[i], upper[i]))
            .collect()
    };
    let rank_value = |v: f64| if v.is_nan() { f64::INFINITY } else { v };

    let u0: Vec<f64> = (0..n)
        .map(|i| {
            if width[i] > 0.0 {
                (x0[i] - lower[i]) / width[i]
            } else {
                0.0
            }
        })
        .collect();
    let mut best_x = to_x(&u0);
    let mut best_value = rank_value(f(&best_x));
    let mut best_u = u0;
    let mut evaluations = 1usize;
    let mut history = vec![best_value];
    let mut generations = 0usize;
    let mut restarts = 0usize;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);

    let lambda0 = opts
        .population
        .unwrap_or(4 + (3.0 * (n as f64).ln()).floor() as usize);
    let mut lambda = lambda0;
    let stop = loop {
        if evaluations + lambda > opts.budget {
            break StopReason::Budget;
        }
        let mut es = Cmaes::new(&best_u, opts.sigma0, lambda);
        let mut recent: Vec<f64> = Vec::new();
        let window = 10 + (30.0 * n as f64 / lambda as f64).ceil() as usize;
        let converged = loop {
            if evaluations + lambda > opts.budget {
                break false;
            }
            let us = es.sample(&mut rng);
            let xs: Vec<Vec<f64>> = us.iter().map(|u| to_x(u)).collect();
            let values: Vec<f64> = evaluate_all(&f, &xs, threads)
                .into_iter()
                .map(rank_value)
                .collect();
            evaluations += lambda;
            generations += 1;
            let mut order: Vec<usize> = (0..lambda).collect();
            order.sort_by(|&a, &b| values[a].total_cmp(&values[b]).then(a.cmp(&b)));
            let gen_best = order[0];
            if values[gen_best] < best_value {
                best_value = values[gen_best];
                best_x.clone_from(&xs[gen_best]);
                best_u = us[gen_best].iter().map(|&u| reflect(u)).collect();
            }
            history.push(best_value);
            es.update(&us, &order);
            recent.push(values[gen_best]);
            if recent.len() > window {
                recent.remove(0);
            }
            let spread = recent.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - recent.iter().copied().fold(f64::INFINITY, f64::min);
            if es.step_scale() < opts.tol_x
                || (recent.len() == window && spread <= opts.tol_fun)
                || !es.is_healthy()
            {
                break true;
            }
        };
        if !converged {
            break StopReason::Budget;
        }
        if restarts >= opts.max_restarts {
            break StopReason::Converged;
        }
        restarts += 1;
        lambda *= 2;
    };
    Ok(OptimizeResult {
        x: best_x,
        value: best_value,
        evaluations,
        generations,
        restarts,
        stop,
        history,
    })
}

/// Reflect `u` into `[0, 1]` periodically (triangle wave of period 2).
fn reflect(u: f64) -> f64 {
    let r = u.rem_euclid(2.0);
    if r > 1.0 { 2.0 - r } else { r }
}

/// Evaluate `f` at every point, in parallel on up to `threads` scoped threads; the result is in
/// the order of `xs` whatever the thread timing.
fn evaluate_all<F>(f: &F, xs: &[Vec<f64>], threads: usize) -> Vec<f64>
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    let mut out = vec![0.0; xs.len()];
    let threads = threads.clamp(1, xs.len().max(1));
    if threads == 1 {
        for (o, x) in out.iter_mut().zip(xs) {
            *o = f(x);
        }
        return out;
    }
    let chunk = xs.len().div_ceil(threads);
    std::thread::scope(|s| {
        for (outs, ins) in out.chunks_mut(chunk).zip(xs.chunks(chunk)) {
            s.spawn(move || {
                for (o, x) in outs.iter_mut().zip(ins) {
                    *o = f(x);
                }
            });
        }
    });
    out
}

/// One CMA-ES run's state (minimization, normalised coordinates).
struct Cmaes {
    n: usize,
    lambda: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    cov: DMatrix<f64>,
    /// Eigenvectors of `cov` (columns).
    basis: DMatrix<f64>,
    /// Square roots of the eigenvalues of `cov`.
    scales: DVector<f64>,
    p_sigma: DVector<f64>,
    p_c: DVector<f64>,
    generation: usize,
    eigen_generation: usize,
}

impl Cmaes {
    fn new(mean: &[f64], sigma: f64, lambda: usize) -> Self {
        let n = mean.len();
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Self {
            n,
            lambda,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            mean: DVector::from_column_slice(mean),
            sigma,
            cov: DMatrix::identity(n, n),
            basis: DMatrix::identity(n, n),
            scales: DVector::from_element(n, 1.0),
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            generation: 0,
            eigen_generation: 0,
        }
    }

    /// λ samples `m + σ B D z`, `z ~ N(0, I)`, drawn in a fixed order from `rng`.
    fn sample(&self, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
        (0..self.lambda)
            .map(|_| {
                let z = DVector::from_fn(self.n, |_, _| StandardNormal.sample(rng));
                let y = &self.basis * z.component_mul(&self.scales);
                (&self.mean + y * self.sigma).as_slice().to_vec()
            })
            .collect()
    }

    /// The update from the samples `us` ranked best first by `order`.
    fn update(&mut self, us: &[Vec<f64>], order: &[usize]) {
        let n = self.n;
        let old_mean = self.mean.clone();
        let ys: Vec<DVector<f64>> = order[..self.weights.len()]
            .iter()
            .map(|&k| (DVector::from_column_slice(&us[k]) - &old_mean) / self.sigma)
            .collect();
        let mut y_w = DVector::zeros(n);
        for (w, y) in self.weights.iter().zip(&ys) {
            y_w += y * *w;
        }
        self.mean = &old_mean + &y_w * self.sigma;

        // C^{-1/2} y_w = B D^{-1} Bᵀ y_w.
        let inv_sqrt_y = &self.basis * (self.basis.transpose() * &y_w).component_div(&self.scales);
        self.p_sigma = &self.p_sigma * (1.0 - self.c_sigma)
            + inv_sqrt_y * (self.c_sigma * (2.0 - self.c_sigma) * self.mu_eff).sqrt();
        self.generation += 1;
        let norm_ps = self.p_sigma.norm();
        let denom = (1.0 - (1.0 - self.c_sigma).powi(2 * self.generation as i32)).sqrt();
        let h_sigma = if norm_ps / denom < (1.4 + 2.0 / (n as f64 + 1.0)) * self.chi_n {
            1.0
        } else {
            0.0
        };
        self.p_c = &self.p_c * (1.0 - self.c_c)
            + &y_w * (h_sigma * (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt());
        let delta_h = (1.0 - h_sigma) * self.c_c * (2.0 - self.c_c);
        let mut cov = &self.cov * (1.0 - self.c_1 - self.c_mu + self.c_1 * delta_h)
            + (&self.p_c * self.p_c.transpose()) * self.c_1;
        for (w, y) in self.weights.iter().zip(&ys) {
            cov += (y * y.transpose()) * (self.c_mu * w);
        }
        // Keep it exactly symmetric.
        self.cov = (&cov + cov.transpose()) * 0.5;
        self.sigma *= ((self.c_sigma / self.d_sigma) * (norm_ps / self.chi_n - 1.0)).exp();

        // Eigendecomposition every ~1/(10 n (c1 + cμ)) generations (lazy update).
        let gap = (1.0 / ((self.c_1 + self.c_mu) * n as f64 * 10.0)).max(1.0) as usize;
        if self.generation - self.eigen_generation >= gap {
            self.eigen_generation = self.generation;
            self.decompose();
        }
    }

    fn decompose(&mut self) {
        let eig = SymmetricEigen::new(self.cov.clone());
        let max_ev = eig.eigenvalues.max().max(f64::MIN_POSITIVE);
        self.scales = eig.eigenvalues.map(|v| v.max(max_ev * 1e-20).sqrt());
        self.basis = eig.eigenvectors;
    }

    /// `σ √(max eigenvalue of C)`: the largest sample spread, normalised coordinates.
    fn step_scale(&self) -> f64 {
        self.sigma * self.scales.max()
    }

    /// False if the state went non-finite or the step size exploded.
    fn is_healthy(&self) -> bool {
        self.sigma.is_finite()
            && self.step_scale() < 1e6
            && self.mean.iter().all(|m| m.is_finite())
            && self.scales.iter().all(|s| s.is_finite() && *s > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shifted_sphere(x: &[f64]) -> f64 {
        x.iter()
            .enumerate()
            .map(|(i, v)| (v - 0.5 - 0.1 * i as f64).powi(2))
            .sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum()
    }

    #[test]
    fn sphere_5d_to_1e_10() {
        let n = 5;
        let opts = OptimizeOptions {
            budget: 4000,
            seed: 7,
            ..OptimizeOptions::default()
        };
        let r = minimize(
            shifted_sphere,
            &vec![-3.0; n],
            &vec![-5.0; n],
            &vec![5.0; n],
            &opts,
        )
        .unwrap();
        assert!(r.value < 1e-10, "sphere value {}", r.value);
        for (i, x) in r.x.iter().enumerate() {
            assert!((x - 0.5 - 0.1 * i as f64).abs() < 1e-5, "x[{i}] = {x}");
        }
        assert!(r.evaluations <= opts.budget);
    }

    #[test]
    fn rosenbrock_5d_to_1e_8() {
        let n = 5;
        let opts = OptimizeOptions {
            budget: 20_000,
            seed: 3,
            sigma0: 0.2,
            ..OptimizeOptions::default()
        };
        let r = minimize(
            rosenbrock,
            &vec![0.0; n],
            &vec![-2.0; n],
            &vec![2.0; n],
            &opts,
        )
        .unwrap();
        assert!(r.value < 1e-8, "rosenbrock value {}", r.value);
        for x in &r.x {
            assert!((x - 1.0).abs() < 1e-3, "x = {:?}", r.x);
        }
        assert!(r.evaluations <= opts.budget);
    }

    #[test]
    fn optimum_on_the_bound_is_reached() {
        // max of -(x - 2)² on [-1, 1]² is at x = 1 (the upper bound).
        let f = |x: &[f64]| -x.iter().map(|v| (v - 2.0).powi(2)).sum::<f64>();
        let r = maximize(
            f,
            &[0.0, 0.0],
            &[-1.0, -1.0],
            &[1.0, 1.0],
            &OptimizeOptions {
                budget: 2000,
                ..OptimizeOptions::default()
            },
        )
        .unwrap();
        assert!((r.value + 2.0).abs() < 1e-9, "{}", r.value);
        assert!(r.x.iter().all(|&x| (-1.0..=1.0).contains(&x)));
    }

    #[test]
    fn same_seed_same_bits_any_thread_count() {
        let n = 6;
        let run = |seed, threads| {
            minimize(
                rosenbrock,
                &vec![0.3; n],
                &vec![-2.0; n],
                &vec![2.0; n],
                &OptimizeOptions {
                    budget: 3000,
                    seed,
                    threads,
                    ..OptimizeOptions::default()
                },
            )
            .unwrap()
        };
        let a = run(11, 1);
        let b = run(11, 2);
        let c = run(11, 5);
        assert_eq!(a, b);
        assert_eq!(a, c);
        let bits = |r: &OptimizeResult| r.x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(a.value.to_bits(), c.value.to_bits());
        let d = run(12, 2);
        assert_ne!(bits(&a), bits(&d), "a different seed should differ");
    }

    #[test]
    fn budget_is_respected_and_nan_is_worst() {
        let f = |x: &[f64]| {
            if x[0] > 0.5 {
                f64::NAN
            } else {
                -(x[0] - 0.2).powi(2)
            }
        };
        let r = maximize(
            f,
            &[0.0],
            &[0.0],
            &[1.0],
            &OptimizeOptions {
                budget: 37,
                ..OptimizeOptions::default()
            },
        )
        .unwrap();
        assert!(r.evaluations <= 37);
        assert!(r.value.is_finite() && r.x[0] <= 0.5);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let f = |_: &[f64]| 0.0;
        let o = OptimizeOptions::default();
        assert!(matches!(
            minimize(f, &[0.0], &[0.0, 0.0], &[1.0], &o),
            Err(OptimizeError::Dimension { .. })
        ));
        assert!(matches!(
            minimize(f, &[2.0], &[0.0], &[1.0], &o),
            Err(OptimizeError::Bounds { index: 0, .. })
        ));
        let zero_budget = OptimizeOptions {
            budget: 0,
            ..OptimizeOptions::default()
        };
        assert!(matches!(
            minimize(f, &[0.5], &[0.0], &[1.0], &zero_budget),
            Err(OptimizeError::Option("budget"))
        ));
    }
}
