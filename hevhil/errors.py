"""The exception tree of hevhil.

    HevhilError                  base of every error hevhil raises on purpose
     +-- ConfigError (ValueError)   a YAML file, key or value that cannot be used
     +-- DbcError (ValueError)      a DBC file that is missing or does not fit the nodes
     +-- BusError (OSError)         a CAN bus that cannot be opened or has gone away
     +-- LogError (ValueError)      a frame log that cannot be written or read

Each message is one line that names what and where, so the command line can print
it as it is and exit with status 2 (no traceback unless --debug).
"""

from __future__ import annotations


class HevhilError(Exception):
    """Base class of hevhil's own errors."""


class ConfigError(HevhilError, ValueError):
    """A configuration file, key or value is unusable."""


class DbcError(HevhilError, ValueError):
    """The DBC file is missing, unreadable or lacks what a node needs."""


class BusError(HevhilError, OSError):
    """A CAN bus cannot be opened or failed while in use."""


class LogError(HevhilError, ValueError):
    """A frame log that cannot be written or read (unknown format, unwritable folder, a
    missing extra, a corrupt file)."""
