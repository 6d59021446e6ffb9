//! # mudpen-py: the Python bindings of mudpen (the private extension `mudpen._mudpen`)
//!
//! A thin PyO3 layer over the library crates `mudpen-io` and `mudpen-core`, so that Python gives the same numbers as the
//! CLI: scenarios and wreck files are parsed by [`mudpen_io::config`] and [`mudpen_io::wreck`]
//! (with the CLI's key-path errors), a stage runs through [`mudpen_core::stage::run_stage`] and
//! is rendered by [`mudpen_io::output::StageFiles`] (the bytes of `mudpen run`), `plan` and
//! `bore` return the library's values (`bore.rs`: the record, the tables as numpy buffers, the
//! CLI's files only on demand), and so does a lifting job (`job.rs`: `job.json` and each
//! wire's record and tables from the values, the files of `mudpen job` on demand), and
//! `ensemble`, `merge`, `sensitivity` and `paper` call the CLI commands' own library
//! functions, writing into an output directory that the Python side reads back. The Pythonic
//! API (results with numpy arrays, pandas, Dask helpers) lives in `python/mudpen/__init__.py`;
//! this module only moves bytes, text and errors across.
//!
//! Long calls run on a worker thread with the GIL released; the calling thread wakes every
//! 50 ms to let Python handle signals, so `Ctrl-C` raises `KeyboardInterrupt` at once. An
//! ensemble or a posterior is then told to stop through its [`Cancel`] flag (an interrupted
//! ensemble keeps every finished sample for `resume=True`); the short commands finish on their
//! own in the background and their result is dropped.
//!
//! Hand-written parts, and why: the conversion between Python dicts and TOML tables
//! (`toml_py.rs`, which says why), and a CSV-to-columns reader that hands numeric columns to numpy as
//! raw little-endian buffers (the `numpy` crate would pin the build to a numpy C API version).

use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use anyhow::Context;
use mudpen_io::cancel::Cancel;
use mudpen_io::config::{base_dir_of, parse_scenario_in, read_text, ScenarioError};
use mudpen_io::wreck::{parse_wreck_in, ScheduleError};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

mod bore;
mod job;
mod toml_py;
use toml_py::{dict_to_toml_text, relocatable_text, table_to_py};

create_exception!(
    mudpen,
    MudpenError,
    PyException,
    "A mudpen command failed for a reason other than its input (e.g. a solver failure)."
);
create_exception!(
    mudpen,
    ScenarioInputError,
    PyValueError,
    "A scenario, wreck, ensemble or constants file was rejected.\n\n\
     ``str(err)`` is the CLI's message; ``err.key_path`` the dotted key path (``''`` for TOML \
     syntax errors), ``err.value`` the offending value as written (or None)."
);
create_exception!(
    mudpen,
    TomlSyntaxError,
    ScenarioInputError,
    "The text is not valid TOML."
);
create_exception!(
    mudpen,
    UnknownKeyError,
    ScenarioInputError,
    "A key the schema does not know."
);
create_exception!(
    mudpen,
    MissingKeyError,
    ScenarioInputError,
    "A required key is absent."
);
create_exception!(
    mudpen,
    InvalidValueError,
    ScenarioInputError,
    "A value of the wrong type, or a word that is not accepted."
);
create_exception!(
    mudpen,
    OutOfRangeError,
    ScenarioInputError,
    "A number outside its physical or numerical range."
);
create_exception!(
    mudpen,
    UnknownSoilError,
    ScenarioInputError,
    "A soil name that is neither a preset nor a [soils] entry."
);
create_exception!(
    mudpen,
    ConflictError,
    ScenarioInputError,
    "Keys that contradict each other, or a required choice left open."
);
create_exception!(
    mudpen,
    IncludedFileError,
    ScenarioInputError,
    "An included file (constants.file) is unreadable or invalid; see err.nested_key_path."
);
create_exception!(
    mudpen,
    ScheduleInputError,
    PyValueError,
    "A schedule CSV was rejected; ``err.row`` (1-based data row) and ``err.column`` name the \
     field where there is one."
);

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// The Python exception for a scenario error, with `message` as its text (the CLI's message,
/// which may carry a file name in front of the error's own text).
fn scenario_err(py: Python<'_>, e: &ScenarioError, message: String) -> PyErr {
    if let ScenarioError::Read { source, .. } = e {
        return PyOSError::new_err((source.raw_os_error().unwrap_or(0), message));
    }
    let err = match e {
        ScenarioError::Syntax { .. } => TomlSyntaxError::new_err(message),
        ScenarioError::UnknownKey { .. } => UnknownKeyError::new_err(message),
        ScenarioError::MissingKey { .. } => MissingKeyError::new_err(message),
        ScenarioError::InvalidValue { .. } => InvalidValueError::new_err(message),
        ScenarioError::OutOfRange { .. } => OutOfRangeError::new_err(message),
        ScenarioError::UnknownSoil { .. } => UnknownSoilError::new_err(message),
        ScenarioError::Conflict { .. } => ConflictError::new_err(message),
        ScenarioError::Included { .. } => IncludedFileError::new_err(message),
        _ => ScenarioInputError::new_err(message),
    };
    let v = err.value(py);
    let nested = e.nested().map(|n| n.key_path().to_owned());
    let set = || -> PyResult<()> {
        v.setattr("key_path", e.key_path())?;
        v.setattr("value", e.value())?;
        v.setattr("nested_key_path", nested)?;
        v.setattr("line_column", e.line_column())?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(setattr_failed) => setattr_failed,
    }
}

