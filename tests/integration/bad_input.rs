//! Bad aircraft and scenario files: every error names the file and the field, and the CLI
//! writes nothing when the input is bad.
//!
//! Each bad file is the shipped text with one edit, written to its own temporary directory.
//! Edits address a key inside its `[section]` (not a literal number), and assert that they
//! apply exactly once, so retuning the shipped files neither breaks these tests nor turns one
//! into a no-op.

use crate::util::{
    CONTROL_TABLE_HEADER, TempDir, exits_2, files_in, ok, s, simulate_calm, temp_dir,
};
use shearguard::scenario::{self, ScenarioError};
use shearguard::sim::aircraft::{Aircraft, AircraftError};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const AIRCRAFT: &str = "aircraft/b737-800.toml";
const SCENARIO: &str = "scenarios/paper-nominal.toml";

fn shipped(rel: &str) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(rel))
        .unwrap_or_else(|e| panic!("reading {rel}: {e}"))
}

/// `text` with the single occurrence of `from` replaced by `to`.
#[track_caller]
fn edit(text: &str, from: &str, to: &str) -> String {
    let n = text.matches(from).count();
    assert_eq!(
        n, 1,
        "`{from}` must occur exactly once in the shipped text (found {n})"
    );
    text.replacen(from, to, 1)
}

/// Byte range of the line `key = …` (with its newline) in `section` (`""`: the top level, before
/// the first header; otherwise the first line equal to the header, e.g. `[[wind]]`).
#[track_caller]
fn key_line(text: &str, section: &str, key: &str) -> std::ops::Range<usize> {
    let mut pos = 0;
    let mut inside = section.is_empty();
    let mut found = None;
    for line in text.split_inclusive('\n') {
        let t = line.trim();
        if t.starts_with('[') {
            if inside && found.is_some() {
                break;
            }
            inside = t == section && found.is_none();
        } else if inside && t.split('=').next().map(str::trim) == Some(key) && t.contains('=') {
            assert!(found.is_none(), "`{key}` twice in `{section}`");
            found = Some(pos..pos + line.len());
        }
        pos += line.len();
    }
    found.unwrap_or_else(|| panic!("no `{key}` in section `{section}` of the shipped text"))
}

/// The value of `key` in `section` (the text after `=`, without a trailing comment).
#[track_caller]
fn get(text: &str, section: &str, key: &str) -> String {
    let line = &text[key_line(text, section, key)];
    let v = line.split_once('=').unwrap().1;
    v.split('#').next().unwrap().trim().to_string()
}

#[track_caller]
fn get_f64(text: &str, section: &str, key: &str) -> f64 {
    get(text, section, key).parse().unwrap()
}

/// `text` with the line of `key` in `section` replaced by `lines` (empty: removed).
#[track_caller]
fn set(text: &str, section: &str, key: &str, lines: &str) -> String {
    let r = key_line(text, section, key);
    let nl = if lines.is_empty() || lines.ends_with('\n') {
        ""
    } else {
        "\n"
    };
    format!("{}{lines}{nl}{}", &text[..r.start], &text[r.end..])
}

/// The 1-based line of the first occurrence of `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    let i = text.find(needle).unwrap();
    text[..i].matches('\n').count() + 1
}

#[track_caller]
fn assert_names(msg: &str, path: &Path, fields: &[&str]) {
    let p = path.display().to_string();
    assert!(
        msg.contains(&p),
        "the message does not name the file `{p}`:\n{msg}"
    );
    // The rest must name the field (not merely repeat a tag of the temporary file's path).
    let rest = msg.replace(&p, "");
    for f in fields {
        assert!(rest.contains(f), "the message does not name `{f}`:\n{msg}");
    }
}

