//! The operational envelope : the approach flown before the warning
//! (autopilot + autothrottle, pilot), encounters down to 200 ft, take-off in flaps 5, and the
//! bad input of the new keys.

use crate::util::{
    assert_within, calm_ils_text, exits_2, files_in, scenario, scenario_with, temp_dir,
};
use shearguard::approach::{
    self, ApproachMode, GLIDESLOPE_DOT_RAD, LOCALIZER_DOT_RAD, Phase, reference_speeds,
};
use shearguard::control;
use shearguard::episode::{self, WarningMode};
use shearguard::scenario::{self, ApproachFile, Overrides, ResolvedWind, Scenario, ScenarioFile};
use shearguard::sim::aircraft::Aircraft;
use shearguard::sim::atmosphere;
use shearguard::sim::trim::{self, TrimCondition, TrimUnknown};
use shearguard::sim::{Outcome, Snapshot};
use shearguard::units::{ft_to_m, kt_to_mps, mps_to_kt};
use std::path::Path;

fn resolve_text(text: &str) -> Result<Scenario, scenario::ScenarioError> {
    let path = Path::new("scenarios/test-envelope.toml");
    let file = ScenarioFile::parse(text, path)?;
    scenario::resolve(file, path)
}

#[track_caller]
fn resolved(text: &str) -> Scenario {
    resolve_text(text).unwrap_or_else(|e| panic!("{e}"))
}

fn fly(sc: &Scenario, spec: &str, seed: Option<u64>) -> Vec<Snapshot> {
    let mut c = control::build_for(spec, sc).unwrap();
    let f = episode::fly(sc, c.as_mut(), WarningMode::Fixed, seed);
    f.episode.rows.iter().map(|r| r.snapshot).collect()
}

fn eas(s: &Snapshot) -> f64 {
    s.airspeed_mps * atmosphere::isa(s.height_m).sigma().sqrt()
}

/// A calm ILS approach starting `dh_m` above the glidepath at 430 m, `dy_m` right of the
/// centreline and `dv_mps` slower than V_app, flown by `mode` with no warning for 80 s.
fn calm_approach(mode: &str, dh_m: f64, dy_m: f64, dv_mps: f64) -> String {
    let ac = Aircraft::b737_800("paper").unwrap();
    let v_app = reference_speeds(&ac).v_app_mps;
    let h = 430.0 + dh_m;
    let tas = (v_app - dv_mps) / atmosphere::isa(h).sigma().sqrt();
    // On the default runway: the glidepath is at 430 m at 291 − 430 / tan 3° past the threshold.
    let north = approach::DEFAULT_TCH_M / 3f64.to_radians().tan() - 430.0 / 3f64.to_radians().tan();
    calm_ils_text(mode, h, north, dy_m, tas, 80.0)
}

fn deviations(sc: &Scenario, rows: &[Snapshot], after_s: f64) -> (f64, f64, f64) {
    let r = &sc.approach.runway;
    let v_app = sc.approach.target_eas_mps;
    let mut gs: f64 = 0.0;
    let mut loc: f64 = 0.0;
    let mut dv: f64 = 0.0;
    for s in rows.iter().filter(|s| s.t_s >= after_s) {
        gs = gs.max(r.glideslope_deviation_rad(&s.position_ned_m).abs() / GLIDESLOPE_DOT_RAD);
        loc = loc.max(r.localizer_deviation_rad(&s.position_ned_m).abs() / LOCALIZER_DOT_RAD);
        dv = dv.max((eas(s) - v_app).abs());
    }
    (gs, loc, mps_to_kt(dv))
}

#[test]
fn autopilot_captures_the_glideslope_localizer_and_v_app_in_calm_air() {
    let sc = resolved(&calm_approach("autopilot", 25.0, 150.0, 2.5));
    assert_eq!(sc.approach.mode, ApproachMode::Autopilot);
    let rows = fly(&sc, "hold", None);
    assert!((rows.last().unwrap().t_s - 80.0).abs() < 1e-6);
    // Starts well off: 25 m high is about 0.5 dot at 8 km; 2.5 m/s slow.
    let (gs0, _, dv0) = deviations(&sc, &rows[..1], 0.0);
    assert!(gs0 > 0.3 && dv0 > 4.0, "start: {gs0} dot, {dv0} kt");
    let (gs, loc, dv) = deviations(&sc, &rows, 45.0);
    assert!(gs <= 0.1, "glideslope deviation after capture {gs:.3} dot");
    assert!(dv <= 3.0, "speed error after capture {dv:.2} kt");
    assert!(loc <= 0.1, "localizer deviation after capture {loc:.3} dot");
    // The AFDS limits: bank ≤ 15°, pitch within −10..20°.
    for s in &rows {
        assert!(
            s.euler.roll_rad.abs() <= 15.5f64.to_radians(),
            "bank {}",
            s.euler.roll_rad
        );
    }
}

