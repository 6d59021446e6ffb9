"""Ensembles: the CLI's files, thread-count independence, shards merged byte for byte (also on a
Dask LocalCluster), and Ctrl-C."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

import mudpen
from conftest import ROOT, assert_same_files, read_dir

STAGE = "examples/ensemble-stage.toml"
FILES = ["samples.csv", "summary.json"]


def test_ensemble_equals_the_cli(cli, tmp_path: Path) -> None:
    cli("ensemble", STAGE, "--samples", "300", "--seed", "7", "--no-progress", "--out", tmp_path / "cli")
    e = mudpen.ensemble(STAGE, 300, seed=7)
    assert_same_files(e.files, read_dir(tmp_path / "cli"))
    s = e.samples
    assert len(next(iter(s.values()))) == 300
    assert e.summary["outcomes"]["theta_final_deg"]["mean"] == pytest.approx(
        float(s["theta_final_deg"].mean()), rel=1e-12
    )


def test_bore_ensemble_equals_the_cli(cli, tmp_path: Path) -> None:
    cli("ensemble", "examples/ensemble-bore.toml", "--samples", "2", "--seed", "1", "--no-progress",
        "--out", tmp_path / "cli")
    e = mudpen.ensemble("examples/ensemble-bore.toml", 2, seed=1)
    assert_same_files(e.files, read_dir(tmp_path / "cli"))


def test_thread_count_does_not_change_the_rows() -> None:
    a = mudpen.ensemble(STAGE, 200, seed=3, threads=1)
    b = mudpen.ensemble(STAGE, 200, seed=3, threads=2)
    for f in FILES:
        assert a.files[f] == b.files[f]


@pytest.mark.parametrize("n", [2, 3])
def test_shards_merge_to_the_single_run(n: int, tmp_path: Path) -> None:
    single = mudpen.ensemble(STAGE, 250, seed=11)
    shards = [mudpen.ensemble(STAGE, 250, seed=11, shard=(k, n)) for k in range(n, 0, -1)]
    merged = mudpen.merge(shards, out=tmp_path / "merged")
    for f in FILES:
        assert merged.files[f] == single.files[f]
    assert read_dir(tmp_path / "merged")["samples.csv"] == single.files["samples.csv"]


def test_bad_shard_is_the_cli_error(cli, tmp_path: Path) -> None:
    message = cli.error("ensemble", STAGE, "--samples", "10", "--shard", "3/2", "--out", tmp_path)
    with pytest.raises(ValueError) as info:
        mudpen.ensemble(STAGE, 10, shard=(3, 2))
    assert str(info.value) in message  # clap words the CLI's around it


def test_dask_local_cluster_merge_is_the_single_run(cli, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    cli("ensemble", STAGE, "--samples", "400", "--seed", "5", "--no-progress", "--out", tmp_path / "cli")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            merged = mudpen.ensemble_dask(client, ROOT / STAGE, 400, shards=4, seed=5, out=tmp_path / "dask")
    ref = read_dir(tmp_path / "cli")
    for f in FILES:
        assert merged.files[f] == ref[f], f
        assert (tmp_path / "dask" / f).read_bytes() == ref[f], f


def test_ctrl_c_stops_an_ensemble_and_resume_finishes_it(tmp_path: Path, cli) -> None:
    """SIGINT during an ensemble raises KeyboardInterrupt at once and stops the worker: no
    summary.json appears and samples.csv stops growing. resume=True then completes the run,
    byte for byte the CLI's uninterrupted one.

    Python's own SIGINT handler is installed for the test. Regression: a test run started in
    the background by a shell without job control inherits SIGINT ignored, Python then
    leaves it ignored, and the test saw no KeyboardInterrupt. The interrupt is sent once
    samples.csv holds rows rather than after a fixed time, so it always lands mid-run."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _interrupt_and_resume(tmp_path, cli)
    finally:
        signal.signal(signal.SIGINT, previous)


