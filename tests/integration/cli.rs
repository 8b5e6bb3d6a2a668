//! The command-line interface, run as the built binary from a scratch directory (so it must use
//! its embedded scenarios), compared against the library.

use crate::util::{
    CONTROL_TABLE_HEADER, assert_close, assert_within, exits_2, files_in, ok, run_in, s, scenario,
    simulate_calm, temp_dir,
};
use nalgebra::Vector3;
use serde_json::Value;
use shearguard::scenario::{self, SuiteFile};
use shearguard::wind::WindField;
use std::path::Path;

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

#[track_caller]
fn json(dir: &Path, args: &[&str]) -> Value {
    let out = ok(dir, args);
    serde_json::from_str(&out)
        .unwrap_or_else(|e| panic!("shearguard {args:?}: stdout is not JSON ({e}):\n{out}"))
}

#[track_caller]
fn num(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what}: not a number: {v}"))
}

/// The number `v[key]` (see [`num`]).
#[track_caller]
fn num_at(v: &Value, key: &str) -> f64 {
    num(&v[key], key)
}

/// A control table: the trim `throttle` and `elevator_deg` from 0 s, then TOGA (throttle 1, the
/// stick held) from 10 s.
fn toga_at_10_s(throttle: f64, elevator_deg: f64) -> String {
    format!("{CONTROL_TABLE_HEADER}\n0,{throttle},{elevator_deg},0,0\n10,1.0,{elevator_deg},0,0\n")
}

/// A parsed CSV: header and rows of numbers.
fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .enumerate()
        .map(|(i, l)| {
            let r: Vec<f64> = l
                .split(',')
                .map(|x| {
                    x.parse().unwrap_or_else(|_| {
                        panic!("{}:{}: `{x}` is not a number", p.display(), i + 2)
                    })
                })
                .collect();
            assert_eq!(
                r.len(),
                header.len(),
                "{}:{}: {} values for {} columns",
                p.display(),
                i + 2,
                r.len(),
                header.len()
            );
            r
        })
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

#[track_caller]
fn assert_png(p: &Path) {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(
        bytes.len() > 1000 && bytes.starts_with(&PNG_SIGNATURE),
        "{} is not a PNG ({} bytes)",
        p.display(),
        bytes.len()
    );
}

#[test]
fn help_of_every_subcommand() {
    let dir = temp_dir("help");
    for args in [
        vec!["--help"],
        vec!["simulate", "--help"],
        vec!["scenario", "--help"],
        vec!["scenario", "show", "--help"],
        vec!["scenario", "list", "--help"],
        vec!["scenario", "suite", "--help"],
        vec!["wind", "--help"],
        vec!["trim", "--help"],
        vec!["bench", "--help"],
        vec!["bench", "sim", "--help"],
    ] {
        let out = ok(&dir, &args);
        assert!(out.contains("Usage:"), "{args:?}:\n{out}");
    }
    let top = ok(&dir, &["--help"]);
    for sub in ["simulate", "scenario", "wind", "trim", "bench"] {
        assert!(top.contains(sub), "--help does not list `{sub}`:\n{top}");
    }
    let sim = ok(&dir, &["simulate", "--help"]);
    for opt in [
        "--scenario",
        "--script",
        "--controls",
        "--seed",
        "--out",
        "--plot",
        "--json",
    ] {
        assert!(sim.contains(opt), "simulate --help does not list `{opt}`");
    }
    // No subcommand is a usage error, not a success.
    assert_eq!(run_in(&dir, &[]).status.code(), Some(2));
}

#[test]
fn scenario_list_names_every_embedded_scenario_and_suite() {
    let dir = temp_dir("list");
    let out = ok(&dir, &["scenario", "list"]);
    for (name, _) in scenario::EMBEDDED {
        assert!(
            out.lines()
                .any(|l| l.split_whitespace().next() == Some(name)),
            "`{name}` not listed:\n{out}"
        );
    }
    for (name, _) in scenario::EMBEDDED_SUITES {
        assert!(
            out.lines()
                .any(|l| l.starts_with(&format!("suite {name} "))),
            "suite `{name}` not listed:\n{out}"
        );
    }
}

