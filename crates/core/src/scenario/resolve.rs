//! A parsed scenario file resolved into an SI [`Scenario`]: the aircraft (cached), the trim,
//! the winds placed in NED, the encounter, the checks naming file and field.

use super::*;

/// The parameters the two analytic downbursts (Oseguera–Bowles, Vicroy) share, checked once.
struct BurstShape {
    radius_m: f64,
    max_outflow_mps: f64,
    outflow_height_m: f64,
    max_downdraft_mps: Option<f64>,
    fade_start_m: f64,
    fade_width_m: f64,
}

impl BurstShape {
    /// Range checks naming `wind[i].key`.
    fn check(&self, path: &Path, i: usize) -> Result<(), ScenarioError> {
        let f = |k: &str| format!("wind[{i}].{k}");
        for (key, v) in [
            ("radius_m", self.radius_m),
            ("max_outflow_mps", self.max_outflow_mps),
            ("outflow_height_m", self.outflow_height_m),
            ("fade_width_m", self.fade_width_m),
        ] {
            check(path, &f(key), v, v > 0.0, "must be positive")?;
        }
        check(
            path,
            &f("fade_start_m"),
            self.fade_start_m,
            self.fade_start_m > self.outflow_height_m,
            "must be above outflow_height_m",
        )?;
        if let Some(w) = self.max_downdraft_mps {
            check(
                path,
                &f("max_downdraft_mps"),
                w,
                w > 0.0,
                "must be positive",
            )?;
        }
        Ok(())
    }

    fn fade(&self) -> AloftFade {
        AloftFade::new(self.fade_start_m, self.fade_width_m)
    }
}

/// Every `[randomize]` range must be sampleable: the scenario resolves at each end of each
/// range and with each listed choice (checked when a scenario is loaded as itself, not for
/// every drawn or suite variation).
///
/// # Errors
/// [`ScenarioError::Field`] naming `randomize.KEY` and the end that fails.
pub(super) fn check_sampleable(file: &ScenarioFile, path: &Path) -> Result<(), ScenarioError> {
    let Some(r) = &file.randomize else {
        return Ok(());
    };
    let mut trials: Vec<(&str, f64, Overrides)> = Vec::new();
    let mut push = |key: &'static str, range: &Option<[f64; 2]>, set: fn(&mut Overrides, f64)| {
        if let Some([a, b]) = *range {
            for v in [a, b] {
                let mut o = Overrides::default();
                set(&mut o, v);
                trials.push((key, v, o));
            }
        }
    };
    push("max_downdraft_mps", &r.max_downdraft_mps, |o, v| {
        o.max_downdraft_mps = Some(v)
    });
    push("radius_m", &r.radius_m, |o, v| o.radius_m = Some(v));
    push("lateral_offset_m", &r.lateral_offset_m, |o, v| {
        o.lateral_offset_m = Some(v)
    });
    push(
        "time_at_closest_approach_s",
        &r.time_at_closest_approach_s,
        |o, v| o.time_at_closest_approach_s = Some(v),
    );
    push("warning_height_ft", &r.warning_height_ft, |o, v| {
        o.warning_height_ft = Some(v)
    });
    push("turbulence_w20_kt", &r.turbulence_w20_kt, |o, v| {
        o.turbulence_w20_kt = Some(v)
    });
    for m in r.approach_mode.iter().flatten() {
        trials.push((
            "approach_mode",
            f64::NAN,
            Overrides {
                approach_mode: Some(*m),
                ..Default::default()
            },
        ));
    }
    for (key, v, o) in trials {
        let mut f = file.clone();
        f.apply(&o);
        if let Err(e) = resolve(f, path) {
            let at = if v.is_nan() {
                format!("{:?}", o.approach_mode.map(ApproachMode::as_str))
            } else {
                format!("{v}")
            };
            return Err(field_err(
                path,
                format!("randomize.{key}"),
                format!("cannot be sampled: at {at}: {e}"),
            ));
        }
    }
    Ok(())
}

fn load_aircraft(file: &ScenarioFile, path: &Path) -> Result<Aircraft, ScenarioError> {
    let wrap = |cause| ScenarioError::Aircraft {
        path: path.to_path_buf(),
        cause,
    };
    // Relative to the project root the scenario lives in, then the current directory, then
    // the embedded copy.
    let mut candidates = Vec::new();
    if let Some(root) = path.parent().and_then(Path::parent) {
        candidates.push(root.join(&file.aircraft));
    }
    candidates.push(PathBuf::from(&file.aircraft));
    let ac = if let Some(p) = candidates.iter().find(|p| p.is_file()) {
        let text = std::fs::read_to_string(p).map_err(|cause| {
            wrap(AircraftError::Io {
                path: p.clone(),
                cause,
            })
        })?;
        aircraft_cache::parse(&text, p, &file.profile).map_err(wrap)?
    } else if file.aircraft == B737_800_FILE {
        aircraft_cache::parse(
            crate::sim::aircraft::B737_800_TOML,
            Path::new(B737_800_FILE),
            &file.profile,
        )
        .map_err(wrap)?
    } else {
        return Err(field_err(
            path,
            "aircraft",
            format!("file `{}` not found", file.aircraft),
        ));
    };
    Ok(match file.mass_kg {
        Some(m) => {
            check(path, "mass_kg", m, m > 0.0, "must be positive")?;
            ac.with_mass(m)
        }
        None => ac,
    })
}

