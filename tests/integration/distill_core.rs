//! The distillation core (`shearguard::distill`): the verified test vectors of
//! docs/algorithms.md#cart-rules (CART, checked there against scikit-learn 1.9.1), §4.1
//! (db4 denoising, PyWavelets), §4.2 (MSSA, numpy SVD) and §5 (PrefixSpan, the `prefixspan`
//! package), property tests (perfect reconstruction, impurities, weights), and the
//! `shearguard signal` CLI. The Python oracle `tests/oracles/distill_oracle.py` compares the
//! same code with the libraries on random inputs.

use crate::util::{assert_close, exits_2, ok, s, temp_dir};
use shearguard::distill::cart::{self, ExportOptions, Tree, TreeParams};
use shearguard::distill::dwt::{self, DenoiseConfig, ThresholdRule};
use shearguard::distill::mssa::{self, ComponentRule, Decomposition, MssaConfig};
use shearguard::distill::prefixspan::{self, Pattern};
use shearguard::distill::{DistillError, Lcg};
use std::f64::consts::TAU;

// ------------------------------------------------------------------------------------------------
// Wavelets (docs/algorithms.md#wavelet-denoising)
// ------------------------------------------------------------------------------------------------

/// `x[n] = sin(2π·0.02n) + 0.5cos(2π·0.005n)` (clean) and + 0.3·u_n (noisy), n = 0..399.
fn dwt_signal() -> (Vec<f64>, Vec<f64>) {
    let mut g = Lcg::new(12345);
    let clean: Vec<f64> = (0..400)
        .map(|n| {
            let n = n as f64;
            (TAU * 0.02 * n).sin() + 0.5 * (TAU * 0.005 * n).cos()
        })
        .collect();
    let noisy = clean.iter().map(|c| c + 0.3 * g.next_u()).collect();
    (clean, noisy)
}

fn rmse(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

#[test]
fn dwt_denoise_reference_vector() {
    let (clean, noisy) = dwt_signal();
    for (i, want) in [0.5465462145395577, 0.5665308107423479, 0.8001914415009392]
        .iter()
        .enumerate()
    {
        assert_close(&format!("noisy[{i}]"), noisy[i], *want, 1e-15);
    }
    let c = dwt::wavedec(&noisy, 3);
    let lens: Vec<usize> = c.iter().map(Vec::len).collect();
    assert_eq!(lens, vec![56, 56, 105, 203]);
    for (i, want) in [2.079504462263466, 2.1253340263168887, 2.0978862561861247]
        .iter()
        .enumerate()
    {
        assert_close(&format!("cA3[{i}]"), c[0][i], *want, 1e-14);
    }
    for (i, want) in [0.02850594723711731, 0.1124552906614526, 0.05866060873523554]
        .iter()
        .enumerate()
    {
        assert_close(&format!("cD1[{i}]"), c[3][i], *want, 1e-15);
    }
    let d = dwt::denoise(&noisy, &DenoiseConfig::default()).unwrap();
    assert_eq!(d.signal.len(), 400);
    assert_eq!(d.sigma.len(), 3);
    for b in 0..3 {
        assert_close("sigma", d.sigma[b], 0.098940417405157, 1e-15);
        assert_close("lambda", d.lambda[b], 0.342495786454378, 1e-15);
    }
    for (i, want) in [0.661021524692636, 0.7524777865514012, 0.8314058118867931]
        .iter()
        .enumerate()
    {
        assert_close(&format!("den[{i}]"), d.signal[i], *want, 1e-14);
    }
    assert_close("den[200]", d.signal[200], 0.541266297991, 1e-12);
    assert_close("RMSE noisy", rmse(&noisy, &clean), 0.086579, 5e-7);
    assert_close("RMSE universal", rmse(&d.signal, &clean), 0.037268, 5e-7);
    let ld = dwt::denoise(
        &noisy,
        &DenoiseConfig {
            level: 3,
            rule: ThresholdRule::LevelDependent,
        },
    )
    .unwrap();
    assert_close(
        "RMSE level-dependent",
        rmse(&ld.signal, &clean),
        0.037266,
        5e-7,
    );
    // Level-dependent σ of the finest band is the universal σ.
    assert_eq!(ld.sigma[2], d.sigma[0]);
}

#[test]
fn dwt_perfect_reconstruction_all_lengths() {
    let mut g = Lcg::new(99);
    for n in 1..=300usize {
        let x: Vec<f64> = (0..n).map(|_| g.next_u() * 3.0 + 1.0).collect();
        for level in 1..=4 {
            let c = dwt::wavedec(&x, level);
            // pywt band lengths: each is ⌊(len + 7)/2⌋ of the approximation above it.
            let mut len = n;
            for b in (1..=level).rev() {
                len = (len + 7) / 2;
                assert_eq!(c[b].len(), len, "n={n} level={level} band {b}");
            }
            let y = dwt::waverec(&c);
            // Reconstruction is n or n + 1 samples long (pywt keeps the extra one for odd n).
            assert!(
                y.len() == n || y.len() == n + 1,
                "n={n} level={level}: {}",
                y.len()
            );
            if n % 2 == 0 {
                assert_eq!(y.len(), n, "even n={n} level={level}");
            }
            let err = x
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "n={n} level={level}: max err {err:e}");
        }
    }
    // A single-level round trip through the public pieces.
    let x: Vec<f64> = (0..37).map(|i| (i as f64 * 0.7).sin()).collect();
    let (a, d) = dwt::dwt(&x);
    assert_eq!((a.len(), d.len()), (22, 22));
    let y = dwt::idwt(&a, &d);
    assert_eq!(y.len(), 38, "odd length: one extra sample, as pywt");
    assert!(x.iter().zip(&y).all(|(p, q)| (p - q).abs() < 1e-13));
}

