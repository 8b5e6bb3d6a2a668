//! The campaign's figures: the paper's time histories (states and actions of every controller
//! through `paper-nominal` and `paper-severe`, the paper's Figs 5–6 and 8–9) and the intensity
//! sweeps (minimum height and survival against the maximum downdraft, the paper's Fig. 7). A
//! controller named `optimal…` is drawn as the optimal bound (thick dashed black).

use crate::eval::campaign::{self, CampaignError, RunMetrics, Summary, SummaryRow};
use crate::plot::{self, LegendPosition, LineStyle, PlotError, XyPanel, XySeries};
use shearguard_core::scenario::{self, Scenario};
use shearguard_core::sim::{Outcome, Snapshot};
use shearguard_guidance::episode::{Flight, WarningMode};
use std::path::Path;

/// The scenarios of the time-history figures.
pub const PAPER_SCENARIOS: &[&str] = &["paper-nominal", "paper-severe"];

/// Every controller flown through one scenario.
#[derive(Debug, Clone)]
pub struct PaperFlights {
    /// The scenario.
    pub scenario: Scenario,
    /// `(controller spec, flight)`, in the controllers' order.
    pub flights: Vec<(String, Flight)>,
}

/// Whether `spec` names the optimal bound (`optimal` or `optimal:ARGS`).
pub fn is_optimal(spec: &str) -> bool {
    spec.split(':').next() == Some("optimal")
}

fn style_of(spec: &str, normal: LineStyle) -> LineStyle {
    if is_optimal(spec) {
        LineStyle::Bound
    } else {
        normal
    }
}

fn label_of(spec: &str) -> String {
    if is_optimal(spec) {
        format!("optimal bound ({spec})")
    } else {
        spec.to_string()
    }
}

/// Fly each controller through each of `scenarios` (in parallel on `jobs` threads, 0 = all),
/// with the scenario's own seeds (`fly(…, None)`).
///
/// # Errors
/// [`CampaignError`] naming the scenario or the controller.
pub fn fly_paper(
    scenarios: &[&str],
    controllers: &[String],
    warning: WarningMode,
    jobs: usize,
) -> Result<Vec<PaperFlights>, CampaignError> {
    campaign::check_controllers(controllers)?;
    let loaded: Vec<Scenario> = scenarios
        .iter()
        .map(|n| {
            scenario::load(n).map_err(|source| CampaignError::Scenario {
                case_id: n.to_string(),
                source: Box::new(source),
            })
        })
        .collect::<Result<_, _>>()?;
    let n_c = controllers.len();
    let flights = campaign::parallel_map(
        loaded.len() * n_c,
        jobs,
        &|i| {
            let sc = &loaded[i / n_c];
            campaign::fly_one(&controllers[i % n_c], &sc.name, sc, warning, None)
        },
        &|| {},
    )?;
    let mut it = flights.into_iter();
    Ok(loaded
        .into_iter()
        .map(|scenario| PaperFlights {
            scenario,
            flights: controllers.iter().cloned().zip(it.by_ref()).collect(),
        })
        .collect())
}

fn outcome_note(f: &Flight) -> String {
    let ep = &f.episode;
    match ep.outcome {
        Outcome::Running => Outcome::Running.label().to_string(),
        o => format!("{} at {:.1} s", o.label(), ep.end_time_s),
    }
}

type Channel<'a> = (&'a str, &'a dyn Fn(&Snapshot) -> f64);

fn history(
    path: &Path,
    pf: &PaperFlights,
    what: &str,
    channels: &[Channel],
) -> Result<(), PlotError> {
    let panels: Vec<XyPanel> = channels
        .iter()
        .map(|(y_label, f)| XyPanel {
            y_label: y_label.to_string(),
            series: pf
                .flights
                .iter()
                .enumerate()
                .map(|(k, (spec, fl))| XySeries {
                    label: format!("{} — {}", label_of(spec), outcome_note(fl)),
                    x: fl.episode.rows.iter().map(|r| r.snapshot.t_s).collect(),
                    y: fl.episode.rows.iter().map(|r| f(&r.snapshot)).collect(),
                    color: k,
                    style: style_of(spec, LineStyle::Solid),
                    y_interval: None,
                })
                .collect(),
            y_range: None,
            legend: LegendPosition::UpperRight,
        })
        .collect();
    let sc = &pf.scenario;
    let [a, b] = sc.encounter.window_s;
    let title = format!("{}: {what} (encounter {a:.0}–{b:.0} s shaded)", sc.name);
    plot::xy_chart(path, &title, "t (s)", &panels, Some(sc.encounter.window_s))
}

