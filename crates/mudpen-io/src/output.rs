//! Output files: `trajectory.csv`, `summary.json`, `events.csv` (docs/model.md §9), and atomic writes.
//!
//! Every file is written through a temporary file in the same directory and renamed into
//! place, so a reader never sees a half-written output, and a failed run leaves none.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use mudpen_core::stage::summary::{Edge, Quantity, SolverCounts, Summary};
use mudpen_core::stage::{EventKind, Sample, SampleKind, StageEvent, StageRun};
use serde::Serialize;

/// The `trajectory.csv` columns of docs/model.md §9, then the mode columns.
pub const TRAJECTORY_COLUMNS: [&str; 19] = [
    "t_s",
    "xi_m",
    "zeta_m",
    "s_m",
    "theta_deg",
    "v_xi_m_s",
    "v_zeta_m_s",
    "q_deg_s",
    "depth_m",
    "p1_n",
    "p2_n",
    "p3_n",
    "p4_n",
    "p5_n",
    "pipe_torque_n_m",
    "translation_mode",
    "rotation_mode",
    "layer",
    "row",
];

fn row_kind(kind: SampleKind) -> &'static str {
    match kind {
        SampleKind::Initial => "initial",
        SampleKind::Output => "output",
        SampleKind::Step => "step",
        SampleKind::Event => "event",
        SampleKind::Final => "final",
    }
}

/// One row of `trajectory.csv` as values: the file's 15 numeric columns (in its units:
/// degrees for θ and q), the two mode codes and the layer, and the row kind. The CSV and the
/// Python package's columns are both made from it, so they hold the same numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    /// `t_s` … `pipe_torque_n_m`, in [`TRAJECTORY_COLUMNS`] order.
    pub numbers: [f64; 15],
    /// `translation_mode`, `rotation_mode` (0 stuck, 1 forward, −1 backward) and `layer`.
    pub integers: [i64; 3],
    /// `row`: `initial`, `output`, `step`, `event` or `final`.
    pub kind: &'static str,
}

/// The row of one sample. Refuses a non-finite number, naming its column and time: an output
/// never holds a NaN.
pub fn trajectory_row(s: &Sample) -> Result<TrajectoryRow> {
    let st = &s.state;
    let f = &s.forces;
    let numbers = [
        s.t_s,
        st.xi_m,
        st.zeta_m,
        st.s_m,
        st.theta_rad.to_degrees(),
        s.v_xi_m_s,
        s.v_zeta_m_s,
        st.q_rad_s.to_degrees(),
        s.depth_m,
        f.p1_n,
        f.p2_n,
        f.p3_n,
        f.p4_n,
        f.p5_n,
        s.pipe_torque_n_m,
    ];
    if let Some(bad) = numbers.iter().position(|v| !v.is_finite()) {
        anyhow::bail!(
            "non-finite {} = {} at t = {} s: refusing to write it",
            TRAJECTORY_COLUMNS[bad],
            numbers[bad],
            s.t_s
        );
    }
    Ok(TrajectoryRow {
        numbers,
        integers: [
            i64::from(s.modes.translation.code()),
            i64::from(s.modes.rotation.code()),
            s.layer as i64,
        ],
        kind: row_kind(s.kind),
    })
}

/// Renders a trajectory as CSV text (header plus one row per sample). Numbers are Rust's
/// shortest round-trip text, so a correctly rounded parser reads back the exact bits.
pub fn trajectory_csv(samples: &[Sample]) -> Result<Vec<u8>> {
    use std::fmt::Write as _;
    let mut w = csv::Writer::from_writer(Vec::with_capacity(samples.len() * 256));
    w.write_record(TRAJECTORY_COLUMNS)?;
    // One reused buffer per field instead of a String per cell: the same text, formatted
    // without allocating.
    let mut cell = String::with_capacity(32);
    for s in samples {
        let row = trajectory_row(s)?;
        for v in row.numbers {
            cell.clear();
            write!(cell, "{v}").expect("formatting into a String cannot fail");
            w.write_field(&cell)?;
        }
        for v in row.integers {
            cell.clear();
            write!(cell, "{v}").expect("formatting into a String cannot fail");
            w.write_field(&cell)?;
        }
        w.write_field(row.kind)?;
        w.write_record(None::<&[u8]>)?;
    }
    w.into_inner().context("flushing CSV")
}

