"""Fleet scale: ``wingman up --sim --fleet F`` with N drones, measured as a lab runs it.

    python -m bench.scale [--drones 3,10,25,50] [--mocap-rate 120] [--measure 60] [--write]

For each N: ``wingman fleet new --drones N`` (two chains behind the pointer,
each drone starting under its goal), moved onto ports and loopback addresses of
this run's own; ``wingman up --sim --fleet F`` with the default compose file
and no other flag (the API and the recorder included); every drone taken off
and the whole batch assigned through the API (PUT /api/v1/formations); then
``--measure`` seconds observed from a Zenoh client of this process (statuses
and mocap status only: hearing every command and telemetry too would add the
bench's own load to the host it measures) and the API.

Per N it reports:

* commands per second per drone (min and median), against the control rate:
  what each drone's gateway took during the window (``Telemetry.commands`` in
  GET /api/v1/drones, at the window's first and last poll); the rate each
  controller says it sends (``FormationStatus.command_rate_hz``) is printed
  beside it, so that commands lost on the way show;
* ingestion's mocap frame rate and the frames it dropped during the window
  (``MocapStatus``);
* failsafe states seen (``FormationStatus``), converged drones, and the time
  from the assignment until every drone's status said converged;
* the recorder's dropped messages (its closing log line);
* GET /api/v1/drones p50/p99 latency, polled twice a second;
* CPU by role (% of one core, from /proc over the window) and RSS per process;
* the time from ``wingman up`` until every service is healthy.

``--write`` puts the table in docs/benchmarks.md ("Fleet scale").
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench._report import machine, percentile, write_section  # noqa: E402
from shared.bus import Bus, ZenohOptions  # noqa: E402
from shared.fleet import Fleet  # noqa: E402
from shared.fleet_layout import new_fleet  # noqa: E402
from shared.host import free_port, loopback_block  # noqa: E402
from shared.models import FormationStatus, MocapStatus  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")
PROSE = """One `wingman up --sim --fleet F` per N with the default compose file (router, sim, \
mocap, the API, the recorder, Foxglove live, and the per-drone services grouped `auto`: one \
process per drone up to 4 drones, else about one per core), 30 Hz control, the fleet from \
`wingman fleet new --drones N` (two chains behind the pointer, each drone starting under its \
goal), every drone taken off and the whole batch assigned through the API; then the window \
observed from a Zenoh client and the API. The machine line is taken before the first N; the \
graph itself is the load after.

"Dropped" is ingestion's estimate from frame-to-frame gaps past 1.5 periods, so a late frame \
counts even when none was lost.

"""
FAILSAFE = {"failsafe_hover", "landing"}


@dataclass
class Observed:
    """What the Zenoh client saw during the window."""

    #: per drone, the command rates its controller's statuses said in the window
    sent: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    states: dict[str, Counter[str]] = field(default_factory=lambda: defaultdict(Counter))
    converged: dict[str, bool] = field(default_factory=dict)
    #: each drone's latest |T|, m
    distance: dict[str, float] = field(default_factory=dict)
    #: each drone's latest (state, reason)
    last: dict[str, tuple[str, str]] = field(default_factory=dict)
    #: statuses in a failsafe state during the window, by "state: reason"
    failsafes: Counter[str] = field(default_factory=Counter)
    mocap: list[MocapStatus] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    counting: bool = False

    def on_status(self, status: FormationStatus) -> None:
        with self.lock:
            self.converged[status.drone] = status.converged
            self.last[status.drone] = (status.state, status.reason)
            if status.distance_m is not None:
                self.distance[status.drone] = status.distance_m
            if self.counting:
                self.states[status.drone][status.state] += 1
                if status.command_rate_hz is not None:
                    self.sent[status.drone].append(status.command_rate_hz)
                if status.state in FAILSAFE:
                    self.failsafes[f"{status.state}: {status.reason}"] += 1

    def on_mocap(self, status: MocapStatus) -> None:
        with self.lock:
            self.mocap.append(status)


@dataclass
class Row:
    """One N's results."""

    drones: int
    mocap_rate_hz: float
    healthy_s: float | None = None
    converge_s: float | None = None
    converged: int = 0
    cmd_min: float = 0.0
    cmd_median: float = 0.0
    control_rate_hz: float = 30.0
    mocap_measured_hz: float = 0.0
    mocap_dropped: int = 0
    failsafe_drones: int = 0
    recorder_dropped: int | None = None
    api_p50_ms: float = 0.0
    api_p99_ms: float = 0.0
    cpu_by_role: dict[str, float] = field(default_factory=dict)
    rss_mb_max: dict[str, float] = field(default_factory=dict)
    processes: int = 0
    note: str = ""

    def holds(self) -> bool:
        """Every goal of the issue at this N."""
        return (
            self.cmd_min >= self.control_rate_hz - 0.5
            and self.mocap_dropped == 0
            and self.failsafe_drones == 0
            and self.converged == self.drones
            and self.converge_s is not None
            and self.converge_s <= 10.0
            and self.recorder_dropped == 0
            and self.api_p99_ms <= 100.0
            and self.healthy_s is not None
            and self.healthy_s <= 20.0
        )


