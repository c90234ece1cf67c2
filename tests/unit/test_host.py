"""shared/host.py: loopback addresses for simulated drones."""

from __future__ import annotations

import ipaddress

from shared.host import PER_BLOCK, bindable, loopback_block


def test_a_fleet_past_one_block_goes_on_in_the_next() -> None:
    """500 drones (the fleet issue's too-large fleet) get 500 distinct bindable addresses."""
    addresses = loopback_block(500)
    assert len(set(addresses)) == 500
    parsed = [ipaddress.IPv4Address(a) for a in addresses]
    assert all(a in ipaddress.IPv4Network("127.0.0.0/16") for a in parsed)
    blocks = sorted({a.split(".")[2] for a in addresses}, key=int)
    assert len(blocks) == 2 and int(blocks[1]) == int(blocks[0]) + 1
    assert addresses[PER_BLOCK - 1].endswith(f".{PER_BLOCK}")
    assert addresses[PER_BLOCK].endswith(".1")
    assert bindable(addresses[-1], (5556, 5554))


def test_a_small_fleet_is_one_block() -> None:
    addresses = loopback_block(3)
    assert len({a.rsplit(".", 1)[0] for a in addresses}) == 1
    assert [a.rsplit(".", 1)[1] for a in addresses] == ["1", "2", "3"]
