//! What σ — the running RMS of the negative instantaneous-F fluctuation that the detector's
//! gust-adaptive levels scale with — is on training flights: at the samples where the sensed
//! 1-km mean F reaches its published level (0.105) while armed, on windshear-free flights and
//! on hazardous draws. The data behind the 1-km mean's σ dead band
//! (`f_mean_noise_deadband`, docs/algorithms.md#the-seventh-grid-a-dead-band-on-the-1-km-means-sigma).
//!
//! ```sh
//! cargo run --release --example detector_sigma -- \
//!   --nuisance nuisance-train,nuisance-train-seeds --hazard ops-train --draws 300 \
//!   --detector policies/ops/detector/search-6/chosen.toml --out sigma.csv
//! ```
//!
//! One row a flight: the case, its W20 turbulence (kt, as the case states or draws it), its
//! peak true 1-km F, the hazard onset (true 1-km F first at 0.105), σ at the onset, and over
//! the armed samples whose *sensed* 1-km F is at or above 0.105: their count, σ at the first,
//! the least σ among them and the sensed 1-km F's peak. Training suites only: the detector's
//! settings are never chosen on the frozen test suites. `--level L` counts the samples at or
//! above L instead of 0.105 (e.g. 0.084, the search margin's floor).

use anyhow::{Context, Result, bail};
use shearguard::contract::detector::{DetectorConfig, Warning, WarningState};
use shearguard::eval::alerts::{self, PassiveFlight};
use shearguard::eval::campaign;
use shearguard::scenario::{self, SuiteCase};
use shearguard::wind::ffactor::F_WARNING_THRESHOLD;
use std::path::PathBuf;

/// σ on one flight under `cfg` (its σ time constant; both gains are what it states), at the
/// armed samples whose sensed 1-km F is at or above `level`.
fn row(kind: &str, case: &SuiteCase, f: &PassiveFlight, cfg: DetectorConfig, level: f64) -> String {
    let cfg = DetectorConfig {
        armed_below_m: f.armed_below_m,
        ..cfg
    };
    let mut w = WarningState::new(Warning::Detector(cfg));
    let mut at_onset = None;
    let (mut over, mut first, mut least, mut peak) = (0usize, None, f64::INFINITY, f64::NAN);
    for o in &f.seen {
        w.update(o);
        let s = w.f_noise_sigma().unwrap_or(f64::NAN);
        if at_onset.is_none() && f.hazard_s.is_some_and(|h| o.t_s + 1e-9 >= h) {
            at_onset = Some(s);
        }
        if o.height_m < cfg.armed_below_m && o.f_factor_1km.is_finite() {
            peak = if peak.is_nan() {
                o.f_factor_1km
            } else {
                peak.max(o.f_factor_1km)
            };
            if o.f_factor_1km >= level {
                over += 1;
                first.get_or_insert(s);
                least = least.min(s);
            }
        }
    }
    let o = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.4}"));
    format!(
        "{kind},{},{},{:.4},{},{},{over},{},{},{}\n",
        case.id,
        case.overrides
            .turbulence_w20_kt
            .map_or(String::new(), |v| format!("{v:.1}")),
        f.peak_f_1km,
        o(f.hazard_s),
        o(at_onset),
        o(first),
        o(least.is_finite().then_some(least)),
        o(peak.is_finite().then_some(peak)),
    )
}

fn main() -> Result<()> {
    let (mut nuisance, mut hazard, mut draws, mut detector, mut out) =
        (Vec::new(), None, 300u64, None, None);
    let mut level = F_WARNING_THRESHOLD;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut v = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--nuisance" => nuisance = v()?.split(',').map(str::to_string).collect(),
            "--hazard" => hazard = Some(v()?),
            "--draws" => draws = v()?.parse().context("--draws")?,
            "--detector" => detector = Some(PathBuf::from(v()?)),
            "--out" => out = Some(PathBuf::from(v()?)),
            "--level" => level = v()?.parse().context("--level")?,
            _ => bail!("unknown argument {a}"),
        }
    }
    let out = out.context("--out FILE is required")?;
    let cfg = match &detector {
        Some(p) => {
            #[derive(serde::Deserialize)]
            #[serde(deny_unknown_fields)]
            struct File {
                detector: DetectorConfig,
            }
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let f: File =
                toml::from_str(&text).with_context(|| format!("parsing {}", p.display()))?;
            f.detector
                .validate(0.1)
                .with_context(|| format!("in {}", p.display()))?;
            f.detector
        }
        None => DetectorConfig::default(),
    };
    if cfg.f_noise_gain <= 0.0 && cfg.f_mean_noise_gain <= 0.0 {
        bail!("the detector has no gust-adaptive gain: its σ is not computed");
    }
    let mut csv = String::from(
        "kind,case_id,w20_kt,peak_true_f_1km,hazard_s,sigma_at_onset,sensed_over_samples,sigma_first_over,sigma_least_over,sensed_f_1km_peak\n",
    );
    let mut sets: Vec<(&str, Vec<SuiteCase>)> = Vec::new();
    for name in &nuisance {
        let (suite, _) =
            scenario::load_suite(name).with_context(|| format!("loading suite `{name}`"))?;
        sets.push(("nuisance", suite.expand()));
    }
    if let Some(h) = &hazard {
        let cases = scenario::load_training_mixture(h)
            .with_context(|| format!("loading `{h}` as a training distribution"))?
            .draw_cases((1..=draws).map(|k| campaign::DRAW_SEED_BASE + k));
        sets.push(("hazard", cases));
    }
    for (kind, cases) in &sets {
        let flights = alerts::fly_passive_cases(cases, 0).context("flying")?;
        for (c, f) in cases.iter().zip(&flights) {
            csv += &row(kind, c, f, cfg, level);
        }
        eprintln!("{kind}: {} flights", flights.len());
    }
    shearguard::fsutil::write_atomic(&out, csv.as_bytes())
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
