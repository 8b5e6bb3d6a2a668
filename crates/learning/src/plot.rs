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

#[allow(clippy::too_many_arguments)]
fn draw_heatmap<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x: &[f64],
    y: &[f64],
    z: &[Vec<f64>],
    x_label: &str,
    y_label: &str,
    z_label: &str,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 110);
    let (zmin, zmax) = z
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = (zmax - zmin).max(1e-9);
    let color = |v: f64| {
        let u = ((v - zmin) / span).clamp(0.0, 1.0);
        plotters::style::colors::colormaps::ViridisRGB::get_color(u)
    };
    let (x0, x1) = (x[0], x[x.len() - 1]);
    let (y0, y1) = (y[0], y[y.len() - 1]);
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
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
    let mut cb = ChartBuilder::on(&bar)
        .margin(10)
        .margin_top(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, zmin..zmax)
        .map_err(|e| e.to_string())?;
    cb.configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .y_desc(z_label)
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

/// A heatmap `z[j][i]` over `x[i]`, `y[j]` with a colour bar.
///
/// # Errors
/// [`PlotError`] naming the file.
#[allow(clippy::too_many_arguments)]
pub fn heatmap(
    path: &Path,
    title: &str,
    x: &[f64],
    y: &[f64],
    z: &[Vec<f64>],
    x_label: &str,
    y_label: &str,
    z_label: &str,
) -> Result<(), PlotError> {
    register_font();
    let size = (1000, 600);
    render!(
        path,
        size,
        draw_heatmap(title, x, y, z, x_label, y_label, z_label)
    )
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

fn draw_xy<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    panels: &[XyPanel],
    x_window: Option<[f64; 2]>,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let cols = if panels.len() > 4 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    let (x_min, x_max) = finite_range(
        panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.x.iter().copied())),
    )
    .unwrap_or((0.0, 1.0));
    let x_pad = if x_window.is_some() {
        0.0
    } else {
        (x_max - x_min) * 0.03
    };
    let (x_min, x_max) = (x_min - x_pad, (x_max + x_pad).max(x_min + 1e-9));
    for (panel, area) in panels.iter().zip(areas.iter()) {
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
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .margin_right(24)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x_min..x_max, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some([a, b]) = x_window {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, lo), (b, hi)],
                    RGBColor(200, 200, 200).mix(0.35).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        for s in &panel.series {
            let c = if s.style == LineStyle::Bound {
                BLACK
            } else {
                COLORS[s.color % COLORS.len()]
            };
            let pts: Vec<(f64, f64)> =
                s.x.iter()
                    .copied()
                    .zip(s.y.iter().copied())
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
            let width = match s.style {
                LineStyle::Dashed => 1,
                LineStyle::Bound => 3,
                _ => 2,
            };
            let style = c.stroke_width(width);
            let anno = match s.style {
                LineStyle::Dashed | LineStyle::Bound => chart
                    .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
                    .map_err(|e| e.to_string())?,
                _ => chart
                    .draw_series(LineSeries::new(pts.clone(), style))
                    .map_err(|e| e.to_string())?,
            };
            if !s.label.is_empty() {
                let dashed = matches!(s.style, LineStyle::Dashed | LineStyle::Bound);
                anno.label(s.label.as_str()).legend(move |(x, y)| {
                    if dashed {
                        PathElement::new(vec![(x, y), (x + 7, y)], style)
                    } else {
                        PathElement::new(vec![(x, y), (x + 16, y)], style)
                    }
                });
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
        if panel.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .position(match panel.legend {
                    LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
                    LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
                    LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
                    LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
                })
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 11))
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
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
    register_font();
    let cols = if panels.len() > 4 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols) as u32;
    let size = match rows {
        0 | 1 => (1000, 620),
        _ => (if cols > 1 { 1400 } else { 900 }, 80 + 230 * rows),
    };
    render!(path, size, draw_xy(title, x_label, panels, x_window))
}