def _interrupt_and_resume(tmp_path: Path, cli) -> None:
    n = "200000"
    out = tmp_path / "interrupted"
    returned = threading.Event()
    sent: list[float] = []

    def interrupt() -> None:
        csv = out / "samples.csv"
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not returned.is_set():
            if csv.exists() and csv.stat().st_size > 4096:
                sent.append(time.monotonic())
                os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.01)

    killer = threading.Thread(target=interrupt, daemon=True)
    killer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            mudpen.ensemble(STAGE, int(n), seed=2, threads=1, out=out)
    finally:
        returned.set()
        killer.join()
    assert sent, "the interrupt was sent while the run was going"
    assert time.monotonic() - sent[0] < 5.0, "the interrupt is raised within a poll, not at the end"
    time.sleep(1.0)  # the samples in flight finish; no new one starts
    size = (out / "samples.csv").stat().st_size
    time.sleep(1.5)
    assert (out / "samples.csv").stat().st_size == size, "the worker kept computing"
    assert not (out / "summary.json").exists()
    rows = (out / "samples.csv").read_bytes().count(b"\n") - 1
    assert 0 <= rows < int(n)
    mudpen.ensemble(STAGE, int(n), seed=2, threads=1, out=out, resume=True)
    cli("ensemble", STAGE, "--samples", n, "--seed", "2", "--no-progress", "--out", tmp_path / "cli")
    ref = read_dir(tmp_path / "cli")
    for f in FILES:
        assert (out / f).read_bytes() == ref[f], f


_KILL_CHILD = """
import sys
import mudpen
mudpen.ensemble(sys.argv[1], int(sys.argv[2]), seed=3, threads=2, out=sys.argv[3])
"""


def _complete_lines(path: Path) -> list[bytes]:
    if not path.exists():
        return []
    data = path.read_bytes()
    return data[: data.rfind(b"\n") + 1].splitlines()


@pytest.mark.parametrize(
    "scenario, n, trials",
    [(STAGE, 20000, 3), ("examples/ensemble-bore.toml", 4, 1)],
    ids=["stage", "bore"],
)
def test_a_killed_ensemble_loses_no_finished_sample(tmp_path: Path, cli, scenario: str, n: int, trials: int) -> None:
    """SIGKILL at random moments (seeded) of a Python process running an ensemble, of stages
    and of bores: the files left hold only whole rows of the uninterrupted run (samples.csv its
    prefix, the pending rows its rows), ensemble.json is whole, and ``resume=True`` keeps every
    row on disk and completes the run byte for byte the CLI's."""
    import json
    import random
    import subprocess
    import sys

    cli("ensemble", scenario, "--samples", str(n), "--seed", "3", "--no-progress", "--out", tmp_path / "cli")
    ref = read_dir(tmp_path / "cli")
    want = ref["samples.csv"].splitlines()
    start = time.monotonic()
    mudpen.ensemble(scenario, n, seed=3, threads=2, out=tmp_path / "timed")
    t_run = time.monotonic() - start
    rng = random.Random(int(os.environ.get("MUDPEN_KILL_SEED", "7")))
    for trial in range(trials):
        out = tmp_path / f"killed-{trial}"
        child = subprocess.Popen([sys.executable, "-c", _KILL_CHILD, scenario, str(n), str(out)], cwd=ROOT)
        # the child imports the package first: kill within its run, not before it starts
        time.sleep(rng.uniform(0.3, 0.8) * t_run + 0.3)
        child.kill()
        child.wait()
        if not (out / "ensemble.json").exists():
            assert not (out / "samples.csv").exists()
            continue
        json.loads((out / "ensemble.json").read_text())
        if (out / "summary.json").exists():
            # the run finished before the kill (which then hit its shutdown): it is complete
            for f in FILES:
                assert (out / f).read_bytes() == ref[f], f
            continue
        rows = _complete_lines(out / "samples.csv")
        assert rows == want[: len(rows)], "samples.csv is the run's prefix"
        on_disk = set(range(len(rows) - 1)) if rows else set()
        for line in _complete_lines(out / "samples.pending.csv"):
            k = int(line.split(b",")[0])
            assert line == want[k + 1], f"pending row {k}"
            on_disk.add(k)
        r = mudpen.ensemble(scenario, n, seed=3, threads=2, out=out, resume=True)
        if rows and child.returncode != 0:
            assert f"({n - len(on_disk)} computed, {len(on_disk)} kept" in r.report, r.report
        for f in FILES:
            assert (out / f).read_bytes() == ref[f], f
        assert not (out / "samples.pending.csv").exists()


def test_a_folder_with_samples_is_refused_without_resume_or_force(tmp_path: Path) -> None:
    out = tmp_path / "run"
    mudpen.ensemble(STAGE, 200, seed=3, out=out)
    with pytest.raises(mudpen.MudpenError, match="--force"):
        mudpen.ensemble(STAGE, 200, seed=4, out=out)
    mudpen.ensemble(STAGE, 200, seed=4, out=out, force=True)
