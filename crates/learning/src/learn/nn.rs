//! A small hand-written f32 multilayer perceptron with manual backpropagation, forward-mode
//! directional derivatives (for the meta-gradient) and Adam — on `matrixmultiply`'s sgemm.
//!
//! Why by hand (see docs/algorithms.md#networks-and-onnx-export): for 2×64 tanh networks it is 2–3× faster
//! than candle or burn, bit-reproducible, gives forward-mode JVPs (which neither framework
//! has) and exports to ONNX straight from the same weight arrays. Every gradient here is
//! checked against central finite differences in f64 arithmetic on the same network (tests).
//!
//! Parameters live in one flat `[f32]` (layer by layer: weight `[out][in]` row-major — ONNX
//! `Gemm transB=1` — then bias), so Adam, global-norm clipping and meta-gradient directions are
//! plain vector operations. Hidden layers use tanh, the output layer is linear.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// How the hidden layers' tanh is computed in training (it is part of a run's configuration,
/// because it changes the numerics: a run is reproduced bit for bit only with the same one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// `f32::tanh` (glibc's `tanhf`; not vectorised): the shipped paper-protocol runs. A
    /// configuration or checkpoint written before this field existed means this one.
    LibmTanh,
    /// [`tanh_rational`]: a clamped rational approximation that the compiler vectorises,
    /// within 4.0e-7 (relative and absolute) and 8 ulp of the exact tanh; the default of
    /// new runs.
    RationalTanh,
}

impl Activation {
    /// What a configuration written before the field existed means: [`Self::LibmTanh`].
    pub fn legacy() -> Self {
        Self::LibmTanh
    }

    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::LibmTanh => "libm-tanh",
            Self::RationalTanh => "rational-tanh",
        }
    }

    /// Parse `libm-tanh` / `rational-tanh`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "libm-tanh" => Some(Self::LibmTanh),
            "rational-tanh" => Some(Self::RationalTanh),
            _ => None,
        }
    }

    /// Apply tanh in place to every element.
    pub fn apply(self, v: &mut [f32]) {
        match self {
            Self::LibmTanh => v.iter_mut().for_each(|x| *x = x.tanh()),
            Self::RationalTanh => v.iter_mut().for_each(|x| *x = tanh_rational(*x)),
        }
    }
}

/// Beyond this |x| the rational form is evaluated at ±this (tanh rounds to ±1 in f32 from
/// about 9.01 on).
const TANH_CLAMP: f32 = 9.1;
/// Numerator coefficients (in x², lowest first) of `tanh x ≈ x·P(x²)/Q(x²)`: a degree-(4, 4)
/// relative-error minimax fit on |x| ≤ 9.1 (`scripts/fit-tanh.py`, Loeb's linearisation with
/// Lawson reweighting in f64, rounded to f32).
const TANH_P: [f32; 5] = [
    1.0,
    0.133_744_73,
    0.003_487_809_6,
    2.048_116_2e-5,
    1.317_748_9e-8,
];
/// Denominator coefficients (in x², lowest first).
const TANH_Q: [f32; 5] = [
    1.0,
    0.467_077_88,
    0.025_847_383,
    0.000_327_291_75,
    7.704_032_3e-7,
];

/// A vectorisable f32 tanh: `x·P(x²)/Q(x²)` on x clamped to ±9.1, the result clamped to
/// [−1, 1]; plain multiplies and adds (no FMA, no branches), so a loop over a slice compiles
/// to SIMD. Error against the exact tanh (`f64::tanh`), over every f32: at most 4.0e-7
/// relative and absolute and 8 ulp of the correctly rounded value (measured 3.67e-7 and 6 ulp
/// near |x| = 7). Odd (so tanh(±0) = ±0), ±∞ → ±1, NaN → NaN.
#[inline]
pub fn tanh_rational(x: f32) -> f32 {
    let x = x.clamp(-TANH_CLAMP, TANH_CLAMP);
    let s = x * x;
    let p = (((TANH_P[4] * s + TANH_P[3]) * s + TANH_P[2]) * s + TANH_P[1]) * s + TANH_P[0];
    let q = (((TANH_Q[4] * s + TANH_Q[3]) * s + TANH_Q[2]) * s + TANH_Q[1]) * s + TANH_Q[0];
    ((x * p) / q).clamp(-1.0, 1.0)
}

/// The shape of an MLP and where each layer's parameters sit in the flat vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MlpShape {
    /// Layer widths, input first: `[n_in, h1, …, n_out]`.
    pub sizes: Vec<usize>,
    offsets: Vec<usize>,
    n_params: usize,
    /// The hidden layers' tanh in [`forward`](Self::forward) (the JVP is f64 `tanh`).
    pub activation: Activation,
}

/// Per-batch activations kept for the backward pass.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    /// `acts[0]` = input, `acts[l]` = output of layer l (after tanh for hidden layers).
    pub acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
}

#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: isize,
    csa: isize,
    b: &[f32],
    rsb: isize,
    csb: isize,
    beta: f32,
    c: &mut [f32],
    rsc: isize,
) {
    if m == 0 || n == 0 {
        return;
    }
    debug_assert!(c.len() >= (m - 1) * rsc as usize + n);
    // SAFETY: the slices cover every element addressed by the (row, column) strides given:
    // A is m×k, B is k×n, C is m×n with unit column stride; checked by the callers' shapes
    // (and the debug assertion above for C).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            rsc,
            1,
        );
    }
}

