"""A controller's law and guards assume its drone's airframe from the fleet file.

Retuning a drone's simulated airframe (``sim.drone.dynamics``, ``sim.overrides``)
retunes what its controller predicts and guards with; nothing keeps older numbers.
"""

from __future__ import annotations

import time

import pytest

from services.controller.loop import Controller
from shared.airframe import Airframe
from shared.bus import Bus
from shared.fleet import Fleet
from shared.laws.default import DefaultLaw
from shared.models import FormationAssignment, FormationSpec

pytestmark = pytest.mark.integration


def test_law_and_guards_take_the_drones_airframe(bus: Bus) -> None:
    fleet = Fleet.model_validate(
        {
            "drones": [{"id": "d1", "address": "127.0.1.1"}, {"id": "d2", "address": "127.0.1.2"}],
            "bodies": [{"id": "pointer"}],
            "control": {"control_rate_hz": 25},
            "sim": {
                "drone": {"dynamics": {"drag_tau_s": 2.0}},
                "overrides": {"d2": {"dynamics": {"dead_time_ms": 130, "vz_max_m_s": 1.0}}},
            },
        }
    )
    expected = Airframe(drag_tau_s=2.0, dead_time_ms=130.0, vz_max_m_s=1.0)
    controller = Controller(bus, fleet, "d2")
    assert controller.airframe == expected == fleet.airframe("d2")
    assert controller._guard.airframe == expected
    assert controller._guard.reaction_s == pytest.approx(0.13 + 1 / 25)

    spec = FormationSpec(master="pointer", shape="rectangle", distance_m=2.0, law="default")
    assignment = FormationAssignment(
        drone="d2", revision=1, spec=spec, assigned_at_ns=time.time_ns(), assigned_by="test"
    )
    assert controller.assignments.put(assignment.model_dump_json().encode())
    controller.tick(frame=False)
    assert controller._tracker is not None
    law = controller._tracker.law
    assert isinstance(law, DefaultLaw) and law.params.airframe == expected