/// Resolve a parsed scenario (validate, trim, place the winds).
///
/// # Errors
/// Any [`ScenarioError`], naming the file and the field.
pub fn resolve(file: ScenarioFile, path: &Path) -> Result<Scenario, ScenarioError> {
    let loaded = load_aircraft(&file, path)?;
    let names = loaded.configuration_names().join(", ");
    let nominal_aircraft = loaded
        .clone()
        .with_configuration(&file.initial.configuration)
        .ok_or_else(|| {
            field_err(
                path,
                "initial.configuration",
                format!(
                    "`{}`: the aircraft file `{}` has no field `configurations.{}` (its configurations: {names})",
                    file.initial.configuration, file.aircraft, file.initial.configuration
                ),
            )
        })?;
    // `[model]` applied to the configured aircraft; the airspeed keeps its multiple
    // of V_ref.
    let (aircraft, initial) = uncertainty::apply_model(&file, path, nominal_aircraft.clone())?;
    uncertainty::check_sensors(&file, path)?;
    check(
        path,
        "duration_s",
        file.duration_s,
        file.duration_s > 0.0 && file.duration_s <= 3600.0,
        "must be in (0, 3600] s",
    )?;
    let ini = &initial;
    for (k, v) in [
        ("initial.heading_deg", ini.heading_deg),
        ("initial.east_m", ini.east_m),
        ("initial.north_m", ini.north_m.unwrap_or(0.0)),
    ] {
        check(path, k, v, true, "must be finite")?;
    }
    check(
        path,
        "initial.field_elevation_m",
        ini.field_elevation_m,
        (-400.0..=4500.0).contains(&ini.field_elevation_m),
        "must be within -400..4500 m (the ISA troposphere model)",
    )?;
    let plan_file = file.approach.clone().unwrap_or_default();
    let has_plan = file.approach.is_some() || file.runway.is_some();
    let phase = plan_file.phase;
    let rf = file.runway.clone().unwrap_or_default();
    for (k, v) in [
        ("runway.threshold_north_m", rf.threshold_north_m),
        ("runway.threshold_east_m", rf.threshold_east_m),
        ("runway.heading_deg", rf.heading_deg.unwrap_or(0.0)),
    ] {
        check(path, k, v, true, "must be finite")?;
    }
    check(
        path,
        "runway.glideslope_deg",
        rf.glideslope_deg,
        rf.glideslope_deg >= 2.0 && rf.glideslope_deg <= 6.0,
        "must be in [2, 6] deg",
    )?;
    check(
        path,
        "runway.threshold_crossing_height_m",
        rf.threshold_crossing_height_m,
        (0.0..=40.0).contains(&rf.threshold_crossing_height_m),
        "must be in [0, 40] m",
    )?;
    check(
        path,
        "runway.length_m",
        rf.length_m,
        rf.length_m >= 500.0 && rf.length_m <= 6000.0,
        "must be in [500, 6000] m",
    )?;
    let runway = Runway {
        threshold_ne_m: [rf.threshold_north_m, rf.threshold_east_m],
        heading_rad: rf.heading_deg.unwrap_or(ini.heading_deg).to_radians(),
        glideslope_rad: rf.glideslope_deg.to_radians(),
        threshold_crossing_height_m: rf.threshold_crossing_height_m,
        length_m: rf.length_m,
    };
    if has_plan {
        let dpsi = crate::frames::wrap_pi(ini.heading_deg.to_radians() - runway.heading_rad);
        if dpsi.abs() > std::f64::consts::FRAC_PI_2 {
            return Err(field_err(
                path,
                "runway.heading_deg",
                format!(
                    "{:.1} deg: the aircraft (heading {:.1} deg) flies away from the runway direction; the runway is behind it",
                    runway.heading_rad.to_degrees(),
                    ini.heading_deg
                ),
            ));
        }
    }
    let speeds = approach::reference_speeds(&aircraft);
    let target_eas_mps = match plan_file.speed_eas_mps {
        Some(v) => {
            check(
                path,
                "approach.speed_eas_mps",
                v,
                v > speeds.v_sr_mps && v < 200.0,
                "must be above the 1-g stall speed and below 200 m/s",
            )?;
            v
        }
        None => match phase {
            Phase::Approach => speeds.v_app_mps,
            Phase::Takeoff => speeds.v_climb_mps,
        },
    };
    let go_around = {
        let f = |k: &str| format!("approach.{k}");
        let at_height_m = match plan_file.go_around_height_ft {
            Some(h) => {
                check(
                    path,
                    &f("go_around_height_ft"),
                    h,
                    (10.0..=5000.0).contains(&h) && phase == Phase::Approach,
                    "must be in [10, 5000] ft, on an approach (approach.phase = \"approach\")",
                )?;
                Some(crate::units::ft_to_m(h))
            }
            None => None,
        };
        let altitude_m = match plan_file.go_around_altitude_ft {
            Some(h) => {
                check(
                    path,
                    &f("go_around_altitude_ft"),
                    h,
                    (400.0..=10000.0).contains(&h),
                    "must be in [400, 10000] ft",
                )?;
                crate::units::ft_to_m(h)
            }
            None => approach::DEFAULT_GO_AROUND_ALTITUDE_M,
        };
        if let Some(a) = at_height_m
            && a >= altitude_m
        {
            return Err(field_err(
                path,
                "approach.go_around_height_ft",
                format!(
                    "{:.0} ft: the go-around must start below its level-off height approach.go_around_altitude_ft ({:.0} ft)",
                    crate::units::m_to_ft(a),
                    crate::units::m_to_ft(altitude_m)
                ),
            ));
        }
        approach::GoAroundPlan {
            at_height_m,
            altitude_m,
        }
    };
    let turn = resolve_turn(path, &plan_file, runway.heading_rad)?;
    let mut approach_plan = ApproachPlan {
        mode: plan_file.mode,
        phase,
        runway,
        target_eas_mps,
        speeds,
        go_around,
        turn,
        takeoff_run: None,
    };
    if phase == Phase::Takeoff && ini.flight_path_angle_deg.is_some_and(|g| g < 0.0) {
        return Err(field_err(
            path,
            "initial.flight_path_angle_deg",
            "must not be negative on take-off (approach.phase = \"takeoff\")",
        ));
    }
    let runway_start = file.initial.start == super::file::Start::Runway;
    let takeoff_run = takeoff_run(&file, path, &loaded, &aircraft, &approach_plan, has_plan)?;
    approach_plan.takeoff_run = takeoff_run;
    let warning_height_m = match (ini.height_m, file.encounter.warning_height_ft) {
        (Some(_), Some(_)) => {
            return Err(field_err(
                path,
                "encounter.warning_height_ft",
                "give either initial.height_m or encounter.warning_height_ft, not both",
            ));
        }
        (None, None) if runway_start => None,
        (None, None) => {
            return Err(field_err(
                path,
                "initial.height_m",
                "missing: give initial.height_m or encounter.warning_height_ft",
            ));
        }
        (_, Some(ft)) => {
            check(
                path,
                "encounter.warning_height_ft",
                ft,
                (50.0..=5000.0).contains(&ft),
                "must be in [50, 5000] ft",
            )?;
            Some(crate::units::ft_to_m(ft))
        }
        (Some(_), None) => None,
    };
    let stab = ini.stabilizer_units.unwrap_or(aircraft.stabilizer.units);
    check(
        path,
        "initial.stabilizer_units",
        stab,
        stab >= aircraft.stabilizer.min_units && stab <= aircraft.stabilizer.max_units,
        "outside the stabiliser range",
    )?;
    let trim_err = |cause| ScenarioError::Trim {
        path: path.to_path_buf(),
        cause,
    };
    // Height, airspeed and path angle depend on each other when the warning height places the
    // start (the path descends or climbs to it) and the speed is an EAS: a few fixed-point
    // passes (each changes the height by a fraction of a metre).
    let tas_of = |h: f64| -> Option<f64> {
        ini.airspeed_mps.or_else(|| {
            has_plan.then(|| {
                let atm = crate::sim::atmosphere::isa(h + ini.field_elevation_m);
                target_eas_mps / atm.sigma().sqrt()
            })
        })
    };
    // A runway start keeps the airborne climb trim at the screen height as the autopilot's
    // reference (its gains and trim); the aircraft itself starts on its gear.
    let mut h0 = ini
        .height_m
        .or(warning_height_m)
        .unwrap_or(if runway_start {
            approach::TAKEOFF_SCREEN_HEIGHT_M
        } else {
            0.0
        });
    let mut trim = None;
    for _pass in 0..if warning_height_m.is_some() { 3 } else { 1 } {
        check(
            path,
            if warning_height_m.is_some() {
                "encounter.warning_height_ft"
            } else {
                "initial.height_m"
            },
            h0,
            h0 > 0.0,
            if warning_height_m.is_some() {
                "puts the start at or below the ground (a take-off warning this low needs an earlier warning_time_s)"
            } else {
                "must be positive (above the runway)"
            },
        )?;
        let v = tas_of(h0).ok_or_else(|| {
            field_err(
                path,
                "initial.airspeed_mps",
                "missing (needed without a [runway] or [approach])",
            )
        })?;
        check(
            path,
            "initial.airspeed_mps",
            v,
            v > 20.0 && v < 200.0,
            "must be in (20, 200) m/s",
        )?;
        let cond = |gamma_rad: f64| TrimCondition {
            airspeed_mps: v,
            flight_path_angle_rad: gamma_rad,
            height_m: h0,
            field_elevation_m: ini.field_elevation_m,
            stabilizer_units: stab,
            unknown: TrimUnknown::Elevator,
        };
        let t = match (ini.flight_path_angle_deg, phase, has_plan) {
            (Some(g), _, _) => {
                check(
                    path,
                    "initial.flight_path_angle_deg",
                    g,
                    g.abs() < 20.0,
                    "must be within ±20 deg",
                )?;
                trim::trim(&aircraft, &cond(g.to_radians())).map_err(trim_err)?
            }
            (None, Phase::Approach, true) => {
                trim::trim(&aircraft, &cond(-runway.glideslope_rad)).map_err(trim_err)?
            }
            (None, Phase::Takeoff, _) => climb_trim(&aircraft, &cond(0.0)).map_err(trim_err)?,
            (None, Phase::Approach, false) => {
                return Err(field_err(
                    path,
                    "initial.flight_path_angle_deg",
                    "missing (needed without a [runway] or [approach])",
                ));
            }
        };
        if let Some(hw) = warning_height_m {
            h0 = hw - v * t.flight_path_angle_rad.sin() * file.encounter.warning_time_s;
        }
        trim = Some(t);
    }
    let trim = trim.expect("at least one pass");
    check(
        path,
        "outcome.crash_height_m",
        file.outcome.crash_height_m,
        file.outcome.crash_height_m >= 0.0 && file.outcome.crash_height_m < h0,
        "must be in [0, initial.height_m)",
    )?;
    let s = &file.sim;
    check(
        path,
        "sim.physics_hz",
        s.physics_hz,
        s.physics_hz >= 10.0 && s.physics_hz <= 10_000.0,
        "must be in [10, 10000] Hz",
    )?;
    check(
        path,
        "sim.control_hz",
        s.control_hz,
        s.control_hz > 0.0 && s.control_hz <= s.physics_hz,
        "must be in (0, physics_hz]",
    )?;
    let ratio = s.physics_hz / s.control_hz;
    if (ratio - ratio.round()).abs() > 1e-9 {
        return Err(field_err(
            path,
            "sim.control_hz",
            format!("physics_hz / control_hz = {ratio} must be an integer"),
        ));
    }
    let gamma = trim.flight_path_angle_rad;
    let heading = ini.heading_deg.to_radians();
    let (north0, east0) = match (ini.north_m, has_plan, phase) {
        (Some(n), _, _) => (n, ini.east_m),
        (None, false, _) => {
            // Default start: on the extended approach path through the threshold, behind it
            // along the heading.
            let back_m = if gamma < -1e-6 {
                h0 / gamma.abs().tan()
            } else {
                0.0
            };
            (-back_m * heading.cos(), ini.east_m - back_m * heading.sin())
        }
        (None, true, Phase::Approach) => {
            let p = runway.point_ned_m(runway.along_at_glidepath_height_m(h0));
            (p.x, p.y + ini.east_m)
        }
        (None, true, Phase::Takeoff) => {
            let along =
                runway.length_m + (h0 - approach::TAKEOFF_SCREEN_HEIGHT_M) / gamma.max(1e-3).tan();
            let p = runway.point_ned_m(along);
            (p.x, p.y + ini.east_m)
        }
    };
    let p0 = match &approach_plan.takeoff_run {
        Some(run) => {
            let p = runway.point_ned_m(run.start_along_m);
            Vector3::new(p.x, p.y, -crate::sim::gear::CG_HEIGHT_STATIC_M)
        }
        None => Vector3::new(north0, east0, -h0),
    };
    if has_plan && phase == Phase::Approach {
        check_approach_start(path, &runway, &p0, gamma, approach_plan.mode)?;
    }

    let e = &file.encounter;
    check(
        path,
        "encounter.time_at_closest_approach_s",
        e.time_at_closest_approach_s,
        e.time_at_closest_approach_s >= 0.0,
        "must be non-negative",
    )?;
    check(
        path,
        "encounter.lateral_offset_m",
        e.lateral_offset_m,
        e.lateral_offset_m >= 0.0,
        "must be non-negative (the side is `crossing`)",
    )?;
    check(
        path,
        "encounter.window_end_s",
        e.window_end_s,
        e.window_end_s >= e.window_start_s,
        "must not precede window_start_s",
    )?;
    check(
        path,
        "encounter.warning_time_s",
        e.warning_time_s,
        e.warning_time_s >= 0.0,
        "must be non-negative",
    )?;
    let track = Vector3::new(heading.cos(), heading.sin(), 0.0);
    let right = Vector3::new(-heading.sin(), heading.cos(), 0.0);
    let ground_speed = trim.airspeed_mps * gamma.cos();
    let nominal = p0
        + track * (ground_speed * e.time_at_closest_approach_s)
        + Vector3::new(
            0.0,
            0.0,
            -trim.airspeed_mps * gamma.sin() * e.time_at_closest_approach_s,
        );
    let side = match e.crossing {
        Crossing::Right => -1.0,
        Crossing::Left => 1.0,
        Crossing::Centre => 0.0,
    };
    let axis = nominal + right * (side * e.lateral_offset_m);
    let encounter = Encounter {
        nominal_point_ned_m: [nominal.x, nominal.y, nominal.z],
        axis_ne_m: [axis.x, axis.y],
        time_at_closest_approach_s: e.time_at_closest_approach_s,
        crossing: e.crossing,
        lateral_offset_m: e.lateral_offset_m,
        window_s: [e.window_start_s, e.window_end_s],
        warning_time_s: e.warning_time_s,
    };
    let place = |i: usize, pl: &PlacementFile| -> Result<(f64, f64), ScenarioError> {
        match (pl.north_m, pl.east_m) {
            (Some(n), Some(e)) if n.is_finite() && e.is_finite() => Ok((n, e)),
            (Some(_), Some(_)) => Err(field_err(
                path,
                format!("wind[{i}].placement"),
                "north_m and east_m must be finite",
            )),
            (None, None)
                if !(pl.along_track_offset_m.is_finite() && pl.right_offset_m.is_finite()) =>
            {
                Err(field_err(
                    path,
                    format!("wind[{i}].placement"),
                    "offsets must be finite",
                ))
            }
            (None, None) => {
                let p = axis + track * pl.along_track_offset_m + right * pl.right_offset_m;
                Ok((p.x, p.y))
            }
            _ => Err(field_err(
                path,
                format!("wind[{i}].placement"),
                "give both north_m and east_m, or neither",
            )),
        }
    };
    let mut wind = Vec::new();
    for (i, w) in file.wind.iter().enumerate() {
        let f = |k: &str| format!("wind[{i}].{k}");
        wind.push(match w {
            WindFile::VortexRing {
                radius_m,
                height_m,
                core_radius_m,
                max_downdraft_mps,
                circulation_m2ps,
                kernel,
                ground_image,
                placement,
            } => {
                check(
                    path,
                    &f("radius_m"),
                    *radius_m,
                    *radius_m > 0.0,
                    "must be positive",
                )?;
                check(
                    path,
                    &f("height_m"),
                    *height_m,
                    *height_m > 0.0,
                    "must be positive",
                )?;
                check(
                    path,
                    &f("core_radius_m"),
                    *core_radius_m,
                    *core_radius_m >= 0.0 && *core_radius_m < *radius_m,
                    "must be in [0, radius_m)",
                )?;
                let core = if *core_radius_m > 0.0 {
                    Core::PsiRankine {
                        radius_m: *core_radius_m,
                    }
                } else {
                    Core::None
                };
                let (n, e) = place(i, placement)?;
                let mut ring = VortexRing::new(*radius_m, *height_m, 1.0, *kernel, core)
                    .with_ground_image(*ground_image)
                    .at(n, e);
                match (max_downdraft_mps, circulation_m2ps) {
                    (Some(w), None) => {
                        check(
                            path,
                            &f("max_downdraft_mps"),
                            *w,
                            *w > 0.0,
                            "must be positive",
                        )?;
                        ring.scale_to_max_downdraft(*w).map_err(|er| {
                            field_err(path, f("max_downdraft_mps"), er.to_string())
                        })?;
                    }
                    (None, Some(g)) => {
                        check(path, &f("circulation_m2ps"), *g, true, "must be finite")?;
                        ring.circulation_m2_per_s = *g;
                    }
                    _ => {
                        return Err(field_err(
                            path,
                            f("max_downdraft_mps"),
                            "give exactly one of max_downdraft_mps and circulation_m2ps",
                        ));
                    }
                }
                let (wmax, zmax) = ring.axis_max_downdraft();
                ResolvedWind::VortexRing {
                    ring,
                    max_axis_downdraft_mps: wmax,
                    max_axis_downdraft_height_m: zmax,
                }
            }
            WindFile::OsegueraBowles {
                radius_m,
                max_outflow_mps,
                outflow_height_m,
                max_downdraft_mps,
                fade_start_m,
                fade_width_m,
                placement,
            } => {
                let shape = BurstShape {
                    radius_m: *radius_m,
                    max_outflow_mps: *max_outflow_mps,
                    outflow_height_m: *outflow_height_m,
                    max_downdraft_mps: *max_downdraft_mps,
                    fade_start_m: *fade_start_m,
                    fade_width_m: *fade_width_m,
                };
                shape.check(path, i)?;
                let (n, e) = place(i, placement)?;
                let mut model = OsegueraBowles::from_peak_outflow(
                    *max_outflow_mps,
                    *radius_m,
                    *outflow_height_m,
                )
                .with_axis(n, e)
                .with_fade(Some(shape.fade()));
                if let Some(w) = max_downdraft_mps {
                    model = model.with_max_downdraft_below_fade(*w);
                }
                ResolvedWind::OsegueraBowles { model }
            }
            WindFile::Vicroy {
                radius_m,
                max_outflow_mps,
                outflow_height_m,
                shape_alpha,
                max_downdraft_mps,
                fade_start_m,
                fade_width_m,
                placement,
            } => {
                let shape = BurstShape {
                    radius_m: *radius_m,
                    max_outflow_mps: *max_outflow_mps,
                    outflow_height_m: *outflow_height_m,
                    max_downdraft_mps: *max_downdraft_mps,
                    fade_start_m: *fade_start_m,
                    fade_width_m: *fade_width_m,
                };
                shape.check(path, i)?;
                check(
                    path,
                    &f("shape_alpha"),
                    *shape_alpha,
                    *shape_alpha >= 1.0,
                    "must be at least 1 (below 1 the field gradient is infinite on the axis)",
                )?;
                let (n, e) = place(i, placement)?;
                let mut model = Vicroy::from_peak_outflow(
                    *max_outflow_mps,
                    *radius_m,
                    *outflow_height_m,
                    *shape_alpha,
                )
                .with_axis(n, e)
                .with_fade(Some(shape.fade()));
                if let Some(w) = max_downdraft_mps {
                    model = model.with_max_downdraft_below_fade(*w);
                }
                ResolvedWind::Vicroy { model }
            }
            WindFile::Dryden { w20_kt, seed } => {
                check(
                    path,
                    &f("w20_kt"),
                    *w20_kt,
                    *w20_kt >= 0.0 && *w20_kt <= 100.0,
                    "must be in [0, 100] kt",
                )?;
                ResolvedWind::Dryden {
                    w20_mps: crate::units::kt_to_mps(*w20_kt),
                    seed: *seed,
                }
            }
            WindFile::Steady { w20_kt, from_deg } => {
                check(
                    path,
                    &f("w20_kt"),
                    *w20_kt,
                    *w20_kt >= 0.0 && *w20_kt <= 100.0,
                    "must be in [0, 100] kt",
                )?;
                check(path, &f("from_deg"), *from_deg, true, "must be finite")?;
                ResolvedWind::Steady {
                    model: LogProfileWind::category_c(*w20_kt, *from_deg),
                }
            }
        });
    }
    if let Some(r) = &file.randomize {
        let pair = |k: &str, v: &Option<[f64; 2]>, min_ok: f64| -> Result<(), ScenarioError> {
            if let Some([a, b]) = v
                && !(a.is_finite() && b.is_finite() && a <= b && *a >= min_ok)
            {
                return Err(field_err(
                    path,
                    format!("randomize.{k}"),
                    format!("[{a}, {b}] must be an ordered range with min ≥ {min_ok}"),
                ));
            }
            Ok(())
        };
        pair("max_downdraft_mps", &r.max_downdraft_mps, 0.0)?;
        pair("radius_m", &r.radius_m, 1.0)?;
        pair("lateral_offset_m", &r.lateral_offset_m, 0.0)?;
        pair(
            "time_at_closest_approach_s",
            &r.time_at_closest_approach_s,
            0.0,
        )?;
        if matches!(&r.crossing, Some(v) if v.is_empty()) {
            return Err(field_err(path, "randomize.crossing", "must not be empty"));
        }
        pair("warning_height_ft", &r.warning_height_ft, 50.0)?;
        pair("turbulence_w20_kt", &r.turbulence_w20_kt, 0.0)?;
        if matches!(&r.approach_mode, Some(v) if v.is_empty()) {
            return Err(field_err(
                path,
                "randomize.approach_mode",
                "must not be empty",
            ));
        }
        uncertainty::check_randomize(&file, r, path, &nominal_aircraft)?;
    }
    file.detector
        .validate(1.0 / s.control_hz)
        .map_err(|e| field_err(path, format!("detector.{}", e.field), e.reason))?;
    let rules = OutcomeRules {
        crash_height_m: file.outcome.crash_height_m,
        stall_alpha_rad: file
            .outcome
            .stall_alpha_deg
            .map(f64::to_radians)
            .unwrap_or(aircraft.profile.stall_alpha_rad),
        terminate_on_stall: file.outcome.terminate_on_stall,
        landing: landing_rule(&file, path, &approach_plan)?,
    };
    check(
        path,
        "outcome.stall_alpha_deg",
        rules.stall_alpha_rad.to_degrees(),
        rules.stall_alpha_rad > 0.0 && rules.stall_alpha_rad < 0.7,
        "must be in (0, 40) deg",
    )?;
    let mut sim = SimConfig::for_aircraft(&aircraft);
    sim.dt_s = 1.0 / s.physics_hz;
    sim.form = s.eom_form;
    sim.field_elevation_m = ini.field_elevation_m;
    sim.rules = rules;
    Ok(Scenario {
        name: file.name.clone(),
        description: file.description.clone(),
        source: path.display().to_string(),
        aircraft_file: file.aircraft.clone(),
        aircraft,
        duration_s: file.duration_s,
        sim,
        control_period_s: 1.0 / s.control_hz,
        initial: Initial {
            position_ned_m: [p0.x, p0.y, p0.z],
            heading_rad: heading,
            trim,
        },
        approach: approach_plan,
        encounter,
        wind,
        randomize: file.randomize.clone(),
        detector: file.detector,
        file,
    })
}

