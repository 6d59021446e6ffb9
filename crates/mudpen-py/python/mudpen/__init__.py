"""mudpen: simulator and planner for the steering of underwater mud-penetrators.

The Python face of the ``mudpen`` Rust crate: the same parser, simulator, planner and commands
as the ``mudpen`` CLI, so the numbers are the CLI's, bit for bit. Units are SI throughout
(newtons, metres, seconds) with angles in degrees, as in the CLI's files; every column name
carries its unit (``t_s``, ``theta_deg``, ``p1_n``, ``md_m``...).

- :class:`Scenario` / :class:`Wreck`: a stage scenario / a wreck crossing, from TOML or a dict;
  errors are ``ValueError`` subclasses (:class:`ScenarioInputError`) with the CLI's message and
  ``key_path``.
- :func:`run_stage` -> :class:`StageResult` (``.summary``, ``.trajectory``, ``.events``).
- :func:`plan` / :func:`bore` -> :class:`BoreResult` (``.report``, ``.schedule``, ``.path``,
  ``.survey`` in welleng's conventions md, inc, azi, north, east, tvd).
- :class:`Job` (or :func:`load_job`): a lifting job file (every wire under one surveyed hull);
  ``Job.plan()`` -> :class:`JobPlan` (``.feasible``, ``.reason``, ``.report`` as ``job.json``,
  ``.wire(name)`` -> :class:`WirePlan` with the wire's ``plan.json`` and its ``path`` as arrays,
  ``.write(dir)`` the files of ``mudpen job``).
- :func:`ensemble` / :func:`merge` -> :class:`EnsembleResult`; :func:`ensemble_dask` runs the
  shards of ``--shard K/N`` as tasks on a Dask cluster.
- :func:`sensitivity` -> :class:`SensitivityResult`; :func:`paper` -> :class:`PaperResult`.
- :func:`posterior` / :func:`load_posterior` -> :class:`PosteriorResult` (walkers as chains);
  ``.to_inference_data()`` gives ArviZ data (the ``arviz`` extra), ``.to_netcdf()`` a file.

Long calls release the GIL, use the core's threads, and ``Ctrl-C`` raises
``KeyboardInterrupt`` at once.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _mudpen
from ._mudpen import (
    ConflictError,
    IncludedFileError,
    InvalidValueError,
    MissingKeyError,
    MudpenError,
    OutOfRangeError,
    Scenario,
    ScenarioInputError,
    ScheduleInputError,
    TomlSyntaxError,
    UnknownKeyError,
    UnknownSoilError,
    Wreck,
)

__version__: str = _mudpen.__version__

__all__ = [
    "BoreResult",
    "ConflictError",
    "EnsembleResult",
    "IncludedFileError",
    "InvalidValueError",
    "Job",
    "JobPlan",
    "MissingKeyError",
    "MudpenError",
    "OutOfRangeError",
    "PaperResult",
    "PosteriorResult",
    "Scenario",
    "ScenarioInputError",
    "ScheduleInputError",
    "SensitivityResult",
    "StageResult",
    "TomlSyntaxError",
    "UnknownKeyError",
    "UnknownSoilError",
    "WirePlan",
    "Wreck",
    "bore",
    "ensemble",
    "ensemble_dask",
    "ensemble_shard",
    "merge",
    "load_job",
    "load_posterior",
    "paper",
    "plan",
    "posterior",
    "read_columns",
    "run_stage",
    "sensitivity",
]


def __dir__() -> List[str]:
    """The public names only: ``dir(mudpen)`` lists the API, not the helpers it imports
    (``np``, ``os``, ``tempfile``, the typing names)."""
    return sorted(__all__ + ["__version__"])

PathLike = Union[str, "os.PathLike[str]"]
Files = Dict[str, bytes]


# ------------------------------------------------------------------------------------------
# Helpers
# ------------------------------------------------------------------------------------------


def read_columns(data: bytes) -> Dict[str, np.ndarray]:
    """The columns of a CSV file written by mudpen, as numpy arrays keyed by header name.

    Integer columns are ``int64``, numeric ones ``float64`` (an empty cell is NaN), the rest
    arrays of ``str`` (dtype object). Numbers are the exact bits the CLI wrote (the file holds
    Rust's shortest round-trip text and is parsed with a correctly rounded parser).
    """
    return _columns(_mudpen._csv_columns(data))


def _columns(parts: Any) -> Dict[str, np.ndarray]:
    cols: Dict[str, np.ndarray] = {}
    for name, kind, payload in parts:
        if kind == "f8":
            cols[name] = np.frombuffer(payload, dtype="<f8").astype(np.float64, copy=True)
        elif kind == "i8":
            cols[name] = np.frombuffer(payload, dtype="<i8").astype(np.int64, copy=True)
        else:
            cols[name] = np.array(payload, dtype=object)
    return cols


def _survey(path: Dict[str, np.ndarray], survey: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """The survey arrays of a plan: the path's stations with the survey's dogleg, toolface
    and kink (``md``, ``inc``, ``azi``, ``north``, ``east``, ``tvd``, ``dls``, ``toolface``,
    ``kink``)."""
    return {
        "md": path["md_m"],
        "inc": path["inc_deg"],
        "azi": path["azi_deg"],
        "north": path["north_m"],
        "east": path["east_m"],
        "tvd": path["tvd_m"],
        "dls": survey["dls_deg_30m"],
        "toolface": survey["toolface_deg"],
        "kink": survey["kink_deg"],
    }


def _rows(data: bytes) -> List[Dict[str, Any]]:
    cols = read_columns(data)
    n = len(next(iter(cols.values()))) if cols else 0
    return [{k: v[i].item() if hasattr(v[i], "item") else v[i] for k, v in cols.items()} for i in range(n)]


def _read_dir(out: Path) -> Files:
    files: Files = {}
    for p in sorted(out.rglob("*")):
        if p.is_file() and not p.name.startswith(".mudpen-"):
            files[p.relative_to(out).as_posix()] = p.read_bytes()
    return files


def _write_files(files: Mapping[str, bytes], out: PathLike) -> Path:
    """Writes every file under ``out``, each atomically (a temporary file, then a rename)."""
    root = Path(out)
    for rel, data in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".mudpen-", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    return root


def _pandas():
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pd


class _Files:
    """Base of the results: the command's output files, byte for byte the CLI's."""

    files: Files

    def write(self, out: PathLike) -> Path:
        """Writes the files (as the CLI's ``--out DIR`` would) under ``out``; returns it."""
        return _write_files(self.files, out)


def _materialize(doc: Union[Scenario, Wreck, PathLike], tmp: Path, name: str) -> Path:
    """A file path for a file-based command: the document's own file, or its text written
    into ``tmp`` (with a relative ``constants.file`` made absolute)."""
    if isinstance(doc, (Scenario, Wreck)):
        if doc.path is not None:
            return Path(doc.path)
        path = tmp / name
        path.write_text(doc._relocatable_toml(), encoding="utf-8")
        return path
    return Path(doc)


class _OutDir:
    """The user's output directory, or a temporary one removed on exit."""

    def __init__(self, out: Optional[PathLike]):
        self._tmp = tempfile.TemporaryDirectory(prefix="mudpen-") if out is None else None
        self.path = Path(self._tmp.name) if self._tmp is not None else Path(out)  # type: ignore[arg-type]

    def __enter__(self) -> Path:
        return self.path

    def __exit__(self, *exc: object) -> None:
        if self._tmp is not None:
            self._tmp.cleanup()


# ------------------------------------------------------------------------------------------
# Stage
# ------------------------------------------------------------------------------------------


class StageResult(_Files):
    """One simulated steering stage: the outputs of ``mudpen run``.

    Attributes:
        summary: ``summary.json`` as a dict (final position ``x_final_m``, ``z_final_m``,
            deflection ``theta_final_deg``, maxima, stop times in s, solver counts...).
        trajectory: ``trajectory.csv`` as a dict of numpy arrays, one per column: ``t_s``,
            ``xi_m``, ``zeta_m``, ``s_m``, ``theta_deg``, ``v_xi_m_s``, ``v_zeta_m_s``,
            ``q_deg_s``, ``depth_m``, ``p1_n`` .. ``p5_n``, ``pipe_torque_n_m`` (float64),
            ``translation_mode``, ``rotation_mode``, ``layer`` (int64), ``row`` (str).
        events: ``events.csv`` as a list of dicts (``t_s``, ``event``, ``detail``, ``xi_m``,
            ``zeta_m``, ``s_m``, ``theta_deg``).
        files: every output file, byte for byte the CLI's (``plots/*.svg`` with ``plots=True``).
    """

    def __init__(self, run: Any, plots: bool = False):
        self._run = run
        self._plots = plots
        self._files: Optional[Files] = None
        self.summary: Dict[str, Any] = json.loads(run.summary_json())
        self.trajectory: Dict[str, np.ndarray] = _columns(run.trajectory_columns())
        self.events: List[Dict[str, Any]] = _rows(run.events_csv())

    @property
    def files(self) -> Files:  # type: ignore[override]
        """Every output file, byte for byte the CLI's; rendered on first use."""
        if self._files is None:
            self._files = dict(self._run.files(self._plots))
        return self._files

    def to_pandas(self, table: str = "trajectory") -> Any:
        """``trajectory`` (default) or ``events`` as a pandas DataFrame (needs pandas)."""
        pd = _pandas()
        if table == "trajectory":
            return pd.DataFrame(self.trajectory)
        if table == "events":
            return pd.DataFrame(self.events, columns=list(read_columns(self.files["events.csv"])))
        raise ValueError(f"table = {table!r}: expected 'trajectory' or 'events'")

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"<StageResult: deflection {s['theta_final_deg']:.3f} deg, translation "
            f"{s['s_final_m']:.4f} m, {s['end_reason']} at t = {s['t_end_s']:.4f} s>"
        )


def run_stage(scenario: Union[Scenario, PathLike], *, plots: bool = False) -> StageResult:
    """Simulates one steering stage, exactly as ``mudpen run`` (same numbers, same files).

    Args:
        scenario: a :class:`Scenario`, or the path of a scenario TOML file.
        plots: also render the CLI's ``plots/*.svg`` into ``result.files``.

    The GIL is released while the stage runs; ``Ctrl-C`` raises ``KeyboardInterrupt``.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.from_toml(scenario)
    return StageResult(_mudpen._run_stage(scenario), plots)


# ------------------------------------------------------------------------------------------
# Wreck crossings
# ------------------------------------------------------------------------------------------


class BoreResult(_Files):
    """A planned (:func:`plan`) or replayed (:func:`bore`) crossing under a hull, built from the
    library's values (no file is written or read).

    Attributes:
        feasible: whether every constraint holds (the CLI exits 1 otherwise).
        report: the record ``plan.json`` / ``bore.json`` holds, as a dict (``reason`` with
            margins, ``bore_length_m``, ``clearance_min_m``, ``clearance_margin_m``,
            ``exit_margin_m``, ``binding_constraint``, ``max_dls_deg_30m``...).
        schedule: the stages as arrays: ``stage``, ``kind`` (``steer``/``drill``),
            ``toolface_deg``, ``propulsion_n``, ``drill_length_m`` (at the programme's
            precision, NaN where a field does not apply to the kind), ``md_start_m``,
            ``md_end_m``, ``deflection_deg`` (as simulated).
        path: the stations as arrays (``md_m``, ``north_m``, ``east_m``, ``tvd_m``,
            ``inc_deg``, ``azi_deg``, ``stage``, ``kind``).
        survey: the stations in welleng's survey conventions: ``md``, ``inc``, ``azi``
            (degrees), ``north``, ``east``, ``tvd`` (metres, TVD positive down), plus ``dls``
            (deg/30 m), ``toolface`` (deg, NaN where undefined) and ``kink`` (deg).
            ``welleng.survey.Survey(md=r.survey["md"], inc=r.survey["inc"],
            azi=r.survey["azi"])`` takes them as they are.
        hull: the hull profile as arrays (``north_m``, ``bottom_tvd_m``).
        files: every output file of the CLI, byte for byte; rendered on first use.
    """

    def __init__(self, value: Any, plots: bool = False):
        self._value = value
        self._plots = plots
        self._files: Optional[Files] = None
        self.report: Dict[str, Any] = value.report()
        self.feasible: bool = bool(self.report["feasible"])
        self.schedule: Dict[str, np.ndarray] = _columns(value.columns("schedule"))
        self.path: Dict[str, np.ndarray] = _columns(value.columns("path"))
        self.hull: Dict[str, np.ndarray] = _columns(value.columns("hull"))
        self.survey: Dict[str, np.ndarray] = _survey(self.path, _columns(value.columns("survey")))

    @property
    def files(self) -> Files:  # type: ignore[override]
        """Every output file, byte for byte the CLI's; rendered on first use."""
        if self._files is None:
            self._files = dict(self._value.files(self._plots))
        return self._files

    def to_pandas(self, table: str = "survey") -> Any:
        """``survey`` (default), ``path``, ``schedule`` or ``hull`` as a DataFrame."""
        pd = _pandas()
        tables = {"survey": self.survey, "path": self.path, "schedule": self.schedule, "hull": self.hull}
        if table not in tables:
            raise ValueError(f"table = {table!r}: expected one of {', '.join(tables)}")
        return pd.DataFrame(tables[table])

    def __repr__(self) -> str:
        r = self.report
        word = "feasible" if self.feasible else "infeasible"
        return f"<BoreResult {r['command']}: {word}, {r['stages']} stages, bore length {r['bore_length_m']:.2f} m>"


def _as_wreck(wreck: Union[Wreck, PathLike]) -> Wreck:
    return wreck if isinstance(wreck, Wreck) else Wreck.from_toml(wreck)


def plan(wreck: Union[Wreck, PathLike], *, out: Optional[PathLike] = None, plots: bool = False) -> BoreResult:
    """Plans a stage-by-stage schedule under a hull, as ``mudpen plan`` does, and returns the
    plan as values: no file is written unless ``out`` is given.

    An infeasible plan is a result (``result.feasible`` is False and ``report["reason"]`` says
    why, with margins), not an exception. With ``out`` the CLI's files are also written there.
    """
    value = _mudpen._plan_wreck(_as_wreck(wreck))
    if out is not None:
        value.write(os.fspath(out), plots)
    return BoreResult(value, plots)


def _schedule_csv(schedule: Any) -> bytes:
    if isinstance(schedule, BoreResult):
        return schedule.files["schedule.csv"]
    if isinstance(schedule, (bytes, bytearray)):
        return bytes(schedule)
    if isinstance(schedule, Mapping):
        cols = list(schedule)
        n = len(schedule[cols[0]]) if cols else 0

        def cell(v: Any) -> str:
            if isinstance(v, (float, np.floating)) and np.isnan(v):
                return ""
            if isinstance(v, (float, np.floating)):
                return repr(float(v))
            return str(v.item() if hasattr(v, "item") else v)

        lines = [",".join(cols)]
        lines += [",".join(cell(schedule[c][i]) for c in cols) for i in range(n)]
        return ("\n".join(lines) + "\n").encode()
    return Path(schedule).read_bytes()


def bore(
    wreck: Union[Wreck, PathLike],
    schedule: Union[BoreResult, Mapping[str, Sequence[Any]], bytes, PathLike],
    *,
    out: Optional[PathLike] = None,
    plots: bool = False,
) -> BoreResult:
    """Replays a schedule through the simulator, as ``mudpen bore`` does, and returns the bore
    as values: no file is written unless ``out`` is given.

    ``schedule`` is a :class:`BoreResult` (its schedule), a dict of columns like
    ``BoreResult.schedule`` (NaN for a field that does not apply), CSV bytes, or the path of a
    schedule CSV. Replaying a plan's schedule reproduces its path. A rejected schedule raises
    :class:`ScheduleInputError` with ``row`` and ``column``.
    """
    w = _as_wreck(wreck)
    name = os.fspath(schedule) if isinstance(schedule, (str, os.PathLike)) else "schedule"
    text = _schedule_csv(schedule).decode("utf-8")
    value = _mudpen._bore_wreck(w, text, name)
    if out is not None:
        value.write(os.fspath(out), plots)
    return BoreResult(value, plots)


# ------------------------------------------------------------------------------------------
# Lifting jobs
# ------------------------------------------------------------------------------------------


class Job:
    """A lifting job: every wire of a lift under one surveyed hull, read and validated exactly as
    ``mudpen job JOB.toml`` does (see docs/job.md; metres, degrees, newtons).

    A rejected file raises a :class:`ScenarioInputError` subclass (a ``ValueError``) with the
    CLI's message and ``key_path`` (``wires[2].side``, ``job.order[1]``...); an unreadable file
    an ``OSError``.

    Attributes:
        names: the wires' names, in ``[[wires]]`` order.
        order: the wires' names in the drilling order (``job.order``).
        separation_m: the least centre-to-centre distance between any two bores, m.
        min_separation_factor: the least separation factor required, or None.
        title: the ``title`` key, or None.
        path: the job file.
    """

    def __init__(self, path: PathLike):
        self._value = _mudpen._load_job(Path(path))
        v = self._value
        self.names: List[str] = list(v.names)
        self.order: List[str] = list(v.order)
        self.separation_m: float = v.separation_m
        self.min_separation_factor: Optional[float] = v.min_separation_factor
        self.title: Optional[str] = v.title
        self.path: Path = Path(v.path)

    def plan(self, *, threads: Optional[int] = None, out: Optional[PathLike] = None) -> "JobPlan":
        """Plans every wire in the drilling order, each keeping clear of the bores before it,
        as ``mudpen job`` does, and returns the plan as values: no file is written unless
        ``out`` is given (then the CLI's files are written there too).

        An infeasible job is a result (``plan.feasible`` is False and ``plan.reason`` says why),
        not an exception. The GIL is released while planning; ``threads`` sets the worker
        threads (default: one per core). ``Ctrl-C`` raises ``KeyboardInterrupt`` at once.
        """
        p = JobPlan(self._value.plan(threads), self)
        if out is not None:
            p.write(out)
        return p

    def __repr__(self) -> str:
        return f"<Job {self.title or self.path}: {len(self.names)} wires, separation {self.separation_m:g} m>"


def load_job(path: PathLike) -> Job:
    """Reads and validates a job file and its site: ``Job(path)``."""
    return Job(path)


class WirePlan:
    """One wire of a planned job (:meth:`JobPlan.wire`), built from the library's values.

    Attributes:
        name: the wire's name (its folder ``wires/NAME/``).
        summary: its entry in ``job.json``'s ``wires`` (verdict, binding constraint and margin,
            ``drilled``, ``replanned``, the least separation to every other bore...).
        report: its ``plan.json`` as a dict, the record ``mudpen plan`` gives one wire.
        feasible: feasible among the bores drilled before it.
        path: ``path.csv`` as arrays (``md_m``, ``north_m``, ``east_m``, ``tvd_m`` in the site
            frame, ``inc_deg``, ``azi_deg``, ``stage``, ``kind``).
        schedule: ``schedule.csv`` as arrays (as :attr:`BoreResult.schedule`).
        survey: the stations in welleng's conventions (as :attr:`BoreResult.survey`).
    """

    def __init__(self, value: Any, name: str, summary: Dict[str, Any]):
        self.name = name
        self.summary = summary
        self.report: Dict[str, Any] = value.wire_report(name)
        self.feasible: bool = bool(summary["feasible"])
        self.path: Dict[str, np.ndarray] = _columns(value.wire_columns(name, "path"))
        self.schedule: Dict[str, np.ndarray] = _columns(value.wire_columns(name, "schedule"))
        self.survey: Dict[str, np.ndarray] = _survey(
            self.path, _columns(value.wire_columns(name, "survey"))
        )

    def to_pandas(self, table: str = "path") -> Any:
        """``path`` (default), ``schedule`` or ``survey`` as a DataFrame (needs pandas)."""
        tables = {"path": self.path, "schedule": self.schedule, "survey": self.survey}
        if table not in tables:
            raise ValueError(f"table = {table!r}: expected one of {', '.join(tables)}")
        return _pandas().DataFrame(tables[table])

    def __repr__(self) -> str:
        s = self.summary
        word = "feasible" if self.feasible else "infeasible"
        return (
            f"<WirePlan {self.name} (drilled {s['drilled']}): {word}, {s['stages']} stages, "
            f"bore length {s['bore_length_m']:.2f} m, binding {s['binding_constraint']}>"
        )


class JobPlan(_Files):
    """A planned job (:meth:`Job.plan`), built from the library's values (no file is written or
    read).

    Attributes:
        job: the :class:`Job` planned.
        feasible: every wire threaded, no two bores closer than the separation, no separation
            factor below the one required (the CLI exits 1 otherwise).
        reason: the job's verdict in words.
        report: ``job.json`` as a dict (``separation_min_m`` and between which wires, the
            separation factors, and per wire its verdict, binding constraint and separations).
        files: every file of ``mudpen job``, byte for byte; rendered on first use.
    """

    def __init__(self, value: Any, job: Job):
        self._value = value
        self._files: Optional[Files] = None
        self.job = job
        self.report: Dict[str, Any] = value.report()
        self.feasible: bool = bool(self.report["feasible"])
        self.reason: str = self.report["reason"]
        self._wires: Dict[str, WirePlan] = {}

    def wire(self, name: str) -> WirePlan:
        """The wire called ``name`` (a ``KeyError`` names the job's wires otherwise)."""
        if name not in self._wires:
            summary = next((w for w in self.report["wires"] if w["name"] == name), None)
            if summary is None:
                raise KeyError(f"no wire {name!r} in the job (wires: {', '.join(self.job.names)})")
            self._wires[name] = WirePlan(self._value, name, summary)
        return self._wires[name]

    @property
    def wires(self) -> List[WirePlan]:
        """Every wire, in ``[[wires]]`` order."""
        return [self.wire(n) for n in self.job.names]

    @property
    def files(self) -> Files:  # type: ignore[override]
        """Every file of ``mudpen job``, byte for byte the CLI's; rendered on first use."""
        if self._files is None:
            self._files = dict(self._value.files())
        return self._files

    def write(self, out: PathLike) -> Path:
        """Writes the files of ``mudpen job --out DIR`` under ``out``, each atomically, with the
        CLI's own writer; returns ``out``."""
        self._value.write(Path(out))
        return Path(out)

    def to_pandas(self) -> Any:
        """One row per wire: ``job.json``'s per-wire fields without the separations (needs
        pandas)."""
        rows = [{k: v for k, v in w.items() if k != "separations"} for w in self.report["wires"]]
        return _pandas().DataFrame(rows)

    def __repr__(self) -> str:
        return f"<JobPlan: {self.reason}>"


# ------------------------------------------------------------------------------------------
# Ensembles
# ------------------------------------------------------------------------------------------


class EnsembleResult(_Files):
    """An ensemble (or one shard of it): the outputs of ``mudpen ensemble`` / ``merge``.

    Attributes:
        summary: ``summary.json`` (per outcome: mean, sd, quantiles; for a bore the success
            rates with Wilson 95 % intervals).
        manifest: ``ensemble.json`` (the run's settings and index range).
        samples: ``samples.csv`` as a dict of numpy arrays, one row per sample.
        report: the text the CLI prints.
        files: ``samples.csv``, ``summary.json``, ``ensemble.json``, byte for byte the CLI's.
    """

    def __init__(self, files: Files, report: str = ""):
        self.files = files
        self.report = report
        self.summary: Dict[str, Any] = json.loads(files["summary.json"])
        self.manifest: Dict[str, Any] = json.loads(files["ensemble.json"]) if "ensemble.json" in files else {}

    @property
    def samples(self) -> Dict[str, np.ndarray]:
        return read_columns(self.files["samples.csv"])

    def to_pandas(self) -> Any:
        """``samples.csv`` as a DataFrame (needs pandas)."""
        return _pandas().DataFrame(self.samples)

    def __repr__(self) -> str:
        return f"<EnsembleResult: {self.report.splitlines()[0] if self.report else ''}>"


def ensemble(
    scenario: PathLike,
    samples: int,
    *,
    seed: int = 1,
    threads: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    resume: bool = False,
    force: bool = False,
    out: Optional[PathLike] = None,
) -> EnsembleResult:
    """Monte Carlo over uncertain soil, exactly as ``mudpen ensemble``.

    Args:
        scenario: the ensemble TOML file (see docs/ensemble.md).
        samples: N, the size of the whole ensemble (all shards).
        seed: sample i draws from the stream of (seed, i) alone, so the rows do not depend on
            ``threads``, ``resume`` or sharding.
        threads: worker threads (default: one per core).
        shard: ``(K, N)``, 1-based: only the K-th contiguous slice of N (``--shard K/N``).
        resume: continue an interrupted run in ``out``: every sample that finished before the
            interruption (a ``KeyboardInterrupt``, or the process killed) is kept.
        force: start afresh in an ``out`` that holds samples of an earlier run, discarding
            them. Without ``resume`` or ``force`` such a folder is refused with a
            ``MudpenError`` carrying the CLI's message.
        out: output directory (default: a temporary one; the files stay in ``result.files``).
    """
    with _OutDir(out) as od:
        report = _mudpen._ensemble(Path(scenario), od, samples, seed, threads, shard, resume, force)
        return EnsembleResult(_read_dir(od), report)


def merge(shards: Iterable[Union[EnsembleResult, PathLike]], *, out: Optional[PathLike] = None) -> EnsembleResult:
    """Merges ``--shard K/N`` outputs (results or directories, any order) into the single
    run's outputs, byte for byte, exactly as ``mudpen merge``."""
    with tempfile.TemporaryDirectory(prefix="mudpen-") as tmp, _OutDir(out) as od:
        dirs = []
        for i, s in enumerate(shards):
            if isinstance(s, EnsembleResult):
                dirs.append(_write_files(s.files, Path(tmp) / f"shard-{i}"))
            else:
                dirs.append(Path(s))
        report = _mudpen._merge(dirs, od)
        return EnsembleResult(_read_dir(od), report)


def ensemble_shard(scenario: PathLike, samples: int, seed: int, k: int, n: int, threads: Optional[int] = None) -> Files:
    """One shard ``K/N`` of an ensemble, returned as its files (picklable: a Dask task)."""
    return ensemble(scenario, samples, seed=seed, threads=threads, shard=(k, n)).files


def ensemble_dask(
    client: Any,
    scenario: PathLike,
    samples: int,
    shards: int,
    *,
    seed: int = 1,
    threads: Optional[int] = None,
    out: Optional[PathLike] = None,
) -> EnsembleResult:
    """Runs an ensemble as ``shards`` tasks on a Dask cluster and merges them.

    Each task is one shard of the ``--shard K/N`` scheme (:func:`ensemble_shard`) and returns
    its files; the client merges them (:func:`merge`), which reproduces the single run byte for
    byte. ``client`` is a ``distributed.Client`` (a ``LocalCluster`` or any cluster); the
    workers need mudpen installed and ``scenario`` (with the files it names) at the same path.
    """
    futures = [
        client.submit(ensemble_shard, str(scenario), samples, seed, k, shards, threads, pure=False)
        for k in range(1, shards + 1)
    ]
    parts = [EnsembleResult(files) for files in client.gather(futures)]
    return merge(parts, out=out)


# ------------------------------------------------------------------------------------------
# Sensitivity and the paper
# ------------------------------------------------------------------------------------------


class SensitivityResult(_Files):
    """Normalised local sensitivities ∂ln y/∂ln p: the outputs of ``mudpen sensitivity``.

    Attributes:
        table: ``sensitivity.csv`` as arrays: ``parameter``, ``outcome`` (str), ``value`` and
            ``estimate_error`` (dimensionless, NaN where undefined), ``flag`` (str).
        report: ``sensitivity.json`` as a dict (method, base run, parameters, entries).
        files: every output file, byte for byte the CLI's.
    """

    def __init__(self, files: Files, text: str = ""):
        self.files = files
        self.text = text
        self.table: Dict[str, np.ndarray] = read_columns(files["sensitivity.csv"])
        self.report: Dict[str, Any] = json.loads(files["sensitivity.json"])

    def to_pandas(self) -> Any:
        """``sensitivity.csv`` as a DataFrame (needs pandas)."""
        return _pandas().DataFrame(self.table)


def sensitivity(
    scenario: Union[Scenario, PathLike], *, out: Optional[PathLike] = None, plots: bool = False
) -> SensitivityResult:
    """Sensitivities of a stage's outcomes, exactly as ``mudpen sensitivity``."""
    with tempfile.TemporaryDirectory(prefix="mudpen-") as tmp, _OutDir(out) as od:
        path = _materialize(scenario, Path(tmp), "scenario.toml")
        text = _mudpen._sensitivity(path, od, plots)
        return SensitivityResult(_read_dir(od), text)


class PaperResult(_Files):
    """The reproduction of the paper's Section IV: the outputs of ``mudpen paper``.

    Attributes:
        reproduction: ``reproduction.json`` as a dict: the constant set and one record per case
            and reported quantity (model value, paper value or None, relative error).
        records: ``reproduction["records"]``.
        text: what the CLI prints.
        files: every output file (per-case CSV/JSON, figures, report.html), the CLI's bytes.
    """

    def __init__(self, files: Files, text: str = ""):
        self.files = files
        self.text = text
        self.reproduction: Dict[str, Any] = json.loads(files["reproduction.json"])

    @property
    def records(self) -> List[Dict[str, Any]]:
        return list(self.reproduction.get("records", []))

    def to_pandas(self) -> Any:
        """The records as a DataFrame (needs pandas)."""
        return _pandas().DataFrame(self.records)


def paper(*, constants: Optional[PathLike] = None, out: Optional[PathLike] = None) -> PaperResult:
    """Reproduces the paper's Section IV (studies A-F), exactly as ``mudpen paper``.

    ``constants`` is a constants file (default: the shipped calibrated set).
    """
    with _OutDir(out) as od:
        text = _mudpen._paper(od, None if constants is None else Path(constants))
        return PaperResult(_read_dir(od), text)


# ------------------------------------------------------------------------------------------
# The posterior of the constants (in _posterior: no xarray or arviz at import)
# ------------------------------------------------------------------------------------------

from ._posterior import PosteriorResult, load_posterior, posterior  # noqa: E402