/// The states V, h, θ, φ, ψ of every controller through one scenario.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn states_figure(path: &Path, pf: &PaperFlights) -> Result<(), PlotError> {
    let d = f64::to_degrees;
    history(
        path,
        pf,
        "states",
        &[
            ("V TAS (m/s)", &|s| s.airspeed_mps),
            ("h (m)", &|s| s.height_m),
            ("θ pitch (deg)", &|s| d(s.euler.pitch_rad)),
            ("φ roll (deg)", &|s| d(s.euler.roll_rad)),
            ("ψ heading (deg)", &|s| d(s.euler.yaw_rad)),
        ],
    )
}

/// The actions δth, δe, δa, δr (actuator positions) of every controller through one scenario.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn actions_figure(path: &Path, pf: &PaperFlights) -> Result<(), PlotError> {
    let d = f64::to_degrees;
    history(
        path,
        pf,
        "actions",
        &[
            ("δth throttle (-)", &|s| s.actuators.throttle),
            ("δe elevator (deg)", &|s| d(s.actuators.elevator_rad)),
            ("δa aileron (deg)", &|s| d(s.actuators.aileron_rad)),
            ("δr rudder (deg)", &|s| d(s.actuators.rudder_rad)),
        ],
    )
}

/// The summary rows of each controller (in order), with intensities.
fn per_controller(summary: &Summary) -> Vec<(String, Vec<&SummaryRow>)> {
    summary
        .overall
        .iter()
        .map(|o| {
            (
                o.controller.clone(),
                summary
                    .by_intensity
                    .iter()
                    .filter(|r| r.controller == o.controller && r.max_downdraft_mps.is_some())
                    .collect(),
            )
        })
        .collect()
}

fn w_of(rows: &[&SummaryRow]) -> Vec<f64> {
    rows.iter().filter_map(|r| r.max_downdraft_mps).collect()
}

/// One intensity of one controller in the minimum-height figure.
#[derive(Debug, Clone, PartialEq)]
pub struct MinHeightRow {
    /// Maximum downdraft, m/s.
    pub max_downdraft_mps: f64,
    /// Runs.
    pub runs: usize,
    /// Runs survived.
    pub survived: usize,
    /// Mean minimum height of the runs that survived, m (`None`: none did).
    pub survivors_mean_m: Option<f64>,
    /// Lowest minimum height of the runs that survived, m.
    pub survivors_worst_m: Option<f64>,
}

/// One controller's data in the minimum-height figure. A failed run (crashed, stalled,
/// diverged) ended early, so its "minimum height" is the height where it ended, not a height it
/// kept: it is left out of the statistics and drawn on its own.
#[derive(Debug, Clone, PartialEq)]
pub struct MinHeightPoints {
    /// Controller spec.
    pub controller: String,
    /// Per intensity, ascending.
    pub rows: Vec<MinHeightRow>,
    /// The failed runs: `(maximum downdraft, height where the run ended)`, m/s and m.
    pub failed: Vec<(f64, f64)>,
}

/// The data of [`min_height_figure`]: per controller (in order of first appearance) and
/// intensity, the survivors' mean and lowest minimum height; the failed runs apart.
pub fn min_height_points(rows: &[RunMetrics]) -> Vec<MinHeightPoints> {
    let ws = campaign::intensities_of(rows);
    campaign::controllers_of(rows)
        .into_iter()
        .map(|c| {
            let mine: Vec<&RunMetrics> = rows.iter().filter(|r| r.controller == c).collect();
            let per = ws
                .iter()
                .filter_map(|&w| {
                    let at: Vec<&RunMetrics> = mine
                        .iter()
                        .copied()
                        .filter(|r| r.max_downdraft_mps == w)
                        .collect();
                    let kept: Vec<f64> = at
                        .iter()
                        .filter(|r| r.survived)
                        .map(|r| r.min_height_m)
                        .collect();
                    (!at.is_empty()).then(|| MinHeightRow {
                        max_downdraft_mps: w,
                        runs: at.len(),
                        survived: kept.len(),
                        survivors_mean_m: (!kept.is_empty())
                            .then(|| kept.iter().sum::<f64>() / kept.len() as f64),
                        survivors_worst_m: kept.iter().copied().reduce(f64::min),
                    })
                })
                .collect();
            let failed = mine
                .iter()
                .filter(|r| !r.survived)
                .map(|r| (r.max_downdraft_mps, r.min_height_m))
                .collect();
            MinHeightPoints {
                controller: c,
                rows: per,
                failed,
            }
        })
        .collect()
}

/// The figure's title: what is drawn, and that failed runs are apart.
pub const MIN_HEIGHT_TITLE: &str =
    "Min height vs max downdraft (survivors; hollow: failed runs, height at their end)";

