"""Shared fixtures: the repository root as the working directory and the mudpen CLI.

Every test compares the Python package with the ``mudpen`` binary of the same tree, run on the
same input with the same relative paths, so messages and files must agree exactly. The binary
is ``$MUDPEN_BIN`` or ``<repo>/target/debug/mudpen`` (built with ``cargo build`` if missing).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path
from typing import Dict, List

import pytest

ROOT = Path(__file__).resolve().parents[3]
STAGE_EXAMPLES = ["paper-baseline", "paper-baseline-calibrated", "layered-seabed", "geology-change"]
WRECK_EXAMPLES = ["wreck-box-22m", "wreck-layered", "wreck-infeasible"]
TIMING = {"planning_time_s", "elapsed_s"}


@pytest.fixture(autouse=True)
def _at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


@pytest.fixture(scope="session")
def cli_bin() -> Path:
    env = os.environ.get("MUDPEN_BIN")
    if env:
        return Path(env)
    path = ROOT / "target" / "debug" / "mudpen"
    if not path.exists():
        subprocess.run(["cargo", "build", "--quiet", "--bin", "mudpen"], cwd=ROOT, check=True)
    return path


class Cli:
    def __init__(self, bin_path: Path):
        self.bin = bin_path

    def __call__(self, *args: str, ok=(0,)) -> subprocess.CompletedProcess:
        p = subprocess.run([str(self.bin), *map(str, args)], cwd=ROOT, capture_output=True, text=True)
        assert p.returncode in ok, f"mudpen {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}"
        return p

    def error(self, *args: str) -> str:
        """The CLI's message for a rejected input: stderr without ``error: ``; exit code 2."""
        p = self(*args, ok=(2,))
        assert p.stderr.startswith("error: "), p.stderr
        return p.stderr[len("error: ") :].rstrip("\n")


@pytest.fixture(scope="session")
def cli(cli_bin: Path) -> Cli:
    return Cli(cli_bin)


def read_dir(d: Path) -> Dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def strip_timing(v):
    if isinstance(v, dict):
        return {k: strip_timing(x) for k, x in v.items() if k not in TIMING}
    if isinstance(v, list):
        return [strip_timing(x) for x in v]
    return v


def normalised(name: str, data: bytes):
    """A file as tools/golden compares it: JSON without wall-clock fields, HTML with the timing
    text blanked, everything else as bytes."""
    if name.endswith(".json"):
        return strip_timing(json.loads(data))
    if name.endswith(".html"):
        text = data.decode()
        return re.sub(r"in [0-9]+\.[0-9]+ s", "in T s", re.sub(r"[0-9]+\.[0-9]+ s\b", "T s", text))
    return data


def assert_same_files(py: Dict[str, bytes], cli_files: Dict[str, bytes], skip: List[str] = ()) -> None:
    assert sorted(py) == sorted(cli_files)
    for name in py:
        if name in skip:
            continue
        assert normalised(name, py[name]) == normalised(name, cli_files[name]), name


def csv_floats(data: bytes) -> Dict[str, List[str]]:
    """Columns of a CSV as text cells (the reference parse, with Python's csv module)."""
    import csv
    import io

    rows = list(csv.reader(io.StringIO(data.decode())))
    return {h: [r[i] for r in rows[1:]] for i, h in enumerate(rows[0])}