#[test]
fn simulate_writes_a_10_hz_trajectory_a_png_and_a_json_summary() {
    let dir = temp_dir("simulate");
    let csv = dir.join("run.csv");
    let png = dir.join("run.png");
    let summary = json(
        &dir,
        &[
            "simulate",
            "--scenario",
            "paper-nominal",
            "--out",
            s(&csv),
            "--plot",
            s(&png),
            "--json",
        ],
    );
    assert_eq!(summary["scenario"], "paper-nominal");
    let end = num_at(&summary, "end_time_s");
    for k in [
        "min_height_m",
        "min_airspeed_mps",
        "max_alpha_deg",
        "peak_f_factor",
        "peak_f_factor_1km",
    ] {
        assert!(num_at(&summary, k).is_finite(), "{k}");
    }
    assert!(summary["outcome"].is_string(), "{summary}");

    let (header, rows) = read_csv(&csv);
    let joined = header.join(",");
    assert!(
        joined.starts_with("t_s,north_m,east_m,height_m,airspeed_mps"),
        "header: {joined}"
    );
    for c in [
        "f_factor_1km",
        "f_factor",
        "wind_down_mps",
        "alpha_deg",
        "pitch_deg",
        "throttle",
        "elevator_deg",
    ] {
        col(&header, c);
    }
    let t = col(&header, "t_s");
    assert!(rows.len() > 100, "{} rows", rows.len());
    assert_close("first row time", rows[0][t], 0.0, 1e-12);
    for w in rows.windows(2) {
        assert_close(
            &format!("time step after t = {}", w[0][t]),
            w[1][t] - w[0][t],
            0.1,
            1e-9,
        );
    }
    assert_close(
        "last row time = the summary's end time",
        rows.last().unwrap()[t],
        end,
        0.006,
    );
    // The first row is the scenario's initial condition.
    let sc = scenario("paper-nominal");
    let r0 = &rows[0];
    assert_close(
        "initial north",
        r0[col(&header, "north_m")],
        sc.initial.position_ned_m[0],
        1e-3,
    );
    assert_close(
        "initial height",
        r0[col(&header, "height_m")],
        -sc.initial.position_ned_m[2],
        1e-3,
    );
    assert_close(
        "initial airspeed",
        r0[col(&header, "airspeed_mps")],
        75.0,
        1e-4,
    );
    // The summary agrees with the trajectory.
    let h = col(&header, "height_m");
    let min_h = rows.iter().map(|r| r[h]).fold(f64::INFINITY, f64::min);
    assert_close(
        "min height: summary vs CSV",
        num_at(&summary, "min_height_m"),
        min_h,
        0.5,
    );
    assert_png(&png);
    // Nothing else is left in the directory (no temporary files).
    assert_eq!(files_in(&dir), ["run.csv", "run.png"]);
}

#[test]
fn simulate_plot_svg_by_extension() {
    let dir = temp_dir("svg");
    let svg = dir.join("x.svg");
    ok(
        &dir,
        &simulate_calm(&["--script", "hold", "--plot", s(&svg)]),
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.trim_start().starts_with("<svg") || text.trim_start().starts_with("<?xml"),
        "{}",
        &text[..text.len().min(200)]
    );
    assert!(text.contains("<svg") && text.trim_end().ends_with("</svg>"));
}

