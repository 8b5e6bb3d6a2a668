//! Summaries: survival with Wilson intervals, per-controller rows, the axis tables (height band, intensity, mass, phase), `summary.md` and `summary.json`.

use super::*;

/// The Wilson score interval for `k` successes in `n` trials at normal quantile `z`
/// (`[0, 1]` for `n = 0`).
pub fn wilson_interval(k: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let n = n as f64;
    let p = k as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// One line of the summary: a controller at one intensity (or over all).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// Controller spec.
    pub controller: String,
    /// Maximum downdraft, m/s (`None`: all intensities).
    pub max_downdraft_mps: Option<f64>,
    /// Runs.
    pub runs: usize,
    /// Runs survived.
    pub survived: usize,
    /// Of those, runs that ended landed on the runway (the landing rule of an approach).
    #[serde(default)]
    pub landed: usize,
    /// Survival rate.
    pub survival_rate: f64,
    /// Its 95 % Wilson score interval.
    pub survival_ci95: [f64; 2],
    /// Mean of the minimum heights, m.
    pub min_height_mean_m: f64,
    /// Lowest minimum height, m.
    pub min_height_worst_m: f64,
    /// Lowest minimum airspeed, m/s.
    pub min_airspeed_worst_mps: f64,
    /// Runs that ended crashed, stalled, diverged.
    pub failures: [usize; 3],
    /// Mean height lost after the warning over the runs with a warning, m (`None`: none).
    #[serde(default)]
    pub height_lost_mean_m: Option<f64>,
    /// The same over the runs that survived, m.
    #[serde(default)]
    pub height_lost_mean_survived_m: Option<f64>,
    /// Monitored runs with a warning (escapes), and those in which the α protection limited
    /// the elevator.
    #[serde(default)]
    pub alpha_engaged: Option<[usize; 2]>,
    /// Mean time with the throttle raised by the thrust rule over the monitored runs, s.
    #[serde(default)]
    pub thrust_time_mean_s: Option<f64>,
}

/// The survived count of a summary table, with the landings among them in brackets.
fn survived_cell(r: &SummaryRow) -> String {
    if r.landed > 0 {
        format!("{} ({} landed)", r.survived, r.landed)
    } else {
        r.survived.to_string()
    }
}

impl SummaryRow {
    fn of(controller: &str, w: Option<f64>, rows: &[&RunMetrics]) -> Self {
        let runs = rows.len();
        let survived = rows.iter().filter(|r| r.survived).count();
        let mean = rows.iter().map(|r| r.min_height_m).sum::<f64>() / runs.max(1) as f64;
        Self {
            controller: controller.to_string(),
            max_downdraft_mps: w,
            runs,
            survived,
            landed: rows.iter().filter(|r| r.outcome == "landed").count(),
            survival_rate: survived as f64 / runs.max(1) as f64,
            survival_ci95: wilson_interval(survived, runs, Z_95),
            min_height_mean_m: mean,
            min_height_worst_m: rows
                .iter()
                .map(|r| r.min_height_m)
                .fold(f64::INFINITY, f64::min),
            min_airspeed_worst_mps: rows
                .iter()
                .map(|r| r.min_airspeed_mps)
                .fold(f64::INFINITY, f64::min),
            failures: ["crashed", "stalled", "diverged"]
                .map(|o| rows.iter().filter(|r| r.outcome == o).count()),
            height_lost_mean_m: mean_of(rows.iter().filter_map(|r| r.height_lost_after_warning_m)),
            height_lost_mean_survived_m: mean_of(
                rows.iter()
                    .filter(|r| r.survived)
                    .filter_map(|r| r.height_lost_after_warning_m),
            ),
            alpha_engaged: {
                // Over the escapes (monitored runs with a warning).
                let monitored: Vec<bool> = rows
                    .iter()
                    .filter(|r| r.warning_s.is_some())
                    .filter_map(|r| r.rta_alpha_engaged)
                    .collect();
                (!monitored.is_empty())
                    .then(|| [monitored.len(), monitored.iter().filter(|&&e| e).count()])
            },
            thrust_time_mean_s: mean_of(rows.iter().filter_map(|r| r.rta_thrust_time_s)),
        }
    }
}

/// The mean of `xs` (`None` when empty).
fn mean_of(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (n, sum) = xs.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    (n > 0).then(|| sum / n as f64)
}