fn event_detail(kind: &EventKind) -> String {
    match kind {
        EventKind::TranslationStart(m) | EventKind::RotationStart(m) => m.label().to_string(),
        EventKind::LayerCrossed { from, to } => format!("layer {from} -> {to}"),
        EventKind::GeologyChange(k) => format!("change {k}"),
        EventKind::TranslationStop | EventKind::RotationStop => String::new(),
    }
}

/// Renders the event list as CSV text: `t_s, event, detail, xi_m, zeta_m, s_m, theta_deg`.
pub fn events_csv(events: &[StageEvent]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "t_s",
        "event",
        "detail",
        "xi_m",
        "zeta_m",
        "s_m",
        "theta_deg",
    ])?;
    for e in events {
        w.write_record([
            e.t_s.to_string(),
            e.kind.label().to_string(),
            event_detail(&e.kind),
            e.state.xi_m.to_string(),
            e.state.zeta_m.to_string(),
            e.state.s_m.to_string(),
            e.state.theta_rad.to_degrees().to_string(),
        ])?;
    }
    w.into_inner().context("flushing CSV")
}

/// Renders any serialisable value as pretty JSON, refusing non-finite numbers.
pub fn json_bytes<T: serde::Serialize>(value: &T) -> Result<Vec<u8>> {
    json_bytes_with(value, &[])
}

/// [`json_bytes`] for a document whose keys `nullable` are optional too (a `null` there is
/// "none", not a non-finite number).
pub fn json_bytes_with<T: serde::Serialize>(value: &T, nullable: &[&str]) -> Result<Vec<u8>> {
    let v = serde_json::to_value(value)?;
    if let Some(path) = first_null_number(&v, &mut String::new(), nullable) {
        // serde_json turns NaN and inf into null; for required numbers that is a bug.
        anyhow::bail!("non-finite number at {path}: refusing to write it");
    }
    let mut out = serde_json::to_vec_pretty(&v)?;
    out.push(b'\n');
    Ok(out)
}

/// Optional keys may be null; everything else must be a number. Returns the first null leaf
/// whose key is not one of the optional keys.
fn first_null_number(
    v: &serde_json::Value,
    path: &mut String,
    nullable: &[&str],
) -> Option<String> {
    // besides the summary quantities whose event may never happen
    const NULLABLE: [&str; 3] = ["paper", "group_abc", "clearance_min_m"];
    let optional = |k: &str| {
        NULLABLE.contains(&k)
            || nullable.contains(&k)
            || Quantity::from_key(k).is_some_and(|q| q.edge() == Edge::NullIfNever)
    };
    match v {
        serde_json::Value::Object(map) => {
            for (k, child) in map {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                if child.is_null() && !optional(k) {
                    return Some(path.clone());
                }
                if let Some(p) = first_null_number(child, path, nullable) {
                    return Some(p);
                }
                path.truncate(len);
            }
            None
        }
        serde_json::Value::Array(items) => {
            for (i, child) in items.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                if let Some(p) = first_null_number(child, path, nullable) {
                    return Some(p);
                }
                path.truncate(len);
            }
            None
        }
        _ => None,
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| Ok(w.write_all(bytes)?))
}

