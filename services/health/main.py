"""``wingman health``: the role module; the code is in :mod:`services.launcher.cmd_health`."""

from services.launcher.cmd_health import configure, run

__all__ = ["configure", "run"]
