"""Schema of config/scenario.yaml: the drive cycle and the mode-transition settings."""

from __future__ import annotations

from typing import Annotated

from hevhil.config.schema import Integer, Number, Points, Section


class ScenarioConfig(Section):
    """scenario.yaml."""

    duration_s: Annotated[float, Number("s", 0.1, 3600)]
    drive_cycle: Annotated[list[tuple[float, float]],
                           Points(x=Number("s", 0, 3600), y=Number("km/h", 0, 100))]
    v_e_max_kmh: Annotated[float, Number("km/h", 1, 100)]
    hysteresis_kmh: Annotated[float, Number("km/h", 0, 20)]
    gear: Annotated[int, Integer(1, 6)]
    slope_percent: Annotated[float, Number("%", -30, 30)]
