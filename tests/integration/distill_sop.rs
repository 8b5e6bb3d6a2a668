//! The SOP: its file, the follower that flies it, and a small end-to-end distillation with the
//! recovery procedure as the teacher (structure and determinism; the numbers are reported, not
//! asserted).

use crate::util::{ok, s, scenario, temp_dir};
use shearguard::contract::Controller;
use shearguard::control;
use shearguard::distill::pipeline::{self, DistillConfig, Teacher};
use shearguard::distill::report;
use shearguard::episode::{self, WarningMode};
use shearguard::eval::campaign::{self, CampaignSpec};
use shearguard::format::sop::{LINE_LEN, Sop};
use shearguard::scenario::SuiteFile;

const TOGA_15: &str = r#"
format = "shearguard-sop/1"
title = "TOGA and pitch 15"

[trigger]
warning = true

[[rule]]
id = 1
if = {}
then = { thrust = "toga", pitch_target_deg = 15.0, roll = "wings-level" }

[provenance]
source = "hand-written"
"#;

fn fly(spec: &str, sc: &shearguard::scenario::Scenario) -> episode::Flight {
    let mut c: Box<dyn Controller> =
        control::build_for(spec, sc).unwrap_or_else(|e| panic!("{spec}: {e}"));
    episode::fly(sc, c.as_mut(), WarningMode::Fixed, Some(0))
}

/// A hand-written SOP "TOGA, pitch 15°" flown by the follower on paper-nominal matches
/// `toga-pitch:15` (same loop, same 2.5°/s rotation): every recorded pitch within 1e-6°, every
/// height within 1e-6 m. With a 1 s reaction delay nothing moves before 11 s.
#[test]
fn the_follower_flies_toga_pitch_15_like_the_scripted_controller() {
    let dir = temp_dir("sop-follow");
    let path = dir.join("toga15.toml");
    std::fs::write(&path, TOGA_15).unwrap();
    let sc = scenario("paper-nominal");
    let a = fly(&format!("sop:{}", s(&path)), &sc);
    let b = fly("toga-pitch:15", &sc);
    assert_eq!(a.episode.rows.len(), b.episode.rows.len());
    assert_eq!(a.episode.outcome, b.episode.outcome);
    for (x, y) in a.episode.rows.iter().zip(&b.episode.rows) {
        let (x, y) = (&x.snapshot, &y.snapshot);
        assert!(
            (x.euler.pitch_rad - y.euler.pitch_rad).abs().to_degrees() < 1e-6,
            "t = {}",
            x.t_s
        );
        assert!((x.height_m - y.height_m).abs() < 1e-6, "t = {}", x.t_s);
    }
    // The reaction delay: trim commands until 11 s, TOGA from then on.
    let d = fly(&format!("sop:{}:1.0", s(&path)), &sc);
    let trim = sc.initial.trim.controls;
    for r in &d.episode.rows {
        let t = r.snapshot.t_s;
        if t < 10.95 {
            assert_eq!(r.snapshot.commands, trim, "t = {t}");
        } else if t > 11.05 && t < 39.0 {
            assert_eq!(
                r.snapshot.commands.throttle,
                sc.aircraft.profile.throttle_max
            );
        }
    }
    assert!(d.episode.metrics.min_height_m < a.episode.metrics.min_height_m);
}

/// `sop:PATH` plugs into the campaign like any controller, and a bad file is an error naming
/// the file and the field.
#[test]
fn the_sop_controller_runs_in_a_campaign_and_bad_files_are_named() {
    let dir = temp_dir("sop-campaign");
    let path = dir.join("toga15.toml");
    std::fs::write(&path, TOGA_15).unwrap();
    let suite: SuiteFile = toml::from_str(
        "name = \"t\"\ndescription = \"t\"\nbase = \"paper-nominal\"\n[grid]\nmax_downdraft_mps = [12.0, 18.0]\n",
    )
    .unwrap();
    let spec = CampaignSpec::new(
        vec![format!("sop:{}", s(&path)), "toga-pitch:15".into()],
        suite.expand(),
    );
    let res = campaign::run(&spec, false).unwrap();
    assert_eq!(res.rows.len(), 4);
    for pair in res.rows.chunks(2) {
        assert_eq!(pair[0].min_height_m, pair[1].min_height_m);
        assert_eq!(pair[0].outcome, pair[1].outcome);
    }
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        TOGA_15.replace("pitch_target_deg = 15.0", "pitch_target_deg = 40.0"),
    )
    .unwrap();
    let e = control::build(&format!("sop:{}", s(&bad)))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("bad.toml") && e.contains("rule[1].then.pitch_target_deg"),
        "{e}"
    );
    let e = control::build("sop:/nonexistent/x.toml")
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/nonexistent/x.toml"), "{e}");
    let e = control::build(&format!("sop:{}:99", s(&path)))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("delay"), "{e}");
}

fn small_config(dir: &std::path::Path) -> DistillConfig {
    let suite = dir.join("mini.toml");
    std::fs::write(
        &suite,
        "name = \"mini\"\ndescription = \"two cases\"\nbase = \"paper-nominal\"\n[grid]\nmax_downdraft_mps = [12.0, 18.0]\n",
    )
    .unwrap();
    let mut c = DistillConfig::new(Teacher::parse("procedure"), s(&suite));
    c.episodes = 6;
    c.seed = 3;
    c.dagger_iters = 1;
    c.baselines = vec!["toga-pitch:15".into()];
    c.zero_shot = vec!["paper-severe".into()];
    c.jobs = 2;
    c
}

