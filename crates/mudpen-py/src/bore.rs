//! Plans and replays as Python values: [`Bore`] holds the library's answer
//! ([`mudpen_io::wreck::plan_wreck`], [`mudpen_io::wreck::bore_wreck`]) and hands its record,
//! its tables and, on demand, the CLI's files to Python, without writing or parsing a file.

use mudpen_core::bore::{BoreRun, BoreStation, StageRecord};
use mudpen_core::planner::HullProfile;
use mudpen_io::wreck::{
    bore_wreck, parse_schedule, path_rows, plan_wreck, schedule_rows, survey_rows, ResultJson,
    WreckFiles, WreckScenario,
};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use crate::{command_err, files_to_py, interruptible, with_file_context, Wreck};

/// A planned or replayed crossing, kept in Rust.
#[pyclass(module = "mudpen", frozen)]
pub(crate) struct Bore {
    scenario: WreckScenario,
    run: BoreRun,
    result: ResultJson,
    json_name: &'static str,
}

impl Wreck {
    /// The parsed wreck (parsed again from its source: a `Wreck` keeps its text).
    fn scenario(&self, py: Python<'_>) -> PyResult<WreckScenario> {
        let r =
            mudpen_io::wreck::parse_wreck_in(&self.source.text, self.source.base_dir.as_deref());
        with_file_context(py, self.source.path.as_deref(), r)
    }
}

/// Plans a wreck (``mudpen plan`` without files).
#[pyfunction]
pub(crate) fn _plan_wreck(py: Python<'_>, wreck: &Bound<'_, Wreck>) -> PyResult<Bore> {
    let scenario = wreck.get().scenario(py)?;
    let r = interruptible(py, move || {
        let p = plan_wreck(&scenario);
        (scenario, p)
    })?;
    let (scenario, p) = r;
    let p = p.map_err(|e| command_err(py, &anyhow::Error::new(e).context("planning the wreck")))?;
    Ok(Bore {
        scenario,
        run: p.plan.report.run,
        result: p.result,
        json_name: "plan.json",
    })
}

/// Replays a schedule, given as the text of a schedule CSV named `name` in messages (``mudpen
/// bore`` without files).
#[pyfunction]
pub(crate) fn _bore_wreck(
    py: Python<'_>,
    wreck: &Bound<'_, Wreck>,
    schedule: &str,
    name: &str,
) -> PyResult<Bore> {
    let scenario = wreck.get().scenario(py)?;
    let stages = parse_schedule(schedule)
        .map_err(|e| command_err(py, &anyhow::Error::new(e).context(name.to_owned())))?;
    let (scenario, b) = interruptible(py, move || {
        let b = bore_wreck(&scenario, &stages);
        (scenario, b)
    })?;
    let b = b.map_err(|e| {
        command_err(
            py,
            &anyhow::Error::new(e).context("simulating the schedule"),
        )
    })?;
    Ok(Bore {
        scenario,
        run: b.report.run,
        result: b.result,
        json_name: "bore.json",
    })
}

/// A column of a table, as `_columns` in Python reads it: (name, "f8" | "i8" | "str", data).
pub(crate) type Column = (&'static str, &'static str, ColumnData);

pub(crate) enum ColumnData {
    F8(Vec<f64>),
    I8(Vec<i64>),
    Str(Vec<&'static str>),
}

fn f8<T>(name: &'static str, rows: &[T], f: impl Fn(&T) -> f64) -> Column {
    (name, "f8", ColumnData::F8(rows.iter().map(f).collect()))
}

fn i8<T>(name: &'static str, rows: &[T], f: impl Fn(&T) -> i64) -> Column {
    (name, "i8", ColumnData::I8(rows.iter().map(f).collect()))
}

fn text<T>(name: &'static str, rows: &[T], f: impl Fn(&T) -> &'static str) -> Column {
    (name, "str", ColumnData::Str(rows.iter().map(f).collect()))
}

pub(crate) fn columns_to_py<'py>(
    py: Python<'py>,
    cols: Vec<Column>,
) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for (name, kind, data) in cols {
        match data {
            ColumnData::F8(v) => {
                let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                out.append((name, kind, PyBytes::new(py, &b)))?;
            }
            ColumnData::I8(v) => {
                let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                out.append((name, kind, PyBytes::new(py, &b)))?;
            }
            ColumnData::Str(v) => out.append((name, kind, v))?,
        }
    }
    Ok(out)
}

