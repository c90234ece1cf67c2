"""``wingman logs``: see :mod:`services.launcher.cmd_logs`."""
