//! The distillation figures: the Fig. 10 analogue (per channel, the teacher's raw command, its
//! W-MSSA reconstruction and the distilled SOP's command on the same states, over time) and the
//! Fig. 11 analogue (a tree drawn as boxes and edges: the SOP's rules tree with thresholds in
//! pilot units, and the mode tree), PNG or SVG by extension.

use super::cart::Tree;
use super::control_modes::Mode;
use super::pipeline::{DistillOutcome, Fig10, RulePath};
use crate::plot::{self, LegendPosition, LineStyle, PlotError, XyPanel, XySeries};
use plotters::prelude::*;
use plotters::style::FontStyle;
use shearguard_guidance::format::sop::{Instrument, Rule, num_text};
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // The embedded font is valid; a failure would only lose text.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// The Fig. 10 analogue.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn fig10(path: &Path, f: &Fig10, title: &str) -> Result<(), PlotError> {
    let panels: Vec<XyPanel> = f
        .panels
        .iter()
        .map(|(label, raw, rec, sop)| XyPanel {
            y_label: label.clone(),
            series: vec![
                XySeries {
                    label: "teacher, raw".into(),
                    x: f.t_s.clone(),
                    y: raw.clone(),
                    color: 3,
                    style: LineStyle::Dashed,
                    y_interval: None,
                },
                XySeries {
                    label: "W-MSSA reconstruction".into(),
                    x: f.t_s.clone(),
                    y: rec.clone(),
                    color: 5,
                    style: LineStyle::Solid,
                    y_interval: None,
                },
                XySeries {
                    label: "distilled SOP".into(),
                    x: f.t_s.clone(),
                    y: sop.clone(),
                    color: 1,
                    style: LineStyle::Solid,
                    y_interval: None,
                },
            ],
            y_range: None,
            legend: LegendPosition::LowerRight,
        })
        .collect();
    let window = f.warning_s.map(|w| [w, *f.t_s.last().unwrap_or(&w)]);
    plot::xy_chart(
        path,
        &format!(
            "{title}: raw command vs W-MSSA vs distilled (case {}, SOP replayed on the teacher's states)",
            f.case_id
        ),
        "t (s)",
        &panels,
        window,
    )
}

/// A node of a drawn tree.
#[derive(Debug, Clone)]
pub struct DrawNode {
    /// Text lines in the box.
    pub lines: Vec<String>,
    /// Whether it is a leaf (drawn shaded).
    pub leaf: bool,
    /// Children with their edge labels.
    pub children: Vec<(String, DrawNode)>,
}

impl DrawNode {
    fn leaves(&self) -> usize {
        if self.children.is_empty() {
            1
        } else {
            self.children.iter().map(|(_, c)| c.leaves()).sum()
        }
    }

    fn depth(&self) -> usize {
        1 + self
            .children
            .iter()
            .map(|(_, c)| c.depth())
            .max()
            .unwrap_or(0)
    }
}

/// A condition as node text: `SPD <= 139 KT`.
fn split_text(i: Instrument, thr: f64) -> String {
    let u = i.unit_text();
    let u = if u.is_empty() {
        String::new()
    } else {
        format!(" {u}")
    };
    format!("{} <= {}{u}", i.short(), num_text(thr))
}

fn rule_lines(r: &Rule) -> Vec<String> {
    let mut v = vec![format!("R{}", r.id)];
    let t = r.then.text();
    // Two lines: thrust + pitch, then the roll instruction.
    let mut parts = t.split(", ");
    let a = parts.next().unwrap_or_default();
    let b = parts.next().unwrap_or_default();
    v.push(format!("{a}, {b}"));
    v.extend(parts.map(str::to_string));
    if let Some(st) = &r.stats {
        v.push(format!(
            "{:.0} % of data, {}",
            100.0 * st.share,
            st.mode.clone().unwrap_or_default()
        ));
    }
    v
}

