"""The REF bits a gateway holds, FTRIM before take-off, emergency toggles, COMWDG."""

from __future__ import annotations

from services.gateway.flight import Flight
from shared.ardrone import Comwdg, DroneState, Ftrim, Ref

LANDED = DroneState.NAVDATA_DEMO
FLYING = DroneState.NAVDATA_DEMO | DroneState.FLY
EMERGENCY = DroneState.NAVDATA_DEMO | DroneState.EMERGENCY


def test_no_ref_until_the_state_is_known_then_adopt_fly() -> None:
    flight = Flight()
    assert flight.ref() is None
    flight.on_state(FLYING, 0.0)
    assert flight.ref() == Ref(takeoff=True)  # a restarted gateway keeps a flying drone up
    flight = Flight()
    flight.on_state(LANDED, 0.0)
    assert flight.ref() == Ref(takeoff=False)


def test_takeoff_trims_first_when_landed_and_holds_bit_9() -> None:
    flight = Flight()
    flight.on_state(LANDED, 0.0)
    assert flight.on_mode("takeoff", 0.1) == [Ftrim()]
    assert flight.ref() == Ref(takeoff=True)
    assert flight.ref() == Ref(takeoff=True)  # repeated
    flight.on_state(FLYING, 0.2)
    assert flight.on_mode("takeoff", 0.3) == []  # never trim in the air
    assert flight.on_mode("land", 0.4) == []
    assert flight.ref() == Ref(takeoff=False)


def test_takeoff_without_navdata_does_not_trim() -> None:
    flight = Flight()
    assert flight.on_mode("takeoff", 0.0) == []
    assert flight.ref() == Ref(takeoff=True)


def test_emergency_sets_bit_8_once_then_clears_it() -> None:
    flight = Flight()
    flight.on_state(FLYING, 0.0)
    flight.on_mode("takeoff", 0.0)
    flight.on_mode("emergency", 0.1)
    assert flight.ref() == Ref(takeoff=False, emergency=True)
    assert flight.ref() == Ref(takeoff=False, emergency=False)
    flight.on_mode("emergency", 0.15)  # repeated command: no second toggle
    assert flight.ref() == Ref(takeoff=False)
    flight.on_state(EMERGENCY, 0.2)
    flight.on_mode("emergency", 0.3)  # already in emergency: nothing
    assert flight.ref() == Ref(takeoff=False)
    assert flight.stats.emergency_toggles == 1


def test_reset_toggles_only_when_the_drone_reports_emergency() -> None:
    flight = Flight()
    flight.on_mode("reset", 0.0)
    assert flight.ref() == Ref(takeoff=False)  # state unknown: wait
    flight.on_state(LANDED, 0.1)
    assert flight.ref() == Ref(takeoff=False)  # not in emergency: nothing to reset
    flight.on_mode("reset", 0.2)
    flight.on_state(EMERGENCY, 0.3)
    assert flight.ref() == Ref(takeoff=False)  # a past reset does not undo a new emergency
    flight.on_mode("reset", 0.35)
    assert flight.ref() == Ref(takeoff=False, emergency=True)
    assert flight.ref() == Ref(takeoff=False)
    flight.on_state(LANDED, 0.4)
    flight.on_state(LANDED, 2.0)
    assert flight.ref() == Ref(takeoff=False)
    assert flight.stats.emergency_toggles == 1


def test_reset_waiting_for_navdata_toggles_when_emergency_shows() -> None:
    flight = Flight()
    flight.on_mode("reset", 0.0)
    flight.on_state(EMERGENCY, 0.1)
    assert flight.ref() == Ref(takeoff=False, emergency=True)


def test_an_unconfirmed_toggle_is_retried_a_few_times() -> None:
    flight = Flight(toggle_retry_s=1.0, max_toggles=3)
    flight.on_state(LANDED, 0.0)
    flight.on_mode("emergency", 0.0)
    assert flight.ref() is not None and flight.stats.emergency_toggles == 1
    flight.on_state(LANDED, 0.5)  # too early to call it lost
    assert flight.ref() == Ref(takeoff=False)
    flight.on_state(LANDED, 1.1)
    assert flight.ref() == Ref(takeoff=False, emergency=True)
    flight.on_state(LANDED, 2.2)
    flight.on_state(LANDED, 3.3)
    flight.on_state(LANDED, 4.4)
    assert flight.stats.emergency_toggles == 3


def test_emergency_clears_the_takeoff_bit_so_reset_stays_landed() -> None:
    flight = Flight()
    flight.on_state(FLYING, 0.0)
    assert flight.ref() == Ref(takeoff=True)
    flight.on_state(EMERGENCY, 0.1)  # e.g. the firmware cut the motors itself
    assert flight.ref() == Ref(takeoff=False)


def test_com_watchdog_asks_for_comwdg() -> None:
    flight = Flight()
    assert flight.on_state(LANDED | DroneState.COM_WATCHDOG, 0.0) == [Comwdg()]
    assert flight.on_state(LANDED, 0.1) == []
    assert flight.stats.comwdgs == 1