/// How a campaign was run (for the summary's provenance and `campaign.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignInfo {
    /// Suite name and file.
    pub suite: String,
    /// Controller specs.
    pub controllers: Vec<String>,
    /// Warning mode.
    pub warning: WarningMode,
    /// Cases flown.
    pub cases: usize,
    /// Seeds per case.
    pub seeds_per_case: usize,
    /// The shard (`I/N`), `all`, or `merged from N`.
    pub shard: String,
    /// Runs.
    pub runs: usize,
    /// Wall time, s (summed over merged shards).
    pub wall_s: f64,
    /// Runs per second of wall time.
    pub runs_per_s: f64,
    /// Worker threads.
    pub jobs: usize,
    /// Machine description(s).
    pub machine: String,
    /// Git revision(s) of the build.
    pub git_revision: String,
}

impl CampaignInfo {
    /// The info of `result` run from `spec` on this machine with this build.
    pub fn new(suite: &str, spec: &CampaignSpec, result: &CampaignResult) -> Self {
        Self {
            suite: suite.to_string(),
            controllers: spec.controllers.clone(),
            warning: spec.warning,
            cases: result.cases,
            seeds_per_case: spec.seeds_per_case,
            shard: spec
                .shard
                .map(|s| s.to_string())
                .unwrap_or_else(|| "all".into()),
            runs: result.rows.len(),
            wall_s: result.wall_s,
            runs_per_s: result.runs_per_s,
            jobs: result.jobs,
            machine: shearguard_core::host::machine(),
            git_revision: shearguard_core::host::GIT_REVISION.to_string(),
        }
    }

    /// The info of a merge of `parts` into `runs` rows: wall times summed, distinct machines
    /// and revisions listed.
    pub fn merged(parts: &[CampaignInfo], runs: usize) -> Self {
        let distinct = |f: &dyn Fn(&CampaignInfo) -> String| {
            let mut v: Vec<String> = Vec::new();
            for p in parts {
                let s = f(p);
                if !v.contains(&s) {
                    v.push(s);
                }
            }
            v.join("; ")
        };
        let wall_s: f64 = parts.iter().map(|p| p.wall_s).sum();
        let mut controllers: Vec<String> = Vec::new();
        for c in parts.iter().flat_map(|p| &p.controllers) {
            if !controllers.contains(c) {
                controllers.push(c.clone());
            }
        }
        Self {
            suite: distinct(&|p| p.suite.clone()),
            controllers,
            warning: parts.first().map(|p| p.warning).unwrap_or_default(),
            cases: parts.iter().map(|p| p.cases).sum(),
            seeds_per_case: parts.iter().map(|p| p.seeds_per_case).max().unwrap_or(1),
            shard: format!("merged from {}", parts.len()),
            runs,
            wall_s,
            runs_per_s: runs as f64 / wall_s.max(1e-9),
            jobs: parts.iter().map(|p| p.jobs).max().unwrap_or(0),
            machine: distinct(&|p| p.machine.clone()),
            git_revision: distinct(&|p| p.git_revision.clone()),
        }
    }
}

/// The campaign summary: per controller and intensity, and overall per controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Per controller (in order of first appearance) and intensity (ascending).
    pub by_intensity: Vec<SummaryRow>,
    /// One per controller, over all intensities.
    pub overall: Vec<SummaryRow>,
    /// How the campaign was run, when known.
    pub campaign: Option<CampaignInfo>,
    /// Per-axis tables (height band, phase, intensity bin, burst model, mass, model error,
    /// sensors, turbulence), each only when the runs take more than one value on that axis.
    #[serde(default)]
    pub axes: Vec<AxisTable>,
}

/// One per-axis table: per bin of the axis, per controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisTable {
    /// The axis (`height band`, `phase`, …).
    pub axis: String,
    /// The bins, in order.
    pub bins: Vec<String>,
    /// `(bin, row)`: the row's `max_downdraft_mps` is `None`.
    pub rows: Vec<(String, SummaryRow)>,
}

/// The height band of a run: from the height at the warning (`no warning` without one).
pub fn height_band(r: &RunMetrics) -> String {
    match r.warning_height_m {
        None => "no warning".to_string(),
        Some(h) => {
            let ft = shearguard_core::units::m_to_ft(h);
            let band = if ft < 500.0 {
                "< 500 ft"
            } else if ft < 1000.0 {
                "500-1000 ft"
            } else if ft < 1500.0 {
                "1000-1500 ft"
            } else {
                ">= 1500 ft"
            };
            band.to_string()
        }
    }
}