/// The series of the minimum-height figure (see [`min_height_points`]): per controller the
/// survivors' mean (filled markers; no point where none survived), their lowest (dashed), and
/// each failed run as a hollow marker at the height where it ended.
pub fn min_height_series(points: &[MinHeightPoints]) -> Vec<XySeries> {
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let mut series = Vec::new();
    for (k, p) in points.iter().enumerate() {
        let x: Vec<f64> = p.rows.iter().map(|r| r.max_downdraft_mps).collect();
        series.push(XySeries {
            label: format!("{} — survivors' mean", label_of(&p.controller)),
            x: x.clone(),
            y: p.rows.iter().map(|r| nan(r.survivors_mean_m)).collect(),
            color: k,
            style: style_of(&p.controller, LineStyle::Markers),
            y_interval: None,
        });
        series.push(XySeries {
            label: format!("{} — survivors' lowest", label_of(&p.controller)),
            x,
            y: p.rows.iter().map(|r| nan(r.survivors_worst_m)).collect(),
            color: k,
            style: LineStyle::Dashed,
            y_interval: None,
        });
        if !p.failed.is_empty() {
            series.push(XySeries {
                label: format!(
                    "{} — failed run ({} of {}; height at its end)",
                    label_of(&p.controller),
                    p.failed.len(),
                    p.rows.iter().map(|r| r.runs).sum::<usize>()
                ),
                x: p.failed.iter().map(|f| f.0).collect(),
                y: p.failed.iter().map(|f| f.1).collect(),
                color: k,
                style: LineStyle::HollowMarkers,
                y_interval: None,
            });
        }
    }
    series
}

/// The intensity sweep: minimum height against the maximum downdraft, per controller, over the
/// runs that survived (mean and lowest); the failed runs drawn apart ([`min_height_series`]).
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn min_height_figure(path: &Path, rows: &[RunMetrics]) -> Result<(), PlotError> {
    let panel = XyPanel {
        y_label: "minimum height (m)".into(),
        series: min_height_series(&min_height_points(rows)),
        y_range: None,
        legend: LegendPosition::LowerLeft,
    };
    plot::xy_chart(
        path,
        MIN_HEIGHT_TITLE,
        "maximum downdraft (m/s)",
        &[panel],
        None,
    )
}

