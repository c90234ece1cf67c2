"""The navdata start-up sequence and link state, with a hand-driven clock."""

from __future__ import annotations

from services.gateway.link import NAVDATA_DEMO_CONFIG, LinkPhase, NavdataLink
from shared.ardrone import ControlMode, Ctrl, DroneState, Navdata, NavdataDemo

BOOT = Navdata(DroneState.NAVDATA_BOOTSTRAP, 1)
DEMO = Navdata(DroneState.NAVDATA_DEMO, 2, demo=NavdataDemo())
ACKED = Navdata(DroneState.NAVDATA_DEMO | DroneState.COMMAND, 3, demo=NavdataDemo())


def test_start_packets_every_second_until_navdata() -> None:
    link = NavdataLink()
    sent = [t / 10 for t in range(0, 35) if link.poll(t / 10).send_start]
    assert sent == [0.0, 1.0, 2.0, 3.0]
    assert not link.up
    link.on_navdata(BOOT, 3.5)
    assert link.up and link.phase is LinkPhase.BOOTSTRAP
    assert not any(link.poll(3.5 + t / 100).send_start for t in range(40))


def test_bootstrap_asks_for_demo_then_acks_the_command_bit() -> None:
    link = NavdataLink(config_interval_s=0.5)
    link.poll(0.0)
    assert link.on_navdata(BOOT, 0.1) == [NAVDATA_DEMO_CONFIG]
    assert link.on_navdata(BOOT, 0.2) == []  # not before config_interval_s
    assert link.on_navdata(BOOT, 0.65) == [NAVDATA_DEMO_CONFIG]
    assert NAVDATA_DEMO_CONFIG.encode(7) == b'AT*CONFIG=7,"general:navdata_demo","TRUE"\r'
    assert link.on_navdata(ACKED, 0.7) == [Ctrl(ControlMode.ACK_CONTROL_MODE, 0)]
    assert Ctrl(ControlMode.ACK_CONTROL_MODE, 0).encode(8) == b"AT*CTRL=8,5,0\r"
    assert link.on_navdata(DEMO, 0.8) == []
    assert link.phase is LinkPhase.DEMO


def test_silence_of_500_ms_loses_the_link_and_restarts_the_sequence() -> None:
    link = NavdataLink(lost_after_s=0.5)
    link.poll(0.0)
    link.on_navdata(DEMO, 1.0)
    assert link.session == 0
    assert not link.poll(1.5).lost
    poll = link.poll(1.51)
    assert poll.lost and poll.send_start
    assert link.phase is LinkPhase.STARTING and link.session == 1 and link.losses == 1
    assert not link.poll(2.0).send_start and link.poll(2.51).send_start
    # Back in bootstrap the CONFIG goes out again at once.
    assert link.on_navdata(BOOT, 2.6) == [NAVDATA_DEMO_CONFIG]
    assert link.up
