//! The campaign's figures: the paper's time histories (states and actions of every controller
//! through `paper-nominal` and `paper-severe`, the seed's Figs 5–6 and 8–9) and the intensity
//! sweeps (minimum height and survival against the maximum downdraft, the seed's Fig. 7). A
//! controller named `optimal…` is drawn as the optimal bound (thick dashed black).

use crate::eval::campaign::{self, CampaignError, Summary, SummaryRow};
use crate::plot::{self, LegendPosition, LineStyle, PlotError, XyPanel, XySeries};
use shearguard_core::scenario::{self, Scenario};
use shearguard_core::sim::Snapshot;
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
    match campaign::outcome_name(ep.outcome) {
        "running" => "survived".to_string(),
        o => format!("{o} at {:.1} s", ep.end_time_s),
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

/// The intensity sweep: minimum height (mean over the cases, and the worst case) against the
/// maximum downdraft, per controller.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn min_height_figure(path: &Path, summary: &Summary) -> Result<(), PlotError> {
    let mut series = Vec::new();
    for (k, (spec, rows)) in per_controller(summary).into_iter().enumerate() {
        let x = w_of(&rows);
        series.push(XySeries {
            label: format!("{} — mean", label_of(&spec)),
            x: x.clone(),
            y: rows.iter().map(|r| r.min_height_mean_m).collect(),
            color: k,
            style: style_of(&spec, LineStyle::Markers),
            y_interval: None,
        });
        series.push(XySeries {
            label: format!("{} — worst case", label_of(&spec)),
            x,
            y: rows.iter().map(|r| r.min_height_worst_m).collect(),
            color: k,
            style: LineStyle::Dashed,
            y_interval: None,
        });
    }
    let panel = XyPanel {
        y_label: "minimum height (m)".into(),
        series,
        y_range: None,
        legend: LegendPosition::LowerLeft,
    };
    plot::xy_chart(
        path,
        "Min height vs max downdraft (mean over cases; dashed: worst case; a stall ends a run early)",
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
