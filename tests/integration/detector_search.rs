//! The detector search (`shearguard alerts-tune`, `eval::alerts::tune`): its pick is the
//! library's defaults, the defaults are quiet where the fixed levels before the search warn on
//! training flights, and a bad grid is refused naming its key.

use crate::util::{run_in, temp_dir};
use shearguard::contract::detector::{DetectorConfig, Trigger};
use shearguard::eval::alerts;
use shearguard::scenario;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The committed pick (`policies/ops/detector/chosen.toml`) is `DetectorConfig::default()`:
/// the defaults cannot drift from the search that chose them; `fixed-levels.toml` is
/// `DetectorConfig::fixed_levels()`.
#[test]
fn the_committed_pick_is_the_default() {
    #[derive(serde::Deserialize)]
    struct File {
        detector: DetectorConfig,
    }
    let read = |name: &str| {
        let text = std::fs::read_to_string(root().join("policies/ops/detector").join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        toml::from_str::<File>(&text).unwrap().detector
    };
    assert_eq!(read("chosen.toml"), DetectorConfig::default());
    // The comparison file of the alert tables is the fixed levels before the search.
    assert_eq!(read("fixed-levels.toml"), DetectorConfig::fixed_levels());
    assert_ne!(DetectorConfig::fixed_levels(), DetectorConfig::default());
}

/// On the training suite's severe-turbulence level-offs (W20 45 kt, the nuisance-train seeds,
/// flown passively) the fixed levels warn on the sustained instantaneous F, the defaults (the
/// gust-adaptive level) never.
#[test]
fn the_defaults_are_silent_where_the_fixed_levels_warn_in_severe_turbulence() {
    let (suite, _) = scenario::load_suite(
        root()
            .join("scenarios/suites/nuisance-train.toml")
            .to_str()
            .unwrap(),
    )
    .unwrap();
    let cases: Vec<_> = suite
        .expand()
        .into_iter()
        .filter(|c| c.id.starts_with("ga-level_") && c.id.contains("_t45_"))
        .collect();
    assert_eq!(
        cases.len(),
        8,
        "{:?}",
        cases.iter().map(|c| &c.id).collect::<Vec<_>>()
    );
    let flights = alerts::fly_passive_cases(&cases, 0).unwrap();
    let default: Vec<_> = flights
        .iter()
        .filter_map(|f| alerts::alert_row(f, DetectorConfig::fixed_levels()).default)
        .collect();
    assert!(!default.is_empty(), "the fixed levels warn on some");
    assert!(
        default.iter().any(|a| a.trigger == Trigger::FFactorInstant),
        "{default:?}"
    );
    for f in &flights {
        assert_eq!(
            alerts::alert_row(f, DetectorConfig::default()).default,
            None,
            "{}",
            f.case_id
        );
    }
}

/// A grid key that is not a detector key, or a value the detector refuses, is an error naming
/// it, and nothing is written.
#[test]
fn a_bad_grid_is_refused_naming_the_key() {
    let dir = temp_dir("tune-bad");
    for (grid, key) in [
        ("f_instant_filter = [1.0]\n", "f_instant_filter"),
        (
            "f_smoothed_filter_s = [-1.0]\n",
            "detector.f_smoothed_filter_s",
        ),
        ("energy_hold_s = []\n", "energy_hold_s"),
    ] {
        let g = dir.join("grid.toml");
        std::fs::write(&g, grid).unwrap();
        let out = dir.join("out");
        let o = run_in(
            root(),
            &[
                "alerts-tune",
                "--grid",
                g.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--draws",
                "1",
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{grid}");
        assert!(err.contains(key), "{grid}: {err}");
        assert!(!out.exists(), "{grid}: wrote {}", out.display());
    }
}

/// The training suites' turbulence seeds (`nuisance-train`, `nuisance-train-seeds`) share none
/// with the suites that check the detector (`nuisance`, `nuisance-seeds`, ops-test), and
/// `nuisance-train-seeds` flies the eight its header states.
#[test]
fn training_turbulence_seeds_are_disjoint_from_the_check_suites() {
    use std::collections::BTreeSet;
    let seeds = |name: &str| -> BTreeSet<u64> {
        let (suite, _) = scenario::load_suite(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        suite
            .expand()
            .iter()
            .filter_map(|c| c.overrides.turbulence_seed)
            .collect()
    };
    let extra = seeds("nuisance-train-seeds");
    assert_eq!(extra, (93001..=93008).collect::<BTreeSet<u64>>());
    let train: BTreeSet<u64> = seeds("nuisance-train").union(&extra).copied().collect();
    for check in ["nuisance", "nuisance-seeds", "ops-test"] {
        let s = seeds(check);
        assert!(!s.is_empty(), "{check}");
        assert!(
            train.is_disjoint(&s),
            "{check}: {:?}",
            train.intersection(&s).collect::<Vec<_>>()
        );
    }
}

/// The sixth search's pick as written (`policies/ops/detector/search-6/chosen.toml`): the
/// file's text and its `[detector]` table.
fn sixth_pick() -> (String, DetectorConfig) {
    let text =
        std::fs::read_to_string(root().join("policies/ops/detector/search-6/chosen.toml")).unwrap();
    (text.clone(), detector_of(&text))
}

/// The `[detector]` table of a chosen.toml text.
fn detector_of(text: &str) -> DetectorConfig {
    #[derive(serde::Deserialize)]
    struct File {
        detector: DetectorConfig,
    }
    toml::from_str::<File>(text).unwrap().detector
}

/// The training gusts where the defaults' 1-km mean warns: the two W20 45 kt level-offs of
/// `nuisance-train-seeds`, seed 93004, flown passively.
fn level_offs_in_45_kt() -> Vec<alerts::PassiveFlight> {
    let (suite, _) = scenario::load_suite("nuisance-train-seeds").unwrap();
    let cases: Vec<_> = suite
        .expand()
        .into_iter()
        .filter(|c| c.id.starts_with("ga-level_") && c.id.ends_with("_t45_s93004"))
        .collect();
    assert_eq!(cases.len(), 2);
    alerts::fly_passive_cases(&cases, 0).unwrap()
}

/// The sixth search's pick (`policies/ops/detector/search-6/chosen.toml`) is a valid
/// `[detector]` table with a gust-adaptive 1-km mean, and on the training gusts where the
/// defaults' 1-km mean warns (W20 45 kt, seed 93004, the level-off) it is silent.
#[test]
fn the_sixth_pick_is_silent_where_the_defaults_1km_mean_warns_on_training_gusts() {
    let (_, pick) = sixth_pick();
    pick.validate(0.1).unwrap();
    assert!(pick.f_mean_noise_gain > 0.0);
    assert_eq!(
        pick.f_mean_at_least,
        DetectorConfig::default().f_mean_at_least
    );
    for f in level_offs_in_45_kt() {
        let d = alerts::alert_row(&f, DetectorConfig::default()).default;
        assert_eq!(
            d.map(|a| a.trigger),
            Some(Trigger::FFactorMean),
            "{}",
            f.case_id
        );
        assert_eq!(alerts::alert_row(&f, pick).default, None, "{}", f.case_id);
    }
}

/// The 1-km mean's σ dead band (`f_mean_noise_deadband`) on recorded training flights (the
/// W20 45 kt level-offs of seed 93004, where the defaults' 1-km mean warns): the sixth pick
/// with the band stated as 0 is the pick without the key, with the same warnings (none); with
/// a band wider than any σ of the flight the 1-km mean's level is its floor 0.105 again and
/// the term warns, as the defaults' does.
#[test]
fn the_1km_mean_dead_band_at_0_changes_nothing_and_wide_open_is_the_floor() {
    let (text, pick) = sixth_pick();
    assert!(!text.contains("f_mean_noise_deadband"));
    let stated = detector_of(&format!("{text}f_mean_noise_deadband = 0.0\n"));
    assert_eq!(stated, pick);
    let wide = DetectorConfig {
        f_mean_noise_deadband: 1.0,
        ..pick
    };
    wide.validate(0.1).unwrap();
    for f in level_offs_in_45_kt() {
        assert_eq!(
            alerts::alert_row(&f, stated),
            alerts::alert_row(&f, pick),
            "{}",
            f.case_id
        );
        assert_eq!(alerts::alert_row(&f, pick).default, None, "{}", f.case_id);
        let w = alerts::alert_row(&f, wide).default;
        assert_eq!(
            w.map(|a| a.trigger),
            Some(Trigger::FFactorMean),
            "{}",
            f.case_id
        );
    }
}
