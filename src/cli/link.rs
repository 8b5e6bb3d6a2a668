//! `vehicle`, `daemon`, `demo`, `replay`: the MAVLink side.

use super::*;

#[derive(Args)]
pub(crate) struct ReplayArgs {
    /// The .tlog.
    tlog: PathBuf,
    /// Wall pacing: `max`, or log seconds per wall second (1 = as recorded, 10 = ten times).
    #[arg(long, default_value = "max")]
    speed: shearguard::daemon::replay::Speed,
    /// Write the timeline as CSV (t_s,event,severity,text).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Daemon configuration (default: the built-in defaults, advisory mode, the autopilot as
    /// system 1 component 1).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override the configuration's guidance mode.
    #[arg(long, value_parser = ["advisory", "command"])]
    mode: Option<String>,
    /// Skip (and count) unparsable regions instead of stopping at the first.
    #[arg(long)]
    skip_bad: bool,
    /// Print every command (default: at most one per second of log time on the terminal; the
    /// CSV always has all).
    #[arg(long)]
    all_commands: bool,
}

#[derive(Args)]
pub(crate) struct DemoArgs {
    /// Scenario name or path (e.g. paper-severe for the paper's encounter).
    #[arg(long, default_value = shearguard::demo::DEFAULT_SCENARIO)]
    scenario: String,
    /// The policy the daemon runs (the recovery procedure when the file is missing).
    #[arg(long, default_value = shearguard::demo::DEFAULT_POLICY)]
    policy: PathBuf,
    /// The SOP whose steps are the advisory (the recovery procedure's steps when missing).
    #[arg(long, default_value = shearguard::demo::DEFAULT_SOP)]
    sop: PathBuf,
    /// Output directory (demo.tlog, assisted.csv, unassisted.csv, demo.png, summary.json).
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Fly in real time (40 s) instead of the lockstep on a paused clock.
    #[arg(long)]
    realtime: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub(crate) struct VehicleArgs {
    /// Scenario name (embedded or scenarios/NAME.toml) or path.
    #[arg(long, default_value = "paper-nominal")]
    scenario: String,
    /// A link (repeat for several, routed between as ArduPilot does): udpin:HOST:PORT (bind;
    /// stream to every peer heard in the last 5 s), udpout:HOST:PORT, tcpin:HOST:PORT (up to
    /// 16 clients), tcpout:HOST:PORT (reconnects) or serial:PATH:BAUD.
    #[arg(long, default_value = "udpin:127.0.0.1:14550")]
    link: Vec<String>,
    /// MAVLink 2 signing key file (32 raw bytes or 64 hex characters); outgoing frames are
    /// signed, incoming signatures checked.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Signing link id.
    #[arg(long, default_value_t = 0, requires = "signing_key")]
    signing_link_id: u8,
    /// Reject unsigned input (needs --signing-key).
    #[arg(long, requires = "signing_key")]
    require_signing: bool,
    /// System ids whose RC_CHANNELS_OVERRIDE / MANUAL_CONTROL are honoured (repeatable;
    /// default 255 and 1: a GCS and the daemon's default system id; ArduPilot honours only
    /// SYSID_MYGCS, default 255).
    #[arg(long = "gcs-sysid")]
    gcs_sysids: Vec<u8>,
    /// Run as fast as possible (starting once a peer is connected, for udpin/tcpin).
    #[arg(long)]
    lockstep: bool,
    /// Real-time factor (simulated seconds per wall second).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Exit when the episode ends (default: keep streaming the final state).
    #[arg(long)]
    exit_at_end: bool,
    /// Record everything sent and received as a .tlog.
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// The controller flying when no command is fresh, `NAME[:ARGS]`.
    #[arg(long, default_value = "hold")]
    controller: String,
    /// RC channel map, e.g. `aileron=1,elevator=2,throttle=3,rudder=4` (the default).
    #[arg(long, default_value = "")]
    channels: String,
}

pub(crate) fn replay_config(
    config: Option<&Path>,
    mode: Option<&str>,
) -> Result<shearguard::daemon::Config> {
    use shearguard::daemon::{Config, Mode};
    let mut cfg = match config {
        Some(p) => Config::load(p)?,
        None => Config::from_toml(
            "[link]\naddress = \"udpin:127.0.0.1:14550\"\n",
            Path::new("<replay defaults>"),
        )?,
    };
    match mode {
        Some("command") => cfg.mode = Mode::Command,
        Some(_) => cfg.mode = Mode::Advisory,
        None => {}
    }
    Ok(cfg)
}

pub(crate) fn replay_cmd(a: ReplayArgs) -> Result<ExitCode> {
    use shearguard::daemon::replay::{self, EventKind};
    let cfg = replay_config(a.config.as_deref(), a.mode.as_deref())?;
    let mode = cfg.mode;
    let mut last_cmd_s = f64::NEG_INFINITY;
    let mut out = std::io::stdout().lock();
    let r = replay::replay(&a.tlog, cfg, a.speed, a.skip_bad, |e| {
        if e.kind == EventKind::Command && !a.all_commands {
            if e.t_s - last_cmd_s < 1.0 {
                return;
            }
            last_cmd_s = e.t_s;
        }
        let _ = writeln!(out, "{}", e.line());
    })?;
    drop(out);
    if let Some(p) = &a.out {
        write_atomic_buffered(p, |w| replay::write_timeline_csv(&r.events, w))?;
    }
    let s = &r.summary;
    eprintln!(
        "replay {} ({mode:?} mode): {} records over {:.1} s of log ({} from the autopilot, {} telemetry values rejected, {} unknown/undecodable skipped, {} bad regions skipped), {} ticks, {} events, {} NAMED_VALUE_FLOATs; {:.3} s wall",
        a.tlog.display(),
        s.records,
        s.duration_s,
        s.autopilot_messages,
        s.telemetry_rejected,
        s.skipped_unknown,
        s.skipped_bad,
        s.ticks,
        s.events,
        s.named_values,
        s.wall_s
    );
    Ok(ExitCode::SUCCESS)
}

/// `sitl-physics`.
#[derive(clap::Args, Debug)]
pub(crate) struct SitlPhysicsArgs {
    /// Scenario name (embedded or scenarios/NAME.toml) or path: the aircraft and its wind.
    #[arg(long, default_value = "paper-severe")]
    scenario: String,
    /// UDP address to listen on (ArduPilot SITL's `--model JSON:HOST` sends to port 9002).
    #[arg(long, default_value = "127.0.0.1:9002")]
    bind: std::net::SocketAddr,
    /// Start this many seconds earlier along the scenario's trimmed flight path, s (ArduPlane
    /// needs 20-40 s to align and arm; the trim is held until its throttle leaves idle).
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    lead_s: f64,
    /// Stop this many physics seconds after ArduPlane engaged (default: the scenario's
    /// duration); 0: run until interrupted.
    #[arg(long, allow_negative_numbers = true)]
    run_s: Option<f64>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// `sitl-physics`: the scenario's 737-800 and wind as ArduPilot SITL's JSON physics.
pub(crate) fn sitl_physics_cmd(a: SitlPhysicsArgs) -> Result<ExitCode> {
    use shearguard::vehicle::json_physics::{JsonPhysics, ServoMap};
    if !(a.lead_s.is_finite() && (0.0..=600.0).contains(&a.lead_s)) {
        anyhow::bail!("--lead-s {}: need 0..=600 s", a.lead_s);
    }
    let scenario = scenario::load(&a.scenario)?;
    let run_s = match a.run_s {
        None => Some(scenario.duration_s),
        Some(0.0) => None,
        Some(v) if v.is_finite() && v > 0.0 => Some(v),
        Some(v) => anyhow::bail!("--run-s {v}: need > 0 (or 0 for no limit)"),
    };
    let physics = JsonPhysics::new(&scenario, a.lead_s, ServoMap::default());
    eprintln!(
        "sitl-physics: {} as ArduPilot SITL JSON physics on udp {} (start ArduPlane with --model JSON:{})",
        scenario.name,
        a.bind,
        a.bind.ip()
    );
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("tokio runtime")?;
    let sum = rt.block_on(shearguard::vehicle::run_json_physics(
        physics,
        a.bind,
        run_s,
        async {
            let _ = tokio::signal::ctrl_c().await;
        },
    ))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&sum)?);
    } else {
        println!(
            "frames {} (resent {}, restarts {}, bad {}), engaged at {:?} s, ended at {:.2} s ({}), min height {:?} m, max alpha {:?} deg",
            sum.frames,
            sum.resent,
            sum.restarts,
            sum.bad_frames,
            sum.engaged_at_s,
            sum.t_s,
            sum.outcome,
            sum.min_height_m.map(|h| (h * 10.0).round() / 10.0),
            sum.max_alpha_rad
                .map(|a| (a.to_degrees() * 100.0).round() / 100.0),
        );
    }
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn vehicle_cmd(a: VehicleArgs) -> Result<ExitCode> {
    use shearguard::vehicle::{self, ChannelMap, VehicleCore, VehicleOptions};
    let links = a
        .link
        .iter()
        .map(|l| vehicle::parse_link(l))
        .collect::<Result<Vec<_>, _>>()?;
    let map = ChannelMap::parse(&a.channels)?;
    let scenario = scenario::load(&a.scenario)?;
    let controller = shearguard::control::build_for(&a.controller, &scenario)?;
    let mut core = VehicleCore::new(&scenario, controller, map);
    if !a.gcs_sysids.is_empty() {
        core.gcs_sysids = a.gcs_sysids;
    }
    let signing = a
        .signing_key
        .as_deref()
        .map(|k| vehicle::signing_from_args(k, a.signing_link_id, a.require_signing))
        .transpose()?;
    let summary = vehicle::run_blocking(
        core,
        VehicleOptions {
            lockstep: a.lockstep,
            speed: a.speed,
            exit_at_end: a.exit_at_end,
            tlog: a.tlog,
            signing,
            ..VehicleOptions::with_links(links)
        },
    )?;
    let (l, i) = (summary.link, summary.input);
    eprintln!(
        "vehicle: stopped at t = {:.2} s ({}); sent {}, received {} frames; rejected {} (bad crc {}, bad frame {}, unknown {}, undecodable {}, unsigned {}, bad signature {}, replayed {}); {} commands, {} from a non-GCS sysid, {} values out of range",
        summary.t_s,
        if summary.finished {
            "episode over"
        } else {
            "episode running"
        },
        l.frames_out,
        l.frames_in,
        l.rejected(),
        l.bad_crc,
        l.bad_frame,
        l.unknown_message,
        l.decode_errors,
        l.unsigned_rejected,
        l.bad_signature,
        l.replayed,
        i.commands,
        i.rejected_sysid,
        i.out_of_range,
    );
    eprintln!("{}", vehicle::describe_report(&summary.report));
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn demo_cmd(a: DemoArgs) -> Result<ExitCode> {
    use shearguard::demo::{self, DemoOptions};
    let opts = DemoOptions {
        scenario: a.scenario,
        policy: a.policy,
        sop: a.sop,
        out: a.out,
        realtime: a.realtime,
    };
    let quiet = a.json;
    let r = demo::run(&opts, &mut |line| {
        if !quiet {
            eprintln!("{line}");
        }
    })?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(ExitCode::SUCCESS);
    }
    let line = |f: &demo::FlightSummary| {
        format!(
            "{:<44} {:<9} min height {:6.1} m, min airspeed {:5.1} m/s, max alpha {:5.2} deg{}",
            f.flown_by,
            f.outcome,
            f.min_height_m,
            f.min_airspeed_mps,
            f.max_alpha_deg,
            f.warning_s
                .map_or_else(String::new, |t| format!(", warning at {t:.1} s"))
        )
    };
    let s = &r.service;
    print_lines([
        format!("== {}: summary", r.scenario),
        line(&r.assisted),
    ]
    .into_iter()
    .chain(r.procedure.iter().map(line))
    .chain([
        line(&r.unassisted),
        line(&r.in_process),
        format!(
            "daemon: {} ticks ({} on telemetry, {} on the interval), {} deadline misses, {} commands, {} advisories",
            s.ticks,
            s.telemetry_ticks,
            s.interval_ticks,
            s.deadline_misses,
            s.commands_sent,
            s.advisories_sent
        ),
        format!(
            "wrote {}",
            r.files
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ]))?;
    Ok(ExitCode::SUCCESS)
}
