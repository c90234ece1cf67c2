"""The navdata link's start packets, mode and loss, with a hand-driven clock."""

from __future__ import annotations

from services.gateway.link import LinkPhase, NavdataLink
from shared.ardrone import DroneState, Navdata, NavdataDemo

BOOT = Navdata(DroneState.NAVDATA_BOOTSTRAP, 1)
DEMO = Navdata(DroneState.NAVDATA_DEMO, 2, demo=NavdataDemo())
FULL = Navdata(DroneState(0), 3, demo=NavdataDemo(), unknown_options=(1, 2, 3))


def test_start_packets_every_second_until_navdata() -> None:
    link = NavdataLink()
    sent = [t / 10 for t in range(0, 35) if link.poll(t / 10).send_start]
    assert sent == [0.0, 1.0, 2.0, 3.0]
    assert not link.up
    link.on_navdata(BOOT, 3.5)
    assert link.up and link.phase is LinkPhase.BOOTSTRAP
    assert not any(link.poll(3.5 + t / 100).send_start for t in range(40))


def test_the_phase_is_the_packets_navdata_mode() -> None:
    link = NavdataLink()
    link.poll(0.0)
    for packet, phase in (
        (BOOT, LinkPhase.BOOTSTRAP),
        (FULL, LinkPhase.FULL),
        (DEMO, LinkPhase.DEMO),
    ):
        link.on_navdata(packet, 0.1)
        assert link.phase is phase
    # A packet without the demo option is bootstrap whatever its bits say.
    link.on_navdata(Navdata(DroneState.NAVDATA_DEMO, 4), 0.2)
    assert link.phase is LinkPhase.BOOTSTRAP


def test_silence_of_500_ms_loses_the_link_and_starts_a_new_session() -> None:
    link = NavdataLink(lost_after_s=0.5)
    link.poll(0.0)
    link.on_navdata(DEMO, 1.0)
    assert link.session == 0
    assert not link.poll(1.5).lost
    poll = link.poll(1.51)
    assert poll.lost and poll.send_start
    assert link.phase is LinkPhase.STARTING and link.session == 1 and link.losses == 1
    assert not link.poll(2.0).send_start and link.poll(2.51).send_start
    link.on_navdata(BOOT, 2.6)
    assert link.up