#[test]
fn pilot_flies_the_same_task_with_delays_and_sampled_stick() {
    let sc = resolved(&calm_approach("pilot", 25.0, 150.0, 2.5));
    let a = fly(&sc, "hold", Some(3));
    let b = fly(&sc, "hold", Some(3));
    assert_eq!(a, b, "same seed, same pilot");
    let c = fly(&sc, "hold", Some(4));
    assert_ne!(a, c, "another seed draws another pilot");
    let (gs, _, dv) = deviations(&sc, &a, 45.0);
    assert!(gs <= 0.3, "pilot: glideslope {gs:.3} dot");
    assert!(dv <= 5.0, "pilot: speed {dv:.2} kt");
    // The stick moves in steps (zero-order hold between decisions 0.25–0.5 s apart): at least
    // half of the 10 Hz samples repeat the previous elevator command exactly.
    let same = a
        .windows(2)
        .filter(|w| w[0].commands.elevator_rad == w[1].commands.elevator_rad)
        .count();
    assert!(same * 2 > a.len(), "{same} of {} samples held", a.len());
    // The autopilot's stick moves every sample.
    let ap = fly(
        &resolved(&calm_approach("autopilot", 25.0, 150.0, 2.5)),
        "hold",
        None,
    );
    let ap_same = ap
        .windows(2)
        .filter(|w| w[0].commands.elevator_rad == w[1].commands.elevator_rad)
        .count();
    assert!(ap_same * 4 < ap.len(), "autopilot held {ap_same}");
}

#[test]
fn autothrottle_retards_in_paper_nominal_headwind_onset_before_the_warning() {
    let text = scenario::EMBEDDED
        .iter()
        .find(|(n, _)| *n == "paper-nominal")
        .unwrap()
        .1;
    let path = Path::new("scenarios/paper-nominal.toml");
    let base = scenario::load("paper-nominal").unwrap();
    // The autothrottle holds the paper's trimmed speed (75 m/s TAS at 500 m, as EAS).
    let eas0 = base.initial.trim.eas_mps;
    let with_ap = |calm: bool| {
        let mut f = ScenarioFile::parse(text, path).unwrap();
        f.approach = Some(ApproachFile {
            mode: ApproachMode::Autopilot,
            phase: Phase::Approach,
            speed_eas_mps: Some(eas0),
            ..Default::default()
        });
        if calm {
            f.wind.clear();
        }
        scenario::resolve(f, path).unwrap()
    };
    let trim_thr = base.initial.trim.throttle;
    let before = |rows: &[Snapshot]| -> Vec<Snapshot> {
        rows.iter()
            .filter(|s| s.t_s < 10.0 - 1e-9)
            .copied()
            .collect()
    };
    let calm = before(&fly(&with_ap(true), "procedure", None));
    let burst = before(&fly(&with_ap(false), "procedure", None));
    let held = before(&fly(&base, "procedure", None));
    let min_lever = |r: &[Snapshot]| {
        r.iter()
            .map(|s| s.commands.throttle)
            .fold(f64::INFINITY, f64::min)
    };
    // Calm: the lever stays at trim; trim held: constant by definition.
    assert!(
        (min_lever(&calm) - trim_thr).abs() < 0.02,
        "calm lever {}",
        min_lever(&calm)
    );
    assert!(held.iter().all(|s| s.commands.throttle == trim_thr));
    // The headwind onset: the autothrottle retards measurably before the warning …
    let retard = trim_thr - min_lever(&burst);
    assert!(
        retard >= 0.05,
        "autothrottle retard before the warning {retard:.3}"
    );
    let last = burst.last().unwrap();
    assert!(
        last.thrust_n < 0.9 * held.last().unwrap().thrust_n,
        "thrust at the warning {} vs trim held {}",
        last.thrust_n,
        held.last().unwrap().thrust_n
    );
    // … and the autopilot pushes over to stay on the beam where trim held balloons.
    let pitch = |r: &[Snapshot]| r.last().unwrap().euler.pitch_rad.to_degrees();
    assert!(
        pitch(&burst) < pitch(&held) - 2.0,
        "pitch at the warning: autopilot {:.1} deg, trim held {:.1} deg",
        pitch(&burst),
        pitch(&held)
    );
}