/// The intensity bin of a run (5 m/s wide, `[lo, hi)`).
pub fn intensity_bin(r: &RunMetrics) -> String {
    let lo = (r.max_downdraft_mps / 5.0).floor() * 5.0;
    format!("{lo:.0}-{:.0} m/s", lo + 5.0)
}

/// The mass bin of a run (4 t wide).
pub(super) fn mass_bin(r: &RunMetrics) -> String {
    let lo = (r.mass_kg / 4000.0).floor() * 4.0;
    format!("{lo:.0}-{:.0} t", lo + 4.0)
}

/// The bin of a run on one axis.
pub type BinOf = fn(&RunMetrics) -> String;

/// The axes of the per-axis tables: name and the bin of a run.
pub const AXES: &[(&str, BinOf)] = &[
    ("height band (at the warning)", height_band),
    ("phase", |r| r.phase.clone()),
    ("intensity", intensity_bin),
    ("burst model", |r| r.burst_model.clone()),
    ("mass", mass_bin),
    ("model error", |r| r.model_error.clone()),
    ("sensors", |r| r.sensors.clone()),
    ("turbulence W20 (kt)", |r| {
        format!("{}", r.turbulence_w20_kt)
    }),
];

/// The per-axis tables of `rows` (axes with a single bin are left out).
pub fn axis_tables(rows: &[RunMetrics]) -> Vec<AxisTable> {
    let controllers = controllers_of(rows);
    let mut out = Vec::new();
    for (axis, bin_of) in AXES {
        let mut bins: Vec<String> = Vec::new();
        for r in rows {
            let b = bin_of(r);
            if !bins.contains(&b) {
                bins.push(b);
            }
        }
        if bins.len() < 2 {
            continue;
        }
        bins.sort_by(|a, b| {
            natural_key(a)
                .partial_cmp(&natural_key(b))
                .unwrap_or(a.cmp(b))
        });
        let mut table = Vec::new();
        for b in &bins {
            for c in &controllers {
                let at: Vec<&RunMetrics> = rows
                    .iter()
                    .filter(|r| &r.controller == c && &bin_of(r) == b)
                    .collect();
                if !at.is_empty() {
                    table.push((b.clone(), SummaryRow::of(c, None, &at)));
                }
            }
        }
        out.push(AxisTable {
            axis: (*axis).to_string(),
            bins,
            rows: table,
        });
    }
    out
}

/// Sort key of a bin label: its leading number if it has one (`< 500 ft` first), else the text.
pub(super) fn natural_key(s: &str) -> (f64, String) {
    let t = s.trim_start_matches(['<', '>', '=', ' ']);
    let num: String = t
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    let mut k = num.parse::<f64>().unwrap_or(f64::INFINITY);
    if s.starts_with('<') {
        k -= 0.5;
    }
    (k, s.to_string())
}

/// The controllers of `rows` in order of first appearance.
pub fn controllers_of(rows: &[RunMetrics]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if !v.contains(&r.controller) {
            v.push(r.controller.clone());
        }
    }
    v
}

/// The distinct intensities (maximum downdrafts) of `rows`, ascending.
pub fn intensities_of(rows: &[RunMetrics]) -> Vec<f64> {
    let mut w: Vec<f64> = rows.iter().map(|r| r.max_downdraft_mps).collect();
    w.sort_by(f64::total_cmp);
    w.dedup();
    w
}

/// Summarise runs.
pub fn summarize(rows: &[RunMetrics]) -> Summary {
    let mut by_intensity = Vec::new();
    let mut overall = Vec::new();
    let ws = intensities_of(rows);
    for c in controllers_of(rows) {
        let mine: Vec<&RunMetrics> = rows.iter().filter(|r| r.controller == c).collect();
        for &w in &ws {
            let at: Vec<&RunMetrics> = mine
                .iter()
                .copied()
                .filter(|r| r.max_downdraft_mps == w)
                .collect();
            if !at.is_empty() {
                by_intensity.push(SummaryRow::of(&c, Some(w), &at));
            }
        }
        overall.push(SummaryRow::of(&c, None, &mine));
    }
    Summary {
        by_intensity,
        overall,
        campaign: None,
        axes: axis_tables(rows),
    }
}