/// Survival rate (with its 95 % Wilson interval) against the maximum downdraft, per controller
/// (points offset slightly in x so the intervals do not hide each other).
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn survival_figure(path: &Path, summary: &Summary) -> Result<(), PlotError> {
    let groups = per_controller(summary);
    let ws = groups
        .iter()
        .flat_map(|(_, r)| w_of(r))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), w| {
            (a.min(w), b.max(w))
        });
    let span = if ws.1 > ws.0 { ws.1 - ws.0 } else { 1.0 };
    let n = groups.len() as f64;
    let series = groups
        .iter()
        .enumerate()
        .map(|(k, (spec, rows))| {
            let dx = (k as f64 - (n - 1.0) / 2.0) * span * 0.006;
            XySeries {
                label: label_of(spec),
                x: w_of(rows).iter().map(|w| w + dx).collect(),
                y: rows.iter().map(|r| 100.0 * r.survival_rate).collect(),
                color: k,
                style: style_of(spec, LineStyle::Markers),
                y_interval: Some(
                    rows.iter()
                        .map(|r| [100.0 * r.survival_ci95[0], 100.0 * r.survival_ci95[1]])
                        .collect(),
                ),
            }
        })
        .collect();
    let panel = XyPanel {
        y_label: "survival (%)".into(),
        series,
        y_range: Some([-3.0, 103.0]),
        legend: LegendPosition::LowerLeft,
    };
    plot::xy_chart(
        path,
        "Survival vs maximum downdraft (bars: 95 % Wilson interval)",
        "maximum downdraft (m/s)",
        &[panel],
        None,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run of `controller` at `w` m/s that survived (or not) with this minimum height.
    fn run(template: &RunMetrics, controller: &str, w: f64, survived: bool, h: f64) -> RunMetrics {
        let mut r = template.clone();
        r.controller = controller.into();
        r.max_downdraft_mps = w;
        r.survived = survived;
        r.outcome = if survived { "running" } else { "stalled" }.into();
        r.min_height_m = h;
        r
    }

    #[test]
    fn failed_runs_are_left_out_of_the_min_height_statistics_and_drawn_apart() {
        let f = |v: f64| serde_json::json!(v);
        let mut template = serde_json::json!({
            "case_index": 0, "controller": "", "case_id": "c", "base": "paper-severe",
            "crossing": "right", "seed": 1, "outcome": "running", "survived": true,
            "phase": "approach", "burst_model": "vortex-ring", "model_error": "none",
            "sensors": "truth",
        });
        for k in [
            "max_downdraft_mps",
            "radius_m",
            "lateral_offset_m",
            "turbulence_w20_kt",
            "end_time_s",
            "min_height_m",
            "min_airspeed_mps",
            "max_alpha_deg",
            "time_above_shaker_s",
            "peak_abs_pitch_deg",
            "peak_abs_roll_deg",
            "peak_abs_yaw_change_deg",
            "max_throttle_rate_per_s",
            "max_elevator_rate_degps",
            "max_aileron_rate_degps",
            "max_rudder_rate_degps",
            "mass_kg",
        ] {
            template[k] = f(0.0);
        }
        let t: &RunMetrics = &serde_json::from_value(template).unwrap();
        // At 18 m/s every pid run stalls high up (480 m, 470 m: the height at the stall); the
        // procedure survives both, lower. At 8 m/s both survive.
        let rows = vec![
            run(t, "procedure", 8.0, true, 460.0),
            run(t, "pid", 8.0, true, 455.0),
            run(t, "procedure", 18.0, true, 400.0),
            run(t, "procedure", 18.0, true, 420.0),
            run(t, "pid", 18.0, false, 480.0),
            run(t, "pid", 18.0, false, 470.0),
            run(t, "pid", 22.0, true, 300.0),
            run(t, "pid", 22.0, false, 490.0),
        ];
        // What the figure drew before: the mean over all runs puts pid highest at 18 m/s.
        let s = campaign::summarize(&rows);
        let all_runs = |c: &str| {
            s.by_intensity
                .iter()
                .find(|r| r.controller == c && r.max_downdraft_mps == Some(18.0))
                .unwrap()
                .min_height_mean_m
        };
        assert!(all_runs("pid") > all_runs("procedure"));

        let p = min_height_points(&rows);
        assert_eq!(p.len(), 2);
        let (procedure, pid) = (&p[0], &p[1]);
        assert_eq!(procedure.controller, "procedure");
        let at = |p: &MinHeightPoints, w: f64| {
            p.rows
                .iter()
                .find(|r| r.max_downdraft_mps == w)
                .unwrap()
                .clone()
        };
        assert_eq!(at(procedure, 18.0).survivors_mean_m, Some(410.0));
        assert_eq!(at(procedure, 18.0).survivors_worst_m, Some(400.0));
        let pid18 = at(pid, 18.0);
        assert_eq!((pid18.runs, pid18.survived), (2, 0));
        assert_eq!(pid18.survivors_mean_m, None, "no survivor, no statistic");
        let pid22 = at(pid, 22.0);
        assert_eq!(
            pid22.survivors_mean_m,
            Some(300.0),
            "the stall at 490 m left out"
        );
        assert_eq!(
            pid.failed,
            vec![(18.0, 480.0), (18.0, 470.0), (22.0, 490.0)]
        );

        // The series: pid's mean has no point at 18 m/s; its failed runs are hollow markers,
        // labelled as such, at the heights where they ended.
        let series = min_height_series(&p);
        let mean = series
            .iter()
            .find(|s| s.label == "pid — survivors' mean")
            .unwrap();
        let k18 = mean.x.iter().position(|&w| w == 18.0).unwrap();
        assert!(mean.y[k18].is_nan());
        // Highest survivors' mean at 18 m/s: the procedure's, the only one drawn.
        let best18 = series
            .iter()
            .filter(|s| s.label.ends_with("survivors' mean"))
            .filter_map(|s| {
                let k = s.x.iter().position(|&w| w == 18.0)?;
                s.y[k].is_finite().then(|| (s.label.clone(), s.y[k]))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert_eq!(best18, ("procedure — survivors' mean".to_string(), 410.0));
        let failed = series
            .iter()
            .find(|s| s.style == LineStyle::HollowMarkers)
            .unwrap();
        assert_eq!(failed.label, "pid — failed run (3 of 5; height at its end)");
        assert_eq!(failed.y, vec![480.0, 470.0, 490.0]);
        assert!(
            series
                .iter()
                .filter(|s| s.label.starts_with("procedure"))
                .all(|s| s.style != LineStyle::HollowMarkers),
            "no failed procedure run"
        );
        assert!(MIN_HEIGHT_TITLE.contains("survivors") && MIN_HEIGHT_TITLE.contains("hollow"));
        // And it draws.
        let dir = std::env::temp_dir().join(format!("sg-minh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let png = dir.join("min-height.png");
        min_height_figure(&png, &rows).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 1000);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