#[test]
fn the_warning_height_places_the_start_on_the_glidepath_and_leaves_the_burst_alone() {
    let text = scenario::EMBEDDED
        .iter()
        .find(|(n, _)| *n == "approach-low-autopilot")
        .unwrap()
        .1;
    let path = Path::new("scenarios/approach-low-autopilot.toml");
    let mut rings = Vec::new();
    for ft in [1500.0, 1000.0, 500.0, 200.0] {
        let mut f = ScenarioFile::parse(text, path).unwrap();
        f.apply(&Overrides {
            warning_height_ft: Some(ft),
            ..Default::default()
        });
        let with_burst = scenario::resolve(f.clone(), path).unwrap();
        f.wind.clear();
        let sc = scenario::resolve(f, path).unwrap();
        let rows = fly(&sc, "hold", None);
        let at = rows.iter().find(|s| (s.t_s - 10.0).abs() < 1e-6).unwrap();
        assert!(
            (at.height_m - ft_to_m(ft)).abs() < 1.5,
            "{ft} ft: height at the warning {:.1} m",
            at.height_m
        );
        // Above the runway threshold, short of it.
        assert!(sc.approach.runway.along_m(&at.position_ned_m) < 0.0);
        if let ResolvedWind::VortexRing { ring, .. } = with_burst.wind[0] {
            rings.push((ring.ring_height_m, ring.ring_radius_m, ring.core.radius_m()));
        }
        // The burst axis is abeam the nominal path at the closest-approach time.
        let nominal = with_burst.encounter.nominal_point_ned_m;
        assert!(
            -nominal[2] < ft_to_m(ft),
            "{ft}: closest approach below the warning height"
        );
    }
    assert_eq!(rings.len(), 4);
    assert!(
        rings.windows(2).all(|w| w[0] == w[1]),
        "the burst follows the weather: {rings:?}"
    );
}

#[test]
fn low_encounter_ground_contact_is_a_crash_and_the_procedure_climbs_away() {
    let low = scenario_with(
        "approach-low-autopilot",
        Overrides {
            warning_height_ft: Some(200.0),
            max_downdraft_mps: Some(20.0),
            ..Default::default()
        },
    );
    let mut hold = control::build("hold").unwrap();
    let f = episode::fly(&low, hold.as_mut(), WarningMode::Fixed, None);
    assert_eq!(
        f.episode.outcome,
        Outcome::Crashed,
        "trim held from 200 ft in a 20 m/s burst"
    );
    assert!(f.episode.metrics.min_height_m <= 0.0);
    let calm_low = {
        let text = scenario::EMBEDDED
            .iter()
            .find(|(n, _)| *n == "approach-low-autopilot")
            .unwrap()
            .1;
        let path = Path::new("scenarios/approach-low-autopilot.toml");
        let mut f = ScenarioFile::parse(text, path).unwrap();
        f.wind.clear();
        f.apply(&Overrides {
            warning_height_ft: Some(200.0),
            ..Default::default()
        });
        scenario::resolve(f, path).unwrap()
    };
    let mut proc_ = control::build("procedure").unwrap();
    let f = episode::fly(&calm_low, proc_.as_mut(), WarningMode::Fixed, None);
    assert_eq!(f.episode.outcome, Outcome::Running);
    assert!(
        f.episode.metrics.min_height_m > 30.0,
        "{}",
        f.episode.metrics.min_height_m
    );
}

// ------------------------------------------------------------------------------------------------
// Take-off: flaps 5, gear up
// ------------------------------------------------------------------------------------------------

fn takeoff_aircraft() -> Aircraft {
    Aircraft::b737_800("paper")
        .unwrap()
        .with_mass(79_000.0)
        .with_configuration("takeoff")
        .expect("the shipped aircraft has a take-off configuration")
}

/// The 1-g stall speed found by trimming level flight at falling speed until α reaches the CL
/// peak (an independent check of the formula behind V_SR: the trim includes the elevator's lift).
fn stall_speed_by_trim(ac: &Aircraft) -> f64 {
    let ok = |v: f64| {
        trim::trim(
            ac,
            &TrimCondition {
                airspeed_mps: v,
                flight_path_angle_rad: 0.0,
                height_m: 10.0,
                field_elevation_m: 0.0,
                stabilizer_units: ac.stabilizer.units,
                unknown: TrimUnknown::Elevator,
            },
        )
        .is_ok_and(|t| t.alpha_rad < ac.alpha_cl_max_rad)
    };
    let (mut lo, mut hi) = (40.0, 120.0);
    assert!(ok(hi) && !ok(lo));
    for _ in 0..50 {
        let m = 0.5 * (lo + hi);
        if ok(m) { hi = m } else { lo = m }
    }
    hi
}