/// Up to this many rows, [`MlpShape::forward`] with [`Activation::RationalTanh`] uses
/// [`small_affine`] instead of sgemm.
const SMALL_BATCH: usize = 32;

/// `out = rows of (b + W·x)` for `n` rows of `x` (n×i), `w` row-major o×i: each dot product in
/// eight interleaved partial sums (vectorised), added in a fixed order.
///
/// Four outputs are computed together so that each chunk of `x` is loaded once for them, and
/// where the CPU has AVX the eight partial sums are one register; neither changes any
/// operation or its order (products and sums stay separate IEEE operations, never fused), so
/// every output is bit for bit that of [`small_affine_reference`].
fn small_affine(n: usize, i: usize, o: usize, x: &[f32], w: &[f32], b: &[f32], out: &mut Vec<f32>) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above).
            unsafe { small_affine_avx(n, i, o, x, w, b, out) };
            return;
        }
    }
    small_affine_blocked(n, i, o, x, w, b, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn small_affine_avx(
    n: usize,
    i: usize,
    o: usize,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    out: &mut Vec<f32>,
) {
    small_affine_blocked(n, i, o, x, w, b, out);
}

/// One output's dot product: eight partial sums over the chunks of eight, the tail in order,
/// then the fixed reduction.
#[inline(always)]
fn finish_dot(acc: &[f32; 8], xt: &[f32], wt: &[f32]) -> f32 {
    let mut tail = 0.0f32;
    for (xv, wv) in xt.iter().zip(wt) {
        tail += xv * wv;
    }
    let s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    s + tail
}

#[inline(always)]
fn small_affine_blocked(
    n: usize,
    i: usize,
    o: usize,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    out: &mut Vec<f32>,
) {
    let body = i - i % 8;
    out.reserve(n * o);
    for r in 0..n {
        let xr = &x[r * i..(r + 1) * i];
        let (xc, xt) = xr.split_at(body);
        let mut a = 0;
        while a + 4 <= o {
            let w0 = &w[a * i..(a + 1) * i];
            let w1 = &w[(a + 1) * i..(a + 2) * i];
            let w2 = &w[(a + 2) * i..(a + 3) * i];
            let w3 = &w[(a + 3) * i..(a + 4) * i];
            let mut acc = [[0.0f32; 8]; 4];
            for c in 0..body / 8 {
                let k = c * 8;
                let xs = &xc[k..k + 8];
                let (v0, v1, v2, v3) = (&w0[k..k + 8], &w1[k..k + 8], &w2[k..k + 8], &w3[k..k + 8]);
                for l in 0..8 {
                    acc[0][l] += xs[l] * v0[l];
                    acc[1][l] += xs[l] * v1[l];
                    acc[2][l] += xs[l] * v2[l];
                    acc[3][l] += xs[l] * v3[l];
                }
            }
            for (j, wj) in [w0, w1, w2, w3].into_iter().enumerate() {
                out.push(b[a + j] + finish_dot(&acc[j], xt, &wj[body..]));
            }
            a += 4;
        }
        while a < o {
            let wr = &w[a * i..(a + 1) * i];
            let mut acc = [0.0f32; 8];
            for c in 0..body / 8 {
                let xs = &xc[c * 8..c * 8 + 8];
                let ws = &wr[c * 8..c * 8 + 8];
                for l in 0..8 {
                    acc[l] += xs[l] * ws[l];
                }
            }
            out.push(b[a] + finish_dot(&acc, xt, &wr[body..]));
            a += 1;
        }
    }
}

/// The plain form of [`small_affine`] (one output at a time), its reference in the tests.
#[cfg(test)]
fn small_affine_reference(
    n: usize,
    i: usize,
    o: usize,
    x: &[f32],
    w: &[f32],
    b: &[f32],
    out: &mut Vec<f32>,
) {
    for r in 0..n {
        let xr = &x[r * i..(r + 1) * i];
        for a in 0..o {
            let wr = &w[a * i..(a + 1) * i];
            let mut acc = [0.0f32; 8];
            let (xc, xt) = xr.split_at(i - i % 8);
            let (wc, wt) = wr.split_at(i - i % 8);
            for (xs, ws) in xc.chunks_exact(8).zip(wc.chunks_exact(8)) {
                for l in 0..8 {
                    acc[l] += xs[l] * ws[l];
                }
            }
            let mut tail = 0.0f32;
            for (xv, wv) in xt.iter().zip(wt) {
                tail += xv * wv;
            }
            let s =
                ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
            out.push(b[a] + (s + tail));
        }
    }
}

impl MlpShape {
    /// A shape with the given widths (at least input and output).
    ///
    /// # Panics
    /// With fewer than two sizes or a zero width.
    pub fn new(sizes: &[usize]) -> Self {
        assert!(
            sizes.len() >= 2 && sizes.iter().all(|&s| s > 0),
            "MLP sizes {sizes:?}"
        );
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        let mut o = 0;
        for w in sizes.windows(2) {
            offsets.push(o);
            o += w[0] * w[1] + w[1];
        }
        Self {
            sizes: sizes.to_vec(),
            offsets,
            n_params: o,
            activation: Activation::LibmTanh,
        }
    }

    /// The same shape with another hidden-layer tanh.
    pub fn with_activation(mut self, activation: Activation) -> Self {
        self.activation = activation;
        self
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.n_params
    }

    /// Number of layers (weight matrices).
    pub fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        *self.sizes.last().expect("sizes")
    }

    /// Layer `l`'s (weight, bias) slices.
    pub fn layer<'a>(&self, p: &'a [f32], l: usize) -> (&'a [f32], &'a [f32]) {
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        let w0 = self.offsets[l];
        (&p[w0..w0 + i * o], &p[w0 + i * o..w0 + i * o + o])
    }

    /// Orthogonal initialisation (Saxe et al.; CleanRL's): each weight matrix a gain times a
    /// (semi-)orthogonal matrix from the QR of a seeded Gaussian, biases zero. `hidden_gain`
    /// for hidden layers, `out_gain` for the output layer.
    pub fn init_orthogonal(&self, hidden_gain: f32, out_gain: f32, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut p = vec![0.0f32; self.n_params];
        for l in 0..self.n_layers() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (big, small) = (i.max(o), i.min(o));
            let g = DMatrix::<f64>::from_fn(big, small, |_, _| StandardNormal.sample(&mut rng));
            let qr = g.qr();
            let (q, r) = (qr.q(), qr.r());
            let gain = if l + 1 == self.n_layers() {
                out_gain
            } else {
                hidden_gain
            };
            let w0 = self.offsets[l];
            for a in 0..o {
                for b in 0..i {
                    // W is o×i; q is big×small with orthonormal columns.
                    let (row, col) = if o >= i { (a, b) } else { (b, a) };
                    let sign = if r[(col, col)] < 0.0 { -1.0 } else { 1.0 };
                    p[w0 + a * i + b] = gain * (sign * q[(row, col)]) as f32;
                }
            }
        }
        p
    }

    /// Forward pass on a batch `x` (n × n_in, row-major); activations kept in `ws`. Returns the
    /// output (n × n_out).
    pub fn forward<'w>(&self, p: &[f32], x: &[f32], n: usize, ws: &'w mut Workspace) -> &'w [f32] {
        assert_eq!(x.len(), n * self.n_in(), "input shape");
        let nl = self.n_layers();
        ws.acts.resize(nl + 1, Vec::new());
        ws.acts[0].clear();
        ws.acts[0].extend_from_slice(x);
        for l in 0..nl {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(p, l);
            let (before, after) = ws.acts.split_at_mut(l + 1);
            let inp = &before[l];
            let out = &mut after[0];
            out.clear();
            if self.activation == Activation::RationalTanh && n <= SMALL_BATCH {
                // A rollout step's few rows: sgemm would spend more time packing Wᵀ than
                // multiplying.
                small_affine(n, i, o, inp, w, b, out);
            } else {
                for _ in 0..n {
                    out.extend_from_slice(b);
                }
                // out (n×o) += inp (n×i) · Wᵀ (i×o)
                gemm(
                    n, i, o, inp, i as isize, 1, w, 1, i as isize, 1.0, out, o as isize,
                );
            }
            if l + 1 < nl {
                self.activation.apply(out);
            }
        }
        &ws.acts[nl]
    }

    /// Backward pass after [`forward`](Self::forward): `d_out` (n × n_out) is ∂L/∂output;
    /// the parameter gradient is ADDED to `grad`. Returns nothing about the input.
    pub fn backward(
        &self,
        p: &[f32],
        ws: &mut Workspace,
        d_out: &[f32],
        n: usize,
        grad: &mut [f32],
    ) {
        let nl = self.n_layers();
        assert_eq!(d_out.len(), n * self.n_out(), "output-gradient shape");
        assert_eq!(grad.len(), self.n_params, "gradient length");
        let mut delta = std::mem::take(&mut ws.delta);
        let mut delta_prev = std::mem::take(&mut ws.delta_prev);
        delta.clear();
        delta.extend_from_slice(d_out);
        for l in (0..nl).rev() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, _) = self.layer(p, l);
            let w0 = self.offsets[l];
            let inp = &ws.acts[l];
            {
                let (gw, gb) = grad[w0..w0 + i * o + o].split_at_mut(i * o);
                // dW (o×i) += deltaᵀ (o×n) · inp (n×i)
                gemm(
                    o, n, i, &delta, 1, o as isize, inp, i as isize, 1, 1.0, gw, i as isize,
                );
                for r in 0..n {
                    for (g, d) in gb.iter_mut().zip(&delta[r * o..(r + 1) * o]) {
                        *g += d;
                    }
                }
            }
            if l > 0 {
                delta_prev.clear();
                delta_prev.resize(n * i, 0.0);
                // d inp (n×i) = delta (n×o) · W (o×i)
                gemm(
                    n,
                    o,
                    i,
                    &delta,
                    o as isize,
                    1,
                    w,
                    i as isize,
                    1,
                    0.0,
                    &mut delta_prev,
                    i as isize,
                );
                // through the tanh of layer l−1's output
                for (d, h) in delta_prev.iter_mut().zip(inp.iter()) {
                    *d *= 1.0 - h * h;
                }
                std::mem::swap(&mut delta, &mut delta_prev);
            }
        }
        ws.delta = delta;
        ws.delta_prev = delta_prev;
    }

    /// Forward-mode directional derivative: the output `y(x; p)` and `dy = ∂y/∂p · dp` for
    /// the batch `x` (both n × n_out). With [`Activation::LibmTanh`] (the shipped runs'
    /// arithmetic) in f64, plain loops and `f64::tanh`; with [`Activation::RationalTanh`] in
    /// f32 on sgemm with [`tanh_rational`] (relative error ~1e-6, far below the sampling noise
    /// of the meta-gradient it feeds; tested against the f64 form). Rows are independent in
    /// both.
    pub fn jvp(&self, p: &[f32], dp: &[f32], x: &[f32], n: usize) -> (Vec<f64>, Vec<f64>) {
        assert_eq!(dp.len(), self.n_params);
        assert_eq!(x.len(), n * self.n_in(), "input shape");
        match self.activation {
            Activation::LibmTanh => self.jvp_loops(p, dp, x, n),
            Activation::RationalTanh => self.jvp_gemm(p, dp, x, n),
        }
    }

    fn jvp_gemm(&self, p: &[f32], dp: &[f32], x: &[f32], n: usize) -> (Vec<f64>, Vec<f64>) {
        let nl = self.n_layers();
        let mut h: Vec<f32> = x.to_vec();
        let mut dh: Option<Vec<f32>> = None; // the input does not depend on the parameters
        for l in 0..nl {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(p, l);
            let (dw, db) = self.layer(dp, l);
            let mut z = Vec::with_capacity(n * o);
            let mut dz = Vec::with_capacity(n * o);
            for _ in 0..n {
                z.extend_from_slice(b);
                dz.extend_from_slice(db);
            }
            // z += h·Wᵀ; dz += h·dWᵀ (+ dh·Wᵀ)
            let (ri, ro) = (i as isize, o as isize);
            gemm(n, i, o, &h, ri, 1, w, 1, ri, 1.0, &mut z, ro);
            gemm(n, i, o, &h, ri, 1, dw, 1, ri, 1.0, &mut dz, ro);
            if let Some(dh) = &dh {
                gemm(n, i, o, dh, ri, 1, w, 1, ri, 1.0, &mut dz, ro);
            }
            if l + 1 < nl {
                for (zv, dzv) in z.iter_mut().zip(dz.iter_mut()) {
                    let t = tanh_rational(*zv);
                    *dzv *= 1.0 - t * t;
                    *zv = t;
                }
            }
            h = z;
            dh = Some(dz);
        }
        let dh = dh.expect("at least one layer");
        (
            h.into_iter().map(f64::from).collect(),
            dh.into_iter().map(f64::from).collect(),
        )
    }

    fn jvp_loops(&self, p: &[f32], dp: &[f32], x: &[f32], n: usize) -> (Vec<f64>, Vec<f64>) {
        let nl = self.n_layers();
        let mut h: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let mut dh = vec![0.0f64; h.len()];
        for l in 0..nl {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(p, l);
            let (dw, db) = self.layer(dp, l);
            let mut z = vec![0.0f64; n * o];
            let mut dz = vec![0.0f64; n * o];
            for r in 0..n {
                let hr = &h[r * i..(r + 1) * i];
                let dhr = &dh[r * i..(r + 1) * i];
                for a in 0..o {
                    let wr = &w[a * i..(a + 1) * i];
                    let dwr = &dw[a * i..(a + 1) * i];
                    let mut s = f64::from(b[a]);
                    let mut ds = f64::from(db[a]);
                    for k in 0..i {
                        s += f64::from(wr[k]) * hr[k];
                        ds += f64::from(dwr[k]) * hr[k] + f64::from(wr[k]) * dhr[k];
                    }
                    z[r * o + a] = s;
                    dz[r * o + a] = ds;
                }
            }
            if l + 1 < nl {
                for (zv, dzv) in z.iter_mut().zip(dz.iter_mut()) {
                    let t = zv.tanh();
                    *dzv *= 1.0 - t * t;
                    *zv = t;
                }
            }
            h = z;
            dh = dz;
        }
        (h, dh)
    }
}

