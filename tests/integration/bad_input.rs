//! Bad aircraft and scenario files: every error names the file and the field, and the CLI
//! writes nothing when the input is bad.
//!
//! Each bad file is the shipped text with one edit (asserted to apply exactly once, so a change
//! to the shipped file cannot silently turn a test into a no-op), written to its own temporary
//! directory.

use shearguard::scenario::{self, ScenarioError};
use shearguard::sim::aircraft::{Aircraft, AircraftError};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A fresh, empty directory under the system temp dir, unique to this process and call.
fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("shearguard-bad-input-{}-{n}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn shipped(rel: &str) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(rel)).unwrap_or_else(|e| panic!("reading {rel}: {e}"))
}

/// `text` with the single occurrence of `from` replaced by `to`.
#[track_caller]
fn edit(text: &str, from: &str, to: &str) -> String {
    let n = text.matches(from).count();
    assert_eq!(n, 1, "`{from}` must occur exactly once in the shipped text (found {n})");
    text.replacen(from, to, 1)
}

/// The 1-based line of the single occurrence of `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    let i = text.find(needle).unwrap();
    text[..i].matches('\n').count() + 1
}

#[track_caller]
fn assert_names(msg: &str, path: &Path, fields: &[&str]) {
    let p = path.display().to_string();
    assert!(msg.contains(&p), "the message does not name the file `{p}`:\n{msg}");
    for f in fields {
        assert!(msg.contains(f), "the message does not name `{f}`:\n{msg}");
    }
}

// ------------------------------------------------------------------------------------------------
// Aircraft files
// ------------------------------------------------------------------------------------------------

const AIRCRAFT: &str = "aircraft/b737-800.toml";