#[test]
fn the_edit_helpers_address_keys_by_section() {
    let t = "a = 1\n[s]\nx = 2 # c\ny = [1, 2]\n[[w]]\nx = 3\n[[w]]\nx = 4\n";
    assert_eq!(get(t, "", "a"), "1");
    assert_eq!(get(t, "[s]", "x"), "2");
    assert_eq!(get(t, "[[w]]", "x"), "3");
    assert_eq!(
        set(t, "[s]", "y", ""),
        "a = 1\n[s]\nx = 2 # c\n[[w]]\nx = 3\n[[w]]\nx = 4\n"
    );
    assert_eq!(
        set(t, "[[w]]", "x", "x = 9\nz = 1"),
        "a = 1\n[s]\nx = 2 # c\ny = [1, 2]\n[[w]]\nx = 9\nz = 1\n[[w]]\nx = 4\n"
    );
}

// ------------------------------------------------------------------------------------------------
// Aircraft files
// ------------------------------------------------------------------------------------------------

/// Write `text` as `name` in a fresh temporary directory; returns the directory (keep it: the
/// file goes with it) and the file's path.
fn write_temp(tag: &str, name: &str, text: &str) -> (TempDir, PathBuf) {
    let dir = temp_dir(tag);
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

fn write_aircraft(tag: &str, text: &str) -> (TempDir, PathBuf) {
    write_temp(tag, "b737-800.toml", text)
}

/// Write `text`, load it with `profile`, expect an error; returns the path and the error.
#[track_caller]
fn aircraft_err(tag: &str, text: &str, profile: &str) -> (PathBuf, AircraftError) {
    let (_dir, p) = write_aircraft(tag, text);
    match Aircraft::load(&p, profile) {
        Ok(_) => panic!("{tag}: the bad aircraft file {} loaded", p.display()),
        Err(e) => (p, e),
    }
}

/// Load `text` with the `paper` profile, expect a parse error that names the file and `fields`.
#[track_caller]
fn assert_aircraft_parse_error(tag: &str, text: &str, fields: &[&str]) {
    let (p, e) = aircraft_err(tag, text, "paper");
    assert!(matches!(e, AircraftError::Parse { .. }), "{tag}: {e:?}");
    assert_names(&e.to_string(), &p, fields);
}

#[test]
fn shipped_aircraft_copy_loads_with_both_profiles() {
    // The control case: the unedited text, written the same way, loads.
    let text = shipped(AIRCRAFT);
    let (_dir, p) = write_aircraft("good", &text);
    for profile in ["paper", "published"] {
        let ac = Aircraft::load(&p, profile).unwrap_or_else(|e| panic!("{profile}: {e}"));
        assert_eq!(ac.profile.name, profile);
        assert_eq!(ac.mass_kg, get_f64(&text, "[mass]", "mass_kg"));
    }
}

#[test]
fn aircraft_malformed_toml_names_file_line_and_key() {
    let text = shipped(AIRCRAFT);
    // A unit written after the number.
    let bad_line = format!("mass_kg = {} kg", get(&text, "[mass]", "mass_kg"));
    let bad = set(&text, "[mass]", "mass_kg", &bad_line);
    let line = line_of(&bad, &bad_line);
    assert_aircraft_parse_error(
        "malformed-value",
        &bad,
        &["mass_kg", &format!("line {line}")],
    );

    // An unterminated table header.
    let bad = edit(&text, "\n[geometry]\n", "\n[geometry\n");
    let line = line_of(&bad, "[geometry");
    assert_aircraft_parse_error(
        "malformed-header",
        &bad,
        &["geometry", &format!("line {line}")],
    );
}

#[test]
fn aircraft_unknown_keys_are_rejected_by_name() {
    let text = shipped(AIRCRAFT);
    for (tag, header, key) in [
        ("unknown-mass", "[mass]", "mass_lb"),
        ("unknown-aero", "[aero]", "cm_alpha_per_deg"),
        ("unknown-profile-key", "[profiles.paper]", "flap_deg"),
    ] {
        let from = format!("\n{header}\n");
        let bad = edit(&text, &from, &format!("{from}{key} = 1.0\n"));
        let line = format!("line {}", line_of(&bad, &format!("{key} = 1.0")));
        assert_aircraft_parse_error(tag, &bad, &[&format!("unknown field `{key}`"), &line]);
    }
    let bad = edit(&text, "\n[engine]\n", "\n[engines]\n");
    assert_aircraft_parse_error("unknown-section", &bad, &["unknown field `engines`"]);
}

#[test]
fn aircraft_missing_keys_are_named() {
    let text = shipped(AIRCRAFT);
    for (tag, section, key) in [
        ("missing-ixx", "[mass]", "ixx_kgm2"),
        ("missing-cl-max", "[stall]", "cl_max"),
        (
            "missing-engine-model",
            "[profiles.published]",
            "engine_model",
        ),
        ("missing-name", "", "name"),
    ] {
        let bad = set(&text, section, key, "");
        assert_aircraft_parse_error(tag, &bad, &[&format!("missing field `{key}`")]);
    }
}

#[test]
fn aircraft_out_of_range_values_name_the_field() {
    let text = shipped(AIRCRAFT);
    let stall_alpha = get_f64(&text, "[stall]", "alpha_cl_max_deg");
    let stab_min = get_f64(&text, "[stabilizer]", "min_units");
    let stab_max = get_f64(&text, "[stabilizer]", "max_units");
    let cm_alpha = get_f64(&text, "[aero]", "cm_alpha_per_rad");
    for (tag, section, key, value, profile, field) in [
        (
            "negative-mass",
            "[mass]",
            "mass_kg",
            "-64000.0".to_string(),
            "paper",
            "mass.mass_kg",
        ),
        (
            "nan-lift-slope",
            "[aero]",
            "cl_alpha_per_rad",
            "nan".into(),
            "paper",
            "aero.cl_alpha_per_rad",
        ),
        (
            "unstable-cm-alpha",
            "[aero]",
            "cm_alpha_per_rad",
            format!("{:?}", cm_alpha.abs()),
            "paper",
            "aero.cm_alpha_per_rad",
        ),
        (
            "shaker-above-stall",
            "[stall]",
            "stick_shaker_alpha_deg",
            format!("{:?}", stall_alpha + 1.0),
            "paper",
            "stall.stick_shaker_alpha_deg",
        ),
        (
            "stab-above-max",
            "[stabilizer]",
            "units",
            format!("{:?}", stab_max + 0.5),
            "paper",
            "stabilizer.units",
        ),
        (
            "stab-below-min",
            "[stabilizer]",
            "units",
            format!("{:?}", stab_min - 0.5),
            "paper",
            "stabilizer.units",
        ),
        (
            "paper-elevator-min-positive",
            "[profiles.paper]",
            "elevator_min_deg",
            "5.0".into(),
            "paper",
            "profiles.paper.elevator_min_deg",
        ),
        (
            "published-elevator-min-positive",
            "[profiles.published]",
            "elevator_min_deg",
            "5.0".into(),
            "published",
            "profiles.published.elevator_min_deg",
        ),
    ] {
        let bad = set(&text, section, key, &format!("{key} = {value}"));
        let (p, e) = aircraft_err(tag, &bad, profile);
        assert!(matches!(e, AircraftError::Range { .. }), "{tag}: {e:?}");
        assert_names(&e.to_string(), &p, &[&format!("`{field}`")]);
    }
}

#[test]
fn aircraft_unknown_profile_names_it_and_the_available_ones() {
    let (_dir, p) = write_aircraft("unknown-profile", &shipped(AIRCRAFT));
    let e = Aircraft::load(&p, "turbo").expect_err("no profile `turbo`");
    assert!(matches!(e, AircraftError::UnknownProfile { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &["`turbo`", "paper", "published"]);
}

#[test]
fn aircraft_missing_file_names_it() {
    let dir = temp_dir("missing-aircraft");
    let p = dir.join("a320.toml");
    let e = Aircraft::load(&p, "paper").expect_err("no such file");
    assert!(matches!(e, AircraftError::Io { .. }), "{e:?}");
    assert_names(&e.to_string(), &p, &[]);
}

// ------------------------------------------------------------------------------------------------
// Scenario files
// ------------------------------------------------------------------------------------------------

fn write_scenario(tag: &str, text: &str) -> (TempDir, PathBuf) {
    write_temp(tag, &format!("{tag}.toml"), text)
}

#[track_caller]
fn scenario_err(tag: &str, text: &str) -> (PathBuf, ScenarioError) {
    let (_dir, p) = write_scenario(tag, text);
    match scenario::load(s(&p)) {
        Ok(_) => panic!("{tag}: the bad scenario {} loaded", p.display()),
        Err(e) => (p, e),
    }
}

#[test]
fn shipped_scenario_copy_loads_from_a_temp_dir() {
    let (_dir, p) = write_scenario("good", &shipped(SCENARIO));
    let sc = scenario::load(s(&p)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.name, "paper-nominal");
    assert_eq!(sc.source, p.display().to_string());
}

#[test]
fn scenario_parse_errors_name_file_and_key() {
    let text = shipped(SCENARIO);
    let with_line = |bad: String, needle: &str, mut names: Vec<String>| {
        names.push(format!("line {}", line_of(&bad, needle)));
        (bad, names)
    };
    let duration = get(&text, "", "duration_s");
    let cases: Vec<(&str, (String, Vec<String>))> = vec![
        (
            "unknown-initial-key",
            with_line(
                edit(&text, "\n[initial]\n", "\n[initial]\nheight_ft = 1640.0\n"),
                "height_ft",
                vec!["unknown field `height_ft`".into()],
            ),
        ),
        (
            "unknown-top-level-key",
            with_line(
                set(
                    &text,
                    "",
                    "duration_s",
                    &format!("duration_s = {duration}\nduration_min = 1.0"),
                ),
                "duration_min",
                vec!["unknown field `duration_min`".into()],
            ),
        ),
        (
            // Reported at the `[[wind]]` header (serde buffers an internally tagged table).
            "unknown-ring-key",
            (
                edit(
                    &text,
                    "type = \"vortex-ring\"\n",
                    "type = \"vortex-ring\"\nring_radius_ft = 2000.0\n",
                ),
                vec!["unknown field `ring_radius_ft`".into()],
            ),
        ),
        (
            "unknown-wind-type",
            with_line(
                edit(&text, "type = \"vortex-ring\"", "type = \"tornado\""),
                "tornado",
                vec!["unknown variant `tornado`".into(), "vortex-ring".into()],
            ),
        ),
        (
            "unknown-crossing",
            with_line(
                set(&text, "[encounter]", "crossing", "crossing = \"up\""),
                "\"up\"",
                vec!["unknown variant `up`".into(), "right".into()],
            ),
        ),
        (
            "missing-warning",
            (
                set(&text, "[encounter]", "warning_time_s", ""),
                vec!["missing field `warning_time_s`".into()],
            ),
        ),
        (
            "malformed",
            with_line(
                edit(&text, "\n[encounter]\n", "\n[encounter\n"),
                "[encounter",
                vec!["encounter".into()],
            ),
        ),
    ];
    for (tag, (bad, names)) in &cases {
        let (p, e) = scenario_err(tag, bad);
        assert!(matches!(e, ScenarioError::Parse { .. }), "{tag}: {e:?}");
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        assert_names(&e.to_string(), &p, &names);
    }
}

#[test]
fn scenario_field_errors_name_file_and_field() {
    let text = shipped(SCENARIO);
    let w = "[[wind]]";
    let radius = get_f64(&text, w, "radius_m");
    let strength = get(&text, w, "max_downdraft_mps");
    let configuration = get(&text, "[initial]", "configuration");
    let cases: Vec<(&str, String, &str, &str)> = vec![
        (
            "ring-two-strengths",
            set(
                &text,
                w,
                "max_downdraft_mps",
                &format!("max_downdraft_mps = {strength}\ncirculation_m2ps = 30000.0"),
            ),
            "wind[0].max_downdraft_mps",
            "circulation_m2ps",
        ),
        (
            "core-equals-radius",
            set(
                &text,
                w,
                "core_radius_m",
                &format!("core_radius_m = {radius:?}"),
            ),
            "wind[0].core_radius_m",
            "radius_m)",
        ),
        (
            "core-above-radius",
            set(
                &text,
                w,
                "core_radius_m",
                &format!("core_radius_m = {:?}", 1.5 * radius),
            ),
            "wind[0].core_radius_m",
            "radius_m)",
        ),
        (
            "negative-duration",
            set(&text, "", "duration_s", "duration_s = -40.0"),
            "duration_s",
            "-40",
        ),
        (
            "flaps40-configuration",
            set(
                &text,
                "[initial]",
                "configuration",
                "configuration = \"flaps40\"",
            ),
            "initial.configuration",
            "flaps40",
        ),
        (
            "control-rate-not-dividing",
            set(
                &text,
                "[sim]",
                "control_hz",
                &format!(
                    "control_hz = {:?}",
                    0.4 * get_f64(&text, "[sim]", "physics_hz")
                ),
            ),
            "sim.control_hz",
            "integer",
        ),
        (
            "control-rate-zero",
            set(&text, "[sim]", "control_hz", "control_hz = 0.0"),
            "sim.control_hz",
            "0 must be",
        ),
        (
            "randomize-reversed",
            set(
                &text,
                "[randomize]",
                "radius_m",
                "radius_m = [700.0, 500.0]",
            ),
            "randomize.radius_m",
            "[700, 500]",
        ),
        (
            "missing-aircraft-file",
            set(
                &text,
                "",
                "aircraft",
                "aircraft = \"aircraft/a320neo.toml\"",
            ),
            "aircraft",
            "a320neo.toml",
        ),
        (
            "stabilizer-out-of-range",
            set(
                &text,
                "[initial]",
                "configuration",
                &format!("configuration = {configuration}\nstabilizer_units = 20.0"),
            ),
            "initial.stabilizer_units",
            "20",
        ),
        (
            "negative-offset",
            set(
                &text,
                "[encounter]",
                "lateral_offset_m",
                "lateral_offset_m = -300.0",
            ),
            "encounter.lateral_offset_m",
            "-300",
        ),
        (
            "window-reversed",
            set(&text, "[encounter]", "window_end_s", "window_end_s = -1.0"),
            "encounter.window_end_s",
            "window_start_s",
        ),
        (
            "negative-mass-override",
            edit(&text, "\nduration_s", "\nmass_kg = -5.0\nduration_s"),
            "mass_kg",
            "-5",
        ),
    ];
    for (tag, bad, field, also) in &cases {
        let (p, e) = scenario_err(tag, bad);
        assert!(matches!(e, ScenarioError::Field { .. }), "{tag}: {e:?}");
        assert_names(&e.to_string(), &p, &[&format!("`{field}`"), also]);
    }
}

#[test]
fn scenario_unknown_profile_names_the_profile() {
    let text = shipped(SCENARIO);
    let (p, e) = scenario_err(
        "unknown-profile",
        &set(&text, "", "profile", "profile = \"fast\""),
    );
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
    std::fs::write(
        &ac,
        set(&shipped(AIRCRAFT), "[mass]", "mass_kg", "mass_kg = -1.0"),
    )
    .unwrap();
    let sp = root.join("scenarios/s.toml");
    std::fs::write(
        &sp,
        set(
            &shipped(SCENARIO),
            "",
            "aircraft",
            "aircraft = \"aircraft/bad.toml\"",
        ),
    )
    .unwrap();
    let e = scenario::load(s(&sp)).expect_err("the aircraft has a negative mass");
    assert!(matches!(e, ScenarioError::Aircraft { .. }), "{e:?}");
    let msg = e.to_string();
    assert_names(&msg, &sp, &["`mass.mass_kg`"]);
    assert!(
        msg.contains(&ac.display().to_string()),
        "the aircraft file {} is not named:\n{msg}",
        ac.display()
    );
}

// ------------------------------------------------------------------------------------------------
// The CLI on bad input: exit code 2, `error:` naming the field, nothing written
// ------------------------------------------------------------------------------------------------

#[test]
fn cli_simulate_on_a_bad_scenario_exits_2_and_writes_nothing() {
    let dir = temp_dir("cli-bad-scenario");
    let bad = dir.join("bad.toml");
    let text = shipped(SCENARIO);
    let radius = get(&text, "[[wind]]", "radius_m");
    std::fs::write(
        &bad,
        set(
            &text,
            "[[wind]]",
            "core_radius_m",
            &format!("core_radius_m = {radius}"),
        ),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let csv = out_dir.join("X.csv");
    let png = out_dir.join("X.png");
    let stderr = exits_2(
        &dir,
        &[
            "simulate",
            "--scenario",
            s(&bad),
            "--out",
            s(&csv),
            "--plot",
            s(&png),
        ],
    );
    assert!(stderr.starts_with("error:"), "stderr:\n{stderr}");
    assert!(
        stderr.contains("wind[0].core_radius_m") && stderr.contains(&bad.display().to_string()),
        "stderr:\n{stderr}"
    );
    assert!(!csv.exists() && !png.exists(), "an output was written");
    assert!(
        !out_dir.exists() || files_in(&out_dir).is_empty(),
        "left behind: {:?}",
        files_in(&out_dir)
    );
    assert_eq!(
        files_in(&dir),
        vec!["bad.toml".to_string()],
        "something was written next to the scenario"
    );
}

#[test]
fn cli_simulate_with_a_bad_control_table_exits_2_and_writes_nothing() {
    let dir = temp_dir("cli-bad-controls");
    let ctl = dir.join("controls.csv");
    std::fs::write(
        &ctl,
        format!("{CONTROL_TABLE_HEADER}\n0,0.2,0,0,0\n10,1.5,0,0,0\n"),
    )
    .unwrap();
    let csv = dir.join("X.csv");
    let stderr = exits_2(
        &dir,
        &simulate_calm(&["--controls", s(&ctl), "--out", s(&csv)]),
    );
    assert!(
        stderr.starts_with("error:")
            && stderr.contains(&format!("{}:3", ctl.display()))
            && stderr.contains("throttle"),
        "stderr:\n{stderr}"
    );
    assert_eq!(files_in(&dir), vec!["controls.csv".to_string()]);
}

#[test]
fn cli_unknown_scenario_exits_2_naming_it() {
    let dir = temp_dir("cli-unknown-scenario");
    let stderr = exits_2(&dir, &["scenario", "show", "no-such-scenario"]);
    assert!(
        stderr.starts_with("error:")
            && stderr.contains("no-such-scenario")
            && stderr.contains("paper-nominal"),
        "stderr:\n{stderr}"
    );
}

/// A failing figure must not leave the trajectory behind either: the command fails (exit 2), so
/// none of its outputs appear. A missing output directory is not a failure: it is created for
/// both outputs.
#[test]
fn cli_simulate_writes_no_csv_when_the_figure_fails() {
    let dir = temp_dir("cli-plot-fails");
    let csv = dir.join("run.csv");
    let fresh = dir.join("new-dir/run.png");
    let fresh_csv = dir.join("new-dir/run.csv");
    ok(
        &dir,
        &simulate_calm(&[
            "--script",
            "hold",
            "--out",
            s(&fresh_csv),
            "--plot",
            s(&fresh),
        ]),
    );
    assert!(fresh.exists() && fresh_csv.exists());
    for plot in [dir.join("run.txt"), dir.join("run")] {
        let stderr = exits_2(
            &dir,
            &simulate_calm(&["--script", "hold", "--out", s(&csv), "--plot", s(&plot)]),
        );
        assert!(
            !csv.exists(),
            "{}: the CSV was written although the command failed ({stderr})",
            plot.display()
        );
    }
}

/// `sitl-physics`: a lead or a run length out of range, or an unknown scenario, exits 2 naming
/// the option (negative numbers reach the check, not the argument parser).
#[test]
fn sitl_physics_options_out_of_range_are_refused() {
    let dir = temp_dir("sitl-physics-bad");
    for (args, want) in [
        (vec!["sitl-physics", "--lead-s", "-5"], "--lead-s -5"),
        (vec!["sitl-physics", "--lead-s", "nan"], "--lead-s NaN"),
        (vec!["sitl-physics", "--run-s", "-1"], "--run-s -1"),
        (vec!["sitl-physics", "--scenario", "no-such"], "no-such"),
    ] {
        let e = exits_2(&dir, &args);
        assert!(e.contains(want), "{args:?}: {e}");
    }
    assert!(files_in(&dir).is_empty());
}

/// `train --action-space`: a malformed space is refused naming it, and a guidance space with the
/// thrust rule on (the operational environment's default, or `--thrust-rule on|low`) is refused
/// naming both options; nothing is written.
#[test]
fn train_action_space_needs_a_known_space_and_the_thrust_rule_off() {
    let dir = temp_dir("train-action-space-bad");
    let suite = format!("{ROOT}/scenarios/suites/ops-train.toml");
    let base = [
        "train", "--algo", "mr-ppo", "--steps", "10", "--out", "p.onnx", "--suite", &suite,
    ];
    for (extra, want) in [
        (
            vec!["--action-space", "guidance:20"],
            "--action-space guidance:20",
        ),
        (
            vec!["--action-space", "stick"],
            "expected `surfaces` or `guidance:",
        ),
        (
            vec!["--env", "operational", "--action-space", "guidance:6"],
            "needs the thrust rule off",
        ),
        (
            vec!["--action-space", "guidance:6", "--thrust-rule", "low"],
            "--thrust-rule off",
        ),
    ] {
        let args: Vec<&str> = base.iter().copied().chain(extra.iter().copied()).collect();
        let e = exits_2(&dir, &args);
        assert!(e.contains(want), "{extra:?}: {e}");
    }
    assert!(files_in(&dir).is_empty());
}

/// Negative numbers on the command line: taken whole where a negative is valid (`--t -5` as
/// `--t=-5`), refused naming the option and the rule where it is not (`--spacing-m -20`: not
/// "unexpected argument '-2'"), and a point below the ground (NED: D > 0) refused naming `--at`.
#[test]
fn wind_negative_numbers_and_points_below_ground() {
    let dir = temp_dir("wind-negative");
    let at = [
        "wind",
        "--scenario",
        "paper-nominal",
        "--at",
        "0,0,-100",
        "--json",
    ];
    let spaced = ok(&dir, &[&at[..], &["--t", "-5"]].concat());
    let joined = ok(&dir, &[&at[..], &["--t=-5"]].concat());
    assert_eq!(spaced, joined);
    assert!(spaced.contains("\"t_s\": -5"), "{spaced}");
    for opt in ["--spacing-m", "--half-width-m", "--top-m"] {
        for v in ["-20", "0"] {
            let e = exits_2(
                &dir,
                &["wind", "--section", "--scenario", "paper-nominal", opt, v],
            );
            assert!(
                e.contains(opt) && e.contains(v) && e.contains("> 0") && !e.contains("unexpected"),
                "{opt} {v}: {e}"
            );
        }
    }
    assert!(files_in(&dir).is_empty(), "{:?}", files_in(&dir));
    let e = exits_2(&dir, &["wind", "--at", "0,0,100"]);
    assert!(e.contains("--at") && e.contains("below the ground"), "{e}");
    // The ground itself is a point of the field.
    ok(&dir, &["wind", "--at", "0,0,0"]);
}

/// A missing file's I/O error is said once: the message does not repeat its cause through the
/// error's source chain (`… (os error 2): No such file or directory (os error 2)`).
#[test]
fn a_missing_file_is_reported_once() {
    let dir = temp_dir("missing-once");
    let missing = dir.join("missing.tlog");
    for args in [
        vec!["replay", s(&missing)],
        vec!["daemon", "--config", s(&missing)],
    ] {
        let e = exits_2(&dir, &args);
        assert!(e.contains(s(&missing)), "{args:?}: {e}");
        assert_eq!(e.matches("os error 2").count(), 1, "{args:?}: {e}");
    }
    let cfg = dir.join("d.toml");
    std::fs::write(
        &cfg,
        format!(
            "[link]\naddress = \"udpin:127.0.0.1:1\"\nsigning_key_file = \"{}\"\n",
            s(&dir.join("no.key"))
        ),
    )
    .unwrap();
    let e = exits_2(&dir, &["daemon", "--config", s(&cfg), "--check"]);
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
}
