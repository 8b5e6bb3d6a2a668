//! The deterministic MLP policy, exactly as the policy file's ONNX graph computes it.
//!
//! ```text
//! o_n = clip((o − μ) / s, −10, 10)          s = sqrt(var + 1e-8), in f32, stored in the graph
//! h_0 = o_n;  h_{i+1} = tanh(W_i h_i + b_i) (Gemm transB=1, then Tanh)
//! a   = clip(W_out h + b_out, −1, 1)        the canonical action
//! a_phys = a · half + mid                   half = (high − low)/2, mid = (high + low)/2 (f32)
//! ```
//!
//! Every step is done in f32 in the order the graph does it (Sub, Div, Clip, Gemm, Tanh, …,
//! Gemm, Clip, Mul, Add), so [`PolicyNet::forward`] and ONNX Runtime agree to rounding (Gemm
//! summation order and the runtime's tanh are the only differences). Pure: no I/O.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The ε under the square root of the observation normaliser.
pub const OBS_VAR_EPS: f32 = 1e-8;
/// The normalised observation is clipped to ±this.
pub const OBS_CLIP: f32 = 10.0;
/// The number of action channels (throttle, elevator, rudder, aileron).
pub const N_ACTIONS: usize = 4;
/// Metadata keys a policy must carry (besides the generated layouts and versions).
pub const REQUIRED_METADATA: [&str; 3] = ["algorithm", "scenarios", "seed"];
/// Metadata keys the exporter generates from the fields of a [`PolicyNet`]; `metadata` may not
/// set them.
pub const RESERVED_METADATA: [&str; 2] = ["observation_layout", "action_layout"];

/// A policy that cannot be built, exported, read or run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The network is malformed (sizes, non-finite numbers, bounds, metadata).
    #[error("invalid policy: {reason}")]
    Invalid {
        /// What is wrong.
        reason: String,
    },
    /// The bytes are not a policy file this exporter writes.
    #[error("not a shearguard policy file: {reason}")]
    Format {
        /// What is wrong.
        reason: String,
    },
    /// The file's layout does not match what the caller expects.
    #[error("{field}: the policy has {found}, expected {expected}")]
    Layout {
        /// The field (e.g. `observation_layout[3].unit`).
        field: String,
        /// What the caller expects.
        expected: String,
        /// What the file has.
        found: String,
    },
    /// Read or write error.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// An error about one file.
    #[error("{path}: {error}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        error: Box<PolicyError>,
    },
    /// A malformed observation CSV (`shearguard policy eval`).
    #[error("line {line}: {reason}")]
    Csv {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// ONNX Runtime is missing or failed.
    #[error("ONNX Runtime: {reason}")]
    Runtime {
        /// What happened (and, for a missing library, how to install it).
        reason: String,
    },
}

impl PolicyError {
    /// This error, about `path`.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        PolicyError::File {
            path: path.into(),
            error: Box::new(self),
        }
    }

    /// The innermost error (through [`PolicyError::File`]).
    pub fn root(&self) -> &PolicyError {
        match self {
            PolicyError::File { error, .. } => error.root(),
            e => e,
        }
    }
}

fn invalid(reason: impl Into<String>) -> PolicyError {
    PolicyError::Invalid {
        reason: reason.into(),
    }
}

/// A fully connected layer, `y = W x + b` with `W` row-major `[n_out][n_in]` (ONNX Gemm with
/// `transB = 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// Inputs.
    pub n_in: usize,
    /// Outputs.
    pub n_out: usize,
    /// Row-major `[n_out][n_in]`.
    pub weight: Vec<f32>,
    /// `[n_out]`.
    pub bias: Vec<f32>,
}

