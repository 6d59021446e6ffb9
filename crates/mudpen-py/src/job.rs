//! A lifting job as Python values: [`LoadedJob`] holds a validated job file
//! ([`mudpen_io::job::load_job`]) and [`PlannedJob`] the library's plan of it
//! ([`mudpen_io::job::plan_job`]) with its `job.json` value ([`JobJson`]). Each wire's record
//! and tables go to Python straight from the values; the files of `mudpen job` are rendered
//! only on demand ([`job_files`]), byte for byte the CLI's.
//!
//! A job file's own checks (`mudpen_io::job::schema`) report most rejections as messages
//! naming the key (`wires[2].side = "bow": ...`) rather than as a typed
//! [`ScenarioError`]; [`load_err`] turns those into the package's [`ScenarioInputError`] with
//! the key path read off the message's head, so that every rejected job file raises the same
//! class as the other loaders do.

use std::path::PathBuf;
use std::sync::Arc;

use mudpen_io::config::ScenarioError;
use mudpen_io::job::files::job_files;
use mudpen_io::job::plan::PlannedWire;
use mudpen_io::job::{load_job, plan_job, Job, JobJson, JobPlan};
use mudpen_io::site::files::SitePlanJson;
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::bore::{columns_to_py, json_to_py, path_columns, schedule_columns, survey_columns};
use crate::{command_err, files_to_py, interruptible, ScenarioInputError};

/// A job file, read and validated exactly as ``mudpen job`` does (see docs/job.md).
#[pyclass(module = "mudpen", frozen)]
pub(crate) struct LoadedJob {
    job: Arc<Job>,
}

/// A planned job, kept in Rust: the job, its plan and `job.json`'s value.
struct Planned {
    job: Arc<Job>,
    plan: JobPlan,
    json: JobJson,
}

/// A planned job (``mudpen job`` without files).
#[pyclass(module = "mudpen", frozen)]
pub(crate) struct PlannedJob {
    inner: Arc<Planned>,
}

/// Whether `s` reads as a key path of the job file (`job.order[1]`, `wires[0].side`).
fn is_key_path(s: &str) -> bool {
    !s.is_empty()
        && s.starts_with(|c: char| c.is_ascii_alphabetic())
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_.[]".contains(c))
}

/// The key path and the value as written at the head of a job file's check message
/// (`KEY = VALUE: why` or `KEY: why`); `("", None)` when the message names no key.
fn key_of(message: &str) -> (String, Option<String>) {
    if let Some((key, rest)) = message.split_once(" = ") {
        if is_key_path(key) {
            let value = rest.split_once(": ").map_or(rest, |(v, _)| v);
            return (key.to_owned(), Some(value.to_owned()));
        }
    }
    match message.split_once(':') {
        Some((key, _)) if is_key_path(key) => (key.to_owned(), None),
        _ => (String::new(), None),
    }
}

/// The `[[wires]]` entry an error happened in, from the context `wires[K] ("NAME")` that
/// `load_job` puts around a wire's own errors.
fn wire_context(err: &anyhow::Error) -> Option<String> {
    err.chain().find_map(|c| {
        let s = c.to_string();
        let (head, _) = s.split_once(" (\"")?;
        (head.starts_with("wires[") && head.ends_with(']') && is_key_path(head))
            .then_some(head.to_owned())
    })
}

/// Maps a rejected job file to Python. A typed error (a scenario error, an I/O error) maps as
/// every command's does ([`command_err`]); a wire's scenario error gets its key path inside
/// `[[wires]]` (`exit.tolerance_m` of `wires[0]` is `wires[0].exit.tolerance_m`). Anything
/// else is a job file's own check, which `load_job` only ever makes of its input: a
/// [`ScenarioInputError`] with the key path and value its message starts with. The text is
/// always the CLI's.
fn load_err(py: Python<'_>, err: &anyhow::Error) -> PyErr {
    let scenario = err.chain().find_map(|c| c.downcast_ref::<ScenarioError>());
    let io = err.chain().any(|c| c.is::<std::io::Error>());
    if scenario.is_some() || io {
        let e = command_err(py, err);
        if let (Some(s), Some(wire)) = (scenario, wire_context(err)) {
            if !s.key_path().is_empty() {
                let key = format!("{wire}.{}", s.key_path());
                if let Err(failed) = e.value(py).setattr("key_path", key) {
                    return failed;
                }
            }
        }
        return e;
    }
    let message = mudpen_io::app::error_report(err);
    let (key_path, value) = key_of(&err.root_cause().to_string());
    let e = ScenarioInputError::new_err(message);
    let v = e.value(py);
    let set = || -> PyResult<()> {
        v.setattr("key_path", key_path)?;
        v.setattr("value", value)?;
        v.setattr("nested_key_path", None::<String>)?;
        v.setattr("line_column", None::<(usize, usize)>)?;
        Ok(())
    };
    match set() {
        Ok(()) => e,
        Err(failed) => failed,
    }
}

