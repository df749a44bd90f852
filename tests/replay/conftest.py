"""One short lockstep case III run, recorded twice: the plant to MDF 4 (`run.mf4`), the ECU to
candump text (`run.log`), on a port of its own.

The scenario is the shipped one started at 18 km/h instead of standstill (the same 0.46 m/s^2
launch through 20 km/h), so the engine start, the slip and the lock fall in the first 2.5 s
and the run takes 3 s of simulated time, about a second of lockstep. Its configuration folder
is a copy of the shipped one in tmp; `changed_config` is another copy with one controller gain
changed, the GP-SMC's switching gain, which acts only while the clutch slips.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from hevhil.canio.bus import free_udp_port
from hevhil.config.paths import default_config_dir
from hevhil.harness.supervisor import Child, module_argv

DURATION_S = 3.0
DRIVE_CYCLE = [[0.0, 18.0], [1.2, 20.0], [6.2, 28.3]]
CHANGED_GAIN = ("surface", "chi_nm", 200.0)  # shipped: 150 Nm
NODE_TIMEOUT_S = 120.0


@dataclass(frozen=True)
class Recording:
    config: Path
    mf4: Path  # the plant's log: its frames and the ECU's it received
    log: Path  # the ECU's log of the same run: its frames and the plant's


def short_config(folder: Path) -> Path:
    shutil.copytree(default_config_dir(), folder)
    scenario = folder / "scenario.yaml"
    values = yaml.safe_load(scenario.read_text(encoding="utf-8"))
    values.update(drive_cycle=DRIVE_CYCLE, duration_s=DURATION_S)
    scenario.write_text(yaml.safe_dump(values), encoding="utf-8")
    return folder


def bus_flags(port: int) -> list[str]:
    return ["-i", "udp_multicast", "--bus-kwargs", f"port={port}"]


@pytest.fixture(scope="session")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    folder = tmp_path_factory.mktemp("recorded")
    config = short_config(folder / "config")
    mf4, log = folder / "run.mf4", folder / "run.log"
    run = [*bus_flags(free_udp_port()), "--clock", "lockstep", "--case", "III",
           "--config", str(config)]
    ecu = Child("ecu", module_argv("ecu_node", *run, "--log", str(log)))
    plant = Child("plant", module_argv("plant_node", *run, "--log", str(mf4)))
    try:
        for child in (plant, ecu):
            assert child.wait(NODE_TIMEOUT_S) == 0, child.tail()
    finally:
        for child in (plant, ecu):
            child.stop()
    return Recording(config, mf4, log)


@pytest.fixture(scope="session")
def changed_config(recording: Recording, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("changed") / "config"
    shutil.copytree(recording.config, folder)
    controllers = folder / "controllers.yaml"
    values = yaml.safe_load(controllers.read_text(encoding="utf-8"))
    section, key, value = CHANGED_GAIN
    assert values[section][key] != value
    values[section][key] = value
    controllers.write_text(yaml.safe_dump(values), encoding="utf-8")
    return folder