#[test]
fn wind_at_a_point_matches_the_library() {
    let dir = temp_dir("wind");
    let sc = scenario("paper-nominal");
    let field = sc.wind_field(None);
    let [an, ae] = sc.encounter.axis_ne_m;
    for (p, t) in [
        (Vector3::new(an + 200.0, 0.0, -431.3), 0.0),
        (Vector3::new(an - 650.0, ae + 100.0, -150.0), 3.5),
        (Vector3::new(an + 0.123, ae - 0.456, -357.0), 0.0),
        (Vector3::new(-9540.568, 0.0, -500.0), 17.0),
    ] {
        let at = format!("{},{},{}", p.x, p.y, p.z);
        let v = json(
            &dir,
            &[
                "wind",
                "--scenario",
                "paper-nominal",
                "--at",
                &at,
                "--t",
                &t.to_string(),
                "--json",
            ],
        );
        let want = field.wind_ned_mps(&p, t);
        let got = v["wind_ned_mps"]
            .as_array()
            .unwrap_or_else(|| panic!("{v}"));
        assert_eq!(got.len(), 3);
        for (i, g) in got.iter().enumerate() {
            assert_close(&format!("wind[{i}] at {at}"), num(g, "wind"), want[i], 1e-9);
        }
        let pos: Vec<f64> = v["position_ned_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| num(x, "position"))
            .collect();
        assert_eq!(pos, [p.x, p.y, p.z]);
        assert!(num_at(&v, "f_factor").is_finite());
    }
}

#[test]
fn wind_section_writes_a_csv_on_the_axis_plane_and_a_png() {
    let dir = temp_dir("section");
    let csv = dir.join("section.csv");
    let png = dir.join("section.png");
    let (half, top, step) = (1000.0, 500.0, 50.0);
    ok(
        &dir,
        &[
            "wind",
            "--scenario",
            "paper-nominal",
            "--section",
            "--out",
            s(&csv),
            "--plot",
            s(&png),
            "--half-width-m",
            "1000",
            "--top-m",
            "500",
            "--spacing-m",
            "50",
        ],
    );
    let (header, rows) = read_csv(&csv);
    let nx = (2.0 * half / step) as usize + 1;
    let nz = (top / step) as usize + 1;
    assert_eq!(rows.len(), nx * nz);
    let sc = scenario("paper-nominal");
    let field = sc.wind_field(None);
    let [an, ae] = sc.encounter.axis_ne_m;
    let (ia, ih, inn, ie, iw) = (
        col(&header, "along_track_m"),
        col(&header, "height_m"),
        col(&header, "north_m"),
        col(&header, "east_m"),
        col(&header, "wind_down_mps"),
    );
    let (iwn, iwe) = (
        col(&header, "wind_north_mps"),
        col(&header, "wind_east_mps"),
    );
    for r in &rows {
        // The section runs along the (northbound) track through the burst axis.
        assert_close("section north", r[inn], an + r[ia], 0.06);
        assert_close("section east", r[ie], ae, 0.06);
        assert!(
            r[ia] >= -half - 1e-9 && r[ia] <= half + 1e-9 && r[ih] >= -1e-9 && r[ih] <= top + 1e-9
        );
        let w = field.wind_ned_mps(&Vector3::new(an + r[ia], ae, -r[ih]), 0.0);
        assert_close("section wind north", r[iwn], w.x, 1e-5);
        assert_close("section wind east", r[iwe], w.y, 1e-5);
        assert_close("section wind down", r[iw], w.z, 1e-5);
    }
    let max_down = rows.iter().map(|r| r[iw]).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        max_down > 10.0,
        "the section misses the downdraft (max {max_down})"
    );
    assert_png(&png);
}