#[test]
fn denoise_properties_and_errors() {
    // Denoising a pure low-frequency signal changes little; a constant stays exact.
    let x: Vec<f64> = (0..256).map(|_| 2.5).collect();
    let d = dwt::denoise(&x, &DenoiseConfig::default()).unwrap();
    assert!(d.signal.iter().all(|v| (v - 2.5).abs() < 1e-12));
    assert!(d.sigma.iter().all(|&s| s < 1e-12));
    // Soft thresholding is monotone and shrinks toward zero by λ.
    for c in [-3.0, -0.2, 0.0, 0.1, 2.0] {
        let t = dwt::soft_threshold(c, 0.5);
        assert!(t.abs() <= c.abs() && (t == 0.0 || (c.abs() - t.abs() - 0.5).abs() < 1e-15));
    }
    assert!(matches!(
        dwt::denoise(&[1.0], &DenoiseConfig::default()),
        Err(DistillError::TooShort { len: 1, .. })
    ));
    assert!(matches!(
        dwt::denoise(&[1.0, f64::NAN, 2.0], &DenoiseConfig::default()),
        Err(DistillError::NonFinite { index: 1, .. })
    ));
    let e = dwt::denoise(
        &[1.0; 16],
        &DenoiseConfig {
            level: 0,
            ..Default::default()
        },
    );
    assert!(
        matches!(e, Err(DistillError::InvalidConfig { .. })),
        "{e:?}"
    );
}

// ------------------------------------------------------------------------------------------------
// MSSA (docs/algorithms.md#mssa)
// ------------------------------------------------------------------------------------------------

fn raw(r: usize) -> MssaConfig {
    MssaConfig {
        window: 40,
        components: ComponentRule::Fixed { r },
        standardize: false,
    }
}

