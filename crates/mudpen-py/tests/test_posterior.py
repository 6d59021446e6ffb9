"""The posterior through Python: ``mudpen.posterior`` writes the CLI's files, ``load_posterior``
reads a run and the shipped sample, and ``to_inference_data`` / ``to_netcdf`` give ArviZ the
chains, the log-likelihood of every published number and the data, with diagnostics that agree
with ``posterior.json``.

The sampler runs are tiny (study D's 18 numbers, k3, the mass and σ, 8 walkers): seconds in a
debug build. The ArviZ tests skip, with the reason, where arviz or xarray is not installed.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import mudpen
from conftest import ROOT, read_dir

BOUNDS = {"k3_n_m": (10000.0, 60000.0), "mass_kg": (20.0, 80.0), "model_error_rel": (0.01, 0.3)}

CALIBRATION = f"""
start = "{ROOT / 'data' / 'calibration-start.toml'}"
studies = ["D"]
[optimizer]
method = "nelder-mead"
[[parameter]]
key = "k3_n_m"
min = {BOUNDS['k3_n_m'][0]}
max = {BOUNDS['k3_n_m'][1]}
scale = "log"
[[parameter]]
key = "mass_kg"
min = {BOUNDS['mass_kg'][0]}
max = {BOUNDS['mass_kg'][1]}
scale = "log"
"""


def posterior_toml(iterations: int, burn_in: int) -> str:
    return f"""
calibration = "calibration.toml"
init = "{ROOT / 'data' / 'calibration-start.toml'}"
seed = 3
[sampler]
walkers = 8
iterations = {iterations}
burn_in = {burn_in}
sets = 40
de_fraction = 1.0
[error]
model_error_min = {BOUNDS['model_error_rel'][0]}
model_error_max = {BOUNDS['model_error_rel'][1]}
"""


def _config(folder: Path, iterations: int, burn_in: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "calibration.toml").write_text(CALIBRATION, encoding="utf-8")
    path = folder / "posterior.toml"
    path.write_text(posterior_toml(iterations, burn_in), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 300-iteration config (200 after burn-in): about a second."""
    return _config(tmp_path_factory.mktemp("short"), 300, 100)


@pytest.fixture(scope="module")
def long_run(tmp_path_factory: pytest.TempPathFactory) -> mudpen.PosteriorResult:
    """A 2000-iteration run (1000 after burn-in, split R-hat <= 1.02): a few seconds."""
    d = tmp_path_factory.mktemp("long")
    return mudpen.posterior(_config(d, 2000, 1000), out=d / "run", threads=2)


def _arviz():
    az = pytest.importorskip("arviz", reason="arviz not installed (pip install 'mudpen[arviz]')")
    return az


def test_posterior_equals_the_cli(cli, short: Path, tmp_path: Path) -> None:
    cli("posterior", short, "--out", tmp_path / "cli", "--no-progress")
    run = mudpen.posterior(short, out=tmp_path / "py", threads=1)
    py, ref = read_dir(tmp_path / "py"), read_dir(tmp_path / "cli")
    assert sorted(py) == sorted(ref)
    for name in py:
        if name != "posterior.json":
            assert py[name] == ref[name], name
    # posterior.json: the same but for the wall time and the pool size.
    a, b = json.loads(py["posterior.json"]), json.loads(ref["posterior.json"])
    for k in ("elapsed_s", "threads"):
        a.pop(k), b.pop(k)
    assert a == b
    assert run.report.startswith("posterior (seed 3): acceptance")
    assert run.shape == (8, 200) and run.thin == 1
    assert list(run.walkers) == list(range(8))
    assert list(run.iterations) == list(range(100, 300))
    assert run.names == ["k3_n_m", "mass_kg", "model_error_rel"]
    # The seed override is the CLI's.
    other = mudpen.posterior(short, out=tmp_path / "seed", seed=4, threads=2)
    assert other.manifest["seed"] == 4
    assert (tmp_path / "seed" / "chain.csv").read_bytes() != ref["chain.csv"]


