"""Tests of services.controller.guards: separation and geofence."""

from __future__ import annotations

import math

from services.controller.guards import command_world, geofence_breach, separation_conflict

BOX = ((-3.0, -3.0, 0.2), (3.0, 3.0, 2.5))


def test_command_world_rotates_by_yaw() -> None:
    a, climb = command_world((1.0, 0.0, 0.5, 0.0), math.pi / 2, _model())
    assert abs(a[0]) < 1e-9 and a[1] > 2.0
    assert climb == 0.35


def _model():
    from services.controller.guards import GuardModel

    return GuardModel()


def test_far_bodies_are_no_conflict() -> None:
    assert (
        separation_conflict((0, 0, 1), (0, 0, 0), (1, 0, 0, 0), 0.0, [("d2", (0.6, 0, 1))], 0.5)
        == ""
    )


def test_closing_on_a_near_body_is_cut() -> None:
    # Commanded forward (+x world at yaw 0) toward a body 0.4 m ahead.
    reason = separation_conflict(
        (0, 0, 1), (0, 0, 0), (0.5, 0, 0, 0), 0.0, [("d2", (0.4, 0, 1))], 0.5
    )
    assert reason == "separation: d2 at 0.40 m (< 0.50 m)"
    # Already drifting toward it, even with no command.
    assert separation_conflict(
        (0, 0, 1), (0.1, 0, 0), (0, 0, 0, 0), 0.0, [("d2", (0.4, 0, 1))], 0.5
    )


def test_moving_away_from_a_near_body_is_allowed() -> None:
    assert (
        separation_conflict((0, 0, 1), (0, 0, 0), (-0.5, 0, 0, 0), 0.0, [("d2", (0.4, 0, 1))], 0.5)
        == ""
    )
    # Climbing away from a body below.
    assert (
        separation_conflict((0, 0, 1), (0, 0, 0), (0, 0, 0.5, 0), 0.0, [("d2", (0, 0, 0.7))], 0.5)
        == ""
    )


def test_geofence_inside_is_fine() -> None:
    assert geofence_breach((0, 0, 1), (0, 0, 0), (1, 0, 0, 0), 0.0, *BOX) == ""


def test_geofence_cuts_before_the_boundary() -> None:
    # 1.5 m/s toward +x from 2.5 m: would stop past 3 m.
    reason = geofence_breach((2.5, 0, 1), (1.5, 0, 0), (0.5, 0, 0, 0), 0.0, *BOX)
    assert reason.startswith("geofence: would leave the box through +x")
    # Slowly, far from it: fine.
    assert geofence_breach((1.0, 0, 1), (0.3, 0, 0), (0.2, 0, 0, 0), 0.0, *BOX) == ""


def test_geofence_at_the_boundary_allows_only_inward() -> None:
    at_edge = (2.99, 0, 1)
    assert geofence_breach(at_edge, (0, 0, 0), (0.3, 0, 0, 0), 0.0, *BOX)
    assert geofence_breach(at_edge, (0, 0, 0), (-0.3, 0, 0, 0), 0.0, *BOX) == ""
    # Outside already: heading back in is allowed, further out is not.
    out = (3.5, 0, 1)
    assert geofence_breach(out, (0, 0, 0), (-0.3, 0, 0, 0), 0.0, *BOX) == ""
    assert geofence_breach(out, (0, 0, 0), (0.3, 0, 0, 0), 0.0, *BOX)


def test_geofence_floor_and_body_frame() -> None:
    assert "-z" in geofence_breach((0, 0, 0.25), (0, 0, -0.3), (0, 0, -1.0, 0), 0.0, *BOX)
    # Facing -y (yaw -90°), a forward command heads for -y.
    assert "-y" in geofence_breach((0, -2.9, 1), (0, -0.5, 0), (1.0, 0, 0, 0), -math.pi / 2, *BOX)
