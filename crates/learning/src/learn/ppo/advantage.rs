//! Advantages and the meta-gradient (pure functions): GAE, per-feature GAE, the advantage Jacobian, the meta-gradient of the sparse objective, the weighted and directional log-probability gradients.

use super::*;

/// GAE over step-major data (`t·E + e`): terminated steps have no future, truncated steps
/// bootstrap with `final_values` (V of the final observation), the rollout's last step with
/// `last_values` (per environment). Returns (advantages, returns = A + V).
#[allow(clippy::too_many_arguments)]
pub fn gae(
    rewards: &[f64],
    values: &[f32],
    final_values: &[f32],
    last_values: &[f32],
    terminated: &[bool],
    truncated: &[bool],
    e_n: usize,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let t_n = rewards.len() / e_n;
    let mut adv = vec![0.0; t_n * e_n];
    #[allow(clippy::needless_range_loop)] // e indexes the step-major layout, not just last_values
    for e in 0..e_n {
        let mut next_adv = 0.0;
        for t in (0..t_n).rev() {
            let i = t * e_n + e;
            let done = terminated[i] || truncated[i];
            let next_v = if terminated[i] {
                0.0
            } else if truncated[i] {
                f64::from(final_values[i])
            } else if t + 1 == t_n {
                f64::from(last_values[e])
            } else {
                f64::from(values[i + e_n])
            };
            let delta = rewards[i] + gamma * next_v - f64::from(values[i]);
            let carry = if done { 0.0 } else { next_adv };
            next_adv = delta + gamma * lambda * carry;
            adv[i] = next_adv;
        }
    }
    let ret = adv
        .iter()
        .zip(values)
        .map(|(a, &v)| a + f64::from(v))
        .collect();
    (adv, ret)
}

/// The feature-GAE `Ψ_t = s⊙φ_t + γλ(1 − done_t)Ψ_{t+1}` (s: [`FEATURE_SIGNS`]): with the critic
/// held constant, the GAE advantage of the reward `Σ_j s_j η_j φ_j` is `η·Ψ_t + c_t`.
pub fn feature_gae(
    features: &[[f64; N_FEATURES]],
    terminated: &[bool],
    truncated: &[bool],
    e_n: usize,
    gamma_lambda: f64,
) -> Vec<[f64; N_FEATURES]> {
    let t_n = features.len() / e_n;
    let mut psi = vec![[0.0; N_FEATURES]; t_n * e_n];
    for e in 0..e_n {
        let mut next = [0.0; N_FEATURES];
        for t in (0..t_n).rev() {
            let i = t * e_n + e;
            let done = terminated[i] || truncated[i];
            for j in 0..N_FEATURES {
                let carry = if done { 0.0 } else { next[j] };
                next[j] = FEATURE_SIGNS[j] * features[i][j] + gamma_lambda * carry;
            }
            psi[i] = next;
        }
    }
    psi
}

/// `∂Â_t/∂η` of the batch-normalised advantage `Â = (A − m)/s` (unbiased s) when
/// `∂A_t/∂η = scale·Ψ_t`: `[(Ψ'_t − Ψ̄') − Â_t·Cov(A, Ψ')/s]/s` (docs/algorithms.md#ar-ppo-meta-gradient-reward-learning).
pub fn advantage_jacobian(
    adv: &[f64],
    psi: &[[f64; N_FEATURES]],
    scale: f64,
) -> Vec<[f64; N_FEATURES]> {
    let n = adv.len() as f64;
    let m = adv.iter().sum::<f64>() / n;
    let s = (adv.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0)).sqrt() + 1e-8;
    let mut psi_mean = [0.0; N_FEATURES];
    for p in psi {
        for j in 0..N_FEATURES {
            psi_mean[j] += p[j] * scale / n;
        }
    }
    let mut cov = [0.0; N_FEATURES];
    for (a, p) in adv.iter().zip(psi) {
        for j in 0..N_FEATURES {
            cov[j] += (a - m) * (p[j] * scale - psi_mean[j]) / (n - 1.0);
        }
    }
    adv.iter()
        .zip(psi)
        .map(|(a, p)| {
            let ah = (a - m) / s;
            std::array::from_fn(|j| ((p[j] * scale - psi_mean[j]) - ah * cov[j] / s) / s)
        })
        .collect()
}

/// `∇η J = α/N Σ_t c_t ∂Â_t/∂η`.
pub fn meta_gradient(c: &[f64], d_adv: &[[f64; N_FEATURES]], alpha: f64) -> [f64; N_FEATURES] {
    let n = c.len() as f64;
    let mut g = [0.0; N_FEATURES];
    for (ct, da) in c.iter().zip(d_adv) {
        for j in 0..N_FEATURES {
            g[j] += alpha / n * ct * da[j];
        }
    }
    g
}

