"""hevhil: a real-time HIL emulator over CAN for a parallel HEV clutch-slip study."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hevhil")
except PackageNotFoundError:  # a source tree on the path, not installed: no version to tell
    __version__ = "unknown"
