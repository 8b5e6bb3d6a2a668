//! `scripts/compare.py` against its hand-computed fixture (`tests/compare/`).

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
