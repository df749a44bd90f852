"""Configuration loading: every bad file stops with one line naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hevhil.config import Boolean, Choice, Integer, Number, Points, load_config, load_yaml
from hevhil.config.paths import default_config_dir
from hevhil.errors import ConfigError

SCHEMA = {
    "mass": Number("kg", 1000, 40000),
    "gear": Integer(1, 6),
    "ripple": Boolean(),
    "case": Choice("I", "II", "III"),
    "clutch": {"mu0": Number("", 0.05, 0.8)},
    "cycle": Points(x=Number("s", 0, 100), y=Number("km/h", 0, 100)),
}
GOOD = {"mass": 15000, "gear": 3, "ripple": True, "case": "III", "clutch": {"mu0": 0.3},
        "cycle": [[0, 0], [10, 20]]}


def write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "vehicle.yaml"
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def test_good_file_loads_with_floats(tmp_path: Path) -> None:
    loaded = load_yaml(write(tmp_path, GOOD), SCHEMA)
    assert loaded["mass"] == 15000.0 and isinstance(loaded["mass"], float)
    assert loaded["cycle"] == [(0.0, 0.0), (10.0, 20.0)]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"masss": 1}, "masss: unknown key"),
        ({"mass": "heavy"}, "mass: expected a number between 1000 and 40000 kg, got 'heavy'"),
        ({"mass": 10}, "mass: expected a number between 1000 and 40000 kg, got 10"),
        ({"gear": 2.5}, "gear: expected a whole number between 1 and 6, got 2.5"),
        ({"ripple": "yes"}, "ripple: expected true or false"),
        ({"case": "IV"}, "case: expected one of I, II, III, got 'IV'"),
        ({"clutch": {"mu0": 0.9}}, "clutch.mu0: expected a number between 0.05 and 0.8"),
        ({"clutch": {"mu0": 0.3, "extra": 1}}, "clutch.extra: unknown key"),
        ({"cycle": [[0, 0], [0, 5]]}, "cycle: item 1: x must increase"),
        ({"cycle": [[0, 0], [1, 500]]}, "cycle: item 1: expected a number between 0 and 100"),
        ({"mass": float("nan")}, "mass: expected a number"),
    ],
)
def test_bad_values_name_file_and_key(tmp_path: Path, change: dict, message: str) -> None:
    path = write(tmp_path, {**GOOD, **change})
    with pytest.raises(ConfigError) as info:
        load_yaml(path, SCHEMA)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message in text
    assert "\n" not in text


def test_missing_key(tmp_path: Path) -> None:
    data = dict(GOOD)
    del data["gear"]
    with pytest.raises(ConfigError, match=r"vehicle\.yaml: gear: missing value$"):
        load_yaml(write(tmp_path, data), SCHEMA)


def test_malformed_yaml_names_the_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"vehicle\.yaml: line \d+: malformed YAML"):
        load_yaml(write(tmp_path, "mass: 15000\ngear: [3\n"), SCHEMA)


def test_missing_file_and_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load_yaml(tmp_path / "absent.yaml", SCHEMA)
    with pytest.raises(ConfigError, match="config folder not found"):
        load_config(tmp_path / "nowhere")


def test_shipped_defaults_load() -> None:
    config = load_config()
    assert config.folder == default_config_dir()
    assert config.scenario.v_e_max_kmh == 20.0
    assert 25.0 <= config.scenario.duration_s <= 35.0
    assert config.controllers.clutch_torque.source == "estimate"


@pytest.mark.parametrize(("old", "new", "said"), [
    ("kp: 6000.0", "kp: fast",
     "driver.kp: expected a number between 0 and 1e+06 Nm s/m, got 'fast'"),
    ("source: estimate", "source: guessed",
     "clutch_torque.source: expected one of estimate, measured, got 'guessed'"),
    ("  horizon_s: 0.007", "  horizon: 0.007",
     "delay_compensation.horizon: unknown key (expected one of enabled, horizon_s, "
     "rate_filter_s)"),
    ("gp_smc:", "gp_smc_:", "gp_smc_: unknown key"),
])
def test_a_bad_controllers_yaml_is_one_line_naming_file_and_key(tmp_path: Path, old: str,
                                                                 new: str, said: str) -> None:
    """controllers.yaml is typed like the other two: read by attribute past the loader."""
    for name in ("vehicle", "scenario", "controllers"):
        text = (default_config_dir() / f"{name}.yaml").read_text(encoding="utf-8")
        if name == "controllers":
            assert text.count(old) == 1
            text = text.replace(old, new)
        (tmp_path / f"{name}.yaml").write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path)
    text = str(info.value)
    assert text.startswith(f"{tmp_path / 'controllers.yaml'}: {said}") and "\n" not in text


def test_paths_under_the_working_folder_are_shown_relative(tmp_path, monkeypatch) -> None:
    from hevhil.config.paths import shown

    (tmp_path / "dbc").mkdir()
    monkeypatch.chdir(tmp_path)
    assert shown(tmp_path / "dbc" / "x.dbc") == "./dbc/x.dbc"
    assert shown("/elsewhere/x.dbc") == "/elsewhere/x.dbc"
