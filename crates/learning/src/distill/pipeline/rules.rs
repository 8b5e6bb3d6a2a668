//! From labelled samples to SOP rules: the CART trees, their rule paths, sibling merging, the modes and actions of leaves, the trigger, fidelity.

use super::*;

pub(super) fn tree_params(cfg: &DistillConfig, n: usize) -> TreeParams {
    let leaf = ((cfg.min_leaf_fraction * n as f64).ceil() as usize).max(1);
    TreeParams {
        max_depth: cfg.max_depth,
        min_samples_split: 2 * leaf,
        min_samples_leaf: leaf,
        max_leaf_nodes: Some(cfg.max_leaves),
    }
}

/// A rule's root-to-leaf path: `(instrument, x ≤ threshold branch, threshold in pilot units)`.
pub type RulePath = Vec<(Instrument, bool, f64)>;
/// The paths of all rules.
pub type RulePaths = Vec<RulePath>;

/// The SOP rules of a fitted tree (see the module documentation), each with its path.
pub fn rules_of_tree(
    tree: &Tree,
    rules_from: RulesFrom,
    samples: &Samples,
    throttle_max: f64,
) -> Vec<(Rule, RulePath)> {
    // Leaf membership.
    let mut members: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (k, row) in samples.x.iter().enumerate() {
        members.entry(tree.leaf_of(row)).or_default().push(k);
    }
    struct Proto {
        path: Vec<(Instrument, bool, f64)>,
        members: Vec<usize>,
        action: Action,
    }
    let protos: Vec<Proto> = tree
        .leaf_paths()
        .into_iter()
        .map(|(leaf, path)| {
            let m = members.get(&leaf).cloned().unwrap_or_default();
            let path: Vec<(Instrument, bool, f64)> = path
                .into_iter()
                .map(|(f, le, thr)| {
                    let inst = samples.instruments[f];
                    (inst, le, inst.round(inst.from_si(thr)))
                })
                .collect();
            let class = match rules_from {
                RulesFrom::Modes => Some(Mode::from_index(argmax(&tree.nodes[leaf].value))),
                RulesFrom::PitchTarget => None,
            };
            let action = action_of(samples, &m, class, throttle_max);
            Proto {
                path,
                members: m,
                action,
            }
        })
        .collect();
    // Merge sibling leaves whose actions became equal, bottom-up, until none.
    let mut items: Vec<(RulePath, Action, Vec<usize>)> = protos
        .into_iter()
        .map(|p| (p.path, p.action, p.members))
        .collect();
    merge_siblings(&mut items);
    let protos: Vec<Proto> = items
        .into_iter()
        .map(|(path, action, members)| Proto {
            path,
            members,
            action,
        })
        .collect();
    let total = samples.len().max(1) as f64;
    let mut rules = Vec::new();
    for p in protos {
        let mut when = Conditions::default();
        for &(inst, le, thr) in &p.path {
            let slot = when.slot_mut(inst);
            let mut iv = slot.unwrap_or(Interval::default());
            iv.restrict(le, thr);
            *slot = Some(iv);
        }
        if when.is_unsatisfiable() {
            // Rounding closed this leaf's interval: its sibling covers the space.
            continue;
        }
        let m = &p.members;
        let w = m.len() as f64;
        let targets: Vec<f64> = m
            .iter()
            .map(|&k| samples.pitch_target_rad[k].to_degrees())
            .collect();
        let mean = targets.iter().sum::<f64>() / w.max(1.0);
        let std = (targets.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / w.max(1.0)).sqrt();
        let thrust_mode = thrust_mode_of(p.action.thrust);
        let purity = m
            .iter()
            .filter(|&&k| samples.mode[k].thrust == thrust_mode)
            .count() as f64
            / w.max(1.0);
        let (mode, mode_purity) = majority_mode(samples, m);
        rules.push((
            Rule {
                id: rules.len() + 1,
                when,
                then: p.action,
                stats: Some(RuleStats {
                    samples: w,
                    share: round_to(w / total, 0.0001),
                    target_std_deg: Some(round_to(std, 0.01)),
                    thrust_purity: Some(round_to(purity, 0.0001)),
                    mode: Some(mode.name()),
                    mode_purity: Some(round_to(mode_purity, 0.0001)),
                }),
            },
            p.path.clone(),
        ));
    }
    rules
}

/// A leaf for [`merge_siblings`]: its path `(feature, x ≤ threshold branch, threshold)`, its
/// label and its members.
pub(super) type LeafItem<F, A> = (Vec<(F, bool, f64)>, A, Vec<usize>);

