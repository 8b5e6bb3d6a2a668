//! The shipped scenarios and suites: they load and trim, the paper's encounter geometry is what
//! the paper states, randomisation is deterministic and stays in its ranges, suites expand to
//! their grid.

use crate::util::{assert_close, assert_within, scenario, scenario_with};
use nalgebra::Vector3;
use shearguard::scenario::{self, Crossing, Overrides, ResolvedWind, Scenario, SuiteFile};
use shearguard::sim::actuators::Controls;
use shearguard::wind::vortex_ring::VortexRing;
use shearguard::wind::{Calm, WindField};
use std::collections::HashSet;
use std::path::Path;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The first vortex ring of a scenario and its resolved maximum axis downdraft.
fn ring(sc: &Scenario) -> (VortexRing, f64) {
    sc.wind
        .iter()
        .find_map(|w| match w {
            ResolvedWind::VortexRing {
                ring,
                max_axis_downdraft_mps,
                ..
            } => Some((*ring, *max_axis_downdraft_mps)),
            _ => None,
        })
        .unwrap_or_else(|| panic!("{}: no vortex ring", sc.name))
}

fn dryden(sc: &Scenario) -> Option<(f64, u64)> {
    sc.wind.iter().find_map(|w| match w {
        ResolvedWind::Dryden { w20_mps, seed } => Some((*w20_mps, *seed)),
        _ => None,
    })
}

/// Maximum of the downward wind along the vertical line through (n, e), 0..top m, found by a
/// 1 m scan refined to 1 mm around the best point (independent of the library's own search).
fn max_down_on_vertical(field: &dyn WindField, n: f64, e: f64, top: f64) -> (f64, f64) {
    let down = |h: f64| field.wind_ned_mps(&Vector3::new(n, e, -h), 0.0).z;
    let mut best = (f64::NEG_INFINITY, 0.0);
    let mut h = 1.0;
    while h <= top {
        let w = down(h);
        if w > best.0 {
            best = (w, h);
        }
        h += 1.0;
    }
    let c = best.1;
    for i in -1000..=1000 {
        let h = c + i as f64 * 1e-3;
        let w = down(h);
        if w > best.0 {
            best = (w, h);
        }
    }
    best
}

/// The paper's nominal approach: threshold-referenced start on the −3° path from 500 m.
fn nominal_start_north_m() -> f64 {
    -500.0 / 3f64.to_radians().tan()
}

fn kt_to_mps(kt: f64) -> f64 {
    kt * 1852.0 / 3600.0
}

#[test]
fn every_embedded_scenario_loads_trims_and_matches_its_file() {
    assert!(
        scenario::EMBEDDED.len() >= 12,
        "embedded: {}",
        scenario::EMBEDDED.len()
    );
    let mut names = HashSet::new();
    for (name, text) in scenario::EMBEDDED {
        assert!(names.insert(*name), "{name} embedded twice");
        let on_disk =
            std::fs::read_to_string(Path::new(ROOT).join(format!("scenarios/{name}.toml")))
                .unwrap_or_else(|e| panic!("scenarios/{name}.toml: {e}"));
        assert!(
            on_disk == *text,
            "scenarios/{name}.toml differs from the embedded copy (rebuild?)"
        );

        let sc = scenario(name);
        assert_eq!(sc.name, *name, "the `name` key of scenarios/{name}.toml");
        let t = &sc.initial.trim;
        for (i, r) in t.residuals.iter().enumerate() {
            assert!(r.abs() < 1e-6, "{name}: trim residual {i} = {r:e}");
        }
        // The trim holds in still air: no acceleration at the start, and one second with the
        // trim commands changes almost nothing (the density rises a little in the descent).
        let mut calm = Calm;
        let mut sim = sc.simulator(&calm);
        let s0 = sim.snapshot(&calm);
        assert_close(
            &format!("{name}: initial airspeed rate in still air"),
            s0.airspeed_rate_mps2,
            0.0,
            1e-6,
        );
        assert_close(
            &format!("{name}: initial inertial flight-path angle"),
            s0.flight_path_angle_rad,
            t.flight_path_angle_rad,
            1e-9,
        );
        let ctl: Controls = t.controls;
        for _ in 0..(1.0 / sc.sim.dt_s).round() as usize {
            sim.step(&ctl, &mut calm);
        }
        let s1 = sim.snapshot(&calm);
        assert_close(
            &format!("{name}: airspeed drift over 1 s"),
            s1.airspeed_mps,
            s0.airspeed_mps,
            1e-3,
        );
        assert_close(
            &format!("{name}: alpha drift over 1 s"),
            s1.alpha_rad,
            s0.alpha_rad,
            1e-4,
        );
        assert_close(
            &format!("{name}: pitch rate after 1 s"),
            s1.omega_body_radps.y,
            0.0,
            1e-4,
        );
        assert_close(
            &format!("{name}: inertial flight-path angle"),
            s1.flight_path_angle_rad,
            t.flight_path_angle_rad,
            1e-4,
        );
    }
    // Every shipped scenario file is embedded (nothing on disk that the binary cannot find).
    for entry in std::fs::read_dir(Path::new(ROOT).join("scenarios")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) == Some("toml") {
            let stem = p.file_stem().unwrap().to_str().unwrap().to_string();
            assert!(
                names.contains(stem.as_str()),
                "scenarios/{stem}.toml is not embedded"
            );
        }
    }
    for (name, text) in scenario::EMBEDDED_SUITES {
        let on_disk =
            std::fs::read_to_string(Path::new(ROOT).join(format!("scenarios/suites/{name}.toml")))
                .unwrap();
        assert!(
            on_disk == *text,
            "scenarios/suites/{name}.toml differs from the embedded copy"
        );
    }
}