impl Dense {
    /// `out = W x + b`, summing in input order, then adding the bias (Gemm: `A·Bᵀ + C`).
    #[inline]
    pub fn apply(&self, x: &[f32], out: &mut [f32]) {
        debug_assert_eq!(x.len(), self.n_in);
        debug_assert_eq!(out.len(), self.n_out);
        for (j, o) in out.iter_mut().enumerate() {
            let row = &self.weight[j * self.n_in..(j + 1) * self.n_in];
            let mut acc = 0.0f32;
            for (w, xi) in row.iter().zip(x) {
                acc += w * xi;
            }
            *o = acc + self.bias[j];
        }
    }

    fn validate(&self, what: &str) -> Result<(), PolicyError> {
        if self.n_in == 0 || self.n_out == 0 {
            return Err(invalid(format!(
                "{what}: {}×{} layer is empty",
                self.n_out, self.n_in
            )));
        }
        if self.weight.len() != self.n_in * self.n_out {
            return Err(invalid(format!(
                "{what}: weight has {} numbers, expected {}×{} = {}",
                self.weight.len(),
                self.n_out,
                self.n_in,
                self.n_in * self.n_out
            )));
        }
        if self.bias.len() != self.n_out {
            return Err(invalid(format!(
                "{what}: bias has {} numbers, expected {}",
                self.bias.len(),
                self.n_out
            )));
        }
        if let Some(i) = self.weight.iter().position(|w| !w.is_finite()) {
            return Err(invalid(format!(
                "{what}: weight[{}][{}] is {}",
                i / self.n_in,
                i % self.n_in,
                self.weight[i]
            )));
        }
        if let Some(i) = self.bias.iter().position(|b| !b.is_finite()) {
            return Err(invalid(format!("{what}: bias[{i}] is {}", self.bias[i])));
        }
        Ok(())
    }
}

/// The deterministic (mean-action) MLP policy with its normaliser and action map.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyNet {
    /// Observation layout name (`paper`, `instruments`).
    pub layout: String,
    /// Observation field names, in order.
    pub obs_names: Vec<String>,
    /// Their units (SI), in order.
    pub obs_units: Vec<String>,
    /// Normaliser mean μ.
    pub obs_mean: Vec<f32>,
    /// Normaliser variance (the graph divides by `sqrt(var + 1e-8)`).
    pub obs_var: Vec<f32>,
    /// Hidden layers, each followed by tanh.
    pub hidden: Vec<Dense>,
    /// The output layer: the canonical action before the clip to [−1, 1].
    pub output: Dense,
    /// Physical action at a = −1 (throttle, elevator_rad, rudder_rad, aileron_rad).
    pub action_low: [f32; N_ACTIONS],
    /// Physical action at a = +1.
    pub action_high: [f32; N_ACTIONS],
    /// Provenance: `algorithm`, `scenarios`, `seed` (required), `git_revision`,
    /// `shearguard_version` (default: this build) and anything else; written to the file's
    /// `metadata_props`.
    pub metadata: BTreeMap<String, String>,
}

impl PolicyNet {
    /// Number of observations.
    pub fn n_obs(&self) -> usize {
        self.obs_mean.len()
    }

    /// The normaliser's divisor `sqrt(var + 1e-8)`, computed in f32 (the graph's initializer).
    pub fn obs_std(&self) -> Vec<f32> {
        self.obs_var
            .iter()
            .map(|v| (v + OBS_VAR_EPS).sqrt())
            .collect()
    }

    /// Half the action range `(high − low)/2` (f32; the graph's Mul initializer).
    pub fn action_half_range(&self) -> [f32; N_ACTIONS] {
        std::array::from_fn(|i| (self.action_high[i] - self.action_low[i]) * 0.5)
    }

    /// The action mid-point `(high + low)/2` (f32; the graph's Add initializer).
    pub fn action_mid(&self) -> [f32; N_ACTIONS] {
        std::array::from_fn(|i| (self.action_high[i] + self.action_low[i]) * 0.5)
    }

