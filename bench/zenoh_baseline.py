"""The raw Zenoh two-hop baseline for the reaction-latency benchmark.

A payload of a mocap pose's size goes client -> router -> relay client, and
the relay puts a command-sized payload back client -> router -> client: the
two Zenoh hops every reaction takes (ingestion -> controller -> gateway), with
nothing in between but the Python bindings' callbacks. Real processes, a real
router, loopback TCP.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from tests.support.procs import env_for_child, free_port, port_open, wait_for, wingman_command

ROOT = Path(__file__).resolve().parents[1]

RELAY = """
import sys, threading, signal, zenoh
endpoint = sys.argv[1]
conf = zenoh.Config()
conf.insert_json5("mode", '"client"')
conf.insert_json5("connect/endpoints", '["%s"]' % endpoint)
conf.insert_json5("scouting/multicast/enabled", "false")
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
reply = b"x" * 200
with zenoh.open(conf) as s:
    pub = s.declare_publisher("baseline/back", express=True)
    sub = s.declare_subscriber("baseline/out", lambda sample: pub.put(reply))
    token = s.liveliness().declare_token("baseline/alive")
    stop.wait()
"""


def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (0-100) by nearest rank."""
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[k]


def two_hops(samples: int = 2000, rate_hz: float = 100.0, payload: int = 450) -> list[float]:
    """Round trips through router and relay, s each."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen(
        wingman_command("router", "--listen", endpoint),
        env=env_for_child(),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    relay = None
    try:
        wait_for(lambda: port_open(port), timeout=20, what="router")
        relay = subprocess.Popen(
            [sys.executable, "-c", RELAY, endpoint],
            env=env_for_child(),
            stdout=subprocess.DEVNULL,
        )
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        got = threading.Event()
        arrived: list[int] = []
        with zenoh.open(conf) as session:

            def back(_sample: zenoh.Sample) -> None:
                arrived.append(time.perf_counter_ns())
                got.set()

            sub = session.declare_subscriber("baseline/back", back)  # noqa: F841 (kept alive)
            pub = session.declare_publisher("baseline/out", express=True)
            wait_for(
                lambda: list(session.liveliness().get("baseline/alive", timeout=0.5)),
                timeout=20,
                what="relay",
            )
            body = b"y" * payload
            out: list[float] = []
            period = 1.0 / rate_hz
            for i in range(samples + 50):
                got.clear()
                arrived.clear()
                t0 = time.perf_counter_ns()
                pub.put(body)
                if got.wait(1.0) and i >= 50:  # the first 50 warm up
                    out.append((arrived[0] - t0) / 1e9)
                time.sleep(max(0.0, period - (time.perf_counter_ns() - t0) / 1e9))
        return out
    finally:
        for proc in (relay, router):
            if proc is not None:
                proc.terminate()
                try:
                    proc.wait(5)
                except subprocess.TimeoutExpired:
                    proc.kill()


if __name__ == "__main__":
    lat = two_hops()
    print(
        f"raw Zenoh two hops: p50 {percentile(lat, 50) * 1e3:.3f} ms, "
        f"p99 {percentile(lat, 99) * 1e3:.3f} ms ({len(lat)} samples)"
    )
