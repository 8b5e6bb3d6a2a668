//! `train`, `train-report`, `policy`: training runs, learning-curve figures, policy files.

use super::*;

#[derive(Args)]
pub(crate) struct TrainArgs {
    /// Learner.
    #[arg(long, value_parser = ["ar-ppo", "mr-ppo"])]
    algo: String,
    /// Training scenario (its [randomize] ranges are the training distribution).
    #[arg(long, default_value = "paper-nominal", conflicts_with = "suite")]
    scenario: String,
    /// Train on a suite instead (e.g. scenarios/suites/ops-train.toml): its parts, picked by
    /// weight, each drawn from its [part.randomize] ranges.
    #[arg(long)]
    suite: Option<String>,
    /// The environment: `paper` (the paper's reward forms, the fixed warning) or `operational`
    /// (relative height and speed errors, the α-margin term, the relative
    /// meta-objective, the detector's take-over and the thrust rule); the switches below turn
    /// single parts of it off for ablations.
    #[arg(long, value_parser = ["paper", "operational"], default_value = "paper")]
    env: String,
    /// Ablation: relative error forms (operational default on).
    #[arg(long, value_parser = ["on", "off"])]
    relative_errors: Option<String>,
    /// Ablation: the α-margin term in place of the pitch-target term (operational default on).
    #[arg(long, value_parser = ["on", "off"])]
    alpha_margin: Option<String>,
    /// The α-margin term's margin below the stick-shaker α, degrees (0..6; default 1 when the
    /// term is on). Sets the term on.
    #[arg(long)]
    alpha_margin_deg: Option<f64>,
    /// What the policy's four outputs command: `surfaces` (default: throttle, elevator,
    /// rudder, aileron) or `guidance:PITCH_CENTRE_DEG` — references for the expert laws' own
    /// loops (TOGA, a pitch reference in PITCH_CENTRE ± 10° flown by the shared pitch hold at
    /// 2.5°/s, a rudder over the yaw damper, a bank reference), so that the untrained network
    /// flies `toga-pitch:PITCH_CENTRE`. Needs `--thrust-rule off` (the policy commands TOGA
    /// itself). A `--warm-start` then plans the bound in that class (pitch references in the
    /// policy's range, through the same loops) and labels with its references.
    /// `guidance:PITCH_CENTRE_DEG:shaker` caps the pitch reference by the recovery procedure's
    /// pitch-limit indicator at the stick shaker; `…:shaker-M` aims it M° below (0 < M ≤ 5),
    /// `…:shaker-M@LO-HI` with the margin faded in from LO to HI m of radio height.
    /// `…:speed-R[@LO-HI]` (after the cap, or alone) adds a speed protection: while the airspeed
    /// is under R × the airspeed at the warning (R 0.7..1), the pitch reference is capped at the
    /// attitude less 0.5° per m/s of the deficit, its authority faded in the same way.
    #[arg(long, default_value = "surfaces")]
    action_space: String,
    /// The manual reward's weights over the paper's Table 1, `NAME=W,...` (terms: alive, e_V,
    /// e_h, e_theta, e_phi, e_psi, violation; each > 0): MR-PPO's reward, AR-PPO's η0.
    #[arg(long)]
    reward_weights: Option<String>,
    /// Ablation: the detector's take-over (operational default on).
    #[arg(long, value_parser = ["on", "off"])]
    detector_warning: Option<String>,
    /// Ablation: the thrust rule on the actions (operational default on): `on` (every height
    /// while the warning is active, the operational default), `low` (only below 1,000 ft, the
    /// first operational runs), `off`.
    #[arg(long, value_parser = ["on", "low", "off"])]
    thrust_rule: Option<String>,
    /// Hidden widths, comma-separated (default 64,64).
    #[arg(long)]
    hidden: Option<String>,
    /// Ablation: a behaviour-cloning warm start from the optimal bound, `off`
    /// (default) or `bc[:DRAWS[:EVALUATIONS]]` (teacher draws of the training mixture, the
    /// bound's objective evaluations per draw; default bc:128:400); or
    /// `dagger[:DRAWS[:EVALUATIONS[:ITERATIONS[:STUDENT_DRAWS[:REPLAN_EVALUATIONS]]]]]`: that fit,
    /// then DAgger (Ross et al. 2011) — the student flies STUDENT_DRAWS draws (default 32), the
    /// bound re-planned every 7.5 s from the states it reaches (REPLAN_EVALUATIONS each, default
    /// 100) labels them, the rows are aggregated and the actor refitted, ITERATIONS times
    /// (default 2) — before PPO fine-tunes. The demonstrations are kept next to the policy
    /// (`NAME.demos.json`) and reused by a run with the same settings.
    #[arg(long, default_value = "off")]
    warm_start: String,
    /// The warm start's teacher charged for true α above the stick shaker less D degrees
    /// (10 m of its score per degree-second; 0 < D ≤ 10): plans that leave a student who cannot
    /// see the wind ahead that much room. Needs `--warm-start bc|dagger`.
    #[arg(long)]
    teacher_alpha_margin_deg: Option<f64>,
    /// The demonstrations file instead of `NAME.demos.json`: read when it was made for this run
    /// (mixture, environment, `bc:DRAWS:EVALUATIONS`), written when absent; a file made for
    /// another run is refused, never overwritten.
    #[arg(long)]
    demonstrations: Option<PathBuf>,
    /// Ablation: `off` (default) or `intensity` — an easy-first curriculum over
    /// the burst intensity (ring draws above a downdraft cap rising from 12 to 30 m/s over the
    /// first 30 % of the steps are redrawn).
    #[arg(long, value_parser = ["off", "intensity"], default_value = "off")]
    curriculum: String,
    /// Ablation: `on` trains under the run-time assurance monitor the policy
    /// flies under (its α limiter and thrust rule between the actions and the aircraft);
    /// `off` (default).
    #[arg(long, value_parser = ["on", "off"], default_value = "off")]
    rta_in_loop: String,
    /// Ablation: the relative airspeed error's floor over V_SR (operational default 1.1, the
    /// shaker speed in 1 g).
    #[arg(long)]
    speed_floor: Option<f64>,
    /// Ablation: what the critics see: `obs` (the observation, the default) or `privileged`
    /// (the asymmetric critic: the observation plus the true state the policy cannot
    /// see — wind and its rate along the path, true height, airspeed, α, flight-path angle,
    /// F-factor, time since take-over). The policy file is observation-only either way.
    #[arg(long, value_parser = ["obs", "privileged"], default_value = "obs")]
    critic: String,
    /// Seed of everything random.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Environment steps.
    #[arg(long, default_value_t = 3_000_000)]
    steps: u64,
    /// The policy file to write (curve, evaluations and checkpoint go next to it).
    #[arg(long)]
    out: PathBuf,
    /// Observation layout: instruments | paper | operational.
    #[arg(long, default_value = "instruments")]
    layout: String,
    /// Observation history: the policy sees the layout's observation of the last SECONDS of
    /// the escape stacked, newest first, one frame every `--history-stride-s` (the file records
    /// it under `observation_history`). Default: none (the latest observation only).
    #[arg(long, value_name = "SECONDS")]
    history_s: Option<f64>,
    /// The history's stride, s: a whole number of control periods (0.1 s).
    #[arg(long, default_value_t = 0.5, requires = "history_s")]
    history_stride_s: f64,
    /// Zero-shot scenario evaluated during training.
    #[arg(long, default_value = "paper-severe")]
    zero_shot: String,
    /// Iterations between evaluations.
    #[arg(long, default_value_t = 10)]
    eval_every: u64,
    /// The agent takes over at the warning time plus U(0, this) s (a detector fires later than
    /// the fixed warning).
    #[arg(long, default_value_t = 0.0)]
    warning_jitter: f64,
    /// Start afresh even if a checkpoint exists.
    #[arg(long)]
    no_resume: bool,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// The hidden layers' tanh in training: rational-tanh (vectorised, ≤ 4e-7 from the exact
    /// tanh) | libm-tanh (the shipped paper-protocol runs were trained with it).
    #[arg(long, default_value = "rational-tanh")]
    activation: String,
    /// Parallel environments.
    #[arg(long)]
    envs: Option<usize>,
    /// Steps per environment per rollout.
    #[arg(long)]
    rollout: Option<usize>,
    /// No progress bar (log lines instead).
    #[arg(long)]
    quiet: bool,
}