fn max_err(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn mssa_reference_table_vertical() {
    let clean = mssa::reference_signal(9, 400, 0.0);
    let noisy = mssa::reference_signal(9, 400, 0.5);
    for (i, want) in [0.07757702, 0.21335012, 0.69038994].iter().enumerate() {
        assert_close(&format!("noisy[0,{i}]"), noisy[0][i], *want, 5e-9);
    }
    let noise: Vec<f64> = noisy
        .iter()
        .flatten()
        .zip(clean.iter().flatten())
        .map(|(a, b)| a - b)
        .collect();
    let mean = noise.iter().sum::<f64>() / noise.len() as f64;
    let std = (noise.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / noise.len() as f64).sqrt();
    assert_close("noise std", std, 0.14344, 5e-6);

    // Clean: rank 4, exact recovery.
    let m = mssa::mssa(&clean, &raw(4)).unwrap();
    assert_eq!(m.singular_values.len(), 360, "rank bound min(ML, K) = 360");
    for (i, want) in [256.961, 256.250, 69.999, 69.807].iter().enumerate() {
        assert_close(
            &format!("clean s{}", i + 1),
            m.singular_values[i],
            *want,
            5e-4,
        );
    }
    // s5 is 0 in exact arithmetic (the reference's SVD gives 0); the eigendecomposition of
    // X Xᵀ resolves singular values only down to about √ε·s1 ≈ 4e-6.
    assert!(
        m.singular_values[4] < 1e-6 * m.singular_values[0],
        "s5 = {}",
        m.singular_values[4]
    );
    let e = max_err(&m.reconstruction, &clean);
    assert!(e < 1e-9, "clean r=4 max err {e:e}");

    // Noisy.
    let m = mssa::mssa(&noisy, &raw(4)).unwrap();
    for (i, want) in [256.906, 256.153, 69.122, 68.870, 5.629, 5.619]
        .iter()
        .enumerate()
    {
        assert_close(
            &format!("noisy s{}", i + 1),
            m.singular_values[i],
            *want,
            5e-4,
        );
    }
    let r = rmse(
        &m.reconstruction.concat(),
        &clean.iter().flatten().copied().collect::<Vec<_>>(),
    );
    assert_close("noisy r=4 RMSE vs clean", r, 0.016937, 1e-6);
    assert_close("rec[8,200]", m.reconstruction[8][200], 1.0553376662, 1e-9);
    assert!(r < 0.3 * 0.1434);

    // All components reproduce the input.
    let all = mssa::mssa(&noisy, &raw(360)).unwrap();
    let e = max_err(&all.reconstruction, &noisy);
    assert!(e < 1e-10, "all components: max err {e:e}");
    assert_close("all components: energy", all.energy_fraction, 1.0, 1e-12);
}

#[test]
fn mssa_groups_rules_and_standardisation() {
    let noisy = mssa::reference_signal(9, 400, 0.5);
    let clean = mssa::reference_signal(9, 400, 0.0);
    // Elementary reconstructions (no standardisation: means are 0) sum to the input.
    let groups: Vec<Vec<usize>> = (0..360).map(|i| vec![i]).collect();
    let el = mssa::reconstruct_groups(&noisy, 40, false, &groups).unwrap();
    let mut sum = vec![vec![0.0; 400]; 9];
    for g in &el {
        for (s, c) in sum.iter_mut().zip(g) {
            for (a, b) in s.iter_mut().zip(c) {
                *a += b;
            }
        }
    }
    let e = max_err(&sum, &noisy);
    assert!(e < 1e-10, "Σ elementary reconstructions: max err {e:e}");
    // The two sinusoid pairs are w-orthogonal to each other and to the noise.
    let pairs =
        mssa::reconstruct_groups(&noisy, 40, false, &[vec![0, 1], vec![2, 3], vec![4, 5]]).unwrap();
    let [a, b, c] = &pairs[..] else {
        panic!("three groups")
    };
    for (p, ((a, b), c)) in a.iter().zip(b).zip(c).enumerate() {
        let w01 = mssa::w_correlation(a, b, 40);
        let w02 = mssa::w_correlation(a, c, 40);
        assert!(
            w01.abs() < 0.05 && w02.abs() < 0.05,
            "channel {p}: {w01} {w02}"
        );
        assert_close("w-corr self", mssa::w_correlation(a, a, 40), 1.0, 1e-12);
    }
    // Rules: the true rank is 4.
    let d = Decomposition::new(&noisy, 40, false).unwrap();
    assert_eq!(d.choose(&ComponentRule::GavishDonoho).unwrap(), 4);
    assert_eq!(d.choose(&ComponentRule::Fixed { r: 7 }).unwrap(), 7);
    let e95 = d.choose(&ComponentRule::Energy { fraction: 0.95 }).unwrap();
    assert!(d.energy_fraction(e95) >= 0.95 && d.energy_fraction(e95 - 1) < 0.95);
    // Eigenvectors: sign convention (largest-|·| component positive), unit norm.
    for i in 0..6 {
        let v = d.eigenvector(i);
        let big = v
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        assert!(big > 0.0);
        assert_close(
            "|u|",
            v.iter().map(|x| x * x).sum::<f64>().sqrt(),
            1.0,
            1e-12,
        );
    }
    // Standardised (default): scale- and offset-equivariant; r = 4 still recovers the clean
    // signal exactly; all components reproduce the input including the means.
    let shifted: Vec<Vec<f64>> = clean
        .iter()
        .enumerate()
        .map(|(p, c)| {
            c.iter()
                .map(|v| 10.0 * (p as f64 + 1.0) * v + 3.0 * p as f64)
                .collect()
        })
        .collect();
    let cfg = MssaConfig {
        components: ComponentRule::Fixed { r: 4 },
        ..MssaConfig::default()
    };
    let m = mssa::mssa(&shifted, &cfg).unwrap();
    let rel = max_err(&m.reconstruction, &shifted) / 90.0;
    assert!(rel < 1e-9, "standardised clean r=4: rel err {rel:e}");
    let all = mssa::mssa(
        &noisy,
        &MssaConfig {
            components: ComponentRule::Fixed { r: 360 },
            ..MssaConfig::default()
        },
    )
    .unwrap();
    assert!(max_err(&all.reconstruction, &noisy) < 1e-10);
    // Default: 95 % energy of the standardised noisy signal keeps the 4 signal components
    // (their energy is ~99.7 % of the total) and no more than a handful.
    let def = mssa::mssa(&noisy, &MssaConfig::default()).unwrap();
    assert!(
        def.energy_fraction >= 0.95 && (2..=4).contains(&def.components),
        "{}",
        def.components
    );
    // W-MSSA runs denoising first.
    let w = mssa::wmssa(&noisy, &Default::default()).unwrap();
    assert_eq!(w.reconstruction.len(), 9);
    assert!(w.reconstruction.iter().all(|c| c.len() == 400));
}

#[test]
fn mssa_input_errors() {
    let ok_ch = vec![vec![0.0; 50]; 2];
    assert!(matches!(
        mssa::mssa(&[], &MssaConfig::default()),
        Err(DistillError::EmptyDataset { .. })
    ));
    let ragged = vec![vec![0.0; 50], vec![0.0; 49]];
    assert!(matches!(
        mssa::mssa(&ragged, &MssaConfig::default()),
        Err(DistillError::Ragged {
            index: 1,
            len: 49,
            expected: 50,
            ..
        })
    ));
    let mut nan = ok_ch.clone();
    nan[1][7] = f64::INFINITY;
    assert!(matches!(
        mssa::mssa(&nan, &MssaConfig::default()),
        Err(DistillError::NonFinite {
            channel: 1,
            index: 7,
            ..
        })
    ));
    let big = MssaConfig {
        window: 50,
        ..MssaConfig::default()
    };
    assert!(matches!(
        mssa::mssa(&ok_ch, &big),
        Err(DistillError::InvalidConfig { .. })
    ));
    let r0 = MssaConfig {
        window: 10,
        components: ComponentRule::Fixed { r: 0 },
        standardize: true,
    };
    assert!(matches!(
        mssa::mssa(&ok_ch, &r0),
        Err(DistillError::InvalidConfig { .. })
    ));
    let bad_e = MssaConfig {
        window: 10,
        components: ComponentRule::Energy { fraction: 1.5 },
        standardize: true,
    };
    assert!(matches!(
        mssa::mssa(&ok_ch, &bad_e),
        Err(DistillError::InvalidConfig { .. })
    ));
    // Constant channels are only centred: the reconstruction is the constant.
    let c = vec![
        vec![4.0; 50],
        (0..50).map(|i| (i as f64 * 0.5).sin()).collect(),
    ];
    let m = mssa::mssa(
        &c,
        &MssaConfig {
            window: 10,
            ..MssaConfig::default()
        },
    )
    .unwrap();
    assert!(m.reconstruction[0].iter().all(|v| (v - 4.0).abs() < 1e-12));
}

#[test]
fn config_serde_names() {
    let c: MssaConfig = toml::from_str(
        "window = 30\nstandardize = false\ncomponents = { rule = \"gavish-donoho\" }\n",
    )
    .unwrap();
    assert_eq!(c.components, ComponentRule::GavishDonoho);
    let c: MssaConfig = toml::from_str(
        "window = 30\nstandardize = true\ncomponents = { rule = \"energy\", fraction = 0.9 }\n",
    )
    .unwrap();
    assert_eq!(c.components, ComponentRule::Energy { fraction: 0.9 });
    let d: DenoiseConfig = toml::from_str("level = 2\nrule = \"level-dependent\"\n").unwrap();
    assert_eq!(d.rule, ThresholdRule::LevelDependent);
    assert!(
        toml::from_str::<DenoiseConfig>("level = 2\nrule = \"universal\"\nextra = 1\n").is_err()
    );
}

// ------------------------------------------------------------------------------------------------
// CART (docs/algorithms.md#cart-rules)
// ------------------------------------------------------------------------------------------------

/// The 60×2 test data: `X[i] = 2·(u_{2i}, u_{2i+1})`; y = 0 if x0 > 0.3, 2 if x0 < −0.3 and
/// x1 > 0, else 1.
fn cart_data() -> (Vec<Vec<f64>>, Vec<usize>) {
    let mut g = Lcg::new(12345);
    let x: Vec<Vec<f64>> = (0..60)
        .map(|_| vec![2.0 * g.next_u(), 2.0 * g.next_u()])
        .collect();
    let y = x
        .iter()
        .map(|r| {
            if r[0] > 0.3 {
                0
            } else if r[0] < -0.3 && r[1] > 0.0 {
                2
            } else {
                1
            }
        })
        .collect();
    (x, y)
}

fn depth2() -> TreeParams {
    TreeParams {
        max_depth: 2,
        ..TreeParams::default()
    }
}

fn counts(n: &cart::Node) -> Vec<f64> {
    n.value.iter().map(|v| (v * n.weighted_n).round()).collect()
}

#[test]
fn cart_reference_classifier() {
    let (x, y) = cart_data();
    let mut cc = [0; 3];
    y.iter().for_each(|&k| cc[k] += 1);
    assert_eq!(cc, [23, 27, 10]);
    let t = Tree::fit_classifier(&x, &y, None, &depth2()).unwrap();
    assert_eq!(t.nodes.len(), 5);
    let root = &t.nodes[0];
    assert_eq!(root.feature, Some(0));
    assert_close("root threshold", root.threshold, 0.3011112213, 5e-11);
    assert_close("root gini", root.impurity, 0.6227777778, 5e-11);
    let left = &t.nodes[root.left];
    assert_eq!((left.feature, left.n_samples), (Some(1), 37));
    assert_close("left threshold", left.threshold, 0.2647420764, 5e-11);
    assert_close("left gini", left.impurity, 0.3944485026, 5e-11);
    let ll = &t.nodes[left.left];
    let lr = &t.nodes[left.right];
    let r = &t.nodes[root.right];
    assert_eq!((ll.n_samples, counts(ll)), (25, vec![0.0, 24.0, 1.0]));
    assert_eq!((lr.n_samples, counts(lr)), (12, vec![0.0, 3.0, 9.0]));
    assert_eq!((r.n_samples, counts(r)), (23, vec![23.0, 0.0, 0.0]));
    assert_close("gini", ll.impurity, 0.0768, 1e-12);
    assert_close("gini", lr.impurity, 0.375, 1e-12);
    assert_eq!(r.impurity, 0.0);
    // Node order is sklearn's pre-order.
    assert_eq!((root.left, root.right, left.left, left.right), (1, 4, 2, 3));
    assert_eq!((t.depth(), t.n_leaves()), (2, 3));
    // Values are class fractions.
    assert_close("fraction", root.value[1], 0.45, 1e-15);
    assert_eq!(
        t.export_text(&["x0", "x1"], None, 2),
        "|--- x0 <= 0.30\n|   |--- x1 <= 0.26\n|   |   |--- class: 1\n|   |--- x1 >  0.26\n\
         |   |   |--- class: 2\n|--- x0 >  0.30\n|   |--- class: 0\n"
    );
    assert_eq!(
        t.export_text(&["x0", "x1"], Some(&["climb", "hold", "push"]), 3)
            .lines()
            .nth(2)
            .unwrap(),
        "|   |   |--- class: hold"
    );
    assert_eq!(
        t.export_text(&[], None, 2).lines().next().unwrap(),
        "|--- feature_0 <= 0.30"
    );
    let w = t.export_text_with(
        &["x0", "x1"],
        None,
        &ExportOptions {
            show_weights: true,
            ..ExportOptions::default()
        },
    );
    assert!(
        w.contains("|   |   |--- weights: [0.00, 24.00, 1.00] class: 1\n"),
        "{w}"
    );
    let tr = t.export_text_with(
        &["x0", "x1"],
        None,
        &ExportOptions {
            max_depth: 0,
            ..ExportOptions::default()
        },
    );
    assert_eq!(
        tr,
        "|--- x0 <= 0.30\n|   |--- truncated branch of depth 2\n|--- x0 >  0.30\n|   |--- class: 0\n"
    );
    // Predictions: training accuracy of this tree is 56/60 (1 + 3 minority samples in leaves).
    let acc = x
        .iter()
        .zip(&y)
        .filter(|(r, k)| t.predict_class(r) == **k)
        .count();
    assert_eq!(acc, 56);
    // Paths.
    let paths = t.leaf_paths();
    assert_eq!(paths.len(), 3);
    assert_eq!(paths[0].0, 2);
    assert_eq!(
        paths[0].1,
        vec![(0, true, root.threshold), (1, true, left.threshold)]
    );
    assert_eq!(paths[2].1, vec![(0, false, root.threshold)]);
}

#[test]
fn cart_reference_regressor() {
    let (x, _) = cart_data();
    let y: Vec<f64> = x.iter().map(|r| 0.5 * r[0] - 0.2 * r[1]).collect();
    let p = TreeParams {
        max_depth: 2,
        min_samples_leaf: 5,
        ..TreeParams::default()
    };
    let t = Tree::fit_regressor(&x, &y, None, &p).unwrap();
    assert_eq!(t.n_classes, 0);
    assert_eq!(t.nodes[0].feature, Some(0));
    assert_close("root threshold", t.nodes[0].threshold, -0.1113, 5e-5);
    let mut leaves: Vec<f64> = t
        .nodes
        .iter()
        .filter(|n| n.is_leaf())
        .map(|n| n.value[0])
        .collect();
    leaves.sort_by(f64::total_cmp);
    for (got, want) in leaves.iter().zip([-0.3974, -0.1338, 0.1474, 0.4204]) {
        assert_close("leaf value", *got, want, 5e-5);
    }
    assert!(t.nodes.iter().all(|n| n.n_samples >= 5));
    let txt = t.export_text(&["x0", "x1"], None, 2);
    assert!(
        txt.starts_with("|--- x0 <= -0.11\n|   |--- x1 <= 0.20\n|   |   |--- value: [-0.13]\n"),
        "{txt}"
    );
}

/// A random dataset (LCG): 3 continuous features, one with ties, 4 classes.
fn random_data(n: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<usize>, Vec<f64>) {
    let mut g = Lcg::new(seed);
    let x: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            vec![
                g.next_u(),
                (g.next_u() * 10.0).round() / 10.0,
                g.next_u() * 3.0,
            ]
        })
        .collect();
    let z: Vec<f64> = x
        .iter()
        .map(|r| r[0] + 0.8 * r[1] - 0.1 * r[2] + 0.3 * g.next_u())
        .collect();
    let y = z
        .iter()
        .map(|&v| ((v + 1.0) * 2.0).clamp(0.0, 3.0) as usize)
        .collect();
    (x, y, z)
}

