"""``wingman compose``: the role module; the code is in :mod:`services.launcher.cmd_compose`."""

from services.launcher.cmd_compose import configure, run

__all__ = ["configure", "run"]