#[test]
fn paper_scenarios_have_the_papers_encounter() {
    let gamma = (-3f64).to_radians();
    let north0 = nominal_start_north_m();
    for (name, w_max) in [("paper-nominal", 15.0), ("paper-severe", 22.0)] {
        let sc = scenario(name);
        let [n0, e0, d0] = sc.initial.position_ned_m;
        assert_close(&format!("{name}: height"), -d0, 500.0, 1e-9);
        assert_close(
            &format!("{name}: start north (on the -3 deg path through the threshold)"),
            n0,
            north0,
            1e-6,
        );
        assert_close(&format!("{name}: start east"), e0, 0.0, 1e-12);
        assert_close(
            &format!("{name}: heading"),
            sc.initial.heading_rad,
            0.0,
            1e-12,
        );
        assert_close(
            &format!("{name}: airspeed"),
            sc.initial.trim.airspeed_mps,
            75.0,
            1e-9,
        );
        assert_close(
            &format!("{name}: flight-path angle"),
            sc.initial.trim.flight_path_angle_rad,
            gamma,
            1e-9,
        );
        assert_close(&format!("{name}: duration"), sc.duration_s, 40.0, 0.0);
        assert_eq!(sc.encounter.window_s, [10.0, 25.0], "{name}");
        assert_close(
            &format!("{name}: warning"),
            sc.encounter.warning_time_s,
            10.0,
            0.0,
        );
        assert_eq!(sc.encounter.crossing, Crossing::Right, "{name}");
        assert_close(&format!("{name}: physics dt"), sc.sim.dt_s, 0.01, 1e-15);
        assert_close(
            &format!("{name}: control period"),
            sc.control_period_s,
            0.1,
            1e-15,
        );

        let (r, wmax) = ring(&sc);
        assert_close(&format!("{name}: max axis downdraft"), wmax, w_max, 1e-3);
        // Abeam the nominal path at 17.5 s, 300 m to the LEFT (west) of the northbound track.
        let abeam_north = north0 + 17.5 * 75.0 * gamma.cos();
        assert_close(
            &format!("{name}: axis north"),
            r.axis_north_m,
            abeam_north,
            1e-6,
        );
        let offset = sc.file.encounter.lateral_offset_m;
        assert!(offset > 0.0, "{name}: lateral offset {offset}");
        assert_close(&format!("{name}: axis east"), r.axis_east_m, -offset, 1e-9);
        assert_eq!(
            sc.encounter.axis_ne_m,
            [r.axis_north_m, r.axis_east_m],
            "{name}"
        );
        let nominal = sc.encounter.nominal_point_ned_m;
        assert_close(
            &format!("{name}: nominal point north"),
            nominal[0],
            abeam_north,
            1e-6,
        );
        assert_close(
            &format!("{name}: nominal point east"),
            nominal[1],
            0.0,
            1e-9,
        );
        assert_close(
            &format!("{name}: nominal point height"),
            -nominal[2],
            500.0 - 17.5 * 75.0 * (-gamma).sin(),
            1e-6,
        );

        // The wind field itself: its strongest downdraft on the axis is the stated one.
        let field = sc.wind_field(None);
        let (w, h) = max_down_on_vertical(
            &field,
            r.axis_north_m,
            r.axis_east_m,
            3.0 * r.ring_height_m + r.ring_radius_m,
        );
        assert_close(
            &format!("{name}: max downdraft on the axis of the field (at {h:.2} m)"),
            w,
            w_max,
            1e-3,
        );
        // ... and the axis really is where the geometry says: the field is axisymmetric about
        // it (no horizontal wind on it, equal downdraft at equal distances around it).
        let on_axis = field.wind_ned_mps(&Vector3::new(r.axis_north_m, r.axis_east_m, -h), 0.0);
        assert!(
            on_axis.x.abs() < 1e-9 && on_axis.y.abs() < 1e-9,
            "{name}: horizontal wind {on_axis:?} on the axis"
        );
        for rad in [50.0, 250.0, 550.0] {
            let at = |dn: f64, de: f64| {
                field.wind_ned_mps(
                    &Vector3::new(r.axis_north_m + dn, r.axis_east_m + de, -h),
                    0.0,
                )
            };
            let ref_down = at(rad, 0.0).z;
            for (dn, de) in [(-rad, 0.0), (0.0, rad), (0.0, -rad), (rad * 0.6, rad * 0.8)] {
                assert_close(
                    &format!("{name}: downdraft {rad} m from the axis at ({dn}, {de})"),
                    at(dn, de).z,
                    ref_down,
                    1e-9,
                );
            }
            // The horizontal wind is radial.
            let w = at(rad * 0.6, rad * 0.8);
            assert_close(
                &format!("{name}: tangential wind at {rad} m"),
                w.x * 0.8 - w.y * 0.6,
                0.0,
                1e-9,
            );
        }
    }
}

