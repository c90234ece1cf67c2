"""``wingman ps``: see :mod:`services.launcher.cmd_ps`."""