/// Reads and validates a job file and its site (the GIL released).
#[pyfunction]
pub(crate) fn _load_job(py: Python<'_>, path: PathBuf) -> PyResult<LoadedJob> {
    let r = interruptible(py, move || load_job(&path))?;
    let job = r.map_err(|e| load_err(py, &e))?;
    Ok(LoadedJob { job: Arc::new(job) })
}

#[pymethods]
impl LoadedJob {
    /// The wires' names, in ``[[wires]]`` order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.job.wires.iter().map(|w| w.name.clone()).collect()
    }

    /// The wires' names in the drilling order.
    #[getter]
    fn order(&self) -> Vec<String> {
        self.job
            .order
            .iter()
            .map(|&i| self.job.wires[i].name.clone())
            .collect()
    }

    /// The least centre-to-centre distance between bores, m.
    #[getter]
    fn separation_m(&self) -> f64 {
        self.job.separation_m
    }

    /// The least separation factor required, or None.
    #[getter]
    fn min_separation_factor(&self) -> Option<f64> {
        self.job.min_separation_factor
    }

    /// The ``title`` key, or None.
    #[getter]
    fn title(&self) -> Option<String> {
        self.job.toml.title.clone()
    }

    /// The job file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.job.path.clone()
    }

    /// Plans every wire (``mudpen job`` without files), the GIL released; `threads` worker
    /// threads (default: rayon's global pool, one per core).
    #[pyo3(signature = (threads=None))]
    fn plan(&self, py: Python<'_>, threads: Option<usize>) -> PyResult<PlannedJob> {
        let job = Arc::clone(&self.job);
        let r = interruptible(py, move || -> anyhow::Result<Planned> {
            let plan = match threads {
                Some(n) => rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()?
                    .install(|| plan_job(&job))?,
                None => plan_job(&job)?,
            };
            let json = JobJson::new(&job, &plan);
            Ok(Planned { job, plan, json })
        })?;
        let inner = r.map_err(|e| command_err(py, &e))?;
        Ok(PlannedJob {
            inner: Arc::new(inner),
        })
    }

    fn __repr__(&self) -> String {
        format!("<mudpen.Job from {}>", self.job.path.display())
    }
}

impl PlannedJob {
    /// The planned wire called `name`.
    fn wire(&self, name: &str) -> PyResult<&PlannedWire> {
        let Planned { job, plan, .. } = &*self.inner;
        let Some(i) = job.wires.iter().position(|w| w.name == name) else {
            let names: Vec<&str> = job.wires.iter().map(|w| w.name.as_str()).collect();
            return Err(PyKeyError::new_err(format!(
                "no wire {name:?} in the job (wires: {})",
                names.join(", ")
            )));
        };
        Ok(&plan.wires[i])
    }
}

#[pymethods]
impl PlannedJob {
    /// ``job.json`` as a dict.
    fn report(&self, py: Python<'_>) -> PyResult<PyObject> {
        let v = serde_json::to_value(&self.inner.json)
            .map_err(|e| command_err(py, &anyhow::Error::new(e)))?;
        json_to_py(py, &v)
    }

    /// Wire `name`'s ``plan.json`` (``wires/NAME/plan.json``) as a dict.
    fn wire_report(&self, py: Python<'_>, name: &str) -> PyResult<PyObject> {
        let p = self.wire(name)?;
        let w = &self.inner.job.wires[p.index];
        let json = SitePlanJson::new("plan", &w.wire, &p.plan);
        let v = serde_json::to_value(&json).map_err(|e| command_err(py, &anyhow::Error::new(e)))?;
        json_to_py(py, &v)
    }

    /// The columns of wire `name`'s ``path`` (as ``wires/NAME/path.csv``), ``schedule`` (as
    /// its ``schedule.csv``) or ``survey`` (the stations' dog-leg, toolface and kink).
    fn wire_columns<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        table: &str,
    ) -> PyResult<Bound<'py, PyList>> {
        let p = &self.wire(name)?.plan;
        let cols = match table {
            "path" => path_columns(&p.stations),
            "schedule" => schedule_columns(&p.report.run.stages),
            "survey" => survey_columns(&p.stations),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "table = {table:?}: expected path, schedule or survey"
                )))
            }
        };
        columns_to_py(py, cols)
    }

    /// Every file ``mudpen job`` writes, ``[(relative path, bytes)]``, byte for byte.
    fn files<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let inner = Arc::clone(&self.inner);
        let r = interruptible(py, move || {
            job_files(&inner.json, &inner.job, &inner.plan).map(|f| f.files)
        })?;
        files_to_py(py, r.map_err(|e| command_err(py, &e))?)
    }

    /// Writes the files of ``mudpen job`` under `out`, each atomically, as the CLI does.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<()> {
        let inner = Arc::clone(&self.inner);
        let r = interruptible(py, move || {
            job_files(&inner.json, &inner.job, &inner.plan)?.write(&out)
        })?;
        r.map_err(|e| command_err(py, &e))
    }
}