#[test]
fn scenario_show_json_has_the_ring_geometry_and_the_trim() {
    let dir = temp_dir("show");
    let v = json(&dir, &["scenario", "show", "paper-severe", "--json"]);
    let sc = scenario("paper-severe");
    assert_eq!(v["name"], "paper-severe");
    let ring = &v["wind"][0]["ring"];
    assert_eq!(v["wind"][0]["type"], "vortex-ring");
    assert_close(
        "axis_north_m",
        num_at(ring, "axis_north_m"),
        sc.encounter.axis_ne_m[0],
        1e-9,
    );
    let lib_ring = match &sc.wind[0] {
        shearguard::scenario::ResolvedWind::VortexRing { ring, .. } => *ring,
        w => panic!("paper-severe: wind[0] is {w:?}"),
    };
    // To the left (west) of the northbound track by the lateral offset.
    assert!(sc.encounter.lateral_offset_m > 0.0);
    assert_close(
        "axis_east_m",
        num_at(ring, "axis_east_m"),
        -sc.encounter.lateral_offset_m,
        1e-9,
    );
    for k in ["ring_radius_m", "ring_height_m", "circulation_m2_per_s"] {
        assert!(ring[k].is_number(), "no `{k}` in {ring}");
    }
    assert_close(
        "ring_radius_m",
        num_at(ring, "ring_radius_m"),
        lib_ring.ring_radius_m,
        1e-9,
    );
    assert_close(
        "ring_height_m",
        num_at(ring, "ring_height_m"),
        lib_ring.ring_height_m,
        1e-9,
    );
    assert_close(
        "max axis downdraft",
        num_at(&v["wind"][0], "max_axis_downdraft_mps"),
        22.0,
        1e-3,
    );
    let trim = &v["initial"]["trim"];
    assert_close("trim airspeed", num_at(trim, "airspeed_mps"), 75.0, 1e-9);
    assert_close(
        "trim alpha",
        num_at(trim, "alpha_rad"),
        sc.initial.trim.alpha_rad,
        1e-12,
    );
    for r in trim["residuals"].as_array().unwrap() {
        assert!(num(r, "residual").abs() < 1e-6);
    }
    // The human-readable form also works.
    let text = ok(&dir, &["scenario", "show", "paper-severe"]);
    assert!(
        text.contains("paper-severe") && text.contains("wind[0]"),
        "{text}"
    );
}

#[test]
fn trim_json_has_the_modes() {
    let dir = temp_dir("trim");
    let v = json(&dir, &["trim", "--scenario", "calm", "--json"]);
    assert_eq!(v["scenario"], "calm");
    assert_close("trim height", num_at(&v, "height_m"), 500.0, 1e-9);
    let modes = v["modes"]
        .as_object()
        .unwrap_or_else(|| panic!("no `modes` object: {v}"));
    for m in [
        "short_period",
        "phugoid",
        "dutch_roll",
        "roll_subsidence",
        "spiral",
    ] {
        let re = num(&modes[m]["eigenvalue_re"], m);
        assert!(re.is_finite(), "{m}");
    }
    // A trimmed transport in the approach is stable in short period, phugoid and roll.
    for m in ["short_period", "phugoid", "roll_subsidence", "dutch_roll"] {
        assert!(
            num(&modes[m]["eigenvalue_re"], m) < 0.0,
            "{m} unstable: {}",
            modes[m]
        );
    }
    // Re-trimming on the stabiliser with zero elevator gives a setting inside its travel.
    let ac = scenario("calm").aircraft;
    let stab = num_at(&v["stabilizer_trim_zero_elevator"], "stabilizer_units");
    assert!(
        stab > ac.stabilizer.min_units && stab < ac.stabilizer.max_units,
        "{stab}"
    );
    assert!(ok(&dir, &["trim", "--scenario", "calm"]).contains("short period"));
}

fn expected_case_count(s: &SuiteFile) -> usize {
    let g = &s.grid;
    let zero = g.lateral_offset_m.iter().filter(|&&o| o == 0.0).count();
    let offsets = zero + (g.lateral_offset_m.len() - zero) * g.crossing.len();
    let calm = g.turbulence_w20_kt.iter().filter(|&&t| t == 0.0).count();
    let turbulence = calm + (g.turbulence_w20_kt.len() - calm) * s.seeds.len();
    g.max_downdraft_mps.len() * g.radius_m.len() * offsets * turbulence
}