#[test]
fn takeoff_configuration_meets_the_published_facts() {
    let ac = takeoff_aircraft();
    assert_eq!(ac.configuration, "takeoff");
    let sp = reference_speeds(&ac);
    // V2 ≥ 1.13 V_SR (14 CFR 25.107(b)) against the stall found by trimming.
    let vs_trim = stall_speed_by_trim(&ac);
    assert!(
        sp.v2_mps >= 1.13 * vs_trim,
        "V2 {} vs 1.13 × {vs_trim}",
        sp.v2_mps
    );
    assert_within(
        "V_SR above the trimmed stall (kt)",
        mps_to_kt(sp.v_sr_mps - vs_trim),
        0.0,
        2.0,
    );
    // V2 at MTOW flaps 5: about 155–162 kt in the FCOM tables (recollection, unverified: L).
    assert_within("V2 at 79 t (kt)", mps_to_kt(sp.v2_mps), 150.0, 168.0);
    // Flaps 5 stalls faster than flaps 30 at the same mass.
    let landing = Aircraft::b737_800("paper").unwrap().with_mass(79_000.0);
    assert!(reference_speeds(&landing).v_sr_mps < sp.v_sr_mps);
    // Trim at V2 + 10 kt with take-off thrust: converged, elevator inside its travel, α well below
    // the shaker, and the stabiliser for zero elevator inside the take-off band (about 2.5–8.5).
    let sc = scenario("takeoff");
    let t = sc.initial.trim;
    assert!(
        t.residuals.iter().all(|r| r.abs() < 1e-6),
        "{:?}",
        t.residuals
    );
    assert!(
        (t.throttle - sc.aircraft.profile.throttle_max).abs() < 1e-6,
        "take-off thrust"
    );
    assert!(t.alpha_rad < sc.aircraft.stick_shaker_alpha_rad - 2f64.to_radians());
    assert_within(
        "climb speed V2 + 10 kt (EAS, kt)",
        mps_to_kt(t.eas_mps),
        mps_to_kt(sp.v2_mps) + 9.0,
        mps_to_kt(sp.v2_mps) + 11.0,
    );
    let stab = trim::trim(
        &sc.aircraft,
        &TrimCondition {
            airspeed_mps: t.airspeed_mps,
            flight_path_angle_rad: t.flight_path_angle_rad,
            height_m: -sc.initial.position_ned_m[2],
            field_elevation_m: 0.0,
            stabilizer_units: sc.aircraft.stabilizer.units,
            unknown: TrimUnknown::Stabilizer,
        },
    )
    .unwrap();
    assert_within(
        "take-off stabiliser (units)",
        stab.stabilizer_units,
        2.5,
        8.5,
    );
    // Climb gradients at V2 from a level trim (thrust = drag + the small α terms): one engine
    // out ≥ 2.4 % (14 CFR 25.121(b) second segment, met at MTOW by the certified aircraft;
    // windmilling and asymmetry drag not modelled, so this is optimistic), all engines in
    // 10–22 % (ESTIMATE for a twin with T/W ≈ 0.3).
    let atm = atmosphere::isa(10.0);
    let v2_tas = sp.v2_mps / atm.sigma().sqrt();
    let level = trim::trim(
        &ac,
        &TrimCondition {
            airspeed_mps: v2_tas,
            flight_path_angle_rad: 0.0,
            height_m: 10.0,
            field_elevation_m: 0.0,
            stabilizer_units: ac.stabilizer.units,
            unknown: TrimUnknown::Elevator,
        },
    )
    .unwrap();
    let w = ac.mass_kg * shearguard::units::G0_MPS2;
    let t_max = ac.max_thrust_n(atm.sigma(), v2_tas / atm.speed_of_sound_mps);
    let oei = (0.5 * t_max - level.thrust_n) / w;
    let aeo = (t_max - level.thrust_n) / w;
    assert!(
        oei >= 0.024,
        "one-engine-out gradient at V2 {:.2} %",
        100.0 * oei
    );
    assert_within("all-engine gradient at V2", aeo, 0.10, 0.22);
    // The scenario's climb at V2 + 10 kt is that steep, within a few tenths.
    assert_within(
        "climb gradient at V2 + 10 kt",
        t.flight_path_angle_rad.tan(),
        0.10,
        0.22,
    );
}