/// The drawing of the SOP's rules from their tree paths.
pub fn rules_drawing(rules: &[Rule], paths: &[RulePath]) -> DrawNode {
    fn build(items: &[(&Rule, &RulePath)], depth: usize) -> DrawNode {
        if items.len() == 1 && items[0].1.len() <= depth {
            return DrawNode {
                lines: rule_lines(items[0].0),
                leaf: true,
                children: Vec::new(),
            };
        }
        // The split at this depth (common to all: they come from one tree).
        let Some(&(inst, _, thr)) = items.iter().find_map(|(_, p)| p.get(depth)) else {
            return DrawNode {
                lines: rule_lines(items[0].0),
                leaf: true,
                children: Vec::new(),
            };
        };
        let left: Vec<_> = items
            .iter()
            .copied()
            .filter(|(_, p)| p.get(depth).is_some_and(|c| c.1))
            .collect();
        let right: Vec<_> = items
            .iter()
            .copied()
            .filter(|(_, p)| p.get(depth).is_some_and(|c| !c.1))
            .collect();
        match (left.is_empty(), right.is_empty()) {
            (false, false) => DrawNode {
                lines: vec![split_text(inst, thr)],
                leaf: false,
                children: vec![
                    ("yes".into(), build(&left, depth + 1)),
                    ("no".into(), build(&right, depth + 1)),
                ],
            },
            // A branch closed by rounding: the split is not drawn.
            (true, false) => build(&right, depth + 1),
            (false, true) => build(&left, depth + 1),
            (true, true) => DrawNode {
                lines: rule_lines(items[0].0),
                leaf: true,
                children: Vec::new(),
            },
        }
    }
    let items: Vec<(&Rule, &RulePath)> = rules.iter().zip(paths).collect();
    if items.is_empty() {
        return DrawNode {
            lines: vec!["(no rules)".into()],
            leaf: true,
            children: Vec::new(),
        };
    }
    build(&items, 0)
}

/// The drawing of a classification tree over modes, thresholds shown in pilot units.
pub fn mode_drawing(tree: &Tree, instruments: &[Instrument]) -> DrawNode {
    fn build(tree: &Tree, instruments: &[Instrument], id: usize) -> DrawNode {
        let n = &tree.nodes[id];
        match n.feature {
            None => {
                let k =
                    (0..n.value.len()).fold(0, |b, i| if n.value[i] > n.value[b] { i } else { b });
                let name = if k < Mode::COUNT {
                    Mode::from_index(k).name()
                } else {
                    format!("class {k}")
                };
                DrawNode {
                    lines: vec![
                        name,
                        format!("n = {}", n.n_samples),
                        format!(
                            "purity {:.0} %",
                            100.0 * n.value.get(k).copied().unwrap_or(0.0)
                        ),
                    ],
                    leaf: true,
                    children: Vec::new(),
                }
            }
            Some(f) => {
                let i = instruments[f];
                DrawNode {
                    lines: vec![
                        split_text(i, i.round(i.from_si(n.threshold))),
                        format!("n = {}, gini {:.2}", n.n_samples, n.impurity),
                    ],
                    leaf: false,
                    children: vec![
                        ("yes".into(), build(tree, instruments, n.left)),
                        ("no".into(), build(tree, instruments, n.right)),
                    ],
                }
            }
        }
    }
    build(tree, instruments, 0)
}

const BOX_W: i32 = 230;
const GAP_X: i32 = 20;
const LEVEL_H: i32 = 140;
const LINE_H: i32 = 17;

