//! `metrics.csv`: writing, strict reading (errors naming the line and column), merging shards.

use super::*;

/// The columns of the oldest `metrics.csv` still read (through `warning_s`): the shipped
/// paper-protocol campaigns have them.
pub const OLDEST_METRICS_COLUMNS: usize = 25;

/// What an older file's missing text columns read as.
pub const NOT_RECORDED: &str = "not-recorded";

/// Write `metrics.csv` (header, then one line per row).
///
/// # Errors
/// I/O errors of the writer; `InvalidData` if a text field contains a comma, quote or newline.
pub fn write_metrics_csv<W: Write>(rows: &[RunMetrics], mut out: W) -> std::io::Result<()> {
    writeln!(out, "{}", METRICS_COLUMNS.join(","))?;
    for r in rows {
        let fields = r.fields();
        if let Some(f) = fields.iter().find(|f| f.contains([',', '"', '\n', '\r'])) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("field `{f}` contains a comma, quote or newline"),
            ));
        }
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}

/// An error reading a metrics CSV or merging several. Names the file (and the line).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// Read error.
    #[error("{path}: cannot read")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A malformed line.
    #[error("{path}:{line}: {message}")]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The same run in two places.
    #[error(
        "{path}:{line}: duplicate run (controller `{controller}`, case `{case_id}`, seed {seed}), first at {first}"
    )]
    Duplicate {
        /// The file of the second occurrence.
        path: PathBuf,
        /// Its line.
        line: usize,
        /// Controller.
        controller: String,
        /// Case.
        case_id: String,
        /// Seed.
        seed: u64,
        /// `file:line` of the first occurrence.
        first: String,
    },
    /// A case index that names different cases in different files (different suites).
    #[error(
        "{path}:{line}: case index {case_index} is `{case_id}` here but `{other}` at {first} (different suites?)"
    )]
    CaseMismatch {
        /// The file.
        path: PathBuf,
        /// Its line.
        line: usize,
        /// The index.
        case_index: usize,
        /// The id here.
        case_id: String,
        /// The id seen first.
        other: String,
        /// Where it was seen first.
        first: String,
    },
    /// Nothing to merge.
    #[error("no metrics files to merge")]
    Empty,
}

