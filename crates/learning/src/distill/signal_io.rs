//! The table side of `shearguard signal`: parse a CSV with a header row (the project's
//! trajectory CSV, unit-suffixed names such as `elevator_deg`), run denoising / MSSA on chosen
//! columns and copy the other columns unchanged, and build tree / PrefixSpan inputs and JSON
//! reports. Text in, text out: the binary reads and (atomically) writes the files; every error
//! names the file, the 1-based line and the column.
//!
//! The CSV dialect is the project's: comma separated, no quoting, one header row, blank lines
//! ignored, `\r\n` accepted. Processed values are written in Rust's shortest round-trip form.

use super::DistillError;
use super::cart::{Tree, TreeParams};
use super::dwt::{self, DenoiseConfig, Denoised};
use super::mssa::{self, Mssa, MssaConfig, WmssaConfig};
use super::prefixspan::{self, Pattern};
use serde::Serialize;
use std::io::{Read, Write};
use std::path::Path;

/// The columns `signal denoise|mssa` process when none are named: the four actuator positions
/// of the trajectory CSV (the paper conditions the control signals).
pub const DEFAULT_SIGNAL_COLUMNS: [&str; 4] =
    ["throttle", "elevator_deg", "aileron_deg", "rudder_deg"];

/// A parsed CSV table (cells kept as text so that untouched columns are copied verbatim).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of cells (each as long as the header).
    pub rows: Vec<Vec<String>>,
    /// 1-based source line of each row (for error messages).
    pub lines: Vec<usize>,
}

fn csv_err(
    file: &Path,
    line: usize,
    column: Option<&str>,
    reason: impl Into<String>,
) -> DistillError {
    DistillError::Csv {
        file: file.to_path_buf(),
        line,
        column: column.map(str::to_string),
        reason: reason.into(),
    }
}

/// Parse CSV text; `file` only names the source in errors.
///
/// # Errors
/// [`DistillError::Csv`] for a missing or duplicate-named header, a row with the wrong number
/// of fields, or a quoted field.
pub fn parse_table(text: &str, file: &Path) -> Result<Table, DistillError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut header: Option<Vec<String>> = None;
    let (mut rows, mut lines) = (Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        if line.trim().is_empty() {
            continue;
        }
        if line.contains('"') {
            return Err(csv_err(
                file,
                line_no,
                None,
                "quoted fields are not supported",
            ));
        }
        let cells: Vec<String> = line.split(',').map(|c| c.trim().to_string()).collect();
        match &header {
            None => {
                for (k, name) in cells.iter().enumerate() {
                    if name.is_empty() {
                        return Err(csv_err(
                            file,
                            line_no,
                            None,
                            format!("header field {} is empty", k + 1),
                        ));
                    }
                    if cells[..k].contains(name) {
                        return Err(csv_err(file, line_no, Some(name), "duplicate column name"));
                    }
                }
                header = Some(cells);
            }
            Some(h) => {
                if cells.len() != h.len() {
                    return Err(csv_err(
                        file,
                        line_no,
                        None,
                        format!("{} fields, the header has {}", cells.len(), h.len()),
                    ));
                }
                rows.push(cells);
                lines.push(line_no);
            }
        }
    }
    let Some(header) = header else {
        return Err(csv_err(file, 1, None, "no header row (empty file)"));
    };
    Ok(Table {
        header,
        rows,
        lines,
    })
}

/// Read and parse a CSV from a reader.
///
/// # Errors
/// [`DistillError::Io`] on a read error (or invalid UTF-8), then those of [`parse_table`].
pub fn read_table<R: Read>(mut r: R, file: &Path) -> Result<Table, DistillError> {
    let mut text = String::new();
    r.read_to_string(&mut text)
        .map_err(|source| DistillError::Io {
            file: file.to_path_buf(),
            cause: source,
        })?;
    parse_table(&text, file)
}

