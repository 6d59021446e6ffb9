"""Type stubs of the extension module ``mudpen._mudpen`` (use the ``mudpen`` package)."""

import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

_Path = Union[str, "os.PathLike[str]"]

__version__: str

class MudpenError(Exception):
    """A command failed for a reason other than its input (e.g. a solver failure)."""

class ScenarioInputError(ValueError):
    """A scenario, wreck, ensemble or constants file was rejected.

    ``str(err)`` is the CLI's message (what ``mudpen`` prints after ``error: ``).
    """

    key_path: str
    """Dotted key path in scenario spelling, e.g. ``seabed.layers[1].soil.friction_angle_deg``
    (``''`` for a TOML syntax error)."""
    value: Optional[str]
    """The offending value as written, where there is one."""
    nested_key_path: Optional[str]
    """For an included file's error: the key path inside that file."""
    line_column: Optional[Tuple[int, int]]
    """For a TOML syntax error: the 1-based (line, column)."""

class TomlSyntaxError(ScenarioInputError): ...
class UnknownKeyError(ScenarioInputError): ...
class MissingKeyError(ScenarioInputError): ...
class InvalidValueError(ScenarioInputError): ...
class OutOfRangeError(ScenarioInputError): ...
class UnknownSoilError(ScenarioInputError): ...
class ConflictError(ScenarioInputError): ...
class IncludedFileError(ScenarioInputError): ...

class ScheduleInputError(ValueError):
    """A schedule CSV was rejected."""

    row: Optional[int]
    """1-based data row of a field error (the header is not counted)."""
    column: Optional[str]
    """The column of a field error, or the unknown column."""

class Scenario:
    """One steering stage, parsed and validated exactly as ``mudpen run`` does.

    Units as in docs/scenario.md: newtons, metres, seconds, degrees.
    """

    @staticmethod
    def from_toml(path: _Path) -> "Scenario":
        """Reads a scenario TOML file (``[constants] file`` resolves relative to it)."""
    @staticmethod
    def from_toml_str(text: str, base_dir: Optional[_Path] = None) -> "Scenario":
        """Parses scenario TOML text; ``base_dir`` resolves a ``[constants] file``."""
    @staticmethod
    def from_dict(d: Dict[str, Any], base_dir: Optional[_Path] = None) -> "Scenario":
        """Builds a scenario from a dict shaped like the TOML file."""
    def to_dict(self) -> Dict[str, Any]:
        """The scenario as written, as a new dict (absent keys stay absent)."""
    def to_toml(self) -> str:
        """The scenario's TOML text."""
    @property
    def title(self) -> Optional[str]:
        """The ``title`` key, or None."""
    @property
    def path(self) -> Optional[Path]:
        """The file it was read from, or None."""
    @property
    def base_dir(self) -> Optional[Path]:
        """The directory a ``[constants] file`` resolves against, or None."""
    def _relocatable_toml(self) -> str: ...

class Wreck:
    """A wreck crossing, parsed and validated exactly as ``mudpen plan`` does.

    Units as in docs/wreck.md: metres (TVD positive down), degrees, newtons.
    """

    @staticmethod
    def from_toml(path: _Path) -> "Wreck":
        """Reads a wreck TOML file."""
    @staticmethod
    def from_toml_str(text: str, base_dir: Optional[_Path] = None) -> "Wreck":
        """Parses wreck TOML text."""
    @staticmethod
    def from_dict(d: Dict[str, Any], base_dir: Optional[_Path] = None) -> "Wreck":
        """Builds a wreck from a dict shaped like the TOML file."""
    def to_dict(self) -> Dict[str, Any]:
        """The wreck file as written, as a new dict."""
    def to_toml(self) -> str:
        """The wreck's TOML text."""
    @property
    def title(self) -> Optional[str]: ...
    @property
    def path(self) -> Optional[Path]: ...
    @property
    def base_dir(self) -> Optional[Path]: ...
    def _relocatable_toml(self) -> str: ...

class StageRun:
    """One simulated stage, kept in Rust (use :func:`mudpen.run_stage`)."""

    def trajectory_columns(self) -> List[Tuple[str, str, Any]]: ...
    def summary_json(self) -> bytes: ...
    def events_csv(self) -> bytes: ...
    def files(self, plots: bool = False) -> List[Tuple[str, bytes]]: ...

def _run_stage(scenario: Scenario) -> StageRun: ...
class Bore:
    def report(self) -> Dict[str, Any]: ...
    def columns(self, table: str) -> List[Tuple[str, str, Any]]: ...
    def files(self, plots: bool) -> List[Tuple[str, bytes]]: ...
    def write(self, out: _Path, plots: bool) -> None: ...

def _plan_wreck(wreck: Wreck) -> Bore: ...
def _bore_wreck(wreck: Wreck, schedule: str, name: str) -> Bore: ...
class LoadedJob:
    """A job file, read and validated exactly as ``mudpen job`` does (use :class:`mudpen.Job`)."""

    @property
    def names(self) -> List[str]: ...
    @property
    def order(self) -> List[str]: ...
    @property
    def separation_m(self) -> float: ...
    @property
    def min_separation_factor(self) -> Optional[float]: ...
    @property
    def title(self) -> Optional[str]: ...
    @property
    def path(self) -> Path: ...
    def plan(self, threads: Optional[int] = None) -> "PlannedJob": ...

class PlannedJob:
    """A planned job, kept in Rust (use :meth:`mudpen.Job.plan`)."""

    def report(self) -> Dict[str, Any]: ...
    def wire_report(self, name: str) -> Dict[str, Any]: ...
    def wire_columns(self, name: str, table: str) -> List[Tuple[str, str, Any]]: ...
    def files(self) -> List[Tuple[str, bytes]]: ...
    def write(self, out: _Path) -> None: ...

def _load_job(path: _Path) -> LoadedJob: ...
def _ensemble(
    scenario: _Path,
    out: _Path,
    samples: int,
    seed: int,
    threads: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    resume: bool = False,
    force: bool = False,
) -> str: ...
def _merge(inputs: List[_Path], out: _Path) -> str: ...
def _posterior(config: _Path, out: _Path, seed: Optional[int] = None, threads: Optional[int] = None) -> str: ...
def _posterior_log_likelihood(
    config: _Path, draws: bytes, n_draws: int, threads: Optional[int] = None
) -> Tuple[List[str], List[Tuple[str, str, str, str, float]], bytes]: ...
def _sensitivity(scenario: _Path, out: _Path, plots: bool) -> str: ...
def _paper(out: _Path, constants: Optional[_Path] = None) -> str: ...
def _csv_columns(data: bytes) -> List[Tuple[str, str, Any]]: ...
def _time_rust_run_stage(scenario: Scenario, repeats: int, render: bool) -> List[float]: ...
