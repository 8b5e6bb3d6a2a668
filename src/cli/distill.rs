//! `distill` and `signal`: policy → SOP, and the distillation tools on users' CSV files.

use super::*;

#[derive(Subcommand)]
pub(crate) enum SignalCommand {
    /// Wavelet-denoise columns of a CSV (db4, PyWavelets 'symmetric', soft threshold); the
    /// other columns are copied unchanged.
    Denoise(SignalDenoiseArgs),
    /// Multichannel SSA of columns of a CSV (W-MSSA with --denoise), replaced by the
    /// reconstruction; the other columns are copied unchanged.
    Mssa(SignalMssaArgs),
    /// Fit a CART tree (scikit-learn-exact, random_state=0) to a CSV; print its rules
    /// (sklearn export_text) or, with --json, the whole tree.
    Tree(SignalTreeArgs),
    /// PrefixSpan over a sequence file (one sequence per line, items separated by commas or
    /// spaces).
    Prefixspan(SignalPrefixspanArgs),
}

#[derive(Args)]
struct SignalIoArgs {
    /// Input CSV with a header row (e.g. a `simulate --out` trajectory).
    #[arg(long = "in", value_name = "FILE")]
    input: PathBuf,
    /// Output CSV (written atomically).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Columns to process, comma separated [default: throttle,elevator_deg,aileron_deg,rudder_deg].
    #[arg(long, value_delimiter = ',')]
    columns: Vec<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct SignalWaveletArgs {
    /// Wavelet decomposition level.
    #[arg(long, default_value_t = 3)]
    level: usize,
    /// Threshold: universal (σ from the finest band, one λ) or level-dependent (σ_j, λ_j).
    #[arg(long, value_enum, default_value_t = ThresholdRuleArg::Universal)]
    rule: ThresholdRuleArg,
}

impl SignalWaveletArgs {
    fn config(&self) -> shearguard::distill::dwt::DenoiseConfig {
        use shearguard::distill::dwt::{DenoiseConfig, ThresholdRule};
        DenoiseConfig {
            level: self.level,
            rule: match self.rule {
                ThresholdRuleArg::Universal => ThresholdRule::Universal,
                ThresholdRuleArg::LevelDependent => ThresholdRule::LevelDependent,
            },
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ThresholdRuleArg {
    Universal,
    LevelDependent,
}

#[derive(Args)]
pub(crate) struct SignalDenoiseArgs {
    #[command(flatten)]
    io: SignalIoArgs,
    #[command(flatten)]
    wavelet: SignalWaveletArgs,
}

#[derive(Args)]
pub(crate) struct SignalMssaArgs {
    #[command(flatten)]
    io: SignalIoArgs,
    /// Window L in samples.
    #[arg(long, default_value_t = 40)]
    window: usize,
    /// Keep exactly N leading components.
    #[arg(long, value_name = "N", conflicts_with_all = ["energy", "gavish_donoho"])]
    components: Option<usize>,
    /// Keep the fewest components holding this fraction of the energy [default: 0.95].
    #[arg(long, value_name = "FRACTION", conflicts_with = "gavish_donoho")]
    energy: Option<f64>,
    /// Keep the singular values ≥ 2.858·median (Gavish–Donoho).
    #[arg(long)]
    gavish_donoho: bool,
    /// Embed the raw values (default: each column centred and scaled to unit std, undone after).
    #[arg(long)]
    raw: bool,
    /// Wavelet-denoise each column first (W-MSSA), with --level and --rule.
    #[arg(long)]
    denoise: bool,
    #[command(flatten)]
    wavelet: SignalWaveletArgs,
}

#[derive(Args)]
pub(crate) struct SignalTreeArgs {
    /// Input CSV with a header row.
    #[arg(long = "in", value_name = "FILE")]
    input: PathBuf,
    /// Target column (class labels 0, 1, 2, … unless --regression).
    #[arg(long)]
    target: String,
    /// Feature columns, comma separated [default: every other column except --weights].
    #[arg(long, value_delimiter = ',')]
    features: Vec<String>,
    /// Sample-weight column.
    #[arg(long)]
    weights: Option<String>,
    /// Squared-error regression tree instead of a Gini classifier.
    #[arg(long)]
    regression: bool,
    /// Maximum depth.
    #[arg(long, default_value_t = 3)]
    max_depth: usize,
    /// Minimum samples to split a node.
    #[arg(long, default_value_t = 2)]
    min_samples_split: usize,
    /// Minimum samples in a leaf.
    #[arg(long, default_value_t = 1)]
    min_samples_leaf: usize,
    /// Grow best-first to at most this many leaves.
    #[arg(long)]
    max_leaf_nodes: Option<usize>,
    /// Decimals in the printed rules.
    #[arg(long, default_value_t = 2)]
    decimals: usize,
    /// Print the fitted tree (every node) and the rules as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub(crate) struct SignalPrefixspanArgs {
    /// Sequence file: one sequence per line, items separated by commas or spaces.
    #[arg(long = "in", value_name = "FILE")]
    input: PathBuf,
    /// Minimum support (number of sequences).
    #[arg(long)]
    min_support: usize,
    /// Maximum pattern length.
    #[arg(long, default_value_t = 1000)]
    max_len: usize,
    /// Consecutive pattern items at most this many positions apart (1 = adjacent).
    #[arg(long)]
    max_gap: Option<usize>,
    /// Only closed patterns.
    #[arg(long)]
    closed: bool,
    /// JSON output.
    #[arg(long)]
    json: bool,
}

fn read_signal_table(path: &Path) -> Result<shearguard::distill::signal_io::Table> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(shearguard::distill::signal_io::parse_table(&text, path)?)
}

fn fmt_list(v: &[f64], n: usize) -> String {
    let s: Vec<String> = v
        .iter()
        .take(n)
        .map(|x| {
            if *x == 0.0 || x.abs() >= 0.01 {
                format!("{x:.6}")
            } else {
                format!("{x:.3e}")
            }
        })
        .collect();
    let more = if v.len() > n { ", …" } else { "" };
    format!("[{}{more}]", s.join(", "))
}

pub(crate) fn signal_cmd(command: SignalCommand) -> Result<ExitCode> {
    use shearguard::distill::cart::TreeParams;
    use shearguard::distill::mssa::{ComponentRule, MssaConfig};
    use shearguard::distill::signal_io;
    match command {
        SignalCommand::Denoise(a) => {
            let (input, cfg) = (&a.io.input, a.wavelet.config());
            let mut table = read_signal_table(input)?;
            let cols = table.resolve(input, Some(&a.io.columns))?;
            let reports = signal_io::denoise_table(&mut table, input, &cols, &cfg)?;
            write_atomic_buffered(&a.io.out, |w| table.write(w))?;
            if a.io.json {
                println!("{}", serde_json::to_string_pretty(&reports)?);
            } else {
                print_lines(reports.iter().map(|r| {
                    format!(
                        "{}: sigma {} lambda {} (bands cD{}..cD1)",
                        r.column,
                        fmt_list(&r.sigma, 16),
                        fmt_list(&r.lambda, 16),
                        r.sigma.len()
                    )
                }))?;
            }
        }
        SignalCommand::Mssa(a) => {
            let input = &a.io.input;
            let components = match (a.components, a.energy, a.gavish_donoho) {
                (Some(r), _, _) => ComponentRule::Fixed { r },
                (_, _, true) => ComponentRule::GavishDonoho,
                (_, Some(fraction), _) => ComponentRule::Energy { fraction },
                _ => MssaConfig::default().components,
            };
            let cfg = MssaConfig {
                window: a.window,
                components,
                standardize: !a.raw,
            };
            let den = a.denoise.then(|| a.wavelet.config());
            let mut table = read_signal_table(input)?;
            let cols = table.resolve(input, Some(&a.io.columns))?;
            let t0 = std::time::Instant::now();
            let rep = signal_io::mssa_table(&mut table, input, &cols, &cfg, den.as_ref())?;
            let elapsed = t0.elapsed();
            write_atomic_buffered(&a.io.out, |w| table.write(w))?;
            if a.io.json {
                println!("{}", serde_json::to_string_pretty(&rep)?);
            } else {
                let mut lines = Vec::new();
                if let Some((_, d)) = &rep.denoise {
                    for r in d {
                        lines.push(format!(
                            "denoise {}: sigma {} lambda {}",
                            r.column,
                            fmt_list(&r.sigma, 16),
                            fmt_list(&r.lambda, 16)
                        ));
                    }
                }
                lines.push(format!(
                    "MSSA of {} ({} samples, window {}{}): r = {} of {} components, energy {:.6}",
                    rep.columns.join(","),
                    table.rows.len(),
                    cfg.window,
                    if cfg.standardize {
                        ", standardised"
                    } else {
                        ", raw"
                    },
                    rep.components,
                    rep.singular_values.len(),
                    rep.energy_fraction
                ));
                lines.push(format!(
                    "singular values {}",
                    fmt_list(&rep.singular_values, 10)
                ));
                lines.push(format!("time {:.1} ms", elapsed.as_secs_f64() * 1e3));
                print_lines(lines)?;
            }
        }
        SignalCommand::Tree(a) => {
            let input = &a.input;
            let table = read_signal_table(input)?;
            let data = signal_io::tree_data(
                &table,
                input,
                &a.target,
                Some(&a.features),
                a.weights.as_deref(),
            )?;
            let params = TreeParams {
                max_depth: a.max_depth,
                min_samples_split: a.min_samples_split,
                min_samples_leaf: a.min_samples_leaf,
                max_leaf_nodes: a.max_leaf_nodes,
            };
            let rep = signal_io::fit_tree_report(
                &table,
                input,
                &a.target,
                &data,
                a.regression,
                &params,
                a.decimals,
            )
            .with_context(|| format!("fitting a tree to {}", input.display()))?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&rep)?);
            } else {
                print!("{}", rep.export_text);
                println!("depth {}, {} leaves", rep.depth, rep.n_leaves);
            }
        }
        SignalCommand::Prefixspan(a) => {
            let text = std::fs::read_to_string(&a.input)
                .with_context(|| format!("reading {}", a.input.display()))?;
            let db = signal_io::parse_sequences(&text);
            let rep =
                signal_io::prefixspan_report(&db, a.min_support, a.max_len, a.max_gap, a.closed);
            if a.json {
                println!("{}", serde_json::to_string_pretty(&rep)?);
            } else {
                print_lines(
                    rep.patterns
                        .iter()
                        .map(|p| format!("{} {}", p.support, p.items.join(" "))),
                )?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Args)]
pub(crate) struct DistillArgs {
    /// The teacher: an ONNX policy file (`policies/ar-ppo.onnx`, flown as `onnx:PATH`: under
    /// the run-time assurance monitor) or any controller spec (`procedure`, `optimal:100`,
    /// `pid`, `onnx:PATH`, `onnx-bare:PATH` for the bare policy); recorded in the SOP's
    /// provenance as `teacher`.
    #[arg(long)]
    policy: String,
    /// Evaluation suite (name or path); also the training cases unless --episodes is given.
    #[arg(long)]
    suite: String,
    /// Train on N seeded draws of --scenario's [randomize] ranges instead of the suite's cases.
    #[arg(long, default_value_t = 0)]
    episodes: usize,
    /// Scenario of the --episodes draws.
    #[arg(long, default_value = "paper-nominal")]
    scenario: String,
    /// Seed of the draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Closed-loop (DAgger) iterations.
    #[arg(long, default_value_t = 3)]
    dagger_iters: usize,
    /// Add the angle of attack to the inputs (assumes an AoA indicator).
    #[arg(long)]
    with_alpha: bool,
    /// Add the F-factor to the inputs.
    #[arg(long)]
    with_f_factor: bool,
    /// Rules from the pitch-target regression tree or from the mode classification tree.
    #[arg(long, value_parser = ["pitch-target", "modes"], default_value = "pitch-target")]
    rules: String,
    /// The pitch target label is the teacher's target this far ahead, s (the attitude it is
    /// heading for).
    #[arg(long, default_value_t = 0.0)]
    target_lookahead_s: f64,
    /// Extra training weight of the samples within 2° of the stick-shaker α (0: uniform; the
    /// default 4 gives them 5 times the weight of the others).
    #[arg(long, default_value_t = 4.0)]
    critical_weight: f64,
    /// Tree depth limit (≤ 4).
    #[arg(long, default_value_t = 4)]
    max_depth: usize,
    /// Tree leaf limit (≤ 8).
    #[arg(long, default_value_t = 8)]
    max_leaves: usize,
    /// Minimum leaf size, fraction of the samples.
    #[arg(long, default_value_t = 0.02)]
    min_leaf_fraction: f64,
    /// Baselines flown next to the teacher and the SOP (comma-separated specs; empty: none).
    #[arg(long, default_value = "procedure,optimal:100")]
    baselines: String,
    /// Scenarios flown zero-shot besides the suite (comma-separated).
    #[arg(long, default_value = "paper-nominal,paper-severe")]
    zero_shot: String,
    /// Skip the closed-loop comparison.
    #[arg(long)]
    no_eval: bool,
    /// Windshear warning: at the scenario's fixed time or from the detector.
    #[arg(long, value_enum, default_value_t = WarningArg::Fixed)]
    warning: WarningArg,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
    /// The SOP file to write (the default is under out/, never a shipped file; a shipped one,
    /// e.g. policies/sop.toml, is overwritten only when named here).
    #[arg(long, default_value = "out/distill/sop.toml")]
    out: PathBuf,
    /// The report directory (SOP.md, report.md, figures, patterns.csv, fidelity and closed-loop
    /// tables as Markdown and JSON).
    #[arg(long)]
    report: PathBuf,
}

pub(crate) fn distill_cmd(a: DistillArgs) -> Result<ExitCode> {
    use shearguard::distill::pipeline::{self, DistillConfig, RulesFrom, Teacher};
    use shearguard::distill::report;
    let list = |s: &str| -> Vec<String> {
        s.split(',')
            .map(str::trim)
            .filter(|x| !x.is_empty())
            .map(str::to_string)
            .collect()
    };
    let mut cfg = DistillConfig::new(Teacher::parse(&a.policy), &a.suite);
    cfg.episodes = a.episodes;
    cfg.scenario = a.scenario;
    cfg.seed = a.seed;
    cfg.dagger_iters = a.dagger_iters;
    cfg.with_alpha = a.with_alpha;
    cfg.with_f_factor = a.with_f_factor;
    cfg.rules_from = if a.rules == "modes" {
        RulesFrom::Modes
    } else {
        RulesFrom::PitchTarget
    };
    cfg.max_depth = a.max_depth;
    cfg.target_lookahead_s = a.target_lookahead_s;
    cfg.critical_weight = a.critical_weight;
    cfg.max_leaves = a.max_leaves;
    cfg.min_leaf_fraction = a.min_leaf_fraction;
    cfg.baselines = list(&a.baselines);
    cfg.zero_shot = list(&a.zero_shot);
    cfg.evaluate = !a.no_eval;
    cfg.warning = a.warning.into();
    cfg.jobs = a.jobs;
    let o = pipeline::distill(&cfg).with_context(|| format!("distilling `{}`", a.policy))?;
    report::write_outputs(&o, &a.out, &a.report)?;
    print_lines(o.sop.advisory_lines())?;
    eprintln!(
        "distill: {} rules (tree depth {}, {} leaves), iterate {} of {}; fidelity on the teacher's states {:.2} deg MAE, {:.1} % thrust agreement; {:.1} s; SOP {}, report {}",
        o.sop.rules.len(),
        o.rules_tree.depth(),
        o.rules_tree.n_leaves(),
        o.selected,
        cfg.dagger_iters,
        o.teacher_states.pitch_mae_deg,
        100.0 * o.teacher_states.thrust_agreement,
        o.timings.total_s,
        a.out.display(),
        a.report.display()
    );
    for g in &o.closed_loop {
        for r in &g.summary.overall {
            eprintln!(
                "  {:<28} {:<24} survival {:5.1} % ({}/{}), min height mean {:.1} m, worst {:.1} m",
                g.name,
                r.controller,
                100.0 * r.survival_rate,
                r.survived,
                r.runs,
                r.min_height_mean_m,
                r.min_height_worst_m
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