impl Table {
    /// Index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The values of column `col` as finite numbers.
    ///
    /// # Errors
    /// [`DistillError::Csv`] naming the line and column of the first cell that is not a finite
    /// number.
    pub fn numeric(&self, file: &Path, col: usize) -> Result<Vec<f64>, DistillError> {
        let name = &self.header[col];
        self.rows
            .iter()
            .zip(&self.lines)
            .map(|(row, &line)| {
                let cell = &row[col];
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    Ok(_) => Err(csv_err(
                        file,
                        line,
                        Some(name),
                        format!("`{cell}` is not a finite number"),
                    )),
                    Err(_) => Err(csv_err(
                        file,
                        line,
                        Some(name),
                        format!("`{cell}` is not a number"),
                    )),
                }
            })
            .collect()
    }

    /// Replace column `col` with `values` (shortest round-trip formatting).
    ///
    /// # Panics
    /// If `values` has a different length than the table.
    pub fn set_numeric(&mut self, col: usize, values: &[f64]) {
        assert_eq!(
            values.len(),
            self.rows.len(),
            "set_numeric: length mismatch"
        );
        for (row, v) in self.rows.iter_mut().zip(values) {
            row[col] = format!("{v}");
        }
    }

    /// Write the table as CSV.
    ///
    /// # Errors
    /// Those of the writer.
    pub fn write<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        writeln!(w, "{}", self.header.join(","))?;
        for row in &self.rows {
            writeln!(w, "{}", row.join(","))?;
        }
        Ok(())
    }

    /// Resolve column names (or, with `None`, [`DEFAULT_SIGNAL_COLUMNS`]) to indices.
    ///
    /// # Errors
    /// [`DistillError::Csv`] (line 1, the header) for a name that is not a column, a repeated
    /// name, or defaults that are missing.
    pub fn resolve(
        &self,
        file: &Path,
        names: Option<&[String]>,
    ) -> Result<Vec<usize>, DistillError> {
        let names: Vec<String> = match names {
            Some(n) if !n.is_empty() => n.to_vec(),
            _ => {
                if let Some(missing) = DEFAULT_SIGNAL_COLUMNS
                    .iter()
                    .find(|c| self.column(c).is_none())
                {
                    return Err(csv_err(
                        file,
                        1,
                        Some(missing),
                        format!(
                            "default column missing (defaults: {}); name the columns with --columns",
                            DEFAULT_SIGNAL_COLUMNS.join(",")
                        ),
                    ));
                }
                DEFAULT_SIGNAL_COLUMNS
                    .iter()
                    .map(|s| s.to_string())
                    .collect()
            }
        };
        let mut out = Vec::with_capacity(names.len());
        for n in &names {
            let Some(i) = self.column(n) else {
                return Err(csv_err(
                    file,
                    1,
                    Some(n),
                    format!("no such column (columns: {})", self.header.join(",")),
                ));
            };
            if out.contains(&i) {
                return Err(csv_err(file, 1, Some(n), "column named twice"));
            }
            out.push(i);
        }
        Ok(out)
    }
}

/// Per-column summary of a denoising run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DenoiseReport {
    /// Column name.
    pub column: String,
    /// σ per detail band, coarsest first.
    pub sigma: Vec<f64>,
    /// λ per detail band, coarsest first.
    pub lambda: Vec<f64>,
}

/// Turn a per-signal error into one that names the file and column.
fn in_column(e: DistillError, file: &Path, table: &Table, col: usize) -> DistillError {
    let line = match &e {
        DistillError::NonFinite { index, .. } => table.lines.get(*index).copied().unwrap_or(1),
        _ => 1,
    };
    match e {
        e @ (DistillError::Csv { .. } | DistillError::Io { .. }) => e,
        other => csv_err(file, line, Some(&table.header[col]), other.to_string()),
    }
}

/// Denoise the columns `cols` of `table` in place.
///
/// # Errors
/// A non-numeric cell, or a column too short to denoise (naming file and column).
pub fn denoise_table(
    table: &mut Table,
    file: &Path,
    cols: &[usize],
    cfg: &DenoiseConfig,
) -> Result<Vec<DenoiseReport>, DistillError> {
    let mut out = Vec::with_capacity(cols.len());
    for &c in cols {
        let x = table.numeric(file, c)?;
        let Denoised {
            signal,
            sigma,
            lambda,
        } = dwt::denoise(&x, cfg).map_err(|e| in_column(e, file, table, c))?;
        table.set_numeric(c, &signal);
        out.push(DenoiseReport {
            column: table.header[c].clone(),
            sigma,
            lambda,
        });
    }
    Ok(out)
}

/// Summary of an MSSA run on a table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MssaReport {
    /// The processed columns.
    pub columns: Vec<String>,
    /// The configuration used.
    pub config: MssaConfig,
    /// The wavelet denoising applied first (W-MSSA), if any, with its per-column σ/λ.
    pub denoise: Option<(DenoiseConfig, Vec<DenoiseReport>)>,
    /// All singular values, descending.
    pub singular_values: Vec<f64>,
    /// Components kept.
    pub components: usize,
    /// Their energy fraction.
    pub energy_fraction: f64,
}