#[test]
fn takeoff_encounter_climbs_with_take_off_thrust_and_the_procedure_variant_keeps_the_nose_up() {
    let sc = scenario("takeoff");
    assert_eq!(sc.approach.phase, Phase::Takeoff);
    // Before the warning: speed on pitch at V2 + 10 kt with take-off thrust.
    let rows = fly(&sc, "procedure", None);
    let pre: Vec<&Snapshot> = rows.iter().filter(|s| s.t_s < 5.0 - 1e-9).collect();
    assert!(
        pre.iter()
            .all(|s| (s.commands.throttle - sc.aircraft.profile.throttle_max).abs() < 1e-6)
    );
    let h0 = rows[0].height_m;
    assert!(pre.last().unwrap().height_m > h0 + 20.0, "climbing");
    let at_warning = rows.iter().find(|s| (s.t_s - 5.0).abs() < 1e-6).unwrap();
    assert!(
        (at_warning.height_m - ft_to_m(300.0)).abs() < 3.0,
        "{}",
        at_warning.height_m
    );
    // The take-off variant: while the aircraft sinks below the warning height it never lowers
    // the nose below the attitude it had (down to 15°); the approach variant would rotate down.
    let mut approach_like = sc.clone();
    approach_like.approach.phase = Phase::Approach;
    let rows_a = fly(&approach_like, "procedure", None);
    let pitch_min_after = |r: &[Snapshot]| {
        r.iter()
            .filter(|s| s.t_s >= 5.0 && s.t_s <= 12.0)
            .map(|s| s.euler.pitch_rad.to_degrees())
            .fold(f64::INFINITY, f64::min)
    };
    assert!(
        pitch_min_after(&rows) >= pitch_min_after(&rows_a) - 1e-9,
        "take-off variant {} vs approach {}",
        pitch_min_after(&rows),
        pitch_min_after(&rows_a)
    );
    assert!(
        rows.iter()
            .all(|s| !matches!(s.outcome, Outcome::Crashed | Outcome::Diverged))
    );
}

// ------------------------------------------------------------------------------------------------
// Bad input
// ------------------------------------------------------------------------------------------------

#[track_caller]
fn bad(text: &str, fields: &[&str]) {
    let e = resolve_text(text)
        .map(|_| ())
        .expect_err("the bad scenario resolved");
    let msg = e.to_string();
    assert!(
        msg.contains("scenarios/test-envelope.toml"),
        "names the file: {msg}"
    );
    for f in fields {
        assert!(msg.contains(f), "does not name `{f}`: {msg}");
    }
}

#[test]
fn bad_envelope_input_names_the_file_and_the_field() {
    let good = calm_approach("autopilot", 0.0, 0.0, 0.0);
    resolved(&good);
    // A configuration the aircraft file lacks: names the scenario field and the aircraft's.
    bad(
        &good.replace("configuration = \"landing\"", "configuration = \"flaps15\""),
        &[
            "initial.configuration",
            "configurations.flaps15",
            "aircraft/b737-800.toml",
        ],
    );
    // The runway behind the aircraft: its direction opposite, or the start past the threshold.
    bad(
        &format!("{good}[runway]\nheading_deg = 180.0\n"),
        &["runway.heading_deg", "behind"],
    );
    let past = good.replace(
        &good
            .lines()
            .find(|l| l.starts_with("north_m"))
            .unwrap()
            .to_string(),
        "north_m = 500.0",
    );
    bad(&past, &["initial.north_m", "behind"]);
    // A glideslope that never intercepts: far above it (11° seen from the antenna) on a path
    // parallel to it.
    let above = good.replace(
        &good
            .lines()
            .find(|l| l.starts_with("north_m"))
            .unwrap()
            .to_string(),
        "north_m = -2000.0",
    );
    bad(&above, &["initial.height_m", "never intercepted"]);
    // Unknown keys in the new tables.
    let e = resolve_text(&good.replace("mode = \"autopilot\"", "mode = \"autopilot\"\nflaps = 5"))
        .map(|_| ())
        .unwrap_err();
    assert!(e.to_string().contains("flaps"), "{e}");
    let e = resolve_text(&good.replace("mode = \"autopilot\"", "mode = \"autoland\""))
        .map(|_| ())
        .unwrap_err();
    assert!(e.to_string().contains("autoland"), "{e}");
    // Both a start height and a warning height.
    bad(
        &good.replace(
            "warning_time_s = 1000.0",
            "warning_time_s = 10.0\nwarning_height_ft = 500.0",
        ),
        &["encounter.warning_height_ft", "not both"],
    );
    // A take-off warning so low that the start would be underground.
    let text = scenario::EMBEDDED
        .iter()
        .find(|(n, _)| *n == "takeoff")
        .unwrap()
        .1;
    let low = text.replace("warning_height_ft = 300.0", "warning_height_ft = 60.0");
    let path = Path::new("scenarios/test-envelope.toml");
    let e = scenario::resolve(ScenarioFile::parse(&low, path).unwrap(), path)
        .map(|_| ())
        .unwrap_err();
    assert!(e.to_string().contains("encounter.warning_height_ft"), "{e}");
}