/// The landing rule of an approach flown by an approach mode (`[outcome] landing`, default on
/// there and off elsewhere).
fn landing_rule(
    file: &ScenarioFile,
    path: &Path,
    plan: &ApproachPlan,
) -> Result<Option<crate::sim::LandingRule>, ScenarioError> {
    let can_land = plan.phase == approach::Phase::Approach && plan.mode != ApproachMode::TrimHeld;
    match file.outcome.landing {
        Some(true) if !can_land => Err(field_err(
            path,
            "outcome.landing",
            "needs an approach flown by an approach mode (approach.phase = \"approach\", approach.mode = \"autopilot\" or \"pilot\")",
        )),
        Some(false) => Ok(None),
        _ if !can_land => Ok(None),
        _ => {
            let r = &plan.runway;
            Ok(Some(crate::sim::LandingRule::b737_800(
                r.threshold_ne_m,
                r.heading_rad,
                r.length_m,
            )))
        }
    }
}

/// The steady climb with the throttle at its maximum (take-off thrust) at `cond`'s airspeed and
/// height: the path angle solved by a secant on the trim throttle (the trim reports the throttle
/// it needs even beyond the lever's range).
fn climb_trim(ac: &Aircraft, cond: &TrimCondition) -> Result<TrimResult, TrimError> {
    let max = ac.profile.throttle_max;
    let throttle_at = |g: f64| -> Result<(f64, Option<TrimResult>), TrimError> {
        let c = TrimCondition {
            flight_path_angle_rad: g,
            ..*cond
        };
        match trim::trim(ac, &c) {
            Ok(t) => Ok((t.throttle, Some(t))),
            Err(TrimError::OutOfRange {
                what: "throttle",
                value,
                ..
            }) => Ok((value, None)),
            Err(e) => Err(e),
        }
    };
    let (mut g0, mut g1) = (0.0, 0.1);
    let (mut f0, _) = throttle_at(g0)?;
    f0 -= max;
    for _ in 0..30 {
        let (f1, t1) = throttle_at(g1)?;
        let f1 = f1 - max;
        if f1.abs() < 1e-10
            && let Some(t) = t1
        {
            return Ok(t);
        }
        let g2 = if (f1 - f0).abs() > 1e-15 {
            g1 - f1 * (g1 - g0) / (f1 - f0)
        } else {
            g1
        };
        (g0, f0, g1) = (g1, f1, g2.clamp(-0.3, 0.5));
    }
    // The lever at its stop: a final trim at the converged angle just inside the range.
    let c = TrimCondition {
        flight_path_angle_rad: g1 - 1e-9,
        ..*cond
    };
    trim::trim(ac, &c)
}

