"""Every shape on every side behind a master heading into every quadrant (slow: six worlds).

The default suite covers each shape on both sides and each quadrant
(``test_chain.py``, ``test_paper_trials.py``); this sweep flies the whole cross
product. Per (shape, side), one world of four still masters far apart, heading
45°, 135°, -135° and -45°, each with one slave that starts a metre short of its
place and 15° off; judged on the truth, the quadrilateral must be the shape.

Run it with ``pytest -m slow``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from shared.models import FormationShapeName, FormationSpec, Side
from tests.support.shapes import shape_problems
from tests.support.world import BodyAt, DroneAt, World, beside

pytestmark = [pytest.mark.integration, pytest.mark.slow]

HEADINGS = [45.0, 135.0, -135.0, -45.0]
#: Where each master stands, m: far enough apart that the slaves never meet.
PLACES = [(5.0, 5.0), (-5.0, 5.0), (-5.0, -5.0), (5.0, -5.0)]
#: shape -> (master span Lp, slave span Lq, L), m.
SHAPES = {"rectangle": (0.5, 0.5, 2.0), "square": (1.0, 1.0, 1.0), "trapezoid": (1.0, 0.6, 1.5)}


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_every_quadrant(
    tmp_path: Path, zenoh_router: str, shape: FormationShapeName, side: Side
) -> None:
    lp, lq, big_l = SHAPES[shape]
    masters = [
        BodyAt("pointer" if i == 0 else f"m{i + 1}", (x, y, 1.0), heading, lp)
        for i, (heading, (x, y)) in enumerate(zip(HEADINGS, PLACES, strict=True))
    ]
    drones = [
        DroneAt(f"d{i + 1}", beside(m.at, m.yaw_deg, side, big_l + 1.0), m.yaw_deg - 75.0, lq)
        for i, m in enumerate(masters)
    ]
    specs = {
        d.id: FormationSpec(
            master=m.id,
            shape=shape,
            distance_m=big_l,
            master_span_m=lp,
            slave_span_m=lq,
            side=side,
        )
        for d, m in zip(drones, masters, strict=True)
    }
    with World(tmp_path, zenoh_router, drones, masters) as w:
        w.take_off()
        for ident, spec in specs.items():
            w.assign(ident, spec)
        w.wait_converged(specs, timeout=40, hold_s=2.0)
        for ident, spec in specs.items():
            problems = shape_problems(w.segment(spec.master), w.segment(ident), spec)
            assert not problems, (ident, spec.master, problems)
