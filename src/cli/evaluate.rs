//! `evaluate` (run and merge): campaigns over suites, their files and figures.

use super::*;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct EvaluateArgs {
    #[command(subcommand)]
    command: Option<EvaluateCommand>,
    #[command(flatten)]
    run: EvaluateRunArgs,
}

#[derive(Subcommand)]
enum EvaluateCommand {
    /// Merge shard directories (their metrics.csv: identical headers, no run twice, each case
    /// index naming one case), then recompute the summary and the metric figures.
    Merge {
        /// The shard output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Write no figures.
        #[arg(long)]
        no_figures: bool,
    },
}

#[derive(Args)]
struct EvaluateRunArgs {
    /// Comma-separated controller specs `NAME[:ARGS]` (hold, toga-pitch:DEG[:RATE_DEGPS],
    /// pid[:PITCH_DEG], procedure, pilot[:SEED], optimal[:EVALUATIONS], onnx:PATH (monitored),
    /// onnx-bare:PATH, rta:SPEC, ...).
    #[arg(long, value_delimiter = ',', required = true)]
    controllers: Vec<String>,
    /// Suite name (embedded, e.g. F) or path (e.g. scenarios/suites/F.toml).
    #[arg(long, required = true)]
    suite: Option<String>,
    /// Output directory.
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    /// Worker threads (default: all logical CPUs).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only the cases with index % N == I (merge the shards with `evaluate merge`).
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Windshear warning: at the scenario's fixed time (the paper's 10 s) or from the detector.
    #[arg(long, value_enum, default_value_t = WarningArg::Fixed)]
    warning: WarningArg,
    /// Runs per (case, controller): the case's turbulence seed (0 without turbulence), then
    /// seeds derived from it.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    seeds_per_case: u64,
    /// Write no figures (and skip the paper-nominal/paper-severe flights).
    #[arg(long)]
    no_figures: bool,
    /// Fly N draws of the suite read as a training distribution (its parts picked by weight,
    /// each drawn from its [part.randomize] ranges; episode seeds 0x0EA1_0001..) instead of its
    /// grid: e.g. the baselines on ops-train.
    #[arg(long, value_name = "N")]
    draws: Option<u64>,
    /// No progress bar on stderr.
    #[arg(long)]
    no_progress: bool,
    /// Run-time assurance around the policies: `on` (default; `onnx:PATH` is bounded by the
    /// monitor) or `off` (the bare policies, named `onnx-bare:PATH` in the files; the
    /// paper-protocol reproduction).
    #[arg(long, value_enum, default_value_t = RtaArg::On)]
    rta: RtaArg,
}

pub(crate) fn evaluate_cmd(a: EvaluateArgs) -> Result<ExitCode> {
    match a.command {
        Some(EvaluateCommand::Merge {
            dirs,
            out,
            no_figures,
        }) => evaluate_merge(&dirs, &out, no_figures),
        None => evaluate_run(a.run),
    }
}

fn evaluate_run(a: EvaluateRunArgs) -> Result<ExitCode> {
    let suite_arg = a.suite.context("--suite is required")?;
    let out = a.out.context("--out is required")?;
    let (suite, path) =
        scenario::load_suite(&suite_arg).with_context(|| format!("loading suite `{suite_arg}`"))?;
    let cases = match a.draws {
        Some(n) => scenario::load_training_mixture(&suite_arg)
            .with_context(|| format!("loading suite `{suite_arg}` as a training distribution"))?
            .draw_cases((1..=n).map(|k| campaign::DRAW_SEED_BASE + k)),
        None => suite.expand(),
    };
    let spec = CampaignSpec {
        controllers: a.controllers.iter().map(|c| a.rta.apply(c)).collect(),
        cases,
        warning: a.warning.into(),
        jobs: a.jobs.unwrap_or(0),
        shard: a.shard,
        seeds_per_case: usize::try_from(a.seeds_per_case).context("--seeds-per-case")?,
    };
    campaign::check_controllers(&spec.controllers).context("--controllers")?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let result = campaign::run(&spec, !a.no_progress)
        .with_context(|| format!("suite {}", path.display()))?;
    eprintln!(
        "{} runs ({} cases x {} controllers x {} seeds) in {:.1} s: {:.1} runs/s on {} threads",
        result.rows.len(),
        result.cases,
        spec.controllers.len(),
        spec.seeds_per_case,
        result.wall_s,
        result.runs_per_s,
        result.jobs
    );
    let info = CampaignInfo::new(
        &format!("{} ({})", suite.name, path.display()),
        &spec,
        &result,
    );
    let paper = if a.no_figures {
        None
    } else {
        Some(
            figures::fly_paper(
                figures::PAPER_SCENARIOS,
                &spec.controllers,
                spec.warning,
                spec.jobs,
            )
            .context("flying the paper scenarios for the time-history figures")?,
        )
    };
    write_evaluation(
        &out,
        &result.rows,
        Some(info),
        paper.as_deref(),
        !a.no_figures,
    )
}

