"""Read and check a sweep plan: which cases, which axes, which points.

A plan is a YAML file (see sweeps/*.yaml)::

    cases: [II, III]
    grid:                      # every combination of the listed values ...
      delay_ms: [0, 10, 20]
      inertia: [0.7, 1.0, 1.3]
    # random: {n: 50, seed: 1, axes: {mass: [0.8, 1.2], delay_ms: [0, 20]}}   # ... or draws
    duration_s: 20.0           # optional: shorter runs than the scenario's
    seed: 0                    # optional: base seed of the frame-loss generators
    config: ../config          # optional: config folder, relative to the plan file
    scenario: {slope_percent: 2.0}   # optional: scenario.yaml keys replaced for this sweep
    heatmap: [delay_ms, inertia]     # optional: the two main axes (default: the first two)

Parameter axes are factors of the nominal vehicle.yaml value and change the PLANT only: the
ECU keeps the nominal parameters as its model, which is the robustness question. Delay and
loss act on the CAN link; the slope is a scenario value, known to both sides (an ECU with a
grade estimate), so it moves the operating point rather than adding model error.
Every check raises ConfigError naming the plan file and the key, before anything runs.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hevhil.config import Config, check_across_files, load_config, read_yaml
from hevhil.config.scenario import ScenarioConfig
from hevhil.config.schema import Choice, Integer, Number, checked, validate
from hevhil.config.vehicle import VehicleConfig
from hevhil.errors import ConfigError
from hevhil.protocol.dbc import load_dbc

FACTOR = Number("x nominal", 0.1, 10.0)


@dataclass(frozen=True)
class Axis:
    """One sweep axis: its value range and the vehicle.yaml keys it scales (if any)."""

    leaf: Number
    scales: tuple[tuple[str, str], ...] = ()
    help: str = ""


AXES: dict[str, Axis] = {
    "J_e": Axis(FACTOR, (("engine", "inertia"),), "engine inertia factor"),
    "J_m": Axis(FACTOR, (("motor", "inertia"),), "motor inertia factor"),
    "inertia": Axis(FACTOR, (("engine", "inertia"), ("motor", "inertia")),
                    "J_e and J_m together (the two inertias either side of the clutch)"),
    "mass": Axis(FACTOR, (("vehicle", "mass"),), "vehicle mass factor"),
    # the whole mu curve scales: mu0 and its fade floor / cold ceiling
    "clutch_mu": Axis(FACTOR, (("clutch", "mu0"), ("thermal", "mu_min"), ("thermal", "mu_max")),
                      "clutch friction coefficient factor"),
    "shaft_stiffness": Axis(FACTOR, (("shaft", "stiffness"),), "shaft stiffness factor"),
    "delay_ms": Axis(Number("ms", 0, 200), (), "one-way CAN delay, both directions"),
    "loss": Axis(Number("share", 0, 1), (), "share of frames lost, both directions"),
    "slope_percent": Axis(Number("%", -30, 30), (), "road slope (plant and ECU)"),
}
TOP_KEYS = ("cases", "grid", "random", "duration_s", "seed", "config", "scenario", "heatmap")


@dataclass(frozen=True)
class Task:
    """One in-process run: a point of the plan under one case."""

    index: int                 # point number (the same for every case)
    case: str
    values: dict[str, float]   # axis -> value
    plant_vehicle: VehicleConfig  # vehicle.yaml with the factors applied
    scenario: ScenarioConfig   # scenario.yaml with the plan's overrides and the slope
    seed: int


@dataclass(frozen=True)
class Plan:
    source: Path
    cases: tuple[str, ...]
    axes: tuple[str, ...]
    points: tuple[dict[str, float], ...]
    main_axes: tuple[str, ...]
    config: Config             # nominal vehicle (the ECU's model), scenario with overrides
    seed: int

    def tasks(self) -> list[Task]:
        """Every (point, case) run, point-major so a case pair finishes close together."""
        tasks = []
        for index, point in enumerate(self.points):
            vehicle = plant_vehicle(self.config.vehicle, point)
            scenario = self.config.scenario
            if "slope_percent" in point:
                scenario = scenario.model_copy(update={"slope_percent": point["slope_percent"]})
            tasks += [Task(index, case, point, vehicle, scenario, self.seed)
                      for case in self.cases]
        return tasks


def plant_vehicle(nominal: VehicleConfig, point: Mapping[str, float]) -> VehicleConfig:
    """vehicle.yaml for the plant at one point: every factor axis applied to its keys
    (unchecked here: `load_plan` checks every point's vehicle before anything runs)."""
    vehicle = nominal
    for name, value in point.items():
        for section, key in AXES[name].scales:
            part = getattr(vehicle, section)
            scaled = part.model_copy(update={key: getattr(part, key) * value})
            vehicle = vehicle.model_copy(update={section: scaled})
    return vehicle


def load_plan(path: Path | str) -> Plan:
    """Read, check and expand a plan file; ConfigError names the file and key."""
    source = Path(path)
    where = str(source)
    data = read_yaml(source)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: top level: expected a mapping of keys, got {data!r}")
    _no_unknown(data, TOP_KEYS, where, "")
    cases = _cases(data.get("cases"), where)
    axes, points = _points(data, where)
    seed = _leaf(data.get("seed", 0), Integer(0, 2**32 - 1), where, "seed")
    config = _config(data, source, where)
    plan = Plan(source, cases, axes, tuple(points), _main_axes(data, axes, where), config, seed)
    _check_points(plan, where)
    return plan


def _leaf(value: Any, leaf: Any, where: str, key: str) -> Any:
    """One value checked by a hevhil.config leaf, the error naming `key`."""
    return validate({key: value}, {key: leaf}, where)[key]


def _no_unknown(data: Mapping, allowed: tuple[str, ...] | dict, where: str, prefix: str) -> None:
    unknown = sorted(set(data) - set(allowed), key=str)
    if unknown:
        raise ConfigError(f"{where}: {prefix}{unknown[0]}: unknown key "
                          f"(expected one of {', '.join(allowed)})")


def _list(value: Any, where: str, key: str, min_len: int = 1) -> list:
    if not isinstance(value, list) or len(value) < min_len:
        raise ConfigError(f"{where}: {key}: expected a list of at least {min_len} "
                          f"value{'s' if min_len > 1 else ''}, got {value!r}")
    return value


def _cases(value: Any, where: str) -> tuple[str, ...]:
    known = load_dbc().cases  # the in-process runs encode with the shipped DBC
    if value is None:
        raise ConfigError(f"{where}: cases: missing value (a list of {', '.join(known)})")
    items = _list(value, where, "cases")
    cases = tuple(_leaf(v, Choice(*known), where, f"cases[{i}]") for i, v in enumerate(items))
    if len(set(cases)) != len(cases):
        raise ConfigError(f"{where}: cases: each case at most once, got {items!r}")
    return cases


def _points(data: Mapping, where: str) -> tuple[tuple[str, ...], list[dict[str, float]]]:
    if ("grid" in data) == ("random" in data):
        raise ConfigError(f"{where}: grid: give exactly one of grid or random")
    if "grid" in data:
        return _grid(data["grid"], where)
    return _random(data["random"], where)


def _axis_map(value: Any, where: str, key: str) -> Mapping:
    if not isinstance(value, Mapping) or not value:
        raise ConfigError(f"{where}: {key}: expected a mapping of axes "
                          f"({', '.join(AXES)}), got {value!r}")
    _no_unknown(value, AXES, where, f"{key}.")
    return value


def _grid(value: Any, where: str) -> tuple[tuple[str, ...], list[dict[str, float]]]:
    grid = _axis_map(value, where, "grid")
    levels = {}
    for name, items in grid.items():
        key = f"grid.{name}"
        levels[name] = [_leaf(v, AXES[name].leaf, where, f"{key}[{i}]")
                        for i, v in enumerate(_list(items, where, key))]
    axes = tuple(levels)
    return axes, [dict(zip(axes, combo, strict=True))
                  for combo in itertools.product(*levels.values())]


def _random(value: Any, where: str) -> tuple[tuple[str, ...], list[dict[str, float]]]:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: random: expected n, seed and axes, got {value!r}")
    _no_unknown(value, ("n", "seed", "axes"), where, "random.")
    n = _leaf(value.get("n"), Integer(1, 1_000_000), where, "random.n")
    seed = _leaf(value.get("seed"), Integer(0, 2**32 - 1), where, "random.seed")
    ranges = {}
    for name, bounds in _axis_map(value.get("axes"), where, "random.axes").items():
        key = f"random.axes.{name}"
        pair = _list(bounds, where, key, min_len=2)
        if len(pair) != 2:
            raise ConfigError(f"{where}: {key}: expected [low, high], got {pair!r}")
        low, high = (_leaf(v, AXES[name].leaf, where, f"{key}[{i}]") for i, v in enumerate(pair))
        if not low <= high:
            raise ConfigError(f"{where}: {key}: expected [low, high] with low <= high, "
                              f"got {pair!r}")
        ranges[name] = (low, high)
    rng = np.random.default_rng(seed)
    axes = tuple(ranges)
    draws = rng.uniform([lo for lo, _ in ranges.values()], [hi for _, hi in ranges.values()],
                        size=(n, len(axes)))
    return axes, [dict(zip(axes, map(float, row), strict=True)) for row in draws]


def _main_axes(data: Mapping, axes: tuple[str, ...], where: str) -> tuple[str, ...]:
    if "heatmap" not in data:
        return axes[:2]
    chosen = _list(data["heatmap"], where, "heatmap", min_len=2)
    for i, name in enumerate(chosen):
        _leaf(name, Choice(*axes), where, f"heatmap[{i}]")
    if len(chosen) != 2 or chosen[0] == chosen[1]:
        raise ConfigError(f"{where}: heatmap: expected two different axes, got {chosen!r}")
    return tuple(chosen)


def _config(data: Mapping[str, Any], source: Path, where: str) -> Config:
    folder = data.get("config")
    if folder is not None and not isinstance(folder, str):
        raise ConfigError(f"{where}: config: expected a folder name, got {folder!r}")
    base = load_config(None if folder is None else source.parent / folder)
    overrides = data.get("scenario", {})
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{where}: scenario: expected a mapping of scenario.yaml keys, "
                          f"got {overrides!r}")
    # each replaced value is checked by the scenario's own schema
    scenario = checked(ScenarioConfig, {**base.scenario.model_dump(), **overrides}, where,
                       "scenario.")
    if "duration_s" in data:
        scenario = checked(ScenarioConfig, {**scenario.model_dump(),
                                            "duration_s": data["duration_s"]}, where)
    check_across_files(base.vehicle, scenario, f"{where}: scenario")
    return Config(vehicle=base.vehicle, scenario=scenario, controllers=base.controllers,
                  folder=base.folder)


def _check_points(plan: Plan, where: str) -> None:
    """Every point's plant must still be a valid vehicle.yaml (e.g. mass in range)."""
    for i, point in enumerate(plan.points):
        shown = ", ".join(f"{k}={v:g}" for k, v in point.items())
        checked(VehicleConfig, plant_vehicle(plan.config.vehicle, point).model_dump(),
                f"{where}: point {i} ({shown})")