fn samples_of(t: &Tree, x: &[Vec<f64>]) -> Vec<Vec<usize>> {
    // Training rows reaching each node, by walking the thresholds.
    let mut reach = vec![Vec::new(); t.nodes.len()];
    for (i, r) in x.iter().enumerate() {
        let mut id = 0;
        loop {
            reach[id].push(i);
            let n = &t.nodes[id];
            match n.feature {
                None => break,
                Some(f) => {
                    id = if (r[f] as f32) as f64 <= n.threshold {
                        n.left
                    } else {
                        n.right
                    }
                }
            }
        }
    }
    reach
}

#[test]
fn cart_impurities_and_structure_are_consistent() {
    let (x, y, z) = random_data(300, 4242);
    let p = TreeParams {
        max_depth: 5,
        min_samples_leaf: 3,
        ..TreeParams::default()
    };
    let t = Tree::fit_classifier(&x, &y, None, &p).unwrap();
    let reach = samples_of(&t, &x);
    assert!(t.depth() <= 5 && t.n_leaves() >= 4);
    for (id, n) in t.nodes.iter().enumerate() {
        assert_eq!(reach[id].len(), n.n_samples, "node {id}");
        let mut c = vec![0.0; t.n_classes];
        reach[id].iter().for_each(|&i| c[y[i]] += 1.0);
        assert_close("gini", n.impurity, cart::gini(&c), 1e-12);
        assert_close("fractions sum", n.value.iter().sum::<f64>(), 1.0, 1e-12);
        assert!(n.n_samples >= 3, "min_samples_leaf");
        if let Some(f) = n.feature {
            assert!(f < 3);
            assert_eq!(
                n.n_samples,
                t.nodes[n.left].n_samples + t.nodes[n.right].n_samples
            );
            assert_eq!(t.nodes[n.left].depth, n.depth + 1);
            // A split never makes the weighted child impurity worse.
            let (l, r) = (&t.nodes[n.left], &t.nodes[n.right]);
            let child = (l.weighted_n * l.impurity + r.weighted_n * r.impurity) / n.weighted_n;
            assert!(child <= n.impurity + 1e-12);
        } else {
            // Every training row in a leaf is predicted as the leaf's argmax.
            for &i in &reach[id] {
                assert_eq!(t.leaf_of(&x[i]), id);
            }
        }
    }
    let imp = t.feature_importances();
    assert_close("importances sum", imp.iter().sum::<f64>(), 1.0, 1e-12);

    // Regression: impurity is the node variance, value the mean.
    let r = Tree::fit_regressor(&x, &z, None, &p).unwrap();
    let reach = samples_of(&r, &x);
    for (id, n) in r.nodes.iter().enumerate() {
        let v: Vec<f64> = reach[id].iter().map(|&i| z[i]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert_close("mean", n.value[0], mean, 1e-12);
        assert_close("variance", n.impurity, var, 1e-12);
    }
    for row in x.iter().take(20) {
        assert_eq!(r.predict_value(row), r.nodes[r.leaf_of(row)].value[0]);
    }
}

#[test]
fn cart_weights_equal_duplication_and_zero_weights_equal_removal() {
    let (x, y, _) = random_data(120, 77);
    let p = TreeParams {
        max_depth: 4,
        ..TreeParams::default()
    };
    let mut g = Lcg::new(5);
    let w: Vec<f64> = (0..x.len())
        .map(|_| ((g.next_u() + 0.5) * 3.0).floor())
        .collect();
    assert!(w.contains(&0.0) && w.contains(&2.0));
    let tw = Tree::fit_classifier(&x, &y, Some(&w), &p).unwrap();
    // Duplicate each row w times.
    let (mut xd, mut yd) = (Vec::new(), Vec::new());
    for ((r, &k), &wi) in x.iter().zip(&y).zip(&w) {
        for _ in 0..wi as usize {
            xd.push(r.clone());
            yd.push(k);
        }
    }
    let td = Tree::fit_classifier(&xd, &yd, None, &p).unwrap();
    assert_eq!(tw.nodes.len(), td.nodes.len());
    for (a, b) in tw.nodes.iter().zip(&td.nodes) {
        assert_eq!((a.feature, a.left, a.right), (b.feature, b.left, b.right));
        assert_eq!(a.threshold, b.threshold);
        assert_close("weighted n", a.weighted_n, b.weighted_n, 1e-9);
        assert_close("impurity", a.impurity, b.impurity, 1e-12);
    }
    // Zero weights: identical to dropping the rows.
    let keep: Vec<usize> = (0..x.len()).filter(|&i| w[i] > 0.0).collect();
    let xk: Vec<Vec<f64>> = keep.iter().map(|&i| x[i].clone()).collect();
    let yk: Vec<usize> = keep.iter().map(|&i| y[i]).collect();
    let wk: Vec<f64> = keep.iter().map(|&i| w[i]).collect();
    let tk = Tree::fit_classifier(&xk, &yk, Some(&wk), &p).unwrap();
    assert_eq!(tk, tw);
}

#[test]
fn cart_best_first_matches_depth_first_when_unconstrained() {
    let (x, y, _) = random_data(200, 31337);
    let p = TreeParams {
        max_depth: 4,
        ..TreeParams::default()
    };
    let df = Tree::fit_classifier(&x, &y, None, &p).unwrap();
    let key = |t: &Tree| {
        let mut v: Vec<(usize, Option<usize>, u64, usize)> = t
            .nodes
            .iter()
            .map(|n| (n.depth, n.feature, n.threshold.to_bits(), n.n_samples))
            .collect();
        v.sort();
        v
    };
    let bf = Tree::fit_classifier(
        &x,
        &y,
        None,
        &TreeParams {
            max_leaf_nodes: Some(df.n_leaves() + 10),
            ..p
        },
    )
    .unwrap();
    assert_eq!(
        key(&bf),
        key(&df),
        "same splits when max_leaf_nodes does not bind"
    );
    for k in [2, 3, 5] {
        let t = Tree::fit_classifier(
            &x,
            &y,
            None,
            &TreeParams {
                max_leaf_nodes: Some(k),
                ..p
            },
        )
        .unwrap();
        assert_eq!(t.n_leaves(), k.min(df.n_leaves()));
    }
}

#[test]
fn cart_input_errors() {
    let p = TreeParams::default();
    assert!(matches!(
        Tree::fit_classifier(&[], &[], None, &p),
        Err(DistillError::EmptyDataset { .. })
    ));
    let x = vec![vec![0.0, 1.0], vec![1.0]];
    assert!(matches!(
        Tree::fit_classifier(&x, &[0, 1], None, &p),
        Err(DistillError::Ragged { index: 1, .. })
    ));
    let x = vec![vec![0.0], vec![f64::NAN]];
    assert!(matches!(
        Tree::fit_classifier(&x, &[0, 1], None, &p),
        Err(DistillError::NonFinite {
            channel: 1,
            index: 0,
            ..
        })
    ));
    let x = vec![vec![0.0], vec![1e300]];
    assert!(matches!(
        Tree::fit_regressor(&x, &[0.0, 1.0], None, &p),
        Err(DistillError::NonFinite { .. })
    ));
    let x = vec![vec![0.0], vec![1.0]];
    for bad in [
        TreeParams { max_depth: 0, ..p },
        TreeParams {
            min_samples_split: 1,
            ..p
        },
        TreeParams {
            min_samples_leaf: 0,
            ..p
        },
        TreeParams {
            max_leaf_nodes: Some(1),
            ..p
        },
    ] {
        assert!(matches!(
            Tree::fit_classifier(&x, &[0, 1], None, &bad),
            Err(DistillError::InvalidConfig { .. })
        ));
    }
    assert!(
        Tree::fit_classifier(&x, &[0], None, &p).is_err(),
        "label count"
    );
    assert!(Tree::fit_classifier(&x, &[0, 1], Some(&[1.0, -1.0]), &p).is_err());
    assert!(matches!(
        Tree::fit_classifier(&x, &[0, 1], Some(&[0.0, 0.0]), &p),
        Err(DistillError::EmptyDataset { .. })
    ));
    // A pure node and constant features give a lone leaf.
    let t = Tree::fit_classifier(&[vec![1.0], vec![2.0]], &[1, 1], None, &p).unwrap();
    assert_eq!(
        (t.nodes.len(), t.depth(), t.predict_class(&[5.0])),
        (1, 0, 1)
    );
    let t = Tree::fit_classifier(&[vec![1.0], vec![1.0]], &[0, 1], None, &p).unwrap();
    assert_eq!(t.nodes.len(), 1);
}

// ------------------------------------------------------------------------------------------------
// PrefixSpan (docs/algorithms.md#control-modes-and-prefixspan)
// ------------------------------------------------------------------------------------------------

fn mode_db() -> Vec<Vec<&'static str>> {
    vec![
        vec!["T+E+", "T+E0", "T0E0", "T0E-", "T0E0"],
        vec!["T+E+", "T0E+", "T+E0", "T0E0", "T0E-"],
        vec!["T0E0", "T+E+", "T+E0", "T0E-"],
        vec!["T+E+", "T+E0", "T0E-", "T0E0"],
    ]
}