/// MSSA (optionally W-MSSA: denoise first) of the columns `cols` of `table`, replaced in place
/// by the reconstruction.
///
/// # Errors
/// A non-numeric cell, or an MSSA configuration that does not fit the data.
pub fn mssa_table(
    table: &mut Table,
    file: &Path,
    cols: &[usize],
    cfg: &MssaConfig,
    denoise: Option<&DenoiseConfig>,
) -> Result<MssaReport, DistillError> {
    let den = match denoise {
        Some(d) => Some((*d, denoise_table(table, file, cols, d)?)),
        None => None,
    };
    let channels: Vec<Vec<f64>> = cols
        .iter()
        .map(|&c| table.numeric(file, c))
        .collect::<Result<_, _>>()?;
    let names: Vec<String> = cols.iter().map(|&c| table.header[c].clone()).collect();
    let m: Mssa = mssa::mssa(&channels, cfg)
        .map_err(|e| csv_err(file, 1, Some(&names.join(",")), e.to_string()))?;
    for (&c, rec) in cols.iter().zip(&m.reconstruction) {
        table.set_numeric(c, rec);
    }
    Ok(MssaReport {
        columns: names,
        config: *cfg,
        denoise: den,
        singular_values: m.singular_values,
        components: m.components,
        energy_fraction: m.energy_fraction,
    })
}

/// W-MSSA of a table with a [`WmssaConfig`] (denoise, then MSSA).
///
/// # Errors
/// See [`mssa_table`].
pub fn wmssa_table(
    table: &mut Table,
    file: &Path,
    cols: &[usize],
    cfg: &WmssaConfig,
) -> Result<MssaReport, DistillError> {
    mssa_table(table, file, cols, &cfg.mssa, Some(&cfg.denoise))
}

/// A tree-fitting dataset taken from a table.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeData {
    /// Feature names.
    pub features: Vec<String>,
    /// Rows of feature values.
    pub x: Vec<Vec<f64>>,
    /// Targets (class labels as numbers for classification).
    pub y: Vec<f64>,
    /// Sample weights, if a weight column was named.
    pub weights: Option<Vec<f64>>,
}

/// Take features, target and optional weights from a table. Without `features`, every column
/// other than the target and the weights is a feature.
///
/// # Errors
/// Unknown columns or non-numeric cells.
pub fn tree_data(
    table: &Table,
    file: &Path,
    target: &str,
    features: Option<&[String]>,
    weights: Option<&str>,
) -> Result<TreeData, DistillError> {
    let find = |n: &str| {
        table.column(n).ok_or_else(|| {
            csv_err(
                file,
                1,
                Some(n),
                format!("no such column (columns: {})", table.header.join(",")),
            )
        })
    };
    let t = find(target)?;
    let w = weights.map(find).transpose()?;
    let fcols: Vec<usize> = match features {
        Some(f) if !f.is_empty() => f.iter().map(|n| find(n)).collect::<Result<_, _>>()?,
        _ => (0..table.header.len())
            .filter(|&c| c != t && Some(c) != w)
            .collect(),
    };
    if fcols.is_empty() {
        return Err(csv_err(file, 1, None, "no feature columns"));
    }
    let cols: Vec<Vec<f64>> = fcols
        .iter()
        .map(|&c| table.numeric(file, c))
        .collect::<Result<_, _>>()?;
    let x = (0..table.rows.len())
        .map(|r| cols.iter().map(|c| c[r]).collect())
        .collect();
    Ok(TreeData {
        features: fcols.iter().map(|&c| table.header[c].clone()).collect(),
        x,
        y: table.numeric(file, t)?,
        weights: w.map(|c| table.numeric(file, c)).transpose()?,
    })
}

/// Class labels from numeric targets: each must be a non-negative integer.
///
/// # Errors
/// [`DistillError::Csv`] naming the line of the first target that is not.
pub fn class_labels(
    table: &Table,
    file: &Path,
    target: &str,
    y: &[f64],
) -> Result<Vec<usize>, DistillError> {
    y.iter()
        .enumerate()
        .map(|(i, &v)| {
            if v >= 0.0 && v.fract() == 0.0 && v < 1e9 {
                Ok(v as usize)
            } else {
                Err(csv_err(
                    file,
                    table.lines[i],
                    Some(target),
                    format!("class label `{v}` is not a non-negative integer"),
                ))
            }
        })
        .collect()
}

/// The JSON report of `signal tree`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreeReport {
    /// Feature names, in feature-index order.
    pub features: Vec<String>,
    /// Growth limits.
    pub params: TreeParams,
    /// The fitted tree.
    pub tree: Tree,
    /// Depth.
    pub depth: usize,
    /// Leaves.
    pub n_leaves: usize,
    /// `export_text` (sklearn format).
    pub export_text: String,
}

