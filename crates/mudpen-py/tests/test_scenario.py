"""Scenario and Wreck parsing: round trips, and errors that carry the CLI's key path and text."""

from __future__ import annotations

import random
from pathlib import Path

import pytest

import mudpen
from conftest import ROOT, STAGE_EXAMPLES, WRECK_EXAMPLES


@pytest.mark.parametrize("name", STAGE_EXAMPLES)
def test_dict_round_trip_is_the_same_scenario(name: str) -> None:
    sc = mudpen.Scenario.from_toml(f"examples/{name}.toml")
    again = mudpen.Scenario.from_dict(sc.to_dict(), base_dir=sc.base_dir)
    assert again.to_dict() == sc.to_dict()
    assert again.title == sc.title
    assert mudpen.run_stage(again).files == mudpen.run_stage(sc).files


@pytest.mark.parametrize("name", WRECK_EXAMPLES)
def test_wreck_dict_round_trip(name: str) -> None:
    w = mudpen.Wreck.from_toml(f"examples/{name}.toml")
    again = mudpen.Wreck.from_dict(w.to_dict(), base_dir=w.base_dir)
    assert again.to_dict() == w.to_dict()


def test_to_dict_is_a_copy() -> None:
    sc = mudpen.Scenario.from_toml("examples/paper-baseline.toml")
    d = sc.to_dict()
    d["stage"]["propulsion_n"] = 1.0
    assert sc.to_dict()["stage"]["propulsion_n"] == 3000.0


# (key path, bad value as TOML text, exception class): each replaces one key's value in a
# shipped example. The families below draw (example, mutation) pairs from a seeded stream.
STAGE_MUTATIONS = [
    ("plate.guiding_angle_deg", "90.0", mudpen.OutOfRangeError),
    ("plate.guiding_angle_deg", "-1.0", mudpen.OutOfRangeError),
    ("plate.guiding_angle_deg", '"thirty"', mudpen.InvalidValueError),
    ("stage.propulsion_n", "nan", mudpen.OutOfRangeError),
    ("stage.propulsion_n", "-5.0", mudpen.OutOfRangeError),
    ("stage.initial_depth_m", "-1.0", mudpen.OutOfRangeError),
    ("bit.mass_kg", "0.0", mudpen.OutOfRangeError),
    ("bit.mass_kg", "inf", mudpen.OutOfRangeError),
    ("bit.friction_coefficient", "-0.5", mudpen.OutOfRangeError),
    ("bit.pipe_law", '"sideways"', mudpen.InvalidValueError),
    ("solver.rtol", "0.0", mudpen.OutOfRangeError),
    ("solver.t_max_s", "-10.0", mudpen.OutOfRangeError),
    ("solver.output_interval_s", '"sometimes"', mudpen.InvalidValueError),
    ("seabed.soil", '"no-such-soil"', mudpen.UnknownSoilError),
]


def _set_key(text: str, key_path: str, value: str) -> str:
    """Rewrites ``key = ...`` inside ``[table]`` of a TOML text (the first occurrence)."""
    table, key = key_path.rsplit(".", 1)
    lines = text.splitlines()
    current = None
    for i, line in enumerate(lines):
        s = line.strip()
        if s.startswith("["):
            current = s.strip("[]").strip()
        elif current == table and s.split("=")[0].strip() == key:
            lines[i] = f"{key} = {value}"
            return "\n".join(lines) + "\n"
    # not written in the file: add it to its table
    for i, line in enumerate(lines):
        if line.strip() == f"[{table}]":
            lines.insert(i + 1, f"{key} = {value}")
            return "\n".join(lines) + "\n"
    return text + f"\n[{table}]\n{key} = {value}\n"


def _family(seed: int, n: int):
    rng = random.Random(seed)
    for _ in range(n):
        ex = rng.choice(["paper-baseline", "paper-baseline-calibrated"])
        yield ex, rng.choice(STAGE_MUTATIONS)


@pytest.mark.parametrize("case", list(_family(seed=14, n=12)), ids=lambda c: f"{c[0]}:{c[1][0]}={c[1][1]}")
def test_stage_errors_carry_the_cli_key_path_and_message(case, cli, tmp_path: Path) -> None:
    ex, (key_path, value, exc) = case
    text = _set_key((ROOT / f"examples/{ex}.toml").read_text(), key_path, value)
    # the copy lives elsewhere: point its constants include at the shipped file
    text = text.replace('"../data/calibrated.toml"', f'"{ROOT / "data/calibrated.toml"}"')
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    message = cli.error("run", bad, "--out", tmp_path / "out")
    assert not (tmp_path / "out").exists()
    with pytest.raises(exc) as info:
        mudpen.Scenario.from_toml(bad)
    err = info.value
    assert isinstance(err, ValueError) and isinstance(err, mudpen.ScenarioInputError)
    assert str(err) == message
    assert err.key_path == key_path
    # the same content from a dict gives the same key path and message (without the file name)
    with pytest.raises(exc) as info2:
        mudpen.Scenario.from_dict(_toml_dict(text), base_dir=bad.parent)
    assert info2.value.key_path == key_path
    assert message.endswith(str(info2.value))