/// Gradient of `Σ_t w_t log π(a_t|s_t)` with respect to the actor's parameters (the MLP's, then
/// log σ) at `actor`; the batch is split into `threads` fixed parts summed in order.
pub fn weighted_logp_grad(
    shape: &MlpShape,
    actor: &[f32],
    obs: &[f32],
    actions: &[f32],
    w: &[f64],
    threads: usize,
) -> Vec<f32> {
    let n_obs = shape.n_in();
    let n_ap = shape.n_params();
    let n = w.len();
    let parts_r = split_ranges(n, threads.max(1));
    let parts: Vec<Vec<f32>> = std::thread::scope(|sc| {
        let hs: Vec<_> = parts_r
            .iter()
            .map(|r| {
                let r = r.clone();
                sc.spawn(move || {
                    let k = r.len();
                    let mut g = vec![0.0f32; actor.len()];
                    if k == 0 {
                        return g;
                    }
                    let mut ws = Workspace::default();
                    let mu = shape
                        .forward(
                            &actor[..n_ap],
                            &obs[r.start * n_obs..r.end * n_obs],
                            k,
                            &mut ws,
                        )
                        .to_vec();
                    let log_std = &actor[n_ap..];
                    let mut d_mu = vec![0.0f32; k * 4];
                    let mut d_ls = [0.0f64; 4];
                    for (jj, j) in r.clone().enumerate() {
                        for i in 0..4 {
                            let s = f64::from(log_std[i]).exp();
                            let z = (f64::from(actions[j * 4 + i]) - f64::from(mu[jj * 4 + i])) / s;
                            d_mu[jj * 4 + i] = (w[j] * z / s) as f32;
                            d_ls[i] += w[j] * (z * z - 1.0);
                        }
                    }
                    shape.backward(&actor[..n_ap], &mut ws, &d_mu, k, &mut g[..n_ap]);
                    for i in 0..4 {
                        g[n_ap + i] += d_ls[i] as f32;
                    }
                    g
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("gradient thread"))
            .collect()
    });
    sum_parts(parts)
}

/// Exact `c_t = u·∇θ log π_θ(a_t|s_t)` for every sample, by one forward-mode pass; the batch
/// is split into `threads` fixed parts (each row's value does not depend on the split).
pub fn directional_logp(
    shape: &MlpShape,
    actor: &[f32],
    u: &[f32],
    obs: &[f32],
    actions: &[f32],
    threads: usize,
) -> Vec<f64> {
    let n_ap = shape.n_params();
    let n_obs = shape.n_in();
    let n = actions.len() / 4;
    let ls = &actor[n_ap..];
    let dls = &u[n_ap..];
    let parts: Vec<Vec<f64>> = std::thread::scope(|sc| {
        let hs: Vec<_> = split_ranges(n, threads.max(1))
            .into_iter()
            .map(|r| {
                sc.spawn(move || {
                    let k = r.len();
                    if k == 0 {
                        return Vec::new();
                    }
                    let (mu, dmu) = shape.jvp(
                        &actor[..n_ap],
                        &u[..n_ap],
                        &obs[r.start * n_obs..r.end * n_obs],
                        k,
                    );
                    (0..k)
                        .map(|tt| {
                            let t = r.start + tt;
                            let mut c = 0.0;
                            for i in 0..4 {
                                let s = f64::from(ls[i]).exp();
                                let z = (f64::from(actions[t * 4 + i]) - mu[tt * 4 + i]) / s;
                                c += z / s * dmu[tt * 4 + i] + (z * z - 1.0) * f64::from(dls[i]);
                            }
                            c
                        })
                        .collect()
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("meta-gradient thread"))
            .collect()
    });
    parts.concat()
}

/// One thread's share of a minibatch: actor, critic and meta-critic gradients, and the loss
/// statistics (policy loss, value loss, approx. KL, clipped count).
pub(super) type GradParts = (Vec<f32>, Vec<f32>, Vec<f32>, [f64; 4]);

pub(super) fn split_ranges(n: usize, parts: usize) -> Vec<std::ops::Range<usize>> {
    let per = n.div_ceil(parts.max(1));
    (0..parts)
        .map(|i| (i * per).min(n)..((i + 1) * per).min(n))
        .collect()
}

pub(super) fn add_into(a: &mut [f32], b: &[f32]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += y;
    }
}

pub(super) fn sum_parts(parts: Vec<Vec<f32>>) -> Vec<f32> {
    let mut it = parts.into_iter();
    let mut acc = it.next().unwrap_or_default();
    for p in it {
        add_into(&mut acc, &p);
    }
    acc
}

/// `(x − mean)/(std + 1e-8)` with the unbiased std (torch's, as CleanRL).
pub fn normalized(x: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    if x.len() < 2 {
        return x.iter().map(|_| 0.0).collect();
    }
    let m = x.iter().sum::<f64>() / n;
    let s = (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt();
    x.iter().map(|v| (v - m) / (s + 1e-8)).collect()
}

pub(super) fn explained_variance(values: &[f32], returns: &[f64]) -> f64 {
    let n = returns.len() as f64;
    let mr = returns.iter().sum::<f64>() / n;
    let var_r = returns.iter().map(|r| (r - mr).powi(2)).sum::<f64>() / n;
    let diff: Vec<f64> = returns
        .iter()
        .zip(values)
        .map(|(r, &v)| r - f64::from(v))
        .collect();
    let md = diff.iter().sum::<f64>() / n;
    let var_d = diff.iter().map(|d| (d - md).powi(2)).sum::<f64>() / n;
    if var_r == 0.0 {
        f64::NAN
    } else {
        1.0 - var_d / var_r
    }
}
