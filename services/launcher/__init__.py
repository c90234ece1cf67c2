"""``wingman up``: the compose-style launcher that runs the Wingman process graph.

Modules: ``compose`` (the file), ``expand`` (per-drone expansion), ``health``
(probes), ``process`` and ``sentinel`` (children that never outlive us),
``supervisor`` (lifecycle), ``output`` (log lines), ``state`` (what ``ps``,
``down`` and ``logs`` read), ``main`` (``up``), ``cmd_*`` (the other commands),
``docker`` (``compose --docker``).
"""
