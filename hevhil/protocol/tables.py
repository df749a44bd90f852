"""The DBC value tables the nodes' code switches on, as typed enums, checked against the DBC.

The ECU's mode machine and both nodes' clutch logic branch on these names, so they are code,
not data: `load_dbc` compares each with the DBC's table of that signal and refuses, in one line,
a DBC whose table is another (a mode renumbered, a state added) before anything runs. The
Case table is not here: the cases are data, read from the DBC (`Dbc.cases`).
"""

from __future__ import annotations

from enum import IntEnum


class DriveMode(IntEnum):
    """ECU_Command DriveMode: the ECU's mode machine (`ecu_node.mode_manager`)."""

    EV = 0
    ENGINE_START = 1
    SPEED_SYNC = 2
    CLUTCH_SLIP = 3
    CLUTCH_LOCK = 4
    HYBRID = 5
    SAFE = 6


class ClutchState(IntEnum):
    """PLANT_Speeds ClutchState: the plant's clutch, as the ECU reads it."""

    UNLOCKED = 0
    SLIPPING = 1
    LOCKED = 2


TYPED_TABLES: dict[str, type[IntEnum]] = {"DriveMode": DriveMode, "ClutchState": ClutchState}
