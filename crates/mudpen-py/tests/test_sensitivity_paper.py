"""sensitivity and paper give the CLI's numbers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import mudpen
from conftest import assert_same_files, normalised, read_dir


def test_sensitivity_equals_the_cli(cli, tmp_path: Path) -> None:
    cli("sensitivity", "examples/paper-baseline.toml", "--out", tmp_path / "cli")
    s = mudpen.sensitivity(mudpen.Scenario.from_toml("examples/paper-baseline.toml"), plots=True)
    assert_same_files(s.files, read_dir(tmp_path / "cli"))
    t = s.table
    assert {"parameter", "outcome", "value", "estimate_error", "flag"} <= set(t)
    assert len(t["parameter"]) == len(t["value"]) > 0


def test_sensitivity_of_a_dict_scenario_is_the_files() -> None:
    base = mudpen.Scenario.from_toml("examples/layered-seabed.toml")
    a = mudpen.sensitivity(base)
    b = mudpen.sensitivity(mudpen.Scenario.from_dict(base.to_dict(), base_dir=base.base_dir))
    assert a.files["sensitivity.csv"] == b.files["sensitivity.csv"]


def test_paper_equals_the_cli(cli, tmp_path: Path) -> None:
    """The reproduction of Section IV: every file as the CLI writes it. CI passes the CLI's own
    run of `mudpen paper` in MUDPEN_PAPER_REF so that it is not computed twice."""
    ref_dir = os.environ.get("MUDPEN_PAPER_REF")
    if ref_dir is None:
        cli("paper", "--out", tmp_path / "cli", "--no-progress")
        ref_dir = tmp_path / "cli"
    ref = read_dir(Path(ref_dir))
    p = mudpen.paper()
    assert_same_files(p.files, ref)
    assert p.records and all("study" in r for r in p.records)
