//! The detector's settings chosen by a stated search on training draws
//! (docs/algorithms.md#choosing-the-detectors-settings): every combination of a grid of
//! `[detector]` values is scored on passive flights of a windshear-free training suite
//! (nuisance warnings) and of hazard training draws (late or missing warnings), and the rule
//! below picks one. The flights are flown once; each candidate only re-runs the pure detector
//! over the recorded observations.
//!
//! **The rule**: the fewest nuisance warnings *with a margin* (the candidate's F terms' levels,
//! gust-adaptive gains and holds lowered by [`MARGIN`]: a setting that is silent only at
//! the edge of the training flights is not trusted on manoeuvres it has not seen); then the
//! fewest nuisance warnings as set; among those, the fewest *hazard misses* (a hazardous draw — true 1-km F reaching 0.105 — with no warning
//! by [`MAX_LATER_S`] after the paper's trigger, or after the hazard onset where the paper's
//! trigger is silent before ground contact; a warning after ground contact counts as none); then the earliest median lead; then the
//! grid's order (the first listed values win a tie).

use super::{AlertRow, MAX_LATER_S, PassiveFlight, alert_row, default_warning};
use serde::Serialize;
use shearguard_core::contract::detector::DetectorConfig;

/// The nuisance margin: the three F terms' levels, gust-adaptive gains and holds
/// × (1 − MARGIN) — the instantaneous, the smoothed and the 1-km mean F (the terms the search
/// chooses; the energy-loss level is the paper's, not searched), and the 1-km mean's σ dead
/// band × (1 + MARGIN) (the wider band is the more sensitive setting). Until the fifth grid
/// (`policies/ops/detector/grid-5.toml`) the 1-km mean was not searched and the margin left it
/// at its level; `tune.csv` of the earlier grids was scored so.
pub const MARGIN: f64 = 0.2;

/// `cfg` with the margin taken off (module docs).
pub fn with_margin(cfg: DetectorConfig) -> DetectorConfig {
    let k = 1.0 - MARGIN;
    DetectorConfig {
        f_instant_at_least: cfg.f_instant_at_least * k,
        f_instant_hold_s: cfg.f_instant_hold_s * k,
        f_smoothed_at_least: cfg.f_smoothed_at_least * k,
        f_smoothed_hold_s: cfg.f_smoothed_hold_s * k,
        f_noise_gain: cfg.f_noise_gain * k,
        f_mean_at_least: cfg.f_mean_at_least * k,
        f_mean_hold_s: cfg.f_mean_hold_s * k,
        f_mean_noise_gain: cfg.f_mean_noise_gain * k,
        // The dead band the other way: a wider band leaves more σ unanswered (the level
        // nearer its floor), the more sensitive setting.
        f_mean_noise_deadband: cfg.f_mean_noise_deadband * (1.0 + MARGIN),
        ..cfg
    }
}

/// A bad search grid: the key and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("grid key `{key}`: {reason}")]
pub struct GridError {
    /// The key (`detector.NAME`).
    pub key: String,
    /// Why.
    pub reason: String,
}

/// Every combination of `grid` (detector keys to lists of values) over the defaults, in order
/// (the last key varies fastest). Each is validated for observations `sample_period_s` apart.
///
/// # Errors
/// [`GridError`] for a key that is not a detector key, an empty or non-list value, or a
/// combination the detector refuses.
pub fn expand_grid(
    grid: &toml::Table,
    sample_period_s: f64,
) -> Result<Vec<(toml::Table, DetectorConfig)>, GridError> {
    let mut combos: Vec<toml::Table> = vec![toml::Table::new()];
    for (key, values) in grid {
        let list = values.as_array().ok_or_else(|| GridError {
            key: key.clone(),
            reason: "must be a list of values".into(),
        })?;
        if list.is_empty() {
            return Err(GridError {
                key: key.clone(),
                reason: "the list is empty".into(),
            });
        }
        combos = combos
            .into_iter()
            .flat_map(|c| {
                list.iter().map(move |v| {
                    let mut c = c.clone();
                    c.insert(key.clone(), v.clone());
                    c
                })
            })
            .collect();
    }
    combos
        .into_iter()
        .map(|c| {
            let cfg: DetectorConfig =
                c.clone()
                    .try_into()
                    .map_err(|e: toml::de::Error| GridError {
                        key: c.keys().cloned().collect::<Vec<_>>().join(", "),
                        reason: e.message().to_string(),
                    })?;
            cfg.validate(sample_period_s).map_err(|e| GridError {
                key: format!("detector.{}", e.field),
                reason: e.reason,
            })?;
            Ok((c, cfg))
        })
        .collect()
}

/// One candidate's score.
#[derive(Debug, Clone, Serialize)]
pub struct Score {
    /// The grid values of this candidate.
    pub values: toml::Table,
    /// Windshear-free flights it warns on with the margin taken off.
    pub nuisance_warned_margin: usize,
    /// Windshear-free flights it warns on.
    pub nuisance_warned: usize,
    /// Windshear-free flights.
    pub nuisance_cases: usize,
    /// Hazardous flights (true 1-km F reaching 0.105).
    pub hazardous: usize,
    /// Hazardous flights missed (see the module's rule).
    pub hazard_missed: usize,
    /// Median lead on the hazardous flights it warns on, s (warning − onset).
    pub median_lead_s: Option<f64>,
}

