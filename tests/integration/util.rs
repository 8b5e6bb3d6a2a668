//! Shared helpers for the integration tests.
#![allow(dead_code)]

use shearguard::scenario::{self, Scenario};

/// Load an embedded scenario (panics with the error chain on failure: test set-up).
pub fn scenario(name: &str) -> Scenario {
    scenario::load(name).unwrap_or_else(|e| panic!("loading {name}: {e}"))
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
