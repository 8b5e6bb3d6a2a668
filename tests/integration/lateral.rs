//! The autopilot's lateral modes (docs/envelope.md#approach-before-the-warning,
//! docs/envelope.md#heading-select-turns): the localizer tracks the centreline's ground track
//! in a crosswind down to the touch-down, and heading select turns to a heading within the
//! bank limit while the pitch and thrust hold the altitude and the speed.

use crate::util::calm_ils_text;
use shearguard::approach::{self, reference_speeds};
use shearguard::control;
use shearguard::episode::{self, WarningMode};
use shearguard::frames::wrap_pi;
use shearguard::scenario::{self, Scenario, ScenarioFile};
use shearguard::sim::aircraft::Aircraft;
use shearguard::sim::atmosphere;
use shearguard::sim::{Outcome, Snapshot};
use shearguard::units::ft_to_m;
use std::path::Path;

fn resolve_text(text: &str) -> Result<Scenario, scenario::ScenarioError> {
    let path = Path::new("scenarios/test-lateral.toml");
    let file = ScenarioFile::parse(text, path)?;
    scenario::resolve(file, path)
}

/// A calm ILS approach from `h` metres on the glidepath at V_app, `east_m` off the centreline,
/// flown by `mode` with no warning until the ground; `extra` is appended to the file.
fn final_from(h: f64, east_m: f64, mode: &str, extra: &str) -> String {
    let ac = Aircraft::b737_800("paper").unwrap();
    let v_app = reference_speeds(&ac).v_app_mps;
    let tas = v_app / atmosphere::isa(h).sigma().sqrt();
    let north = approach::DEFAULT_TCH_M / 3f64.to_radians().tan() - h / 3f64.to_radians().tan();
    calm_ils_text(mode, h, north, east_m, tas, 200.0) + extra
}

fn fly(sc: &Scenario, seed: Option<u64>) -> (Outcome, Vec<Snapshot>) {
    let mut c = control::build_for("hold", sc).unwrap();
    let f = episode::fly(sc, c.as_mut(), WarningMode::Fixed, seed);
    (
        f.episode.outcome,
        f.episode.rows.iter().map(|r| r.snapshot).collect(),
    )
}

/// A steady wind of W20 = 25 kt from the east (90° across runway 36): 12.9 m/s at 20 ft and,
/// with the MIL-F-8785C logarithmic profile, about 23 m/s at 1,000 ft: a crosswind that shears
/// with height all the way down.
const CROSSWIND: &str = "[[wind]]\ntype = \"steady\"\nw20_kt = 25.0\nfrom_deg = 90.0\n";

/// The touch-down's distance right of the centreline, m.
fn touchdown_cross_m(sc: &Scenario, rows: &[Snapshot]) -> f64 {
    sc.approach
        .runway
        .cross_m(&rows.last().unwrap().position_ned_m)
}

/// Captured from 100 m right of the centreline at 1,000 ft in the crosswind, the autopilot
/// lands within ±10 m of the centreline and is on it within ±10 m from 200 ft down. (The
/// heading law it replaced, `ψ_c = ψ_rwy − atan((y + 2 s ẏ)/1000 m)` without the drift angle,
/// stood off 233 m downwind here and touched down off the runway.)
#[test]
fn the_localizer_lands_on_the_centreline_in_a_crosswind() {
    let sc = resolve_text(&final_from(300.0, 100.0, "autopilot", CROSSWIND)).unwrap();
    let (outcome, rows) = fly(&sc, None);
    let y_td = touchdown_cross_m(&sc, &rows);
    eprintln!("MEAS autopilot crosswind touch-down {y_td:.2} m");
    assert!(
        y_td.abs() <= 10.0,
        "touch-down {y_td:.1} m right of the centreline"
    );
    assert_eq!(outcome, Outcome::Landed, "touch-down {y_td:.1} m right");
    let r = &sc.approach.runway;
    let worst_low = rows
        .iter()
        .filter(|s| s.height_m <= ft_to_m(200.0))
        .map(|s| r.cross_m(&s.position_ned_m).abs())
        .fold(0.0, f64::max);
    assert!(worst_low <= 10.0, "{worst_low:.1} m off below 200 ft");
    // It flies crabbed: the heading differs from the track by the drift angle (a 12.9–23 m/s
    // crosswind at ≈ 70 m/s: 10–18°, into the wind, i.e. right of the track).
    let at_300ft = rows.iter().find(|s| s.height_m <= ft_to_m(300.0)).unwrap();
    let track = at_300ft
        .velocity_ned_mps
        .y
        .atan2(at_300ft.velocity_ned_mps.x);
    let crab_deg = wrap_pi(at_300ft.euler.yaw_rad - track).to_degrees();
    assert!((8.0..=20.0).contains(&crab_deg), "crab {crab_deg:.1} deg");
}

