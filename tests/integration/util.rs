//! Shared helpers for the integration tests.
#![allow(dead_code)]

use shearguard::scenario::{self, Overrides, Scenario};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Load an embedded scenario (panics with the error chain on failure: test set-up).
pub fn scenario(name: &str) -> Scenario {
    scenario::load(name).unwrap_or_else(|e| panic!("loading {name}: {e}"))
}

/// Load an embedded scenario with `overrides` applied (panics on failure: test set-up).
pub fn scenario_with(name: &str, overrides: Overrides) -> Scenario {
    scenario::load_with(name, &overrides)
        .unwrap_or_else(|e| panic!("loading {name} with {overrides:?}: {e}"))
}

/// |a − b| ≤ tol, with a readable failure message.
#[track_caller]
pub fn assert_close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} ± {tol} (diff {})",
        got - want
    );
}

/// Whether `v` lies in `[lo, hi]`, with a readable failure message.
#[track_caller]
pub fn assert_within(what: &str, v: f64, lo: f64, hi: f64) {
    assert!(v >= lo && v <= hi, "{what}: {v} not within [{lo}, {hi}]");
}

// ------------------------------------------------------------------------------------------------
// Scratch directories
// ------------------------------------------------------------------------------------------------

/// A fresh, empty directory under the system temp dir (see [`temp_dir`]); removed when dropped,
/// unless the test is failing (then it is kept for a look). Derefs to its [`Path`].
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh, empty directory `shearguard-test-<pid>-<n>-<tag>` under the system temp dir, unique
/// to this process and call (`n` counts the calls); `tag` names the test, for a look at a kept one.
pub fn temp_dir(tag: &str) -> TempDir {
    static N: AtomicUsize = AtomicUsize::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("shearguard-test-{}-{n}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

/// The names of the entries of `dir`, sorted.
pub fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `p` as a `&str`, for a command-line argument (panics if it is not UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

// ------------------------------------------------------------------------------------------------
// Running the built binary
// ------------------------------------------------------------------------------------------------

/// Run the built `shearguard` binary with `args` in the working directory `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shearguard"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("running shearguard")
}

/// Run (see [`run_in`]), expect success (exit code 0), return stdout.
#[track_caller]
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let o = run_in(dir, args);
    assert!(
        o.status.success(),
        "shearguard {args:?} failed ({:?}):\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("UTF-8 stdout")
}

/// Run (see [`run_in`]), expect exit code 2 (bad input or usage), return stderr.
#[track_caller]
pub fn exits_2(dir: &Path, args: &[&str]) -> String {
    let o = run_in(dir, args);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(
        o.status.code(),
        Some(2),
        "shearguard {args:?}: stderr:\n{stderr}"
    );
    stderr
}

/// The header line of a `simulate --controls` table.
pub const CONTROL_TABLE_HEADER: &str = "t_s,throttle,elevator_deg,rudder_deg,aileron_deg";

/// The arguments of `simulate --scenario calm`, then `rest`.
pub fn simulate_calm<'a>(rest: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["simulate", "--scenario", "calm"];
    args.extend_from_slice(rest);
    args
}

/// A calm ILS approach scenario (TOML text) on the default runway: the aircraft `height_m`
/// above it at `north_m`, `east_m` right of the centreline, at true airspeed `tas_mps` on a −3°
/// path, flown by the approach mode `mode` for `duration_s` with no warning.
pub fn calm_ils_text(
    mode: &str,
    height_m: f64,
    north_m: f64,
    east_m: f64,
    tas_mps: f64,
    duration_s: f64,
) -> String {
    format!(
        r#"name = "calm-ils"
description = "test"
duration_s = {duration_s}
[initial]
height_m = {height_m}
north_m = {north_m}
east_m = {east_m}
airspeed_mps = {tas_mps}
flight_path_angle_deg = -3.0
configuration = "landing"
[approach]
mode = "{mode}"
[encounter]
time_at_closest_approach_s = 0.0
crossing = "centre"
window_start_s = 0.0
window_end_s = 0.0
warning_time_s = 1000.0
"#
    )
}
