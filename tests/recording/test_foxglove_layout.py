"""docs/foxglove-layout.json opens the 3D panel on the arena's channels and plots |T| of
every slave of the default fleet, on the keys Wingman publishes."""

from __future__ import annotations

import json
import re

from shared.fleet import DEFAULT_FLEET_PATH, load_fleet
from shared.keys import Keys
from shared.recording.foxglove import scene_topic, tf_topic
from tests.support.procs import ROOT


def test_the_layout_shows_the_arena_and_t_per_slave() -> None:
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    assert set(panels) == {layout["layout"]["first"], layout["layout"]["second"]}
    [three_d] = [c for k, c in panels.items() if k.startswith("3D!")]
    keys = Keys(load_fleet(DEFAULT_FLEET_PATH).zenoh.prefix)
    assert three_d["followTf"] == "world"
    assert set(three_d["topics"]) == {tf_topic(keys.prefix), scene_topic(keys.prefix)}
    [plot] = [c for k, c in panels.items() if k.startswith("Plot!")]
    plotted = [re.fullmatch(r'"([^"]+)"\.distance_m', p["value"]) for p in plot["paths"]]
    drones = [d.id for d in load_fleet(DEFAULT_FLEET_PATH).drones]
    assert [m.group(1) if m else None for m in plotted] == [
        keys.formation_status(d) for d in drones
    ]
