//! `alerts`: the detector's warnings on a suite flown passively (nuisance rate, lead time,
//! missed alerts), the default detector beside the paper's trigger.

use super::*;

#[derive(Args)]
pub(crate) struct AlertsArgs {
    /// Suite names or paths (e.g. nuisance, ops-test, F-sensed, F).
    #[arg(long, value_delimiter = ',', required = true)]
    suite: Vec<String>,
    /// Output directory: one SUITE/alerts.csv, SUITE/summary.md, SUITE/summary.json each.
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
}

pub(crate) fn alerts_cmd(a: AlertsArgs) -> Result<ExitCode> {
    use shearguard::eval::alerts;
    for name in &a.suite {
        let (suite, _) =
            scenario::load_suite(name).with_context(|| format!("loading suite `{name}`"))?;
        let cases = suite.expand();
        let rows = alerts::alert_cases(&cases, a.jobs)
            .with_context(|| format!("flying suite `{name}`"))?;
        let s = alerts::summarise(&suite.name, &rows);
        let dir = a.out.join(&suite.name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        shearguard::fsutil::write_atomic_buffered(&dir.join("alerts.csv"), |w| {
            alerts::write_csv(&rows, w)
        })
        .with_context(|| format!("writing {}", dir.join("alerts.csv").display()))?;
        let md = alerts::summary_markdown(&s);
        shearguard::fsutil::write_atomic(&dir.join("summary.md"), md.as_bytes())
            .with_context(|| format!("writing {}", dir.join("summary.md").display()))?;
        let json = serde_json::to_string_pretty(&s)? + "\n";
        shearguard::fsutil::write_atomic(&dir.join("summary.json"), json.as_bytes())
            .with_context(|| format!("writing {}", dir.join("summary.json").display()))?;
        print!("{md}");
        println!("wrote {}", dir.display());
    }
    Ok(ExitCode::SUCCESS)
}
