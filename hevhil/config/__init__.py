"""Load the YAML configuration of a run: vehicle, scenario and controllers, from one folder.

vehicle.yaml, scenario.yaml and controllers.yaml become typed, frozen models (`vehicle`,
`scenario`, `controllers`), read by attribute from here on. A bad file is one `ConfigError`
line naming the file and the dotted key (`hevhil.config.schema`). `load_yaml` checks the
plans (fault and sweep plans) against a dict schema and hands back a dict.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hevhil.config import controllers
from hevhil.config.controllers import ControllersConfig
from hevhil.config.paths import default_config_dir
from hevhil.config.scenario import ScenarioConfig
from hevhil.config.schema import (
    Boolean,
    Choice,
    Integer,
    Number,
    Points,
    SectionT,
    checked,
    validate,
)
from hevhil.config.vehicle import VehicleConfig
from hevhil.errors import ConfigError

__all__ = ["Boolean", "Choice", "Config", "Integer", "Number", "Points", "check_across_files",
           "load_config", "load_model", "load_yaml", "read_yaml", "validate"]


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


def load_yaml(path: Path | str, schema: Mapping[str, Any]) -> dict[str, Any]:
    """Read and validate one YAML file against a dict schema."""
    return validate(read_yaml(Path(path)), schema, str(path))


def load_model(path: Path | str, model: type[SectionT]) -> SectionT:
    """Read and validate one YAML file as a typed model."""
    return checked(model, read_yaml(Path(path)), str(path))


@dataclass(frozen=True)
class Config:
    """The three validated configuration files of one run."""

    vehicle: VehicleConfig
    scenario: ScenarioConfig
    controllers: ControllersConfig
    folder: Path

    def as_dict(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle.model_dump(), "scenario": self.scenario.model_dump(),
                "controllers": self.controllers.model_dump()}


CONFIG_FILES = ("vehicle", "scenario", "controllers")


def load_config(folder: Path | str | None = None) -> Config:
    """Load vehicle.yaml, scenario.yaml and controllers.yaml from one folder.

    A folder given by the user must hold all three files, so what runs is
    always what the folder says (no silent mixing with the defaults).
    """
    base = Path(folder) if folder is not None else default_config_dir()
    if not base.is_dir():
        raise ConfigError(f"{base}: config folder not found")
    vehicle = load_model(base / "vehicle.yaml", VehicleConfig)
    scenario = load_model(base / "scenario.yaml", ScenarioConfig)
    gains = load_model(base / "controllers.yaml", ControllersConfig)
    controllers.check(gains, str(base / "controllers.yaml"))
    check_across_files(vehicle, scenario, str(base / "scenario.yaml"))
    return Config(vehicle, scenario, gains, base)


def check_across_files(vehicle: VehicleConfig, scenario: ScenarioConfig, where: str) -> None:
    """What no single file's schema can see: the gearbox's ratio is for the scenario's gear."""
    box_gear, gear = vehicle.gearbox.gear, scenario.gear
    if box_gear != gear:
        raise ConfigError(f"{where}: gear: the vehicle's gearbox ratio is for gear {box_gear}, "
                          f"but the scenario asks for gear {gear}")