#[test]
fn scenario_suite_lists_every_case() {
    let dir = temp_dir("suite");
    let out = ok(&dir, &["scenario", "suite", "F"]);
    let (suite, _) = scenario::load_suite("F").unwrap();
    let want = expected_case_count(&suite);
    assert_eq!(want, 360);
    let ids: Vec<&str> = out
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .collect();
    assert_eq!(ids.len(), want, "{out}");
    assert!(
        out.lines()
            .next()
            .unwrap()
            .contains(&format!("{want} cases")),
        "{out}"
    );
    let lib: Vec<String> = suite.expand().into_iter().map(|c| c.id).collect();
    assert_eq!(ids, lib);
}

#[test]
fn control_table_drives_simulate() {
    let dir = temp_dir("controls");
    let sc = scenario("calm");
    let trim = sc.initial.trim.controls;
    let table = dir.join("toga.csv");
    let elev = trim.elevator_rad.to_degrees();
    std::fs::write(
        &table,
        format!(
            "# TOGA at 10 s, stick fixed at trim\n{}",
            toga_at_10_s(trim.throttle, elev)
        ),
    )
    .unwrap();
    let csv = dir.join("ctl.csv");
    let summary = json(
        &dir,
        &simulate_calm(&["--controls", s(&table), "--out", s(&csv), "--json"]),
    );
    assert_eq!(summary["controls"], s(&table));
    let (header, rows) = read_csv(&csv);
    let (t, cmd, lever, engine, thrust, h) = (
        col(&header, "t_s"),
        col(&header, "throttle_cmd"),
        col(&header, "throttle"),
        col(&header, "engine_state"),
        col(&header, "thrust_n"),
        col(&header, "height_m"),
    );
    let row_at = |time: f64| {
        rows.iter()
            .find(|r| (r[t] - time).abs() < 1e-6)
            .unwrap_or_else(|| panic!("no row at t = {time}"))
    };
    for r in rows.iter().filter(|r| r[t] < 9.95) {
        assert_close(
            &format!("throttle command at t = {}", r[t]),
            r[cmd],
            trim.throttle,
            1e-5,
        );
        assert_close(
            &format!("engine at t = {}", r[t]),
            r[engine],
            trim.throttle,
            1e-4,
        );
    }
    // The row at t records the commands held over the step before t, and the command due at
    // 10 s may land one control period late (see `control_inputs_act_at_their_stated_time`):
    // from 10.25 s on, TOGA is in force whatever the bookkeeping.
    for r in rows.iter().filter(|r| r[t] > 10.25) {
        assert_close(
            &format!("throttle command at t = {}", r[t]),
            r[cmd],
            1.0,
            1e-5,
        );
        assert_close(&format!("lever at t = {}", r[t]), r[lever], 1.0, 1e-5);
    }
    // The engine follows with the profile's lag, so the thrust rises after 10 s, and the
    // aircraft, stick fixed, stops descending and climbs.
    let (e10, e12, e15) = (
        row_at(10.0)[engine],
        row_at(12.0)[engine],
        row_at(15.0)[engine],
    );
    assert!(
        e10 < e12 && e12 < e15 && e15 <= 1.0 + 1e-9,
        "engine: {e10} {e12} {e15}"
    );
    let tau = sc.aircraft.profile.engine_time_constant_s;
    let lag = |dt: f64| trim.throttle + (1.0 - trim.throttle) * (1.0 - (-dt / tau).exp());
    // 5 s after the step the first-order engine is within one control period of the ideal lag.
    assert_within(
        "engine 5 s after TOGA",
        row_at(15.0)[engine],
        lag(4.9) - 1e-3,
        lag(5.0) + 1e-3,
    );
    assert!(row_at(15.0)[thrust] > 2.0 * row_at(9.0)[thrust]);
    let descent = row_at(9.0)[h] - row_at(0.0)[h];
    let climb = row_at(20.0)[h] - row_at(14.0)[h];
    assert!(
        descent < -30.0 && climb > 10.0,
        "height change 0-9 s {descent}, 14-20 s {climb}"
    );
    // The stick is fixed: the elevator command never moves.
    let ec = col(&header, "elevator_cmd_deg");
    assert!(rows.iter().all(|r| (r[ec] - elev).abs() < 1e-4));
    assert_close(
        "end time",
        rows.last().unwrap()[t],
        num_at(&summary, "end_time_s"),
        0.006,
    );
}

