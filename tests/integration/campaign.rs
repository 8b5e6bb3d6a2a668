//! The evaluation campaign (`shearguard evaluate`, `evaluate merge`, `eval::campaign`): on a tiny
//! ad-hoc suite written to a scratch directory (2 intensities × 1 radius, with and without
//! turbulence: 4 cases), flown by `hold` and `procedure`.

use crate::util::{TempDir, exits_2, ok, temp_dir};
use shearguard::eval::campaign::{self, CampaignSpec, Shard, Z_95};
use shearguard::scenario::SuiteFile;
use std::path::{Path, PathBuf};

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

const TINY_SUITE: &str = r#"name = "tiny"
description = "Two intensities, one radius, with and without turbulence."
base = "paper-nominal"
seeds = [7]

[grid]
max_downdraft_mps = [8.0, 22.0]
radius_m = [600.0]
turbulence_w20_kt = [0.0, 30.0]
"#;

const CONTROLLERS: &str = "hold,procedure";

/// A scratch directory holding `tiny.toml`.
fn tiny(tag: &str) -> TempDir {
    let d = temp_dir(tag);
    std::fs::write(d.join("tiny.toml"), TINY_SUITE).unwrap();
    d
}

fn suite_cases() -> Vec<shearguard::scenario::SuiteCase> {
    let s: SuiteFile = toml::from_str(TINY_SUITE).unwrap();
    s.expand()
}

/// `evaluate` on the tiny suite into `dir/out`, with `extra` arguments; returns the output dir.
fn evaluate(dir: &Path, out: &str, extra: &[&str]) -> PathBuf {
    let mut args = vec![
        "evaluate",
        "--controllers",
        CONTROLLERS,
        "--suite",
        "tiny.toml",
        "--out",
        out,
        "--no-progress",
    ];
    args.extend_from_slice(extra);
    ok(dir, &args);
    dir.join(out)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The table lines of a summary.md (timing-free).
/// The first table of the summary (the per-intensity one).
fn table(summary: &str) -> Vec<String> {
    summary
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .map(str::to_string)
        .collect()
}

#[test]
fn per_axis_tables_partition_every_controllers_runs() {
    let rows: Vec<campaign::RunMetrics> = {
        let d = tiny("campaign-axes");
        let out = evaluate(&d, "out", &["--no-figures"]);
        campaign::read_metrics_csv(&out.join("metrics.csv")).unwrap()
    };
    let s = campaign::summarize(&rows);
    // The tiny suite varies intensity and turbulence: both tables are there.
    let axes: Vec<&str> = s.axes.iter().map(|t| t.axis.as_str()).collect();
    assert!(axes.contains(&"intensity"), "{axes:?}");
    for t in &s.axes {
        for c in campaign::controllers_of(&rows) {
            let mine: Vec<_> = t.rows.iter().filter(|(_, r)| r.controller == c).collect();
            let n: usize = mine.iter().map(|(_, r)| r.runs).sum();
            let k: usize = mine.iter().map(|(_, r)| r.survived).sum();
            let all: Vec<_> = rows.iter().filter(|r| r.controller == c).collect();
            assert_eq!(n, all.len(), "{}: {c}", t.axis);
            assert_eq!(k, all.iter().filter(|r| r.survived).count(), "{}", t.axis);
        }
    }
    let md = s.to_markdown();
    assert!(md.contains("## By intensity"), "{md}");
}

#[test]
fn metrics_are_deterministic_across_runs_and_thread_counts() {
    let d = tiny("campaign-determinism");
    let a = evaluate(&d, "a", &["--jobs", "1", "--no-figures"]);
    let b = evaluate(&d, "b", &["--jobs", "2", "--no-figures"]);
    let c = evaluate(&d, "c", &["--jobs", "2", "--no-figures"]);
    let csv = read(&a.join("metrics.csv"));
    assert_eq!(csv, read(&b.join("metrics.csv")), "--jobs 1 vs --jobs 2");
    assert_eq!(csv, read(&c.join("metrics.csv")), "two runs with --jobs 2");
    // 4 cases × 2 controllers, in (case, controller) order.
    let rows = campaign::read_metrics_csv(&a.join("metrics.csv")).unwrap();
    assert_eq!(rows.len(), 8);
    let smooth: Vec<u64> = rows
        .iter()
        .step_by(2)
        .zip(suite_cases())
        .filter(|(_, c)| c.overrides.turbulence_seed.is_none())
        .map(|(r, _)| r.seed)
        .collect();
    let mut distinct = smooth.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(
        distinct.len(),
        smooth.len(),
        "smooth cases must get different seeds"
    );
    let cases = suite_cases();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.case_index, i / 2);
        assert_eq!(r.case_id, cases[i / 2].id);
        assert_eq!(r.controller, ["hold", "procedure"][i % 2]);
        // The case's turbulence seed; without turbulence a per-case seed shared by the
        // controllers of that case and different between cases. Base values where not
        // overridden.
        if let Some(s) = cases[i / 2].overrides.turbulence_seed {
            assert_eq!(r.seed, s);
        }
        assert_eq!(
            r.seed,
            rows[i - i % 2].seed,
            "controllers of one case share its seed"
        );
        assert_eq!(r.base, "paper-nominal");
        assert_eq!(r.lateral_offset_m, 300.0);
        assert_eq!(r.crossing, "right");
        assert_eq!(r.warning_s, Some(10.0));
    }
    assert_eq!(
        table(&read(&a.join("summary.md"))),
        table(&read(&b.join("summary.md")))
    );
    assert!(!a.join("figures").exists(), "--no-figures wrote figures");
}