def _toml_dict(text: str) -> dict:
    try:
        import tomllib  # Python >= 3.11
    except ImportError:  # pragma: no cover
        pytest.skip("tomllib needs Python >= 3.11")
    return tomllib.loads(text)


def test_unknown_and_missing_keys(cli, tmp_path: Path) -> None:
    base = (ROOT / "examples/paper-baseline.toml").read_text()
    cases = [
        (base.replace("mass_kg = 36.0", "mas_kg = 36.0"), "bit.mas_kg", mudpen.UnknownKeyError),
        (base.replace("propulsion_n = 3000.0", ""), "stage.propulsion_n", mudpen.MissingKeyError),
        (base + "\n[seabed]\nsoil = 'paper-a'\n", "", mudpen.TomlSyntaxError),
    ]
    for i, (text, key_path, exc) in enumerate(cases):
        bad = tmp_path / f"bad{i}.toml"
        bad.write_text(text)
        message = cli.error("run", bad, "--out", tmp_path / "out")
        with pytest.raises(exc) as info:
            mudpen.Scenario.from_toml(bad)
        assert str(info.value) == message
        assert info.value.key_path == key_path


def test_syntax_error_has_line_and_column() -> None:
    with pytest.raises(mudpen.TomlSyntaxError) as info:
        mudpen.Scenario.from_toml_str("[stage\n")
    assert info.value.line_column is not None and info.value.line_column[0] == 1


def test_missing_file_is_an_os_error(cli, tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    message = cli.error("run", missing, "--out", tmp_path / "out")
    with pytest.raises(FileNotFoundError) as info:
        mudpen.Scenario.from_toml(missing)
    assert str(info.value).endswith(message)


def test_included_constants_error_names_both_key_paths(cli, tmp_path: Path) -> None:
    (tmp_path / "fit.toml").write_text("[bit]\nmass_kg = -1.0\n")
    text = (
        '[constants]\nfile = "fit.toml"\n[stage]\npropulsion_n = 3000.0\n'
        '[plate]\nguiding_angle_deg = 30.0\n[seabed]\nsoil = "paper-a"\n'
    )
    bad = tmp_path / "inc.toml"
    bad.write_text(text)
    message = cli.error("run", bad, "--out", tmp_path / "out")
    with pytest.raises(mudpen.IncludedFileError) as info:
        mudpen.Scenario.from_toml(bad)
    assert str(info.value) == message
    assert info.value.key_path == "constants.file"
    assert info.value.nested_key_path == "bit.mass_kg"


def test_from_dict_type_errors_name_the_key() -> None:
    d = mudpen.Scenario.from_toml("examples/paper-baseline.toml").to_dict()
    d["stage"]["propulsion_n"] = None
    with pytest.raises(TypeError, match=r"^stage\.propulsion_n: "):
        mudpen.Scenario.from_dict(d)
    d["stage"]["propulsion_n"] = object()
    with pytest.raises(TypeError, match=r"^stage\.propulsion_n: "):
        mudpen.Scenario.from_dict(d)


def test_numpy_scalars_are_accepted() -> None:
    import numpy as np

    d = mudpen.Scenario.from_toml("examples/paper-baseline.toml").to_dict()
    d["stage"]["propulsion_n"] = np.float64(2500.0)
    d["solver"]["max_events"] = np.int64(10000)
    sc = mudpen.Scenario.from_dict(d, base_dir=ROOT / "examples")
    assert sc.to_dict()["stage"]["propulsion_n"] == 2500.0


@pytest.mark.parametrize("seed", range(4))
def test_wreck_errors_carry_the_cli_key_path(seed: int, cli, tmp_path: Path) -> None:
    rng = random.Random(1000 + seed)
    mutations = [
        ("hull.beam_m", "-3.0", mudpen.OutOfRangeError),
        ("constraints.clearance_m", "nan", mudpen.OutOfRangeError),
        ("exit.tolerance_m", "0.0", mudpen.OutOfRangeError),
        ("plate.guiding_angle_deg", "95.0", mudpen.OutOfRangeError),
        ("constraints.max_stages", '"many"', mudpen.InvalidValueError),
    ]
    key_path, value, exc = rng.choice(mutations)
    text = _set_key((ROOT / "examples/wreck-box-22m.toml").read_text(), key_path, value)
    text = text.replace('"../data/calibrated.toml"', f'"{ROOT / "data/calibrated.toml"}"')
    bad = tmp_path / "bad-wreck.toml"
    bad.write_text(text)
    message = cli.error("plan", bad, "--out", tmp_path / "out")
    with pytest.raises(exc) as info:
        mudpen.Wreck.from_toml(bad)
    assert str(info.value) == message
    assert info.value.key_path == key_path


def test_dir_lists_the_api_only() -> None:
    """Regression (issue 28): ``dir(mudpen)`` listed ``Any``, ``Dict``, ``np``, ``os`` and
    ``tempfile``."""
    names = set(dir(mudpen))
    assert not names & {"Any", "Dict", "np", "os", "tempfile", "json", "Path"}, names
    assert set(mudpen.__all__) <= names
    for name in mudpen.__all__:
        assert hasattr(mudpen, name), name
