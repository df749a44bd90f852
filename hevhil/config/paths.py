"""Where the shipped DBC and default configuration live: the package's data
(`importlib.resources`), in a source checkout and in an installed wheel alike.

In a checkout `hevhil/data/` links to `dbc/` and `config/` at the top of the repository,
so there is one copy of each file; a wheel carries them as package data. The environment
variables HEVHIL_DBC and HEVHIL_CONFIG override both.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

DBC_NAME = "hev_powertrain.dbc"


def _data(name: str) -> Path:
    # hevhil is installed as files (no zip), so the resource is a file; resolved, it names
    # the checkout's own dbc/ and config/ rather than the links to them
    return Path(str(files("hevhil") / "data" / name)).resolve()


def default_dbc_path() -> Path:
    """The DBC every node loads unless told otherwise."""
    if os.environ.get("HEVHIL_DBC"):
        return Path(os.environ["HEVHIL_DBC"])
    return _data(DBC_NAME)


def default_config_dir() -> Path:
    """The folder holding vehicle.yaml, scenario.yaml and controllers.yaml."""
    if os.environ.get("HEVHIL_CONFIG"):
        return Path(os.environ["HEVHIL_CONFIG"])
    return _data("config")


def shown(path: Path | str) -> str:
    """`path` as a user reads it: relative (./dbc/...) when it lies under the working folder."""
    path = Path(path)
    try:
        return f"./{path.resolve().relative_to(Path.cwd().resolve())}"
    except (ValueError, OSError):
        return str(path)
