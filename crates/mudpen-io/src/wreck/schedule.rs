//! Schedule CSV files (`schedule.csv`): writing a bore's stages and parsing them back by column name.

use super::format::{deg1, finite_or_bail, mm, newton};
use super::SCHEDULE_COLUMNS;
use anyhow::Context;
use anyhow::Result;
use mudpen_core::bore::BoreStage;
use mudpen_core::bore::StageRecord;
use std::path::Path;

/// Why a schedule CSV was rejected. Errors in a row name the row (1-based, header excluded),
/// its line in the file and the column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScheduleError {
    /// The text is not well-formed CSV (e.g. a row with a different number of fields).
    #[error("line {line}: {message}")]
    Malformed {
        /// 1-based line of the fault.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The header names a column the schedule does not have.
    #[error("header: unknown column `{column}` (expected columns: {})", SCHEDULE_COLUMNS.join(", "))]
    UnknownColumn {
        /// The unknown column.
        column: String,
    },
    /// The header lacks a required column, or names one twice.
    #[error("header: {message}")]
    Header {
        /// What is wrong.
        message: String,
    },
    /// A field with a bad value.
    #[error("row {row} (line {line}), column {column} = \"{value}\": expected {expected}")]
    Field {
        /// 1-based data row (stage `row - 1`).
        row: usize,
        /// 1-based line in the file.
        line: u64,
        /// The column.
        column: &'static str,
        /// The field as written.
        value: String,
        /// What was expected.
        expected: String,
    },
}

impl ScheduleError {
    /// The 1-based data row of a field error.
    pub fn row(&self) -> Option<usize> {
        match self {
            Self::Field { row, .. } => Some(*row),
            _ => None,
        }
    }

    /// The column of a field error (or the unknown column).
    pub fn column(&self) -> Option<&str> {
        match self {
            Self::Field { column, .. } => Some(column),
            Self::UnknownColumn { column } => Some(column),
            _ => None,
        }
    }
}

/// Renders `schedule.csv`: one row per stage with [`SCHEDULE_COLUMNS`], from the stage records
/// of a run, stages numbered from 1 by their record's index (`index + 1`: a re-plan's run
/// carries the job's indices).
///
/// The commands are written at the programme's precision, exactly: lengths with 3 decimals
/// (mm), propulsion with none (N), toolface with 1 (0.1°); a stage off that precision is
/// refused (every schedule mudpen simulates is quantised, [`BoreStage::quantised`]), so
/// [`parse_schedule`] gives the schedule back bit for bit. A drill cut at the seabed is written
/// as commanded ([`mudpen_core::planner::commanded`]: the next millimetre past the cut, which
/// is cut at the same point). The results, `md_start_m` and `md_end_m` (3 decimals) and
/// `deflection_deg` (1 decimal), are rounded for reading. Fields that do not apply to a
/// stage's kind are empty.
pub fn schedule_csv(records: &[StageRecord]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(SCHEDULE_COLUMNS)?;
    for r in records {
        let stage = mudpen_core::planner::commanded(r);
        let number = r.index + 1;
        if stage.quantised() != stage {
            anyhow::bail!(
                "stage {number}: {stage:?} is finer than the programme's precision (1 mm, 1 N, \
                 0.1°): refusing to write a rounded command that would simulate differently"
            );
        }
        let (kind, tf, f, len) = match stage {
            BoreStage::Steer {
                toolface_rad,
                propulsion_n,
            } => (
                "steer",
                deg1(toolface_rad.to_degrees()),
                newton(propulsion_n),
                String::new(),
            ),
            BoreStage::Drill { length_m } => ("drill", String::new(), String::new(), mm(length_m)),
        };
        let nums = [r.md_start_m, r.md_end_m, r.deflection_rad.to_degrees()];
        finite_or_bail(&nums, "schedule row", number)?;
        w.write_record([
            number.to_string(),
            kind.to_owned(),
            tf,
            f,
            len,
            mm(r.md_start_m),
            mm(r.md_end_m),
            deg1(r.deflection_rad.to_degrees()),
        ])?;
    }
    w.into_inner().context("flushing schedule CSV")
}