/// A small end-to-end distillation with the procedure as teacher: a valid SOP within the size
/// limits, closed-loop results for the SOP next to the teacher on the suite and zero-shot on
/// paper-severe, provenance filled in, advisory lines within 50 characters, and the same
/// configuration gives the same sop.toml byte for byte. The report files are written.
#[test]
fn a_small_distillation_is_valid_reported_and_deterministic() {
    let dir = temp_dir("distill-e2e");
    let cfg = small_config(&dir);
    let a = pipeline::distill(&cfg).unwrap();
    let sop = &a.sop;
    sop.validate("distilled").unwrap();
    assert!(
        !sop.rules.is_empty() && sop.rules.len() <= 8,
        "{} rules",
        sop.rules.len()
    );
    assert!(a.rules_tree.n_leaves() <= 8 && a.rules_tree.depth() <= 4);
    assert_eq!(a.iterates.len(), 2);
    assert!(a.selected <= 1);
    let p = sop.provenance.as_ref().unwrap();
    assert_eq!(p.source, "distilled");
    assert_eq!(p.policy.as_deref(), Some("procedure"));
    assert_eq!(p.teacher.as_deref(), Some("procedure"), "the spec flown");
    assert_eq!(p.tree_leaves, Some(a.rules_tree.n_leaves()));
    assert_eq!(p.episodes, Some(6));
    assert!(p.open_loop.is_some());
    // Closed loop: teacher, SOP and baseline on both suite cases and on paper-severe.
    assert_eq!(a.closed_loop.len(), 2);
    for g in &a.closed_loop {
        let names: Vec<&str> = g
            .summary
            .overall
            .iter()
            .map(|r| r.controller.as_str())
            .collect();
        assert_eq!(
            names,
            ["teacher procedure", "sop", "toga-pitch:15"],
            "{}",
            g.name
        );
    }
    assert_eq!(a.closed_loop[0].rows.len(), 6);
    let sop_suite = p
        .closed_loop
        .iter()
        .find(|r| r.controller == "sop" && r.suite.starts_with("suite"))
        .unwrap();
    assert_eq!(sop_suite.runs, 2);
    assert!(
        p.closed_loop
            .iter()
            .any(|r| r.controller == "sop" && r.suite == "paper-severe")
    );
    for l in sop.advisory_lines() {
        assert!(l.len() <= LINE_LEN && l.is_ascii(), "{l}");
    }
    // The file reads back to the same SOP.
    let text = sop.to_toml_string();
    assert_eq!(&Sop::from_toml_str(&text).unwrap(), sop);
    // Determinism.
    let b = pipeline::distill(&cfg).unwrap();
    assert_eq!(b.sop.to_toml_string(), text);
    // The outputs.
    let out = dir.join("report");
    let sop_path = dir.join("sop.toml");
    report::write_outputs(&a, &sop_path, &out).unwrap();
    assert_eq!(std::fs::read_to_string(&sop_path).unwrap(), text);
    for f in [
        "SOP.md",
        "report.md",
        "distill.json",
        "patterns.csv",
        "fidelity.md",
        "fidelity.json",
        "closed_loop.md",
        "closed_loop.json",
        "closed_loop_metrics.csv",
        "trees.txt",
        "figures/fig10_reconstruction.png",
        "figures/fig10_reconstruction.svg",
        "figures/fig11_sop_tree.png",
        "figures/fig11_sop_tree.svg",
        "figures/fig11_mode_tree.png",
    ] {
        let m = std::fs::metadata(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(m.len() > 100, "{f}");
    }
    let png = std::fs::read(out.join("figures/fig11_sop_tree.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("Root trigger") && report.contains("Vortex-core rule"));
    // The follower flies the written file.
    let sc = scenario("paper-severe");
    let f = fly(&format!("sop:{}", s(&sop_path)), &sc);
    assert!(f.episode.rows.len() > 100);
}

/// The CLI runs the same pipeline and writes the SOP and the report.
#[test]
fn the_distill_command_writes_the_sop_and_the_report() {
    let dir = temp_dir("distill-cli");
    std::fs::write(
        dir.join("mini.toml"),
        "name = \"mini\"\ndescription = \"one case\"\nbase = \"paper-nominal\"\n[grid]\nmax_downdraft_mps = [15.0]\n",
    )
    .unwrap();
    let out = ok(
        &dir,
        &[
            "distill",
            "--policy",
            "procedure",
            "--suite",
            "mini.toml",
            "--episodes",
            "4",
            "--dagger-iters",
            "0",
            "--baselines",
            "",
            "--zero-shot",
            "",
            "--jobs",
            "2",
            "--out",
            "sop.toml",
            "--report",
            "rep",
        ],
    );
    assert!(out.lines().all(|l| l.len() <= LINE_LEN), "{out}");
    assert!(out.starts_with("SOP: "), "{out}");
    let sop = Sop::load(dir.join("sop.toml")).unwrap();
    assert!(sop.rules.len() <= 8);
    assert!(dir.join("rep/SOP.md").is_file());
}