#[derive(Subcommand)]
pub(crate) enum PolicyCommand {
    /// Metadata, layouts and network of a policy file.
    Show {
        /// The policy file.
        file: PathBuf,
        /// JSON output.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a policy on the observations of a CSV (header: the policy's observation names in
    /// order, SI) and write the actions CSV (throttle,elevator_rad,rudder_rad,aileron_rad).
    Eval {
        /// The policy file.
        file: PathBuf,
        /// Observations CSV.
        #[arg(long = "in", value_name = "CSV")]
        input: PathBuf,
        /// Actions CSV.
        #[arg(long, value_name = "CSV")]
        out: PathBuf,
        /// `rust`: the file's graph evaluated in Rust; `ort`: ONNX Runtime.
        #[arg(long, value_enum, default_value_t = EngineArg::Rust)]
        engine: EngineArg,
    },
    /// Re-derive a policy file's run-time assurance envelope (`observation_envelope`) from the
    /// states the policy reaches flying draws of its own training distribution, and write the
    /// file with it and its derivation (`observation_envelope_derivation`: quantiles, margins,
    /// physical limits, draws, the git revision of this tree) atomically; the network is
    /// unchanged.
    Envelope {
        /// The policy file.
        #[arg(long)]
        policy: PathBuf,
        /// The training suite or scenario to draw from (default: the file's `scenarios`; any
        /// other is refused, so that no test suite, e.g. ops-test or F, ever shapes it).
        #[arg(long)]
        from: Option<String>,
        /// Draws (episodes) to fly.
        #[arg(long, default_value_t = shearguard::learn::export::ENVELOPE_EPISODES)]
        episodes: usize,
        /// Seed of the draws' stream.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The policy file to write (may be `--policy` itself).
        #[arg(long)]
        out: PathBuf,
    },
    /// Set the run-time assurance monitor's recovery function of a policy file (metadata
    /// `rta_recovery`: what flies when the policy leaves its envelope; default the procedure)
    /// and write the file atomically; the network and the other metadata are unchanged.
    Recovery {
        /// The policy file.
        #[arg(long)]
        policy: PathBuf,
        /// The recovery function: procedure, toga-pitch:DEG[:RATE_DEGPS] or one of the expert
        /// laws (alpha-hold, gamma, sgg, altitude, zhao-bryson) with its gains.
        #[arg(long)]
        recovery: String,
        /// The policy file to write (may be `--policy` itself).
        #[arg(long)]
        out: PathBuf,
    },
    /// Write a seeded random policy (random normaliser and weights) with the real layouts, for
    /// tests of the file format.
    Random {
        /// Observation layout: paper or instruments.
        #[arg(long, default_value = "instruments")]
        layout: String,
        /// Hidden widths, comma-separated.
        #[arg(long, default_value = "64,64")]
        hidden: String,
        /// Actuator profile of the action bounds.
        #[arg(long, default_value = "paper")]
        profile: String,
        /// Seed.
        #[arg(long)]
        seed: u64,
        /// The policy file to write.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum EngineArg {
    Rust,
    Ort,
}

pub(crate) fn policy_cmd(c: PolicyCommand) -> Result<ExitCode> {
    use shearguard::format::onnx;
    match c {
        PolicyCommand::Show { file, json } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let info = onnx::describe(&bytes).with_context(|| file.display().to_string())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print_lines(info.to_lines())?;
            }
        }
        PolicyCommand::Eval {
            file,
            input,
            out,
            engine,
        } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("reading {}", file.display()))?;
            let net = onnx::from_onnx_bytes(&bytes).with_context(|| file.display().to_string())?;
            let text = std::fs::read_to_string(&input)
                .with_context(|| format!("reading {}", input.display()))?;
            let (obs, n) = onnx::parse_obs_csv(&text, &net.obs_names)
                .with_context(|| input.display().to_string())?;
            let actions = match engine {
                EngineArg::Rust => net.forward_batch(&obs, n),
                EngineArg::Ort => {
                    shearguard::onnx_runtime::PolicySession::from_bytes(&bytes, net.n_obs())
                        .and_then(|mut s| s.run(&obs, n))
                        .with_context(|| file.display().to_string())?
                }
            };
            write_atomic_buffered(&out, |w| onnx::write_actions_csv(w, &net, &actions))?;
        }
        PolicyCommand::Envelope {
            policy,
            from,
            episodes,
            seed,
            out,
        } => policy_envelope(&policy, from.as_deref(), episodes, seed, &out)?,
        PolicyCommand::Recovery {
            policy,
            recovery,
            out,
        } => {
            use shearguard::control::rta::RECOVERY_KEY;
            let mut net = onnx::read_onnx(&policy)
                .with_context(|| format!("reading {}", policy.display()))?;
            let before = net
                .metadata
                .insert(RECOVERY_KEY.to_string(), recovery.clone());
            shearguard::control::rta::recovery_of(&net.metadata)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("--recovery {recovery}"))?;
            // The gains too: build it as the monitor will.
            shearguard::control::build(&recovery)
                .with_context(|| format!("--recovery {recovery}"))?;
            onnx::write_onnx(&net, &out).with_context(|| format!("writing {}", out.display()))?;
            print_lines(vec![format!(
                "{}: recovery function `{recovery}` (was `{}`)",
                out.display(),
                before.as_deref().unwrap_or("procedure")
            )])?;
        }
        PolicyCommand::Random {
            layout,
            hidden,
            profile,
            seed,
            out,
        } => {
            let layout = shearguard::format::obs::ObsLayout::parse(&layout).context("--layout")?;
            let hidden = hidden
                .split(',')
                .filter(|s| !s.trim().is_empty())
                .map(|s| {
                    s.trim()
                        .parse::<usize>()
                        .ok()
                        .filter(|&h| (1..=4096).contains(&h))
                })
                .collect::<Option<Vec<_>>>()
                .with_context(|| {
                    format!("--hidden {hidden}: widths must be integers in 1..=4096")
                })?;
            let ac = shearguard::sim::aircraft::Aircraft::b737_800(&profile)
                .with_context(|| format!("--profile {profile}"))?;
            let (lo, hi) = shearguard::format::obs::action_bounds(&ac.profile);
            let net = shearguard::format::policy::random_for_layout(layout, &hidden, lo, hi, seed);
            onnx::write_onnx(&net, &out).with_context(|| format!("writing {}", out.display()))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `policy envelope`: see [`PolicyCommand::Envelope`].
fn policy_envelope(
    policy: &Path,
    from: Option<&str>,
    episodes: usize,
    seed: u64,
    out: &Path,
) -> Result<()> {
    use shearguard::control::rta::{Envelope, EnvelopeRule};
    use shearguard::format::obs::ObsLayout;
    use shearguard::learn::export;
    if !(1..=100_000).contains(&episodes) {
        bail!("--episodes {episodes}: must be in 1..=100000");
    }
    let mut net = shearguard::format::onnx::read_onnx(policy)
        .with_context(|| format!("reading {}", policy.display()))?;
    let trained_on = net.metadata.get("scenarios").cloned();
    let from = match (from, &trained_on) {
        (Some(f), _) => f.to_string(),
        (None, Some(t)) => t.clone(),
        (None, None) => bail!(
            "{} does not say what it was trained on (no `scenarios` metadata): give --from",
            policy.display()
        ),
    };
    if let (Some(t), false) = (&trained_on, from.contains('/') || from.ends_with(".toml"))
        && &from != t
    {
        bail!(
            "--from {from}: {} was trained on `{t}`; its envelope comes from its own training draws only",
            policy.display()
        );
    }
    // A suite by name, path or `scenarios/suites/NAME.toml`, else a scenario.
    let suite_file = Path::new("scenarios/suites").join(format!("{from}.toml"));
    let mixture = match shearguard::scenario::load_training_mixture(&from) {
        Ok(m) => m,
        Err(_) if suite_file.is_file() => {
            shearguard::scenario::load_training_mixture(&suite_file.display().to_string())
                .with_context(|| format!("--from {from}: loading {}", suite_file.display()))?
        }
        Err(suite_err) => match shearguard::scenario::load(&from) {
            Ok(sc) => shearguard::scenario::TrainingMixture::single(&sc),
            Err(sc_err) => {
                bail!("--from {from}: not a training suite ({suite_err}) nor a scenario ({sc_err})")
            }
        },
    };
    if let Some(t) = &trained_on
        && &mixture.name != t
    {
        bail!(
            "--from {from} is `{}`, but {} was trained on `{t}`: its envelope comes from its own training draws only",
            mixture.name,
            policy.display()
        );
    }
    let layout = ObsLayout::parse(&net.layout).context("the file's observation layout")?;
    let old = Envelope::from_metadata(layout, &net.metadata)
        .ok()
        .flatten()
        .or_else(|| Envelope::from_normalisation(layout, &net.obs_mean, &net.obs_var).ok());
    let cfg = export::training_env_of(&net.metadata, layout);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let d = export::stamp_envelope(
        &mut net,
        &mixture,
        cfg,
        &export::envelope_seeds(seed, episodes),
        &EnvelopeRule::default(),
        threads,
    )
    .with_context(|| format!("deriving the envelope of {}", policy.display()))?;
    if d.git_revision.ends_with("-dirty") || d.git_revision == "unknown" {
        eprintln!(
            "warning: this build's tree is `{}`: re-stamp shipped files from a clean committed tree",
            d.git_revision
        );
    }
    let new = Envelope::from_metadata(layout, &net.metadata)?.context("the stamped envelope")?;
    shearguard::format::onnx::write_onnx(&net, out)
        .with_context(|| format!("writing {}", out.display()))?;
    let mut lines = vec![
        format!(
            "{}: envelope from {} observations ({}), git {}",
            out.display(),
            d.samples,
            d.source,
            d.git_revision
        ),
        format!("method: {}", d.method),
        format!("{:22} {:>24} {:>24}", "field", "before", "after"),
    ];
    let range = |e: &Option<Envelope>, i: usize| {
        e.as_ref().map_or("-".to_string(), |e| {
            format!("[{:.4}, {:.4}]", e.low[i], e.high[i])
        })
    };
    for (i, f) in layout.fields().iter().enumerate() {
        let mark = if d.clamped.iter().any(|c| c == f.name) {
            " (clamped to physical limits)"
        } else {
            ""
        };
        lines.push(format!(
            "{:22} {:>24} {:>24}{mark}",
            f.name,
            range(&old, i),
            range(&Some(new.clone()), i)
        ));
    }
    print_lines(lines)
}

pub(crate) fn train(a: TrainArgs) -> Result<ExitCode> {
    use shearguard::learn::ppo::{Algorithm, MetaConfig, PpoConfig, TrainConfig};
    let mixture = match &a.suite {
        Some(s) => shearguard::scenario::load_training_mixture(s)
            .with_context(|| format!("loading training suite `{s}`"))?,
        None => shearguard::scenario::TrainingMixture::single(
            &shearguard::scenario::load(&a.scenario)
                .with_context(|| format!("loading scenario `{}`", a.scenario))?,
        ),
    };
    let zero_shot = shearguard::scenario::load(&a.zero_shot)
        .with_context(|| format!("loading scenario `{}`", a.zero_shot))?;
    let layout = shearguard::format::obs::ObsLayout::parse(&a.layout).context("--layout")?;
    let algorithm = Algorithm::parse(&a.algo).context("--algo")?;
    let mut ppo = PpoConfig {
        threads: a.threads.max(1),
        activation: shearguard::learn::nn::Activation::parse(&a.activation)
            .context("--activation: rational-tanh | libm-tanh")?,
        ..Default::default()
    };
    ppo.critic = shearguard::learn::ppo::CriticInput::parse(&a.critic)
        .with_context(|| format!("--critic `{}`: obs | privileged", a.critic))?;
    if let Some(e) = a.envs {
        ppo.num_envs = e.max(1);
    }
    if let Some(r) = a.rollout {
        ppo.num_steps = r.max(1);
    }
    if let Some(h) = &a.hidden {
        ppo.hidden = h
            .split(',')
            .map(|w| w.trim().parse::<usize>().ok().filter(|&w| w > 0))
            .collect::<Option<Vec<_>>>()
            .with_context(|| format!("--hidden `{h}`: comma-separated positive widths"))?;
    }
    let mut env = if a.env == "operational" {
        shearguard::env::EnvConfig::operational(layout)
    } else {
        shearguard::env::EnvConfig {
            layout,
            ..Default::default()
        }
    };
    env.warning_jitter_s = a.warning_jitter.max(0.0);
    let on = |v: &Option<String>| v.as_deref().map(|s| s == "on");
    if let Some(r) = on(&a.relative_errors) {
        env.errors.relative = r;
        env.meta = if r {
            shearguard::env::MetaObjective::operational()
        } else {
            shearguard::env::MetaObjective::default()
        };
    }
    if let Some(m) = on(&a.alpha_margin) {
        env.errors.alpha_margin_rad = m.then(|| 1f64.to_radians());
    }
    if let Some(d) = a.alpha_margin_deg {
        anyhow::ensure!(
            d.is_finite() && (0.0..=6.0).contains(&d),
            "--alpha-margin-deg {d}: expected 0..6 degrees below the stick-shaker α"
        );
        anyhow::ensure!(
            on(&a.alpha_margin) != Some(false),
            "--alpha-margin-deg with --alpha-margin off: the margin belongs to the term"
        );
        env.errors.alpha_margin_rad = Some(d.to_radians());
    }
    env.action_space = shearguard::format::obs::ActionSpace::parse(&a.action_space)
        .with_context(|| format!("--action-space {}", a.action_space))?;
    if let Some(d) = on(&a.detector_warning) {
        env.detector_warning = d;
    }
    env.rta_in_loop = a.rta_in_loop == "on";
    if let Some(f) = a.speed_floor {
        anyhow::ensure!(
            f.is_finite() && f > 0.0,
            "--speed-floor {f}: expected a positive ratio to V_SR"
        );
        env.errors.speed_floor_over_vsr = Some(f);
    }
    if let Some(t) = a.thrust_rule.as_deref() {
        env.set_thrust_rule(t).context("--thrust-rule")?;
    }
    if let Some(span) = a.history_s {
        env.history = Some(
            shearguard::format::history::ObsHistory::from_span(span, a.history_stride_s)
                .context("--history-s / --history-stride-s")?,
        );
    }
    if env.action_space != shearguard::format::obs::ActionSpace::Surfaces {
        env.check_action_space().with_context(|| {
            format!("--action-space {} (add --thrust-rule off)", a.action_space)
        })?;
    }
    let cfg = TrainConfig {
        algorithm,
        env,
        ppo,
        meta: MetaConfig::default(),
        seed: a.seed,
        total_steps: a.steps,
        warm_start: match (parse_warm_start(&a.warm_start)?, a.teacher_alpha_margin_deg) {
            (ws, None) => ws,
            (None, Some(_)) => {
                anyhow::bail!("--teacher-alpha-margin-deg needs --warm-start bc or dagger")
            }
            (Some(ws), Some(d)) => {
                anyhow::ensure!(
                    d.is_finite() && d > 0.0 && d <= 10.0,
                    "--teacher-alpha-margin-deg {d}: expected a margin in (0, 10] degrees"
                );
                Some(shearguard::learn::bc::WarmStart {
                    teacher_alpha_margin_deg: Some(d),
                    ..ws
                })
            }
        },
        curriculum: (a.curriculum == "intensity").then(shearguard::learn::ppo::Curriculum::default),
        reward_weights: a
            .reward_weights
            .as_deref()
            .map(shearguard::learn::ppo::parse_reward_weights)
            .transpose()
            .map_err(|e| anyhow::anyhow!("--reward-weights: {e}"))?,
    };
    let mut files = shearguard::training::RunFiles::for_policy(&a.out, &mixture.name);
    files.resume = !a.no_resume;
    files.zero_shot = Some(zero_shot);
    files.eval_every = a.eval_every;
    if let Some(d) = &a.demonstrations {
        files.demonstrations = d.clone();
    }
    let total = cfg.total_steps;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps ({per_sec}) {msg}",
            )
            .context("progress template")?
            .progress_chars("=> "),
        );
        b
    };
    let quiet = a.quiet;
    let res = shearguard::training::run_mixture(&mixture, cfg, &files, &mut |t, l, ev| {
        bar.set_position(l.global_step.min(total));
        let eta = l.eta.iter().skip(1).map(|v| format!("{v:.3}")).collect::<Vec<_>>().join(" ");
        let msg = format!(
            "it {} ep {} R {:.1} J {:.1} surv {:.2} h {:.0} m σ {:.2} η[{}]",
            l.iteration, l.episodes, l.mean_manual_return, l.mean_meta, l.survival, l.mean_min_height_m, l.action_std, eta
        );
        bar.set_message(msg.clone());
        if quiet {
            eprintln!("{msg}");
        }
        if let Some(e) = ev {
            let line = format!(
                "eval it {} ({:.0} s): train survival {:.2}, mean min height {:.1} m; zero-shot {} min height {:.1} m",
                e.iteration,
                e.wall_s,
                e.train_survival,
                e.train_mean_min_height_m,
                if e.zero_shot_survived { "survives," } else { "FAILS," },
                e.zero_shot_min_height_m
            );
            if quiet {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        }
        let _ = t;
    })
    .context("training")?;
    bar.finish();
    if let Some(w) = &res.warm_start {
        println!(
            "warm start: {} teacher episodes ({} survived, mean height lost {:.1} m), {} rows{} in {:.0} s; action MSE {:.4} -> {:.4}; report {}",
            w.episodes,
            w.survived,
            w.mean_height_loss_m,
            w.rows,
            if w.from_file { " read back" } else { "" },
            w.demonstrations_wall_s,
            w.mse_per_epoch.first().copied().unwrap_or(f64::NAN),
            w.mse_per_epoch.last().copied().unwrap_or(f64::NAN),
            files.warm_start_report.display()
        );
    }
    println!(
        "wrote {} ({} iterations, {:.1} s this process{}); curve {}, evaluations {}",
        files.out.display(),
        res.log.len(),
        res.wall_s,
        if res.resumed { ", resumed" } else { "" },
        files.curve.display(),
        files.evals.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `train-report`: the learning-curve and η figures of a directory of runs.
pub(crate) fn train_report(runs: &Path, out: &Path, smooth: usize) -> Result<ExitCode> {
    let curves = shearguard::training::learning_figures(runs, out, smooth)
        .context("drawing the learning curves")?;
    for c in &curves {
        let n = c.meta.len();
        let tail = |v: &[f64]| {
            let w = &v[n.saturating_sub(20)..];
            w.iter().filter(|x| x.is_finite()).sum::<f64>() / w.len().max(1) as f64
        };
        println!(
            "{} seed {}: {} iterations, last-20 mean return {:.1}, J {:.1}, survival {:.3}",
            c.algorithm,
            c.seed,
            n,
            tail(&c.manual_return),
            tail(&c.meta),
            tail(&c.survival)
        );
    }
    println!(
        "wrote {}/learning-curves.png|svg and eta.png|svg",
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `--warm-start off | bc[:DRAWS[:EVALUATIONS]] |
/// dagger[:DRAWS[:EVALUATIONS[:ITERATIONS[:STUDENT_DRAWS[:REPLAN_EVALUATIONS]]]]]`.
fn parse_warm_start(spec: &str) -> Result<Option<shearguard::learn::bc::WarmStart>> {
    const FORMS: &str = "`off`, `bc[:DRAWS[:EVALUATIONS]]` or \
                         `dagger[:DRAWS[:EVALUATIONS[:ITERATIONS[:STUDENT_DRAWS[:REPLAN_EVALUATIONS]]]]]`";
    let mut it = spec.split(':');
    let dagger = match it.next() {
        Some("off") if spec == "off" => return Ok(None),
        Some("bc") => false,
        Some("dagger") => true,
        _ => anyhow::bail!("--warm-start `{spec}`: expected {FORMS}"),
    };
    let mut ws = shearguard::learn::bc::WarmStart::default();
    let num = |name: &str, v: Option<&str>, into: &mut usize| -> Result<()> {
        if let Some(v) = v {
            *into = v
                .parse::<usize>()
                .ok()
                .filter(|&n| n > 0)
                .with_context(|| {
                    format!("--warm-start `{spec}`: {name} `{v}` is not a positive integer")
                })?;
        }
        Ok(())
    };
    num("DRAWS", it.next(), &mut ws.draws)?;
    num("EVALUATIONS", it.next(), &mut ws.teacher_evaluations)?;
    if dagger {
        let mut d = shearguard::learn::dagger::Dagger::default();
        num("ITERATIONS", it.next(), &mut d.iterations)?;
        num("STUDENT_DRAWS", it.next(), &mut d.student_draws)?;
        num("REPLAN_EVALUATIONS", it.next(), &mut d.evaluations)?;
        if d.evaluations < 10 {
            anyhow::bail!("--warm-start `{spec}`: REPLAN_EVALUATIONS must be at least 10");
        }
        ws.dagger = Some(d);
    }
    if it.next().is_some() {
        anyhow::bail!("--warm-start `{spec}`: expected {FORMS}");
    }
    Ok(Some(ws))
}
