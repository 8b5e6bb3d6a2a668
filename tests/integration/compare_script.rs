//! `scripts/compare.py` and `scripts/bound-ratio.py` against their hand-computed fixtures
//! (`tests/compare/`, `tests/bound/`).

#[test]
fn compare_script_matches_its_hand_computed_fixture() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("python3")
        .arg(format!("{root}/tests/compare/test_compare.py"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `scripts/bound-ratio.py` against its hand-computed fixture (`tests/bound/`).
#[test]
fn bound_ratio_script_matches_its_hand_computed_fixture() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::process::Command::new("python3")
        .arg(format!("{root}/tests/bound/test_bound_ratio.py"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