#[test]
fn crossing_left_mirrors_the_burst_across_the_track() {
    let right = scenario("paper-nominal");
    let left = scenario_with(
        "paper-nominal",
        Overrides {
            crossing: Some(Crossing::Left),
            ..Default::default()
        },
    );
    assert_eq!(left.encounter.crossing, Crossing::Left);
    let (rr, wr) = ring(&right);
    let (rl, wl) = ring(&left);
    assert_close(
        "left: axis east (to the right, east, of the track)",
        rl.axis_east_m,
        -rr.axis_east_m,
        1e-9,
    );
    assert!(rl.axis_east_m > 0.0, "left: axis east {}", rl.axis_east_m);
    assert_close("left: axis north", rl.axis_north_m, rr.axis_north_m, 1e-9);
    assert_close("left: max downdraft", wl, wr, 1e-9);
    // The field mirrors: w_left(n, e, d) = M w_right(n, −e, d), M = diag(1, −1, 1).
    let fr = right.wind_field(None);
    let fl = left.wind_field(None);
    let n_axis = rr.axis_north_m;
    for (dn, e, h) in [
        (0.0, 0.0, 431.0),
        (-400.0, 0.0, 480.0),
        (350.0, 50.0, 300.0),
        (-700.0, -120.0, 150.0),
        (100.0, 250.0, 240.0),
    ] {
        let p = Vector3::new(n_axis + dn, e, -h);
        let q = Vector3::new(n_axis + dn, -e, -h);
        let a = fl.wind_ned_mps(&p, 0.0);
        let b = fr.wind_ned_mps(&q, 0.0);
        assert!(a.norm() > 0.1, "no wind at {p:?}: a useless test point");
        assert_close("mirrored north wind", a.x, b.x, 1e-9);
        assert_close("mirrored east wind", a.y, -b.y, 1e-9);
        assert_close("mirrored down wind", a.z, b.z, 1e-9);
    }
    // On the nominal track the aircraft passes the burst on its right side for `right`: the axis
    // is west of the track, so the outflow/inflow there has an east component of opposite sign.
    let p = Vector3::new(n_axis, 0.0, -200.0);
    let er = fr.wind_ned_mps(&p, 0.0).y;
    let el = fl.wind_ned_mps(&p, 0.0).y;
    assert!(
        er.abs() > 0.1 && (er + el).abs() < 1e-9,
        "east wind on the track: right {er}, left {el}"
    );
    // Centre puts the axis on the track.
    let centre = scenario("paper-centred");
    assert_close("centre: axis east", ring(&centre).0.axis_east_m, 0.0, 1e-9);
}