    /// The action space the file's metadata declares
    /// ([`ActionSpace::of_metadata`](crate::format::obs::ActionSpace::of_metadata): absent is the
    /// surfaces; a guidance policy's pitch centre is the middle of its pitch channel's bounds,
    /// channel 1).
    ///
    /// # Errors
    /// An unknown `action_space` value, as a sentence naming the key and the value.
    pub fn action_space(&self) -> Result<crate::format::obs::ActionSpace, String> {
        crate::format::obs::ActionSpace::of_metadata(
            &self.metadata,
            self.action_low[1],
            self.action_high[1],
        )
    }

    /// The widest layer (scratch size for [`PolicyNet::forward`]).
    fn width(&self) -> usize {
        self.hidden
            .iter()
            .map(|d| d.n_out)
            .chain([self.n_obs(), N_ACTIONS])
            .max()
            .unwrap_or(N_ACTIONS)
    }

    /// The physical action for one observation (length [`PolicyNet::n_obs`]).
    ///
    /// # Panics
    /// If `obs` has the wrong length.
    pub fn forward(&self, obs: &[f32]) -> [f32; N_ACTIONS] {
        let w = self.width();
        let mut a = vec![0.0f32; w];
        let mut b = vec![0.0f32; w];
        self.forward_with(obs, &mut a, &mut b)
    }

    /// [`PolicyNet::forward`] with caller-provided scratch buffers (each ≥ the widest layer).
    fn forward_with(&self, obs: &[f32], a: &mut [f32], b: &mut [f32]) -> [f32; N_ACTIONS] {
        let n = self.n_obs();
        assert_eq!(
            obs.len(),
            n,
            "policy takes {n} observations, got {}",
            obs.len()
        );
        // Sub → Div → Clip (the std exactly as the graph's initializer).
        for i in 0..n {
            let s = (self.obs_var[i] + OBS_VAR_EPS).sqrt();
            a[i] = ((obs[i] - self.obs_mean[i]) / s).clamp(-OBS_CLIP, OBS_CLIP);
        }
        let mut len = n;
        let (mut x, mut y) = (a, b);
        for layer in &self.hidden {
            layer.apply(&x[..len], &mut y[..layer.n_out]);
            for v in &mut y[..layer.n_out] {
                *v = v.tanh();
            }
            len = layer.n_out;
            std::mem::swap(&mut x, &mut y);
        }
        self.output.apply(&x[..len], &mut y[..N_ACTIONS]);
        let half = self.action_half_range();
        let mid = self.action_mid();
        std::array::from_fn(|i| y[i].clamp(-1.0, 1.0) * half[i] + mid[i])
    }

    /// [`PolicyNet::forward`] for `n` observations stored row-major in `obs` (`n × n_obs`).
    ///
    /// # Panics
    /// If `obs.len() != n · n_obs`.
    pub fn forward_batch(&self, obs: &[f32], n: usize) -> Vec<[f32; N_ACTIONS]> {
        let d = self.n_obs();
        assert_eq!(
            obs.len(),
            n * d,
            "batch of {n} × {d} observations needs {} numbers, got {}",
            n * d,
            obs.len()
        );
        let w = self.width();
        let mut a = vec![0.0f32; w];
        let mut b = vec![0.0f32; w];
        obs.chunks_exact(d.max(1))
            .take(n)
            .map(|o| self.forward_with(o, &mut a, &mut b))
            .collect()
    }

