"""plan and bore give the CLI's files; the survey is in welleng's conventions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mudpen
from conftest import WRECK_EXAMPLES, assert_same_files, read_dir


@pytest.mark.parametrize("name", WRECK_EXAMPLES)
def test_plan_and_bore_equal_the_cli(name: str, cli, tmp_path: Path) -> None:
    cli("plan", f"examples/{name}.toml", "--out", tmp_path / "plan", ok=(0, 1))
    cli(
        "bore", f"examples/{name}.toml", "--schedule", tmp_path / "plan/schedule.csv",
        "--out", tmp_path / "bore", ok=(0, 1),
    )
    p = mudpen.plan(mudpen.Wreck.from_toml(f"examples/{name}.toml"), plots=True)
    assert_same_files(p.files, read_dir(tmp_path / "plan"))
    assert p.feasible == (name != "wreck-infeasible")
    # replaying the plan (from the result itself) is the CLI's bore, and reproduces the path
    b = mudpen.bore(f"examples/{name}.toml", p, plots=True)
    assert_same_files(b.files, read_dir(tmp_path / "bore"))
    assert b.files["path.csv"] == p.files["path.csv"]
    # a schedule given as a dict of columns replays the same
    b2 = mudpen.bore(f"examples/{name}.toml", p.schedule)
    assert b2.files["path.csv"] == p.files["path.csv"]


def test_survey_in_welleng_conventions() -> None:
    p = mudpen.plan("examples/wreck-box-22m.toml")
    s = p.survey
    assert list(s)[:6] == ["md", "inc", "azi", "north", "east", "tvd"]
    n = len(s["md"])
    assert all(len(v) == n for v in s.values())
    assert np.all(np.diff(s["md"]) >= 0)
    assert np.all((s["inc"] >= 0) & (s["inc"] <= 180))
    assert np.all((s["azi"] >= 0) & (s["azi"] < 360))
    # the bore ends at the reported end position and the final MD is the bore length
    end = p.report["end_position_m"]
    assert [s["north"][-1], s["east"][-1], s["tvd"][-1]] == pytest.approx(end, abs=1e-9)
    assert s["md"][-1] == pytest.approx(p.report["bore_length_m"], abs=1e-9)
    # minimum curvature between consecutive stations: the MD increments bound the chord
    chord = np.sqrt(np.diff(s["north"]) ** 2 + np.diff(s["east"]) ** 2 + np.diff(s["tvd"]) ** 2)
    assert np.all(chord <= np.diff(s["md"]) + 1e-9)


def test_plan_out_keeps_the_files(tmp_path: Path) -> None:
    p = mudpen.plan("examples/wreck-box-22m.toml", out=tmp_path)
    assert read_dir(tmp_path) == p.files
    assert {"plan.json", "schedule.csv", "path.csv", "survey.csv", "hull.csv"} <= set(p.files)


def test_wreck_from_dict_plans_like_the_file() -> None:
    w = mudpen.Wreck.from_toml("examples/wreck-layered.toml")
    a = mudpen.plan(w)
    b = mudpen.plan(mudpen.Wreck.from_dict(w.to_dict(), base_dir=w.base_dir))
    assert a.files["schedule.csv"] == b.files["schedule.csv"]
    assert a.files["path.csv"] == b.files["path.csv"]


def test_schedule_errors_name_row_and_column(cli, tmp_path: Path) -> None:
    p = mudpen.plan("examples/wreck-box-22m.toml")
    lines = p.files["schedule.csv"].decode().splitlines()
    header = lines[0].split(",")
    col = header.index("propulsion_n")
    for i, line in enumerate(lines[1:], start=1):
        cells = line.split(",")
        if cells[col]:
            cells[col] = "-5"
            lines[i] = ",".join(cells)
            row = i
            break
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    message = cli.error("bore", "examples/wreck-box-22m.toml", "--schedule", bad, "--out", tmp_path / "out")
    with pytest.raises(mudpen.ScheduleInputError) as info:
        mudpen.bore("examples/wreck-box-22m.toml", bad)
    assert isinstance(info.value, ValueError)
    assert str(info.value) == message
    assert info.value.row == row and info.value.column == "propulsion_n"


@pytest.mark.parametrize("name", WRECK_EXAMPLES)
def test_plan_values_are_the_files_columns(name: str, tmp_path: Path, monkeypatch) -> None:
    """The arrays come from the library's values, not from parsing files: they equal the CLI's
    CSV columns (exactly, but for the schedule's results, which the file rounds), and a plan
    without ``out`` writes nothing."""
    monkeypatch.chdir(tmp_path)
    p = mudpen.plan(mudpen.Wreck.from_toml(Path(__file__).parents[3] / f"examples/{name}.toml"))
    assert list(tmp_path.iterdir()) == []
    files = p.files
    for table, csv in [("path", "path.csv"), ("hull", "hull.csv")]:
        want = mudpen.read_columns(files[csv])
        got = getattr(p, table)
        assert list(got) == list(want)
        for k in want:
            assert np.array_equal(got[k], want[k], equal_nan=got[k].dtype.kind == "f"), (table, k)
    sv = mudpen.read_columns(files["survey.csv"])
    for k, s in [("dls_deg_30m", "dls"), ("toolface_deg", "toolface"), ("kink_deg", "kink")]:
        assert np.array_equal(p.survey[s], sv[k], equal_nan=True), k
    sc = mudpen.read_columns(files["schedule.csv"])
    assert list(p.schedule) == list(sc)
    for k in ["stage", "kind", "toolface_deg", "propulsion_n", "drill_length_m"]:
        assert np.array_equal(p.schedule[k], sc[k], equal_nan=sc[k].dtype.kind == "f"), k
    for k, tol in [("md_start_m", 5e-4), ("md_end_m", 5e-4), ("deflection_deg", 0.05)]:
        assert np.all(np.abs(p.schedule[k] - sc[k]) <= tol + 1e-12), k
    import json

    assert p.report == json.loads(files["plan.json"])