fn schedule_err(py: Python<'_>, e: &ScheduleError, message: String) -> PyErr {
    let err = ScheduleInputError::new_err(message);
    let v = err.value(py);
    let set = || -> PyResult<()> {
        v.setattr("row", e.row())?;
        v.setattr("column", e.column())?;
        Ok(())
    };
    match set() {
        Ok(()) => err,
        Err(setattr_failed) => setattr_failed,
    }
}

/// Maps a command's error to Python: the first scenario or schedule error in the chain picks
/// the exception class; the text is always the CLI's ([`mudpen_io::app::error_report`], what
/// `mudpen` prints after `error: `).
fn command_err(py: Python<'_>, err: &anyhow::Error) -> PyErr {
    let message = mudpen_io::app::error_report(err);
    for cause in err.chain() {
        if let Some(e) = cause.downcast_ref::<ScenarioError>() {
            return scenario_err(py, e, message);
        }
        if let Some(e) = cause.downcast_ref::<ScheduleError>() {
            return schedule_err(py, e, message);
        }
        if let Some(e) = cause.downcast_ref::<std::io::Error>() {
            return PyOSError::new_err((e.raw_os_error().unwrap_or(0), message));
        }
    }
    MudpenError::new_err(message)
}

// ---------------------------------------------------------------------------------------------
// Long calls: GIL released, Ctrl-C honoured
// ---------------------------------------------------------------------------------------------