/// `path.csv`'s columns.
pub(crate) fn path_columns(stations: &[BoreStation]) -> Vec<Column> {
    let r = path_rows(stations);
    vec![
        f8("md_m", &r, |x| x.md_m),
        f8("north_m", &r, |x| x.north_m),
        f8("east_m", &r, |x| x.east_m),
        f8("tvd_m", &r, |x| x.tvd_m),
        f8("inc_deg", &r, |x| x.inc_deg),
        f8("azi_deg", &r, |x| x.azi_deg),
        i8("stage", &r, |x| x.stage as i64),
        text("kind", &r, |x| x.kind),
    ]
}

/// `survey.csv`'s columns.
pub(crate) fn survey_columns(stations: &[BoreStation]) -> Vec<Column> {
    let r = survey_rows(stations);
    vec![
        f8("md_m", &r, |x| x.md_m),
        f8("inc_deg", &r, |x| x.inc_deg),
        f8("azi_deg", &r, |x| x.azi_deg),
        f8("dls_deg_30m", &r, |x| x.dls_deg_30m),
        f8("toolface_deg", &r, |x| x.toolface_deg.unwrap_or(f64::NAN)),
        f8("kink_deg", &r, |x| x.kink_deg),
    ]
}

/// `schedule.csv`'s columns.
pub(crate) fn schedule_columns(stages: &[StageRecord]) -> Vec<Column> {
    let r = schedule_rows(stages);
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    vec![
        i8("stage", &r, |x| x.stage as i64),
        text("kind", &r, |x| x.kind),
        f8("toolface_deg", &r, |x| nan(x.toolface_deg)),
        f8("propulsion_n", &r, |x| nan(x.propulsion_n)),
        f8("drill_length_m", &r, |x| nan(x.drill_length_m)),
        f8("md_start_m", &r, |x| x.md_start_m),
        f8("md_end_m", &r, |x| x.md_end_m),
        f8("deflection_deg", &r, |x| x.deflection_deg),
    ]
}

fn hull_columns(hull: &HullProfile) -> Vec<Column> {
    let p = &hull.points;
    vec![f8("north_m", p, |x| x.0), f8("bottom_tvd_m", p, |x| x.1)]
}

/// A JSON value as the Python object `json.loads` would give.
pub(crate) fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<PyObject> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None(),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any().unbind(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any().unbind(),
            _ => n
                .as_f64()
                .unwrap_or(f64::NAN)
                .into_pyobject(py)?
                .into_any()
                .unbind(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Array(a) => {
            let list = PyList::empty(py);
            for x in a {
                list.append(json_to_py(py, x)?)?;
            }
            list.into_any().unbind()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

#[pymethods]
impl Bore {
    /// The record ``plan.json`` / ``bore.json`` holds, as a dict.
    fn report(&self, py: Python<'_>) -> PyResult<PyObject> {
        let v = serde_json::to_value(&self.result)
            .map_err(|e| command_err(py, &anyhow::Error::new(e)))?;
        json_to_py(py, &v)
    }

    /// The columns of ``path``, ``survey``, ``schedule`` or ``hull``.
    fn columns<'py>(&self, py: Python<'py>, table: &str) -> PyResult<Bound<'py, PyList>> {
        let cols = match table {
            "path" => path_columns(&self.run.stations),
            "survey" => survey_columns(&self.run.stations),
            "schedule" => schedule_columns(&self.run.stages),
            "hull" => hull_columns(&self.scenario.spec.spec().hull),
            _ => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "table = {table:?}: expected path, survey, schedule or hull"
                )))
            }
        };
        columns_to_py(py, cols)
    }

    /// Writes the CLI's files under `out`, each atomically, as ``mudpen plan --out`` does.
    fn write(&self, py: Python<'_>, out: std::path::PathBuf, plots: bool) -> PyResult<()> {
        WreckFiles::render(
            self.json_name,
            &self.result,
            &self.scenario,
            &self.run,
            None,
            plots,
        )
        .and_then(|f| f.write(&out))
        .map_err(|e| command_err(py, &e))
    }

    /// The CLI's files, byte for byte (``plots`` adds the SVG figures).
    fn files<'py>(&self, py: Python<'py>, plots: bool) -> PyResult<Bound<'py, PyList>> {
        let f = WreckFiles::render(
            self.json_name,
            &self.result,
            &self.scenario,
            &self.run,
            None,
            plots,
        )
        .map_err(|e| command_err(py, &e))?;
        files_to_py(py, f.files)
    }
}
