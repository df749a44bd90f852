"""Fixtures of the plant tests: the shipped vehicle.yaml as the typed model the plant takes."""

from __future__ import annotations

from pathlib import Path

import pytest

from hevhil.config import load_model
from hevhil.config.vehicle import VehicleConfig

VEHICLE_YAML = Path(__file__).resolve().parents[2] / "config" / "vehicle.yaml"


@pytest.fixture(scope="session")
def vehicle() -> VehicleConfig:
    """The shipped vehicle.yaml (frozen: a test that needs other values uses `changed`)."""
    return load_model(VEHICLE_YAML, VehicleConfig)