/// Runs `f` on a worker thread with the GIL released, waking every 50 ms to run Python's
/// signal handlers. A `KeyboardInterrupt` (or any handler's exception) is raised at once and
/// the worker is told to stop through `cancel`: an ensemble starts no new sample and returns
/// (every finished sample stays on disk for `resume`); the short commands, which do not look at
/// the flag, finish in the background and their result is dropped. A panic in the worker
/// becomes a [`MudpenError`], never a crash.
fn interruptible_with<T, F>(py: Python<'_>, cancel: &Cancel, f: F) -> PyResult<T>
where
    T: Send + 'static,
    F: FnOnce() -> T + Send + 'static,
{
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("mudpen-call".into())
        .spawn(move || {
            // The receiver may be gone (interrupted): nothing to do then.
            let _ = tx.send(f());
        })
        .map_err(|e| MudpenError::new_err(format!("cannot start a worker thread: {e}")))?;
    let mut rx = rx;
    loop {
        // The receiver is moved in and out: a shared reference to it is not `Send`.
        let (got, back) = py.allow_threads(move || {
            let got = rx.recv_timeout(Duration::from_millis(50));
            (got, rx)
        });
        rx = back;
        match got {
            Ok(v) => return Ok(v),
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = py.check_signals() {
                    cancel.cancel();
                    return Err(e);
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(MudpenError::new_err(
                    "internal error: the mudpen worker thread panicked (please report it)",
                ))
            }
        }
    }
}

/// Runs a cancellable command `f` with [`interruptible_with`]: `f` gets the flag that a
/// `Ctrl-C` sets, and its report is returned as the CLI prints it.
fn cancellable_report<R, F>(py: Python<'_>, f: F) -> PyResult<String>
where
    R: std::fmt::Display,
    F: FnOnce(&Cancel) -> anyhow::Result<R> + Send + 'static,
{
    let cancel = Cancel::new();
    let worker = cancel.clone();
    let r = interruptible_with(py, &cancel, move || f(&worker).map(|r| r.to_string()))?;
    r.map_err(|e| command_err(py, &e))
}

/// [`interruptible_with`] for a call that does not look at a cancellation flag.
fn interruptible<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    T: Send + 'static,
    F: FnOnce() -> T + Send + 'static,
{
    interruptible_with(py, &Cancel::new(), f)
}

// ---------------------------------------------------------------------------------------------
// Scenario and Wreck
// ---------------------------------------------------------------------------------------------

/// Where a document came from: its text, the directory that relative includes resolve against,
/// and its file (when read from one and not changed since).
#[derive(Clone)]
struct Source {
    text: String,
    base_dir: Option<PathBuf>,
    path: Option<PathBuf>,
}

impl Source {
    fn from_file(path: PathBuf) -> Result<Self, ScenarioError> {
        let text = read_text(&path)?;
        Ok(Self {
            base_dir: Some(base_dir_of(&path).to_path_buf()),
            text,
            path: Some(path),
        })
    }
}

/// An error and its sources (after `lead`, the file, if any), joined as the CLI prints them
/// ([`mudpen_io::app::join_error_parts`]).
fn chain_text(lead: Option<String>, e: &(dyn std::error::Error + 'static)) -> String {
    let mut parts: Vec<String> = lead.into_iter().collect();
    parts.push(e.to_string());
    let mut cause = e.source();
    while let Some(c) = cause {
        parts.push(c.to_string());
        cause = c.source();
    }
    mudpen_io::app::join_error_parts(parts)
}

fn with_file_context<T>(
    py: Python<'_>,
    path: Option<&Path>,
    r: Result<T, ScenarioError>,
) -> PyResult<T> {
    r.map_err(|e| {
        // as `mudpen run` words it (the file as context, each piece of the chain once): the file,
        // then the error and each of its sources
        let message = chain_text(path.map(|p| p.display().to_string()), &e);
        scenario_err(py, &e, message)
    })
}

/// One steering stage, parsed and validated exactly as ``mudpen run`` does (see docs/scenario.md
/// for every key and its unit: newtons, metres, degrees, seconds).
///
/// Build one with :meth:`from_toml`, :meth:`from_toml_str` or :meth:`from_dict`; a rejected
/// scenario raises a :class:`ScenarioInputError` subclass (a ``ValueError``) whose text and
/// ``key_path`` are the CLI's.
#[pyclass(module = "mudpen", frozen)]
struct Scenario {
    source: Source,
    inner: mudpen_io::config::Scenario,
}

impl Scenario {
    fn build(py: Python<'_>, source: Source) -> PyResult<Self> {
        let r = parse_scenario_in(&source.text, source.base_dir.as_deref());
        let inner = with_file_context(py, source.path.as_deref(), r)?;
        Ok(Self { source, inner })
    }
}

impl Scenario {
    fn title_ref(&self) -> Option<&str> {
        self.inner.title.as_deref()
    }
}

/// The methods a file-backed input class (`Scenario`, `Wreck`) shares: the constructors from a
/// file, text or a dict, the round trip to a dict and to TOML, and the getters. Written once
/// here; each class gives its Python name and a noun for the docstrings. The class provides
/// `fn build(py, Source) -> PyResult<Self>` (its parse) and `fn title_ref(&self) -> Option<&str>`.
macro_rules! source_backed_methods {
    ($class:ident, $name:literal, $noun:literal) => {
        #[pymethods]
        impl $class {
            #[doc = concat!(
                "Reads a ", $noun, " TOML file (``[constants] file`` resolves relative to it)."
            )]
            #[staticmethod]
            fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
                let source = with_file_context(py, Some(&path), Source::from_file(path.clone()))?;
                Self::build(py, source)
            }

            #[doc = concat!(
                "Parses ", $noun, " TOML text; ``base_dir`` resolves a ``[constants] file``."
            )]
            #[staticmethod]
            #[pyo3(signature = (text, base_dir=None))]
            fn from_toml_str(
                py: Python<'_>,
                text: String,
                base_dir: Option<PathBuf>,
            ) -> PyResult<Self> {
                let path = None;
                Self::build(py, Source { text, base_dir, path })
            }

            #[doc = concat!(
                "Builds a ", $noun, " from a dict shaped like the TOML file (tables are dicts, ",
                "arrays of tables are lists of dicts); ``base_dir`` resolves a ``[constants] file``."
            )]
            #[staticmethod]
            #[pyo3(signature = (d, base_dir=None))]
            fn from_dict(
                py: Python<'_>,
                d: &Bound<'_, PyDict>,
                base_dir: Option<PathBuf>,
            ) -> PyResult<Self> {
                let text = dict_to_toml_text(d)?;
                let path = None;
                Self::build(py, Source { text, base_dir, path })
            }

            #[doc = concat!(
                "The ", $noun, " as written, as a (new) dict: ``", $name,
                ".from_dict(x.to_dict(), x.base_dir)`` is the same ", $noun,
                ". Absent keys stay absent (they take their defaults)."
            )]
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let t: toml::Table = toml::from_str(&self.source.text).map_err(|e| {
                    MudpenError::new_err(format!("internal error: re-reading TOML: {e}"))
                })?;
                table_to_py(py, &t)
            }

            #[doc = concat!("The ", $noun, "'s TOML text.")]
            fn to_toml(&self) -> String {
                self.source.text.clone()
            }

            /// The ``title`` key, or None.
            #[getter]
            fn title(&self) -> Option<String> {
                self.title_ref().map(str::to_owned)
            }

            /// The file it was read from (None when built from text or a dict).
            #[getter]
            fn path(&self) -> Option<PathBuf> {
                self.source.path.clone()
            }

            /// The directory a ``[constants] file`` resolves against, or None.
            #[getter]
            fn base_dir(&self) -> Option<PathBuf> {
                self.source.base_dir.clone()
            }

            /// The TOML text with a relative ``constants.file`` made absolute (private: lets
            /// the Python side write the input into a temporary directory for a file-based
            /// command).
            fn _relocatable_toml(&self) -> PyResult<String> {
                relocatable_text(&self.source.text, self.source.base_dir.as_deref())
            }

            fn __repr__(&self) -> String {
                repr($name, self.title_ref(), self.source.path.as_deref())
            }
        }
    };
}