/// Commands due at t act from t: a control-table row at 10 s, or the TOGA script at the
/// scenario's 10 s warning, start the engine's first-order response at 10.0 s, so the engine at
/// 10.1 s has 0.1 s of lag response (regression: time was once accumulated as `t_s += dt`
/// and reached 9.99999999999983 where 10 was due, so commands started a period late).
#[test]
fn control_inputs_act_at_their_stated_time() {
    let dir = temp_dir("control-timing");
    let sc = scenario("calm");
    let trim = sc.initial.trim.controls;
    let tau = sc.aircraft.profile.engine_time_constant_s;
    let want = trim.throttle + (1.0 - trim.throttle) * (1.0 - (-0.1 / tau).exp());
    let table = dir.join("toga.csv");
    let elev = trim.elevator_rad.to_degrees();
    std::fs::write(&table, toga_at_10_s(trim.throttle, elev)).unwrap();
    let a = dir.join("table.csv");
    let b = dir.join("script.csv");
    ok(
        &dir,
        &simulate_calm(&["--controls", s(&table), "--out", s(&a)]),
    );
    ok(
        &dir,
        &simulate_calm(&["--script", "toga-pitch:15", "--out", s(&b)]),
    );
    let mut late = Vec::new();
    for p in [a, b] {
        let (header, rows) = read_csv(&p);
        let (t, engine) = (col(&header, "t_s"), col(&header, "engine_state"));
        let r = rows.iter().find(|r| (r[t] - 10.1).abs() < 1e-6).unwrap();
        if (r[engine] - want).abs() > 1e-3 {
            late.push(format!(
                "{}: engine {} at 10.1 s, want {want} (TOGA from 10.0 s)",
                p.file_name().unwrap().to_string_lossy(),
                r[engine]
            ));
        }
    }
    assert!(late.is_empty(), "{}", late.join("\n"));
}

#[test]
fn malformed_control_tables_exit_2_naming_file_and_line() {
    let dir = temp_dir("bad-controls");
    let header = CONTROL_TABLE_HEADER;
    for (tag, body, line, what) in [
        (
            "not-a-number",
            format!("{header}\n0,0.2,0,0,0\n10,abc,0,0,0\n"),
            3,
            "throttle",
        ),
        (
            "time-goes-back",
            format!("{header}\n0,0.2,0,0,0\n10,1,0,0,0\n# comment\n5,1,0,0,0\n"),
            5,
            "t_s",
        ),
        (
            "short-row",
            format!("\n{header}\n0,0.2,0,0\n"),
            3,
            "5 values",
        ),
        ("bad-header", "t,throttle\n0,1\n".to_string(), 1, "header"),
    ] {
        let p = dir.join(format!("{tag}.csv"));
        std::fs::write(&p, body).unwrap();
        let out = dir.join(format!("{tag}-out.csv"));
        let stderr = exits_2(
            &dir,
            &simulate_calm(&["--controls", s(&p), "--out", s(&out)]),
        );
        let at = format!("{}:{line}:", p.display());
        assert!(
            stderr.starts_with("error:") && stderr.contains(&at) && stderr.contains(what),
            "{tag}: want `{at}` and `{what}` in:\n{stderr}"
        );
        assert!(!out.exists(), "{tag}: a trajectory was written");
    }
    // A missing file names it.
    let p = dir.join("missing.csv");
    let stderr = exits_2(&dir, &simulate_calm(&["--controls", s(&p)]));
    assert!(stderr.contains(s(&p)), "{stderr}");
}