/// The same for the pilot-flown approach (the pilot model flying the localizer's commands).
#[test]
fn the_pilot_flown_localizer_lands_on_the_centreline_in_a_crosswind() {
    let sc = resolve_text(&final_from(300.0, 100.0, "pilot", CROSSWIND)).unwrap();
    for seed in [1, 2] {
        let (_, rows) = fly(&sc, Some(seed));
        let y_td = touchdown_cross_m(&sc, &rows);
        eprintln!("MEAS pilot seed {seed} crosswind touch-down {y_td:.2} m");
        assert!(
            y_td.abs() <= 10.0,
            "seed {seed}: touch-down {y_td:.1} m right of the centreline"
        );
    }
}

/// Calm air from 100 m left: the capture does not overshoot by more than 30 m and settles on
/// the centreline (±3 m) before the flare.
#[test]
fn the_localizer_captures_without_a_large_overshoot() {
    let sc = resolve_text(&final_from(300.0, -100.0, "autopilot", "")).unwrap();
    let (outcome, rows) = fly(&sc, None);
    assert_eq!(outcome, Outcome::Landed);
    let r = &sc.approach.runway;
    let overshoot = rows
        .iter()
        .map(|s| r.cross_m(&s.position_ned_m))
        .fold(f64::MIN, f64::max);
    assert!(overshoot <= 30.0, "overshoot {overshoot:.1} m right");
    let at_flare = rows.iter().find(|s| s.height_m <= 15.0).unwrap();
    let y = r.cross_m(&at_flare.position_ned_m);
    assert!(y.abs() <= 3.0, "{y:.1} m at 50 ft");
}

/// A go-around ordered at 300 ft, the turn of `turn` (appended `[approach]` keys), level-off at
/// `level_ft`, flown by `mode` in calm air.
fn go_around_turn(mode: &str, level_ft: f64, turn: &str) -> String {
    final_from(213.36, 0.0, mode, "")
        .replace("duration_s = 200", "duration_s = 180")
        .replace(
            "[approach]\n",
            &format!(
                "[approach]\ngo_around_height_ft = 300.0\ngo_around_altitude_ft = {level_ft}\n{turn}"
            ),
        )
}

/// The heading, bank, height and EAS after the turn starts.
struct Turn {
    start_s: f64,
    max_bank_deg: f64,
    reached_s: Option<f64>,
    final_error_deg: f64,
    rows: Vec<Snapshot>,
}