#[test]
fn ranges_that_cannot_be_sampled_are_refused_at_load() {
    let dir = temp_dir("unsampleable");
    let text = scenario::EMBEDDED
        .iter()
        .find(|(n, _)| *n == "approach-low-autopilot")
        .unwrap()
        .1;
    let p = dir.join("bad.toml");
    std::fs::write(
        &p,
        text.replace(
            "warning_height_ft = [200.0, 1500.0]",
            "warning_height_ft = [200.0, 9000.0]",
        ),
    )
    .unwrap();
    let e = scenario::load(p.to_str().unwrap())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(p.to_str().unwrap()) && e.contains("randomize.warning_height_ft"),
        "{e}"
    );
    // The shipped file's ranges can be sampled.
    scenario::load("approach-low-autopilot").unwrap();
}

#[test]
fn suite_paths_resolve_relative_to_the_suite_file() {
    let dir = temp_dir("suite-relative");
    std::fs::create_dir_all(dir.join("sc")).unwrap();
    let text = scenario::EMBEDDED
        .iter()
        .find(|(n, _)| *n == "calm")
        .unwrap()
        .1;
    std::fs::write(dir.join("sc/mine.toml"), text).unwrap();
    let suite = "name = \"s\"\ndescription = \"d\"\nbase = \"sc/mine.toml\"\n[grid]\nwarning_height_ft = [500.0]\napproach_mode = [\"autopilot\"]\n";
    let sp = dir.join("suite.toml");
    std::fs::write(&sp, suite).unwrap();
    let (s, _) = scenario::load_suite(sp.to_str().unwrap()).unwrap();
    let cases = s.expand();
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0].id, "autopilot_h500ft");
    assert_eq!(cases[0].base, "sc/mine.toml");
    let loc = cases[0].scenario_ref().to_string();
    assert!(Path::new(&loc).is_file(), "{loc}");
    let sc = scenario::load_with(&loc, &cases[0].overrides).unwrap();
    assert_eq!(sc.approach.mode, ApproachMode::Autopilot);
    // A missing base names the suite file and `base`; the campaign writes nothing.
    let bad = dir.join("bad-suite.toml");
    std::fs::write(&bad, suite.replace("sc/mine.toml", "sc/missing.toml")).unwrap();
    let e = scenario::load_suite(bad.to_str().unwrap())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(bad.to_str().unwrap()) && e.contains("`base`"),
        "{e}"
    );
    let out = dir.join("out");
    let err = exits_2(
        &dir,
        &[
            "evaluate",
            "--controllers",
            "procedure",
            "--suite",
            bad.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(err.contains("base"), "{err}");
    assert!(
        !out.exists() || files_in(&out).is_empty(),
        "nothing written"
    );
    // A grid height out of range names the grid field.
    std::fs::write(&bad, suite.replace("[500.0]", "[90000.0]")).unwrap();
    let e = scenario::load_suite(bad.to_str().unwrap())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("grid.warning_height_ft[0]"), "{e}");
    let _ = kt_to_mps(0.0);
}

#[test]
fn the_pilot_flown_approach_uses_the_pilot_model_ranges() {
    let p = shearguard::episode::pilot_flown::PilotParams::default();
    let q = shearguard::control::pilot::PilotParams::default();
    assert_eq!(p.perception_delay_s, q.perception_delay_s);
    assert_eq!(p.decision_interval_s, q.decision_interval_s);
    assert_eq!(p.overcontrol_gain, q.overcontrol_gain);
}