/// [`write_atomic`] for a file too large to hold in memory: `write` streams its contents
/// into a buffered temporary file beside `path`, which is synced and renamed into place only
/// when `write` succeeds (an error leaves nothing at `path`).
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> Result<()>,
) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."));
    let mut builder = tempfile::Builder::new();
    builder.prefix(".mudpen-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // outputs are ordinary files (rw-r--r--), not private temporaries
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
    {
        let mut buffered = std::io::BufWriter::with_capacity(1 << 16, tmp.as_file_mut());
        write(&mut buffered).with_context(|| format!("writing {}", path.display()))?;
        buffered
            .flush()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    tmp.as_file()
        .sync_all()
        .with_context(|| format!("writing {}", path.display()))?;
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}

/// Creates `dir` (and parents) with a readable error. A path in the way that is not a
/// directory (`dir` itself or one of its parents) is reported as "output path P exists and
/// is not a directory", the one message every command gives for it.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    if let Some(blocker) = dir
        .ancestors()
        .filter(|p| !p.as_os_str().is_empty())
        .find(|p| p.exists() && !p.is_dir())
    {
        anyhow::bail!(
            "output path {} exists and is not a directory",
            blocker.display()
        );
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output directory {}", dir.display()))
}

/// The shape of `summary.json` (docs/model.md §9): every [`Quantity`] of a [`Summary`] by its
/// key, in declaration order (angles in degrees; a time that never happened is `null`), then
/// the end reason as a string (`equilibrium`, `time_limit`, `surfaced` or `deflection_limit`)
/// and the solver statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryJson {
    /// Every quantity with its value, in [`Quantity::ALL`] order.
    pub quantities: Vec<(Quantity, Option<f64>)>,
    /// `equilibrium`, `time_limit`, `surfaced` or `deflection_limit`.
    pub end_reason: &'static str,
    /// Solver statistics.
    pub solver: SolverCounts,
}

impl From<&Summary> for SummaryJson {
    fn from(s: &Summary) -> Self {
        Self {
            quantities: Quantity::ALL.iter().map(|&q| (q, q.of(s))).collect(),
            end_reason: s.end_reason.label(),
            solver: s.solver,
        }
    }
}

impl Serialize for SummaryJson {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.quantities.len() + 2))?;
        for (q, v) in &self.quantities {
            map.serialize_entry(q.key(), v)?;
        }
        map.serialize_entry("end_reason", self.end_reason)?;
        map.serialize_entry("solver", &self.solver)?;
        map.end()
    }
}

/// All the bytes of one stage's outputs, rendered before anything is written.
pub struct StageFiles {
    /// (relative path, contents), in write order.
    pub files: Vec<(String, Vec<u8>)>,
}

impl StageFiles {
    /// Renders `trajectory.csv`, `events.csv` and `summary.json` for a run.
    pub fn render(run: &StageRun) -> Result<Self> {
        Ok(Self {
            files: vec![
                ("trajectory.csv".into(), trajectory_csv(&run.trajectory)?),
                ("events.csv".into(), events_csv(&run.events)?),
                (
                    "summary.json".into(),
                    json_bytes(&SummaryJson::from(&run.summary))?,
                ),
            ],
        })
    }

    /// Adds files (e.g. plots) under a relative path.
    pub fn push(&mut self, rel: impl Into<String>, bytes: Vec<u8>) {
        self.files.push((rel.into(), bytes));
    }

    /// Writes every file under `dir`, each atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        for (rel, bytes) in &self.files {
            let path = dir.join(rel);
            if let Some(parent) = path.parent() {
                ensure_dir(parent)?;
            }
            write_atomic(&path, bytes)?;
        }
        Ok(())
    }
}

/// Removes `path`; a file that is not there is not an error.
pub fn remove_if_exists(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e).with_context(|| format!("removing {}", path.display())),
    }
}