/// Fit a tree to `data` and report it.
///
/// # Errors
/// Those of [`Tree::fit_classifier`] / [`Tree::fit_regressor`] and [`class_labels`].
pub fn fit_tree_report(
    table: &Table,
    file: &Path,
    target: &str,
    data: &TreeData,
    regression: bool,
    params: &TreeParams,
    decimals: usize,
) -> Result<TreeReport, DistillError> {
    let w = data.weights.as_deref();
    let tree = if regression {
        Tree::fit_regressor(&data.x, &data.y, w, params)?
    } else {
        let y = class_labels(table, file, target, &data.y)?;
        Tree::fit_classifier(&data.x, &y, w, params)?
    };
    let names: Vec<&str> = data.features.iter().map(String::as_str).collect();
    Ok(TreeReport {
        features: data.features.clone(),
        params: *params,
        depth: tree.depth(),
        n_leaves: tree.n_leaves(),
        export_text: tree.export_text(&names, None, decimals),
        tree,
    })
}

/// Parse a sequence database: one sequence per non-blank line, items separated by commas
/// and/or whitespace.
pub fn parse_sequences(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| {
            l.split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect::<Vec<_>>()
        })
        .filter(|s| !s.is_empty())
        .collect()
}

/// The JSON report of `signal prefixspan`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrefixSpanReport {
    /// Number of sequences.
    pub sequences: usize,
    /// Minimum support.
    pub min_support: usize,
    /// Maximum pattern length.
    pub max_len: usize,
    /// Gap constraint, if any.
    pub max_gap: Option<usize>,
    /// Whether only closed patterns are listed.
    pub closed: bool,
    /// The patterns.
    pub patterns: Vec<Pattern<String>>,
}

/// Mine `db` and report.
pub fn prefixspan_report(
    db: &[Vec<String>],
    min_support: usize,
    max_len: usize,
    max_gap: Option<usize>,
    closed: bool,
) -> PrefixSpanReport {
    let all = match max_gap {
        None => prefixspan::prefixspan(db, min_support, max_len),
        Some(g) => prefixspan::prefixspan_gap(db, min_support, max_len, g),
    };
    PrefixSpanReport {
        sequences: db.len(),
        min_support,
        max_len,
        max_gap,
        closed,
        patterns: if closed {
            prefixspan::closed(&all)
        } else {
            all
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_errors() {
        let f = Path::new("x.csv");
        let t = parse_table("t_s,a_m,b\r\n0,1,x\n\n0.1,2,y\n", f).unwrap();
        assert_eq!(t.header, vec!["t_s", "a_m", "b"]);
        assert_eq!(t.lines, vec![2, 4]);
        assert_eq!(t.numeric(f, 1).unwrap(), vec![1.0, 2.0]);
        let e = t.numeric(f, 2).unwrap_err().to_string();
        assert_eq!(e, "x.csv:2: column `b`: `x` is not a number");
        let e = parse_table("a,b\n1\n", f).unwrap_err().to_string();
        assert_eq!(e, "x.csv:2: 1 fields, the header has 2");
        let e = parse_table("a,a\n", f).unwrap_err().to_string();
        assert_eq!(e, "x.csv:1: column `a`: duplicate column name");
        let e = parse_table("a\n1\nnan\n", f)
            .unwrap()
            .numeric(f, 0)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "x.csv:3: column `a`: `nan` is not a finite number");
        let e = t
            .resolve(f, Some(&["zz".to_string()]))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.csv:1: column `zz`: no such column"), "{e}");
        let e = t.resolve(f, None).unwrap_err().to_string();
        assert!(
            e.contains("column `throttle`: default column missing"),
            "{e}"
        );
    }

    #[test]
    fn denoise_keeps_other_columns_verbatim() {
        let f = Path::new("x.csv");
        let mut text = String::from("t_s,sig,flag\n");
        for i in 0..64 {
            text.push_str(&format!(
                "{:.2},{},{}\n",
                i as f64 * 0.1,
                (i as f64 * 0.3).sin(),
                i % 2
            ));
        }
        let mut t = parse_table(&text, f).unwrap();
        let orig = t.clone();
        let cols = t.resolve(f, Some(&["sig".into()])).unwrap();
        let rep = denoise_table(&mut t, f, &cols, &DenoiseConfig::default()).unwrap();
        assert_eq!(rep[0].lambda.len(), 3);
        for (a, b) in t.rows.iter().zip(&orig.rows) {
            assert_eq!(a[0], b[0]);
            assert_eq!(a[2], b[2]);
        }
        let mut out = Vec::new();
        t.write(&mut out).unwrap();
        let back = parse_table(std::str::from_utf8(&out).unwrap(), f).unwrap();
        assert_eq!(back, t, "write/parse round trip");
    }
}
