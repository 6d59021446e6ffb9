"""mudpen.Job: a lifting job planned from Python gives the values and files of ``mudpen job``.

The example job is planned once by the CLI and once from Python; everything the package hands
out (``job.json`` as a dict, each wire's ``plan.json`` and tables, the written files) is
compared with what the CLI wrote, wall-clock fields aside.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Dict

import numpy as np
import pytest

import mudpen
from conftest import ROOT, read_dir, strip_timing

JOB = "examples/job-barge/job.toml"
# schedule.csv columns written rounded, and half their last digit
ROUNDED = {"md_start_m": 0.0005, "md_end_m": 0.0005, "deflection_deg": 0.05}


@pytest.fixture(scope="module")
def cli_out(cli, tmp_path_factory: pytest.TempPathFactory) -> Dict[str, bytes]:
    out = tmp_path_factory.mktemp("cli-job")
    cli("job", JOB, "--out", out)
    return read_dir(out)


@pytest.fixture(scope="module")
def planned() -> mudpen.JobPlan:
    return mudpen.Job(ROOT / JOB).plan()


def same_file(name: str, a: bytes, b: bytes) -> bool:
    """Byte for byte, but JSON parsed and without its wall-clock fields."""
    if name.endswith(".json"):
        return strip_timing(json.loads(a)) == strip_timing(json.loads(b))
    return a == b


def test_the_example_job_plans_feasible(planned: mudpen.JobPlan) -> None:
    job = planned.job
    assert job.names == ["w1", "w2", "w3", "w4", "w5", "w6"]
    assert job.order == ["w3", "w4", "w2", "w5", "w1", "w6"]
    assert job.separation_m == 3.0
    assert job.min_separation_factor == 1.5
    assert job.title == "barge in a scour pit, six wires"
    assert mudpen.load_job(JOB).names == job.names
    assert planned.feasible
    assert planned.reason.startswith("feasible: all 6 wires threaded")
    assert [w.name for w in planned.wires] == job.names
    assert all(w.feasible for w in planned.wires)
    assert [planned.wire(n).summary["drilled"] for n in job.order] == [1, 2, 3, 4, 5, 6]
    with pytest.raises(KeyError, match="w1, w2"):
        planned.wire("w9")


def test_report_is_the_cli_job_json(planned: mudpen.JobPlan, cli_out: Dict[str, bytes]) -> None:
    cli_json = json.loads(cli_out["job.json"])
    assert "planning_time_s" in planned.report
    assert strip_timing(planned.report) == strip_timing(cli_json)


def test_write_gives_the_cli_files(planned: mudpen.JobPlan, cli_out: Dict[str, bytes], tmp_path: Path) -> None:
    assert planned.write(tmp_path / "job") == tmp_path / "job"
    written = read_dir(tmp_path / "job")
    assert sorted(written) == sorted(cli_out)
    assert {"job.json", "plots/plan_view.svg", "view.html", "scene.glb", "wires/w1/path.csv"} <= set(written)
    for name, data in written.items():
        assert same_file(name, data, cli_out[name]), name
    # the same bytes in memory, and job.json is .report
    assert planned.files == written
    assert json.loads(written["job.json"]) == planned.report


def test_wire_tables_are_its_files(planned: mudpen.JobPlan, cli_out: Dict[str, bytes]) -> None:
    for name in planned.job.names:
        w = planned.wire(name)
        assert w.report == strip_timing(json.loads(cli_out[f"wires/{name}/plan.json"])) | {
            "planning_time_s": w.report["planning_time_s"]
        }
        assert w.summary == next(x for x in planned.report["wires"] if x["name"] == name)
        for table in ("path", "schedule"):
            csv = mudpen.read_columns(cli_out[f"wires/{name}/{table}.csv"])
            cols = getattr(w, table)
            assert list(cols) == list(csv), (name, table)
            for col, v in csv.items():
                assert cols[col].dtype == v.dtype, (name, table, col)
                if col in ROUNDED:
                    # what was drilled, as simulated; the file rounds it (1 mm, 0.1 deg)
                    assert np.allclose(cols[col], v, rtol=0, atol=ROUNDED[col]), (name, table, col)
                elif v.dtype == np.float64:
                    # the file holds the shortest round-trip text (the commands are at the
                    # programme's precision): the same bits
                    assert np.array_equal(cols[col], v, equal_nan=True), (name, table, col)
                else:
                    assert list(cols[col]) == list(v), (name, table, col)
        # the bore ends where job.json says the wire's length is
        assert w.path["md_m"][-1] == pytest.approx(w.summary["bore_length_m"], abs=1e-9)
        assert list(w.survey)[:6] == ["md", "inc", "azi", "north", "east", "tvd"]


def test_plan_releases_the_gil_and_ignores_the_thread_count(planned: mudpen.JobPlan) -> None:
    """Planned on one worker thread in a Python thread, the job lets this thread run meanwhile
    and gives the same job.json as on the default pool."""
    got = {}
    t = threading.Thread(target=lambda: got.update(p=planned.job.plan(threads=1)))
    t.start()
    ticks = 0
    while t.is_alive():
        ticks += 1
        time.sleep(0.01)
    t.join()
    assert ticks > 20  # the plan takes seconds; with the GIL held this loop would wait it out
    assert strip_timing(got["p"].report) == strip_timing(planned.report)


def bad_job(tmp_path: Path, old: str, new: str) -> Path:
    """The example job with one edit, its relative files made absolute."""
    text = (ROOT / JOB).read_text()
    assert old in text, old
    text = text.replace(old, new, 1)
    text = text.replace('"../site-barge/site.toml"', f'"{ROOT}/examples/site-barge/site.toml"')
    text = text.replace('"../../data/calibrated.toml"', f'"{ROOT}/data/calibrated.toml"')
    path = tmp_path / "job.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "old, new, error, key_path, value",
    [
        ("min_separation_factor = 1.5", "min_separaton_factor = 1.5", mudpen.UnknownKeyError,
         "job.min_separaton_factor", None),
        ("separation_m = 3.0", "separation_m = -3.0", mudpen.OutOfRangeError, "job.separation_m", "-3"),
        ('side = "port"', 'side = "bow"', mudpen.ScenarioInputError, "wires[0].side", '"bow"'),
        ('order = ["w3", "w4"', 'order = ["w3", "w9"', mudpen.ScenarioInputError, "job.order[1]", '"w9"'),
        ("station_m = -12.0", "station_m = -19.9", mudpen.ScenarioInputError, "wires[1].station_m", "-19.9"),
        ("tolerance_m = 0.5 }", "tolerance_m = -0.5 }", mudpen.OutOfRangeError,
         "wires[0].exit.tolerance_m", "-0.5"),
    ],
)
def test_a_bad_job_names_the_key(
    cli, tmp_path: Path, old: str, new: str, error: type, key_path: str, value: str
) -> None:
    path = bad_job(tmp_path, old, new)
    message = cli.error("job", path, "--out", tmp_path / "out")
    with pytest.raises(error) as info:
        mudpen.Job(path)
    assert isinstance(info.value, mudpen.ScenarioInputError)
    assert isinstance(info.value, ValueError)
    assert str(info.value) == message
    assert key_path.split(".")[-1] in message
    assert info.value.key_path == key_path
    if value is not None:
        assert info.value.value == value
    assert not (tmp_path / "out").exists()


def test_a_missing_job_file_is_an_os_error(tmp_path: Path) -> None:
    with pytest.raises(OSError):
        mudpen.Job(tmp_path / "nope.toml")


def small_job_ensemble(tmp_path: Path) -> Path:
    """The example job cut to its two middle wires, and its ensemble file without learning,
    oracle or re-drills (a job sample in seconds), with the paths made absolute."""
    job = (ROOT / JOB).read_text()
    job = job.replace('"../site-barge/site.toml"', f'"{ROOT / "examples/site-barge/site.toml"}"')
    job = job.replace('"../../data/calibrated.toml"', f'"{ROOT / "data/calibrated.toml"}"')
    head, *wires = job.split("[[wires]]")
    head = head.replace('order = ["w3", "w4", "w2", "w5", "w1", "w6"]', 'order = ["w3", "w4"]')
    kept = [w for w in wires if 'name = "w3"' in w or 'name = "w4"' in w]
    assert len(kept) == 2
    (tmp_path / "job.toml").write_text("[[wires]]".join([head, *kept]))
    ens = (ROOT / "examples/job-barge/ensemble.toml").read_text()
    start = ens.index("\n[ensemble.closed_loop.learning]\n")
    ens = ens[:start] + ens[ens.index("\n[", start + 1) :]
    assert "\nredrills = 1\n" in ens and "\noracle = true\n" in ens
    ens = ens.replace("\nredrills = 1\n", "\nredrills = 0\n").replace("\noracle = true\n", "\noracle = false\n")
    (tmp_path / "ensemble.toml").write_text(ens)
    return tmp_path / "ensemble.toml"


def test_a_job_ensemble_runs_from_python_and_on_dask(tmp_path: Path) -> None:
    """A job ensemble from Python reports P(all wires) with its Wilson interval and each
    wire's rate, and its Dask shards, merged, are the single run byte for byte."""
    scenario = small_job_ensemble(tmp_path)
    single = mudpen.ensemble(scenario, 2, seed=4, out=tmp_path / "single")
    rows = single.samples
    assert set(rows["closed_all"]) <= {0, 1} and len(rows["closed_all"]) == 2
    closed = single.summary["closed_loop"]
    assert closed["evaluated"] == 2
    lo, hi = closed["success_ci95"]
    assert lo <= closed["success_rate"] <= hi
    assert closed["success_rate"] == pytest.approx(float(np.mean(rows["closed_all"])))
    for w in ["w3", "w4"]:
        wire = single.summary["job"]["wires"][w]["closed"]
        assert wire["success_rate"] == pytest.approx(float(np.mean(rows[f"closed_wire_{w}"])))
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            merged = mudpen.ensemble_dask(client, scenario, 2, shards=2, seed=4, out=tmp_path / "dask")
    for f in ["samples.csv", "summary.json"]:
        assert merged.files[f] == single.files[f], f