#[test]
fn bench_sim_prints_json() {
    let dir = temp_dir("bench");
    let v = json(&dir, &["bench", "sim", "--steps", "20000", "--json"]);
    let rate = num_at(&v, "rk4_steps_per_s");
    assert!(rate.is_finite() && rate > 0.0, "{v}");
    assert_eq!(v["steps"], 20000);
    assert!(num_at(&v, "wall_s") > 0.0);
    assert!(num_at(&v, "ring_wind_evals_per_s") > 0.0);
}

/// Every `--help` text of the binary (the top level, each subcommand and each of theirs).
fn all_help(dir: &Path) -> Vec<(String, String)> {
    let commands = |text: &str| -> Vec<String> {
        text.lines()
            .skip_while(|l| !l.starts_with("Commands:"))
            .skip(1)
            .take_while(|l| !l.trim().is_empty())
            .filter_map(|l| l.split_whitespace().next())
            .filter(|c| *c != "help")
            .map(str::to_string)
            .collect()
    };
    let top = ok(dir, &["--help"]);
    let mut out = vec![(String::new(), top.clone())];
    for c in commands(&top) {
        let text = ok(dir, &[&c, "--help"]);
        for sc in commands(&text) {
            out.push((format!("{c} {sc}"), ok(dir, &[&c, &sc, "--help"])));
        }
        out.push((c, text));
    }
    out
}

/// The help texts say what the binary does today: the demo's default scenario, every vehicle
/// transport, no tracker jargon, no `--out` default among the shipped files, and `--ort-lib`
/// only where a policy file may be loaded.
#[test]
fn help_texts_are_current_and_ort_lib_is_only_where_a_policy_loads() {
    let dir = temp_dir("help-texts");
    let helps = all_help(&dir);
    assert!(helps.len() > 20, "{}", helps.len());
    for (cmd, text) in &helps {
        let lower = text.to_lowercase();
        for (k, _) in lower.match_indices("issue ") {
            let next = lower[k + 6..].chars().next();
            assert!(
                !next.is_some_and(|c| c.is_ascii_digit() || c == '#'),
                "`{cmd} --help` cites a tracker issue:\n{text}"
            );
        }
        for bad in [
            "the seed repo",
            "the seed project",
            "(the seed)",
            "the seed's",
        ] {
            assert!(!lower.contains(bad), "`{cmd} --help` says `{bad}`:\n{text}");
        }
        let shipped_out = text
            .lines()
            .find(|l| l.trim_start().starts_with("--out") && l.contains("[default: policies/"));
        assert!(
            shipped_out.is_none(),
            "`{cmd} --help`: a default writes into the shipped policies/: {shipped_out:?}"
        );
        let loads_policy = [
            "simulate", "evaluate", "vehicle", "policy", "daemon", "replay", "demo", "distill",
            "bench",
        ]
        .iter()
        .any(|c| cmd == c || cmd.starts_with(&format!("{c} ")));
        assert_eq!(
            text.contains("--ort-lib"),
            loads_policy,
            "`{cmd} --help` and --ort-lib:\n{text}"
        );
    }
    let demo = ok(&dir, &["demo", "--help"]);
    assert!(
        demo.contains(shearguard::demo::DEFAULT_SCENARIO) && !demo.contains("through paper-severe"),
        "{demo}"
    );
    let script =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/demo.sh"))
            .unwrap();
    assert!(
        script.contains(shearguard::demo::DEFAULT_SCENARIO)
            && !script.contains("through paper-severe"),
        "{script}"
    );
    let top = ok(&dir, &["--help"]);
    let vehicle = top
        .lines()
        .find(|l| l.trim_start().starts_with("vehicle"))
        .unwrap();
    assert!(!vehicle.contains("UDP link"), "{vehicle}");
    let vehicle = ok(&dir, &["vehicle", "--help"]);
    for t in ["UDP", "TCP", "serial"] {
        assert!(vehicle.contains(t), "vehicle --help lacks {t}:\n{vehicle}");
    }
    // Given where it does not apply, --ort-lib is a usage error; where it applies, it is taken.
    let e = exits_2(&dir, &["wind", "--ort-lib", "/x.so", "--at", "0,0,-100"]);
    assert!(e.contains("--ort-lib"), "{e}");
    ok(
        &dir,
        &simulate_calm(&["--ort-lib", "/no/libonnxruntime.so", "--json"]),
    );
}