def test_the_shipped_sample_is_one_walker_thinned(tmp_path: Path) -> None:
    """data/posterior.csv: walker 0 of data/posterior.toml, every 105th of the 42 000
    post-burn-in iterations (32 walkers x 42 000 draws / 400 sets = 3360 = 105 x 32)."""
    for path in ("data/posterior.csv", "data"):
        r = mudpen.load_posterior(path)
        assert r.shape == (1, 400)
        assert r.thin == 105 and r.iterations[0] == 10000 and r.iterations[-1] == 10000 + 399 * 105
        assert list(r.walkers) == [0]
        assert r.config == ROOT / "data" / "posterior.toml"
        assert r.manifest == {}
    assert r.names[-1] == "model_error_rel" and "group_abc.k3_n_m" in r.names
    # A posterior.csv whose sets are spread over the walkers is not a grid: refused.
    rows = (ROOT / "data" / "posterior.csv").read_text().splitlines()
    bad = tmp_path / "posterior.csv"
    bad.write_text("\n".join([rows[0], rows[1], rows[2].replace(",0,", ",1,", 1)]) + "\n")
    with pytest.raises(ValueError, match="chain.csv"):
        mudpen.load_posterior(bad)


def test_the_log_likelihood_sums_to_the_log_posterior() -> None:
    """Every draw simulated again gives the terms it was accepted with: Σ ln N + n ln(2π)/2 is
    the chain's log_posterior (flat prior in the unit cube). data/posterior.csv was drawn
    with the engine that simulates it here, and the simulations are deterministic, so the
    sum is checked to 1e-9 (a term left out or counted twice is of order 1)."""
    r = mudpen.load_posterior("data/posterior.csv")
    ll = r.log_likelihood(threads=2)
    obs = r.observed
    assert ll.shape == (1, 400, len(obs)) and len(obs) == 32
    assert obs[0]["record"] == "A:baseline:p1_max_n" and obs[0]["paper"] == 1412.0
    assert "A:baseline:p1_initial_n" not in {o["record"] for o in obs}  # excluded in calibration.toml
    total = ll.sum(axis=-1) + len(obs) * 0.5 * math.log(2 * math.pi)
    np.testing.assert_allclose(total, r.log_posterior, rtol=0, atol=1e-9)


def test_a_fixed_model_error_is_a_column_but_not_a_coordinate(tmp_path: Path) -> None:
    """With σ fixed the files still hold model_error_rel (constant); the likelihood is
    evaluated over the two sampled constants alone."""
    config = _config(tmp_path, 30, 10)
    text = config.read_text().split("[error]")[0] + "[error]\nmodel_error = 0.05\n"
    config.write_text(text)
    run = mudpen.posterior(config, out=tmp_path / "run", threads=1)
    assert run.names == ["k3_n_m", "mass_kg", "model_error_rel"]
    assert (run.draws["model_error_rel"] == 0.05).all()
    ll = run.log_likelihood()
    assert ll.shape == (8, 20, 18)
    total = ll.sum(axis=-1) + 18 * 0.5 * math.log(2 * math.pi)
    np.testing.assert_allclose(total, run.log_posterior, rtol=0, atol=1e-9)


def test_import_mudpen_imports_neither_arviz_nor_xarray() -> None:
    code = "import sys, mudpen; assert not {'arviz', 'xarray'} & set(sys.modules), sorted(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_without_arviz_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "arviz", None)  # import arviz now raises ImportError
    r = mudpen.load_posterior("data/posterior.csv")
    with pytest.raises(ImportError, match=r"mudpen\[arviz\]"):
        r.to_inference_data()


