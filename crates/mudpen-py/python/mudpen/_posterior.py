"""The posterior of the model constants (``mudpen posterior``) and its ArviZ route.

Kept apart from ``__init__`` so that ``import mudpen`` imports neither xarray nor arviz: both
are imported on first use by :meth:`PosteriorResult.to_inference_data` and
:meth:`PosteriorResult.to_netcdf`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

from . import _mudpen

PathLike = Union[str, "os.PathLike[str]"]

#: The bookkeeping columns of ``chain.csv`` / ``posterior.csv``; every other column is a
#: sampled coordinate.
BOOK_COLUMNS = ("iteration", "walker", "log_posterior")
#: The name of the published numbers in ``observed_data`` and ``log_likelihood``.
OBSERVED = "published"

_ARVIZ_HINT = "pip install 'mudpen[arviz]'"


def _require(module: str, what: str, hint: str) -> Any:
    try:
        return __import__(module)
    except ImportError as e:
        raise ImportError(f"{what} needs {module}, which is not installed: {hint}") from e


class PosteriorResult:
    """A posterior run of ``mudpen posterior``, read from its folder.

    Walkers are chains and the post-burn-in iterations are draws, in the file's thinning
    (every iteration in ``chain.csv``).

    Attributes:
        path: the file the draws were read from (``chain.csv``, or a ``posterior.csv``).
        config: the posterior config file the log-likelihood is evaluated with, or None.
        manifest: ``posterior.json`` as a dict (settings, acceptance, diagnostics per
            coordinate), or ``{}`` where the run has none (the shipped sample).
        report: the text the CLI prints (``mudpen.posterior`` only, else ``""``).
        names: the sampled coordinates, units in their names (``k3_n_m``, ``mass_kg``,
            ``group_abc.k3_n_m``, ``model_error_rel``).
        walkers: the walker of each chain, shape ``(chain,)``.
        iterations: the iteration of each draw, shape ``(draw,)`` (0-based, burn-in included).
        thin: iterations between successive draws.
        draws: each coordinate as an array of shape ``(chain, draw)``.
        log_posterior: shape ``(chain, draw)``, up to a constant (the prior is flat in the unit
            cube of the bounds, so it is the log-likelihood without its ½ ln 2π terms).
    """

    def __init__(
        self,
        path: Path,
        *,
        config: Optional[Path] = None,
        manifest: Optional[Dict[str, Any]] = None,
        report: str = "",
    ):
        from . import read_columns

        self.path = path
        self.config = config
        self.manifest: Dict[str, Any] = manifest or {}
        self.report = report
        cols = read_columns(path.read_bytes())
        missing = [c for c in BOOK_COLUMNS if c not in cols]
        if missing:
            raise ValueError(f"{path}: no column {', '.join(missing)}: not a mudpen posterior sample")
        self.names: List[str] = [c for c in cols if c not in BOOK_COLUMNS]
        it, wk = cols["iteration"], cols["walker"]
        iters, walkers = np.unique(it), np.unique(wk)
        shape = (len(walkers), len(iters))
        ti, wi = np.searchsorted(iters, it), np.searchsorted(walkers, wk)
        seen = np.zeros(shape, dtype=np.int64)
        np.add.at(seen, (wi, ti), 1)
        if not (seen == 1).all():
            raise ValueError(
                f"{path}: the rows are not one per (walker, iteration) of {len(walkers)} walkers x "
                f"{len(iters)} iterations (a posterior.csv whose sets are spread over the walkers); "
                "read the run's chain.csv instead"
            )
        steps = np.unique(np.diff(iters))
        if len(steps) > 1:
            raise ValueError(f"{path}: iterations not evenly spaced (steps {steps.tolist()})")
        self.walkers: np.ndarray = walkers
        self.iterations: np.ndarray = iters
        self.thin: int = int(steps[0]) if len(steps) else 1

        def grid(v: np.ndarray) -> np.ndarray:
            out = np.empty(shape, dtype=np.float64)
            out[wi, ti] = v
            return out

        self.draws: Dict[str, np.ndarray] = {n: grid(cols[n]) for n in self.names}
        self.log_posterior: np.ndarray = grid(cols["log_posterior"])
        self._pointwise: Optional[Tuple[List[Dict[str, Any]], np.ndarray]] = None
        self._observed: Optional[List[Dict[str, Any]]] = None

    @property
    def shape(self) -> Tuple[int, int]:
        """``(chains, draws)``."""
        return self.log_posterior.shape  # type: ignore[return-value]

    def _evaluate(self, draws: Optional[np.ndarray], threads: Optional[int]) -> Tuple[List[str], List[Dict[str, Any]], np.ndarray]:
        """The config's sampled coordinates, its fitted numbers and their log-densities at the
        draws (a matrix with one column per sampled coordinate; None: no draws)."""
        if self.config is None:
            raise ValueError(
                f"{self.path}: no posterior config to evaluate the likelihood with; pass "
                "load_posterior(..., config='posterior.toml')"
            )
        flat = np.ascontiguousarray(np.empty((0, 0)) if draws is None else draws, dtype="<f8")
        names, numbers, payload = _mudpen._posterior_log_likelihood(
            Path(self.config), flat.tobytes(), flat.shape[0], threads
        )
        # The files always hold model_error_rel; a config with a fixed σ does not sample it.
        if list(names) != [n for n in self.names if n in names or n != "model_error_rel"]:
            raise ValueError(
                f"{self.config} samples {', '.join(names)}, but {self.path} holds "
                f"{', '.join(self.names)}: not this run's config"
            )
        records = [
            {"record": f"{s}:{c}:{q}", "study": s, "case": c, "quantity": q, "unit": u, "paper": p}
            for s, c, q, u, p in numbers
        ]
        ll = np.frombuffer(payload, dtype="<f8").reshape(flat.shape[0], len(records))
        self._observed = records
        return list(names), records, ll

    @property
    def observed(self) -> List[Dict[str, Any]]:
        """The fitted published numbers (``data/paper-iv.json``, as the config selects them),
        in the likelihood's order: ``record`` (``"D:F=3000N:x_final_m"``), ``study``,
        ``case``, ``quantity``, ``unit``, ``paper``."""
        if self._observed is None:
            self._observed = self._evaluate(None, None)[1]
        return self._observed

    def log_likelihood(self, threads: Optional[int] = None) -> np.ndarray:
        """ln N(p_i | m_i(θ), (σ p_i)² + δ_i²/12) of every fitted published number i at every
        draw, shape ``(chain, draw, record)`` (records as :attr:`observed`).

        The sampler keeps no model values, so every draw is simulated again (every fitted case,
        in the Rust core, on ``threads`` threads, default one per core): about 1.4 ms a draw
        for the shipped config in a debug build, 0.6 s for the shipped sample's 400 draws,
        about as long as the sampler took per iteration and walker. Computed once, then kept.
        Σ_i of a draw plus n ln(2π)/2 is its ``log_posterior``.
        """
        if self._pointwise is None:
            c, n = self.shape
            names = self._evaluate(None, None)[0]
            flat = np.stack([self.draws[k] for k in names], axis=-1).reshape(c * n, len(names))
            _, records, ll = self._evaluate(flat, threads)
            self._pointwise = (records, ll.reshape(c, n, len(records)))
        return self._pointwise[1]

    def attrs(self) -> Dict[str, Any]:
        """The run's attributes, as netCDF can store them (str, int, float): mudpen version,
        seed, the config (as TOML text, or as written in ``posterior.json``), sampler settings
        and overall acceptance where recorded, the source file and its thinning."""
        m = self.manifest
        a: Dict[str, Any] = {
            "inference_library": "mudpen",
            "inference_library_version": _mudpen.__version__,
            "source_file": str(self.path),
            "thin": self.thin,
        }
        if self.config is not None:
            a["config_file"] = str(self.config)
            try:
                a["config_toml"] = Path(self.config).read_text(encoding="utf-8")
            except OSError:
                pass
        if "config" in m:
            a["config"] = json.dumps(m["config"], sort_keys=True)
        elif "config_toml" in a:
            m = {**_settings_of(a["config_toml"]), **m}
        keys = ["seed", "walkers", "iterations", "burn_in", "pilot", "pilot_dispersion", "coordinates",
                "de_fraction", "sets", "acceptance", "pilot_acceptance", "evaluations", "fitted_records"]
        for k in keys:
            v = m.get(k)
            if isinstance(v, bool):
                v = int(v)
            if isinstance(v, (int, float, str)):
                a[k] = v
        if "error_model" in m:
            a["error_model"] = json.dumps(m["error_model"], sort_keys=True)
        return a

    def _datasets(self, log_likelihood: bool, threads: Optional[int]) -> Dict[str, Any]:
        xr = _require("xarray", "PosteriorResult.to_inference_data/to_netcdf", _ARVIZ_HINT)
        c, n = self.shape
        coords = {"chain": np.arange(c), "draw": np.arange(n)}
        attrs = self.attrs()

        def ds(data: Dict[str, Any], extra: Optional[Dict[str, Any]] = None) -> Any:
            return xr.Dataset(data, coords={**coords, **(extra or {})}, attrs=attrs)

        sample_coords = {"walker": ("chain", self.walkers), "iteration": ("draw", self.iterations)}
        groups = {
            "posterior": ds({k: (("chain", "draw"), v) for k, v in self.draws.items()}, sample_coords),
            "sample_stats": ds({"lp": (("chain", "draw"), self.log_posterior)}, sample_coords),
        }
        obs = self.observed if self.config is not None else None
        if obs is not None:
            record = [r["record"] for r in obs]
            rc = {
                "record": record,
                "unit": ("record", [r["unit"] for r in obs]),
                "study": ("record", [r["study"] for r in obs]),
            }
            groups["observed_data"] = xr.Dataset(
                {OBSERVED: (("record",), np.array([r["paper"] for r in obs]))}, coords=rc, attrs=attrs
            )
            if log_likelihood:
                groups["log_likelihood"] = ds(
                    {OBSERVED: (("chain", "draw", "record"), self.log_likelihood(threads))},
                    {"record": record},
                )
        return groups

    def to_inference_data(self, *, log_likelihood: bool = True, threads: Optional[int] = None) -> Any:
        """The run as ArviZ data: an ``arviz.InferenceData`` (arviz < 1), or an
        ``xarray.DataTree`` with the same groups (arviz >= 1, whose functions take it).

        Groups: ``posterior`` (one variable per coordinate, dims ``(chain, draw)``, with the
        walker and iteration as coordinates), ``sample_stats`` (``lp``, the log-posterior),
        ``observed_data`` (``published``: the fitted numbers, dim ``record`` = their ids), and
        with ``log_likelihood=True`` ``log_likelihood`` (``published``, dims ``(chain, draw,
        record)``; see :meth:`log_likelihood` for its cost). Without a config (a sample file
        read alone) the last two are absent. Every group carries :meth:`attrs`.

        Needs the ``arviz`` extra: ``pip install 'mudpen[arviz]'``.
        """
        az = _require("arviz", "PosteriorResult.to_inference_data()", _ARVIZ_HINT)
        groups = self._datasets(log_likelihood, threads)
        if int(az.__version__.split(".")[0]) >= 1:
            return self._tree(groups)
        return az.InferenceData(**groups)

    @staticmethod
    def _tree(groups: Dict[str, Any]) -> Any:
        xr = _require("xarray", "a DataTree", _ARVIZ_HINT)
        if not hasattr(xr, "DataTree"):
            raise ImportError("to_netcdf() needs xarray >= 2024.10 (xarray.DataTree): pip install -U xarray")
        return xr.DataTree.from_dict({f"/{k}": v for k, v in groups.items()})

    def to_netcdf(self, path: PathLike, *, log_likelihood: bool = True, threads: Optional[int] = None) -> Path:
        """Writes the groups of :meth:`to_inference_data` to a netCDF-4 file, one netCDF group
        each (the layout ``arviz.from_netcdf`` reads, arviz 0.x and 1.x); returns the path.

        Needs xarray >= 2024.10 and a netCDF engine (``netCDF4`` or ``h5netcdf``); not arviz.
        """
        tree = self._tree(self._datasets(log_likelihood, threads))
        out = Path(path)
        tree.to_netcdf(out)
        return out

    def to_pandas(self) -> Any:
        """The draws as a DataFrame, one row per (walker, iteration): ``walker``,
        ``iteration``, ``log_posterior`` and the coordinates (needs pandas)."""
        from . import _pandas

        pd = _pandas()
        c, n = self.shape
        data = {
            "walker": np.repeat(self.walkers, n),
            "iteration": np.tile(self.iterations, c),
            "log_posterior": self.log_posterior.ravel(),
        }
        data.update({k: v.ravel() for k, v in self.draws.items()})
        return pd.DataFrame(data)

    def __repr__(self) -> str:
        c, n = self.shape
        return (
            f"<PosteriorResult: {c} walkers x {n} draws (thin {self.thin}) of "
            f"{', '.join(self.names)} from {self.path}>"
        )


def _settings_of(text: str) -> Dict[str, Any]:
    """The seed and the ``[sampler]`` keys written in a config (Python >= 3.11, which reads
    TOML; else none): the attributes of a sample that has no ``posterior.json``."""
    try:
        import tomllib
    except ImportError:  # pragma: no cover - Python < 3.11
        return {}
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}
    out = {k: v for k, v in doc.get("sampler", {}).items()}
    if "seed" in doc:
        out["seed"] = doc["seed"]
    return out


def _config_of(manifest: Dict[str, Any], folder: Path) -> Optional[Path]:
    """The config of a run folder: ``posterior.json``'s ``config_file`` as written (relative to
    the working directory, as the CLI read it), else a ``posterior.toml`` in the folder."""
    given = manifest.get("config_file")
    if given and Path(given).is_file():
        return Path(given).resolve()
    beside = folder / "posterior.toml"
    return beside.resolve() if beside.is_file() else None


def load_posterior(path: PathLike, *, config: Optional[PathLike] = None) -> PosteriorResult:
    """Reads a posterior run.

    Args:
        path: a folder written by ``mudpen posterior`` (its ``chain.csv``: every walker at
            every post-burn-in iteration, with ``posterior.json``), or a sample file: a
            ``posterior.csv``, or a folder holding one but no ``chain.csv``. The shipped sample
            ``data/posterior.csv`` is one walker (walker 0) at every 105th iteration of the
            42 000 post-burn-in iterations of ``data/posterior.toml``: 1 chain x 400 draws.
            Its run's diagnostics are in docs/calibration.md, not in a file.
        config: the posterior config the log-likelihood is evaluated with. Default:
            ``posterior.json``'s ``config_file`` (relative paths as the CLI was given them,
            from the working directory), else a ``posterior.toml`` beside the sample (so
            ``data/posterior.toml`` for the shipped sample).
    """
    p = Path(path)
    folder = p if p.is_dir() else p.parent
    if p.is_dir():
        sample = p / "chain.csv"
        if not sample.is_file():
            sample = p / "posterior.csv"
        if not sample.is_file():
            raise FileNotFoundError(f"{p}: neither chain.csv nor posterior.csv (not a mudpen posterior folder)")
    else:
        sample = p
    manifest_path = folder / "posterior.json"
    manifest = json.loads(manifest_path.read_text(encoding="utf-8")) if manifest_path.is_file() else {}
    cfg = Path(config).resolve() if config is not None else _config_of(manifest, folder)
    return PosteriorResult(sample, config=cfg, manifest=manifest)


def posterior(
    config: PathLike,
    *,
    out: PathLike,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
) -> PosteriorResult:
    """Samples the posterior of the constants, exactly as ``mudpen posterior CONFIG --out OUT``
    (the same library call; the same files, byte for byte, but for the wall time and thread
    count in ``posterior.json``), and reads the run back (:func:`load_posterior`).

    Args:
        config: the posterior config (see docs/calibration.md, "The posterior").
        out: the output folder (``chain.csv``, ``posterior.csv``, ``posterior.json``,
            ``bands.csv``, ``identifiability.csv``, ``correlations.csv``). Required: a shipped
            config runs for minutes, and its files are the result.
        seed: overrides the config's seed.
        threads: worker threads (default one per core); the chain does not depend on it.

    The GIL is released; ``Ctrl-C`` stops the sampler and raises ``KeyboardInterrupt``
    (nothing is written).
    """
    od = Path(out)
    report = _mudpen._posterior(Path(config), od, seed, threads)
    run = load_posterior(od, config=config)
    run.report = report
    return run