fn turn_of(sc: &Scenario, seed: Option<u64>, heading_deg: f64) -> Turn {
    let (outcome, rows) = fly(sc, seed);
    assert!(outcome.is_survival(), "{outcome:?}");
    let turn = sc.approach.turn.expect("a turn");
    let psi_c = wrap_pi(heading_deg.to_radians());
    // The start: the first bank beyond 2° (the roll-in's 5°/s and the roll loop's lag put it
    // within about 2 s of the start ordered).
    let k = rows
        .iter()
        .position(|s| s.euler.roll_rad.abs() > 2f64.to_radians())
        .expect("it banks");
    let after = &rows[k..];
    let max_bank_deg = after
        .iter()
        .map(|s| s.euler.roll_rad.abs().to_degrees())
        .fold(0.0, f64::max);
    let reached_s = after
        .iter()
        .find(|s| wrap_pi(s.euler.yaw_rad - psi_c).abs() < 2f64.to_radians())
        .map(|s| s.t_s - rows[k].t_s);
    let last = rows.last().unwrap();
    let _ = turn;
    Turn {
        start_s: rows[k].t_s,
        max_bank_deg,
        reached_s,
        final_error_deg: wrap_pi(last.euler.yaw_rad - psi_c).to_degrees(),
        rows,
    }
}

fn eas(s: &Snapshot) -> f64 {
    s.airspeed_mps * atmosphere::isa(s.height_m).sigma().sqrt()
}

/// Level at 1,000 ft after a go-around (settled on the flaps-5 speed by t = 120 s), a 90° right
/// turn at t = 120 s at 30° bank: banking within 2.5 s, the heading reached within 2° in under
/// 35 s (30° of bank at V_ref + 30 kt ≈ 91 m/s EAS, 92 m/s TAS, turns 3.5°/s: 26 s for 90°, plus the roll-in
/// and the roll-out), the bank never beyond 30° + 2° and at least 25°, the height held within
/// ±6 m (20 ft) and the EAS within ±2 kt of the command through the turn, and the heading held
/// to ±1° after.
#[test]
fn heading_select_turns_level_at_30_degrees_of_bank_and_holds_height_and_speed() {
    for mode in ["autopilot", "pilot"] {
        let text = go_around_turn(mode, 1000.0, "turn_heading_deg = 90.0\nturn_at_s = 120.0\n");
        let sc = resolve_text(&text).unwrap();
        let t = turn_of(&sc, Some(7), 90.0);
        assert!(
            (120.0..=122.5).contains(&t.start_s),
            "{mode}: it banks at {} s",
            t.start_s
        );
        assert!(
            t.max_bank_deg <= 32.0,
            "{mode}: bank {:.1} deg",
            t.max_bank_deg
        );
        assert!(
            t.max_bank_deg >= 25.0,
            "{mode}: bank {:.1} deg",
            t.max_bank_deg
        );
        let reached = t.reached_s.unwrap_or(f64::INFINITY);
        assert!(reached <= 35.0, "{mode}: reached in {reached:.1} s");
        assert!(
            t.final_error_deg.abs() <= 1.0,
            "{mode}: {:.2}",
            t.final_error_deg
        );
        let h0 = ft_to_m(1000.0);
        let v_cmd = sc.approach.speeds.v_ref_mps + shearguard::units::kt_to_mps(30.0);
        for s in t.rows.iter().filter(|s| s.t_s >= t.start_s) {
            assert!(
                (s.height_m - h0).abs() <= 6.0,
                "{mode}: {:.1} m at {:.1} s",
                s.height_m,
                s.t_s
            );
            assert!(
                (eas(s) - v_cmd).abs() <= shearguard::units::kt_to_mps(2.0),
                "{mode}: EAS {:.1} vs {v_cmd:.1} m/s at {:.1} s",
                eas(s),
                s.t_s
            );
        }
    }
}

