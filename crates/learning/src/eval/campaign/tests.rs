use super::*;

#[test]
fn wilson_matches_hand_computed_values() {
    // 8/10: p = 0.8, z² = 3.8415; centre (0.8 + 0.19207)/1.38415 = 0.71673,
    // half 1.95996/1.38415 · sqrt(0.016 + 0.0096037) = 0.22659 → [0.4901, 0.9433].
    let [lo, hi] = wilson_interval(8, 10, Z_95);
    assert!((lo - 0.4901).abs() < 5e-4, "{lo}");
    assert!((hi - 0.9433).abs() < 5e-4, "{hi}");
    // 0/n and n/n stay inside [0, 1] and are not degenerate.
    let [lo, hi] = wilson_interval(0, 20, Z_95);
    assert_eq!(lo, 0.0);
    assert!((hi - 0.1611).abs() < 5e-4, "{hi}");
    let [lo, hi] = wilson_interval(20, 20, Z_95);
    assert!((lo - 0.8389).abs() < 5e-4, "{lo}");
    assert!((hi - 1.0).abs() < 1e-12, "{hi}");
    assert_eq!(wilson_interval(0, 0, Z_95), [0.0, 1.0]);
}

#[test]
fn shard_parses_and_selects() {
    let s: Shard = "1/3".parse().unwrap();
    assert_eq!(s, Shard { index: 1, count: 3 });
    assert!(s.contains(4) && !s.contains(3));
    for bad in ["3/3", "1", "a/2", "0/0", "-1/2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

#[test]
fn max_rate_uses_the_regular_samples_only() {
    let t = [0.0, 0.1, 0.2, 0.3, 0.35];
    let x = [0.0, 1.0, 1.5, 1.6, 9.0];
    assert!((max_rate(&t, &x, 0.1) - 10.0).abs() < 1e-9);
}

#[test]
fn parallel_map_keeps_order_and_reports_the_first_error() {
    let v = parallel_map(100, 4, &|i| Ok::<_, usize>(i * 2), &|| {}).unwrap();
    assert_eq!(v, (0..100).map(|i| i * 2).collect::<Vec<_>>());
    let e = parallel_map(
        100,
        4,
        &|i| if i % 10 == 7 { Err(i) } else { Ok(i) },
        &|| {},
    );
    assert_eq!(e, Err(7));
}

fn row(controller: &str, case_index: usize, w: f64, survived: bool, h: f64) -> RunMetrics {
    RunMetrics {
        case_index,
        controller: controller.into(),
        case_id: format!("c{case_index}"),
        base: "paper-nominal".into(),
        max_downdraft_mps: w,
        radius_m: 600.0,
        lateral_offset_m: 300.0,
        crossing: "right".into(),
        turbulence_w20_kt: 0.0,
        seed: 0,
        outcome: if survived { "survived" } else { "crashed" }.into(),
        survived,
        end_time_s: 40.0,
        min_height_m: h,
        min_airspeed_mps: 60.0 + h / 100.0,
        max_alpha_deg: 10.0,
        time_above_shaker_s: 0.0,
        peak_abs_pitch_deg: 10.0,
        peak_abs_roll_deg: 0.5,
        peak_abs_yaw_change_deg: 0.1,
        max_throttle_rate_per_s: 0.4,
        max_elevator_rate_degps: 15.0,
        max_aileron_rate_degps: 0.0,
        max_rudder_rate_degps: 0.0,
        warning_s: Some(10.0),
        phase: "approach-trim-held".into(),
        warning_height_m: Some(500.0),
        burst_model: "vortex-ring".into(),
        mass_kg: 64000.0,
        model_error: "nominal".into(),
        sensors: "true-state".into(),
        rta_interventions: None,
        rta_recovery_time_s: None,
        min_throttle_warning_low: None,
        height_lost_after_warning_m: Some(12.5),
        rta_alpha_engaged: None,
        rta_alpha_time_s: None,
        rta_thrust_time_s: None,
    }
}

#[test]
fn csv_round_trips_and_merge_checks() {
    let mut rows = vec![
        row("a", 0, 8.0, true, 300.0),
        row("b", 0, 8.0, false, 0.0),
        row("a", 1, 22.0, true, 100.0),
    ];
    rows[2].warning_s = None;
    let mut buf = Vec::new();
    write_metrics_csv(&rows, &mut buf).unwrap();
    let back = parse_metrics_csv(&buf[..], Path::new("m.csv")).unwrap();
    assert_eq!(back, rows);
    let p = PathBuf::from;
    let m = merge(&[
        (p("x"), vec![rows[2].clone()]),
        (p("y"), rows[..2].to_vec()),
    ])
    .unwrap();
    assert_eq!(m, rows);
    let e = merge(&[(p("x"), rows.clone()), (p("y"), vec![rows[1].clone()])]).unwrap_err();
    assert!(e.to_string().contains("y:2: duplicate run"), "{e}");
    assert!(e.to_string().contains("x:3"), "{e}");
    let mut other = rows[0].clone();
    other.case_id = "zz".into();
    other.controller = "c".into();
    let e = merge(&[(p("x"), rows.clone()), (p("y"), vec![other])]).unwrap_err();
    assert!(e.to_string().contains("different suites"), "{e}");
    // Strictness: a bad number names the line and column.
    let text = String::from_utf8(buf).unwrap().replace("300.000", "3x0");
    let e = parse_metrics_csv(text.as_bytes(), Path::new("m.csv")).unwrap_err();
    assert!(e.to_string().starts_with("m.csv:2: min_height_m"), "{e}");
}

/// A file written before the later columns existed (the shipped paper-protocol campaigns
/// have the first 25) is read: what it lacks reads as not recorded; anything else that is not
/// today's header, or a row of another width, is refused naming the line.
#[test]
fn older_metrics_files_are_read_and_other_headers_refused() {
    let rows = vec![row("a", 0, 8.0, true, 300.0), row("b", 0, 8.0, false, 0.0)];
    let mut buf = Vec::new();
    write_metrics_csv(&rows, &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let cut = |line: &str, n: usize| line.split(',').take(n).collect::<Vec<_>>().join(",");
    let old: String = text
        .lines()
        .map(|l| cut(l, OLDEST_METRICS_COLUMNS) + "\n")
        .collect();
    let back = parse_metrics_csv(old.as_bytes(), Path::new("old.csv")).unwrap();
    assert_eq!(back.len(), 2);
    for (b, r) in back.iter().zip(&rows) {
        assert_eq!(
            (b.min_height_m, b.survived, b.warning_s),
            (r.min_height_m, r.survived, r.warning_s)
        );
        assert_eq!(b.phase, NOT_RECORDED);
        assert_eq!(b.sensors, NOT_RECORDED);
        assert!(b.mass_kg.is_nan() && b.rta_interventions.is_none());
    }
    // Fewer than the oldest set, a reordered header, a short row: refused.
    let short: String = text
        .lines()
        .map(|l| cut(l, OLDEST_METRICS_COLUMNS - 1) + "\n")
        .collect();
    let e = parse_metrics_csv(short.as_bytes(), Path::new("s.csv")).unwrap_err();
    assert!(e.to_string().starts_with("s.csv:1: header"), "{e}");
    let swapped = text.replacen("case_index,controller", "controller,case_index", 1);
    assert!(parse_metrics_csv(swapped.as_bytes(), Path::new("w.csv")).is_err());
    let mut lines: Vec<String> = old.lines().map(str::to_string).collect();
    lines[2] = cut(&lines[2], OLDEST_METRICS_COLUMNS - 2);
    let e = parse_metrics_csv(lines.join("\n").as_bytes(), Path::new("r.csv")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("r.csv:3: 23 fields for 25 columns"),
        "{e}"
    );
}

#[test]
fn summary_groups_by_controller_and_intensity() {
    let rows = vec![
        row("a", 0, 8.0, true, 300.0),
        row("b", 0, 8.0, false, 0.0),
        row("a", 1, 8.0, true, 200.0),
        row("b", 1, 8.0, true, 50.0),
        row("a", 2, 22.0, false, 0.0),
        row("b", 2, 22.0, false, 0.0),
    ];
    let s = summarize(&rows);
    assert_eq!(s.overall.len(), 2);
    assert_eq!(s.by_intensity.len(), 4);
    let a8 = &s.by_intensity[0];
    assert_eq!(
        (a8.controller.as_str(), a8.max_downdraft_mps),
        ("a", Some(8.0))
    );
    assert_eq!((a8.runs, a8.survived), (2, 2));
    assert_eq!(a8.min_height_mean_m, 250.0);
    assert_eq!(a8.min_height_worst_m, 200.0);
    assert_eq!((s.overall[1].runs, s.overall[1].survived), (3, 1));
    let md = s.to_markdown();
    assert!(md.contains("| a | 8 | 2 | 2 | 100.0 % |"), "{md}");
    assert!(md.contains("| **b** | **all** | 3 | 1 | 33.3 % |"), "{md}");
}

#[test]
fn escape_columns_follow_the_flight_and_its_monitor() {
    // A monitored law on the paper's nominal encounter (fixed warning at 10 s): the height lost
    // is the warning height less the lowest height from the warning on, recomputed here from
    // the recorded trajectory; the α-protection and thrust-rule times are the monitor's.
    let sc = shearguard_core::scenario::load("paper-nominal").unwrap();
    let case = SuiteCase {
        id: "paper-nominal".into(),
        base: "paper-nominal".into(),
        overrides: Default::default(),
        location: None,
    };
    for spec in ["rta:alpha-hold:0", "sgg:1"] {
        let flight = fly_one(spec, "paper-nominal", &sc, WarningMode::Fixed, None).unwrap();
        let m = RunMetrics::from_flight(0, &case, spec, &sc, 0, &flight);
        let w = flight.warning_s.unwrap();
        let after: Vec<f64> = flight
            .episode
            .rows
            .iter()
            .filter(|r| r.snapshot.t_s + 1e-6 >= w)
            .map(|r| r.snapshot.height_m)
            .collect();
        let lost = after[0] - after.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(lost > 1.0, "{spec}: {lost}");
        assert!(
            (m.height_lost_after_warning_m.unwrap() - lost).abs() < 1e-3,
            "{spec}"
        );
        match flight.assurance {
            Some(a) => {
                // Maximum α at the shaker (margin 0) runs into the monitor's α protection
                // (reference shaker − 2.5°); the paper's approach is below 1,000 ft.
                assert_eq!(m.rta_alpha_engaged, Some(true), "{spec}");
                assert!((m.rta_alpha_time_s.unwrap() - a.alpha_limited_time_s).abs() < 0.01);
                assert!(m.rta_alpha_time_s.unwrap() > 0.0);
                assert_eq!(
                    m.rta_thrust_time_s,
                    Some(0.0),
                    "the law commands TOGA itself"
                );
            }
            None => {
                assert_eq!(m.rta_alpha_engaged, None);
                assert_eq!(m.rta_alpha_time_s, None);
                assert_eq!(m.rta_thrust_time_s, None);
            }
        }
        // And through the CSV.
        let dir = std::env::temp_dir().join(format!("sg-escape-cols-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("metrics.csv");
        let mut buf = Vec::new();
        write_metrics_csv(std::slice::from_ref(&m), &mut buf).unwrap();
        std::fs::write(&p, buf).unwrap();
        let back = read_metrics_csv(&p).unwrap();
        assert_eq!(back[0], m);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