/// An approach start the autopilot can fly: the glidepath must be intercepted before the
/// threshold (ILS glideslope coverage: 0.45 to 1.75 times the glideslope angle, ICAO Annex 10).
fn check_approach_start(
    path: &Path,
    runway: &Runway,
    p0: &Vector3<f64>,
    gamma_rad: f64,
    mode: ApproachMode,
) -> Result<(), ScenarioError> {
    let along = runway.along_m(p0);
    if along >= 0.0 {
        return Err(field_err(
            path,
            "initial.north_m",
            format!(
                "the start is {along:.0} m past the runway threshold: the runway is behind the aircraft"
            ),
        ));
    }
    if mode == ApproachMode::TrimHeld {
        return Ok(());
    }
    let h0 = -p0.z;
    let e0 = h0 - runway.glidepath_height_m(along);
    // Height error along the nominal path: e(x) = e0 + (x − x0)(tan γ + tan γ_gs).
    let slope = gamma_rad.tan() + runway.glideslope_rad.tan();
    let elevation = h0.atan2(runway.gpip_along_m() - along);
    let covered =
        (0.45 * runway.glideslope_rad..=1.75 * runway.glideslope_rad).contains(&elevation);
    let intercept_along = if e0.abs() < 1.0 {
        Some(along)
    } else if slope.abs() > 1e-9 {
        Some(along - e0 / slope).filter(|&x| x >= along && x < 0.0)
    } else {
        None
    };
    if !covered && intercept_along.is_none() {
        return Err(field_err(
            path,
            "initial.height_m",
            format!(
                "the glideslope is never intercepted: the start is {e0:.0} m {} the glidepath, outside the ILS coverage ({:.2} deg seen from the glidepath origin; coverage {:.2}..{:.2} deg), and the nominal path does not meet the glidepath before the threshold",
                if e0 > 0.0 { "above" } else { "below" },
                elevation.to_degrees(),
                0.45 * runway.glideslope_rad.to_degrees(),
                1.75 * runway.glideslope_rad.to_degrees()
            ),
        ));
    }
    Ok(())
}