/// `template` with every `{{name}}` of `slots` replaced by its value, in one pass over the
/// template: the values are not scanned for slots. An unknown slot is left as written.
pub(crate) fn fill_template<V: AsRef<str>>(template: &str, slots: &[(&str, V)]) -> String {
    let mut out = String::with_capacity(
        template.len() + slots.iter().map(|(_, v)| v.as_ref().len()).sum::<usize>(),
    );
    let mut rest = template;
    while let Some(at) = rest.find("{{") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 2..];
        let slot = after.find("}}").and_then(|end| {
            let name = &after[..end];
            let value = slots.iter().find(|(n, _)| *n == name)?.1.as_ref();
            Some((value, end))
        });
        match slot {
            Some((value, end)) => {
                out.push_str(value);
                rest = &after[end + 2..];
            }
            None => {
                out.push_str("{{");
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// Escapes text for HTML element content and attribute values.
pub fn escape_html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use mudpen_core::stage::{run_stage, StageSpec};

    #[test]
    fn trajectory_has_the_model_columns_and_finite_rows() {
        let run = run_stage(&StageSpec::paper_baseline()).unwrap();
        let csv = String::from_utf8(trajectory_csv(&run.trajectory).unwrap()).unwrap();
        let header = csv.lines().next().unwrap();
        assert!(header.starts_with(
            "t_s,xi_m,zeta_m,s_m,theta_deg,v_xi_m_s,v_zeta_m_s,q_deg_s,depth_m,p1_n,p2_n,p3_n,p4_n,p5_n,pipe_torque_n_m"
        ));
        assert!(csv.lines().count() > 1000);
        assert!(!csv.contains("NaN") && !csv.contains("inf"));
    }

    #[test]
    fn summary_json_has_every_key() {
        let run = run_stage(&StageSpec::paper_baseline()).unwrap();
        let v: serde_json::Value =
            serde_json::from_slice(&json_bytes(&SummaryJson::from(&run.summary)).unwrap()).unwrap();
        for k in [
            "x_final_m",
            "z_final_m",
            "s_final_m",
            "theta_final_deg",
            "v_xi_max_m_s",
            "v_zeta_max_m_s",
            "q_max_deg_s",
            "p1_initial_n",
            "p1_max_n",
            "p2_max_n",
            "p3_max_n",
            "p4_max_n",
            "p5_max_n",
            "pipe_torque_max_n_m",
            "t_translation_stop_s",
            "t_rotation_start_s",
            "t_rotation_stop_s",
            "t_end_s",
            "end_reason",
        ] {
            assert!(v.get(k).is_some(), "missing {k}");
        }
        for k in ["steps", "rhs_evals", "events"] {
            assert!(v["solver"][k].as_u64().unwrap() > 0, "solver.{k}");
        }
    }

    #[test]
    fn json_refuses_non_finite() {
        #[derive(serde::Serialize)]
        struct X {
            a: f64,
        }
        assert!(json_bytes(&X { a: f64::NAN }).is_err());
    }

    #[test]
    fn a_file_in_the_way_of_an_output_directory_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("taken");
        std::fs::write(&file, b"x").unwrap();
        for target in [file.clone(), file.join("sub"), file.join("sub/deeper")] {
            let err = ensure_dir(&target).unwrap_err().to_string();
            assert_eq!(
                err,
                format!(
                    "output path {} exists and is not a directory",
                    file.display()
                )
            );
        }
        ensure_dir(&dir.path().join("new/nested")).unwrap();
        assert!(dir.path().join("new/nested").is_dir());
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o644, "outputs are readable by others");
        }
    }

    /// Regression: a wire's `plan.json` with no exit (an infeasible bore that never came out)
    /// was refused as a non-finite number; its optional keys may be null, a NaN may not.
    #[test]
    fn optional_keys_may_be_null_and_a_nan_may_not() {
        #[derive(serde::Serialize)]
        struct Doc {
            exit_point_m: Option<[f64; 3]>,
            clearance_m: f64,
        }
        let none = Doc {
            exit_point_m: None,
            clearance_m: 1.0,
        };
        assert!(json_bytes(&none).is_err());
        let nullable = crate::site::files::SitePlanJson::NULLABLE;
        let text = String::from_utf8(json_bytes_with(&none, &nullable).unwrap()).unwrap();
        assert!(text.contains("\"exit_point_m\": null"), "{text}");
        let nan = Doc {
            exit_point_m: None,
            clearance_m: f64::NAN,
        };
        let e = json_bytes_with(&nan, &nullable).unwrap_err().to_string();
        assert!(e.contains("clearance_m"), "{e}");
    }
}