/// Read a `metrics.csv` strictly: the exact header of [`METRICS_COLUMNS`], every field parsed,
/// `survived` consistent with `outcome`. Errors name the file and line.
///
/// # Errors
/// [`MetricsError`].
pub fn read_metrics_csv(path: &Path) -> Result<Vec<RunMetrics>, MetricsError> {
    let file = std::fs::File::open(path).map_err(|source| MetricsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_metrics_csv(std::io::BufReader::new(file), path)
}

/// Parse a metrics CSV from `reader`; `path` is used in messages.
///
/// # Errors
/// [`MetricsError`].
pub fn parse_metrics_csv<R: BufRead>(
    reader: R,
    path: &Path,
) -> Result<Vec<RunMetrics>, MetricsError> {
    let err = |line: usize, message: String| MetricsError::Line {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut rows = Vec::new();
    let mut header_seen = false;
    // Files written before a column was added have the columns of their time: a prefix of
    // today's, at least the oldest set. The columns they lack read as not recorded.
    let mut ncols = METRICS_COLUMNS.len();
    for (i, l) in reader.lines().enumerate() {
        let n = i + 1;
        let l = l.map_err(|source| MetricsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if !header_seen {
            let have: Vec<&str> = l.split(',').collect();
            if have.len() < OLDEST_METRICS_COLUMNS
                || have.len() > METRICS_COLUMNS.len()
                || have[..] != METRICS_COLUMNS[..have.len()]
            {
                return Err(err(
                    n,
                    format!(
                        "header `{l}` is not the metrics header `{}` (or, for an older file, its first {OLDEST_METRICS_COLUMNS} or more columns)",
                        METRICS_COLUMNS.join(",")
                    ),
                ));
            }
            ncols = have.len();
            header_seen = true;
            continue;
        }
        if l.is_empty() {
            return Err(err(n, "empty line".into()));
        }
        let mut f: Vec<&str> = l.split(',').collect();
        if f.len() != ncols {
            return Err(err(n, format!("{} fields for {ncols} columns", f.len())));
        }
        f.resize(METRICS_COLUMNS.len(), "");
        let num = |k: usize| -> Result<f64, MetricsError> {
            if k >= ncols {
                return Ok(f64::NAN);
            }
            f[k].parse::<f64>().map_err(|_| {
                err(
                    n,
                    format!("{}: `{}` is not a number", METRICS_COLUMNS[k], f[k]),
                )
            })
        };
        let int = |k: usize| -> Result<u64, MetricsError> {
            f[k].parse::<u64>().map_err(|_| {
                err(
                    n,
                    format!(
                        "{}: `{}` is not a non-negative integer",
                        METRICS_COLUMNS[k], f[k]
                    ),
                )
            })
        };
        let opt = |k: usize| -> Result<Option<f64>, MetricsError> {
            if f[k].is_empty() {
                Ok(None)
            } else {
                num(k).map(Some)
            }
        };
        let text = |k: usize| -> Result<String, MetricsError> {
            if k >= ncols {
                Ok(NOT_RECORDED.to_string())
            } else if f[k].is_empty() {
                Err(err(n, format!("{}: empty", METRICS_COLUMNS[k])))
            } else {
                Ok(f[k].to_string())
            }
        };
        let outcome = text(10)?;
        // `running` (files written before) is read as `survived`.
        let Some(parsed) = Outcome::from_label(&outcome) else {
            return Err(err(n, format!("outcome: unknown `{outcome}`")));
        };
        let outcome = parsed.label().to_string();
        let survived = match f[11] {
            "1" => true,
            "0" => false,
            s => return Err(err(n, format!("survived: `{s}` is not 0 or 1"))),
        };
        if survived != parsed.is_survival() {
            return Err(err(
                n,
                format!("survived = {} contradicts outcome `{outcome}`", f[11]),
            ));
        }
        let crossing = text(7)?;
        if !["right", "left", "centre"].contains(&crossing.as_str()) {
            return Err(err(n, format!("crossing: unknown `{crossing}`")));
        }
        rows.push(RunMetrics {
            case_index: usize::try_from(int(0)?)
                .map_err(|_| err(n, "case_index too large".into()))?,
            controller: text(1)?,
            case_id: text(2)?,
            base: text(3)?,
            max_downdraft_mps: num(4)?,
            radius_m: num(5)?,
            lateral_offset_m: num(6)?,
            crossing,
            turbulence_w20_kt: num(8)?,
            seed: int(9)?,
            outcome,
            survived,
            end_time_s: num(12)?,
            min_height_m: num(13)?,
            min_airspeed_mps: num(14)?,
            max_alpha_deg: num(15)?,
            time_above_shaker_s: num(16)?,
            peak_abs_pitch_deg: num(17)?,
            peak_abs_roll_deg: num(18)?,
            peak_abs_yaw_change_deg: num(19)?,
            max_throttle_rate_per_s: num(20)?,
            max_elevator_rate_degps: num(21)?,
            max_aileron_rate_degps: num(22)?,
            max_rudder_rate_degps: num(23)?,
            warning_s: opt(24)?,
            phase: text(25)?,
            warning_height_m: opt(26)?,
            burst_model: text(27)?,
            mass_kg: num(28)?,
            model_error: text(29)?,
            sensors: text(30)?,
            rta_interventions: if f[31].is_empty() {
                None
            } else {
                Some(
                    u32::try_from(int(31)?)
                        .map_err(|_| err(n, "rta_interventions too large".into()))?,
                )
            },
            rta_recovery_time_s: opt(32)?,
            min_throttle_warning_low: opt(33)?,
            height_lost_after_warning_m: opt(34)?,
            rta_alpha_engaged: match f[35] {
                "" => None,
                "1" => Some(true),
                "0" => Some(false),
                s => return Err(err(n, format!("rta_alpha_engaged: `{s}` is not 0 or 1"))),
            },
            rta_alpha_time_s: opt(36)?,
            rta_thrust_time_s: opt(37)?,
        });
    }
    if !header_seen {
        return Err(err(1, "empty file (no header)".into()));
    }
    Ok(rows)
}

/// Merge the rows of several metrics files (`(file, rows)` in the given order): no run twice
/// (controller, case, seed), each case index naming one case; the result is sorted by case index
/// (stable, so within a case the file order is kept) — shards merge to the unsharded order.
///
/// # Errors
/// [`MetricsError`] naming the file and line.
pub fn merge(files: &[(PathBuf, Vec<RunMetrics>)]) -> Result<Vec<RunMetrics>, MetricsError> {
    if files.is_empty() {
        return Err(MetricsError::Empty);
    }
    let mut seen: HashMap<(String, String, u64), String> = HashMap::new();
    let mut cases: HashMap<usize, (String, String)> = HashMap::new();
    let mut out = Vec::new();
    for (path, rows) in files {
        for (i, r) in rows.iter().enumerate() {
            let line = i + 2;
            let here = format!("{}:{line}", path.display());
            if let Some((id, first)) = cases.get(&r.case_index) {
                if *id != r.case_id {
                    return Err(MetricsError::CaseMismatch {
                        path: path.clone(),
                        line,
                        case_index: r.case_index,
                        case_id: r.case_id.clone(),
                        other: id.clone(),
                        first: first.clone(),
                    });
                }
            } else {
                cases.insert(r.case_index, (r.case_id.clone(), here.clone()));
            }
            let key = (r.controller.clone(), r.case_id.clone(), r.seed);
            if let Some(first) = seen.get(&key) {
                return Err(MetricsError::Duplicate {
                    path: path.clone(),
                    line,
                    controller: r.controller.clone(),
                    case_id: r.case_id.clone(),
                    seed: r.seed,
                    first: first.clone(),
                });
            }
            seen.insert(key, here);
            out.push(r.clone());
        }
    }
    out.sort_by_key(|r| r.case_index);
    Ok(out)
}