    /// Check sizes, finiteness, bounds and metadata.
    ///
    /// # Errors
    /// [`PolicyError::Invalid`] naming the first problem.
    pub fn validate(&self) -> Result<(), PolicyError> {
        if self.layout.trim().is_empty() {
            return Err(invalid("observation layout name is empty"));
        }
        let n = self.n_obs();
        if n == 0 {
            return Err(invalid("no observations"));
        }
        for (what, len) in [
            ("obs_names", self.obs_names.len()),
            ("obs_units", self.obs_units.len()),
            ("obs_var", self.obs_var.len()),
        ] {
            if len != n {
                return Err(invalid(format!(
                    "{what} has {len} entries, obs_mean has {n}"
                )));
            }
        }
        for (i, name) in self.obs_names.iter().enumerate() {
            if name.is_empty() {
                return Err(invalid(format!("obs_names[{i}] is empty")));
            }
            if self.obs_names[..i].contains(name) {
                return Err(invalid(format!("observation `{name}` appears twice")));
            }
        }
        for i in 0..n {
            let (m, v) = (self.obs_mean[i], self.obs_var[i]);
            if !m.is_finite() {
                return Err(invalid(format!(
                    "obs_mean[{i}] ({}) is {m}",
                    self.obs_names[i]
                )));
            }
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(format!(
                    "obs_var[{i}] ({}) is {v}; a variance must be finite and ≥ 0",
                    self.obs_names[i]
                )));
            }
        }
        let mut n_in = n;
        for (k, layer) in self.hidden.iter().enumerate() {
            let what = format!("hidden[{k}]");
            layer.validate(&what)?;
            if layer.n_in != n_in {
                return Err(invalid(format!(
                    "{what} takes {} inputs, the previous layer gives {n_in}",
                    layer.n_in
                )));
            }
            n_in = layer.n_out;
        }
        self.output.validate("output")?;
        if self.output.n_in != n_in || self.output.n_out != N_ACTIONS {
            return Err(invalid(format!(
                "output layer is {}×{}, expected {N_ACTIONS}×{n_in}",
                self.output.n_out, self.output.n_in
            )));
        }
        // A guidance policy's throttle is TOGA alone (low = high): the one fixed channel.
        let guidance = matches!(
            crate::format::obs::ActionSpace::of_metadata(
                &self.metadata,
                self.action_low[1],
                self.action_high[1]
            ),
            Ok(crate::format::obs::ActionSpace::Guidance { .. })
        );
        for i in 0..N_ACTIONS {
            let (lo, hi) = (self.action_low[i], self.action_high[i]);
            let fixed_ok = guidance && i == 0 && lo == hi;
            if !(lo.is_finite() && hi.is_finite() && (lo < hi || fixed_ok)) {
                return Err(invalid(format!(
                    "action {i}: bounds [{lo}, {hi}] must be finite with low < high \
                     (low = high only for a guidance policy's throttle)"
                )));
            }
        }
        for key in REQUIRED_METADATA {
            if !self.metadata.contains_key(key) {
                return Err(invalid(format!("metadata has no `{key}`")));
            }
        }
        for key in RESERVED_METADATA {
            if self.metadata.contains_key(key) {
                return Err(invalid(format!(
                    "metadata may not set `{key}` (it is generated from the layout fields)"
                )));
            }
        }
        Ok(())
    }

    /// A seeded random policy (for tests and the file-format oracle): normaliser μ, var and
    /// weights drawn from `seed`, `hidden` tanh layers. Weights are uniform in ±1/√n_in (the
    /// output layer ±0.5/√n_in, so most actions fall inside the clip).
    pub fn random(spec: &RandomSpec, seed: u64) -> PolicyNet {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = spec.obs_names.len();
        let obs_mean = (0..n).map(|_| rng.random_range(-10.0f32..10.0)).collect();
        let obs_var = (0..n)
            .map(|_| 10f32.powf(rng.random_range(-3.0f32..2.0)))
            .collect();
        let mut dense = |n_in: usize, n_out: usize, scale: f32| {
            let r = scale / (n_in as f32).sqrt();
            Dense {
                n_in,
                n_out,
                weight: (0..n_in * n_out).map(|_| rng.random_range(-r..r)).collect(),
                bias: (0..n_out).map(|_| rng.random_range(-0.1f32..0.1)).collect(),
            }
        };
        let mut n_in = n;
        let mut hidden = Vec::new();
        for &h in &spec.hidden {
            hidden.push(dense(n_in, h, 1.0));
            n_in = h;
        }
        let output = dense(n_in, N_ACTIONS, 0.5);
        let mut metadata = BTreeMap::new();
        metadata.insert("algorithm".into(), "random-init".into());
        metadata.insert("scenarios".into(), String::new());
        metadata.insert("seed".into(), seed.to_string());
        PolicyNet {
            layout: spec.layout.clone(),
            obs_names: spec.obs_names.clone(),
            obs_units: spec.obs_units.clone(),
            obs_mean,
            obs_var,
            hidden,
            output,
            action_low: spec.action_low,
            action_high: spec.action_high,
            metadata,
        }
    }
}