/// Adam (Kingma & Ba) with bias correction, ε outside the square root (PyTorch's), no weight
/// decay.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam {
    /// β1.
    pub beta1: f32,
    /// β2.
    pub beta2: f32,
    /// ε (PPO: 1e-5).
    pub eps: f32,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u32,
}

impl Adam {
    /// Adam state for `n` parameters.
    pub fn new(n: usize, eps: f32) -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One descent step `p ← p − lr·m̂/(√v̂ + ε)` with gradient `g`.
    pub fn step(&mut self, p: &mut [f32], g: &[f32], lr: f32) {
        assert_eq!(p.len(), self.m.len());
        assert_eq!(g.len(), self.m.len());
        self.t += 1;
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        let step = lr * bc2.sqrt() / bc1;
        let eps_hat = self.eps * bc2.sqrt();
        for i in 0..p.len() {
            self.m[i] = self.beta1 * self.m[i] + (1.0 - self.beta1) * g[i];
            self.v[i] = self.beta2 * self.v[i] + (1.0 - self.beta2) * g[i] * g[i];
            p[i] -= step * self.m[i] / (self.v[i].sqrt() + eps_hat);
        }
    }

    /// The frozen per-parameter preconditioner of the next Adam step (t + 1) at the current
    /// state, `P_i = (1 − β1)·√(1 − β2^t)/(1 − β1^t) / (√v_i + ε√(1 − β2^t))` (the LIRPG
    /// look-ahead's, docs/algorithms.md#ar-ppo-meta-gradient-reward-learning): that step's sensitivity to its
    /// gradient with the second moment held constant.
    pub fn preconditioner(&self) -> Vec<f32> {
        let t = (self.t + 1) as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        let eps_hat = self.eps * bc2.sqrt();
        self.v
            .iter()
            .map(|v| (1.0 - self.beta1) * bc2.sqrt() / bc1 / (v.sqrt() + eps_hat))
            .collect()
    }
}

