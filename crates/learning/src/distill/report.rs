//! Writing what the pipeline ([`super::pipeline`]) produced: the SOP file, the report
//! (`SOP.md`, `report.md`, tables, `patterns.csv`, `trees.txt`) and the figures
//! ([`super::figures`], drawn from the pipeline's data). The pipeline itself returns data and
//! imports neither this module nor the figures.

use super::control_modes as modes;
use super::figures;
use super::pipeline::{DistillOutcome, PipelineError};
use crate::eval::campaign::{self, RunMetrics};
use shearguard_core::fsutil::write_atomic;
use shearguard_guidance::format::sop::Sop;
use std::path::Path;

/// Draw a figure into a temporary sibling and rename it into place
/// ([`shearguard_core::fsutil::write_atomic_with`]).
fn figure_atomic(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), crate::plot::PlotError>,
) -> Result<(), PipelineError> {
    shearguard_core::fsutil::write_atomic_with(
        path,
        |tmp| draw(tmp).map_err(PipelineError::from),
        |path, source| PipelineError::Io { path, source },
    )
}

/// Write the SOP to `sop_path` and the report to `dir`: `SOP.md` (for pilots), `report.md`,
/// `distill.json`, `patterns.csv`, `fidelity.md` / `fidelity.json`, `closed_loop.md` /
/// `closed_loop.json` / `closed_loop_metrics.csv`, `trees.txt`, and `figures/` (Fig. 10 and
/// Fig. 11 analogues, PNG and SVG). The figures first: if one fails, nothing is written.
///
/// # Errors
/// [`PipelineError`] naming the file.
pub fn write_outputs(o: &DistillOutcome, sop_path: &Path, dir: &Path) -> Result<(), PipelineError> {
    let figs = dir.join("figures");
    for ext in ["png", "svg"] {
        if let Some(f) = &o.fig10 {
            figure_atomic(&figs.join(format!("fig10_reconstruction.{ext}")), |p| {
                figures::fig10(p, f, &o.sop.title)
            })?;
        }
        let names = o.pilot_feature_names();
        figure_atomic(&figs.join(format!("fig11_sop_tree.{ext}")), |p| {
            figures::rules_tree(p, o)
        })?;
        figure_atomic(&figs.join(format!("fig11_mode_tree.{ext}")), |p| {
            figures::mode_tree(p, &o.mode_tree, &o.instruments, &names)
        })?;
    }
    let sop_text = o.sop.to_toml_string();
    // Read back what is written: the file must be what the follower and the daemon accept.
    Sop::parse(&sop_text, &sop_path.display().to_string())?;
    write_atomic(sop_path, sop_text.as_bytes())?;
    write_atomic(&dir.join("sop.toml"), sop_text.as_bytes())?;
    write_atomic(&dir.join("SOP.md"), o.sop.render_markdown().as_bytes())?;
    write_atomic(&dir.join("report.md"), o.report_markdown().as_bytes())?;
    write_atomic(
        &dir.join("distill.json"),
        serde_json::to_string_pretty(&o.to_json())
            .unwrap_or_default()
            .as_bytes(),
    )?;
    write_atomic(
        &dir.join("patterns.csv"),
        modes::patterns_csv(&o.patterns).as_bytes(),
    )?;
    let fid = serde_json::json!({
        "teacher_states": o.teacher_states,
        "sop_states": o.sop_states,
        "mode_tree_accuracy_teacher_states": o.mode_accuracy,
        "iterates": o.iterates,
    });
    write_atomic(
        &dir.join("fidelity.json"),
        serde_json::to_string_pretty(&fid)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    let md = o.report_markdown();
    let fid_md = md
        .split("## Open-loop fidelity")
        .nth(1)
        .and_then(|r| r.split("\n## Closed loop\n").next())
        .map(|r| format!("## Open-loop fidelity{r}"))
        .unwrap_or_default();
    write_atomic(&dir.join("fidelity.md"), fid_md.as_bytes())?;
    write_atomic(
        &dir.join("closed_loop.md"),
        o.closed_loop_markdown().as_bytes(),
    )?;
    let cl: Vec<_> = o
        .closed_loop
        .iter()
        .map(|g| serde_json::json!({"name": g.name, "cases": g.cases, "summary": g.summary}))
        .collect();
    write_atomic(
        &dir.join("closed_loop.json"),
        serde_json::to_string_pretty(&cl)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    let rows: Vec<RunMetrics> = o.closed_loop.iter().flat_map(|g| g.rows.clone()).collect();
    let mut buf = Vec::new();
    campaign::write_metrics_csv(&rows, &mut buf).map_err(|source| PipelineError::Io {
        path: dir.join("closed_loop_metrics.csv"),
        source,
    })?;
    write_atomic(&dir.join("closed_loop_metrics.csv"), &buf)?;
    write_atomic(&dir.join("trees.txt"), o.trees_text().as_bytes())?;
    Ok(())
}
