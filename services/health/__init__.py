"""``wingman health``: see :mod:`services.launcher.cmd_health`."""