/// One row of `schedule.csv`: a stage's command and what it drilled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduleRow {
    /// The stage's number from 1 (its record's index + 1).
    pub stage: usize,
    /// `steer` or `drill`.
    pub kind: &'static str,
    /// A steer's toolface, ° (at the programme's 0.1°).
    pub toolface_deg: Option<f64>,
    /// A steer's propulsion, N (at the programme's 1 N).
    pub propulsion_n: Option<f64>,
    /// A drill's commanded length, m (at the programme's 1 mm; a drill cut at the seabed as
    /// commanded, [`mudpen_core::planner::commanded`]).
    pub drill_length_m: Option<f64>,
    /// MD at the stage's start, m (as simulated, not rounded).
    pub md_start_m: f64,
    /// MD at its end, m.
    pub md_end_m: f64,
    /// Its deflection, °.
    pub deflection_deg: f64,
}

/// The rows of `schedule.csv`, one per stage record: the commands at the programme's
/// precision (what [`parse_schedule`] reads back from the file), the results as simulated.
pub fn schedule_rows(records: &[StageRecord]) -> Vec<ScheduleRow> {
    let at = |v: f64, per_unit: f64| (v * per_unit).round() / per_unit;
    records
        .iter()
        .map(|r| {
            let (kind, toolface_deg, propulsion_n, drill_length_m) =
                match mudpen_core::planner::commanded(r) {
                    BoreStage::Steer {
                        toolface_rad,
                        propulsion_n,
                    } => (
                        "steer",
                        Some(at(toolface_rad.to_degrees(), 10.0)),
                        Some(propulsion_n.round()),
                        None,
                    ),
                    BoreStage::Drill { length_m } => ("drill", None, None, Some(at(length_m, 1e3))),
                };
            ScheduleRow {
                stage: r.index + 1,
                kind,
                toolface_deg,
                propulsion_n,
                drill_length_m,
                md_start_m: r.md_start_m,
                md_end_m: r.md_end_m,
                deflection_deg: r.deflection_rad.to_degrees(),
            }
        })
        .collect()
}

/// Parses a schedule CSV (the format of [`schedule_csv`]).
///
/// The columns `kind` (`steer` or `drill`), `toolface_deg`, `propulsion_n` and
/// `drill_length_m` are required; `stage`, `md_start_m`, `md_end_m` and `deflection_deg` may be
/// left out. A steer row needs `toolface_deg` and `propulsion_n` and an empty
/// `drill_length_m`; a drill row the reverse. `stage`, where given, numbers the stages from 1
/// (or, for the rest of a job, from the next stage's number) and counts the rows one by one.
/// Every stage is read at the programme's precision ([`BoreStage::quantised`]: lengths to
/// the millimetre, propulsion to the newton, toolface to 0.1°): a finer value is rounded, so
/// what is simulated is what `schedule.csv` writes back.
/// The MD and deflection columns are results of a simulation, not inputs: where given they
/// must be numbers, and are otherwise ignored. Fields are trimmed; lines starting with `#` are
/// comments. Column order is free.
///
/// ```
/// use mudpen_io::wreck::{parse_schedule, ScheduleError};
/// let s = parse_schedule("kind,toolface_deg,propulsion_n,drill_length_m\nsteer,180,3000,\ndrill,,,4.5\n").unwrap();
/// assert_eq!(s.len(), 2);
/// let e = parse_schedule("kind,toolface_deg,propulsion_n,drill_length_m\ndrill,,,-1\n").unwrap_err();
/// assert_eq!((e.row(), e.column()), (Some(1), Some("drill_length_m")));
/// ```
pub fn parse_schedule(text: &str) -> Result<Vec<BoreStage>, ScheduleError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let malformed = |e: csv::Error| ScheduleError::Malformed {
        line: e.position().map_or(1, |p| p.line()),
        message: match e.kind() {
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => format!("{len} field(s), but the header has {expected_len}"),
            _ => e.to_string(),
        },
    };
    let header = rdr.headers().map_err(malformed)?.clone();
    let col = schedule_columns(&header)?;
    let mut out = Vec::new();
    // the first row's stage number, less its row index
    let mut first: Option<usize> = None;
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(malformed)?;
        let row = i + 1;
        let r = Row {
            rec: &rec,
            col: &col,
            row,
            line: rec.position().map_or(row as u64 + 1, |p| p.line()),
        };
        r.check_number(i, &mut first)?;
        for k in 5..=7 {
            r.number(k)?;
        }
        out.push(r.stage()?);
    }
    Ok(out)
}

