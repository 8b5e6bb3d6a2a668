//! The autopilot's go-around (docs/envelope.md#the-go-around): the FCTM sequence flown in calm
//! air, after an escape, and the alerts it raises (none with the default detector).

use shearguard::approach::go_around_speeds_mps;
use shearguard::control;
use shearguard::episode::{self, WarningMode};
use shearguard::eval::alerts;
use shearguard::scenario::{self, Overrides, SuiteCase};
use shearguard::sim::Snapshot;
use shearguard::sim::atmosphere;
use shearguard::units::{ft_to_m, kt_to_mps};

fn eas(s: &Snapshot) -> f64 {
    s.airspeed_mps * atmosphere::isa(s.height_m).sigma().sqrt()
}

fn passive(path: &str) -> (scenario::Scenario, Vec<Snapshot>) {
    let mut sc = scenario::load(path).unwrap();
    sc.encounter.warning_time_s = f64::INFINITY;
    let mut hold = control::build("hold").unwrap();
    let f = episode::fly(&sc, hold.as_mut(), WarningMode::Fixed, None);
    let rows = f.episode.rows.iter().map(|r| r.snapshot).collect();
    (sc, rows)
}

/// Ordered at 500 ft in calm air: TOGA within 4.5 s, the nose to 12–20°, never below V_ref
/// (speed protection), the climb to 1,500 ft and the level-off there (± 3 m, level), at the
/// flaps-5 manoeuvre speed V_ref + 30 kt (± 3 kt) with the autothrottle off the stop.
#[test]
fn the_scenario_orders_a_go_around_and_it_levels_off_at_the_stated_height() {
    let (sc, rows) = passive("scenarios/nuisance/go-around.toml");
    let h_ga = ft_to_m(500.0);
    let k = rows
        .iter()
        .position(|s| s.height_m <= h_ga)
        .expect("reaches 500 ft");
    let t_ga = rows[k].t_s;
    assert!(rows[..k].iter().all(|s| s.actuators.throttle < 0.5));
    let toga = rows[k..]
        .iter()
        .find(|s| s.actuators.throttle > 0.999)
        .expect("TOGA");
    assert!(toga.t_s - t_ga < 4.5, "TOGA at {} s", toga.t_s - t_ga);
    let after = &rows[k..];
    let peak_pitch = after
        .iter()
        .map(|s| s.euler.pitch_rad)
        .fold(f64::MIN, f64::max);
    assert!(
        (12f64.to_radians()..=20.5f64.to_radians()).contains(&peak_pitch),
        "{peak_pitch}"
    );
    let v_ref = sc.approach.speeds.v_ref_mps;
    let min_eas = after.iter().map(eas).fold(f64::MAX, f64::min);
    assert!(min_eas > v_ref, "{min_eas} vs V_ref {v_ref}");
    let last = rows.last().unwrap();
    assert!(
        (last.height_m - ft_to_m(1500.0)).abs() < 3.0,
        "{}",
        last.height_m
    );
    assert!(last.vertical_speed_mps.abs() < 0.5);
    let [_, _, v5] = go_around_speeds_mps(v_ref);
    assert!(
        (eas(last) - v5).abs() < kt_to_mps(3.0),
        "{} vs {v5}",
        eas(last)
    );
    assert!(last.actuators.throttle < 0.9);
}