/// The `[approach]` turn keys: `turn_heading_deg` in [−180, 180] deg, not within 1° of 0 (the
/// sign is the direction), exactly one of `turn_at_s` (≥ 0 s) and `turn_at_height_ft`
/// ([20, 5000] ft), `turn_bank_limit_deg` in [5, 35] deg; no timing or bank key without a turn.
fn resolve_turn(
    path: &Path,
    plan_file: &ApproachFile,
    runway_heading_rad: f64,
) -> Result<Option<approach::TurnPlan>, ScenarioError> {
    let Some(change_deg) = plan_file.turn_heading_deg else {
        for (key, set) in [
            ("turn_at_s", plan_file.turn_at_s.is_some()),
            ("turn_at_height_ft", plan_file.turn_at_height_ft.is_some()),
            (
                "turn_bank_limit_deg",
                plan_file.turn_bank_limit_deg.is_some(),
            ),
        ] {
            if set {
                return Err(field_err(
                    path,
                    format!("approach.{key}"),
                    "is set without approach.turn_heading_deg (the heading change the turn flies)",
                ));
            }
        }
        return Ok(None);
    };
    check(
        path,
        "approach.turn_heading_deg",
        change_deg,
        (-180.0..=180.0).contains(&change_deg) && change_deg.abs() >= 1.0,
        "must be in [-180, 180] deg (relative to the runway heading, positive right) and at least 1 deg from 0",
    )?;
    let start = match (plan_file.turn_at_s, plan_file.turn_at_height_ft) {
        (Some(t), None) => {
            check(
                path,
                "approach.turn_at_s",
                t,
                t >= 0.0,
                "must be a time of the episode, >= 0 s",
            )?;
            approach::TurnStart::AtTime(t)
        }
        (None, Some(h)) => {
            check(
                path,
                "approach.turn_at_height_ft",
                h,
                (20.0..=5000.0).contains(&h),
                "must be in [20, 5000] ft",
            )?;
            approach::TurnStart::ClimbingThrough(crate::units::ft_to_m(h))
        }
        (Some(_), Some(_)) => {
            return Err(field_err(
                path,
                "approach.turn_at_height_ft",
                "and approach.turn_at_s are both set: the turn starts at one of them",
            ));
        }
        (None, None) => {
            return Err(field_err(
                path,
                "approach.turn_at_s",
                "(or approach.turn_at_height_ft) is needed: when the turn of approach.turn_heading_deg starts",
            ));
        }
    };
    let bank_limit_rad = match plan_file.turn_bank_limit_deg {
        Some(b) => {
            check(
                path,
                "approach.turn_bank_limit_deg",
                b,
                (5.0..=35.0).contains(&b),
                "must be in [5, 35] deg",
            )?;
            b.to_radians()
        }
        None => approach::DEFAULT_TURN_BANK_LIMIT_RAD,
    };
    let change_rad = change_deg.to_radians();
    Ok(Some(approach::TurnPlan {
        heading_rad: crate::frames::wrap_pi(runway_heading_rad + change_rad),
        change_rad,
        start,
        bank_limit_rad,
    }))
}