/// The field index of each of [`SCHEDULE_COLUMNS`] in the header: every column known and
/// given once, the four required ones present.
fn schedule_columns(header: &csv::StringRecord) -> Result<[Option<usize>; 8], ScheduleError> {
    let mut col: [Option<usize>; 8] = [None; 8];
    for (i, name) in header.iter().enumerate() {
        let Some(k) = SCHEDULE_COLUMNS.iter().position(|c| *c == name) else {
            return Err(ScheduleError::UnknownColumn {
                column: name.to_owned(),
            });
        };
        if col[k].is_some() {
            return Err(ScheduleError::Header {
                message: format!("column `{name}` appears twice"),
            });
        }
        col[k] = Some(i);
    }
    for k in 1..=4 {
        if col[k].is_none() {
            return Err(ScheduleError::Header {
                message: format!(
                    "missing column `{}` (required: kind, toolface_deg, propulsion_n, drill_length_m)",
                    SCHEDULE_COLUMNS[k]
                ),
            });
        }
    }
    Ok(col)
}

/// One record of a schedule, with where it is for the errors.
struct Row<'a> {
    rec: &'a csv::StringRecord,
    col: &'a [Option<usize>; 8],
    row: usize,
    line: u64,
}

impl Row<'_> {
    /// Column `k`'s field, empty when the column or the field is absent.
    fn field(&self, k: usize) -> &str {
        self.col[k].and_then(|c| self.rec.get(c)).unwrap_or("")
    }

    /// The error for column `k`'s field.
    fn bad(&self, k: usize, expected: String) -> ScheduleError {
        ScheduleError::Field {
            row: self.row,
            line: self.line,
            column: SCHEDULE_COLUMNS[k],
            value: self.field(k).to_owned(),
            expected,
        }
    }

    /// Column `k` as a finite number, `None` when empty.
    fn number(&self, k: usize) -> Result<Option<f64>, ScheduleError> {
        let s = self.field(k);
        if s.is_empty() {
            return Ok(None);
        }
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(self.bad(k, "a finite number".into())),
        }
    }

    /// The stage number, when given: ≥ 1, and counting the rows one by one from the first
    /// row's (`first`, the first number less its row index `i`, set by the first given).
    fn check_number(&self, i: usize, first: &mut Option<usize>) -> Result<(), ScheduleError> {
        if self.col[0].is_none() || self.field(0).is_empty() {
            return Ok(());
        }
        let n = self.field(0).parse::<usize>().ok().filter(|n| *n >= 1);
        let expected = match (n, *first) {
            (Some(n), None) => {
                *first = Some(n - i);
                None
            }
            (Some(n), Some(f)) if n == f + i => None,
            (_, Some(f)) => Some(format!("{}: rows count the stages one by one", f + i)),
            (None, None) => Some("a stage number >= 1".to_owned()),
        };
        match expected {
            Some(e) => Err(self.bad(0, e)),
            None => Ok(()),
        }
    }

    /// The row's stage, quantised to the programme's precision.
    fn stage(&self) -> Result<BoreStage, ScheduleError> {
        Ok(match self.field(1) {
            "steer" => {
                let tf = self
                    .number(2)?
                    .ok_or_else(|| self.bad(2, "a toolface in degrees for a steer stage".into()))?;
                let f = self
                    .number(3)?
                    .ok_or_else(|| self.bad(3, "a propulsion in N for a steer stage".into()))?;
                if f < 0.0 {
                    return Err(self.bad(3, "a propulsion >= 0 N".into()));
                }
                if !self.field(4).is_empty() {
                    return Err(self.bad(
                        4,
                        "an empty field: a steer stage has no drill length".into(),
                    ));
                }
                BoreStage::Steer {
                    toolface_rad: tf.to_radians(),
                    propulsion_n: f,
                }
                .quantised()
            }
            "drill" => {
                let len = self
                    .number(4)?
                    .ok_or_else(|| self.bad(4, "a length in m for a drill stage".into()))?;
                if len < 0.0 {
                    return Err(self.bad(4, "a length >= 0 m".into()));
                }
                for k in [2, 3] {
                    if !self.field(k).is_empty() {
                        return Err(self.bad(
                            k,
                            "an empty field: a drill stage has no toolface or propulsion".into(),
                        ));
                    }
                }
                BoreStage::Drill { length_m: len }.quantised()
            }
            _ => return Err(self.bad(1, "\"steer\" or \"drill\"".into())),
        })
    }
}

/// Reads and parses a schedule file; errors name the file, the row and the column.
pub fn load_schedule(path: &Path) -> Result<Vec<BoreStage>> {
    let text = crate::config::read_utf8(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    parse_schedule(&text).with_context(|| path.display().to_string())
}

// ---------------------------------------------------------------------------------------------
