//! The outcome written out: the SOP file, the report's tables and data, atomically.

use super::*;

impl DistillOutcome {
    /// The names of the tree inputs in pilot units (for `export_text`).
    pub fn pilot_feature_names(&self) -> Vec<String> {
        self.instruments
            .iter()
            .map(|i| i.key().to_string())
            .collect()
    }

    /// The trees as text (`export_text`, SI thresholds; the SOP has them in pilot units).
    pub fn trees_text(&self) -> String {
        let names: Vec<&str> = self.instruments.iter().map(|i| i.si_name()).collect();
        let classes = Mode::class_names();
        let cls: Vec<&str> = classes.iter().map(String::as_str).collect();
        let tnames = [
            "airspeed_rate_mps2",
            "height_m",
            "vertical_speed_mps",
            "f_factor",
        ];
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Rules tree ({:?}; pitch target in rad)\n{}",
            self.config.rules_from,
            if self.rules_tree.is_classifier() {
                self.rules_tree.export_text(&names, Some(&cls), 3)
            } else {
                self.rules_tree.export_text(&names, None, 4)
            }
        );
        let _ = writeln!(
            s,
            "# Mode tree (Gini)\n{}",
            self.mode_tree.export_text(&names, Some(&cls), 3)
        );
        let _ = writeln!(
            s,
            "# Trigger tree (0 = approach, 1 = escape; accuracy {:.3})\n{}",
            self.trigger_accuracy,
            self.trigger_tree
                .export_text(&tnames, Some(&["approach", "escape"]), 3)
        );
        s
    }

    /// The paper comparison: what our data say about the paper's root trigger and vortex-core
    /// rule.
    pub fn paper_comparison(&self) -> String {
        let d = &self.dataset;
        let mut s = String::new();
        let _ = writeln!(s, "## The paper's rules against these data\n");
        let _ = writeln!(
            s,
            "**Root trigger** (paper: airspeed rate < −2 m/s² and altitude < 300 m). In the kept \
             escapes the lowest height is {:.0} m ({:.0} ft); {:.2} % of the post-warning samples \
             have V̇ < −2 m/s² and {:.2} % have V̇ < −2 m/s² below 300 m. At the warning the \
             median airspeed trend is {:+.2} m/s² and the median height {:.0} m.",
            d.min_height_m,
            shearguard_core::units::m_to_ft(d.min_height_m),
            100.0 * d.decel_2_fraction,
            100.0 * d.paper_trigger_fraction,
            d.warning_airspeed_rate_median_mps2,
            d.warning_height_median_m
        );
        let trig = &self.sop.trigger.when;
        if trig.is_empty() {
            let _ = writeln!(
                s,
                "No instrument condition separates the seconds before the warning from those after \
                 it well enough (trigger tree accuracy {:.1} %): the trigger that comes out is the \
                 warning itself.\n",
                100.0 * self.trigger_accuracy
            );
        } else {
            let _ = writeln!(
                s,
                "What comes out instead: the escape starts with {} (trigger tree accuracy {:.1} %).\n",
                trig.prose(),
                100.0 * self.trigger_accuracy
            );
        }
        let _ = writeln!(
            s,
            "**Vortex-core rule** (paper: if V ≤ V_ref + 5 m/s and θ ≥ 13°, relax the pitch to \
             trade altitude for airspeed)."
        );
        let relax: Vec<&Rule> = self
            .sop
            .rules
            .iter()
            .filter(|r| {
                let target = r.then.pitch_target_deg.unwrap_or(f64::NAN);
                let lower = r.when.get(Instrument::PitchDeg).and_then(|iv| iv.above);
                lower.is_some_and(|lo| target <= lo)
                    || r.stats
                        .as_ref()
                        .and_then(|st| st.mode.as_deref())
                        .is_some_and(|m| m.ends_with("/DOWN"))
            })
            .collect();
        if relax.is_empty() {
            let _ = writeln!(
                s,
                "No rule lowers the nose: no rule's target lies below its own pitch range and no \
                 leaf's majority mode is a pitch-down. The rules that come out are:\n"
            );
        } else {
            let _ = writeln!(
                s,
                "Rules that lower the nose (a target at or below the lower edge of their pitch \
                 range, or a leaf whose majority mode is a pitch-down):\n"
            );
            for r in &relax {
                let _ = writeln!(s, "- R{}: if {} → {}", r.id, r.when.prose(), r.then.text());
            }
            let _ = writeln!(s, "\nAll rules:\n");
        }
        for r in &self.sop.rules {
            let _ = writeln!(s, "- R{}: if {} → {}", r.id, r.when.prose(), r.then.text());
        }
        let down = self.mode_leaves(|m| m.pitch == PitchMode::Down);
        let _ = writeln!(
            s,
            "\nIn the mode tree (Gini over the synergistic modes, same limits; same-class sibling \
             leaves merged) the pitch-down leaves are:\n"
        );
        if down.is_empty() {
            let _ = writeln!(
                s,
                "- none: no region of the instruments where the teacher's majority mode lowers the nose."
            );
        }
        for (when, mode, n, purity) in &down {
            let _ = writeln!(
                s,
                "- if {} → {mode} ({n} samples, {:.0} % of them in that mode)",
                when.prose(),
                100.0 * purity
            );
        }
        s
    }

    /// The mode tree's leaves whose class satisfies `keep`, as pilot-unit conditions (same-class
    /// siblings merged): `(conditions, mode name, samples, class fraction)`.
    pub fn mode_leaves(
        &self,
        keep: impl Fn(Mode) -> bool,
    ) -> Vec<(Conditions, String, usize, f64)> {
        let t = &self.mode_tree;
        let mut items: Vec<LeafItem<usize, usize>> = t
            .leaf_paths()
            .into_iter()
            .map(|(l, path)| (path, argmax(&t.nodes[l].value), vec![l]))
            .collect();
        merge_siblings(&mut items);
        let mut out = Vec::new();
        for (path, class, leaves) in items {
            if class >= Mode::COUNT || !keep(Mode::from_index(class)) {
                continue;
            }
            let mut when = Conditions::default();
            for (f, le, thr) in path {
                let i = self.instruments[f];
                let slot = when.slot_mut(i);
                let mut iv = slot.unwrap_or_default();
                iv.restrict(le, i.round(i.from_si(thr)));
                *slot = Some(iv);
            }
            let n: usize = leaves.iter().map(|&l| t.nodes[l].n_samples).sum();
            let w: f64 = leaves.iter().map(|&l| t.nodes[l].weighted_n).sum();
            let in_class: f64 = leaves
                .iter()
                .map(|&l| t.nodes[l].weighted_n * t.nodes[l].value[class])
                .sum();
            out.push((
                when,
                Mode::from_index(class).name(),
                n,
                in_class / w.max(1e-12),
            ));
        }
        out
    }

    /// The closed-loop tables as Markdown.
    pub fn closed_loop_markdown(&self) -> String {
        let mut s = String::new();
        for g in &self.closed_loop {
            let _ = writeln!(s, "### {} ({} case(s))\n", g.name, g.cases);
            let md = g.summary.to_markdown();
            // Drop the summary's own title.
            let body = md.split_once('\n').map(|x| x.1).unwrap_or(&md);
            let _ = writeln!(s, "{}", body.trim_start());
        }
        // The issue's bar: survival within 5 points of the teacher on the suite.
        if let Some(g) = self.closed_loop.first() {
            let teacher = g
                .summary
                .overall
                .iter()
                .find(|r| r.controller.starts_with("teacher "));
            let sop = g.summary.overall.iter().find(|r| r.controller == "sop");
            if let (Some(t), Some(p)) = (teacher, sop) {
                let diff = 100.0 * (p.survival_rate - t.survival_rate);
                let _ = writeln!(
                    s,
                    "SOP survival − teacher survival on {}: **{diff:+.1} percentage points** ({}; the issue's bar is within 5).\n",
                    g.name,
                    if diff.abs() <= 5.0 || diff > 0.0 {
                        "met"
                    } else {
                        "NOT met"
                    }
                );
            }
        }
        s
    }

    /// The full report (Markdown).
    pub fn report_markdown(&self) -> String {
        let c = &self.config;
        let d = &self.dataset;
        let mut s = String::new();
        let _ = writeln!(s, "# Distillation report: {}\n", self.sop.title);
        let _ = writeln!(
            s,
            "Teacher `{}`; data: {}; {} episodes flown, {} escapes kept, {} post-warning samples; \
             warning {}; inputs {}; rules from {:?}; depth ≤ {}, ≤ {} leaves, minimum leaf {:.1} % \
             of the samples; {} DAgger iteration(s).\n",
            c.teacher.spec,
            d.description,
            d.episodes,
            d.kept,
            d.samples,
            format!("{:?}", c.warning).to_lowercase(),
            self.instruments
                .iter()
                .map(|i| i.key())
                .collect::<Vec<_>>()
                .join(", "),
            c.rules_from,
            c.max_depth,
            c.max_leaves,
            100.0 * c.min_leaf_fraction,
            c.dagger_iters
        );
        let _ = writeln!(
            s,
            "W-MSSA: mean {:.1} components kept, mean energy fraction {:.3}.\n",
            d.mean_components, d.mean_energy_fraction
        );
        let _ = writeln!(s, "## The SOP\n");
        let _ = writeln!(s, "Trigger: {}\n", self.sop.trigger_text());
        let _ = writeln!(
            s,
            "| rule | if | then | share | target σ | thrust purity | leaf mode |"
        );
        let _ = writeln!(s, "|---|---|---|---:|---:|---:|---|");
        for r in &self.sop.rules {
            let st = r.stats.clone().unwrap_or(RuleStats {
                samples: 0.0,
                share: 0.0,
                target_std_deg: None,
                thrust_purity: None,
                mode: None,
                mode_purity: None,
            });
            let _ = writeln!(
                s,
                "| R{} | {} | {} | {:.1} % | {:.2}° | {:.1} % | {} ({:.0} %) |",
                r.id,
                r.when.prose(),
                r.then.text(),
                100.0 * st.share,
                st.target_std_deg.unwrap_or(f64::NAN),
                100.0 * st.thrust_purity.unwrap_or(f64::NAN),
                st.mode.unwrap_or_default(),
                100.0 * st.mode_purity.unwrap_or(f64::NAN)
            );
        }
        let _ = writeln!(
            s,
            "\nRules tree: depth {}, {} leaves → {} rules after rounding and merging.\n",
            self.rules_tree.depth(),
            self.rules_tree.n_leaves(),
            self.sop.rules.len()
        );
        let _ = writeln!(s, "## Open-loop fidelity\n");
        let _ = writeln!(
            s,
            "| states | samples | pitch target MAE | RMSE | thrust agreement | rule coverage |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
        for (name, f) in [
            ("teacher's", &self.teacher_states),
            ("SOP's own (teacher riding along)", &self.sop_states),
        ] {
            let _ = writeln!(
                s,
                "| {name} | {} | {:.2}° | {:.2}° | {:.1} % | {:.1} % |",
                f.samples,
                f.pitch_mae_deg,
                f.pitch_rmse_deg,
                100.0 * f.thrust_agreement,
                100.0 * f.coverage
            );
        }
        let _ = writeln!(
            s,
            "\nMode tree (Gini, same limits) accuracy on the teacher's states: {:.1} %.\n",
            100.0 * self.mode_accuracy
        );
        let _ = writeln!(s, "## Closed-loop distillation (DAgger)\n");
        let _ = writeln!(
            s,
            "| iterate | samples | rules | depth | leaves | survival (training cases) | min height mean | own-state pitch MAE | own-state thrust agreement |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for it in &self.iterates {
            let _ = writeln!(
                s,
                "| {}{} | {} | {} | {} | {} | {:.1} % | {:.1} m | {:.2}° | {:.1} % |",
                it.iteration,
                if it.iteration == self.selected {
                    " (selected)"
                } else {
                    ""
                },
                it.samples,
                it.rules,
                it.tree_depth,
                it.tree_leaves,
                100.0 * it.survival,
                it.min_height_mean_m,
                it.own_states.pitch_mae_deg,
                100.0 * it.own_states.thrust_agreement
            );
        }
        if !self.closed_loop.is_empty() {
            let _ = writeln!(s, "\n## Closed loop\n");
            let _ = writeln!(s, "{}", self.closed_loop_markdown());
        }
        let _ = writeln!(s, "{}", self.paper_comparison());
        let _ = writeln!(s, "## Control-mode patterns (PrefixSpan)\n");
        let _ = writeln!(
            s,
            "Post-warning mode sequences of the {} kept escapes, run-length encoded; minimum support \
             {:.0} % of the episodes, at most {} modes; {} patterns ({} closed). Modes: {}.\n",
            d.kept,
            100.0 * c.min_support,
            c.max_pattern_len,
            self.patterns.len(),
            self.patterns.iter().filter(|p| p.closed).count(),
            c.modes.describe()
        );
        let _ = writeln!(
            s,
            "| closed pattern | support | confidence of the last step |"
        );
        let _ = writeln!(s, "|---|---:|---:|");
        for p in self.patterns.iter().filter(|p| p.closed).take(15) {
            let _ = writeln!(
                s,
                "| {} | {:.0} % | {:.2} |",
                p.modes.join(" → "),
                100.0 * p.support_fraction,
                p.confidence
            );
        }
        let t = &self.timings;
        let _ = writeln!(s, "\n## Timings\n");
        let _ = writeln!(
            s,
            "Teacher rollouts {:.2} s; W-MSSA + labels {:.2} s; patterns {:.3} s; trees {:.2} s; \
             student rollouts {:.2} s; relabelling {:.2} s; closed-loop comparison {:.2} s; total \
             {:.2} s (machine: {}).\n",
            t.teacher_rollouts_s,
            t.wmssa_s,
            t.patterns_s,
            t.cart_s,
            t.dagger_rollouts_s,
            t.dagger_relabel_s,
            t.evaluation_s,
            t.total_s,
            shearguard_core::host::machine()
        );
        let _ = writeln!(s, "## Trees\n\n```\n{}```", self.trees_text());
        s
    }

    /// A JSON summary of the numbers.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "teacher": self.config.teacher,
            "dataset": self.dataset,
            "selected_iterate": self.selected,
            "iterates": self.iterates,
            "teacher_states": self.teacher_states,
            "sop_states": self.sop_states,
            "mode_accuracy": self.mode_accuracy,
            "trigger_accuracy": self.trigger_accuracy,
            "rules_tree": { "depth": self.rules_tree.depth(), "leaves": self.rules_tree.n_leaves() },
            "closed_loop": self.closed_loop.iter().map(|g| serde_json::json!({
                "name": g.name, "cases": g.cases, "overall": g.summary.overall,
                "by_intensity": g.summary.by_intensity,
            })).collect::<Vec<_>>(),
            "patterns": self.patterns,
            "timings_s": self.timings,
            "machine": shearguard_core::host::machine(),
            "git_revision": shearguard_core::host::GIT_REVISION,
        })
    }
}
