"""Sweep plans: expansion into points, the plant-only factors, and one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from hevhil.cli import main
from hevhil.errors import ConfigError
from hevhil.tools.sweep.plan import load_plan, plant_vehicle

SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "plan.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_grid_is_every_combination_in_order(tmp_path: Path) -> None:
    plan = load_plan(write(tmp_path, "cases: [II, III]\n"
                                     "grid: {delay_ms: [0, 10, 20], inertia: [0.7, 1.3]}\n"))
    assert plan.axes == ("delay_ms", "inertia") == plan.main_axes
    assert plan.points == ({"delay_ms": 0, "inertia": 0.7}, {"delay_ms": 0, "inertia": 1.3},
                           {"delay_ms": 10, "inertia": 0.7}, {"delay_ms": 10, "inertia": 1.3},
                           {"delay_ms": 20, "inertia": 0.7}, {"delay_ms": 20, "inertia": 1.3})
    tasks = plan.tasks()
    assert [(t.index, t.case) for t in tasks[:4]] == [(0, "II"), (0, "III"), (1, "II"), (1, "III")]


def test_random_draws_are_in_range_and_reproducible(tmp_path: Path) -> None:
    text = ("cases: [III]\nrandom: {n: 40, seed: 3, axes: {mass: [0.8, 1.2], "
            "loss: [0, 0.1], slope_percent: [-2, 2]}}\nheatmap: [slope_percent, mass]\n")
    plan = load_plan(write(tmp_path, text))
    again = load_plan(write(tmp_path, text))
    assert plan.points == again.points and len(plan.points) == 40
    assert all(0.8 <= p["mass"] <= 1.2 and 0 <= p["loss"] <= 0.1 for p in plan.points)
    assert plan.main_axes == ("slope_percent", "mass")
    other = load_plan(write(tmp_path, text.replace("seed: 3", "seed: 4")))
    assert other.points != plan.points


def test_factors_change_the_plant_only(tmp_path: Path) -> None:
    plan = load_plan(write(tmp_path, "cases: [II]\ngrid: {inertia: [1.3], clutch_mu: [0.8], "
                                     "mass: [1.1], slope_percent: [3]}\nduration_s: 4\n"))
    nominal = plan.config.vehicle
    task = plan.tasks()[0]
    v = task.plant_vehicle
    assert v.engine.inertia == pytest.approx(1.3 * nominal.engine.inertia)
    assert v.motor.inertia == pytest.approx(1.3 * nominal.motor.inertia)
    assert v.vehicle.mass == pytest.approx(1.1 * nominal.vehicle.mass)
    for section, key in (("clutch", "mu0"), ("thermal", "mu_min"), ("thermal", "mu_max")):
        ours, theirs = getattr(v, section), getattr(nominal, section)
        assert getattr(ours, key) == pytest.approx(0.8 * getattr(theirs, key))
    assert nominal.engine.inertia == 1.5          # the ECU's model is untouched
    assert task.scenario.slope_percent == 3 and task.scenario.duration_s == 4
    assert plant_vehicle(nominal, {"delay_ms": 5}).shaft == nominal.shaft


def test_shipped_plans_load() -> None:
    for path in sorted(SWEEPS.glob("*.yaml")):
        plan = load_plan(path)
        assert plan.points and plan.cases, path


BAD_PLANS = [
    ("grid: {delay_ms: [0]}\n", "cases: missing value"),
    ("cases: [IV]\ngrid: {delay_ms: [0]}\n", "cases[0]: expected one of I, II, III"),
    ("cases: [II]\ngrid: {delay: [0]}\n", "grid.delay: unknown key"),
    ("cases: [II]\ngrid: {delay_ms: [0, fast]}\n", "grid.delay_ms[1]: expected a number"),
    ("cases: [II]\ngrid: {loss: [1.5]}\n", "grid.loss[0]: expected a number between 0 and 1"),
    ("cases: [II]\n", "grid: give exactly one of grid or random"),
    ("cases: [II]\nrandom: {n: 5, seed: 1, axes: {mass: [1.2, 0.8]}}\n",
     "random.axes.mass: expected [low, high] with low <= high"),
    ("cases: [II]\ngrid: {mass: [5]}\n", "point 0 (mass=5): vehicle.mass: expected a number"),
    ("cases: [II]\ngrid: {J_e: [1]}\nscenario: {gear: 9}\n", "scenario.gear: expected"),
    ("cases: [II]\ngrid: {J_e: [1]}\nscenario: {gear: 2}\n",
     "scenario: gear: the vehicle's gearbox ratio is for gear 3, but the scenario asks for gear 2"),
    ("cases: [II]\ngrid: {J_e: [1]}\nduration_s: -1\n", "duration_s: expected a number"),
    ("cases: [II]\ngrid: {J_e: [1]}\nheatmap: [J_e, mass]\n", "heatmap[1]: expected one of J_e"),
    ("cases: [II]\ngrid: {J_e: [1]}\nworkers: 3\n", "workers: unknown key"),
    ("cases: [II]\ngrid: {J_e: [1]\n", "malformed YAML"),
]


@pytest.mark.parametrize(("text", "message"), BAD_PLANS)
def test_a_bad_plan_names_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_plan(path)
    assert str(caught.value).startswith(str(path))
    assert message in str(caught.value)


def test_the_command_prints_one_line_and_exits_2(tmp_path: Path, capsys) -> None:
    path = write(tmp_path, "cases: [II]\ngrid: {delay_ms: [0, fast]}\n")
    assert main(["sweep", "--plan", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"hevhil: error: {path}: grid.delay_ms[1]: expected a number between "
                   "0 and 200 ms, got 'fast'")
    assert not (tmp_path / "out").exists()     # nothing ran


def test_a_missing_plan_file_is_one_line(tmp_path: Path, capsys) -> None:
    assert main(["sweep", "--plan", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml: cannot read" in capsys.readouterr().err