/// The take-off run of a runway start (`initial.start = "runway"`), its keys checked; `None`
/// for an airborne start, whose file must not give them.
fn takeoff_run(
    file: &ScenarioFile,
    path: &Path,
    loaded: &Aircraft,
    aircraft: &Aircraft,
    plan: &ApproachPlan,
    has_plan: bool,
) -> Result<Option<approach::TakeoffRun>, ScenarioError> {
    use super::file::Start;
    let ini = &file.initial;
    let accel_ft = file
        .approach
        .as_ref()
        .and_then(|a| a.acceleration_height_ft);
    if ini.start == Start::Airborne {
        for (k, v) in [
            ("initial.runway_start_along_m", ini.runway_start_along_m),
            ("initial.runway_start_speed_kt", ini.runway_start_speed_kt),
            ("approach.acceleration_height_ft", accel_ft),
        ] {
            if v.is_some() {
                return Err(field_err(
                    path,
                    k,
                    "only with a take-off from the runway (initial.start = \"runway\")",
                ));
            }
        }
        return Ok(None);
    }
    if plan.phase != Phase::Takeoff || !has_plan {
        return Err(field_err(
            path,
            "initial.start",
            "`runway` needs a take-off (approach.phase = \"takeoff\") and a [runway]",
        ));
    }
    if plan.mode != ApproachMode::Autopilot {
        return Err(field_err(
            path,
            "approach.mode",
            "a take-off from the runway is flown by the `autopilot` (the pilot model and `trim-held` fly no take-off run)",
        ));
    }
    if aircraft.configuration != crate::sim::configuration::RETRACTED
        || aircraft
            .clone()
            .with_configuration(crate::sim::configuration::CLEAN)
            .is_none()
    {
        return Err(field_err(
            path,
            "initial.configuration",
            "a take-off from the runway starts in `takeoff` (flaps 5) and needs the aircraft file's `configurations.clean` (flaps up)",
        ));
    }
    for (k, given) in [
        ("initial.height_m", ini.height_m.is_some()),
        ("initial.airspeed_mps", ini.airspeed_mps.is_some()),
        ("initial.north_m", ini.north_m.is_some()),
        (
            "initial.flight_path_angle_deg",
            ini.flight_path_angle_deg.is_some(),
        ),
        (
            "encounter.warning_height_ft",
            file.encounter.warning_height_ft.is_some(),
        ),
    ] {
        if given {
            return Err(field_err(
                path,
                k,
                "not with initial.start = \"runway\" (the start is on the runway: initial.runway_start_along_m, initial.runway_start_speed_kt)",
            ));
        }
    }
    if loaded.configuration != crate::sim::aircraft::LANDING {
        return Err(field_err(
            path,
            "aircraft",
            "the aircraft file's base must be the landing configuration (its V_ref sets the flap manoeuvre speeds)",
        ));
    }
    let v_ref_landing = approach::reference_speeds(loaded).v_ref_mps;
    let (v_r, v_climb, manoeuvre) = approach::TakeoffRun::speeds(plan.speeds.v2_mps, v_ref_landing);
    let length = plan.runway.length_m;
    let along = ini.runway_start_along_m.unwrap_or(1000.0);
    check(
        path,
        "initial.runway_start_along_m",
        along,
        along >= 0.0 && along <= length - 1000.0,
        &format!(
            "must be in [0, {:.0}] m (at least 1,000 m of the {length:.0} m runway ahead)",
            length - 1000.0
        ),
    )?;
    let kt = crate::units::kt_to_mps;
    let v_r_kt = crate::units::mps_to_kt(v_r);
    let speed_kt = ini
        .runway_start_speed_kt
        .unwrap_or(crate::units::mps_to_kt(v_r - kt(10.0)));
    check(
        path,
        "initial.runway_start_speed_kt",
        speed_kt,
        speed_kt >= 30.0 && speed_kt <= v_r_kt - 2.0,
        &format!(
            "must be in [30, {:.0}] kt (V_R {v_r_kt:.0} kt less 2 kt)",
            v_r_kt - 2.0
        ),
    )?;
    let accel = accel_ft.unwrap_or(crate::units::m_to_ft(
        approach::DEFAULT_ACCELERATION_HEIGHT_M,
    ));
    check(
        path,
        "approach.acceleration_height_ft",
        accel,
        (400.0..=3000.0).contains(&accel),
        "must be in [400, 3000] ft",
    )?;
    Ok(Some(approach::TakeoffRun {
        start_along_m: along,
        start_eas_mps: kt(speed_kt),
        v_r_mps: v_r,
        initial_climb_eas_mps: v_climb,
        acceleration_height_m: crate::units::ft_to_m(accel),
        manoeuvre_speeds_mps: manoeuvre,
    }))
}
