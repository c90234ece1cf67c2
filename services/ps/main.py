"""``wingman ps``: the role module; the code is in :mod:`services.launcher.cmd_ps`."""

from services.launcher.cmd_ps import configure, run

__all__ = ["configure", "run"]