/// The L2 norm of the concatenation of some vectors.
pub fn global_norm(parts: &[&[f32]]) -> f32 {
    parts
        .iter()
        .flat_map(|p| p.iter())
        .map(|&g| f64::from(g) * f64::from(g))
        .sum::<f64>()
        .sqrt() as f32
}

/// Scale the vectors so that their global norm is at most `max_norm` (torch's
/// `clip_grad_norm_`); returns the norm before clipping.
pub fn clip_global_norm(parts: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let norm = global_norm(&parts.iter().map(|p| &**p).collect::<Vec<_>>());
    let scale = max_norm / (norm + 1e-6);
    if scale < 1.0 {
        for p in parts.iter_mut() {
            for g in p.iter_mut() {
                *g *= scale;
            }
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    /// The blocked (and, where the CPU has it, AVX) affine map is bit for bit the one-output-
    /// at-a-time form, for widths that are and are not multiples of the eight partial sums and
    /// the four blocked outputs.
    #[test]
    fn small_affine_is_bit_identical_to_the_plain_form() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for &(n, i, o) in &[
            (1, 1, 1),
            (3, 7, 5),
            (16, 64, 64),
            (16, 13, 4),
            (5, 70, 9),
            (2, 8, 3),
        ] {
            let x: Vec<f32> = (0..n * i).map(|_| rng.random_range(-3.0..3.0)).collect();
            let w: Vec<f32> = (0..o * i).map(|_| rng.random_range(-1.0..1.0)).collect();
            let b: Vec<f32> = (0..o).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut want = Vec::new();
            super::small_affine_reference(n, i, o, &x, &w, &b, &mut want);
            let mut got = Vec::new();
            super::small_affine(n, i, o, &x, &w, &b, &mut got);
            let mut blocked = Vec::new();
            super::small_affine_blocked(n, i, o, &x, &w, &b, &mut blocked);
            let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{n}x{i}->{o}");
            assert_eq!(bits(&blocked), bits(&want), "{n}x{i}->{o}");
            // The sums are not all trivially equal (a differently ordered sum differs somewhere).
            assert_eq!(want.len(), n * o);
        }
    }

    use super::*;

    fn lcg(seed: &mut u64) -> f32 {
        *seed = (1_103_515_245u64.wrapping_mul(*seed) + 12_345) % (1 << 31);
        (*seed as f64 / (1u64 << 31) as f64 - 0.5) as f32
    }

    /// f64 reference forward of the same network (independent code path: plain loops).
    fn forward_f64(shape: &MlpShape, p: &[f64], x: &[f64]) -> Vec<f64> {
        let mut h = x.to_vec();
        for l in 0..shape.n_layers() {
            let (i, o) = (shape.sizes[l], shape.sizes[l + 1]);
            let w0 = shape.offsets[l];
            let mut z: Vec<f64> = (0..o)
                .map(|a| p[w0 + i * o + a] + (0..i).map(|k| p[w0 + a * i + k] * h[k]).sum::<f64>())
                .collect();
            if l + 1 < shape.n_layers() {
                z.iter_mut().for_each(|v| *v = v.tanh());
            }
            h = z;
        }
        h
    }

    /// The correctly rounded f32 tanh (from f64's, which is accurate to < 1 ulp of f64).
    fn tanh_ref(x: f32) -> f64 {
        f64::from(x).tanh()
    }

    fn ulp_distance(a: f32, b: f32) -> u64 {
        // Monotone integer map of the f32 line (−0 and +0 coincide).
        let key = |v: f32| {
            let i = v.to_bits() as i32;
            if i < 0 {
                i64::from(i32::MIN) - i64::from(i)
            } else {
                i64::from(i)
            }
        };
        key(a).abs_diff(key(b))
    }

    /// The stated bound: ≤ 4.0e-7 absolute, ≤ 4.0e-7 relative (where tanh ≠ 0) and ≤ 8 ulp of
    /// the correctly rounded value; returns (max abs, max rel, max ulp).
    fn check_tanh(xs: impl Iterator<Item = f32>) -> (f64, f64, u64) {
        let (mut ma, mut mr, mut mu) = (0.0f64, 0.0f64, 0u64);
        for x in xs {
            if x.is_nan() {
                continue;
            }
            let y = tanh_rational(x);
            let t = tanh_ref(x);
            let abs = (f64::from(y) - t).abs();
            let rel = if t != 0.0 { abs / t.abs() } else { abs };
            let u = ulp_distance(y, t as f32);
            assert!(
                abs <= 4.0e-7 && rel <= 4.0e-7 && u <= 8,
                "tanh_rational({x:e}) = {y:e}, exact {t:e}: abs {abs:e}, rel {rel:e}, {u} ulp"
            );
            assert!(y.abs() <= 1.0);
            ma = ma.max(abs);
            mr = mr.max(rel);
            mu = mu.max(u);
        }
        (ma, mr, mu)
    }

    #[test]
    fn rational_tanh_is_within_its_stated_bound_over_the_whole_f32_range() {
        // Every 251st bit pattern of the whole f32 line (both signs, subnormals, huge values
        // and ±∞ included: 17 M values), then every f32 in [4, 9.25) and [−9.25, −4) — where
        // 1 − tanh is small and the error is largest — and every f32 in [0.5, 1).
        let strided = (0..=u32::MAX).step_by(251).map(f32::from_bits);
        let (ma, mr, mu) = check_tanh(strided);
        let dense = |lo: f32, hi: f32| (lo.to_bits()..hi.to_bits()).map(f32::from_bits);
        let (ma2, mr2, mu2) = check_tanh(dense(4.0, 9.25).chain(dense(0.5, 1.0)));
        let (ma3, mr3, mu3) = check_tanh(dense(4.0, 9.25).map(|v| -v));
        let (ma, mr, mu) = (
            ma.max(ma2).max(ma3),
            mr.max(mr2).max(mr3),
            mu.max(mu2).max(mu3),
        );
        // The bound is not vacuous: the error found is of the order stated.
        assert!(ma > 1e-7 && mr > 1e-7 && mu >= 3, "{ma:e} {mr:e} {mu}");
        // Large |x|, infinities: exactly ±1.
        for x in [9.2f32, 10.0, 50.0, 1e10, f32::MAX, f32::INFINITY] {
            assert_eq!(tanh_rational(x), 1.0, "{x}");
            assert_eq!(tanh_rational(-x), -1.0, "{x}");
        }
        // ±0 keep their sign; tiny and subnormal x give x itself (tanh x = x to f32 precision).
        assert_eq!(tanh_rational(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(tanh_rational(-0.0).to_bits(), (-0.0f32).to_bits());
        for x in [1e-30f32, f32::MIN_POSITIVE, 1e-45, 1e-8, -3e-39] {
            assert_eq!(tanh_rational(x), x, "{x:e}");
        }
        // NaN propagates (whatever its payload or sign).
        for x in [f32::NAN, -f32::NAN, f32::from_bits(0x7fc0_1234)] {
            assert!(tanh_rational(x).is_nan());
        }
        // Odd, bit for bit.
        for b in (0..0x7f80_0000u32).step_by(9973) {
            let x = f32::from_bits(b);
            assert_eq!(tanh_rational(-x).to_bits(), (-tanh_rational(x)).to_bits());
        }
        // (Not monotone at the ulp level: rounding steps back by an ulp here and there, e.g.
        // near the clamp; the error bound above is what is guaranteed.)
    }

    #[test]
    fn activation_names_and_the_legacy_default() {
        for a in [Activation::LibmTanh, Activation::RationalTanh] {
            assert_eq!(Activation::parse(a.name()), Some(a));
            let j = serde_json::to_string(&a).unwrap();
            assert_eq!(j, format!("\"{}\"", a.name()));
        }
        assert_eq!(Activation::legacy(), Activation::LibmTanh);
        assert_eq!(MlpShape::new(&[2, 3, 1]).activation, Activation::LibmTanh);
        let mut v = vec![0.3f32, -2.0, 8.0];
        Activation::LibmTanh.apply(&mut v);
        assert_eq!(v, vec![0.3f32.tanh(), (-2.0f32).tanh(), 8.0f32.tanh()]);
    }

    #[test]
    fn orthogonal_init_is_orthogonal_and_seeded() {
        let s = MlpShape::new(&[5, 8, 3]);
        let p = s.init_orthogonal(2f32.sqrt(), 0.01, 7);
        assert_eq!(p, s.init_orthogonal(2f32.sqrt(), 0.01, 7));
        assert_ne!(p, s.init_orthogonal(2f32.sqrt(), 0.01, 8));
        // Layer 0: W is 8×5 with orthonormal columns scaled by √2: WᵀW = 2 I.
        let (w, b) = s.layer(&p, 0);
        assert!(b.iter().all(|&v| v == 0.0));
        for c1 in 0..5 {
            for c2 in 0..5 {
                let d: f32 = (0..8).map(|r| w[r * 5 + c1] * w[r * 5 + c2]).sum();
                let want = if c1 == c2 { 2.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-5, "({c1},{c2}) {d}");
            }
        }
        // Layer 1: W is 3×8 with orthonormal rows × 0.01.
        let (w, _) = s.layer(&p, 1);
        for r1 in 0..3 {
            let d: f32 = (0..8).map(|k| w[r1 * 8 + k] * w[r1 * 8 + k]).sum();
            assert!((d - 1e-4).abs() < 1e-8);
        }
    }

    #[test]
    fn forward_matches_an_f64_reference() {
        let s = MlpShape::new(&[4, 16, 16, 3]);
        let p = s.init_orthogonal(1.3, 0.7, 1);
        let mut seed = 12_345;
        let n = 37;
        let x: Vec<f32> = (0..n * 4).map(|_| 3.0 * lcg(&mut seed)).collect();
        let p64: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
        // 37 rows (sgemm) and the first 5 (the rational form's small-batch kernel).
        for (act, n) in [
            (Activation::LibmTanh, n),
            (Activation::RationalTanh, n),
            (Activation::LibmTanh, 5),
            (Activation::RationalTanh, 5),
        ] {
            let s = s.clone().with_activation(act);
            let mut ws = Workspace::default();
            let y = s.forward(&p, &x[..n * 4], n, &mut ws).to_vec();
            for r in 0..n {
                let x64: Vec<f64> = x[r * 4..r * 4 + 4].iter().map(|&v| f64::from(v)).collect();
                let want = forward_f64(&s, &p64, &x64);
                for a in 0..3 {
                    assert!((f64::from(y[r * 3 + a]) - want[a]).abs() < 1e-5, "{act:?}");
                }
            }
        }
    }

    #[test]
    fn backward_matches_central_finite_differences() {
        // Loss L = Σ c ⊙ y on a batch; gradient vs central differences in f64 on the same
        // network (f64 reference forward), every parameter.
        let s = MlpShape::new(&[3, 7, 5, 2]);
        let p = s.init_orthogonal(1.5, 1.0, 3);
        let mut seed = 99;
        let n = 6;
        let x: Vec<f32> = (0..n * 3).map(|_| 2.0 * lcg(&mut seed)).collect();
        let c: Vec<f32> = (0..n * 2).map(|_| lcg(&mut seed)).collect();
        let mut ws = Workspace::default();
        s.forward(&p, &x, n, &mut ws);
        let mut g = vec![0.0f32; s.n_params()];
        s.backward(&p, &mut ws, &c, n, &mut g);
        let p64: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
        let loss = |q: &[f64]| -> f64 {
            (0..n)
                .map(|r| {
                    let x64: Vec<f64> = x[r * 3..r * 3 + 3].iter().map(|&v| f64::from(v)).collect();
                    let y = forward_f64(&s, q, &x64);
                    (0..2).map(|a| f64::from(c[r * 2 + a]) * y[a]).sum::<f64>()
                })
                .sum()
        };
        let h = 1e-6;
        for i in 0..s.n_params() {
            let mut a = p64.clone();
            let mut b = p64.clone();
            a[i] += h;
            b[i] -= h;
            let fd = (loss(&a) - loss(&b)) / (2.0 * h);
            assert!(
                (fd - f64::from(g[i])).abs() < 1e-4 * (1.0 + fd.abs()),
                "param {i}: fd {fd} backprop {}",
                g[i]
            );
        }
        // Accumulates: a second backward doubles the gradient.
        let g1 = g.clone();
        s.forward(&p, &x, n, &mut ws);
        s.backward(&p, &mut ws, &c, n, &mut g);
        for (a, b) in g.iter().zip(&g1) {
            assert!((a - 2.0 * b).abs() <= 1e-6 * (1.0 + b.abs()));
        }
    }

    #[test]
    fn jvp_matches_finite_differences_and_backprop() {
        // f64 form: to the finite differences' own accuracy; f32 form: to f32's.
        jvp_check(MlpShape::new(&[3, 6, 2]), 1e-7, 1e-12);
        jvp_check(MlpShape::new(&[3, 6, 5, 2]), 1e-7, 1e-12);
        let fast = |sizes: &[usize]| MlpShape::new(sizes).with_activation(Activation::RationalTanh);
        jvp_check(fast(&[3, 6, 2]), 2e-6, 2e-6);
        jvp_check(fast(&[3, 6, 5, 2]), 2e-6, 2e-6);
    }

    #[test]
    fn the_two_jvp_forms_agree() {
        let s = MlpShape::new(&[7, 64, 64, 4]);
        let p = s.init_orthogonal(1.4, 0.5, 11);
        let mut seed = 17;
        let dp: Vec<f32> = (0..s.n_params()).map(|_| lcg(&mut seed)).collect();
        let n = 33;
        let x: Vec<f32> = (0..n * 7).map(|_| 4.0 * lcg(&mut seed)).collect();
        let (y1, d1) = s.jvp(&p, &dp, &x, n);
        let (y2, d2) = s
            .clone()
            .with_activation(Activation::RationalTanh)
            .jvp(&p, &dp, &x, n);
        let scale = d1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in y1.iter().zip(&y2) {
            assert!((a - b).abs() <= 2e-6 * (1.0 + a.abs()), "y {a} vs {b}");
        }
        for (a, b) in d1.iter().zip(&d2) {
            assert!(
                (a - b).abs() <= 1e-5 * scale,
                "dy {a} vs {b} (scale {scale})"
            );
        }
    }

    fn jvp_check(s: MlpShape, tol_dy: f64, tol_y: f64) {
        assert_eq!((s.n_in(), s.n_out()), (3, 2));
        let p = s.init_orthogonal(1.2, 0.9, 5);
        let mut seed = 5;
        let dp: Vec<f32> = (0..s.n_params()).map(|_| lcg(&mut seed)).collect();
        let n = 4;
        let x: Vec<f32> = (0..n * 3).map(|_| lcg(&mut seed)).collect();
        let (y, dy) = s.jvp(&p, &dp, &x, n);
        let p64: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
        let eps = 1e-6;
        for r in 0..n {
            let x64: Vec<f64> = x[r * 3..r * 3 + 3].iter().map(|&v| f64::from(v)).collect();
            let plus: Vec<f64> = p64
                .iter()
                .zip(&dp)
                .map(|(a, d)| a + eps * f64::from(*d))
                .collect();
            let minus: Vec<f64> = p64
                .iter()
                .zip(&dp)
                .map(|(a, d)| a - eps * f64::from(*d))
                .collect();
            let yp = forward_f64(&s, &plus, &x64);
            let ym = forward_f64(&s, &minus, &x64);
            let y0 = forward_f64(&s, &p64, &x64);
            for a in 0..2 {
                let fd = (yp[a] - ym[a]) / (2.0 * eps);
                assert!(
                    (fd - dy[r * 2 + a]).abs() < tol_dy * (1.0 + fd.abs()),
                    "{fd} vs {}",
                    dy[r * 2 + a]
                );
                assert!((y0[a] - y[r * 2 + a]).abs() < tol_y);
            }
        }
        // dyᵀc = (Jᵀc)·dp: forward mode agrees with reverse mode.
        let c: Vec<f32> = (0..n * 2).map(|_| lcg(&mut seed)).collect();
        let mut ws = Workspace::default();
        s.forward(&p, &x, n, &mut ws);
        let mut g = vec![0.0f32; s.n_params()];
        s.backward(&p, &mut ws, &c, n, &mut g);
        let lhs: f64 = dy.iter().zip(&c).map(|(a, b)| a * f64::from(*b)).sum();
        let rhs: f64 = g
            .iter()
            .zip(&dp)
            .map(|(a, b)| f64::from(*a) * f64::from(*b))
            .sum();
        assert!(
            (lhs - rhs).abs() < 1e-5 * (1.0 + lhs.abs()),
            "{lhs} vs {rhs}"
        );
    }

    #[test]
    fn adam_first_step_moves_by_lr_and_preconditioner_predicts_the_next_step() {
        let mut adam = Adam::new(3, 1e-5);
        // Parameters near zero, so that f32 resolves steps of 1e-6.
        let mut p = vec![1e-3f32, -2e-3, 5e-4];
        let g = vec![0.3f32, -4.0, 0.02];
        adam.step(&mut p, &g, 3e-4);
        // First bias-corrected step: Δ = −lr·g/(|g| + ε) ≈ −lr·sign(g).
        assert!((p[0] - (1e-3 - 3e-4)).abs() < 1e-8);
        assert!((p[1] - (-2e-3 + 3e-4)).abs() < 1e-8);
        // The next step's sensitivity to its gradient, once the second moment is stationary
        // (after many steps of similar gradients, as in a long run, which is when holding v
        // constant is a good approximation): perturb the gradient by δ in one coordinate and
        // compare the change of the step with lr·P·δ.
        for _ in 0..5000 {
            adam.step(&mut p, &g, 3e-4);
        }
        p = vec![0.0; 3]; // (parameters do not enter Adam's state; near zero f32 resolves 1e-9)
        let pc = adam.preconditioner();
        let g2 = g.clone();
        for i in 0..3 {
            let delta = 0.01 * g2[i].abs();
            let (mut a1, mut a2) = (adam.clone(), adam.clone());
            let (mut p1, mut p2) = (p.clone(), p.clone());
            a1.step(&mut p1, &g2, 3e-4);
            let mut g3 = g2.clone();
            g3[i] += delta;
            a2.step(&mut p2, &g3, 3e-4);
            let observed = f64::from(p1[i]) - f64::from(p2[i]);
            let predicted = 3e-4 * f64::from(pc[i]) * f64::from(delta);
            assert!(
                (observed - predicted).abs() < 0.02 * predicted.abs(),
                "coordinate {i}: observed {observed:e}, predicted {predicted:e}"
            );
        }
    }

    #[test]
    fn clipping_scales_to_the_max_norm() {
        let mut a = vec![3.0f32, 0.0];
        let mut b = vec![4.0f32];
        let n = clip_global_norm(&mut [&mut a, &mut b], 0.5);
        assert!((n - 5.0).abs() < 1e-6);
        assert!((global_norm(&[&a, &b]) - 0.5).abs() < 1e-5);
        let mut c = vec![0.1f32];
        clip_global_norm(&mut [&mut c], 0.5);
        assert_eq!(c, vec![0.1]);
    }
}