#[test]
fn shards_merge_to_the_unsharded_run() {
    let d = tiny("campaign-shards");
    let all = evaluate(&d, "all", &["--no-figures"]);
    let s0 = evaluate(&d, "s0", &["--shard", "0/2", "--no-figures"]);
    let s1 = evaluate(&d, "s1", &["--shard", "1/2", "--no-figures"]);
    let r0 = campaign::read_metrics_csv(&s0.join("metrics.csv")).unwrap();
    assert!(r0.iter().all(|r| r.case_index % 2 == 0) && r0.len() == 4);
    // Merge in the "wrong" order: the result is still sorted by case.
    ok(&d, &["evaluate", "merge", "s1", "s0", "--out", "merged"]);
    let merged = d.join("merged");
    assert_eq!(
        read(&all.join("metrics.csv")),
        read(&merged.join("metrics.csv"))
    );
    let sm = read(&merged.join("summary.md"));
    assert_eq!(table(&read(&all.join("summary.md"))), table(&sm));
    assert!(sm.contains("merged from 2"), "{sm}");
    for f in ["min-height-vs-downdraft", "survival-vs-downdraft"] {
        assert!(merged.join("figures").join(format!("{f}.png")).is_file());
        assert!(merged.join("figures").join(format!("{f}.svg")).is_file());
    }
    // Merging a shard with itself, or with the whole run, duplicates runs: exit 2 naming the file.
    let e = exits_2(&d, &["evaluate", "merge", "s0", "all", "--out", "bad"]);
    assert!(
        e.contains("duplicate run") && e.contains("all/metrics.csv"),
        "{e}"
    );
    // A header that is not the metrics header.
    std::fs::create_dir_all(d.join("junk")).unwrap();
    std::fs::write(d.join("junk/metrics.csv"), "a,b\n1,2\n").unwrap();
    let e = exits_2(&d, &["evaluate", "merge", "s0", "junk", "--out", "bad"]);
    assert!(e.contains("junk/metrics.csv:1: header"), "{e}");
    // A malformed line names the file and the line.
    let text = read(&s1.join("metrics.csv"));
    let broken: Vec<&str> = text.lines().collect();
    let mut lines: Vec<String> = broken.iter().map(|l| l.to_string()).collect();
    lines[3] = lines[3]
        .replacen(",survived,", ",flying,", 1)
        .replacen(",stalled,", ",flying,", 1);
    std::fs::write(d.join("junk/metrics.csv"), lines.join("\n") + "\n").unwrap();
    let e = exits_2(&d, &["evaluate", "merge", "s0", "junk", "--out", "bad"]);
    assert!(e.contains("junk/metrics.csv:4: outcome"), "{e}");
    assert!(!d.join("bad").join("metrics.csv").exists());
}

