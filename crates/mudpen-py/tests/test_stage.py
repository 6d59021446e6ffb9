"""run_stage gives the CLI's numbers: the same files byte for byte, arrays with the same bits."""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import mudpen
from conftest import STAGE_EXAMPLES, csv_floats, read_dir


@pytest.mark.parametrize("name", STAGE_EXAMPLES)
def test_run_stage_equals_the_cli(name: str, cli, tmp_path: Path) -> None:
    cli("run", f"examples/{name}.toml", "--out", tmp_path, "--quiet")
    ref = read_dir(tmp_path)
    r = mudpen.run_stage(mudpen.Scenario.from_toml(f"examples/{name}.toml"), plots=True)
    # every file, SVGs included, byte for byte
    assert r.files == ref
    # the parsed views hold the same numbers, bit for bit (the text is shortest round-trip)
    assert r.summary == json.loads(ref["summary.json"])
    cells = csv_floats(ref["trajectory.csv"])
    assert list(r.trajectory) == list(cells)
    for col, arr in r.trajectory.items():
        if arr.dtype == np.float64:
            want = np.array([float(c) for c in cells[col]])
            assert np.array_equal(arr.view(np.uint64), want.view(np.uint64)), col
        elif arr.dtype == np.int64:
            assert arr.tolist() == [int(c) for c in cells[col]], col
        else:
            assert arr.tolist() == cells[col], col
    ev = csv_floats(ref["events.csv"])
    assert [e["event"] for e in r.events] == ev["event"]
    assert [e["t_s"] for e in r.events] == [float(t) for t in ev["t_s"]]


def test_trajectory_columns_and_units() -> None:
    r = mudpen.run_stage("examples/paper-baseline.toml")
    t = r.trajectory
    for col in ["t_s", "xi_m", "zeta_m", "s_m", "theta_deg", "p1_n", "pipe_torque_n_m"]:
        assert t[col].dtype == np.float64 and len(t[col]) == len(t["t_s"])
    assert t["layer"].dtype == np.int64
    assert t["theta_deg"][-1] == pytest.approx(r.summary["theta_final_deg"], rel=1e-12)
    assert np.all(np.diff(t["t_s"]) >= 0)
    assert all(math.isfinite(v) for v in t["p1_n"])


def test_paths_and_scenarios_give_the_same_result() -> None:
    a = mudpen.run_stage("examples/layered-seabed.toml")
    b = mudpen.run_stage(mudpen.Scenario.from_toml(Path("examples/layered-seabed.toml")))
    assert a.files == b.files


def test_propulsion_family_is_deterministic_in_parallel() -> None:
    """Seeded family of scenarios run 4-wide in threads (the GIL is released) and serially."""
    rng = np.random.default_rng(14)
    base = mudpen.Scenario.from_toml("examples/paper-baseline.toml")
    scenarios = []
    for p in rng.uniform(1500.0, 4500.0, size=8):
        d = base.to_dict()
        d["stage"]["propulsion_n"] = float(p)
        d["solver"]["output_interval_s"] = 0.01
        scenarios.append(mudpen.Scenario.from_dict(d, base_dir=base.base_dir))
    serial = [mudpen.run_stage(s).files for s in scenarios]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = [r.files for r in pool.map(mudpen.run_stage, scenarios)]
    assert parallel == serial
    thetas = [json.loads(f["summary.json"])["theta_final_deg"] for f in serial]
    assert len(set(thetas)) == len(thetas)


def test_to_pandas_and_write(tmp_path: Path, cli) -> None:
    pd = pytest.importorskip("pandas")
    r = mudpen.run_stage("examples/paper-baseline.toml")
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == list(r.trajectory)
    assert len(r.to_pandas("events")) == len(r.events)
    with pytest.raises(ValueError):
        r.to_pandas("nope")
    r.write(tmp_path / "py")
    cli("run", "examples/paper-baseline.toml", "--out", tmp_path / "cli", "--no-plots", "--quiet")
    assert read_dir(tmp_path / "py") == read_dir(tmp_path / "cli")