def test_inference_data_groups_and_dims() -> None:
    _arviz()
    r = mudpen.load_posterior("data")
    idata = r.to_inference_data()
    for g in ("posterior", "sample_stats", "log_likelihood", "observed_data"):
        assert g in idata.groups() if hasattr(idata, "groups") else g in idata.children, g
    post = idata["posterior"]
    assert dict(post.sizes) == {"chain": 1, "draw": 400}
    assert list(post.data_vars) == r.names
    assert post["iteration"].values[1] == 10105
    assert idata["sample_stats"]["lp"].shape == (1, 400)
    assert idata["log_likelihood"]["published"].dims == ("chain", "draw", "record")
    paper = {
        f"{x['study']}:{x['case']}:{x['quantity']}": x["paper"]
        for x in json.loads((ROOT / "data" / "paper-iv.json").read_text())["records"]
    }
    observed = idata["observed_data"]["published"]
    assert {k: paper[k] for k in observed["record"].values} == dict(zip(observed["record"].values, observed.values))
    assert post.attrs["inference_library_version"] == mudpen.__version__
    assert "walkers = 32" in post.attrs["config_toml"]
    if sys.version_info >= (3, 11):  # read from the config's TOML (no posterior.json)
        assert (post.attrs["seed"], post.attrs["walkers"], post.attrs["burn_in"]) == (1, 32, 10000)


def _unit(name: str, v: np.ndarray) -> np.ndarray:
    """The sampler's unit-cube coordinate of a log-scale value: the diagnostics of
    posterior.json are computed there."""
    lo, hi = BOUNDS[name]
    return (np.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo))


def test_arviz_diagnostics_agree_with_posterior_json(long_run: mudpen.PosteriorResult) -> None:
    """az.summary's R-hat and ESS against posterior.json's, for each coordinate.

    - Bulk and tail ESS. posterior.json's ``bulk_ess`` and ``tail_ess`` are ArviZ's
      ``ess(method="bulk")`` and ``ess(method="tail")``: the same estimator, to 1e-6.

    - R-hat. az.summary's ``r_hat`` is the rank-normalised split R-hat (Vehtari et al. 2021),
      the one posterior.json gives as ``rank_split_rhat``. Computed in the sampler's unit-cube
      coordinates, the two are the same estimator: the ranks (ties averaged) and the split are
      the same, Φ⁻¹ differs by Acklam's approximation (relative error < 1.2e-9), so they agree
      to 1e-7. On the physical values (what az.summary sees) the bulk part is unchanged (ranks
      are invariant under the monotone log map) but the tail part folds about the median in
      another parametrisation: 1.1e-4 at most here, and within 2e-3. Classic split R-hat on the
      unit coordinates is the same formula on the same numbers: 1e-9.
    - ESS. posterior.json's is W n / τ with τ from the walker-averaged autocorrelation and
      Sokal's window (emcee); ArviZ's ``ess_bulk`` ranks the draws and sums the combined
      autocorrelation by Geyer's initial monotone sequence. Two estimators of one quantity: on
      this run, with about 70 τ per walker, their ratio is 0.84-1.03. The estimate of τ from
      8 walkers of 70 τ each has a relative sd near 0.2 (Sokal: √(2(2M+1)/N), M ≈ 5τ, over 8
      walkers), so a factor of 1.5 either way is 2-3 sd: wider would not catch a unit error
      (a draw counted per walker instead of per chain is a factor of 8).
    """
    az = _arviz()
    idata = long_run.to_inference_data(log_likelihood=False)
    summary = az.summary(idata, kind="diagnostics")
    post = idata["posterior"]
    for d in long_run.manifest["diagnostics"]:
        name = d["name"]
        u = _unit(name, post[name].values)
        assert az.rhat(u, method="rank") == pytest.approx(d["rank_split_rhat"], rel=1e-7), name
        assert az.rhat(u, method="split") == pytest.approx(d["split_rhat"], rel=1e-9), name
        r_hat = summary.loc[name, "r_hat"]  # rounded to 2 decimals by az.summary
        assert abs(r_hat - d["rank_split_rhat"]) <= 0.005 + 2e-3, name
        exact = float(az.rhat(post[name].values, method="rank"))
        assert exact == pytest.approx(d["rank_split_rhat"], rel=2e-3), name
        # bulk_ess and tail_ess are ArviZ's estimators (Vehtari et al. 2021) on the same
        # draws: the same ranks, split and Geyer sums; the FFTs differ by rounding only.
        assert float(az.ess(u, method="bulk")) == pytest.approx(d["bulk_ess"], rel=1e-6), name
        assert float(az.ess(u, method="tail")) == pytest.approx(d["tail_ess"], rel=1e-6), name
        ratio = summary.loc[name, "ess_bulk"] / d["ess"]
        assert 1 / 1.5 < ratio < 1.5, f"{name}: ess_bulk {summary.loc[name, 'ess_bulk']} vs {d['ess']}"