fn draw_tree<DB: DrawingBackend>(
    root_area: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    root: &DrawNode,
) -> Result<(), String> {
    root_area.fill(&WHITE).map_err(|e| e.to_string())?;
    root_area
        .draw(&Text::new(
            title.to_string(),
            (20, 12),
            ("sans-serif", 20).into_font().color(&BLACK),
        ))
        .map_err(|e| e.to_string())?;
    // Leaf slots left to right; a node sits over the middle of its leaves.
    fn place<DB: DrawingBackend>(
        area: &DrawingArea<DB, plotters::coord::Shift>,
        n: &DrawNode,
        first_leaf: usize,
        depth: usize,
    ) -> Result<(i32, i32), String> {
        let leaves = n.leaves();
        let cx = 20
            + (first_leaf as i32) * (BOX_W + GAP_X)
            + ((leaves as i32) * (BOX_W + GAP_X) - GAP_X) / 2;
        let top = 50 + depth as i32 * LEVEL_H;
        let h = 12 + LINE_H * n.lines.len() as i32;
        let fill = if n.leaf {
            RGBColor(255, 236, 224)
        } else {
            RGBColor(224, 238, 255)
        };
        let (x0, x1) = (cx - BOX_W / 2, cx + BOX_W / 2);
        area.draw(&Rectangle::new([(x0, top), (x1, top + h)], fill.filled()))
            .map_err(|e| e.to_string())?;
        area.draw(&Rectangle::new(
            [(x0, top), (x1, top + h)],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| e.to_string())?;
        for (k, l) in n.lines.iter().enumerate() {
            let style = ("sans-serif", if k == 0 { 14 } else { 12 })
                .into_font()
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Top,
                ));
            area.draw(&Text::new(
                l.clone(),
                (cx, top + 6 + LINE_H * k as i32),
                style,
            ))
            .map_err(|e| e.to_string())?;
        }
        let mut offset = first_leaf;
        for (label, c) in &n.children {
            let (ccx, ctop) = place(area, c, offset, depth + 1)?;
            offset += c.leaves();
            area.draw(&PathElement::new(
                vec![(cx, top + h), (ccx, ctop)],
                BLACK.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
            let mx = (cx + ccx) / 2;
            let my = (top + h + ctop) / 2;
            area.draw(&Text::new(
                label.clone(),
                (mx + 4, my - 8),
                ("sans-serif", 12).into_font().color(&RGBColor(90, 90, 90)),
            ))
            .map_err(|e| e.to_string())?;
        }
        Ok((cx, top))
    }
    place(&root_area, root, 0, 0)?;
    root_area.present().map_err(|e| e.to_string())
}

/// Draw `root` (PNG or SVG by extension).
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn tree_figure(path: &Path, title: &str, root: &DrawNode) -> Result<(), PlotError> {
    register_font();
    let w = (40 + root.leaves() as i32 * (BOX_W + GAP_X)).max(700) as u32;
    let max_lines = 6;
    let h = (70 + root.depth() as i32 * LEVEL_H + LINE_H * max_lines) as u32;
    let res = if path.extension().and_then(|e| e.to_str()) == Some("svg") {
        draw_tree(
            SVGBackend::new(path, (w, h)).into_drawing_area(),
            title,
            root,
        )
    } else {
        draw_tree(
            BitMapBackend::new(path, (w, h)).into_drawing_area(),
            title,
            root,
        )
    };
    res.map_err(|message| PlotError {
        path: path.display().to_string(),
        message,
    })
}

/// The Fig. 11 analogue: the SOP's rules as the tree they came from.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn rules_tree(path: &Path, o: &DistillOutcome) -> Result<(), PlotError> {
    let d = rules_drawing(&o.sop.rules, &o.rule_paths);
    tree_figure(
        path,
        &format!(
            "{}: the rules from the windshear warning on (\"yes\" = condition holds)",
            o.sop.title
        ),
        &d,
    )
}

/// The mode tree (Gini classification of the synergistic modes).
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn mode_tree(
    path: &Path,
    tree: &Tree,
    instruments: &[Instrument],
    _names: &[String],
) -> Result<(), PlotError> {
    tree_figure(
        path,
        "Control-mode tree (CART, Gini) over the flight-deck instruments",
        &mode_drawing(tree, instruments),
    )
}
