"""The drive cycle the driver follows: the shared interpolator (`hevhil.runtime.drive_cycle`),
under the name the controller modules import it by."""

from hevhil.runtime.drive_cycle import DriveCycle

__all__ = ["DriveCycle"]