#[test]
fn summary_counts_match_the_csv_and_the_wilson_interval() {
    let d = tiny("campaign-summary");
    let out = evaluate(&d, "out", &["--no-figures"]);
    let rows = campaign::read_metrics_csv(&out.join("metrics.csv")).unwrap();
    let md = read(&out.join("summary.md"));
    assert!(md.contains("runs/s"), "{md}");
    assert!(md.contains("git revision"), "{md}");
    let mut checked = 0;
    for line in table(&md).iter().skip(2) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let controller = cells[0].trim_matches('*');
        let w = cells[1].trim_matches('*');
        let mine: Vec<_> = rows
            .iter()
            .filter(|r| r.controller == controller)
            .filter(|r| w == "all" || r.max_downdraft_mps == w.parse::<f64>().unwrap())
            .collect();
        let runs: usize = cells[2].parse().unwrap();
        let survived: usize = cells[3].parse().unwrap();
        assert_eq!(runs, mine.len(), "{line}");
        assert_eq!(
            survived,
            mine.iter().filter(|r| r.survived).count(),
            "{line}"
        );
        let [lo, hi] = campaign::wilson_interval(survived, runs, Z_95);
        assert_eq!(
            cells[5],
            format!("[{:.1}, {:.1}] %", 100.0 * lo, 100.0 * hi),
            "{line}"
        );
        let worst = mine
            .iter()
            .map(|r| r.min_height_m)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(cells[7], format!("{worst:.1}"), "{line}");
        let count = |o: &str| mine.iter().filter(|r| r.outcome == o).count();
        assert_eq!(
            cells[9],
            format!(
                "{} / {} / {}",
                count("crashed"),
                count("stalled"),
                count("diverged")
            ),
            "{line}"
        );
        checked += 1;
    }
    // 2 controllers × (2 intensities + overall).
    assert_eq!(checked, 6, "{md}");
    // The hand-computed Wilson interval of 8/10.
    let [lo, hi] = campaign::wilson_interval(8, 10, Z_95);
    assert!(
        (lo - 0.490).abs() < 5e-4 && (hi - 0.943).abs() < 5e-4,
        "{lo} {hi}"
    );
}

#[test]
fn bad_controller_suite_or_shard_exits_2_naming_it() {
    let d = tiny("campaign-bad");
    std::fs::write(
        d.join("typo.toml"),
        TINY_SUITE.replace("radius_m", "radius_mm"),
    )
    .unwrap();
    // A case whose scenario cannot be resolved names the case.
    std::fs::write(
        d.join("neg.toml"),
        TINY_SUITE.replace("[600.0]", "[-600.0]"),
    )
    .unwrap();
    // (controllers, suite, extra args, what the message must name)
    let cases: [(&str, &str, &[&str], &[&str]); 8] = [
        ("hold,warp-drive", "tiny.toml", &[], &["warp-drive"]),
        ("pid:99", "tiny.toml", &[], &["pid:99"]),
        ("hold", "missing.toml", &[], &["missing.toml"]),
        ("hold", "typo.toml", &[], &["typo.toml", "radius_mm"]),
        ("hold", "neg.toml", &[], &["case `w8_r-600_t0`"]),
        ("hold", "tiny.toml", &["--shard", "2/2"], &["shard"]),
        ("hold", "tiny.toml", &["--shard", "x"], &["shard"]),
        ("hold,hold", "tiny.toml", &[], &["`hold` given twice"]),
    ];
    for (controllers, suite, extra, names) in cases {
        let mut args = vec![
            "evaluate",
            "--controllers",
            controllers,
            "--suite",
            suite,
            "--out",
            "o",
        ];
        args.extend_from_slice(extra);
        let e = exits_2(&d, &args);
        for n in names {
            assert!(e.contains(n), "{args:?}: message does not name `{n}`: {e}");
        }
    }
    assert!(!d.join("o").join("metrics.csv").exists());
}

#[test]
fn figures_are_png_and_svg() {
    let d = tiny("campaign-figures");
    let out = evaluate(&d, "out", &[]);
    let fig = out.join("figures");
    for stem in [
        "paper-nominal-states",
        "paper-nominal-actions",
        "paper-severe-states",
        "paper-severe-actions",
        "min-height-vs-downdraft",
        "survival-vs-downdraft",
    ] {
        let png = std::fs::read(fig.join(format!("{stem}.png")))
            .unwrap_or_else(|e| panic!("{stem}.png: {e}"));
        assert_eq!(png[..8], PNG_SIGNATURE, "{stem}.png");
        let svg = read(&fig.join(format!("{stem}.svg")));
        assert!(svg.contains("<svg") && svg.contains("</svg>"), "{stem}.svg");
    }
    let svg = read(&fig.join("paper-severe-states.svg"));
    assert!(
        svg.contains("procedure") && svg.contains("hold"),
        "legend names the controllers"
    );
    // No temporary files left behind.
    for e in std::fs::read_dir(&fig).unwrap() {
        let n = e.unwrap().file_name();
        assert!(!n.to_string_lossy().starts_with(".tmp-"), "{n:?}");
    }
}