/// A departure-style left turn of 60° climbing through 600 ft in the go-around: the climb goes
/// on (the height at the end of the turn above the start), the turn stays within 32° of bank,
/// the speed never below V_ref.
#[test]
fn heading_select_turns_in_the_go_around_climb() {
    let text = go_around_turn(
        "autopilot",
        1500.0,
        "turn_heading_deg = -60.0\nturn_at_height_ft = 600.0\n",
    );
    let sc = resolve_text(&text).unwrap();
    let t = turn_of(&sc, None, -60.0);
    let start = t.rows.iter().find(|s| s.t_s >= t.start_s).unwrap();
    assert!(
        start.vertical_speed_mps > 1.0
            && (ft_to_m(600.0)..=ft_to_m(600.0) + 2.5 * start.vertical_speed_mps)
                .contains(&start.height_m),
        "it banks at {:.0} m, {:.1} m/s",
        start.height_m,
        start.vertical_speed_mps
    );
    assert!(t.max_bank_deg <= 32.0, "bank {:.1}", t.max_bank_deg);
    assert!(
        t.reached_s.unwrap_or(f64::INFINITY) <= 35.0,
        "{:?}",
        t.reached_s
    );
    let end = t
        .rows
        .iter()
        .find(|s| s.t_s >= t.start_s + t.reached_s.unwrap())
        .unwrap();
    assert!(
        end.height_m > start.height_m + 30.0,
        "{:.0} m",
        end.height_m
    );
    let v_ref = sc.approach.speeds.v_ref_mps;
    assert!(
        t.rows
            .iter()
            .filter(|s| s.t_s >= t.start_s)
            .all(|s| eas(s) > v_ref)
    );
    assert!(t.final_error_deg.abs() <= 1.0, "{:.2}", t.final_error_deg);
    // Turned left, as ordered.
    assert!(
        t.rows
            .iter()
            .any(|s| s.euler.roll_rad < -25f64.to_radians())
    );
}

/// A smaller bank limit is the limit.
#[test]
fn the_turns_bank_limit_is_a_key() {
    let text = go_around_turn(
        "autopilot",
        1000.0,
        "turn_heading_deg = 45.0\nturn_at_s = 120.0\nturn_bank_limit_deg = 15.0\n",
    );
    let t = turn_of(&resolve_text(&text).unwrap(), None, 45.0);
    assert!(
        (13.0..=17.0).contains(&t.max_bank_deg),
        "{:.1}",
        t.max_bank_deg
    );
    assert!(t.final_error_deg.abs() <= 1.0);
}

/// Bad turn keys are refused, naming the file and the key.
#[test]
fn bad_turn_keys_name_the_key() {
    let cases = [
        (
            "turn_heading_deg = 200.0\nturn_at_s = 10.0\n",
            "approach.turn_heading_deg",
        ),
        (
            "turn_heading_deg = 0.5\nturn_at_s = 10.0\n",
            "approach.turn_heading_deg",
        ),
        ("turn_heading_deg = 30.0\n", "approach.turn_at_s"),
        (
            "turn_heading_deg = 30.0\nturn_at_s = -1.0\n",
            "approach.turn_at_s",
        ),
        (
            "turn_heading_deg = 30.0\nturn_at_s = 1.0\nturn_at_height_ft = 500.0\n",
            "approach.turn_at_height_ft",
        ),
        (
            "turn_heading_deg = 30.0\nturn_at_height_ft = 5.0\n",
            "approach.turn_at_height_ft",
        ),
        (
            "turn_heading_deg = 30.0\nturn_at_s = 1.0\nturn_bank_limit_deg = 45.0\n",
            "approach.turn_bank_limit_deg",
        ),
        (
            "turn_bank_limit_deg = 25.0\n",
            "approach.turn_bank_limit_deg",
        ),
        ("turn_at_s = 25.0\n", "approach.turn_at_s"),
    ];
    for (keys, key) in cases {
        let text = go_around_turn("autopilot", 1000.0, keys);
        let e = resolve_text(&text).unwrap_err().to_string();
        assert!(
            e.contains(key) && e.contains("test-lateral.toml"),
            "{keys:?}: {e}"
        );
    }
    // NaN is refused too.
    let text = go_around_turn(
        "autopilot",
        1000.0,
        "turn_heading_deg = nan\nturn_at_s = 1.0\n",
    );
    let e = resolve_text(&text).unwrap_err().to_string();
    assert!(e.contains("approach.turn_heading_deg"), "{e}");
}