source_backed_methods!(Scenario, "Scenario", "scenario");

fn repr(kind: &str, title: Option<&str>, path: Option<&Path>) -> String {
    match (title, path) {
        (_, Some(p)) => format!("<mudpen.{kind} from {}>", p.display()),
        (Some(t), None) => format!("<mudpen.{kind} {t:?}>"),
        (None, None) => format!("<mudpen.{kind}>"),
    }
}

/// A wreck crossing (hull, seabed, entry, exit target, constraints), parsed and validated
/// exactly as ``mudpen plan`` does (see docs/wreck.md; metres, degrees, newtons).
#[pyclass(module = "mudpen", frozen)]
struct Wreck {
    source: Source,
    title: Option<String>,
}

impl Wreck {
    fn build(py: Python<'_>, source: Source) -> PyResult<Self> {
        let r = parse_wreck_in(&source.text, source.base_dir.as_deref());
        let w = with_file_context(py, source.path.as_deref(), r)?;
        Ok(Self {
            source,
            title: w.title,
        })
    }

    fn title_ref(&self) -> Option<&str> {
        self.title.as_deref()
    }
}

source_backed_methods!(Wreck, "Wreck", "wreck");

// ---------------------------------------------------------------------------------------------
// Commands
// ---------------------------------------------------------------------------------------------