/// Whether the candidate warning `row.default` misses the hazard of `row` (module docs).
fn missed(row: &super::AlertRow) -> bool {
    let Some(onset) = row.hazard_s else {
        return false;
    };
    let before_contact = |t: f64| row.contact_s.is_none_or(|c| t < c);
    let reference = row
        .paper
        .map(|p| p.t_s)
        .filter(|&t| before_contact(t))
        .unwrap_or(onset);
    match row.default {
        None => true,
        Some(a) => a.t_s > reference + MAX_LATER_S + 1e-9 || !before_contact(a.t_s),
    }
}

/// The training flights a search scores every candidate on: the windshear-free ones and the
/// hazardous ones with the paper trigger's warning, which no candidate changes, worked out
/// once.
pub struct TrainingFlights<'a> {
    nuisance: &'a [PassiveFlight],
    /// The hazardous flights (true 1-km F reaching 0.105) and their rows with the paper's
    /// trigger (the `default` column is filled per candidate).
    hazard: Vec<(&'a PassiveFlight, AlertRow)>,
}

impl<'a> TrainingFlights<'a> {
    /// The windshear-free `nuisance` flights and the `hazard` flights (those that never reach
    /// the hazard are left out: they count for nothing).
    pub fn new(nuisance: &'a [PassiveFlight], hazard: &'a [PassiveFlight]) -> Self {
        Self {
            nuisance,
            hazard: hazard
                .iter()
                .filter(|f| f.hazard_s.is_some())
                .map(|f| (f, alert_row(f, DetectorConfig::default())))
                .collect(),
        }
    }
}

/// Score `cfg` on the windshear-free `nuisance` flights and the `hazard` flights.
pub fn score(
    values: toml::Table,
    cfg: DetectorConfig,
    nuisance: &[PassiveFlight],
    hazard: &[PassiveFlight],
) -> Score {
    score_on(values, cfg, &TrainingFlights::new(nuisance, hazard))
}

/// [`score`] on flights prepared once ([`TrainingFlights`]): the same score.
pub fn score_on(values: toml::Table, cfg: DetectorConfig, flights: &TrainingFlights) -> Score {
    let warned = |c: DetectorConfig| {
        flights
            .nuisance
            .iter()
            .filter(|f| default_warning(f, c).is_some())
            .count()
    };
    let nuisance_warned = warned(cfg);
    let nuisance_warned_margin = warned(with_margin(cfg));
    let rows: Vec<AlertRow> = flights
        .hazard
        .iter()
        .map(|(f, r)| AlertRow {
            default: default_warning(f, cfg),
            ..r.clone()
        })
        .collect();
    let mut leads: Vec<f64> = rows.iter().filter_map(|r| r.lead_default_s()).collect();
    leads.sort_by(f64::total_cmp);
    Score {
        values,
        nuisance_warned_margin,
        nuisance_warned,
        nuisance_cases: flights.nuisance.len(),
        hazardous: rows.len(),
        hazard_missed: rows.iter().filter(|r| missed(r)).count(),
        median_lead_s: (!leads.is_empty()).then(|| shearguard_core::stats::quantile(&leads, 0.5)),
    }
}