#[test]
fn library_campaign_orders_rows_and_respects_actuator_rates() {
    let mut spec = CampaignSpec::new(vec!["procedure".into(), "hold".into()], suite_cases());
    spec.jobs = 2;
    spec.seeds_per_case = 2;
    let r = campaign::run(&spec, false).unwrap();
    assert_eq!(r.rows.len(), 4 * 2 * 2);
    assert!(r.runs_per_s > 0.0 && r.wall_s > 0.0);
    for (i, row) in r.rows.iter().enumerate() {
        assert_eq!(row.case_index, i / 4);
        assert_eq!(row.controller, ["procedure", "hold"][(i / 2) % 2]);
        assert_eq!(row.seed, campaign::run_seed(&spec.cases[i / 4], i % 2));
        // The paper profile: elevator 15 deg/s, aileron and rudder 20 deg/s.
        assert!(row.max_elevator_rate_degps <= 15.0 + 1e-3, "{row:?}");
        assert!(row.max_aileron_rate_degps <= 20.0 + 1e-3, "{row:?}");
        assert!(row.max_rudder_rate_degps <= 20.0 + 1e-3, "{row:?}");
        assert_eq!(row.survived, row.outcome == "survived");
        if row.survived {
            assert_eq!(row.end_time_s, 40.0);
        }
    }
    // The two seeds of a turbulent case differ; a smooth case flies the same either way.
    let turbulent: Vec<_> = r
        .rows
        .iter()
        .filter(|x| x.turbulence_w20_kt > 0.0)
        .collect();
    assert!(turbulent.chunks(2).all(|p| p[0].seed != p[1].seed));
    // The CSV round-trips exactly.
    let mut buf = Vec::new();
    campaign::write_metrics_csv(&r.rows, &mut buf).unwrap();
    let back = campaign::parse_metrics_csv(&buf[..], Path::new("mem.csv")).unwrap();
    assert_eq!(back, r.rows);
    // A shard flies only its cases, with the same rows.
    spec.shard = Some(Shard { index: 1, count: 2 });
    let s1 = campaign::run(&spec, false).unwrap();
    let want: Vec<_> = r
        .rows
        .iter()
        .filter(|x| x.case_index % 2 == 1)
        .cloned()
        .collect();
    assert_eq!(s1.rows, want);
    // Errors name the controller.
    let bad = CampaignSpec::new(vec!["nope".into()], suite_cases());
    let e = campaign::run(&bad, false).unwrap_err();
    assert!(e.to_string().contains("nope"), "{e}");
}

/// `simulate --suite S --case ID` flies a campaign's run again: for every grid case of the tiny
/// suite and for a draw of it (`evaluate --draws`), the outcome and the minimum height are the
/// campaign's (metrics.csv), to its printed precision; an unknown case exits 2 naming it.
#[test]
fn simulate_case_repeats_the_campaigns_run() {
    let d = tiny("simulate-case");
    let grid = evaluate(&d, "grid", &["--no-figures"]);
    let draws = evaluate(&d, "draws", &["--no-figures", "--draws", "2"]);
    let mut flown = 0;
    for dir in [grid, draws] {
        for r in campaign::read_metrics_csv(&dir.join("metrics.csv")).unwrap() {
            let out = ok(
                &d,
                &[
                    "simulate",
                    "--suite",
                    "tiny.toml",
                    "--case",
                    &r.case_id,
                    "--controller",
                    &r.controller,
                    "--json",
                ],
            );
            let v: serde_json::Value = serde_json::from_str(&out).unwrap();
            assert_eq!(
                v["outcome"].as_str().unwrap(),
                r.outcome,
                "{} {}",
                r.case_id,
                r.controller
            );
            let h = v["min_height_m"].as_f64().unwrap();
            assert!(
                (h - r.min_height_m).abs() < 1e-3,
                "{} {}: {h} vs {}",
                r.case_id,
                r.controller,
                r.min_height_m
            );
            flown += 1;
        }
    }
    assert_eq!(flown, 4 * 2 + 2 * 2);
    let e = exits_2(
        &d,
        &["simulate", "--suite", "tiny.toml", "--case", "no-such-case"],
    );
    assert!(e.contains("no-such-case") && e.contains("tiny.toml"), "{e}");
}
