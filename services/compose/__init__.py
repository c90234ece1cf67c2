"""``wingman compose``: see :mod:`services.launcher.cmd_compose`."""