def test_loo_and_the_trace_plot_run(long_run: mudpen.PosteriorResult, tmp_path: Path) -> None:
    az = _arviz()
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idata = long_run.to_inference_data()
    axes = az.plot_trace(idata)
    assert np.asarray(axes).shape == (3, 2)
    plt.gcf().savefig(tmp_path / "trace.png")
    assert (tmp_path / "trace.png").stat().st_size > 0
    plt.close("all")
    loo = az.loo(idata, var_name="published")
    assert loo.n_data_points == 18 and loo.n_samples == 8 * 1000


def test_to_netcdf_round_trips(long_run: mudpen.PosteriorResult, tmp_path: Path) -> None:
    xr = pytest.importorskip("xarray", reason="xarray not installed (pip install 'mudpen[arviz]')")
    if not hasattr(xr, "DataTree"):
        pytest.skip("xarray < 2024.10 has no DataTree")
    pytest.importorskip("netCDF4", reason="no netCDF engine (pip install netCDF4)")
    path = long_run.to_netcdf(tmp_path / "run.nc")
    tree = xr.open_datatree(path)
    post = tree["posterior"].to_dataset()
    for name in long_run.names:
        np.testing.assert_array_equal(post[name].values, long_run.draws[name])
    np.testing.assert_array_equal(tree["log_likelihood"]["published"].values, long_run.log_likelihood())
    assert list(tree["observed_data"]["record"].values) == [o["record"] for o in long_run.observed]
    assert post.attrs["seed"] == 3 and post.attrs["walkers"] == 8
    az = _arviz()
    back = az.from_netcdf(path)
    np.testing.assert_array_equal(back["sample_stats"]["lp"].values, long_run.log_posterior)


def _mudpen_call_threads() -> int:
    tasks = Path("/proc/self/task")
    return sum(1 for t in tasks.iterdir() if (t / "comm").read_text().strip() == "mudpen-call")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc to see the worker thread")
def test_ctrl_c_stops_the_sampler(tmp_path: Path) -> None:
    """SIGINT during a long run raises KeyboardInterrupt at once, the worker thread ends soon
    after (every log-density is -inf once cancelled), and nothing is written.

    Threads are counted by name: the worker is "mudpen-call", and threads it starts inherit
    the name, so rayon's global pool, if an earlier test started it from a worker, counts in
    the baseline."""
    config = _config(tmp_path / "cfg", 200000, 100)
    baseline = _mudpen_call_threads()
    out = tmp_path / "run"
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    running: list[int] = []

    def interrupt() -> None:
        running.append(_mudpen_call_threads())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(1.0, interrupt)
    try:
        timer.start()
        t0 = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            mudpen.posterior(config, out=out, threads=1)
        assert time.monotonic() - t0 < 30
        # The worker and its pool's thread were seen while it ran.
        assert running and running[0] > baseline, (running, baseline)
        deadline = time.monotonic() + 30
        while _mudpen_call_threads() > baseline and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _mudpen_call_threads() == baseline, "the sampler went on in the background"
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert not (out / "chain.csv").exists()