type Files = Vec<(String, Vec<u8>)>;

fn files_to_py<'py>(py: Python<'py>, files: Files) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for (name, bytes) in files {
        list.append((name, PyBytes::new(py, &bytes)))?;
    }
    Ok(list)
}

/// One simulated stage, kept in Rust: the trajectory's columns go to numpy without passing
/// through text, and the CLI's files are rendered only when asked for.
#[pyclass(module = "mudpen", frozen)]
struct StageRun {
    run: mudpen_core::stage::StageRun,
    guiding_angle_rad: f64,
    plate_length_m: f64,
}

#[pymethods]
impl StageRun {
    /// ``trajectory.csv``'s columns as ``[(name, kind, payload)]``, like ``_csv_columns``: the
    /// same numbers, since the file holds their shortest round-trip text.
    fn trajectory_columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let samples = &self.run.trajectory;
        let rows = samples
            .iter()
            .map(mudpen_io::output::trajectory_row)
            .collect::<anyhow::Result<Vec<_>>>()
            .map_err(|e| command_err(py, &e))?;
        let names = mudpen_io::output::TRAJECTORY_COLUMNS;
        let out = PyList::empty(py);
        for (c, name) in names.iter().take(15).enumerate() {
            let bytes: Vec<u8> = rows
                .iter()
                .flat_map(|r| r.numbers[c].to_le_bytes())
                .collect();
            out.append((*name, "f8", PyBytes::new(py, &bytes)))?;
        }
        for (c, name) in names.iter().skip(15).take(3).enumerate() {
            let bytes: Vec<u8> = rows
                .iter()
                .flat_map(|r| r.integers[c].to_le_bytes())
                .collect();
            out.append((*name, "i8", PyBytes::new(py, &bytes)))?;
        }
        let kinds: Vec<&str> = rows.iter().map(|r| r.kind).collect();
        out.append((names[18], "str", kinds))?;
        Ok(out)
    }

    /// ``summary.json``'s bytes, the CLI's.
    fn summary_json<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes =
            mudpen_io::output::json_bytes(&mudpen_io::output::SummaryJson::from(&self.run.summary))
                .map_err(|e| command_err(py, &e))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// ``events.csv``'s bytes, the CLI's.
    fn events_csv<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes =
            mudpen_io::output::events_csv(&self.run.events).map_err(|e| command_err(py, &e))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Every file ``mudpen run`` writes, ``[(relative path, bytes)]``, byte for byte the CLI's
    /// (and ``plots/*.svg`` with ``plots``).
    #[pyo3(signature = (plots=false))]
    fn files<'py>(&self, py: Python<'py>, plots: bool) -> PyResult<Bound<'py, PyList>> {
        let render = || -> anyhow::Result<Files> {
            use anyhow::Context;
            let mut files = mudpen_io::output::StageFiles::render(&self.run)?;
            if plots {
                let figs = mudpen_io::figures::stage_figures(
                    &self.run,
                    self.guiding_angle_rad,
                    self.plate_length_m,
                )
                .context("drawing the figures")?;
                for (name, svg) in figs {
                    files.push(format!("plots/{name}"), svg.into_bytes());
                }
            }
            Ok(files.files)
        };
        let files = render().map_err(|e| command_err(py, &e))?;
        files_to_py(py, files)
    }
}