fn write_aircraft(tag: &str, text: &str) -> PathBuf {
    let p = temp_dir(tag).join("b737-800.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Write `text`, load it with `profile`, expect an error; returns the path and the error.
#[track_caller]
fn aircraft_err(tag: &str, text: &str, profile: &str) -> (PathBuf, AircraftError) {
    let p = write_aircraft(tag, text);
    match Aircraft::load(&p, profile) {
        Ok(_) => panic!("{tag}: the bad aircraft file {} loaded", p.display()),
        Err(e) => (p, e),
    }
}

#[test]
fn shipped_aircraft_copy_loads_with_both_profiles() {
    // The control case: the unedited text, written the same way, loads.
    let p = write_aircraft("good", &shipped(AIRCRAFT));
    for profile in ["paper", "published"] {
        let ac = Aircraft::load(&p, profile).unwrap_or_else(|e| panic!("{profile}: {e}"));
        assert_eq!(ac.profile.name, profile);
        assert_eq!(ac.mass_kg, 64000.0);
    }
}

#[test]
fn aircraft_malformed_toml_names_file_line_and_key() {
    let text = shipped(AIRCRAFT);
    // A unit written after the number.
    let bad = edit(&text, "mass_kg = 64000.0 ", "mass_kg = 64000.0 kg ");
    let line = line_of(&bad, "mass_kg = 64000.0 kg");
    let (p, e) = aircraft_err("malformed-value", &bad, "paper");
    assert!(matches!(e, AircraftError::Parse { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &["mass_kg", &format!("line {line}")]);

    // An unterminated table header.
    let bad = edit(&text, "[geometry]", "[geometry");
    let line = line_of(&bad, "[geometry");
    let (p, e) = aircraft_err("malformed-header", &bad, "paper");
    assert!(matches!(e, AircraftError::Parse { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &["geometry", &format!("line {line}")]);
}

#[test]
fn aircraft_unknown_keys_are_rejected_by_name() {
    let text = shipped(AIRCRAFT);
    for (tag, from, to, key) in [
        ("unknown-mass", "[mass]\n", "[mass]\nmass_lb = 141096.0\n", "mass_lb"),
        ("unknown-aero", "cm0 = -0.0094\n", "cm0 = -0.0094\ncm_alpha_per_deg = -0.02\n", "cm_alpha_per_deg"),
        ("unknown-profile-key", "stall_alpha_deg = 15.0\n\n[profiles.published]", "stall_alpha_deg = 15.0\nflap_deg = 30.0\n\n[profiles.published]", "flap_deg"),
        ("unknown-section", "[engine]\n", "[engines]\n", "engines"),
    ] {
        let (p, e) = aircraft_err(tag, &edit(&text, from, to), "paper");
        assert!(matches!(e, AircraftError::Parse { .. }), "{tag}: {e:?}");
        assert_names(&e.to_string(), &p, &[key]);
    }
}

#[test]
fn aircraft_missing_keys_are_named() {
    let text = shipped(AIRCRAFT);
    for (tag, line_start, key) in [
        ("missing-ixx", "ixx_kgm2 = 1.1e6", "ixx_kgm2"),
        ("missing-cl-max", "cl_max = 2.19", "cl_max"),
        ("missing-engine-model", "engine_model = \"jsbsim-spool\"", "engine_model"),
    ] {
        let i = text.find(line_start).unwrap();
        let j = i + text[i..].find('\n').unwrap() + 1;
        let bad = format!("{}{}", &text[..i], &text[j..]);
        assert_eq!(bad.matches(line_start).count(), 0);
        let (p, e) = aircraft_err(tag, &bad, "paper");
        assert!(matches!(e, AircraftError::Parse { .. }), "{tag}: {e:?}");
        assert_names(&e.to_string(), &p, &[key, "missing"]);
    }
}

#[test]
fn aircraft_out_of_range_values_name_the_field() {
    let text = shipped(AIRCRAFT);
    for (tag, from, to, profile, field) in [
        ("negative-mass", "mass_kg = 64000.0", "mass_kg = -64000.0", "paper", "mass.mass_kg"),
        ("nan-lift-slope", "cl_alpha_per_rad = 5.5", "cl_alpha_per_rad = nan", "paper", "aero.cl_alpha_per_rad"),
        ("unstable-cm-alpha", "cm_alpha_per_rad = -1.2", "cm_alpha_per_rad = 1.2", "paper", "aero.cm_alpha_per_rad"),
        ("shaker-above-stall", "stick_shaker_alpha_deg = 12.5", "stick_shaker_alpha_deg = 16.0", "paper", "stall.stick_shaker_alpha_deg"),
        ("stab-above-max", "\nunits = 7.0", "\nunits = 15.0", "paper", "stabilizer.units"),
        ("stab-below-min", "\nunits = 7.0", "\nunits = -1.0", "paper", "stabilizer.units"),
        ("paper-elevator-min-positive", "elevator_min_deg = -15.0", "elevator_min_deg = 5.0", "paper", "profiles.paper.elevator_min_deg"),
        ("published-elevator-min-positive", "elevator_min_deg = -19.3", "elevator_min_deg = 5.0", "published", "profiles.published.elevator_min_deg"),
    ] {
        let (p, e) = aircraft_err(tag, &edit(&text, from, to), profile);
        assert!(matches!(e, AircraftError::Range { .. }), "{tag}: {e:?}");
        assert_names(&e.to_string(), &p, &[&format!("`{field}`")]);
    }
}

#[test]
fn aircraft_unknown_profile_names_it_and_the_available_ones() {
    let p = write_aircraft("unknown-profile", &shipped(AIRCRAFT));
    let e = Aircraft::load(&p, "turbo").expect_err("no profile `turbo`");
    assert!(matches!(e, AircraftError::UnknownProfile { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &["`turbo`", "paper", "published"]);
}

#[test]
fn aircraft_missing_file_names_it() {
    let p = temp_dir("missing-aircraft").join("a320.toml");
    let e = Aircraft::load(&p, "paper").expect_err("no such file");
    assert!(matches!(e, AircraftError::Io { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &[]);
}

// ------------------------------------------------------------------------------------------------
// Scenario files
// ------------------------------------------------------------------------------------------------

const SCENARIO: &str = "scenarios/paper-nominal.toml";

fn write_scenario(tag: &str, text: &str) -> PathBuf {
    let p = temp_dir(tag).join(format!("{tag}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

#[track_caller]
fn scenario_err(tag: &str, text: &str) -> (PathBuf, ScenarioError) {
    let p = write_scenario(tag, text);
    match scenario::load(p.to_str().unwrap()) {
        Ok(_) => panic!("{tag}: the bad scenario {} loaded", p.display()),
        Err(e) => (p, e),
    }
}

#[test]
fn shipped_scenario_copy_loads_from_a_temp_dir() {
    let p = write_scenario("good", &shipped(SCENARIO));
    let sc = scenario::load(p.to_str().unwrap()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.name, "paper-nominal");
    assert_eq!(sc.source, p.display().to_string());
}

#[test]
fn scenario_parse_errors_name_file_and_key() {
    let text = shipped(SCENARIO);
    let cases: Vec<(&str, String, Vec<String>)> = vec![
        ("unknown-initial-key", edit(&text, "[initial]\n", "[initial]\nheight_ft = 1640.0\n"), vec!["height_ft".into()]),
        ("unknown-top-level-key", edit(&text, "duration_s = 40.0\n", "duration_s = 40.0\nduration_min = 1.0\n"), vec!["duration_min".into()]),
        ("unknown-ring-key", edit(&text, "kernel = \"exact\"\n", "kernel = \"exact\"\nring_radius_ft = 2000.0\n"), vec!["ring_radius_ft".into()]),
        ("unknown-wind-type", edit(&text, "type = \"vortex-ring\"", "type = \"tornado\""), vec!["tornado".into()]),
        ("unknown-crossing", edit(&text, "crossing = \"right\"\nlateral", "crossing = \"up\"\nlateral"), vec!["`up`".into()]),
        ("missing-warning", edit(&text, "warning_time_s = 10.0\n", ""), vec!["warning_time_s".into(), "missing".into()]),
        ("malformed", edit(&text, "[encounter]", "[encounter"), {
            let bad = edit(&text, "[encounter]", "[encounter");
            vec!["encounter".into(), format!("line {}", line_of(&bad, "[encounter"))]
        }),
    ];
    for (tag, bad, names) in &cases {
        let (p, e) = scenario_err(tag, bad);
        assert!(matches!(e, ScenarioError::Parse { .. }), "{tag}: {e:?}");
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        assert_names(&e.to_string(), &p, &names);
    }
}

#[test]
fn scenario_field_errors_name_file_and_field() {
    let text = shipped(SCENARIO);
    for (tag, from, to, field, also) in [
        ("ring-two-strengths", "max_downdraft_mps = 15.0\n", "max_downdraft_mps = 15.0\ncirculation_m2ps = 30000.0\n", "wind[0].max_downdraft_mps", "circulation_m2ps"),
        ("core-equals-radius", "core_radius_m = 120.0", "core_radius_m = 600.0", "wind[0].core_radius_m", "radius_m"),
        ("core-above-radius", "core_radius_m = 120.0", "core_radius_m = 900.0", "wind[0].core_radius_m", "900"),
        ("negative-duration", "duration_s = 40.0", "duration_s = -40.0", "duration_s", "-40"),
        ("clean-configuration", "configuration = \"landing\"", "configuration = \"clean\"", "initial.configuration", "clean"),
        ("control-rate-not-dividing", "control_hz = 10.0", "control_hz = 30.0", "sim.control_hz", "integer"),
        ("control-rate-zero", "control_hz = 10.0", "control_hz = 0.0", "sim.control_hz", "0"),
        ("randomize-reversed", "radius_m = [500.0, 700.0]", "radius_m = [700.0, 500.0]", "randomize.radius_m", "700"),
        ("missing-aircraft-file", "aircraft = \"aircraft/b737-800.toml\"", "aircraft = \"aircraft/a320neo.toml\"", "aircraft", "a320neo.toml"),
        ("stabilizer-out-of-range", "configuration = \"landing\"", "configuration = \"landing\"\nstabilizer_units = 20.0", "initial.stabilizer_units", "20"),
        ("negative-offset", "lateral_offset_m = 300.0", "lateral_offset_m = -300.0", "encounter.lateral_offset_m", "-300"),
        ("window-reversed", "window_end_s = 25.0", "window_end_s = 5.0", "encounter.window_end_s", "5"),
    ] {
        let (p, e) = scenario_err(tag, &edit(&text, from, to));
        assert!(matches!(e, ScenarioError::Field { .. }), "{tag}: {e:?}");
        assert_names(&e.to_string(), &p, &[&format!("`{field}`"), also]);
    }
}

#[test]
fn scenario_unknown_profile_names_the_profile() {
    let text = shipped(SCENARIO);
    let (p, e) = scenario_err("unknown-profile", &edit(&text, "profile = \"paper\"", "profile = \"fast\""));
    assert!(matches!(e, ScenarioError::Aircraft { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &["`fast`", "paper", "published"]);
}

#[test]
fn scenario_with_a_bad_aircraft_file_names_both_files_and_the_field() {
    // A project-like tree: ROOT/aircraft/bad.toml and ROOT/scenarios/s.toml (the aircraft path is
    // relative to the project root the scenario lives in).
    let root = temp_dir("bad-aircraft-tree");
    std::fs::create_dir_all(root.join("aircraft")).unwrap();
    std::fs::create_dir_all(root.join("scenarios")).unwrap();
    let ac = root.join("aircraft/bad.toml");
    std::fs::write(&ac, edit(&shipped(AIRCRAFT), "mass_kg = 64000.0", "mass_kg = -1.0")).unwrap();
    let sp = root.join("scenarios/s.toml");
    std::fs::write(&sp, edit(&shipped(SCENARIO), "aircraft = \"aircraft/b737-800.toml\"", "aircraft = \"aircraft/bad.toml\"")).unwrap();
    let e = scenario::load(sp.to_str().unwrap()).expect_err("the aircraft has a negative mass");
    assert!(matches!(e, ScenarioError::Aircraft { .. }), "{e:?}");
    let msg = e.to_string();
    assert_names(&msg, &sp, &["`mass.mass_kg`"]);
    assert!(msg.contains("bad.toml"), "the aircraft file is not named:\n{msg}");
}

#[test]
fn scenario_mass_override_must_be_positive() {
    let text = shipped(SCENARIO);
    let (p, e) = scenario_err("negative-mass-override", &edit(&text, "profile = \"paper\"\n", "profile = \"paper\"\nmass_kg = -5.0\n"));
    assert!(matches!(e, ScenarioError::Field { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &["`mass_kg`"]);
}

// ------------------------------------------------------------------------------------------------
// The CLI on bad input: exit code 2, `error:` naming the field, nothing written
// ------------------------------------------------------------------------------------------------

fn shearguard(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shearguard")).args(args).current_dir(dir).output().expect("running shearguard")
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn cli_simulate_on_a_bad_scenario_exits_2_and_writes_nothing() {
    let dir = temp_dir("cli-bad-scenario");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, edit(&shipped(SCENARIO), "core_radius_m = 120.0", "core_radius_m = 600.0")).unwrap();
    let out_dir = dir.join("out");
    let csv = out_dir.join("X.csv");
    let png = out_dir.join("X.png");
    let o = shearguard(&dir, &["simulate", "--scenario", bad.to_str().unwrap(), "--out", csv.to_str().unwrap(), "--plot", png.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(stderr.starts_with("error:"), "stderr:\n{stderr}");
    assert!(stderr.contains("wind[0].core_radius_m") && stderr.contains("bad.toml"), "stderr:\n{stderr}");
    assert!(!csv.exists() && !png.exists(), "an output was written");
    assert!(!out_dir.exists() || files_in(&out_dir).is_empty(), "left behind: {:?}", files_in(&out_dir));
    assert_eq!(files_in(&dir), vec!["bad.toml".to_string()], "something was written next to the scenario");
}

#[test]
fn cli_simulate_with_a_bad_control_table_exits_2_and_writes_nothing() {
    let dir = temp_dir("cli-bad-controls");
    let ctl = dir.join("controls.csv");
    std::fs::write(&ctl, "t_s,throttle,elevator_deg,rudder_deg,aileron_deg\n0,0.2,0,0,0\n10,1.5,0,0,0\n").unwrap();
    let csv = dir.join("X.csv");
    let o = shearguard(&dir, &["simulate", "--scenario", "calm", "--controls", ctl.to_str().unwrap(), "--out", csv.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(stderr.starts_with("error:") && stderr.contains(&format!("{}:3", ctl.display())) && stderr.contains("throttle"), "stderr:\n{stderr}");
    assert_eq!(files_in(&dir), vec!["controls.csv".to_string()]);
}

#[test]
fn cli_unknown_scenario_exits_2_naming_it() {
    let dir = temp_dir("cli-unknown-scenario");
    let o = shearguard(&dir, &["scenario", "show", "no-such-scenario"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(stderr.starts_with("error:") && stderr.contains("no-such-scenario") && stderr.contains("paper-nominal"), "stderr:\n{stderr}");
}

/// A failing figure must not leave the trajectory behind either: the command fails (exit 2), so
/// none of its outputs should appear. Today the CSV is written before the figure is attempted
/// (src/main.rs `simulate`), and the figure is neither written atomically nor given its directory.
#[test]
#[ignore = "bug: simulate writes --out before --plot fails (see the report)"]
fn cli_simulate_writes_no_csv_when_the_figure_fails() {
    let dir = temp_dir("cli-plot-fails");
    let csv = dir.join("run.csv");
    for plot in [dir.join("no-such-dir/run.png"), dir.join("run.txt")] {
        let o = shearguard(&dir, &["simulate", "--scenario", "calm", "--script", "hold", "--out", csv.to_str().unwrap(), "--plot", plot.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "stderr:\n{stderr}");
        assert!(!csv.exists(), "{}: the CSV was written although the command failed ({stderr})", plot.display());
    }
}
