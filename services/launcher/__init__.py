"""``wingman up``: the compose-style launcher that runs the Wingman process graph.

The file: ``interpolate`` (``${...}``), ``compose`` (the checked model, read
with its lines by ``shared.config_file``), ``expand`` (profiles and per-drone
expansion), ``project`` (options to a plan). Running it: ``process`` and ``sentinel``
(children that never outlive the launcher), ``health`` (probes),
``supervisor`` (lifecycle), ``output`` (log lines), ``hooks`` (land the fleet),
``state`` (the typed run state ``ps``, ``down`` and ``logs`` read). For programs
that fly the graph (``wingman demo``, ``wingman experiment``): ``graph``, a
library (``wingman up`` as a child, watched and stopped). Commands: ``main``
(``up``), ``cmd_ps``, ``cmd_down``, ``cmd_logs``, ``cmd_compose`` (with
``docker``), ``cmd_health``: ``wingman``'s role table (``services/cli.py``)
names them directly.
"""