/// Brute force: every distinct subsequence (up to `max_len`) of every sequence, counted.
fn brute(
    db: &[Vec<&'static str>],
    min_support: usize,
    max_len: usize,
) -> Vec<(Vec<&'static str>, usize)> {
    let mut all = std::collections::BTreeSet::new();
    for s in db {
        let n = s.len();
        for mask in 1u32..(1 << n) {
            if mask.count_ones() as usize <= max_len {
                all.insert(
                    (0..n)
                        .filter(|i| mask & (1 << i) != 0)
                        .map(|i| s[i])
                        .collect::<Vec<_>>(),
                );
            }
        }
    }
    all.into_iter()
        .map(|p| {
            let sup = prefixspan::support(db, &p, None);
            (p, sup)
        })
        .filter(|(_, s)| *s >= min_support)
        .collect()
}

#[test]
fn prefixspan_reference_and_brute_force() {
    let db = mode_db();
    let pats = prefixspan::prefixspan(&db, 3, usize::MAX);
    assert_eq!(pats.len(), 12);
    let find = |items: &[&str]| pats.iter().find(|p| p.items == items).map(|p| p.support);
    assert_eq!(find(&["T+E+", "T+E0", "T0E-"]), Some(4));
    assert_eq!(find(&["T+E+", "T+E0", "T0E0"]), Some(3));
    let mut closed: Vec<(usize, Vec<&str>)> = prefixspan::closed(&pats)
        .into_iter()
        .map(|p| (p.support, p.items))
        .collect();
    closed.sort();
    assert_eq!(
        closed,
        vec![
            (3, vec!["T+E+", "T+E0", "T0E0"]),
            (3, vec!["T0E0", "T0E-"]),
            (4, vec!["T+E+", "T+E0", "T0E-"]),
            (4, vec!["T0E0"]),
        ]
    );
    for minsup in 1..=4 {
        for max_len in [1, 2, 3, 5] {
            let mut got: Vec<(Vec<&str>, usize)> = prefixspan::prefixspan(&db, minsup, max_len)
                .into_iter()
                .map(|Pattern { items, support }| (items, support))
                .collect();
            got.sort();
            assert_eq!(
                got,
                brute(&db, minsup, max_len),
                "minsup {minsup} max_len {max_len}"
            );
        }
    }
    // Gap constraint: adjacent only.
    let adj = prefixspan::prefixspan_gap(&db, 2, 3, 1);
    for p in &adj {
        assert_eq!(
            prefixspan::support(&db, &p.items, Some(1)),
            p.support,
            "{p:?}"
        );
    }
    assert!(
        adj.iter()
            .any(|p| p.items == ["T+E+", "T+E0"] && p.support == 3)
    );
    assert!(
        !adj.iter().any(|p| p.items == ["T+E+", "T0E-"]),
        "never adjacent"
    );
    assert_eq!(
        prefixspan::confidence(&db, &["T+E+", "T+E0"], &["T0E-"], None),
        Some(1.0)
    );
    // T+E+ is in all 4 sequences, followed by T0E0 in 3 of them (not in the third).
    assert_eq!(
        prefixspan::confidence(&db, &["T+E+"], &["T0E0"], None),
        Some(0.75)
    );
    assert_eq!(
        prefixspan::confidence(&db, &["T0E0"], &["T+E+"], None),
        Some(0.25)
    );
}

// ------------------------------------------------------------------------------------------------
// CLI: shearguard signal
// ------------------------------------------------------------------------------------------------

fn write_signal_csv(path: &std::path::Path, n: usize) -> (Vec<f64>, Vec<String>) {
    let (_, noisy) = dwt_signal();
    let mut text = String::from("t_s,throttle,elevator_deg,aileron_deg,rudder_deg,stick_shaker\n");
    let mut t_col = Vec::new();
    for i in 0..n {
        let t = format!("{:.2}", i as f64 * 0.1);
        text.push_str(&format!(
            "{t},{},{},{},{},{}\n",
            0.5 + 0.1 * noisy[i],
            noisy[i],
            -noisy[i] * 0.5,
            noisy[(i + 7) % n],
            i % 2
        ));
        t_col.push(t);
    }
    std::fs::write(path, text).unwrap();
    (noisy, t_col)
}

#[test]
fn cli_signal_denoise_and_mssa() {
    let dir = temp_dir("signal");
    let inp = dir.join("run.csv");
    let (noisy, t_col) = write_signal_csv(&inp, 400);
    let out = dir.join("den.csv");
    let stdout = ok(
        &dir,
        &[
            "signal",
            "denoise",
            "--in",
            s(&inp),
            "--out",
            s(&out),
            "--columns",
            "elevator_deg",
        ],
    );
    assert!(stdout.contains("elevator_deg: sigma [0.098940"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let input = std::fs::read_to_string(&inp).unwrap();
    let in_lines: Vec<&str> = input.lines().collect();
    assert_eq!(lines[0], in_lines[0]);
    let want = dwt::denoise(&noisy, &DenoiseConfig::default())
        .unwrap()
        .signal;
    for (i, (l, il)) in lines[1..].iter().zip(&in_lines[1..]).enumerate() {
        let c: Vec<&str> = l.split(',').collect();
        let ic: Vec<&str> = il.split(',').collect();
        assert_eq!(c[0], t_col[i]);
        assert_eq!(c.len(), 6);
        for k in [0, 1, 3, 4, 5] {
            assert_eq!(c[k], ic[k], "untouched column {k} line {}", i + 2);
        }
        assert_eq!(c[2].parse::<f64>().unwrap(), want[i], "round-trip exact");
    }
    // MSSA with the default columns (the four actuators), W-MSSA, JSON summary.
    let out2 = dir.join("mssa.csv");
    let js = ok(
        &dir,
        &[
            "signal",
            "mssa",
            "--in",
            s(&inp),
            "--out",
            s(&out2),
            "--denoise",
            "--components",
            "3",
            "--window",
            "20",
            "--json",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    assert_eq!(v["components"], 3);
    assert_eq!(v["columns"].as_array().unwrap().len(), 4);
    assert_eq!(v["singular_values"].as_array().unwrap().len(), 80);
    assert_eq!(v["denoise"][1].as_array().unwrap().len(), 4);
    let t = std::fs::read_to_string(&out2).unwrap();
    assert_eq!(t.lines().count(), 401);
    let human = ok(
        &dir,
        &[
            "signal",
            "mssa",
            "--in",
            s(&inp),
            "--out",
            s(&out2),
            "--gavish-donoho",
        ],
    );
    assert!(human.contains("MSSA of throttle,elevator_deg,aileron_deg,rudder_deg (400 samples, window 40, standardised)"), "{human}");
    assert!(human.contains("singular values ["), "{human}");
}

#[test]
fn cli_signal_errors_name_file_line_and_column() {
    let dir = temp_dir("signal-bad");
    let inp = dir.join("bad.csv");
    std::fs::write(&inp, "t_s,elevator_deg,flag\n0,1.0,0\n0.1,abc,1\n").unwrap();
    let out = dir.join("o.csv");
    let e = exits_2(
        &dir,
        &[
            "signal",
            "denoise",
            "--in",
            s(&inp),
            "--out",
            s(&out),
            "--columns",
            "elevator_deg",
        ],
    );
    assert!(
        e.contains("bad.csv:3: column `elevator_deg`: `abc` is not a number"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written on error");
    let e = exits_2(
        &dir,
        &["signal", "denoise", "--in", s(&inp), "--out", s(&out)],
    );
    assert!(
        e.contains("bad.csv:1: column `throttle`: default column missing"),
        "{e}"
    );
    let e = exits_2(
        &dir,
        &[
            "signal",
            "mssa",
            "--in",
            s(&inp),
            "--out",
            s(&out),
            "--columns",
            "nope",
        ],
    );
    assert!(
        e.contains("bad.csv:1: column `nope`: no such column"),
        "{e}"
    );
    std::fs::write(&inp, "t_s,elevator_deg\n0,1.0\n0.1,2.0,3\n").unwrap();
    let e = exits_2(
        &dir,
        &[
            "signal",
            "denoise",
            "--in",
            s(&inp),
            "--out",
            s(&out),
            "--columns",
            "elevator_deg",
        ],
    );
    assert!(e.contains("bad.csv:3: 3 fields, the header has 2"), "{e}");
    std::fs::write(&inp, "t_s,elevator_deg\n0,1.0\n0.1,2.0\n0.2,2.0\n").unwrap();
    let e = exits_2(
        &dir,
        &[
            "signal",
            "mssa",
            "--in",
            s(&inp),
            "--out",
            s(&out),
            "--columns",
            "elevator_deg",
        ],
    );
    assert!(
        e.contains("bad.csv:1: column `elevator_deg`: invalid window"),
        "{e}"
    );
    let e = exits_2(
        &dir,
        &[
            "signal",
            "mssa",
            "--in",
            s(&inp),
            "--out",
            s(&out),
            "--components",
            "2",
            "--energy",
            "0.9",
        ],
    );
    assert!(e.contains("cannot be used with"), "{e}");
    assert!(!out.exists());
}

#[test]
fn cli_signal_tree_and_prefixspan() {
    let dir = temp_dir("signal-tree");
    let (x, y) = cart_data();
    let mut text = String::from("x0,x1,mode\n");
    for (r, k) in x.iter().zip(&y) {
        text.push_str(&format!("{},{},{k}\n", r[0], r[1]));
    }
    let inp = dir.join("d.csv");
    std::fs::write(&inp, text).unwrap();
    let rules = ok(
        &dir,
        &[
            "signal",
            "tree",
            "--in",
            s(&inp),
            "--target",
            "mode",
            "--max-depth",
            "2",
        ],
    );
    let t = Tree::fit_classifier(&x, &y, None, &depth2()).unwrap();
    assert_eq!(
        rules,
        format!(
            "{}depth 2, 3 leaves\n",
            t.export_text(&["x0", "x1"], None, 2)
        )
    );
    let js = ok(
        &dir,
        &[
            "signal",
            "tree",
            "--in",
            s(&inp),
            "--target",
            "mode",
            "--max-depth",
            "2",
            "--json",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    assert_eq!(
        v["tree"]["nodes"][0]["threshold"].as_f64().unwrap(),
        t.nodes[0].threshold
    );
    assert_eq!(v["n_leaves"], 3);
    let e = exits_2(&dir, &["signal", "tree", "--in", s(&inp), "--target", "x0"]);
    assert!(
        e.contains("d.csv:2: column `x0`:") && e.contains("is not a non-negative integer"),
        "{e}"
    );
    let seq = dir.join("modes.txt");
    let db = mode_db();
    std::fs::write(
        &seq,
        db.iter()
            .map(|s| s.join(" "))
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .unwrap();
    let out = ok(
        &dir,
        &[
            "signal",
            "prefixspan",
            "--in",
            s(&seq),
            "--min-support",
            "3",
            "--closed",
        ],
    );
    let mut lines: Vec<&str> = out.lines().collect();
    lines.sort();
    assert_eq!(
        lines,
        vec![
            "3 T+E+ T+E0 T0E0",
            "3 T0E0 T0E-",
            "4 T+E+ T+E0 T0E-",
            "4 T0E0"
        ]
    );
}