fn evaluate_merge(dirs: &[PathBuf], out: &Path, no_figures: bool) -> Result<ExitCode> {
    let mut files = Vec::new();
    let mut infos = Vec::new();
    for d in dirs {
        let p = d.join("metrics.csv");
        files.push((p.clone(), campaign::read_metrics_csv(&p)?));
        let j = d.join("campaign.json");
        if j.is_file() {
            let text =
                std::fs::read_to_string(&j).with_context(|| format!("reading {}", j.display()))?;
            let info: CampaignInfo =
                serde_json::from_str(&text).with_context(|| format!("{}", j.display()))?;
            infos.push(info);
        }
    }
    let rows = campaign::merge(&files)?;
    // Timing and provenance only when every part has them.
    let info = (infos.len() == dirs.len()).then(|| {
        let mut i = CampaignInfo::merged(&infos, rows.len());
        let mut cases: Vec<usize> = rows.iter().map(|r| r.case_index).collect();
        cases.dedup();
        i.cases = cases.len();
        i.controllers = campaign::controllers_of(&rows);
        i
    });
    eprintln!("merged {} runs from {} directories", rows.len(), dirs.len());
    write_evaluation(out, &rows, info, None, !no_figures)
}

/// Write one figure as PNG and SVG (atomically each).
fn write_figure(
    dir: &Path,
    stem: &str,
    draw: &dyn Fn(&Path) -> std::result::Result<(), plot::PlotError>,
) -> Result<()> {
    for ext in ["png", "svg"] {
        plot_atomic(&dir.join(format!("{stem}.{ext}")), |tmp| Ok(draw(tmp)?))?;
    }
    Ok(())
}

/// metrics.csv first (the expensive result), then summary.md, campaign.json and the figures.
fn write_evaluation(
    out: &Path,
    rows: &[campaign::RunMetrics],
    info: Option<CampaignInfo>,
    paper: Option<&[figures::PaperFlights]>,
    with_figures: bool,
) -> Result<ExitCode> {
    write_atomic_buffered(&out.join("metrics.csv"), |w| {
        campaign::write_metrics_csv(rows, w)
    })?;
    let mut summary = campaign::summarize(rows);
    summary.campaign = info.clone();
    let md = summary.to_markdown();
    write_atomic_buffered(&out.join("summary.md"), |w| w.write_all(md.as_bytes()))?;
    if let Some(i) = &info {
        let json = serde_json::to_string_pretty(i)?;
        write_atomic_buffered(&out.join("campaign.json"), |w| writeln!(w, "{json}"))?;
    }
    if with_figures {
        let dir = out.join("figures");
        for pf in paper.unwrap_or_default() {
            let name = &pf.scenario.name;
            write_figure(&dir, &format!("{name}-states"), &|p| {
                figures::states_figure(p, pf)
            })?;
            write_figure(&dir, &format!("{name}-actions"), &|p| {
                figures::actions_figure(p, pf)
            })?;
        }
        write_figure(&dir, "min-height-vs-downdraft", &|p| {
            figures::min_height_figure(p, rows)
        })?;
        write_figure(&dir, "survival-vs-downdraft", &|p| {
            figures::survival_figure(p, &summary)
        })?;
    }
    print_lines(md.lines().map(str::to_string))?;
    Ok(ExitCode::SUCCESS)
}