/// The demo's defect, gone: after the escape the approach mode's go-around flies (TOGA, a
/// climb), not the approach; the episode says when the escape ended.
#[test]
fn after_the_escape_the_go_around_flies() {
    let sc = scenario::load("approach-low-severe").unwrap();
    let mut c = control::build_for("procedure", &sc).unwrap();
    let f = episode::fly(&sc, c.as_mut(), WarningMode::Detector, None);
    let w = f.warning_s.expect("warns");
    let end = f
        .escape_ended_s
        .expect("the escape ends within the episode");
    assert!(end > w + 5.0, "{w} {end}");
    let rows: Vec<Snapshot> = f.episode.rows.iter().map(|r| r.snapshot).collect();
    let k = rows.iter().position(|s| s.t_s >= end).unwrap();
    // TOGA stays (no dip at the hand-over), pitch within the AFDS limits, and the climb ends
    // level at the go-around's 1,500 ft.
    for s in rows[k..].iter().take_while(|s| s.t_s < end + 5.0) {
        assert!(s.actuators.throttle > 0.99, "{s:?}");
    }
    for s in &rows[k..] {
        assert!(s.euler.pitch_rad < 20.5f64.to_radians(), "{s:?}");
    }
    let last = rows.last().unwrap();
    assert!(
        (last.height_m - ft_to_m(1500.0)).abs() < 10.0,
        "{}",
        last.height_m
    );
    assert!(last.vertical_speed_mps.abs() < 1.0);
}

/// On the go-around alone (calm, no burst) the default detector stays silent; the paper's
/// trigger (the airspeed rate alone, no hold) calls an energy loss in calm air.
#[test]
fn a_calm_go_around_warns_only_with_the_papers_trigger() {
    let case = SuiteCase {
        id: "ga200".into(),
        base: "scenarios/nuisance/go-around.toml".into(),
        overrides: Overrides {
            go_around_height_ft: Some(200.0),
            ..Default::default()
        },
        location: None,
    };
    let r = alerts::alert_case(&case).unwrap();
    assert_eq!(r.default, None, "{r:?}");
    // The paper's trigger fires on the sensed airspeed rate alone (no hold): calm air.
    assert!(r.paper.is_some(), "{r:?}");
    assert_eq!(r.hazard_s, None);
}

/// A go-around ordered above its level-off height is refused, naming the field.
#[test]
fn a_go_around_above_its_level_off_is_refused() {
    let text = std::fs::read_to_string("scenarios/nuisance/go-around.toml")
        .unwrap()
        .replace(
            "go_around_height_ft = 500.0",
            "go_around_height_ft = 1600.0",
        );
    let dir = crate::util::temp_dir("go-around-bad");
    let p = dir.join("bad.toml");
    std::fs::write(&p, text).unwrap();
    let e = scenario::load(p.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.contains("approach.go_around_height_ft"), "{e}");
}

/// A go-around flown passively by `mode` from `ga_ft` (the start `start_ft` above the
/// runway) with the episode seed `seed`: the scenario, the rows and the outcome.
fn go_around_by(
    mode: shearguard::approach::ApproachMode,
    base: &str,
    ga_ft: Option<f64>,
    start_ft: Option<f64>,
    w20_kt: f64,
    seed: u64,
) -> (scenario::Scenario, Vec<Snapshot>, shearguard::sim::Outcome) {
    let overrides = Overrides {
        approach_mode: Some(mode),
        go_around_height_ft: ga_ft,
        warning_height_ft: start_ft,
        turbulence_w20_kt: Some(w20_kt),
        ..Default::default()
    };
    let mut sc = scenario::load_with(base, &overrides).unwrap();
    sc.encounter.warning_time_s = f64::INFINITY;
    let mut hold = control::build("hold").unwrap();
    let f = episode::fly(&sc, hold.as_mut(), WarningMode::Fixed, Some(seed));
    let rows = f.episode.rows.iter().map(|r| r.snapshot).collect();
    (sc, rows, f.episode.outcome)
}

/// The lowest height after the go-around starts (at `h_ga`), m, and the index it starts at.
fn lowest_after(rows: &[Snapshot], h_ga: f64) -> (usize, f64) {
    let k = rows
        .iter()
        .position(|s| s.height_m <= h_ga)
        .expect("reaches the go-around height");
    let lowest = rows[k..]
        .iter()
        .map(|s| s.height_m)
        .fold(f64::MAX, f64::min);
    (k, lowest)
}