def write_fleet(tmp: Path, drones: int, mocap_rate_hz: float) -> tuple[Path, Fleet, list[Any]]:
    """A generated fleet on this run's own ports and loopback block."""
    plan = new_fleet(drones)
    data = plan.fleet
    router = f"tcp/127.0.0.1:{free_port()}"
    data["zenoh"] = {"connect": [router], "router_listen": [router], "prefix": "scale"}
    for drone, address in zip(data["drones"], loopback_block(drones), strict=True):
        drone["address"] = address
    data["api"] = {"port": free_port(), "db_path": str(tmp / "api.sqlite3")}
    data["mocap"] = {
        "host": "127.0.0.1",
        "rate_hz": mocap_rate_hz,
        "options": {"port_command": free_port(socket.SOCK_DGRAM)},
    }
    data["sim"] = {"natnet_data_port": free_port(socket.SOCK_DGRAM)}
    path = tmp / "fleet.yaml"
    fleet = Fleet.model_validate(data)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path, fleet, plan.batch


def wingman(*args: str) -> list[str]:
    return [sys.executable, "-m", "services", *args]


def ps(env: dict[str, str], project: str) -> dict[str, Any]:
    out = subprocess.run(
        wingman("ps", "--json", "-p", project), env=env, cwd=ROOT, capture_output=True, text=True
    )
    try:
        return json.loads(out.stdout) if out.returncode == 0 else {}
    except json.JSONDecodeError:
        return {}


def http(method: str, url: str, body: Any = None, timeout: float = 10.0) -> Any:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(
        url, data=data, method=method, headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=timeout) as resp:
        return json.loads(resp.read() or b"null")


def telemetry(drone: dict[str, Any]) -> dict[str, Any]:
    """The last Telemetry the API heard of a drone (GET /drones), or {}."""
    return dict((drone.get("telemetry") or {}).get("message") or {})


def span_rate(seen: list[tuple[int, int]]) -> float:
    """A counter's rate a second between its (stamp ns, value) first and last seen; 0 if
    it was seen once or not at all."""
    if len(seen) == 2 and seen[1][0] > seen[0][0]:
        return (seen[1][1] - seen[0][1]) * 1e9 / (seen[1][0] - seen[0][0])
    return 0.0


def cpu_ticks(pid: int) -> int | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])  # utime + stime


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def role_of(service: str) -> str:
    """``controller-d1`` or ``controller-2`` -> ``controller``."""
    return service.split("-", 1)[0]


def wait(condition: Any, timeout: float, interval: float = 0.2) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(interval)
    return None


