"""Mocap ingestion throughput and latency, with 50 bodies, through the service's own code.

    python -m bench.mocap_ingest [--bodies 50] [--seconds 5] [--rate 1000] [--write]

Two scenarios, each through :class:`services.mocap.sources.LibmotioncaptureSource`
and :class:`services.mocap.ingest.Ingestor` publishing on a real Zenoh router,
with a subscriber process receiving everything:

* ``mock``: libmotioncapture's mock backend, frames as fast as they come; the
  ingestion's own ceiling.
* ``optitrack``: the simulator's NatNet server (another process) streaming at
  ``--rate`` over loopback UDP, read by libmotioncapture's optitrack backend.

Latency is from the moment ``waitForNextFrame()`` returns (libmotioncapture has
just read the datagram) to the return of the frame's last Zenoh put (every
``BodyPose`` and the ``MocapFrame``). Goals: >= 1000 frames/s, p99 <= 0.5 ms.
Each frame's latency is also split in three: extraction (until the source yields
the frame), gate + encode (until the MocapFrame's put starts) and the puts.
``--write`` puts the tables in ``docs/benchmarks.md`` ("Mocap ingestion").
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._report import machine  # noqa: E402
from services.mocap.frames import BodySpec  # noqa: E402
from services.mocap.gate import Gate, GateConfig  # noqa: E402
from services.mocap.ingest import Ingestor  # noqa: E402
from services.mocap.main import json_publishers  # noqa: E402
from services.mocap.sources import LibmotioncaptureSource  # noqa: E402
from shared.bus import Bus, ZenohOptions  # noqa: E402

DOC = ROOT / "docs" / "benchmarks.md"
SECTION = "## Mocap ingestion"
PREFIX = "benchmocap"

SUBSCRIBER = """
import re, sys, threading, signal, time
from shared.bus import Bus, ZenohOptions
endpoint, out = sys.argv[1], sys.argv[2]
lat = []
stamp = re.compile(rb'"stamp_ns":(\\d+)')
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
def on_frame(key, payload):
    now = time.time_ns()
    m = stamp.search(payload[:120])
    lat.append(now - int(m.group(1)))
with Bus(ZenohOptions(connect=(endpoint,), prefix="benchmocap")) as bus:
    bus.subscribe_raw(bus.keys.mocap_frame(), on_frame)
    bus.subscribe_raw(bus.keys.body_pose("*"), lambda key, payload: None)
    open(out + ".ready", "w").close()
    stop.wait()