/// One name per outcome on the terminal and in --json (`Outcome::label`): `survived` and
/// `stalled`, never `running` / `Running` / `STALLED`.
#[test]
fn simulate_names_the_outcome_the_same_on_the_terminal_and_in_json() {
    let dir = temp_dir("outcome-names");
    for (controller, name) in [("procedure", "survived"), ("hold", "stalled")] {
        let args = [
            "simulate",
            "--scenario",
            "paper-severe",
            "--controller",
            controller,
        ];
        let text = ok(&dir, &args);
        let line = text
            .lines()
            .find(|l| l.starts_with("outcome"))
            .unwrap_or_else(|| panic!("{text}"));
        assert!(
            line.split_whitespace().nth(1) == Some(name),
            "{controller}: {line}"
        );
        let v = json(&dir, &[&args[..], &["--json"]].concat());
        assert_eq!(v["outcome"], name, "{controller}: {v}");
    }
}

/// Suites are found by name from the project directory (`scenarios/suites/NAME.toml`), as
/// scenarios are; `scenario list` shows every one of them; a suite whose base scenario does not
/// exist is refused naming `base`, not expanded.
#[test]
fn suites_by_name_are_listed_and_a_misspelt_base_is_refused() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let listed = ok(root, &["scenario", "list"]);
    for e in std::fs::read_dir(root.join("scenarios/suites")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_str().unwrap().to_string();
        assert!(
            listed
                .lines()
                .any(|l| l.starts_with(&format!("suite {name} "))),
            "`scenario list` does not show suite {name}:\n{listed}"
        );
    }
    let cases = ok(root, &["scenario", "suite", "ops-test"]);
    assert!(
        cases.starts_with("# suite ops-test (scenarios/suites/ops-test.toml): 272 cases"),
        "{cases}"
    );
    // From another directory, only the embedded suites are found by name, and the error says
    // where it looked.
    let d = temp_dir("suite-by-name");
    let err = exits_2(&d, &["scenario", "suite", "ops-test"]);
    assert!(
        err.contains("scenarios/suites/ops-test.toml") && err.contains("embedded: F"),
        "{err}"
    );
    ok(&d, &["scenario", "suite", "F"]);
    // A misspelt base, in a grid suite and in a part.
    let grid = d.join("grid.toml");
    std::fs::write(
        &grid,
        "name = \"g\"\ndescription = \"x\"\nbase = \"paper-nomnal\"\n",
    )
    .unwrap();
    let err = exits_2(&d, &["scenario", "suite", s(&grid)]);
    assert!(
        err.contains("base") && err.contains("`paper-nomnal`"),
        "{err}"
    );
    let parts = d.join("parts.toml");
    std::fs::write(
        &parts,
        "name = \"p\"\ndescription = \"x\"\n[[part]]\nname = \"a\"\nbase = \"paper-nominal\"\n[[part]]\nname = \"b\"\nbase = \"severee\"\n",
    )
    .unwrap();
    let err = exits_2(&d, &["scenario", "suite", s(&parts)]);
    assert!(
        err.contains("part[1].base") && err.contains("`severee`"),
        "{err}"
    );
    let err = exits_2(
        &d,
        &[
            "evaluate",
            "--suite",
            s(&grid),
            "--controllers",
            "pid",
            "--out",
            s(&d.join("o")),
        ],
    );
    assert!(err.contains("`paper-nomnal`"), "{err}");
    assert!(!d.join("o").exists(), "nothing written for a refused suite");
}
