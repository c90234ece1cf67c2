"""``wingman down``: see :mod:`services.launcher.cmd_down`."""
