//! Figures with plotters (bitmap PNG or SVG by file extension). No system font dependency: the
//! DejaVu Sans font is embedded and registered once.

use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

/// A plotting failure, naming the output file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot draw figure: {message}")]
pub struct PlotError {
    /// Output file.
    pub path: String,
    /// What failed.
    pub message: String,
}

static FONT: Once = Once::new();

/// Draw with the SVG backend for `.svg` paths and the bitmap (PNG) backend otherwise, mapping
/// the error to a [`PlotError`] naming the file.
macro_rules! render {
    ($path:expr, $size:expr, $draw:ident($($arg:expr),*)) => {{
        let res = if $path.extension().and_then(|e| e.to_str()) == Some("svg") {
            $draw(SVGBackend::new($path, $size).into_drawing_area(), $($arg),*)
        } else {
            $draw(BitMapBackend::new($path, $size).into_drawing_area(), $($arg),*)
        };
        res.map_err(|message| PlotError { path: $path.display().to_string(), message })
    }};
}

fn register_font() {
    FONT.call_once(|| {
        // The embedded font is valid; a failure here would only lose text, never data.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Values, one per time sample.
    pub values: Vec<f64>,
}

/// One panel (subplot) of a time-history figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Y-axis label with its unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A time-history figure of several panels with an optional shaded window (the encounter).
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn time_history(
    path: &Path,
    title: &str,
    t_s: &[f64],
    panels: &[Panel],
    window_s: Option<[f64; 2]>,
) -> Result<(), PlotError> {
    // A time history is an x–y chart on a shared time axis.
    let xy: Vec<XyPanel> = panels
        .iter()
        .map(|p| XyPanel {
            y_label: p.y_label.clone(),
            series: p
                .series
                .iter()
                .enumerate()
                .map(|(k, s)| XySeries {
                    label: if p.series.len() > 1 {
                        s.label.clone()
                    } else {
                        String::new()
                    },
                    x: t_s.to_vec(),
                    y: s.values.clone(),
                    color: k,
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        })
        .collect();
    xy_chart(path, title, "t (s)", &xy, window_s)
}

/// How a heatmap maps values to colours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorScale {
    /// Viridis from the smallest to the largest value (an unsigned quantity).
    #[default]
    Sequential,
    /// Blue (negative) – white (zero) – red (positive), symmetric about zero: ±max |value| (a
    /// signed quantity: zero is white, equal magnitudes of either sign equally strong).
    Diverging,
}

/// The colour bar's range of `z` under `scale` (non-finite values left out): the data's for
/// [`ColorScale::Sequential`], `±max |z|` for [`ColorScale::Diverging`].
pub fn color_range(z: &[Vec<f64>], scale: ColorScale) -> (f64, f64) {
    let (lo, hi) = finite_range(z.iter().flatten().copied()).unwrap_or((0.0, 1.0));
    match scale {
        ColorScale::Sequential => (lo, hi.max(lo + 1e-9)),
        ColorScale::Diverging => {
            let m = lo.abs().max(hi.abs()).max(1e-9);
            (-m, m)
        }
    }
}

/// The colour of `v` on the bar `lo..hi` under `scale`.
pub fn scale_color(v: f64, lo: f64, hi: f64, scale: ColorScale) -> RGBColor {
    let u = ((v - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0);
    match scale {
        ColorScale::Sequential => plotters::style::colors::colormaps::ViridisRGB::get_color(u),
        ColorScale::Diverging => {
            // ColorBrewer RdBu end points and a white centre.
            let (neg, mid, pos) = (
                [33.0, 102.0, 172.0],
                [247.0, 247.0, 247.0],
                [178.0, 24.0, 43.0],
            );
            let (a, b, t) = if u < 0.5 {
                (mid, neg, (0.5 - u) * 2.0)
            } else {
                (mid, pos, (u - 0.5) * 2.0)
            };
            let c = |i: usize| (a[i] + (b[i] - a[i]) * t).round() as u8;
            RGBColor(c(0), c(1), c(2))
        }
    }
}

/// A line drawn over a heatmap (e.g. a flight path).
#[derive(Debug, Clone, Default)]
pub struct HeatmapLine {
    /// Legend label.
    pub label: String,
    /// Points `(x, y)` in the heatmap's axes.
    pub points: Vec<(f64, f64)>,
}

/// A heatmap `z[j][i]` over `x[i]`, `y[j]`, with a colour bar and lines drawn over it.
#[derive(Debug, Clone, Default)]
pub struct Heatmap {
    /// Title.
    pub title: String,
    /// X values (ascending, evenly spaced).
    pub x: Vec<f64>,
    /// Y values.
    pub y: Vec<f64>,
    /// Values, `z[j][i]`.
    pub z: Vec<Vec<f64>>,
    /// X-axis label with its unit.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// The colour bar's label: the quantity, its unit and sign.
    pub z_label: String,
    /// Colour scale.
    pub scale: ColorScale,
    /// Lines over the map (black, dashed, in the legend).
    pub lines: Vec<HeatmapLine>,
}

/// The width in pixels of the heatmap's colour-bar strip (bar, tick labels and the rotated
/// label, none cut).
pub const COLOR_BAR_STRIP_PX: u32 = 170;

fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    h: &Heatmap,
) -> Result<(), String> {
    let (x, y, z) = (&h.x, &h.y, &h.z);
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(&h.title, ("sans-serif", 18))
        .map_err(|e| e.to_string())?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - COLOR_BAR_STRIP_PX);
    let (zmin, zmax) = color_range(z, h.scale);
    let span = zmax - zmin;
    let color = |v: f64| scale_color(v, zmin, zmax, h.scale);
    let (x0, x1) = (x[0], x[x.len() - 1]);
    let (y0, y1) = (y[0], y[y.len() - 1]);
    let mut chart = ChartBuilder::on(&main)
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(h.x_label.as_str())
        .y_desc(h.y_label.as_str())
        .label_style(("sans-serif", 12))
        .disable_mesh()
        .draw()
        .map_err(|e| e.to_string())?;
    let dx = (x1 - x0) / (x.len().max(2) - 1) as f64;
    let dy = (y1 - y0) / (y.len().max(2) - 1) as f64;
    chart
        .draw_series(
            y.iter()
                .enumerate()
                .flat_map(|(j, &yy)| x.iter().enumerate().map(move |(i, &xx)| (i, j, xx, yy)))
                .map(|(i, j, xx, yy)| {
                    Rectangle::new(
                        [
                            (xx - dx / 2.0, yy - dy / 2.0),
                            (xx + dx / 2.0, yy + dy / 2.0),
                        ],
                        color(z[j][i]).filled(),
                    )
                }),
        )
        .map_err(|e| e.to_string())?;
    for l in &h.lines {
        let pts: Vec<(f64, f64)> = l
            .points
            .iter()
            .copied()
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        let style = BLACK.stroke_width(2);
        let anno = chart
            .draw_series(DashedLineSeries::new(pts, 10, 5, style))
            .map_err(|e| e.to_string())?;
        if !l.label.is_empty() {
            anno.label(l.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
        }
    }
    if h.lines.iter().any(|l| !l.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin(10)
        .margin_right(20)
        .margin_top(20)
        .x_label_area_size(40)
        .y_label_area_size(85)
        .build_cartesian_2d(0.0..1.0, zmin..zmax)
        .map_err(|e| e.to_string())?;
    cb.configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .y_desc(h.z_label.as_str())
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let a = zmin + span * k as f64 / n as f64;
        let b = zmin + span * (k + 1) as f64 / n as f64;
        Rectangle::new([(0.0, a), (1.0, b)], color((a + b) / 2.0).filled())
    }))
    .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Draw a [`Heatmap`].
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn heatmap(path: &Path, h: &Heatmap) -> Result<(), PlotError> {
    register_font();
    if h.x.is_empty() || h.y.is_empty() || h.z.len() != h.y.len() {
        return Err(PlotError {
            path: path.display().to_string(),
            message: format!(
                "{} x and {} y values for {} rows of z",
                h.x.len(),
                h.y.len(),
                h.z.len()
            ),
        });
    }
    let size = (1100, 620);
    render!(path, size, draw_heatmap(h))
}

/// How an x–y series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LineStyle {
    /// A solid line.
    #[default]
    Solid,
    /// A solid line with a circle at each point.
    Markers,
    /// A thin dashed line (e.g. a worst case beside its mean).
    Dashed,
    /// A thick dashed black line (a bound, e.g. the optimal controller).
    Bound,
    /// Hollow circles, no line (single results drawn apart from a statistic, e.g. failed runs).
    HollowMarkers,
}

/// One line of an x–y panel.
#[derive(Debug, Clone, Default)]
pub struct XySeries {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// X values.
    pub x: Vec<f64>,
    /// Y values (non-finite points are skipped).
    pub y: Vec<f64>,
    /// Colour: index into the palette (`Bound` lines are black).
    pub color: usize,
    /// How it is drawn.
    pub style: LineStyle,
    /// Optional vertical interval `[lo, hi]` per point, drawn as error bars.
    pub y_interval: Option<Vec<[f64; 2]>>,
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LegendPosition {
    /// Upper right.
    #[default]
    UpperRight,
    /// Upper left.
    UpperLeft,
    /// Lower left.
    LowerLeft,
    /// Lower right.
    LowerRight,
    /// Outside every plotting area, never over the data: in the figure's free grid cell when
    /// the panels leave one (one legend for all the panels that ask for it, each label once),
    /// else in a strip right of the panel's plotting area.
    Outside,
}

/// Where a panel's legend is drawn (see [`legend_slots`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendSlot {
    /// No legend (no labelled series).
    None,
    /// Inside the plotting area, in this corner.
    Inside(LegendPosition),
    /// In the free grid cell `(row, column)`, shared with the other panels there.
    FreeCell(usize, usize),
    /// In a strip right of the panel's plotting area.
    Strip,
}

/// The grid of an x–y figure of `n` panels: `(rows, columns)`.
pub fn grid_of(n: usize) -> (usize, usize) {
    let cols = if n > 4 { 2 } else { 1 };
    (n.div_ceil(cols), cols)
}

/// Where each panel's legend goes: [`LegendPosition::Outside`] legends share the first free
/// grid cell when there is one (else each gets a strip right of its plotting area); the others
/// stay inside, in their corner.
pub fn legend_slots(panels: &[XyPanel]) -> Vec<LegendSlot> {
    let (rows, cols) = grid_of(panels.len());
    let free = (panels.len() < rows * cols).then(|| {
        let k = panels.len();
        (k / cols, k % cols)
    });
    panels
        .iter()
        .map(|p| {
            if p.series.iter().all(|s| s.label.is_empty()) {
                LegendSlot::None
            } else if p.legend == LegendPosition::Outside {
                free.map_or(LegendSlot::Strip, |(r, c)| LegendSlot::FreeCell(r, c))
            } else {
                LegendSlot::Inside(p.legend)
            }
        })
        .collect()
}

/// A labelled vertical line across every panel of an x–y figure (e.g. the warning time).
#[derive(Debug, Clone, Default)]
pub struct XMark {
    /// Where, in x units.
    pub x: f64,
    /// Its label (said in the caption under the title).
    pub label: String,
}

/// A shaded x window across every panel, with its label (what the window is).
#[derive(Debug, Clone, Default)]
pub struct XWindow {
    /// `[start, end]`, x units.
    pub range: [f64; 2],
    /// What it is (said in the caption under the title, [`figure_caption`]; empty: nothing).
    pub label: String,
}

/// The line under an x–y figure's title that says what the shaded window and the vertical
/// marks are (empty: nothing to say), e.g. `grey band: encounter window 10–25 s · dashed line:
/// windshear warning 10.0 s`.
pub fn figure_caption(fig: &XyFigure) -> String {
    let mut parts = Vec::new();
    if let Some(w) = fig.window.as_ref().filter(|w| !w.label.is_empty()) {
        parts.push(format!("grey band: {}", w.label));
    }
    for m in fig.marks.iter().filter(|m| !m.label.is_empty()) {
        parts.push(format!("dashed line: {}", m.label));
    }
    parts.join(" · ")
}

/// An x–y figure: panels sharing the x axis, with an optional shaded window and marks.
#[derive(Debug, Clone, Default)]
pub struct XyFigure {
    /// Title.
    pub title: String,
    /// X-axis label with its unit.
    pub x_label: String,
    /// Panels.
    pub panels: Vec<XyPanel>,
    /// Shaded window.
    pub window: Option<XWindow>,
    /// Vertical marks.
    pub marks: Vec<XMark>,
}

/// One panel of an x–y figure.
#[derive(Debug, Clone, Default)]
pub struct XyPanel {
    /// Y-axis label with its unit.
    pub y_label: String,
    /// Lines.
    pub series: Vec<XySeries>,
    /// Fixed y range (default: the data's, padded).
    pub y_range: Option<[f64; 2]>,
    /// Legend position.
    pub legend: LegendPosition,
}

fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    lo.is_finite().then_some((lo, hi))
}

