"""FLU -> PCMD mapping, clamping, defensive hover, and command staleness."""

from __future__ import annotations

import logging
import math

import pytest

from services.gateway.commands import CommandSlot, clamp_unit, pcmd_for, pcmd_from_u
from shared.ardrone import Pcmd, PcmdFlag
from shared.models import FlightCommand, FlightMode

MS = 1_000_000


def command(mode: FlightMode = "move", u=(0.0, 0.0, 0.0, 0.0), stamp_ns: int = 0, seq: int = 1):
    return FlightCommand(drone="d1", seq=seq, stamp_ns=stamp_ns, mode=mode, u=u, source="test")


@pytest.mark.parametrize(
    ("u", "expected"),
    [
        ((0.5, 0, 0, 0), (0.0, -0.5, 0.0, 0.0)),  # forward: nose down
        ((0, 0.5, 0, 0), (-0.5, 0.0, 0.0, 0.0)),  # left: bank left
        ((0, 0, 0.5, 0), (0.0, 0.0, 0.5, 0.0)),  # up: climb
        ((0, 0, 0, 0.5), (0.0, 0.0, 0.0, -0.5)),  # CCW: negative (clockwise-positive) yaw
        ((-1, -1, -1, -1), (1.0, 1.0, -1.0, 1.0)),
    ],
)
def test_flu_maps_to_ardrone_signs(u, expected) -> None:
    pcmd = pcmd_from_u(u)
    assert pcmd.progressive and pcmd.flag == PcmdFlag.PROGRESSIVE
    assert (pcmd.roll, pcmd.pitch, pcmd.gaz, pcmd.yaw) == expected


def test_values_are_clamped_and_negative_zero_is_zero() -> None:
    pcmd = pcmd_from_u((3.0, -7.0, 1.5, -2.0))
    assert (pcmd.roll, pcmd.pitch, pcmd.gaz, pcmd.yaw) == (1.0, -1.0, 1.0, 1.0)
    assert clamp_unit(-0.0) == 0.0 and math.copysign(1.0, clamp_unit(-0.0)) == 1.0
    # No -0.0 reaches the wire (it would encode as -2147483648).
    assert b"-2147483648" not in pcmd_from_u((0.5, 0.0, 0.0, 0.0)).encode(1)


@pytest.mark.parametrize(
    "u",
    [(math.nan, 0, 0, 0), (0, math.inf, 0, 0), (0, 0, 0, -math.inf), (0.1, 0.2), ("a", 0, 0, 0)],
)
def test_non_finite_or_malformed_u_hovers_and_logs(u, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        assert pcmd_from_u(u) == Pcmd.hover()
    assert "hovering" in caplog.text


def test_zero_u_and_other_modes_hover() -> None:
    assert pcmd_from_u((0.0, 0.0, 0.0, 0.0)) == Pcmd.hover()
    assert pcmd_for(None) == Pcmd.hover()
    for mode in ("hover", "takeoff", "land", "emergency", "reset"):
        assert pcmd_for(command(mode, (0.5, 0.5, 0.5, 0.5))) == Pcmd.hover()
    assert pcmd_for(command("move", (0.5, 0, 0, 0))).progressive


def test_a_command_is_stale_by_its_stamp_or_by_its_time_held() -> None:
    slot = CommandSlot(300 * MS)
    wall, mono = 10_000 * MS, 50_000 * MS
    assert slot.current(mono, wall) is None
    cmd = command(stamp_ns=wall)
    assert slot.offer(cmd, mono)
    assert slot.current(mono + 300 * MS, wall + 300 * MS) is cmd
    assert slot.current(mono + 301 * MS, wall) is None  # held too long
    assert slot.current(mono, wall + 301 * MS) is None  # stamped too long ago
    old = command(stamp_ns=wall - 400 * MS, seq=2)
    slot2 = CommandSlot(300 * MS)
    slot2.offer(old, mono)
    assert slot2.current(mono, wall) is None  # stale on arrival


def test_a_future_stamp_still_expires_on_the_monotonic_clock() -> None:
    slot = CommandSlot(300 * MS)
    slot.offer(command(stamp_ns=10**18), 0)
    assert slot.current(299 * MS, 0) is not None
    assert slot.current(301 * MS, 0) is None


def test_out_of_order_commands_are_dropped() -> None:
    slot = CommandSlot(300 * MS)
    newer = command(stamp_ns=2_000, seq=2)
    assert slot.offer(newer, 0)
    assert not slot.offer(command(stamp_ns=1_000, seq=1), 0)
    assert slot.held is not None and slot.held.command is newer
    assert slot.out_of_order == 1
    assert slot.offer(command(stamp_ns=2_000, seq=3), 0)  # same stamp: later arrival wins
    with pytest.raises(ValueError):
        CommandSlot(0)
