"""``wingman logs``: the role module; the code is in :mod:`services.launcher.cmd_logs`."""

from services.launcher.cmd_logs import configure, run

__all__ = ["configure", "run"]
