"""``wingman experiment``: the paper's trials and two of ours, flown end to end on the
simulated fleet, recorded, reported and set beside the paper's numbers.

- :mod:`services.experiment.scenarios` — each experiment as data (pure);
- :mod:`services.experiment.graph` — one run's fleet file and process graph;
- :mod:`services.experiment.runner` — one run end to end (the master's motion played
  live by :mod:`services.sim.live_pointer`);
- :mod:`services.experiment.results` — the combined table, page and summary;
- :mod:`services.experiment.main` — the role.

See ``docs/experiments.md``.
"""