/// Simulates one stage like ``mudpen run`` (the GIL released, ``Ctrl-C`` honoured).
#[pyfunction]
fn _run_stage(py: Python<'_>, scenario: &Bound<'_, Scenario>) -> PyResult<StageRun> {
    let spec = scenario.get().inner.spec.clone();
    let run = interruptible(py, move || spec.run())?;
    let run = run.map_err(|e| {
        command_err(
            py,
            &anyhow::Error::new(e).context("simulating the scenario"),
        )
    })?;
    let spec = &scenario.get().inner.spec;
    Ok(StageRun {
        run,
        guiding_angle_rad: spec.plate.guiding_angle_rad,
        plate_length_m: spec.constants.plate_length_m,
    })
}

/// ``mudpen ensemble SCENARIO --samples N --seed S [--threads T] [--shard K/N] [--resume]
/// [--force] --out OUT``; returns the CLI's printed report.
#[pyfunction]
#[pyo3(signature = (scenario, out, samples, seed, threads=None, shard=None, resume=false, force=false))]
#[allow(clippy::too_many_arguments)]
fn _ensemble(
    py: Python<'_>,
    scenario: PathBuf,
    out: PathBuf,
    samples: u64,
    seed: u64,
    threads: Option<usize>,
    shard: Option<(u64, u64)>,
    resume: bool,
    force: bool,
) -> PyResult<String> {
    if let Some((k, n)) = shard {
        // the CLI's own check and message for --shard K/N
        mudpen_io::ensemble::parse_shard(&format!("{k}/{n}"))
            .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    }
    cancellable_report(py, move |cancel| {
        mudpen_io::ensemble::ensemble_command_cancellable(
            &scenario,
            &out,
            &mudpen_io::ensemble::EnsembleOptions {
                samples,
                seed,
                threads,
                resume,
                force,
                shard,
                progress: false,
            },
            cancel,
        )
    })
}

/// ``mudpen posterior CONFIG --out OUT [--seed S] [--threads T]``; returns the CLI's printed
/// report. Ctrl-C stops the sampler (nothing is written).
#[pyfunction]
#[pyo3(signature = (config, out, seed=None, threads=None))]
fn _posterior(
    py: Python<'_>,
    config: PathBuf,
    out: PathBuf,
    seed: Option<u64>,
    threads: Option<usize>,
) -> PyResult<String> {
    cancellable_report(py, move |cancel| {
        mudpen_io::posterior::posterior_command_cancellable(
            &config,
            &out,
            &mudpen_io::posterior::PosteriorOptions {
                seed,
                threads,
                progress: false,
            },
            cancel,
        )
    })
}

/// The fitted published numbers of a posterior config and the log-density of each at every
/// draw ([`mudpen_io::posterior::pointwise_log_likelihood`]). `draws` is the row-major
/// little-endian float64 matrix of `n_draws` rows, one column per sampled coordinate (the
/// config's [`coordinate_names`](mudpen_io::posterior::PosteriorConfig::coordinate_names)).
/// Returns `(coordinate_names, [(study, case, quantity, unit, paper)], matrix bytes)`, the
/// matrix row-major draws × numbers.
#[pyfunction]
#[pyo3(signature = (config, draws, n_draws, threads=None))]
#[allow(clippy::type_complexity)]
fn _posterior_log_likelihood<'py>(
    py: Python<'py>,
    config: PathBuf,
    draws: &[u8],
    n_draws: usize,
    threads: Option<usize>,
) -> PyResult<(
    Vec<String>,
    Vec<(String, String, String, String, f64)>,
    Bound<'py, PyBytes>,
)> {
    let values: Vec<f64> = draws
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect();
    let cancel = Cancel::new();
    let worker = cancel.clone();
    let r = interruptible_with(py, &cancel, move || -> anyhow::Result<_> {
        let loaded = mudpen_io::posterior::load_posterior(&config, None)
            .map_err(anyhow::Error::from)
            .with_context(|| config.display().to_string())?;
        let dim = loaded.config.dim();
        if values.len() != n_draws * dim {
            anyhow::bail!(
                "{} values for {n_draws} draws of {dim} coordinates ({})",
                values.len(),
                loaded.config.coordinate_names().join(", ")
            );
        }
        let rows: Vec<Vec<f64>> = values.chunks(dim.max(1)).map(<[f64]>::to_vec).collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .build()?;
        let (numbers, ll) = pool.install(|| {
            mudpen_io::posterior::pointwise_log_likelihood(
                &loaded.config,
                &loaded.reference,
                &rows,
                &worker,
            )
        })?;
        Ok((loaded.config.coordinate_names(), numbers, ll))
    })?;
    let (names, numbers, ll) = r.map_err(|e| command_err(py, &e))?;
    let bytes: Vec<u8> = ll.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    let numbers = numbers
        .into_iter()
        .map(|n| {
            (
                n.id.study,
                n.id.case,
                n.id.quantity,
                n.unit.to_string(),
                n.paper,
            )
        })
        .collect();
    Ok((names, numbers, PyBytes::new(py, &bytes)))
}

