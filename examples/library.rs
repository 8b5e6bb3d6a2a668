//! Using shearguard as a library: fly one scenario with two controllers, then run a small
//! campaign over a suite and print its summary.
//!
//! ```sh
//! cargo run --release --example library
//! ```
//!
//! Everything here is SI (m, s, rad); the names carry the unit. The same calls are what
//! `shearguard simulate` and `shearguard evaluate` make.

use anyhow::{Context, Result};
use shearguard::control;
use shearguard::episode::{self, WarningMode};
use shearguard::eval::campaign::{self, CampaignSpec};
use shearguard::scenario;

fn main() -> Result<()> {
    // 1. One encounter: the paper's severe microburst (embedded, so this works from any
    //    directory), flown by the FAA/Boeing recovery procedure and by a fixed law.
    let sc = scenario::load("paper-severe").context("loading paper-severe")?;
    for spec in ["procedure", "toga-pitch:8"] {
        let mut c = control::build_for(spec, &sc)?;
        let flight = episode::fly(&sc, c.as_mut(), WarningMode::Fixed, None);
        let m = &flight.episode.metrics;
        println!(
            "{spec:<14} {:<9} lowest {:6.1} m, slowest {:5.1} m/s, max alpha {:5.2} deg",
            flight.episode.outcome.label(),
            m.min_height_m,
            m.min_airspeed_mps,
            m.max_alpha_rad.to_degrees(),
        );
    }

    // 2. A small campaign: three cases (the embedded light, moderate and severe scenarios as
    //    they are), two controllers, the warning at the scenario's fixed time. A suite file
    //    gives its cases with `scenario::load_suite("F")?.0.expand()`.
    let cases = ["light", "moderate", "severe"]
        .iter()
        .map(|name| scenario::SuiteCase {
            id: name.to_string(),
            base: name.to_string(),
            overrides: scenario::Overrides::default(),
            location: None,
        })
        .collect();
    let spec = CampaignSpec {
        controllers: vec!["procedure".into(), "pid".into()],
        cases,
        warning: WarningMode::Fixed,
        jobs: 0,
        shard: None,
        seeds_per_case: 1,
    };
    let result = campaign::run(&spec, false)?;
    let summary = campaign::summarize(&result.rows);
    println!(
        "\ncampaign: {} runs in {:.2} s ({:.0} runs/s on {} threads)",
        result.rows.len(),
        result.wall_s,
        result.runs_per_s,
        result.jobs
    );
    for row in &summary.overall {
        println!(
            "{:<10} survived {}/{} ({:.0} %, 95 % CI {:.0}–{:.0} %), mean lowest height {:.1} m",
            row.controller,
            row.survived,
            row.runs,
            100.0 * row.survival_rate,
            100.0 * row.survival_ci95[0],
            100.0 * row.survival_ci95[1],
            row.min_height_mean_m
        );
    }
    Ok(())
}
