//! `simulate`, `scenario`, `wind`, `trim`, `miele`: flying and inspecting scenarios, the wind
//! field, trim and modes, the Miele benchmark.

use super::*;

#[derive(Args)]
pub(crate) struct SimulateArgs {
    /// Scenario name (embedded or scenarios/NAME.toml) or path.
    #[arg(long, default_value = "paper-severe")]
    scenario: String,
    /// Controller `NAME[:ARGS]`: hold, toga-pitch:DEG[:RATE_DEGPS], pid[:PITCH_DEG], procedure,
    /// pilot[:SEED], onnx:PATH (a policy file, under the run-time assurance monitor unless
    /// `--rta off`), onnx-bare:PATH, rta:SPEC, optimal[:EVALUATIONS].
    #[arg(
        long,
        visible_alias = "script",
        default_value = "procedure",
        conflicts_with = "controls"
    )]
    controller: String,
    /// Windshear warning: at the scenario's fixed time (the paper's 10 s) or from the detector.
    #[arg(long, value_enum, default_value_t = WarningArg::Fixed)]
    warning: WarningArg,
    /// Run-time assurance around a policy: `on` (default) or `off` (the bare policy).
    #[arg(long, value_enum, default_value_t = RtaArg::On)]
    rta: RtaArg,
    /// A control table CSV (`t_s,throttle,elevator_deg,rudder_deg,aileron_deg`, zero-order hold).
    #[arg(long)]
    controls: Option<PathBuf>,
    /// Fly one case of this suite (name or path) instead of `--scenario`: the run of a campaign
    /// again, with its trajectory (needs `--case`).
    #[arg(long, requires = "case", conflicts_with = "scenario")]
    suite: Option<String>,
    /// The case of `--suite`, as `metrics.csv` names it: a grid case, or `draw<SEED>_<PART>` of
    /// `evaluate --draws`; flown with the campaign's seed unless `--seed`.
    #[arg(long, requires = "suite")]
    case: Option<String>,
    /// Seed for the turbulence (default: the scenario's; with `--case`, the campaign's).
    #[arg(long)]
    seed: Option<u64>,
    /// Write the trajectory CSV here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a time-history figure (PNG or SVG by extension).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
pub(crate) enum ScenarioCommand {
    /// The fully resolved scenario in SI (winds with their NED geometry, trimmed initial state).
    Show {
        /// Scenario name or path.
        scenario: String,
        /// JSON output.
        #[arg(long)]
        json: bool,
    },
    /// List the embedded scenarios and suites.
    List,
    /// Expand a suite into its cases.
    Suite {
        /// Suite name or path.
        suite: String,
    },
}

#[derive(Args)]
pub(crate) struct WindArgs {
    /// Scenario name or path.
    #[arg(long, default_value = "paper-nominal")]
    scenario: String,
    /// Point `N,E,D` in metres (NED, origin on the runway threshold; D = −height, so at or
    /// above the ground D ≤ 0: `0,0,-100` is 100 m up).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "section")]
    at: Option<String>,
    /// Time, s (negative: before the scenario's start).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    t: f64,
    /// Ground-velocity `VN,VE,VD` (m/s) for the F-factor; default: the scenario's nominal
    /// approach velocity.
    #[arg(long, allow_hyphen_values = true)]
    velocity: Option<String>,
    /// JSON output.
    #[arg(long)]
    json: bool,
    /// Write a vertical cross-section through the burst axis along the approach track instead.
    #[arg(long)]
    section: bool,
    /// Section CSV output.
    #[arg(long, default_value = "wind-section.csv")]
    out: PathBuf,
    /// Section heatmap (PNG or SVG).
    #[arg(long, default_value = "wind-section.png")]
    plot: PathBuf,
    /// Section half-width along track, m (> 0).
    #[arg(long, default_value_t = 2000.0, allow_negative_numbers = true, value_parser = positive_m)]
    half_width_m: f64,
    /// Section top, m (> 0).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true, value_parser = positive_m)]
    top_m: f64,
    /// Grid spacing, m (> 0).
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true, value_parser = positive_m)]
    spacing_m: f64,
}

/// A length that must be finite and > 0 m (negative numbers reach it: clap's error then names
/// the option and says why, instead of taking `-20` for flags).
fn positive_m(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err("must be a finite length > 0 m".into()),
        Err(e) => Err(format!("not a number ({e})")),
    }
}