/// ``mudpen merge INPUTS... --out OUT``; returns the CLI's printed report.
#[pyfunction]
fn _merge(py: Python<'_>, inputs: Vec<PathBuf>, out: PathBuf) -> PyResult<String> {
    let r = interruptible(py, move || {
        mudpen_io::ensemble::merge_command(&inputs, &out).map(|r| r.to_string())
    })?;
    r.map_err(|e| command_err(py, &e))
}

/// ``mudpen sensitivity SCENARIO --out OUT``; returns the CLI's printed report.
#[pyfunction]
fn _sensitivity(py: Python<'_>, scenario: PathBuf, out: PathBuf, plots: bool) -> PyResult<String> {
    let r = interruptible(py, move || {
        mudpen_io::sensitivity::sensitivity_command(
            &scenario,
            &out,
            &mudpen_io::sensitivity::SensitivityOptions {
                plots,
                ..Default::default()
            },
        )
        .map(|r| r.to_string())
    })?;
    r.map_err(|e| command_err(py, &e))
}

/// ``mudpen paper --out OUT [--constants FILE]``; returns the CLI's printed report.
#[pyfunction]
#[pyo3(signature = (out, constants=None))]
fn _paper(py: Python<'_>, out: PathBuf, constants: Option<PathBuf>) -> PyResult<String> {
    let r = interruptible(py, move || {
        mudpen_io::paper::paper_command(
            &out,
            &mudpen_io::paper::PaperOptions {
                constants,
                progress: false,
            },
        )
        .map(|r| r.to_string())
    })?;
    r.map_err(|e| command_err(py, &e))
}

// ---------------------------------------------------------------------------------------------
// CSV -> columns
// ---------------------------------------------------------------------------------------------

/// The columns of a CSV file written by mudpen: ``[(name, kind, payload)]`` where kind is
/// ``"f8"`` or ``"i8"`` (payload: the column as little-endian float64 / int64 bytes, for
/// ``numpy.frombuffer``) or ``"str"`` (payload: a list of str). A column is ``i8`` when it has
/// rows and every cell is an integer, ``f8`` when every cell is a number or empty (empty is
/// NaN: a field that does not apply), else ``str``. Numbers are parsed from the file's text with Rust's correctly rounded parser, so
/// they are the bits the writer formatted.
#[pyfunction]
fn _csv_columns<'py>(py: Python<'py>, data: &[u8]) -> PyResult<Bound<'py, PyList>> {
    let mut rdr = csv::ReaderBuilder::new().from_reader(data);
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| PyValueError::new_err(format!("CSV header: {e}")))?
        .iter()
        .map(str::to_owned)
        .collect();
    let mut cols: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for rec in rdr.records() {
        let rec = rec.map_err(|e| PyValueError::new_err(format!("CSV: {e}")))?;
        for (c, field) in cols.iter_mut().zip(rec.iter()) {
            c.push(field.to_owned());
        }
    }
    let out = PyList::empty(py);
    for (name, cells) in header.into_iter().zip(cols) {
        let ints: Option<Vec<i64>> = cells.iter().map(|s| s.parse::<i64>().ok()).collect();
        if let (Some(ints), false) = (ints, cells.is_empty()) {
            let bytes: Vec<u8> = ints.iter().flat_map(|v| v.to_le_bytes()).collect();
            out.append((name, "i8", PyBytes::new(py, &bytes)))?;
            continue;
        }
        let floats: Option<Vec<f64>> = cells
            .iter()
            .map(|s| {
                if s.is_empty() {
                    Some(f64::NAN)
                } else {
                    s.parse::<f64>().ok()
                }
            })
            .collect();
        match floats {
            Some(f) => {
                let bytes: Vec<u8> = f.iter().flat_map(|v| v.to_le_bytes()).collect();
                out.append((name, "f8", PyBytes::new(py, &bytes)))?;
            }
            _ => out.append((name, "str", cells))?,
        }
    }
    Ok(out)
}