#[test]
fn sample_is_deterministic_and_stays_in_the_ranges() {
    let base = scenario("paper-nominal");
    let r = base
        .randomize
        .clone()
        .expect("paper-nominal has [randomize]");
    let wind_json = |s: &Scenario| serde_json::to_string(&s.wind).unwrap();
    let a = base.sample(7).unwrap();
    let b = base.sample(7).unwrap();
    assert_eq!(wind_json(&a), wind_json(&b), "same seed, different wind");
    assert_eq!(a.encounter, b.encounter);
    let c = base.sample(8).unwrap();
    assert_ne!(
        wind_json(&a),
        wind_json(&c),
        "seeds 7 and 8 drew the same wind"
    );
    // Sampling does not change the scenario it is drawn from.
    assert_eq!(wind_json(&base), wind_json(&scenario("paper-nominal")));

    let [w_lo, w_hi] = r.max_downdraft_mps.unwrap();
    let [r_lo, r_hi] = r.radius_m.unwrap();
    let [o_lo, o_hi] = r.lateral_offset_m.unwrap();
    let [t_lo, t_hi] = r.time_at_closest_approach_s.unwrap();
    let (r0, _) = ring(&base);
    let north0 = base.initial.position_ned_m[0];
    let ground_speed = 75.0 * 3f64.to_radians().cos();
    let mut radii = HashSet::new();
    let (mut w_min, mut w_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for seed in 0..50u64 {
        let s = base
            .sample(seed)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let (rg, w) = ring(&s);
        let tag = |what: &str| format!("seed {seed}: {what}");
        assert_within(&tag("max downdraft"), w, w_lo - 1e-6, w_hi + 1e-6);
        assert_within(&tag("radius"), rg.ring_radius_m, r_lo, r_hi);
        assert_within(
            &tag("lateral offset"),
            s.encounter.lateral_offset_m,
            o_lo,
            o_hi,
        );
        assert_within(
            &tag("closest approach"),
            s.encounter.time_at_closest_approach_s,
            t_lo,
            t_hi,
        );
        assert_eq!(s.encounter.crossing, Crossing::Right, "seed {seed}");
        // The geometry follows the draw: Z/R and Rc/R kept, axis abeam at the drawn time, to the
        // left by the drawn offset.
        assert_close(
            &tag("Z/R"),
            rg.ring_height_m / rg.ring_radius_m,
            r0.ring_height_m / r0.ring_radius_m,
            1e-12,
        );
        assert_close(
            &tag("Rc/R"),
            rg.core.radius_m() / rg.ring_radius_m,
            r0.core.radius_m() / r0.ring_radius_m,
            1e-12,
        );
        assert_close(
            &tag("axis east"),
            rg.axis_east_m,
            -s.encounter.lateral_offset_m,
            1e-9,
        );
        assert_close(
            &tag("axis north"),
            rg.axis_north_m,
            north0 + s.encounter.time_at_closest_approach_s * ground_speed,
            1e-6,
        );
        // Everything else is the base scenario.
        assert_eq!(s.initial.position_ned_m, base.initial.position_ned_m);
        assert_eq!(s.duration_s, base.duration_s);
        assert_eq!(s.encounter.window_s, base.encounter.window_s);
        radii.insert(rg.ring_radius_m.to_bits());
        w_min = w_min.min(w);
        w_max = w_max.max(w);
    }
    assert_eq!(
        radii.len(),
        50,
        "50 seeds gave only {} distinct radii",
        radii.len()
    );
    // Uniform draws over the range: 50 of them span most of it.
    assert!(
        w_max - w_min > 0.5 * (w_hi - w_lo),
        "max downdraft draws cover only [{w_min}, {w_max}]"
    );

    // A scenario without ranges samples to itself; a turbulent one keeps its turbulence.
    let calm = scenario("calm");
    assert_eq!(wind_json(&calm.sample(3).unwrap()), wind_json(&calm));
}

#[test]
fn severe_ranges_are_drawn_too() {
    let base = scenario("paper-severe");
    let [lo, hi] = base.randomize.clone().unwrap().max_downdraft_mps.unwrap();
    assert_eq!([lo, hi], [20.0, 24.0]);
    for seed in [0, 1, 2, 99, u64::MAX] {
        let (_, w) = ring(&base.sample(seed).unwrap());
        assert_within(
            &format!("seed {seed}: max downdraft"),
            w,
            lo - 1e-6,
            hi + 1e-6,
        );
    }
}

/// The number of cases of a suite, counted from its grid: a zero offset once (no side), other
/// offsets once per side; no turbulence once, turbulence once per seed.
fn expected_case_count(s: &SuiteFile) -> usize {
    let g = &s.grid;
    let n = |len: usize| len.max(1);
    let zero_offsets = g.lateral_offset_m.iter().filter(|&&o| o == 0.0).count();
    let other_offsets = g.lateral_offset_m.len() - zero_offsets;
    let offsets = if g.lateral_offset_m.is_empty() {
        n(g.crossing.len())
    } else {
        zero_offsets + other_offsets * n(g.crossing.len())
    };
    let calm = g.turbulence_w20_kt.iter().filter(|&&t| t == 0.0).count();
    let turbulent = g.turbulence_w20_kt.len() - calm;
    let turbulence = if g.turbulence_w20_kt.is_empty() {
        1
    } else {
        calm + turbulent * n(s.seeds.len())
    };
    n(g.max_downdraft_mps.len()) * n(g.radius_m.len()) * offsets * turbulence
}

#[test]
fn suite_f_expands_to_its_grid_with_unique_ids() {
    let (suite, _) = scenario::load_suite("F").unwrap();
    let g = &suite.grid;
    assert!(
        !g.max_downdraft_mps.is_empty()
            && !g.radius_m.is_empty()
            && !g.lateral_offset_m.is_empty()
            && !g.crossing.is_empty()
            && !g.turbulence_w20_kt.is_empty()
    );
    assert!(
        g.lateral_offset_m.contains(&0.0)
            && g.turbulence_w20_kt.contains(&0.0)
            && !suite.seeds.is_empty(),
        "the grid no longer exercises the special cases"
    );
    let cases = suite.expand();
    let want = expected_case_count(&suite);
    assert_eq!(cases.len(), want);
    // For the shipped grid: 6 downdrafts x 3 radii x (1 + 2 x 2) x (1 + 3).
    assert_eq!(want, 6 * 3 * 5 * 4);
    let ids: HashSet<&str> = cases.iter().map(|c| c.id.as_str()).collect();
    assert_eq!(ids.len(), cases.len(), "duplicate ids");
    // Every grid point appears with the right multiplicity.
    let mut points = HashSet::new();
    for c in &cases {
        let o = &c.overrides;
        assert_eq!(c.base, suite.base);
        if o.lateral_offset_m == Some(0.0) {
            assert_eq!(o.crossing, Some(Crossing::Centre), "{}", c.id);
        } else {
            assert!(
                matches!(o.crossing, Some(Crossing::Left | Crossing::Right)),
                "{}",
                c.id
            );
        }
        let turbulent = o.turbulence_w20_kt.unwrap() > 0.0;
        assert_eq!(o.turbulence_seed.is_some(), turbulent, "{}", c.id);
        let key = format!(
            "{:?}",
            (
                o.max_downdraft_mps,
                o.radius_m,
                o.lateral_offset_m,
                o.crossing,
                o.turbulence_w20_kt,
                o.turbulence_seed
            )
        );
        assert!(points.insert(key), "{}: a grid point twice", c.id);
    }
}

#[test]
fn suite_f_cases_resolve_to_their_overrides() {
    let (suite, _) = scenario::load_suite("F").unwrap();
    let cases = suite.expand();
    let base = scenario(&suite.base);
    let (r0, _) = ring(&base);
    // Resolving a case costs a trim and a ring scaling: all 360 take ~40 ms in release, so
    // every case is resolved, not a sample.
    let mut checked = 0;
    for c in &cases {
        let s =
            scenario::load_with(&c.base, &c.overrides).unwrap_or_else(|e| panic!("{}: {e}", c.id));
        let o = &c.overrides;
        let (rg, w) = ring(&s);
        let tag = |what: &str| format!("{}: {what}", c.id);
        assert_close(&tag("max downdraft"), w, o.max_downdraft_mps.unwrap(), 1e-3);
        assert_close(&tag("radius"), rg.ring_radius_m, o.radius_m.unwrap(), 1e-9);
        let k = o.radius_m.unwrap() / r0.ring_radius_m;
        assert_close(
            &tag("height scales with the radius"),
            rg.ring_height_m,
            r0.ring_height_m * k,
            1e-9,
        );
        assert_close(
            &tag("core scales with the radius"),
            rg.core.radius_m(),
            r0.core.radius_m() * k,
            1e-9,
        );
        let side = match o.crossing.unwrap() {
            Crossing::Right => -1.0,
            Crossing::Left => 1.0,
            Crossing::Centre => 0.0,
        };
        assert_close(
            &tag("axis east"),
            rg.axis_east_m,
            side * o.lateral_offset_m.unwrap(),
            1e-9,
        );
        match (o.turbulence_w20_kt.unwrap(), dryden(&s)) {
            (0.0, None) => {}
            (t, Some((w20, seed))) if t > 0.0 => {
                assert_close(&tag("W20"), w20, kt_to_mps(t), 1e-9);
                assert_eq!(Some(seed), o.turbulence_seed, "{}", c.id);
            }
            (t, d) => panic!("{}: turbulence {t} kt resolved to {d:?}", c.id),
        }
        checked += 1;
    }
    assert_eq!(checked, cases.len());
}

#[test]
fn radius_override_scales_height_and_core_alike() {
    let base = scenario("paper-nominal");
    let (r0, w0) = ring(&base);
    for radius in [300.0, 800.0, 1200.0] {
        let s = scenario_with(
            "paper-nominal",
            Overrides {
                radius_m: Some(radius),
                ..Default::default()
            },
        );
        let (r, w) = ring(&s);
        let k = radius / r0.ring_radius_m;
        assert_close("radius", r.ring_radius_m, radius, 1e-12);
        assert_close("height", r.ring_height_m, r0.ring_height_m * k, 1e-9);
        assert_close("core", r.core.radius_m(), r0.core.radius_m() * k, 1e-9);
        // The stated maximum downdraft is kept (the circulation is re-solved).
        assert_close("max downdraft kept", w, w0, 1e-3);
        assert!(
            (r.circulation_m2_per_s - r0.circulation_m2_per_s).abs() > 1.0,
            "Γ unchanged at R = {radius}"
        );
    }
}

#[test]
fn calm_has_no_wind() {
    let sc = scenario("calm");
    assert!(sc.wind.is_empty(), "calm: {:?}", sc.wind);
    let f = sc.wind_field(None);
    for p in [
        Vector3::new(-9540.0, 0.0, -500.0),
        Vector3::new(-8230.0, -300.0, -300.0),
        Vector3::new(0.0, 0.0, -10.0),
    ] {
        assert_eq!(f.wind_ned_mps(&p, 12.0), Vector3::zeros());
    }
    assert!(sc.randomize.is_none());
}

#[test]
fn turbulence_scenarios_add_moderate_dryden_to_the_paper_ring() {
    for (turb, plain) in [
        ("paper-nominal-turbulence", "paper-nominal"),
        ("paper-severe-turbulence", "paper-severe"),
    ] {
        let s = scenario(turb);
        let (w20, _) = dryden(&s).unwrap_or_else(|| panic!("{turb}: no Dryden component"));
        assert_close(&format!("{turb}: W20 (30 kt)"), w20, kt_to_mps(30.0), 1e-9);
        assert_close(
            &format!("{turb}: W20 (30 kt)"),
            w20,
            15.433_333_333_333,
            1e-9,
        );
        assert_eq!(
            s.wind
                .iter()
                .filter(|w| matches!(w, ResolvedWind::Dryden { .. }))
                .count(),
            1,
            "{turb}"
        );
        assert_eq!(
            ring(&s),
            ring(&scenario(plain)),
            "{turb}: the ring differs from {plain}'s"
        );
        // A turbulence override re-seeds and can remove it.
        let reseeded = scenario_with(
            turb,
            Overrides {
                turbulence_seed: Some(42),
                ..Default::default()
            },
        );
        assert_eq!(dryden(&reseeded).map(|d| d.1), Some(42));
        let removed = scenario_with(
            turb,
            Overrides {
                turbulence_w20_kt: Some(0.0),
                ..Default::default()
            },
        );
        assert!(
            dryden(&removed).is_none(),
            "{turb}: W20 = 0 kept the turbulence"
        );
    }
    for plain in ["paper-nominal", "paper-severe", "calm"] {
        assert!(dryden(&scenario(plain)).is_none(), "{plain} has turbulence");
    }
}