/// Merge pairs of sibling leaves (paths equal but for the last branch) that carry the same
/// label, until none is left: their parent becomes the leaf, with the members of both.
pub(super) fn merge_siblings<F: PartialEq + Copy, A: PartialEq + Copy>(
    items: &mut Vec<LeafItem<F, A>>,
) {
    loop {
        let mut found = None;
        'outer: for a in 0..items.len() {
            for b in a + 1..items.len() {
                let (pa, pb) = (&items[a].0, &items[b].0);
                if pa.len() == pb.len()
                    && !pa.is_empty()
                    && pa[..pa.len() - 1] == pb[..pb.len() - 1]
                    && pa[pa.len() - 1].0 == pb[pb.len() - 1].0
                    && pa[pa.len() - 1].2 == pb[pb.len() - 1].2
                    && items[a].1 == items[b].1
                {
                    found = Some((a, b));
                    break 'outer;
                }
            }
        }
        let Some((a, b)) = found else { return };
        let (_, _, mb) = items.remove(b);
        let it = &mut items[a];
        it.0.pop();
        it.2.extend(mb);
        it.2.sort_unstable();
    }
}

pub(super) fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

pub(super) fn thrust_mode_of(t: Thrust) -> ThrustMode {
    match t {
        Thrust::Toga => ThrustMode::Toga,
        Thrust::Hold => ThrustMode::Hold,
        Thrust::Reduce => ThrustMode::Reduce,
    }
}