/// A seeded random policy over a built-in observation layout and the given action bounds.
pub fn random_for_layout(
    layout: crate::format::obs::ObsLayout,
    hidden: &[usize],
    action_low: [f32; N_ACTIONS],
    action_high: [f32; N_ACTIONS],
    seed: u64,
) -> PolicyNet {
    PolicyNet::random(
        &RandomSpec {
            layout: layout.name().into(),
            obs_names: layout.fields().iter().map(|f| f.name.into()).collect(),
            obs_units: layout.fields().iter().map(|f| f.unit.into()).collect(),
            hidden: hidden.to_vec(),
            action_low,
            action_high,
        },
        seed,
    )
}

/// What [`PolicyNet::random`] builds.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomSpec {
    /// Observation layout name.
    pub layout: String,
    /// Observation names.
    pub obs_names: Vec<String>,
    /// Observation units.
    pub obs_units: Vec<String>,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Physical action at −1.
    pub action_low: [f32; N_ACTIONS],
    /// Physical action at +1.
    pub action_high: [f32; N_ACTIONS],
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> RandomSpec {
        RandomSpec {
            layout: "test".into(),
            obs_names: (0..5).map(|i| format!("x{i}_m")).collect(),
            obs_units: vec!["m".into(); 5],
            hidden: vec![7, 6],
            action_low: [0.1, -0.4, -0.3, -0.35],
            action_high: [1.0, 0.3, 0.3, 0.35],
        }
    }

    /// The forward pass against a hand-written f64 evaluation of the formulas in the module
    /// docs (independent of the f32 code path).
    #[test]
    fn forward_matches_the_formulas_in_f64() {
        let net = PolicyNet::random(&spec(), 3);
        net.validate().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..200 {
            let obs: Vec<f32> = (0..5).map(|_| rng.random_range(-30.0f32..30.0)).collect();
            let mut h: Vec<f64> = (0..5)
                .map(|i| {
                    let s = (net.obs_var[i] as f64 + 1e-8).sqrt();
                    ((obs[i] as f64 - net.obs_mean[i] as f64) / s).clamp(-10.0, 10.0)
                })
                .collect();
            let dense = |d: &Dense, x: &[f64]| -> Vec<f64> {
                (0..d.n_out)
                    .map(|j| {
                        (0..d.n_in)
                            .map(|k| d.weight[j * d.n_in + k] as f64 * x[k])
                            .sum::<f64>()
                            + d.bias[j] as f64
                    })
                    .collect()
            };
            for d in &net.hidden {
                h = dense(d, &h).into_iter().map(f64::tanh).collect();
            }
            let z = dense(&net.output, &h);
            let got = net.forward(&obs);
            for i in 0..4 {
                let lo = net.action_low[i] as f64;
                let hi = net.action_high[i] as f64;
                let want = lo + (z[i].clamp(-1.0, 1.0) + 1.0) * (hi - lo) / 2.0;
                assert!(
                    (got[i] as f64 - want).abs() < 1e-5,
                    "action {i}: {} vs {want}",
                    got[i]
                );
                assert!(got[i] as f64 >= lo - 1e-6 && got[i] as f64 <= hi + 1e-6);
            }
        }
    }

    #[test]
    fn batch_equals_single() {
        let net = PolicyNet::random(&spec(), 4);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let obs: Vec<f32> = (0..5 * 33)
            .map(|_| rng.random_range(-5.0f32..5.0))
            .collect();
        let batch = net.forward_batch(&obs, 33);
        assert_eq!(batch.len(), 33);
        for (k, a) in batch.iter().enumerate() {
            assert_eq!(*a, net.forward(&obs[k * 5..(k + 1) * 5]));
        }
    }

    #[test]
    fn saturated_outputs_hit_the_bounds() {
        let mut net = PolicyNet::random(&spec(), 5);
        net.output.weight.iter_mut().for_each(|w| *w = 0.0);
        net.output.bias = vec![50.0, -50.0, 50.0, -50.0];
        let a = net.forward(&[0.0; 5]);
        let tol = 1e-6;
        assert!((a[0] - net.action_high[0]).abs() < tol);
        assert!((a[1] - net.action_low[1]).abs() < tol);
        assert!((a[2] - net.action_high[2]).abs() < tol);
        assert!((a[3] - net.action_low[3]).abs() < tol);
    }

    #[test]
    fn validate_names_the_problem() {
        let good = PolicyNet::random(&spec(), 6);
        type Break = Box<dyn Fn(&mut PolicyNet)>;
        let cases: Vec<(Break, &str)> = vec![
            (Box::new(|n| n.obs_var[2] = -1.0), "obs_var[2]"),
            (Box::new(|n| n.obs_mean[1] = f32::NAN), "obs_mean[1]"),
            (
                Box::new(|n| n.obs_units.pop().map(|_| ()).unwrap()),
                "obs_units",
            ),
            (
                Box::new(|n| n.hidden[1].weight[3] = f32::INFINITY),
                "hidden[1]",
            ),
            (Box::new(|n| n.hidden[1].bias.push(0.0)), "hidden[1]: bias"),
            (Box::new(|n| n.output.n_out = 3), "output"),
            (Box::new(|n| n.action_low[2] = 1.0), "action 2"),
            (Box::new(|n| drop(n.metadata.remove("seed"))), "`seed`"),
            (
                Box::new(|n| drop(n.metadata.insert("action_layout".into(), "[]".into()))),
                "`action_layout`",
            ),
            (Box::new(|n| n.obs_names[3] = "x0_m".into()), "x0_m"),
        ];
        for (break_it, needle) in cases {
            let mut n = good.clone();
            break_it(&mut n);
            let e = n.validate().unwrap_err().to_string();
            assert!(e.contains(needle), "`{e}` should name {needle}");
        }
    }

    #[test]
    fn the_action_space_is_the_metadata_s_with_the_pitch_channel_s_centre() {
        use crate::format::obs::{ACTION_SPACE_KEY, ActionSpace};
        let mut n = PolicyNet::random(&spec(), 2);
        assert_eq!(
            n.action_space(),
            Ok(ActionSpace::Surfaces),
            "absent: the surfaces"
        );
        n.metadata
            .insert(ACTION_SPACE_KEY.into(), "surfaces".into());
        assert_eq!(n.action_space(), Ok(ActionSpace::Surfaces));
        // spec()'s pitch channel is [-0.4, 0.3] rad: centre -0.05 rad.
        n.metadata
            .insert(ACTION_SPACE_KEY.into(), "guidance".into());
        match n.action_space() {
            Ok(ActionSpace::Guidance {
                pitch_centre_rad, ..
            }) => {
                assert!((pitch_centre_rad + 0.05).abs() < 1e-7, "{pitch_centre_rad}");
            }
            other => panic!("{other:?}"),
        }
        n.metadata
            .insert(ACTION_SPACE_KEY.into(), "joystick".into());
        let e = n.action_space().unwrap_err();
        assert!(
            e.contains(ACTION_SPACE_KEY) && e.contains("`joystick`"),
            "{e}"
        );
    }

    #[test]
    fn random_is_seeded() {
        assert_eq!(PolicyNet::random(&spec(), 7), PolicyNet::random(&spec(), 7));
        assert_ne!(PolicyNet::random(&spec(), 7), PolicyNet::random(&spec(), 8));
    }
}