/// For the overhead benchmark (bench/run_stage_overhead.py): wall-clock seconds of each of
/// `repeats` in-process Rust calls of `run_stage` on the scenario (with `render`, also
/// `StageFiles::render`, the bytes `mudpen run` writes), with the GIL released.
#[pyfunction]
fn _time_rust_run_stage(
    py: Python<'_>,
    scenario: &Bound<'_, Scenario>,
    repeats: usize,
    render: bool,
) -> PyResult<Vec<f64>> {
    let spec = scenario.get().inner.spec.clone();
    let r = py.allow_threads(move || -> anyhow::Result<Vec<f64>> {
        let mut times = Vec::with_capacity(repeats);
        for _ in 0..repeats {
            let t0 = std::time::Instant::now();
            let run = spec.run()?;
            if render {
                std::hint::black_box(mudpen_io::output::StageFiles::render(&run)?);
            }
            std::hint::black_box(&run);
            times.push(t0.elapsed().as_secs_f64());
        }
        Ok(times)
    });
    r.map_err(|e| command_err(py, &e))
}

/// The extension module ``mudpen._mudpen`` (use the ``mudpen`` package instead).
#[pymodule]
fn _mudpen(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Scenario>()?;
    m.add_class::<Wreck>()?;
    m.add_class::<StageRun>()?;
    m.add_class::<bore::Bore>()?;
    m.add_function(wrap_pyfunction!(bore::_plan_wreck, m)?)?;
    m.add_function(wrap_pyfunction!(bore::_bore_wreck, m)?)?;
    m.add_class::<job::LoadedJob>()?;
    m.add_class::<job::PlannedJob>()?;
    m.add_function(wrap_pyfunction!(job::_load_job, m)?)?;
    m.add_function(wrap_pyfunction!(_run_stage, m)?)?;
    m.add_function(wrap_pyfunction!(_ensemble, m)?)?;
    m.add_function(wrap_pyfunction!(_merge, m)?)?;
    m.add_function(wrap_pyfunction!(_posterior, m)?)?;
    m.add_function(wrap_pyfunction!(_posterior_log_likelihood, m)?)?;
    m.add_function(wrap_pyfunction!(_sensitivity, m)?)?;
    m.add_function(wrap_pyfunction!(_paper, m)?)?;
    m.add_function(wrap_pyfunction!(_csv_columns, m)?)?;
    m.add_function(wrap_pyfunction!(_time_rust_run_stage, m)?)?;
    m.add("MudpenError", py.get_type::<MudpenError>())?;
    m.add("ScenarioInputError", py.get_type::<ScenarioInputError>())?;
    m.add("TomlSyntaxError", py.get_type::<TomlSyntaxError>())?;
    m.add("UnknownKeyError", py.get_type::<UnknownKeyError>())?;
    m.add("MissingKeyError", py.get_type::<MissingKeyError>())?;
    m.add("InvalidValueError", py.get_type::<InvalidValueError>())?;
    m.add("OutOfRangeError", py.get_type::<OutOfRangeError>())?;
    m.add("UnknownSoilError", py.get_type::<UnknownSoilError>())?;
    m.add("ConflictError", py.get_type::<ConflictError>())?;
    m.add("IncludedFileError", py.get_type::<IncludedFileError>())?;
    m.add("ScheduleInputError", py.get_type::<ScheduleInputError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