#[derive(Args)]
pub(crate) struct TrimArgs {
    /// Scenario name or path.
    #[arg(long, default_value = "paper-nominal")]
    scenario: String,
    /// JSON output.
    #[arg(long)]
    json: bool,
}

pub(crate) fn simulate(mut a: SimulateArgs) -> Result<ExitCode> {
    let sc = match (&a.suite, &a.case) {
        (Some(suite), Some(id)) => {
            let (case, sc) = shearguard::eval::campaign::find_case(suite, id)
                .with_context(|| format!("--suite {suite} --case {id}"))?;
            a.seed = a
                .seed
                .or(Some(shearguard::eval::campaign::run_seed(&case, 0)));
            // What a campaign row also depends on, said where it is not the campaign's own:
            // its warning mode (a detector campaign needs `--warning detector` here too) and,
            // for `--seeds-per-case` > 1, the row's `seed`.
            eprintln!(
                "{suite} case {id}: seed {} (metrics.csv `seed`; --seed for another run of the case), warning {} (--warning as the campaign's)",
                a.seed.unwrap_or_default(),
                a.warning
                    .to_possible_value()
                    .map_or(String::new(), |v| v.get_name().to_string())
            );
            sc
        }
        _ => load_scenario(&a.scenario)?,
    };
    a.controller = a.rta.apply(&a.controller);
    let mut controller: Box<dyn Controller> = match &a.controls {
        Some(p) => Box::new(ScriptedController::new(Script::Table(
            ControlTable::load(p)
                .with_context(|| format!("loading control table {}", p.display()))?,
        ))),
        None => build_controller(&a.controller, &sc)?,
    };
    if let Some(p) = &a.plot {
        check_figure_path(p)?;
    }
    let flight = episode::fly(&sc, controller.as_mut(), a.warning.into(), a.seed);
    let ep = &flight.episode;
    // The figure first: if it fails, nothing is written.
    if let Some(p) = &a.plot {
        let label = a
            .controls
            .as_ref()
            .map(|c| c.display().to_string())
            .unwrap_or(a.controller.clone());
        plot_atomic(p, |tmp| {
            plot_episode(tmp, &sc, ep, flight.warning_s, &label)
        })?;
    }
    if let Some(out) = &a.out {
        write_atomic_buffered(out, |w| run::write_csv(&ep.rows, w))?;
    }
    // The outcome's one name (`Outcome::label`, as in --json, metrics.csv and figure titles).
    let label = match ep.outcome {
        Outcome::Running => format!("{} (time limit reached)", ep.outcome.label()),
        Outcome::Diverged => format!("{} (numerical)", ep.outcome.label()),
        o => o.label().to_string(),
    };
    let m = &ep.metrics;
    let summary = serde_json::json!({
        "scenario": sc.name,
        "controls": a.controls.as_ref().map(|p| p.display().to_string()).unwrap_or(a.controller.clone()),
        "outcome": ep.outcome,
        "end_time_s": ep.end_time_s,
        "min_height_m": m.min_height_m,
        "min_airspeed_mps": m.min_airspeed_mps,
        "max_alpha_deg": m.max_alpha_rad.to_degrees(),
        "peak_abs_pitch_deg": m.peak_abs_pitch_rad.to_degrees(),
        "peak_abs_roll_deg": m.peak_abs_roll_rad.to_degrees(),
        "peak_abs_yaw_change_deg": m.peak_abs_yaw_change_rad.to_degrees(),
        "time_above_stick_shaker_s": m.time_above_shaker_s,
        "rta": flight.assurance,
        "peak_f_factor": ep.peak_f_factor,
        "peak_f_factor_1km": ep.peak_f_factor_1km,
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("scenario      {} ({})", sc.name, sc.source);
        println!(
            "controls      {}",
            summary["controls"].as_str().unwrap_or("")
        );
        println!("outcome       {label} at t = {:.1} s", ep.end_time_s);
        println!(
            "min height    {:.1} m ({:.0} ft)",
            m.min_height_m,
            shearguard::units::m_to_ft(m.min_height_m)
        );
        println!(
            "min airspeed  {:.1} m/s ({:.0} kt TAS)",
            m.min_airspeed_mps,
            shearguard::units::mps_to_kt(m.min_airspeed_mps)
        );
        println!(
            "max alpha     {:.2} deg (stall {:.1} deg, shaker {:.1} deg; {:.1} s above shaker)",
            m.max_alpha_rad.to_degrees(),
            sc.sim.rules.stall_alpha_rad.to_degrees(),
            sc.aircraft.stick_shaker_alpha_rad.to_degrees(),
            m.time_above_shaker_s
        );
        println!(
            "peak |pitch|  {:.1} deg, |roll| {:.1} deg, |heading change| {:.1} deg",
            m.peak_abs_pitch_rad.to_degrees(),
            m.peak_abs_roll_rad.to_degrees(),
            m.peak_abs_yaw_change_rad.to_degrees()
        );
        println!(
            "peak F-factor {:.3} instantaneous, {:.3} 1-km mean",
            ep.peak_f_factor, ep.peak_f_factor_1km
        );
        if let Some(r) = &flight.assurance {
            println!(
                "assurance     {} interventions, {:.1} s under the recovery function, {:.1} s α-limited, {:.1} s thrust raised",
                r.interventions, r.recovery_time_s, r.alpha_limited_time_s, r.thrust_raised_time_s
            );
        }
        if let Some(o) = &a.out {
            println!("trajectory    {}", o.display());
        }
        if let Some(p) = &a.plot {
            println!("figure        {}", p.display());
        }
    }
    // The outcome is a result, not an error: exit 0 whenever the simulation ran.
    Ok(ExitCode::SUCCESS)
}

/// Sea-level standard density, kg/m³ (EAS = √(2·q̄/ρ₀)).
const RHO0_KGPM3: f64 = 1.225;

/// The simulate figure: six panels over time, the encounter window shaded and labelled, the
/// warning marked, the stick-shaker and stall α on the angle panel.
fn episode_figure(
    sc: &Scenario,
    ep: &Episode,
    warning_s: Option<f64>,
    label: &str,
) -> plot::XyFigure {
    use plot::{LineStyle, XyPanel, XySeries};
    let t: Vec<f64> = ep.rows.iter().map(|r| r.snapshot.t_s).collect();
    let col = |f: &dyn Fn(&shearguard::sim::Snapshot) -> f64| {
        ep.rows.iter().map(|r| f(&r.snapshot)).collect::<Vec<f64>>()
    };
    let line = |name: &str, color: usize, y: Vec<f64>| XySeries {
        label: name.into(),
        x: t.clone(),
        y,
        color,
        ..Default::default()
    };
    let level = |name: String, color: usize, y: f64| XySeries {
        label: name,
        x: vec![
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(0.0),
        ],
        y: vec![y, y],
        color,
        style: LineStyle::Dashed,
        y_interval: None,
    };
    let panel = |y_label: &str, series: Vec<XySeries>| XyPanel {
        y_label: y_label.into(),
        series,
        legend: plot::LegendPosition::Outside,
        ..Default::default()
    };
    let shaker = sc.aircraft.stick_shaker_alpha_rad.to_degrees();
    let stall = sc.sim.rules.stall_alpha_rad.to_degrees();
    let panels = vec![
        panel(
            "airspeed (m/s)",
            vec![
                line("TAS (true)", 0, col(&|x| x.airspeed_mps)),
                line(
                    "EAS (equivalent)",
                    1,
                    col(&|x| (2.0 * x.qbar_pa / RHO0_KGPM3).sqrt()),
                ),
            ],
        ),
        panel("height (m)", vec![line("h", 0, col(&|x| x.height_m))]),
        panel(
            "angle (deg)",
            vec![
                line("pitch θ", 0, col(&|x| x.euler.pitch_rad.to_degrees())),
                line("α", 1, col(&|x| x.alpha_rad.to_degrees())),
                line("roll φ", 2, col(&|x| x.euler.roll_rad.to_degrees())),
                level(format!("stick shaker α {shaker:.1}°"), 4, shaker),
                level(format!("stall α {stall:.1}°"), 1, stall),
            ],
        ),
        panel(
            "wind (m/s, NED: + down)",
            vec![
                line("north", 0, col(&|x| x.wind_ned_mps.x)),
                line("east", 1, col(&|x| x.wind_ned_mps.y)),
                line("down", 2, col(&|x| x.wind_ned_mps.z)),
            ],
        ),
        panel(
            "throttle (-)",
            vec![
                line("lever", 0, col(&|x| x.actuators.throttle)),
                line("engine", 1, col(&|x| x.actuators.engine)),
            ],
        ),
        panel(
            "surface (deg)",
            vec![
                line(
                    "elevator (+ = TE down: nose down)",
                    0,
                    col(&|x| x.actuators.elevator_rad.to_degrees()),
                ),
                line("aileron", 1, col(&|x| x.actuators.aileron_rad.to_degrees())),
                line("rudder", 2, col(&|x| x.actuators.rudder_rad.to_degrees())),
            ],
        ),
    ];
    let [a, b] = sc.encounter.window_s;
    plot::XyFigure {
        title: format!("{} — {} — {}", sc.name, label, ep.outcome.label()),
        x_label: "t (s)".into(),
        panels,
        window: Some(plot::XWindow {
            range: sc.encounter.window_s,
            label: format!("the scenario's encounter window {a:.0}–{b:.0} s"),
        }),
        marks: warning_s
            .map(|w| plot::XMark {
                x: w,
                label: format!("windshear warning {w:.1} s"),
            })
            .into_iter()
            .collect(),
    }
}

fn plot_episode(
    path: &Path,
    sc: &Scenario,
    ep: &Episode,
    warning_s: Option<f64>,
    label: &str,
) -> Result<()> {
    plot::xy_figure(path, &episode_figure(sc, ep, warning_s, label)).map_err(anyhow::Error::from)
}

pub(crate) fn scenario_cmd(c: ScenarioCommand) -> Result<ExitCode> {
    match c {
        ScenarioCommand::Show { scenario, json } => {
            let sc = load_scenario(&scenario)?;
            let mut v = serde_json::to_value(&sc)?;
            if let Some(o) = v.as_object_mut() {
                o.remove("file");
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                let t = &sc.initial.trim;
                println!("{}: {}", sc.name, sc.description);
                println!(
                    "source: {}; aircraft {} (profile {})",
                    sc.source, sc.aircraft_file, sc.aircraft.profile.name
                );
                println!(
                    "initial: NED {:?} m, heading {:.1} deg, V {:.1} m/s, gamma {:.2} deg, alpha {:.2} deg, pitch {:.2} deg",
                    sc.initial.position_ned_m,
                    sc.initial.heading_rad.to_degrees(),
                    t.airspeed_mps,
                    t.flight_path_angle_rad.to_degrees(),
                    t.alpha_rad.to_degrees(),
                    t.pitch_rad.to_degrees()
                );
                println!(
                    "encounter: closest approach at {:.1} s, crossing {:?} at {:.0} m, axis at N {:.1} E {:.1}, window {:?} s, warning {:.1} s",
                    sc.encounter.time_at_closest_approach_s,
                    sc.encounter.crossing,
                    sc.encounter.lateral_offset_m,
                    sc.encounter.axis_ne_m[0],
                    sc.encounter.axis_ne_m[1],
                    sc.encounter.window_s,
                    sc.encounter.warning_time_s
                );
                let ap = &sc.approach;
                println!(
                    "approach: {} ({:?}), configuration {}, holds {:.1} m/s EAS; V_SR {:.1} kt, V_ref {:.1} kt, V_app {:.1} kt, V2 {:.1} kt (EAS); runway threshold N {:.0} E {:.0}, heading {:.1} deg, glideslope {:.2} deg, TCH {:.1} m",
                    ap.mode.as_str(),
                    ap.phase,
                    sc.aircraft.configuration,
                    ap.target_eas_mps,
                    shearguard::units::mps_to_kt(ap.speeds.v_sr_mps),
                    shearguard::units::mps_to_kt(ap.speeds.v_ref_mps),
                    shearguard::units::mps_to_kt(ap.speeds.v_app_mps),
                    shearguard::units::mps_to_kt(ap.speeds.v2_mps),
                    ap.runway.threshold_ne_m[0],
                    ap.runway.threshold_ne_m[1],
                    ap.runway.heading_rad.to_degrees(),
                    ap.runway.glideslope_rad.to_degrees(),
                    ap.runway.threshold_crossing_height_m
                );
                for (i, w) in sc.wind.iter().enumerate() {
                    println!("wind[{i}]: {}", serde_json::to_string(w)?);
                }
                println!("(use --json for every resolved field)");
            }
        }
        ScenarioCommand::List => {
            let mut lines = Vec::new();
            for (n, t) in scenario::EMBEDDED {
                let f = scenario::ScenarioFile::parse(t, Path::new(n))?;
                lines.push(format!(
                    "{n:26} {}",
                    f.description
                        .split_whitespace()
                        .collect::<Vec<_>>()
                        .join(" ")
                ));
            }
            let disk = scenario::suites_on_disk();
            for (n, t) in scenario::EMBEDDED_SUITES {
                if disk.iter().all(|(d, _)| d != n) {
                    lines.push(format!("suite {n:20} {}", suite_description(t)));
                }
            }
            for (n, p) in &disk {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                lines.push(format!(
                    "suite {n:20} {} ({})",
                    suite_description(&text),
                    p.display()
                ));
            }
            print_lines(lines)?;
        }
        ScenarioCommand::Suite { suite } => {
            let (s, path) =
                scenario::load_suite(&suite).with_context(|| format!("loading suite `{suite}`"))?;
            let cases = s.expand();
            let head = format!(
                "# suite {} ({}): {} cases over base `{}`",
                s.name,
                path.display(),
                cases.len(),
                s.base
            );
            print_lines(std::iter::once(head).chain(cases.into_iter().map(|c| c.id)))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The first sentence of a suite's `description`, on one line (empty when the text does not
/// parse: `scenario suite` reports the error).
fn suite_description(text: &str) -> String {
    let d = toml::from_str::<scenario::SuiteFile>(text)
        .map(|f| {
            f.description
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_default();
    // The first sentence: `scenario suite NAME` shows the cases.
    match d.find(". ") {
        Some(i) => d[..=i].to_string(),
        None => d,
    }
}

fn parse_vec3(s: &str, what: &str) -> Result<Vector3<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what}: `{s}` is not three comma-separated numbers"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("{what}: `{s}` must be three finite comma-separated numbers");
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

pub(crate) fn wind_cmd(a: WindArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let field = sc.wind_field(None);
    let gamma = sc.initial.trim.flight_path_angle_rad;
    let psi = sc.initial.heading_rad;
    let v_nom = sc.initial.trim.airspeed_mps;
    let v_ground = match &a.velocity {
        Some(s) => parse_vec3(s, "--velocity")?,
        None => Vector3::new(
            v_nom * gamma.cos() * psi.cos(),
            v_nom * gamma.cos() * psi.sin(),
            -v_nom * gamma.sin(),
        ),
    };
    if a.section {
        return wind_section(&a, &sc, &field, &v_ground);
    }
    let p = parse_vec3(a.at.as_deref().unwrap_or_default(), "--at")?;
    if p.z > 0.0 {
        bail!(
            "--at {}: D = {} m is below the ground (NED: D = −height; {},{},{} is {} m up)",
            a.at.as_deref().unwrap_or_default(),
            p.z,
            p.x,
            p.y,
            -p.z,
            p.z
        );
    }
    let w = field.wind_ned_mps(&p, a.t);
    let rate = field.wind_rate_along_path_ned_mps2(&p, &v_ground, a.t);
    let f = shearguard::wind::ffactor::f_factor_at(&field, &p, &v_ground, a.t).f;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "scenario": sc.name, "position_ned_m": [p.x, p.y, p.z], "t_s": a.t,
                "wind_ned_mps": [w.x, w.y, w.z], "wind_rate_ned_mps2": [rate.x, rate.y, rate.z],
                "ground_velocity_ned_mps": [v_ground.x, v_ground.y, v_ground.z], "f_factor": f,
            }))?
        );
    } else {
        println!(
            "wind NED at ({:.1}, {:.1}, {:.1}) m, t = {} s: north {:+.4} east {:+.4} down {:+.4} m/s",
            p.x, p.y, p.z, a.t, w.x, w.y, w.z
        );
        println!(
            "F-factor {:.4} (ground velocity {:.1}, {:.1}, {:.1} m/s)",
            f, v_ground.x, v_ground.y, v_ground.z
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn wind_section(
    a: &WindArgs,
    sc: &Scenario,
    field: &dyn WindField,
    v_ground: &Vector3<f64>,
) -> Result<ExitCode> {
    let [an, ae] = sc.encounter.axis_ne_m;
    let psi = sc.initial.heading_rad;
    let (tn, te) = (psi.cos(), psi.sin());
    let nx = (2.0 * a.half_width_m / a.spacing_m).round() as usize + 1;
    let nz = (a.top_m / a.spacing_m).round() as usize + 1;
    if nx.saturating_mul(nz) > 4_000_000 {
        bail!(
            "--spacing-m {} gives {nx} x {nz} points; at most 4e6 (use a coarser spacing)",
            a.spacing_m
        );
    }
    let xs: Vec<f64> = (0..nx)
        .map(|i| -a.half_width_m + i as f64 * a.spacing_m)
        .collect();
    let zs: Vec<f64> = (0..nz).map(|j| j as f64 * a.spacing_m).collect();
    let mut down = vec![vec![0.0; nx]; nz];
    let mut rows = Vec::with_capacity(nx * nz);
    for (j, &h) in zs.iter().enumerate() {
        for (i, &s) in xs.iter().enumerate() {
            let p = Vector3::new(an + s * tn, ae + s * te, -h);
            let w = field.wind_ned_mps(&p, a.t);
            let f = shearguard::wind::ffactor::f_factor_at(field, &p, v_ground, a.t).f;
            down[j][i] = w.z;
            let along = w.x * tn + w.y * te;
            rows.push((s, h, p, w, along, f));
        }
    }
    write_atomic_buffered(&a.out, |out| {
        writeln!(
            out,
            "along_track_m,height_m,north_m,east_m,wind_north_mps,wind_east_mps,wind_down_mps,tailwind_mps,f_factor"
        )?;
        for (s, h, p, w, along, f) in &rows {
            writeln!(
                out,
                "{s:.1},{h:.1},{:.1},{:.1},{:.5},{:.5},{:.5},{along:.5},{f:.5}",
                p.x, p.y, w.x, w.y, w.z
            )?;
        }
        Ok(())
    })?;
    let fig = section_figure(a, sc, xs, zs, down);
    plot_atomic(&a.plot, |tmp| Ok(plot::heatmap(tmp, &fig)?))?;
    println!(
        "section {} x {} points: {} and {}",
        nx,
        nz,
        a.out.display(),
        a.plot.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The section figure: the downward wind (signed, on a diverging scale centred on zero) in
/// the vertical plane through the burst axis along the approach track, with the scenario's
/// nominal flight path (the trimmed initial state's straight path) over it.
fn section_figure(
    a: &WindArgs,
    sc: &Scenario,
    xs: Vec<f64>,
    zs: Vec<f64>,
    down: Vec<Vec<f64>>,
) -> plot::Heatmap {
    let [an, ae] = sc.encounter.axis_ne_m;
    let psi = sc.initial.heading_rad;
    let p0 = sc.initial.position_ned_m;
    // The initial position's along-track coordinate from the axis, and its height.
    let s0 = (p0[0] - an) * psi.cos() + (p0[1] - ae) * psi.sin();
    let h0 = -p0[2];
    let gamma = sc.initial.trim.flight_path_angle_rad;
    let path: Vec<(f64, f64)> = xs
        .iter()
        .map(|&s| (s, h0 + (s - s0) * gamma.tan()))
        .filter(|(_, h)| (0.0..=a.top_m).contains(h))
        .collect();
    let offset = sc.encounter.lateral_offset_m;
    let path_label = format!(
        "nominal path (trimmed, γ {:+.1}°){}",
        gamma.to_degrees(),
        if offset.abs() > 0.5 {
            format!(", flown {offset:.0} m beside this plane")
        } else {
            String::new()
        }
    );
    plot::Heatmap {
        title: section_title(&sc.name, a.t),
        x: xs,
        y: zs,
        z: down,
        x_label: "along track from the axis (m)".into(),
        y_label: "height (m)".into(),
        z_label: "downward wind w_D (m/s; + down, − up)".into(),
        scale: plot::ColorScale::Diverging,
        lines: vec![plot::HeatmapLine {
            label: path_label,
            points: path,
        }],
    }
}

/// The section figure's title: what is plotted (the F-factor is in the CSV, not the figure).
fn section_title(scenario: &str, t_s: f64) -> String {
    format!(
        "{scenario}: downward wind through the burst axis along the approach track, t = {t_s:.0} s"
    )
}

pub(crate) fn miele_cmd(file: Option<&Path>, json: bool) -> Result<ExitCode> {
    use shearguard::eval::miele::{self, MieleBenchmark};
    let b = match file {
        Some(p) => MieleBenchmark::load(p).with_context(|| format!("loading {}", p.display()))?,
        None => MieleBenchmark::embedded(),
    };
    let report = miele::run_benchmark(&b, &miele::MieleOptions::default());
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    let law = |l: &miele::AlphaLaw| match l {
        miele::AlphaLaw::Hold { alpha_rad } => {
            format!("hold alpha {:.2} deg", alpha_rad.to_degrees())
        }
        miele::AlphaLaw::ConstantPitch { theta_rad } => {
            format!("constant pitch {:.0} deg", theta_rad.to_degrees())
        }
        miele::AlphaLaw::Schedule(_) => "alpha schedule".to_string(),
    };
    println!(
        "Miele/Bulirsch abort landing ({}): minimum altitude",
        report.file
    );
    println!(
        "{:28} {:>12} {:>14}",
        "policy", "ours (ft)", "published (ft)"
    );
    let rows = report
        .constant_pitch
        .iter()
        .chain([&report.alpha0_hold, &report.alpha_max_hold]);
    for r in rows {
        let published = r
            .reference_ft
            .map_or("-".to_string(), |v| format!("{v:.1}"));
        println!(
            "{:28} {:>12.2} {:>14}",
            law(&r.law),
            r.min_altitude_ft,
            published
        );
    }
    let o = &report.optimum;
    println!(
        "{:28} {:>12.2} {:>14.1}",
        "optimal (CMA-ES)", o.min_altitude_ft, o.reference_ft
    );
    println!(
        "optimum within {:.2} % of the published value",
        100.0 * (o.reference_ft - o.min_altitude_ft) / o.reference_ft
    );
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn trim_cmd(a: TrimArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let t = &sc.initial.trim;
    let h = -sc.initial.position_ned_m[2];
    let m = modes::modes(&sc.aircraft, t, h, sc.sim.field_elevation_m)
        .context("linearising about the trim")?;
    let stab = trim::trim(
        &sc.aircraft,
        &trim::TrimCondition {
            airspeed_mps: t.airspeed_mps,
            flight_path_angle_rad: t.flight_path_angle_rad,
            height_m: h,
            field_elevation_m: sc.sim.field_elevation_m,
            stabilizer_units: t.stabilizer_units,
            unknown: trim::TrimUnknown::Stabilizer,
        },
    )
    .context("trimming with the stabiliser (elevator at zero)")?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "scenario": sc.name, "height_m": h, "trim": t, "stabilizer_trim_zero_elevator": stab, "modes": m,
            }))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "trim of {} at {:.0} m, V {:.2} m/s TAS ({:.1} kt CAS, {:.1} kt EAS), gamma {:.2} deg",
        sc.name,
        h,
        t.airspeed_mps,
        shearguard::units::mps_to_kt(t.cas_mps),
        shearguard::units::mps_to_kt(t.eas_mps),
        t.flight_path_angle_rad.to_degrees()
    );
    println!(
        "  alpha {:.3} deg, pitch {:.3} deg, elevator {:.3} deg at stabiliser {:.2} units, throttle {:.4}, thrust {:.1} kN",
        t.alpha_rad.to_degrees(),
        t.pitch_rad.to_degrees(),
        t.elevator_rad.to_degrees(),
        t.stabilizer_units,
        t.throttle,
        t.thrust_n / 1e3
    );
    println!(
        "  CL {:.4}, CD {:.4}, L/D {:.2}; residuals u' {:.2e} m/s2, w' {:.2e} m/s2, q' {:.2e} rad/s2 ({} Newton iterations)",
        t.cl, t.cd, t.lift_to_drag, t.residuals[0], t.residuals[1], t.residuals[2], t.iterations
    );
    println!(
        "  stabiliser trim with zero elevator: {:.2} units",
        stab.stabilizer_units
    );
    let show = |name: &str, md: &modes::Mode| match (md.period_s, md.time_constant_s) {
        (Some(p), _) => println!(
            "  {name:16} lambda {:+.4} ± {:.4}i  wn {:.3} rad/s  zeta {:.3}  period {:.2} s",
            md.eigenvalue_re, md.eigenvalue_im, md.natural_frequency_radps, md.damping_ratio, p
        ),
        (None, Some(tc)) => println!(
            "  {name:16} lambda {:+.4}  time constant {:.2} s",
            md.eigenvalue_re, tc
        ),
        _ => println!("  {name:16} lambda {:+.4}", md.eigenvalue_re),
    };
    show("short period", &m.short_period);
    show("phugoid", &m.phugoid);
    show("Dutch roll", &m.dutch_roll);
    show("roll subsidence", &m.roll_subsidence);
    show("spiral", &m.spiral);
    Ok(ExitCode::SUCCESS)
}