fn series_color(s: &XySeries) -> RGBColor {
    if s.style == LineStyle::Bound {
        BLACK
    } else {
        COLORS[s.color % COLORS.len()]
    }
}

fn series_width(s: &XySeries) -> u32 {
    match s.style {
        LineStyle::Dashed => 1,
        LineStyle::Bound => 3,
        _ => 2,
    }
}

/// Draw legend entries (a sample of each series' line or marker, then its label) into `area`,
/// top-left, one per line.
fn draw_legend_entries<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[&XySeries],
) -> Result<(), String> {
    let font = ("sans-serif", 12).into_font();
    for (k, s) in entries.iter().enumerate() {
        let y = 16 + 18 * k as i32;
        let c = series_color(s);
        let style = c.stroke_width(series_width(s));
        match s.style {
            LineStyle::HollowMarkers => area
                .draw(&Circle::new((22, y), 4, c.stroke_width(2)))
                .map_err(|e| e.to_string())?,
            LineStyle::Dashed | LineStyle::Bound => {
                for x0 in [10, 22] {
                    area.draw(&PathElement::new(vec![(x0, y), (x0 + 8, y)], style))
                        .map_err(|e| e.to_string())?;
                }
            }
            _ => area
                .draw(&PathElement::new(vec![(10, y), (34, y)], style))
                .map_err(|e| e.to_string())?,
        }
        if s.style == LineStyle::Markers {
            area.draw(&Circle::new((22, y), 4, c.filled()))
                .map_err(|e| e.to_string())?;
        }
        area.draw(&Text::new(
            s.label.clone(),
            (42, y - 7),
            font.clone().color(&BLACK),
        ))
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The width in pixels of a legend strip for `entries`.
fn strip_width(entries: &[&XySeries], panel_width: u32) -> u32 {
    let chars = entries
        .iter()
        .map(|s| s.label.chars().count())
        .max()
        .unwrap_or(0) as u32;
    (50 + 7 * chars).min(panel_width * 9 / 20)
}

fn draw_xy<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    fig: &XyFigure,
) -> Result<(), String> {
    let panels = &fig.panels;
    let x_window = fig.window.as_ref().map(|w| w.range);
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(&fig.title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let caption = figure_caption(fig);
    let root = if caption.is_empty() {
        root
    } else {
        let (cap, rest) = root.split_vertically(24);
        let w = cap.dim_in_pixel().0 as i32;
        cap.draw(&Text::new(
            caption,
            (w / 2, 4),
            ("sans-serif", 14)
                .into_font()
                .color(&RGBColor(60, 60, 60))
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Top,
                )),
        ))
        .map_err(|e| e.to_string())?;
        rest
    };
    let (rows, cols) = grid_of(panels.len());
    let areas = root.split_evenly((rows, cols));
    let slots = legend_slots(panels);
    let mut x_values = panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.x.iter().copied()))
        .collect::<Vec<_>>();
    x_values.extend(fig.marks.iter().map(|m| m.x));
    let (x_min, x_max) = finite_range(x_values.into_iter()).unwrap_or((0.0, 1.0));
    let x_pad = if x_window.is_some() {
        0.0
    } else {
        (x_max - x_min) * 0.03
    };
    let (x_min, x_max) = (x_min - x_pad, (x_max + x_pad).max(x_min + 1e-9));
    // One strip width for every strip, so the panels' x axes stay aligned.
    let cell_w = areas.first().map_or(0, |a| a.dim_in_pixel().0);
    let strip_w = panels
        .iter()
        .zip(&slots)
        .filter(|(_, s)| **s == LegendSlot::Strip)
        .map(|(p, _)| {
            let l: Vec<&XySeries> = p.series.iter().filter(|s| !s.label.is_empty()).collect();
            strip_width(&l, cell_w)
        })
        .max()
        .unwrap_or(0);
    let mut shared: Vec<&XySeries> = Vec::new();
    for ((panel, area), slot) in panels.iter().zip(areas.iter()).zip(&slots) {
        let labelled: Vec<&XySeries> = panel
            .series
            .iter()
            .filter(|s| !s.label.is_empty())
            .collect();
        let (plot_area, strip) = if *slot == LegendSlot::Strip {
            let w = area.dim_in_pixel().0;
            let (a, b) = area.split_horizontally(w - strip_w);
            (a, Some(b))
        } else {
            (area.clone(), None)
        };
        if let LegendSlot::FreeCell(..) = slot {
            for s in &labelled {
                if !shared.iter().any(|t| t.label == s.label) {
                    shared.push(s);
                }
            }
        }
        let (lo, hi) = match panel.y_range {
            Some([a, b]) => (a, b.max(a + 1e-9)),
            None => {
                let (lo, hi) = finite_range(panel.series.iter().flat_map(|s| {
                    s.y.iter().copied().chain(
                        s.y_interval
                            .iter()
                            .flatten()
                            .flat_map(|iv| iv.iter().copied()),
                    )
                }))
                .unwrap_or((0.0, 1.0));
                let pad = ((hi - lo) * 0.08).max(1e-3);
                (lo - pad, hi + pad)
            }
        };
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(8)
            .margin_right(24)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x_min..x_max, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(fig.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some(w) = &fig.window {
            let [a, b] = w.range;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, lo), (b, hi)],
                    RGBColor(200, 200, 200).mix(0.35).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        for m in &fig.marks {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(m.x, lo), (m.x, hi)],
                    4,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
        }
        for s in &panel.series {
            let c = series_color(s);
            let pts: Vec<(f64, f64)> =
                s.x.iter()
                    .copied()
                    .zip(s.y.iter().copied())
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
            let style = c.stroke_width(series_width(s));
            let inside = matches!(slot, LegendSlot::Inside(_));
            match s.style {
                LineStyle::HollowMarkers => {
                    let anno = chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.stroke_width(2))))
                        .map_err(|e| e.to_string())?;
                    if inside && !s.label.is_empty() {
                        anno.label(s.label.as_str())
                            .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.stroke_width(2)));
                    }
                }
                _ => {
                    let anno = match s.style {
                        LineStyle::Dashed | LineStyle::Bound => chart
                            .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
                            .map_err(|e| e.to_string())?,
                        _ => chart
                            .draw_series(LineSeries::new(pts.clone(), style))
                            .map_err(|e| e.to_string())?,
                    };
                    if inside && !s.label.is_empty() {
                        let dashed = matches!(s.style, LineStyle::Dashed | LineStyle::Bound);
                        anno.label(s.label.as_str()).legend(move |(x, y)| {
                            if dashed {
                                PathElement::new(vec![(x, y), (x + 7, y)], style)
                            } else {
                                PathElement::new(vec![(x, y), (x + 16, y)], style)
                            }
                        });
                    }
                }
            }
            if s.style == LineStyle::Markers {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                    .map_err(|e| e.to_string())?;
            }
            if let Some(iv) = &s.y_interval {
                let bars =
                    s.x.iter()
                        .zip(iv)
                        .filter(|(x, [a, b])| x.is_finite() && a.is_finite() && b.is_finite());
                let cap = (x_max - x_min) * 0.006;
                for (&x, &[a, b]) in bars {
                    chart
                        .draw_series([
                            PathElement::new(vec![(x, a), (x, b)], c.stroke_width(1)),
                            PathElement::new(vec![(x - cap, a), (x + cap, a)], c.stroke_width(1)),
                            PathElement::new(vec![(x - cap, b), (x + cap, b)], c.stroke_width(1)),
                        ])
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        if let LegendSlot::Inside(pos) = slot {
            chart
                .configure_series_labels()
                .position(match pos {
                    LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
                    LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
                    LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
                    LegendPosition::UpperRight | LegendPosition::Outside => {
                        SeriesLabelPosition::UpperRight
                    }
                })
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 11))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        if let Some(strip) = strip {
            draw_legend_entries(&strip.margin(30, 0, 0, 0), &labelled)?;
        }
    }
    if let Some(LegendSlot::FreeCell(r, c)) =
        slots.iter().find(|s| matches!(s, LegendSlot::FreeCell(..)))
    {
        let cell = &areas[r * cols + c];
        draw_legend_entries(&cell.margin(30, 0, 70, 0), &shared)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// An x–y figure ([`XyFigure`]): panels sharing the x axis, each series with its own x values,
/// with an optional labelled shaded window and labelled vertical marks.
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn xy_figure(path: &Path, fig: &XyFigure) -> Result<(), PlotError> {
    register_font();
    let (rows, cols) = grid_of(fig.panels.len());
    let size = match rows {
        0 | 1 => (1000, 620),
        _ => (if cols > 1 { 1400 } else { 900 }, 80 + 230 * rows as u32),
    };
    render!(path, size, draw_xy(fig))
}

/// An x–y line chart of one or more panels sharing the x axis (`x_label`), each series with its
/// own x values, with an optional shaded x window (e.g. the encounter on a time axis).
///
/// # Errors
/// [`PlotError`] naming the file.
pub fn xy_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[XyPanel],
    x_window: Option<[f64; 2]>,
) -> Result<(), PlotError> {
    xy_figure(
        path,
        &XyFigure {
            title: title.to_string(),
            x_label: x_label.to_string(),
            panels: panels.to_vec(),
            window: x_window.map(|range| XWindow {
                range,
                label: String::new(),
            }),
            marks: Vec::new(),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_diverging_scale_is_centred_on_zero_and_symmetric() {
        // A downdraft section: −12 to +41 m/s. The bar spans ±41, zero is white, ±v mirror.
        let z = vec![vec![-12.0, 0.0, 41.0], vec![5.0, -3.0, f64::NAN]];
        let (lo, hi) = color_range(&z, ColorScale::Diverging);
        assert_eq!((lo, hi), (-41.0, 41.0));
        assert_eq!(
            scale_color(0.0, lo, hi, ColorScale::Diverging),
            RGBColor(247, 247, 247)
        );
        let lum = |c: RGBColor| u32::from(c.0) + u32::from(c.1) + u32::from(c.2);
        for v in [1.0, 5.0, 12.0, 30.0, 41.0] {
            let (p, n) = (
                scale_color(v, lo, hi, ColorScale::Diverging),
                scale_color(-v, lo, hi, ColorScale::Diverging),
            );
            assert!(
                p.0 > p.2 && n.2 > n.0,
                "red above zero, blue below: {p:?} {n:?}"
            );
            // Equal magnitudes are equally far from white.
            let (dp, dn) = (741 - lum(p) as i64, 741 - lum(n) as i64);
            assert!(dp > 0 && dn > 0);
            let t = v / 41.0;
            let want_p = (741.0 - (178.0 + 24.0 + 43.0)) * t;
            let want_n = (741.0 - (33.0 + 102.0 + 172.0)) * t;
            assert!((dp as f64 - want_p).abs() <= 3.0 && (dn as f64 - want_n).abs() <= 3.0);
        }
        // The sequential scale keeps the data's range.
        assert_eq!(color_range(&z, ColorScale::Sequential), (-12.0, 41.0));
    }

    fn labelled(n: usize, legend: LegendPosition) -> Vec<XyPanel> {
        (0..n)
            .map(|_| XyPanel {
                series: vec![XySeries {
                    label: "a".into(),
                    x: vec![0.0, 1.0],
                    y: vec![0.0, 1.0],
                    ..Default::default()
                }],
                legend,
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn outside_legends_go_to_the_free_cell_or_a_strip_never_over_the_data() {
        // Five panels on a 3 × 2 grid: the sixth cell is free and takes every legend.
        assert_eq!(grid_of(5), (3, 2));
        let s = legend_slots(&labelled(5, LegendPosition::Outside));
        assert!(s.iter().all(|s| *s == LegendSlot::FreeCell(2, 1)), "{s:?}");
        // Four panels fill their grid: a strip beside each.
        let s = legend_slots(&labelled(4, LegendPosition::Outside));
        assert!(s.iter().all(|s| *s == LegendSlot::Strip), "{s:?}");
        // Inside legends stay in their corner; unlabelled panels get none.
        let mut p = labelled(2, LegendPosition::LowerLeft);
        p[1].series[0].label.clear();
        assert_eq!(
            legend_slots(&p),
            vec![
                LegendSlot::Inside(LegendPosition::LowerLeft),
                LegendSlot::None
            ]
        );
        // A strip leaves most of the panel to the plot.
        let a = XySeries {
            label: "daemon (onnx:policies/ar-ppo-ops.onnx) over MAVLink".into(),
            ..Default::default()
        };
        assert_eq!(strip_width(&[&a], 700), 315, "at most 45 % of the panel");
        let short = XySeries {
            label: "lever".into(),
            ..Default::default()
        };
        assert_eq!(strip_width(&[&short, &a], 2000), 50 + 7 * 51);
    }
}