pub(super) fn majority_mode(samples: &Samples, m: &[usize]) -> (Mode, f64) {
    let mut counts = [0usize; Mode::COUNT];
    for &k in m {
        counts[samples.mode[k].index()] += 1;
    }
    let best = (0..Mode::COUNT)
        .max_by(|&a, &b| counts[a].cmp(&counts[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    (
        Mode::from_index(best),
        counts[best] as f64 / m.len().max(1) as f64,
    )
}

/// The action of a leaf: the mean pitch target (rounded to 0.5°, within the SOP's range) and
/// the thrust of `class` or else the leaf's majority thrust mode; a reduced lever at the mean
/// reconstructed lever of the leaf's `REDUCE` samples, rounded to 5 %.
pub(super) fn action_of(
    samples: &Samples,
    m: &[usize],
    class: Option<Mode>,
    throttle_max: f64,
) -> Action {
    let w = m.len().max(1) as f64;
    let mean_deg = m
        .iter()
        .map(|&k| samples.pitch_target_rad[k].to_degrees())
        .sum::<f64>()
        / w;
    let target = round_to(
        mean_deg.clamp(PITCH_TARGET_RANGE_DEG[0], PITCH_TARGET_RANGE_DEG[1]),
        0.5,
    );
    let thrust_mode = class.map(|c| c.thrust).unwrap_or_else(|| {
        let count = |t: ThrustMode| m.iter().filter(|&&k| samples.mode[k].thrust == t).count();
        [ThrustMode::Toga, ThrustMode::Hold, ThrustMode::Reduce]
            .into_iter()
            .max_by_key(|&t| count(t))
            .unwrap_or(ThrustMode::Toga)
    });
    let (thrust, lever) = match thrust_mode {
        ThrustMode::Toga => (Thrust::Toga, None),
        ThrustMode::Hold => (Thrust::Hold, None),
        ThrustMode::Reduce => {
            let red: Vec<f64> = m
                .iter()
                .filter(|&&k| samples.mode[k].thrust == ThrustMode::Reduce)
                .map(|&k| samples.throttle[k])
                .collect();
            let lever = if red.is_empty() {
                throttle_max
            } else {
                red.iter().sum::<f64>() / red.len() as f64
            };
            (
                Thrust::Reduce,
                Some(round_to((100.0 * lever).clamp(10.0, 100.0), 5.0)),
            )
        }
    };
    Action {
        thrust,
        thrust_lever_pct: lever,
        pitch_target_deg: Some(target),
        pitch: None,
        roll: Roll::WingsLevel,
    }
}

/// The rules tree, the mode tree and the rules with their paths.
pub(super) type Fitted = (Tree, Tree, Vec<(Rule, RulePath)>);

/// Fit the rules and mode trees on `samples` and build the SOP's rules.
pub(super) fn fit(
    samples: &Samples,
    cfg: &DistillConfig,
    throttle_max: f64,
) -> Result<Fitted, PipelineError> {
    let p = tree_params(cfg, samples.len());
    let modes: Vec<usize> = samples.mode.iter().map(|m| m.index()).collect();
    let w = Some(samples.weight.as_slice());
    let mode_tree = Tree::fit_classifier(&samples.x, &modes, w, &p)?;
    let rules_tree = match cfg.rules_from {
        RulesFrom::PitchTarget => {
            Tree::fit_regressor(&samples.x, &samples.pitch_target_rad, w, &p)?
        }
        RulesFrom::Modes => mode_tree.clone(),
    };
    let rules = rules_of_tree(&rules_tree, cfg.rules_from, samples, throttle_max);
    Ok((rules_tree, mode_tree, rules))
}

/// Agreement of `sop` with the teacher's labels on `samples`.
pub fn fidelity(sop: &Sop, samples: &Samples) -> Fidelity {
    let mut n = 0usize;
    let (mut abs, mut sq, mut thrust_ok, mut covered) = (0.0, 0.0, 0usize, 0usize);
    for k in 0..samples.len() {
        n += 1;
        let Some(r) = sop.rule_at(&samples.obs[k]) else {
            continue;
        };
        covered += 1;
        if let Some(t) = r.then.pitch_target_deg {
            let e = t - samples.pitch_target_rad[k].to_degrees();
            abs += e.abs();
            sq += e * e;
        }
        if thrust_mode_of(r.then.thrust) == samples.mode[k].thrust {
            thrust_ok += 1;
        }
    }
    let c = covered.max(1) as f64;
    Fidelity {
        samples: n,
        pitch_mae_deg: abs / c,
        pitch_rmse_deg: (sq / c).sqrt(),
        thrust_agreement: thrust_ok as f64 / n.max(1) as f64,
        coverage: covered as f64 / n.max(1) as f64,
    }
}

/// The trigger description: a depth-2 Gini tree separating the 5 s before the warning from
/// the 2 s after it (the escape has barely changed the state yet) over the airspeed trend,
/// height, vertical speed and F-factor; the escape leaf with the most samples gives the
/// conditions, when the tree separates the two with at least 75 % accuracy.
pub(super) fn trigger_of(
    b: &Batch,
) -> Result<(Tree, f64, Conditions, Vec<Instrument>), PipelineError> {
    let inst = vec![
        Instrument::AirspeedRateMps2,
        Instrument::HeightFt,
        Instrument::VerticalSpeedFpm,
        Instrument::FFactor,
    ];
    let mut x = Vec::new();
    let mut y = Vec::new();
    for r in &b.rollouts {
        let Some(w) = r.warning_s else { continue };
        for o in &r.obs {
            if o.t_s >= w - 5.0 - 1e-9 && o.t_s < w + 2.0 - 1e-9 {
                x.push(inst.iter().map(|i| i.read_si(o)).collect::<Vec<f64>>());
                y.push(usize::from(o.t_s >= w - 1e-9));
            }
        }
    }
    if x.is_empty() || y.iter().all(|&v| v == y[0]) {
        return Err(PipelineError::Config(
            "no samples around the warning to describe the trigger".into(),
        ));
    }
    let leaf = ((0.05 * x.len() as f64).ceil() as usize).max(1);
    let p = TreeParams {
        max_depth: 2,
        min_samples_split: 2 * leaf,
        min_samples_leaf: leaf,
        max_leaf_nodes: Some(4),
    };
    let t = Tree::fit_classifier(&x, &y, None, &p)?;
    let correct = x
        .iter()
        .zip(&y)
        .filter(|(row, y)| t.predict_class(row) == **y)
        .count();
    let acc = correct as f64 / x.len() as f64;
    let mut when = Conditions::default();
    if acc >= 0.75 {
        // Leaves with their class and escape samples; same-class siblings merged.
        let mut members: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for (k, row) in x.iter().enumerate() {
            if y[k] == 1 {
                members.entry(t.leaf_of(row)).or_default().push(k);
            }
        }
        let mut items: Vec<LeafItem<usize, usize>> = t
            .leaf_paths()
            .into_iter()
            .map(|(l, path)| {
                let class = argmax(&t.nodes[l].value);
                (path, class, members.get(&l).cloned().unwrap_or_default())
            })
            .collect();
        merge_siblings(&mut items);
        let best = items
            .into_iter()
            .filter(|(_, class, _)| *class == 1)
            .max_by_key(|(_, _, m)| m.len());
        if let Some((path, _, _)) = best {
            for (f, le, thr) in path {
                let i = inst[f];
                let slot = when.slot_mut(i);
                let mut iv = slot.unwrap_or_default();
                iv.restrict(le, i.round(i.from_si(thr)));
                *slot = Some(iv);
            }
            if when.is_unsatisfiable() {
                when = Conditions::default();
            }
        }
    }
    Ok((t, acc, when, inst))
}