/// The index of the candidate the rule picks (module docs), `None` for no candidates.
pub fn choose(scores: &[Score]) -> Option<usize> {
    (0..scores.len()).min_by(|&a, &b| {
        let (x, y) = (&scores[a], &scores[b]);
        x.nuisance_warned_margin
            .cmp(&y.nuisance_warned_margin)
            .then(x.nuisance_warned.cmp(&y.nuisance_warned))
            .then(x.hazard_missed.cmp(&y.hazard_missed))
            .then(
                x.median_lead_s
                    .unwrap_or(f64::INFINITY)
                    .total_cmp(&y.median_lead_s.unwrap_or(f64::INFINITY)),
            )
            .then(a.cmp(&b))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_expands_in_order_and_refuses_bad_keys() {
        let g: toml::Table = toml::from_str(
            "f_instant_filter_s = [0.0, 2.0]\nf_instant_at_least = [0.12, 0.15, 0.18]",
        )
        .unwrap();
        let c = expand_grid(&g, 0.1).unwrap();
        assert_eq!(c.len(), 6);
        // toml tables are ordered by key: f_instant_at_least first, the filter fastest.
        assert_eq!(c[0].1.f_instant_at_least, 0.12);
        assert_eq!(c[1].1.f_instant_filter_s, 2.0);
        assert_eq!(c[5].1.f_instant_at_least, 0.18);
        assert_eq!(
            c[0].1.f_mean_at_least,
            DetectorConfig::default().f_mean_at_least
        );
        let bad: toml::Table = toml::from_str("f_instant_filter = [1.0]").unwrap();
        assert!(
            expand_grid(&bad, 0.1)
                .unwrap_err()
                .reason
                .contains("unknown field")
        );
        let neg: toml::Table = toml::from_str("energy_filter_s = [-1.0]").unwrap();
        assert_eq!(
            expand_grid(&neg, 0.1).unwrap_err().key,
            "detector.energy_filter_s"
        );
        let empty: toml::Table = toml::from_str("energy_filter_s = []").unwrap();
        assert!(expand_grid(&empty, 0.1).is_err());
    }

    fn s(n: usize, m: usize, lead: f64) -> Score {
        Score {
            values: toml::Table::new(),
            nuisance_warned_margin: n,
            nuisance_warned: n,
            nuisance_cases: 10,
            hazardous: 10,
            hazard_missed: m,
            median_lead_s: Some(lead),
        }
    }

    #[test]
    fn the_rule_puts_nuisance_first_then_misses_then_lead() {
        assert_eq!(
            choose(&[s(1, 0, -5.0), s(0, 3, 0.0), s(0, 2, 1.0)]),
            Some(2)
        );
        assert_eq!(choose(&[s(0, 2, 1.0), s(0, 2, -1.0)]), Some(1));
        assert_eq!(choose(&[s(0, 2, 1.0), s(0, 2, 1.0)]), Some(0));
        assert_eq!(choose(&[]), None);
        // The margin comes first.
        let mut edge = s(0, 0, -5.0);
        edge.nuisance_warned_margin = 1;
        assert_eq!(choose(&[edge, s(0, 4, 0.0)]), Some(1));
    }

    #[test]
    fn the_margin_lowers_levels_and_holds() {
        let m = with_margin(DetectorConfig::default());
        // The defaults: 0.08 + 0.75 σ held 2 s, the smoothed F 0.1 held 1 s.
        assert!((m.f_instant_at_least - 0.064).abs() < 1e-12);
        assert!((m.f_noise_gain - 0.6).abs() < 1e-12);
        assert!((m.f_instant_hold_s - 1.6).abs() < 1e-12);
        assert!((m.f_smoothed_at_least - 0.08).abs() < 1e-12);
        assert!((m.f_smoothed_hold_s - 0.8).abs() < 1e-12);
        assert_eq!(
            m.f_noise_filter_s,
            DetectorConfig::default().f_noise_filter_s
        );
        // The 1-km mean term (searched from the fifth grid on): its level, hold and gain.
        assert!((m.f_mean_at_least - 0.084).abs() < 1e-12);
        let g = with_margin(DetectorConfig {
            f_mean_hold_s: 2.5,
            f_mean_noise_gain: 0.5,
            f_mean_noise_deadband: 0.05,
            ..DetectorConfig::default()
        });
        assert!((g.f_mean_hold_s - 2.0).abs() < 1e-12);
        assert!((g.f_mean_noise_gain - 0.4).abs() < 1e-12);
        // The dead band widened by the margin (a wider band is the more sensitive setting);
        // 0 stays 0.
        assert!((g.f_mean_noise_deadband - 0.06).abs() < 1e-12);
        assert_eq!(m.f_mean_noise_deadband, 0.0);
        assert_eq!(m.energy_hold_s, DetectorConfig::default().energy_hold_s);
        assert_eq!(
            m.airspeed_rate_below_mps2,
            DetectorConfig::default().airspeed_rate_below_mps2
        );
        assert_eq!(m.f_instant_filter_s, 0.0);
    }

    fn row(
        d: Option<f64>,
        p: Option<f64>,
        hazard: Option<f64>,
        contact: Option<f64>,
    ) -> super::super::AlertRow {
        let a = |t: Option<f64>| {
            t.map(|t_s| super::super::Alert {
                t_s,
                trigger: shearguard_core::contract::detector::Trigger::FFactorMean,
                height_m: 100.0,
            })
        };
        super::super::AlertRow {
            case_id: "c".into(),
            default: a(d),
            paper: a(p),
            hazard_s: hazard,
            contact_s: contact,
            peak_f_1km: 0.2,
            end_s: 60.0,
        }
    }

    #[test]
    fn a_miss_is_more_than_1_s_after_the_paper_or_the_onset_or_after_contact() {
        // Not hazardous: never a miss.
        assert!(!missed(&row(None, Some(5.0), None, None)));
        // Silent.
        assert!(missed(&row(None, None, Some(20.0), None)));
        // Against the paper's trigger where it warns, early or late.
        assert!(!missed(&row(Some(11.0), Some(10.0), Some(20.0), None)));
        assert!(missed(&row(Some(11.2), Some(10.0), Some(20.0), None)));
        assert!(!missed(&row(Some(25.5), Some(25.0), Some(20.0), None)));
        // Against the onset where the paper's trigger is silent (or warns only after contact).
        assert!(!missed(&row(Some(20.9), None, Some(20.0), None)));
        assert!(missed(&row(Some(21.2), Some(35.0), Some(20.0), Some(30.0))));
        // After ground contact is no warning.
        assert!(missed(&row(Some(20.5), None, Some(20.0), Some(20.4))));
    }
}
