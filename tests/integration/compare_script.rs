//! `scripts/compare.py`, `scripts/bound-ratio.py`, `scripts/adoption-rule.py` and
//! `scripts/monitor-change.py` against their hand-computed fixtures
//! (`tests/compare/`, `tests/bound/`).

/// Run a fixture script (a path under the repository) with python3; it fails the test by its
/// exit status.
fn run_fixture(script: &str) {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("python3")
        .arg(format!("{root}/{script}"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{script}\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn compare_script_matches_its_hand_computed_fixture() {
    run_fixture("tests/compare/test_compare.py");
}

#[test]
fn bound_ratio_script_matches_its_hand_computed_fixture() {
    run_fixture("tests/bound/test_bound_ratio.py");
}

#[test]
fn adoption_rule_script_matches_its_hand_made_fixture() {
    run_fixture("tests/bound/test_adoption_rule.py");
}

#[test]
fn monitor_change_script_matches_its_hand_made_fixture() {
    run_fixture("tests/bound/test_monitor_change.py");
}