impl Summary {
    /// The summary as Markdown: provenance, then one table (each controller's intensities, then
    /// its overall line in bold).
    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Campaign summary\n");
        if let Some(c) = &self.campaign {
            let _ = writeln!(
                s,
                "Suite `{}`, {} cases × {} controllers ({}) × {} seed(s) per case, shard {}, warning {}.\n",
                c.suite,
                c.cases,
                c.controllers.len(),
                c.controllers.join(", "),
                c.seeds_per_case,
                c.shard,
                format!("{:?}", c.warning).to_lowercase()
            );
            let _ = writeln!(
                s,
                "{} runs in {:.2} s wall = **{:.1} runs/s** on {} worker thread(s); machine: {}; git revision {}.\n",
                c.runs, c.wall_s, c.runs_per_s, c.jobs, c.machine, c.git_revision
            );
        }
        let _ = writeln!(
            s,
            "Survived = outcome `survived` (flying at the end of the episode: no crash, stall or divergence) \
             or `landed` (a touch-down on the runway within the landing rule, docs/envelope.md#landing; \
             their number in brackets); CI = 95 % Wilson score interval. Heights are above the runway.\n"
        );
        let _ = writeln!(
            s,
            "| controller | max downdraft (m/s) | runs | survived | survival | 95 % CI | min height mean (m) | min height worst (m) | min airspeed worst (m/s) | crashed / stalled / diverged |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|");
        let line = |s: &mut String, r: &SummaryRow| {
            let (c, w) = match r.max_downdraft_mps {
                Some(w) => (r.controller.clone(), format!("{w}")),
                None => (format!("**{}**", r.controller), "**all**".to_string()),
            };
            let _ = writeln!(
                s,
                "| {c} | {w} | {} | {} | {:.1} % | [{:.1}, {:.1}] % | {:.1} | {:.1} | {:.1} | {} / {} / {} |",
                r.runs,
                survived_cell(r),
                100.0 * r.survival_rate,
                100.0 * r.survival_ci95[0],
                100.0 * r.survival_ci95[1],
                r.min_height_mean_m,
                r.min_height_worst_m,
                r.min_airspeed_worst_mps,
                r.failures[0],
                r.failures[1],
                r.failures[2]
            );
        };
        for o in &self.overall {
            for r in self
                .by_intensity
                .iter()
                .filter(|r| r.controller == o.controller)
            {
                line(&mut s, r);
            }
            line(&mut s, o);
        }
        if self.overall.iter().any(|o| o.height_lost_mean_m.is_some()) {
            let _ = writeln!(
                s,
                "\n## After the warning\n\nHeight lost = height at the warning − lowest height from the warning on; \
                 α protection = escapes (monitored runs with a warning) in which the monitor's α protection limited the elevator; \
                 thrust rule = mean time with the throttle raised by the monitor's thrust rule. \
                 Paired comparisons with intervals: `python3 scripts/compare.py`.\n"
            );
            let _ = writeln!(
                s,
                "| controller | mean height lost (m) | mean height lost, survived (m) | α protection engaged | thrust rule (s) |"
            );
            let _ = writeln!(s, "|---|---:|---:|---:|---:|");
            let opt = |x: Option<f64>| x.map_or_else(|| "–".to_string(), |x| format!("{x:.1}"));
            for o in &self.overall {
                let alpha = o.alpha_engaged.map_or_else(
                    || "–".to_string(),
                    |[n, k]| format!("{k} / {n} ({:.1} %)", 100.0 * k as f64 / n.max(1) as f64),
                );
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {alpha} | {} |",
                    o.controller,
                    opt(o.height_lost_mean_m),
                    opt(o.height_lost_mean_survived_m),
                    opt(o.thrust_time_mean_s)
                );
            }
        }
        for t in &self.axes {
            let _ = writeln!(s, "\n## By {}\n", t.axis);
            let _ = writeln!(
                s,
                "| {} | controller | runs | survived | survival | 95 % CI | min height mean (m) | min height worst (m) | crashed / stalled / diverged |",
                t.axis
            );
            let _ = writeln!(s, "|---|---|---:|---:|---:|---|---:|---:|---:|");
            for (b, r) in &t.rows {
                let _ = writeln!(
                    s,
                    "| {b} | {} | {} | {} | {:.1} % | [{:.1}, {:.1}] % | {:.1} | {:.1} | {} / {} / {} |",
                    r.controller,
                    r.runs,
                    survived_cell(r),
                    100.0 * r.survival_rate,
                    100.0 * r.survival_ci95[0],
                    100.0 * r.survival_ci95[1],
                    r.min_height_mean_m,
                    r.min_height_worst_m,
                    r.failures[0],
                    r.failures[1],
                    r.failures[2]
                );
            }
        }
        s
    }
}