open(out, "w").write(" ".join(map(str, lat)))
"""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return e


@contextmanager
def process(cmd: list[str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, env=env(), stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        try:
            yield proc
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def wait_until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench: timed out waiting for {what}")
        time.sleep(0.02)


def port_open(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


@dataclass
class Result:
    scenario: str
    bodies: int
    offered: str
    frames: int
    seconds: float
    dropped: int | None
    delivered: int | None
    latencies_ns: list[int]
    total_frames: int = 0
    delivery_ns: tuple[int, ...] = ()
    #: Per measured frame, ns: (extraction, gate + encode, puts); they add up to the latency.
    stages_ns: list[tuple[int, int, int]] = field(default_factory=list)

    def pct(self, q: float, values: Sequence[float] | None = None) -> float:
        s = sorted(self.latencies_ns if values is None else values)
        return s[min(len(s) - 1, int(q * len(s)))] / 1e6 if s else float("nan")

    def row(self) -> str:
        rate = self.frames / self.seconds if self.seconds > 0 else 0.0
        delivered = "-" if self.delivered is None else f"{self.delivered}/{self.total_frames}"
        dropped = "-" if self.dropped is None else str(self.dropped)
        goals = (
            ("yes" if rate >= 1000 else "no") + " / " + ("yes" if self.pct(0.99) <= 0.5 else "no")
        )
        return (
            f"| {self.scenario} | {self.bodies} | {self.offered} | {rate:.0f} | "
            f"{dropped} | {delivered} | {self.pct(0.5):.3f} | {self.pct(0.99):.3f} | "
            f"{self.pct(1.0):.3f} | {self.pct(0.5, self.delivery_ns):.3f} | "
            f"{self.pct(0.99, self.delivery_ns):.3f} | {goals} |"
        )

    def stage_row(self) -> str:
        cells = []
        for i in range(3):
            values = [s[i] for s in self.stages_ns]
            cells.append(f"{self.pct(0.5, values) * 1e3:.0f} / {self.pct(0.99, values) * 1e3:.0f}")
        return f"| {self.scenario} | " + " | ".join(cells) + " |"


STAGE_HEADER = (
    "| scenario | extraction µs (p50 / p99) | gate + encode µs | puts µs (MocapFrame, then a "
    "BodyPose per body) |\n|---|---|---|---|"
)

HEADER = (
    "| scenario | bodies | offered | frames/s ingested | dropped (est.) | frames delivered | "
    "p50 ms | p99 ms | max ms | delivered p50 ms | delivered p99 ms | "
    ">= 1000/s / p99 <= 0.5 ms |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def fleet_yaml(n: int, command_port: int) -> str:
    lines = ["drones:"]
    for i in range(n):
        x, y = (i % 10) * 0.8, (i // 10) * 0.8
        lines.append(
            f"  - {{id: b{i:02d}, address: 127.0.1.{i + 1}, "
            f"start: {{position: [{x}, {y}, 1.0], yaw_deg: {i * 7 % 360}}}}}"
        )
    lines += [
        "mocap:",
        "  source: optitrack",
        "  host: 127.0.0.1",
        f"  options: {{port_command: {command_port}}}",
        "  rate_hz: 1000",
    ]
    return "\n".join(lines) + "\n"


def ingest_for(
    source: LibmotioncaptureSource,
    bus: Bus,
    specs: list[BodySpec],
    seconds: float,
    rate_hz: float,
    name: str,
    offered: str,
) -> Result:
    publish_pose, put_frame = json_publishers(bus, [s.id for s in specs])
    computed: list[int] = []

    def publish_frame(payload: bytes) -> None:
        computed.append(time.time_ns())  # every pose encoded, nothing put yet
        put_frame(payload)

    ingestor = Ingestor(
        specs,
        Gate(GateConfig()),
        source=name,
        up_axis="y" if name == "optitrack" else "z",
        rate_hz=rate_hz,
        publish_pose=publish_pose,
        publish_frame=publish_frame,
    )
    stop = threading.Event()
    if not source.open(stop):
        raise SystemExit("bench: could not open the source")
    latencies: list[int] = []
    stages: list[tuple[int, int, int]] = []
    frames = source.frames(stop)
    # Warm up for half a second, then measure.
    warm_until = time.monotonic() + 0.5
    for frame in frames:
        ingestor.ingest(frame.bodies, frame.recv_ns)
        if time.monotonic() > warm_until:
            break
    start_frames, start_dropped = ingestor.frames, ingestor.dropped_frames
    t_start = time.monotonic()
    end = t_start + seconds
    for frame in frames:
        extracted = time.time_ns()
        ingestor.ingest(frame.bodies, frame.recv_ns)
        done = time.time_ns()
        latencies.append(done - frame.recv_ns)
        stages.append((extracted - frame.recv_ns, computed[-1] - extracted, done - computed[-1]))
        if time.monotonic() >= end:
            break
    elapsed = time.monotonic() - t_start
    return Result(
        name,
        len(specs),
        offered,
        ingestor.frames - start_frames,
        elapsed,
        ingestor.dropped_frames - start_dropped,
        None,
        latencies,
        ingestor.frames,
        stages_ns=stages,
    )


def run(args: argparse.Namespace) -> list[Result]:
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="bench-mocap-") as tmp_s:
        tmp = Path(tmp_s)
        zport = free_port()
        endpoint = f"tcp/127.0.0.1:{zport}"
        py = sys.executable
        router = [py, "-m", "services", "router", "--listen", endpoint]
        with process(router, tmp / "router.log"):
            wait_until(lambda: port_open(zport), 20, "the router")
            count_file = tmp / "delivered"
            sub = [py, "-c", SUBSCRIBER, endpoint, str(count_file)]
            for scenario in args.scenarios:
                count_file.unlink(missing_ok=True)
                with process(sub, tmp / "subscriber.log") as sub_proc:
                    wait_until(
                        lambda: Path(str(count_file) + ".ready").exists(), 20, "the subscriber"
                    )
                    Path(str(count_file) + ".ready").unlink()
                    with Bus(ZenohOptions(connect=(endpoint,), prefix=PREFIX)) as bus:
                        result = one(scenario, args, bus, tmp, py)
                        time.sleep(0.5)  # let the last puts arrive before counting
                    sub_proc.terminate()
                    sub_proc.wait(10)
                if count_file.exists():
                    delivery = tuple(int(v) for v in count_file.read_text().split())
                    result.delivered = len(delivery)
                    result.delivery_ns = delivery
                results.append(result)
    return results


def one(scenario: str, args: argparse.Namespace, bus: Bus, tmp: Path, py: str) -> Result:
    n = args.bodies
    specs = [BodySpec(f"b{i:02d}", f"b{i:02d}", 0.5, "+y") for i in range(n)]
    if scenario == "mock":
        rb = ";".join(f"b{i:02d}({i * 0.1},1.0,1.0,1,0,0,0)" for i in range(n))
        source = LibmotioncaptureSource(
            "mock", "localhost", {"rigid_bodies": rb, "frequency": 100000}
        )
        result = ingest_for(source, bus, specs, args.seconds, 100000, "mock", "unthrottled")
        result.dropped = None  # the mock has no nominal rate to miss
        return result
    command_port = free_port(socket.SOCK_DGRAM)
    data_port = free_port(socket.SOCK_DGRAM)
    fleet = tmp / "fleet.yaml"
    fleet.write_text(fleet_yaml(n, command_port))
    server = [
        py,
        "-m",
        "services",
        "natnet",
        "--config",
        str(fleet),
        "--data-port",
        str(data_port),
        "--rate",
        str(args.rate),
    ]
    with process(server, tmp / "natnet.log"):
        source = LibmotioncaptureSource("optitrack", "127.0.0.1", {"port_command": command_port})
        result = ingest_for(
            source, bus, specs, args.seconds, args.rate, "optitrack", f"{args.rate:g} Hz NatNet"
        )
    # What the Python NatNet server managed to send, over its whole run.
    sent = re.search(r"\((\d+) Hz\)", (tmp / "natnet.log").read_text())
    if sent:
        result.offered += f" (sent {sent.group(1)} Hz)"
    return result


def write_doc(table: str, stages: str, command: str, where: str) -> None:
    section = (
        f"{SECTION}\n\n"
        f"`{command}` ({time.strftime('%Y-%m-%d')}; {where}).\n\n"
        "Through the service's own classes (libmotioncapture source, gate, JSON, Zenoh "
        "puts to a router, a subscriber process receiving). Latency: from "
        "`waitForNextFrame()` returning to the frame's last Zenoh put returning. "
        "Goals: >= 1000 frames/s, p99 <= 0.5 ms. 'dropped (est.)' counts gaps past the "
        "expected period; 'frames delivered' is MocapFrames the subscriber process got "
        "of those put (warm-up included), and 'delivered' latency is from the frame's "
        "receipt stamp to the subscriber's callback (same clock). Router, subscriber, "
        "NatNet server and ingestion share the machine's CPUs, and the load average "
        "is given because the tail moves with it: every frame here is the same work, so "
        "on a busy 2-CPU machine the p99 is set mostly by scheduling (compare p50).\n\n"
        f"{table}\n\n"
        "Where a frame's time goes (same runs; a frame's three stages add up to its latency):\n\n"
        f"{stages}\n\n"
        "Extraction is libmotioncapture's: its `rigidBodies` dict, then per body the "
        "pybind11 reads of `position`, `rotation` and the quaternion's four fields, "
        "about 2 µs a body measured alone and hot, so some 0.1 ms of a 50-body frame "
        "before any of Wingman's code runs. Gate + encode is Wingman's Python: the "
        "gate's fast path, yaw and segment, and the BodyPose JSON, of which "
        "pydantic-core's serializer (the numbers only) is about 1.3 µs a body. The "
        "puts are a MocapFrame first, then a BodyPose per body, each about 1.5 to 2 µs "
        "when a subscriber is attached (batched; a put may also wake zenoh's transmit "
        "thread). Alone and hot, a 50-body frame is about 0.45 ms of CPU; here each "
        "stage is slower than that, more so for optitrack, whose thread sleeps in "
        "`waitForNextFrame()` between frames while the NatNet server, the router and "
        "the subscriber run. The garbage collector hardly runs (what a frame allocates "
        "is freed by reference counting: a few young-generation collections a minute, "
        "under 0.2 ms each, none of the older ones), so gc tuning has nothing to trim "
        "here (the `wingman` entry point freezes the start-up heap of every role anyway, "
        "`services/cli.py`, for the controller's and the gateway's sake; this benchmark "
        "drives ingestion's classes in its own process, without it).\n"
    )
    text = DOC.read_text() if DOC.exists() else "# Benchmarks\n\nOne section per benchmark.\n"
    pattern = re.compile(rf"^{re.escape(SECTION)}\n.*?(?=^## |\Z)", re.S | re.M)
    text = (
        pattern.sub(section + "\n", text)
        if pattern.search(text)
        else text.rstrip() + "\n\n" + section
    )
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(text.rstrip() + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.mocap_ingest", description=__doc__)
    parser.add_argument("--bodies", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rate", type=float, default=1000.0, help="NatNet server rate, Hz")
    parser.add_argument(
        "--scenarios", nargs="+", default=["mock", "optitrack"], choices=["mock", "optitrack"]
    )
    parser.add_argument("--write", action="store_true", help=f"write the table to {DOC}")
    args = parser.parse_args(argv)
    where = machine()
    print(f"machine: {where}", file=sys.stderr)
    results = run(args)
    table = "\n".join([HEADER, *(r.row() for r in results)])
    stages = "\n".join([STAGE_HEADER, *(r.stage_row() for r in results)])
    print(table + "\n\n" + stages)
    if args.write:
        shown = " ".join(argv) if argv is not None else " ".join(sys.argv[1:])
        write_doc(table, stages, f"python -m bench.mocap_ingest {shown}".strip(), where)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
