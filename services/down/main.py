"""``wingman down``: the role module; the code is in :mod:`services.launcher.cmd_down`."""

from services.launcher.cmd_down import configure, run

__all__ = ["configure", "run"]
