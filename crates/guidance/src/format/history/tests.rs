use super::*;

fn obs(k: usize) -> Observation {
    Observation {
        t_s: k as f64 * 0.1,
        airspeed_mps: 70.0 + k as f64,
        airspeed_rate_mps2: -0.5 * k as f64,
        compensated_airspeed_rate_mps2: 0.0,
        height_m: 400.0 - k as f64,
        vertical_speed_mps: -3.0,
        pitch_rad: 0.01 * k as f64,
        roll_rad: 0.0,
        yaw_rad: 0.2,
        rates_body_radps: [0.0, 0.001 * k as f64, 0.0],
        alpha_rad: 0.1 + 0.002 * k as f64,
        beta_rad: 0.0,
        throttle: 1.0,
        elevator_rad: -0.01,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
        f_factor: 0.01 * k as f64,
        f_factor_1km: 0.005 * k as f64,
    }
}

#[test]
fn spans_and_strides_are_checked() {
    let h = ObsHistory::from_span(2.0, 0.5).unwrap();
    assert_eq!(h.frames, 5);
    assert!((h.span_s() - 2.0).abs() < 1e-12);
    assert_eq!(h.periods_per_stride(0.1).unwrap(), 5);
    assert_eq!(ObsHistory::from_span(0.3, 0.1).unwrap().frames, 4);
    let e = ObsHistory::from_span(2.0, 0.75).unwrap_err().to_string();
    assert!(e.contains("observation_history.span_s"), "{e}");
    assert!(ObsHistory::from_span(2.0, 0.0).is_err());
    assert!(ObsHistory::new(1, 0.5).is_err());
    assert!(ObsHistory::new(MAX_FRAMES + 1, 0.5).is_err());
    let e = ObsHistory::new(3, 0.25)
        .unwrap()
        .periods_per_stride(0.1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("observation_history.stride_s") && e.contains("0.1 s") && e.contains("0.25 s"),
        "{e}"
    );
    // A stride shorter than the period is not a whole number of periods either.
    assert!(
        ObsHistory::new(3, 0.05)
            .unwrap()
            .periods_per_stride(0.1)
            .is_err()
    );
}

#[test]
fn without_history_the_stack_is_the_layout_vector() {
    let l = ObsLayout::Operational;
    let mut s = ObsStack::new(l, None, 0.1).unwrap();
    assert_eq!(s.len(), l.len());
    for k in 0..4 {
        s.push(&obs(k), 0.3);
        let mut a = vec![0.0; s.len()];
        s.write(&mut a);
        let mut b = vec![0.0; l.len()];
        l.write(&obs(k), 0.3, &mut b);
        assert_eq!(a, b);
    }
}

#[test]
fn the_stack_holds_the_frames_a_stride_apart_newest_first() {
    let l = ObsLayout::Instruments;
    let w = l.len();
    let h = ObsHistory::new(3, 0.2).unwrap();
    let mut s = ObsStack::new(l, Some(h), 0.1).unwrap();
    assert_eq!(s.len(), 3 * w);
    for round in 0..2 {
        s.reset();
        for n in 1..=9usize {
            s.push(&obs(n - 1), 0.0);
            let mut got = vec![0.0; s.len()];
            s.write(&mut got);
            // The reference: frame k is the observation k·2 decisions ago, the escape's first
            // where that is before it.
            for k in 0..3 {
                let idx = (n - 1).saturating_sub(2 * k);
                let mut want = vec![0.0; w];
                l.write(&obs(idx), 0.0, &mut want);
                assert_eq!(
                    &got[k * w..(k + 1) * w],
                    &want[..],
                    "round {round} n {n} frame {k}"
                );
            }
        }
    }
}

#[test]
fn names_and_metadata_round_trip_and_mismatches_name_the_key() {
    let l = ObsLayout::Operational;
    let h = ObsHistory::new(3, 0.5).unwrap();
    let f = input_fields(l, Some(&h));
    assert_eq!(f.len(), 3 * l.len());
    assert_eq!(f[0].0, "airspeed_mps");
    assert_eq!(f[l.len()].0, "airspeed_mps@t-0.500s");
    assert_eq!(f[3 * l.len() - 1].0, "f_factor_1km@t-1.000s");
    let mut names: Vec<_> = f.iter().map(|x| x.0.clone()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), f.len());
    assert_eq!(input_fields(l, None).len(), l.len());

    let mut meta = BTreeMap::new();
    assert_eq!(history_of(&meta, l).unwrap(), None, "no key: no history");
    let (k, v) = history_metadata(l, &h);
    assert_eq!(k, HISTORY_KEY);
    meta.insert(k.clone(), v.clone());
    assert_eq!(history_of(&meta, l).unwrap(), Some(h));
    // The per-frame fields are those of the file's layout.
    let e = history_of(&meta, ObsLayout::Instruments)
        .unwrap_err()
        .to_string();
    assert!(e.contains("observation_history.frame_fields"), "{e}");
    for (from, to, field) in [
        (
            "\"version\":1",
            "\"version\":2",
            "observation_history.version",
        ),
        ("\"frames\":3", "\"frames\":1", "observation_history.frames"),
        (
            "\"order\":\"newest-first\"",
            "\"order\":\"oldest-first\"",
            "observation_history.order",
        ),
        (
            "\"span_s\":1.0",
            "\"span_s\":2.0",
            "observation_history.span_s",
        ),
        (
            "\"version\":1",
            "\"version\":1,\"extra\":0",
            "observation_history",
        ),
    ] {
        assert!(v.contains(from), "{v} has no {from}");
        meta.insert(k.clone(), v.replace(from, to));
        let e = history_of(&meta, l).unwrap_err().to_string();
        assert!(e.contains(field), "{from} -> {to}: {e}");
    }
}