/// The pilot model flies the go-around like the autopilot: from 1,000 ft (level-off 1,500 ft,
/// the suite's ga-mid base) and from 1,500 ft (level-off 3,000 ft, ga-high), in calm air and in
/// Dryden W20 30 kt (seeds 4201–4202, not the frozen suite's). Asserted: no ground contact and
/// no stall; the height lost after the go-around starts at most 3 m more than the autopilot
/// loses on the same seed (the descent is arrested by the same TOGA and pitch; the pilot's
/// 0.3 s of perception delay at 4 m/s of sink is about 1 m); climbing away, 50 m above the
/// go-around height within 30 s of it and at most 3 s after the autopilot; and level at the stated altitude: over the last 20 s within 100 ft
/// of it (the pilot's imprecision and the turbulence) and on average within 1 m/s of level.
/// Without the stick adaptation to the dynamic pressure, the delayed, over-controlling pilot's
/// pitch loop diverges at the go-around speed into a pitch oscillation that ends on the
/// ground or in a stall (the frozen suite's ga-high and ga-mid pilot cases).
#[test]
fn the_pilot_models_go_around_climbs_away_and_levels_off() {
    use shearguard::approach::ApproachMode;
    let cases = [
        (
            "scenarios/nuisance/go-around.toml",
            Some(1000.0),
            Some(1200.0),
            1500.0,
        ),
        ("scenarios/nuisance/go-around-high.toml", None, None, 3000.0),
    ];
    for (base, ga_ft, start_ft, level_ft) in cases {
        for (w20, seed) in [(0.0, 4201), (30.0, 4201), (30.0, 4202)] {
            let what = format!("{base} W20 {w20} kt seed {seed}");
            let (_, ap_rows, _) =
                go_around_by(ApproachMode::Autopilot, base, ga_ft, start_ft, w20, seed);
            let (sc, rows, outcome) =
                go_around_by(ApproachMode::Pilot, base, ga_ft, start_ft, w20, seed);
            assert_eq!(outcome, shearguard::sim::Outcome::Running, "{what}");
            let h_ga = sc
                .approach
                .go_around
                .at_height_m
                .expect("a go-around height");
            assert!((h_ga - ft_to_m(ga_ft.unwrap_or(1500.0))).abs() < 1e-6);
            let (ap_k, ap_lowest) = lowest_after(&ap_rows, h_ga);
            let (k, lowest) = lowest_after(&rows, h_ga);
            let (loss, ap_loss) = (h_ga - lowest, h_ga - ap_lowest);
            assert!(
                loss < ap_loss + 3.0,
                "{what}: lost {loss} m, the autopilot {ap_loss} m"
            );
            // Climbing away: 50 m (164 ft) above the go-around height.
            let above = |r: &[Snapshot], k: usize| {
                r[k..]
                    .iter()
                    .find(|s| s.height_m >= h_ga + 50.0)
                    .map(|s| s.t_s - r[k].t_s)
            };
            let t_up = above(&rows, k).unwrap_or_else(|| panic!("{what}: never 50 m above"));
            let ap_up = above(&ap_rows, ap_k).expect("the autopilot climbs away");
            assert!(
                t_up < 30.0 && t_up < ap_up + 3.0,
                "{what}: 50 m up after {t_up} s, the autopilot {ap_up} s"
            );
            let end = rows.last().unwrap().t_s;
            let last: Vec<&Snapshot> = rows.iter().filter(|s| s.t_s >= end - 20.0).collect();
            let level_m = ft_to_m(level_ft);
            let worst = last
                .iter()
                .map(|s| (s.height_m - level_m).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < ft_to_m(100.0),
                "{what}: {worst} m off {level_ft} ft"
            );
            let mean_vs =
                last.iter().map(|s| s.vertical_speed_mps).sum::<f64>() / last.len() as f64;
            assert!(mean_vs.abs() < 1.0, "{what}: {mean_vs} m/s at the end");
            eprintln!(
                "{what}: lost {loss:.1} m (autopilot {ap_loss:.1} m), 50 m up after {t_up:.1} s \
                 (autopilot {ap_up:.1} s), \
                 level within {worst:.1} m, mean vs {mean_vs:.2} m/s"
            );
        }
    }
}