def run_one(drones: int, mocap_rate_hz: float, measure_s: float, log_dir: Path | None) -> Row:
    """Fly N drones and measure them (see the module doc)."""
    row = Row(drones=drones, mocap_rate_hz=mocap_rate_hz)
    with tempfile.TemporaryDirectory(prefix=f"wingman-scale-{drones}-") as tmpdir:
        tmp = Path(tmpdir)
        fleet_file, fleet, batch = write_fleet(tmp, drones, mocap_rate_hz)
        row.control_rate_hz = fleet.control.control_rate_hz
        project = f"scale{drones}"
        env = dict(os.environ)
        env["WINGMAN_STATE_DIR"] = str(tmp / "state")
        env["PYTHONPATH"] = str(ROOT)
        (tmp / "work").mkdir()
        api = f"http://127.0.0.1:{fleet.api.port}/api/v1"
        up_log = open(tmp / "up.log", "wb")  # noqa: SIM115
        started = time.monotonic()
        up = subprocess.Popen(
            wingman(
                "up",
                "--sim",
                "--fleet",
                str(fleet_file),
                "-p",
                project,
                "--no-color",
                "--prefix",
                "scale",
                "--api-url",
                f"http://127.0.0.1:{fleet.api.port}",
                "-f",
                str(ROOT / "deploy" / "compose.yaml"),
            ),
            env=env,
            cwd=tmp / "work",
            stdout=up_log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        observed = Observed()
        try:

            def all_healthy() -> dict[str, Any] | None:
                services = ps(env, project).get("services", {})
                ok = services and all(
                    s.get("state") == "running" and s.get("health") in ("healthy", None)
                    for s in services.values()
                )
                return services if ok else None

            services = wait(all_healthy, timeout=max(120.0, 3.0 * drones), interval=0.25)
            if services:
                row.healthy_s = time.monotonic() - started
            else:
                row.note = "not healthy"
                return row
            row.processes = len(services)
            with Bus(ZenohOptions(connect=tuple(fleet.zenoh.connect), prefix="scale")) as bus:
                keys = bus.keys
                bus.subscribe(keys.formation_status("*"), FormationStatus, observed.on_status)
                bus.subscribe(keys.mocap_status(), MocapStatus, observed.on_mocap)

                def landed() -> list[str]:
                    seen = http("GET", f"{api}/drones")
                    return [d["id"] for d in seen if not telemetry(d).get("flying")]

                linked = wait(
                    lambda: all(
                        telemetry(d).get("config") == "ok" for d in http("GET", f"{api}/drones")
                    ),
                    timeout=60,
                )
                if not linked:
                    row.note = "not linked"
                    return row
                for _ in range(5):
                    for drone in landed():
                        try:
                            http("POST", f"{api}/drones/{drone}/takeoff")
                        except urllib.error.HTTPError as err:  # 503: its link dropped; next round
                            print(f"N={drones}: takeoff {drone}: {err}", file=sys.stderr)
                    if wait(lambda: not landed(), timeout=15, interval=0.5):
                        break
                else:
                    row.note = "not flying"
                    return row
                assigned = time.monotonic()
                http("PUT", f"{api}/formations", batch)

                def all_converged() -> bool:
                    with observed.lock:
                        return len(observed.converged) == drones and all(
                            observed.converged.values()
                        )

                if wait(all_converged, timeout=60, interval=0.05):
                    row.converge_s = time.monotonic() - assigned
                # the window
                before = {
                    n: (s["pid"], cpu_ticks(s["pid"])) for n, s in services.items() if s.get("pid")
                }
                frames_before = observed.mocap[-1] if observed.mocap else None
                observed.counting = True
                t0 = time.monotonic()
                latencies: list[float] = []
                taken: dict[str, list[tuple[int, int]]] = defaultdict(list)
                while time.monotonic() - t0 < measure_s:
                    a = time.perf_counter()
                    with contextlib.suppress(Exception):
                        for drone in http("GET", f"{api}/drones"):
                            t = telemetry(drone)
                            if t.get("link") == "ok" and "commands" in t:
                                seen = taken[drone["id"]]  # (first, last) of the window
                                sample = (int(t["stamp_ns"]), int(t["commands"]))
                                if len(seen) < 2:
                                    seen.append(sample)
                                else:
                                    seen[1] = sample
                        latencies.append((time.perf_counter() - a) * 1e3)
                    time.sleep(max(0.0, 0.5 - (time.perf_counter() - a)))
                observed.counting = False
                elapsed = time.monotonic() - t0
                after = {n: cpu_ticks(pid) for n, (pid, _) in before.items()}
                cpu: dict[str, float] = defaultdict(float)
                rss: dict[str, float] = defaultdict(float)
                for name, (pid, ticks) in before.items():
                    end = after[name]
                    if ticks is not None and end is not None:
                        cpu[role_of(name)] += 100.0 * (end - ticks) / CLK_TCK / elapsed
                    rss[role_of(name)] = max(rss[role_of(name)], rss_mb(pid))
                row.cpu_by_role = dict(cpu)
                row.rss_mb_max = dict(rss)
                # What each drone's gateway took (Telemetry.commands), beside what its
                # controller says it sent: the difference was lost on the way.
                rates = [span_rate(taken.get(f"d{i + 1}", [])) for i in range(drones)]
                row.cmd_min, row.cmd_median = min(rates), statistics.median(rates)
                sent = [
                    statistics.median(observed.sent.get(f"d{i + 1}") or [0.0])
                    for i in range(drones)
                ]
                print(
                    f"N={drones}: commands/s taken by the gateways min/median "
                    f"{row.cmd_min:.1f}/{row.cmd_median:.1f}; sent, as the controllers say "
                    f"(each one's median status) {min(sent):.1f}/{statistics.median(sent):.1f}",
                    file=sys.stderr,
                )
                row.failsafe_drones = sum(
                    1 for c in observed.states.values() if any(s in FAILSAFE for s in c)
                )
                row.converged = sum(1 for v in observed.converged.values() if v)
                unconverged = Counter(
                    f"{state}: {reason}" if reason else state
                    for drone, (state, reason) in observed.last.items()
                    if not observed.converged.get(drone)
                )
                if observed.failsafes:
                    worst = dict(observed.failsafes.most_common(8))
                    print(f"N={drones}: failsafe statuses in the window: {worst}", file=sys.stderr)
                if unconverged:
                    far = sorted(
                        (round(d, 3), drone)
                        for drone, d in observed.distance.items()
                        if not observed.converged.get(drone)
                    )
                    print(
                        f"N={drones}: not converged at the end: {dict(unconverged)}; "
                        f"their |T| (m): {far}",
                        file=sys.stderr,
                    )
                if observed.mocap:
                    last = observed.mocap[-1]
                    row.mocap_measured_hz = last.rate_hz
                    first_dropped = frames_before.dropped_frames if frames_before else 0
                    row.mocap_dropped = last.dropped_frames - first_dropped
                if latencies:
                    row.api_p50_ms = percentile(latencies, 50)
                    row.api_p99_ms = percentile(latencies, 99)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(up.pid, signal.SIGTERM)
            try:
                up.wait(90)
            except subprocess.TimeoutExpired:
                os.killpg(up.pid, signal.SIGKILL)
                up.wait()
            up_log.close()
            record_log = tmp / "state" / project / "logs" / "record.log"
            text = record_log.read_text(errors="replace") if record_log.exists() else ""
            found = re.findall(r"(\d+) dropped \(queue full\)", text)
            row.recorder_dropped = int(found[-1]) if found else None
            if log_dir is not None:
                dest = log_dir / f"n{drones}-{int(mocap_rate_hz)}hz"
                dest.mkdir(parents=True, exist_ok=True)
                for f in (tmp / "state" / project / "logs").glob("*.log"):
                    dest.joinpath(f.name).write_bytes(f.read_bytes())
                dest.joinpath("up.log").write_bytes((tmp / "up.log").read_bytes())
    return row


def table(rows: list[Row]) -> str:
    head = (
        "| N | mocap Hz (set / held) | cmd/s per drone min / median (goal ≥ 29.5) "
        "| mocap frames dropped | failsafe drones | converged (time) | recorder dropped "
        "| API p50 / p99 ms | healthy after | processes | holds |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        conv = f"{r.converged}/{r.drones}" + (f" ({r.converge_s:.1f} s)" if r.converge_s else "")
        lines.append(
            f"| {r.drones} | {r.mocap_rate_hz:.0f} / {r.mocap_measured_hz:.1f} "
            f"| {r.cmd_min:.1f} / {r.cmd_median:.1f} | {r.mocap_dropped} | {r.failsafe_drones} "
            f"| {conv} | {r.recorder_dropped if r.recorder_dropped is not None else '?'} "
            f"| {r.api_p50_ms:.1f} / {r.api_p99_ms:.1f} "
            f"| {f'{r.healthy_s:.1f} s' if r.healthy_s else '-'} | {r.processes} "
            f"| {'yes' if r.holds() else 'no'}{(' - ' + r.note) if r.note else ''} |"
        )
    cpu = [
        "",
        "CPU by role, % of one core over the window (RSS, largest process of the role, MB):",
        "",
    ]
    roles = sorted({role for r in rows for role in r.cpu_by_role})
    cpu.append("| N | " + " | ".join(roles) + " | total |")
    cpu.append("|---|" + "---|" * (len(roles) + 1))
    for r in rows:
        cells = [
            f"{r.cpu_by_role.get(role, 0):.0f} ({r.rss_mb_max.get(role, 0):.0f})" for role in roles
        ]
        cpu.append(
            f"| {r.drones} | " + " | ".join(cells) + f" | {sum(r.cpu_by_role.values()):.0f} |"
        )
    return head + "\n".join(lines) + "\n" + "\n".join(cpu) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drones", default="3,10,25,50", help="comma-separated fleet sizes")
    parser.add_argument(
        "--beyond", action="store_true", help="after the list, keep adding 25 until one breaks"
    )
    parser.add_argument("--mocap-rate", default="120", help="comma-separated mocap rates, Hz")
    parser.add_argument("--measure", type=float, default=60.0, help="the window, s")
    parser.add_argument("--logs", type=Path, default=None, help="keep every service's log here")
    parser.add_argument("--write", action="store_true", help="write docs/benchmarks.md")
    args = parser.parse_args(argv)
    sizes = [int(n) for n in args.drones.split(",")]
    start = machine()
    rows: list[Row] = []
    for rate in [float(r) for r in args.mocap_rate.split(",")]:
        queue = list(sizes)
        while queue:
            n = queue.pop(0)
            row = run_one(n, rate, args.measure, args.logs)
            rows.append(row)
            print(table([row]).splitlines()[2], flush=True)
            if args.beyond and not queue and row.holds():
                queue.append(n + 25)
    text = table(rows)
    for rate in sorted({r.mocap_rate_hz for r in rows}):
        held = [r.drones for r in rows if r.mocap_rate_hz == rate and r.holds()]
        largest = max(held) if held else "none"
        text += f"\nLargest N that holds every goal at {rate:.0f} Hz mocap: {largest}.\n"
    print(text)
    if args.write:
        command = "python -m bench.scale " + " ".join(argv if argv is not None else sys.argv[1:])
        write_section("## Fleet scale", command.strip(), f"at the start: {start}", PROSE + text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
