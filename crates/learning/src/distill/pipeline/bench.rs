//! `shearguard bench distill`: the pipeline's stages timed on a fixed workload.

use super::*;

/// Result of `bench distill`.
#[derive(Debug, Clone, Serialize)]
pub struct DistillBench {
    /// Teacher.
    pub teacher: String,
    /// Episodes flown (seeded draws of paper-nominal, until enough escapes were kept).
    pub episodes: usize,
    /// Escapes kept and distilled.
    pub kept: usize,
    /// Samples.
    pub samples: usize,
    /// Teacher rollouts, s (timed separately).
    pub rollouts_s: f64,
    /// W-MSSA and labels, s.
    pub wmssa_s: f64,
    /// Modes and PrefixSpan, s.
    pub patterns_s: f64,
    /// CART (rules, modes and trigger trees) and the SOP, s.
    pub cart_s: f64,
    /// W-MSSA + modes + PrefixSpan + CART, s (the distillation proper).
    pub distill_s: f64,
    /// Worker threads.
    pub jobs: usize,
    /// Rules.
    pub rules: usize,
    /// Machine.
    pub machine: String,
    /// Git revision.
    pub git_revision: String,
}

/// Distil `episodes` successful escapes of `teacher` on seeded draws of paper-nominal, end to end
/// without the closed-loop parts: the rollouts are timed separately from W-MSSA + modes +
/// PrefixSpan + CART.
///
/// # Errors
/// As [`distill`].
pub fn bench(teacher: &str, episodes: usize, jobs: usize) -> Result<DistillBench, PipelineError> {
    let mut cfg = DistillConfig::new(Teacher::parse(teacher), "F");
    cfg.jobs = jobs;
    let f = dataset::spec_factory(&cfg.teacher.spec);
    // Fly draws until `episodes` escapes are kept (at most 4 × `episodes` draws), so that
    // exactly that many episodes are distilled.
    let t0 = Instant::now();
    let mut kept: Vec<Rollout> = Vec::new();
    let mut flown_n = 0;
    while kept.len() < episodes && flown_n < 4 * episodes.max(1) {
        let want = (episodes - kept.len()).max(1);
        cfg.episodes = flown_n + want;
        let (cases, _) = training_cases(&cfg)?;
        let flown = dataset::fly_cases(&cases[flown_n..], &f, None, cfg.warning, jobs)?;
        flown_n += want;
        kept.extend(flown.into_iter().filter(|r| r.survived()));
    }
    kept.truncate(episodes);
    let rollouts_s = t0.elapsed().as_secs_f64();
    if kept.is_empty() {
        return Err(DatasetError::Empty("the teacher survived no episode".into()).into());
    }
    let throttle_max = kept[0].ctx.profile.throttle_max;
    let t1 = Instant::now();
    let b = label_batch(kept, &cfg)?;
    let instruments = dataset::instruments(false, false);
    let samples = samples_of(&b, &instruments, 0, &cfg);
    let wmssa_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let db: Vec<Vec<Mode>> = b
        .labels
        .iter()
        .map(|l| modes::rle(&l.modes[l.first..]))
        .collect();
    let patterns = modes::mine(&db, cfg.min_support, cfg.max_pattern_len);
    std::hint::black_box(&patterns);
    let patterns_s = t2.elapsed().as_secs_f64();
    let t3 = Instant::now();
    let (_, acc, when, _) = trigger_of(&b)?;
    let (_, _, rules) = fit(&samples, &cfg, throttle_max)?;
    let sop = make_sop(
        rules.into_iter().map(|r| r.0).collect(),
        &when,
        acc,
        "bench",
    );
    let cart_s = t3.elapsed().as_secs_f64();
    Ok(DistillBench {
        teacher: teacher.into(),
        episodes: flown_n,
        kept: b.rollouts.len(),
        samples: samples.len(),
        rollouts_s,
        wmssa_s,
        patterns_s,
        cart_s,
        distill_s: wmssa_s + patterns_s + cart_s,
        jobs: campaign::effective_jobs(jobs, episodes),
        rules: sop.rules.len(),
        machine: shearguard_core::host::machine(),
        git_revision: shearguard_core::host::GIT_REVISION.into(),
    })
}
