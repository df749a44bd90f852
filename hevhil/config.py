"""Load and validate the YAML configuration (vehicle, scenario, controllers).

A schema is a nested dict whose leaves are `Number`, `Integer`, `Boolean`, `Choice`
or `Points`; nested dicts are sections. `load_yaml` checks a file against its
schema and raises `ConfigError` with a one-line message naming the file and the
dotted key: unknown keys, missing keys, wrong types and out-of-range values all
stop the program before anything runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hevhil.errors import ConfigError


@dataclass(frozen=True)
class Number:
    """A real number with a unit and an inclusive range."""

    unit: str = ""
    min: float = -math.inf
    max: float = math.inf

    def check(self, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Invalid(f"expected a number{self._range()}, got {value!r}")
        if not math.isfinite(value) or not self.min <= value <= self.max:
            raise _Invalid(f"expected a number{self._range()}, got {value!r}")
        return float(value)

    def _range(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.min) and math.isinf(self.max):
            return f" (in{unit})" if unit else ""
        return f" between {self.min:g} and {self.max:g}{unit}"


@dataclass(frozen=True)
class Integer:
    """A whole number in an inclusive range."""

    min: int = -(2**63)
    max: int = 2**63 - 1

    def check(self, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Invalid(f"expected a whole number between {self.min} and {self.max}, "
                           f"got {value!r}")
        if not self.min <= value <= self.max:
            raise _Invalid(f"expected a whole number between {self.min} and {self.max}, "
                           f"got {value!r}")
        return value


@dataclass(frozen=True)
class Boolean:
    """true or false."""

    def check(self, value: Any) -> bool:
        if not isinstance(value, bool):
            raise _Invalid(f"expected true or false, got {value!r}")
        return value


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings."""

    options: tuple[str, ...]

    def __init__(self, *options: str) -> None:
        object.__setattr__(self, "options", tuple(options))

    def check(self, value: Any) -> str:
        if value not in self.options:
            raise _Invalid(f"expected one of {', '.join(self.options)}, got {value!r}")
        return str(value)


@dataclass(frozen=True)
class Points:
    """A list of [x, y] pairs with x strictly increasing (a drive cycle, a map)."""

    x: Number
    y: Number
    min_len: int = 2

    def check(self, value: Any) -> list[tuple[float, float]]:
        if not isinstance(value, list) or len(value) < self.min_len:
            raise _Invalid(f"expected a list of at least {self.min_len} [x, y] pairs, "
                           f"got {value!r}")
        points: list[tuple[float, float]] = []
        for i, pair in enumerate(value):
            if not isinstance(pair, list) or len(pair) != 2:
                raise _Invalid(f"item {i}: expected an [x, y] pair, got {pair!r}")
            x, y = self._item(i, pair)
            if points and x <= points[-1][0]:
                raise _Invalid(f"item {i}: x must increase, got {x:g} after {points[-1][0]:g}")
            points.append((x, y))
        return points

    def _item(self, i: int, pair: list[Any]) -> tuple[float, float]:
        try:
            return self.x.check(pair[0]), self.y.check(pair[1])
        except _Invalid as exc:
            raise _Invalid(f"item {i}: {exc}") from None


class _Invalid(Exception):
    """A value does not fit its schema leaf (turned into ConfigError with the key)."""


def validate(data: Any, schema: Mapping[str, Any], where: str, prefix: str = "") -> dict:
    """Check `data` against `schema`; return a plain nested dict of checked values."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: {prefix or 'top level'}: expected a mapping of keys, "
                          f"got {data!r}")
    unknown = sorted(set(data) - set(schema), key=str)
    if unknown:
        raise ConfigError(f"{where}: {prefix}{unknown[0]}: unknown key "
                          f"(expected one of {', '.join(schema)})")
    checked: dict[str, Any] = {}
    for key, leaf in schema.items():
        if key not in data:
            raise ConfigError(f"{where}: {prefix}{key}: missing value")
        if isinstance(leaf, Mapping):
            checked[key] = validate(data[key], leaf, where, f"{prefix}{key}.")
            continue
        try:
            checked[key] = leaf.check(data[key])
        except _Invalid as exc:
            raise ConfigError(f"{where}: {prefix}{key}: {exc}") from None
    return checked


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; a missing or malformed file is a one-line ConfigError."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{path}:{line}: malformed YAML: {problem}") from None


def load_yaml(path: Path | str, schema: Mapping[str, Any]) -> dict:
    """Read and validate one YAML file against its schema."""
    return validate(read_yaml(Path(path)), schema, str(path))


@dataclass(frozen=True)
class Config:
    """The three validated configuration files of one run."""

    vehicle: dict
    scenario: dict
    controllers: dict
    folder: Path

    def as_dict(self) -> dict:
        return {"vehicle": self.vehicle, "scenario": self.scenario,
                "controllers": self.controllers}


CONFIG_FILES = ("vehicle", "scenario", "controllers")


def load_config(folder: Path | str | None = None) -> Config:
    """Load vehicle.yaml, scenario.yaml and controllers.yaml from one folder.

    A folder given by the user must hold all three files, so what runs is
    always what the folder says (no silent mixing with the defaults).
    """
    from hevhil.paths import default_config_dir
    from hevhil.schemas import controllers, scenario, vehicle

    base = Path(folder) if folder is not None else default_config_dir()
    if not base.is_dir():
        raise ConfigError(f"{base}: config folder not found")
    schemas = {"vehicle": vehicle.SCHEMA, "scenario": scenario.SCHEMA,
               "controllers": controllers.SCHEMA}
    loaded = {name: load_yaml(base / f"{name}.yaml", schemas[name]) for name in CONFIG_FILES}
    controllers.check(loaded["controllers"], str(base / "controllers.yaml"))
    check_across_files(loaded["vehicle"], loaded["scenario"], str(base / "scenario.yaml"))
    return Config(folder=base, **loaded)


def check_across_files(vehicle: Mapping[str, Any], scenario: Mapping[str, Any],
                       where: str) -> None:
    """What no single file's schema can see: the gearbox's ratio is for the scenario's gear."""
    box_gear, gear = vehicle["gearbox"]["gear"], scenario["gear"]
    if box_gear != gear:
        raise ConfigError(f"{where}: gear: the vehicle's gearbox ratio is for gear {box_gear}, "
                          f"but the scenario asks for gear {gear}")
