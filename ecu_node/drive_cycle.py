"""The drive cycle the driver follows: the shared interpolator (`hevhil.drive_cycle`), under the
name the controller modules import it by."""

from hevhil.drive_cycle import DriveCycle

__all__ = ["DriveCycle"]
