"""One run end to end: one scenario, one law, its own process graph, its own recording.

:func:`run_once` writes the run's fleet file and graph (:mod:`.graph`), starts
``wingman up --sim`` on them as a subprocess (:class:`services.launcher.graph.Graph`;
the launcher starts the router, the simulator, mocap, a gateway and a
controller per drone, the API and the recorder), and flies the scenario's
timeline through the REST API (:class:`services.client.swarm.Swarm`), the way
``wingman demo`` does:

1. wait for the API, every drone's link, take-off (take-off re-sent to drones
   still landed) and every drone at its take-off height, then 1 s to settle;
2. play the lead script, if any (the pointer brought closer or moved away);
3. assign every formation at once (the report's t = 0);
4. play the motion script from its delay, if any;
5. at the end clear every formation (the controllers go idle), land, stop the
   graph (the recorder closes ``run.mcap``);
6. :func:`services.report.build_report` of the recording, with the paper's
   reference, into ``report/``; the scenario's goal checked on its numbers.

A run that cannot finish (a service exits, a wait times out) is a *failed*
run: its record says why, and where the logs are.
"""

from __future__ import annotations

import contextlib
import logging
import shutil
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from mcap.exceptions import McapError
from pydantic import BaseModel, ConfigDict, Field

from services.client.http import ApiClient, ApiRequestError, ApiUnreachableError
from services.client.swarm import Swarm
from services.experiment.graph import (
    COMPOSE_NAME,
    RECORDING_NAME,
    Endpoints,
    scrubbed_environ,
    write_run_files,
)
from services.experiment.scenarios import TAKEOFF_ALTITUDE_M, Scenario
from services.launcher.graph import Graph, GraphError
from services.launcher.state import RunDir
from services.report import build_report
from services.report.episode import episode_of
from services.report.flight import load_flight
from services.report.metrics import Metrics, compute_metrics
from services.report.summary import ReportSummary
from services.sim.live_pointer import PointerPlayer, RelativeScript, start_pose
from shared.bus import Bus, ZenohOptions
from shared.errors import WingmanError
from shared.fleet import Fleet, load_fleet
from shared.keys import Keys
from shared.models.formation import Law
from shared.recording.reader import read_messages

log = logging.getLogger("wingman.experiment")

#: Waits of a run, s.
API_TIMEOUT_S = 120.0
LINK_TIMEOUT_S = 60.0
TAKEOFF_TIMEOUT_S = 30.0
CLIMB_TIMEOUT_S = 20.0
SETTLE_S = 1.0
#: After the lead script, before the assignment: mocap and the controller see the pose.
AFTER_LEAD_S = 0.3
#: After clearing the formations and landing, before stopping the graph.
LANDING_S = 1.0
STOP_TIMEOUT_S = 30.0
#: What an API call raises while the API is not there yet (or any more).
API_ERRORS = (ApiUnreachableError, ApiRequestError)


class RunError(WingmanError):
    """The run could not be flown to its end; ``startup``: its graph never got the drones up."""

    def __init__(self, message: str, *, startup: bool = False) -> None:
        super().__init__(message)
        self.startup = startup


class SlaveResult(BaseModel):
    """One slave of one run: its report's numbers, and what it really got."""

    model_config = ConfigDict(frozen=True)

    drone: str
    master: str | None
    metrics: Metrics = Field(description="the report's numbers (converged = held to the end)")
    reached_s: float | None = Field(
        description="first time |T| ≤ Δ and |θ| ≤ δ, s: the paper's stop condition"
    )
    reached_translation_s: float | None = Field(description="first time |T| ≤ Δ, s")
    reached_yaw_s: float | None = Field(description="first time |θ| ≤ δ, s")
    mocap_hz: float = Field(description="its BodyPose messages a second in the episode")
    control_hz: float = Field(description="its controller's FlightCommands a second")


class RunRecord(BaseModel):
    """One run: how it was flown, and what its report found."""

    model_config = ConfigDict(frozen=True)

    scenario: str
    law: Law
    status: Literal["completed", "failed"]
    error: str | None = None
    mocap_hz: float = Field(description="the configured motion-capture rate, Hz")
    control_hz: float = Field(description="the configured control rate, Hz")
    duration_s: float = Field(description="from the assignment to the end, s")
    run_dir: str
    recording: str | None = None
    report: str | None = Field(default=None, description="the run's report page")
    slaves: list[SlaveResult] = Field(default_factory=list, description="in chain order")
    goal_met: bool | None = None
    goal_detail: str | None = None
    timeline_s: dict[str, float] = Field(
        default_factory=dict, description="when each step began, s since the launcher started"
    )
    pointer_poses_sent: int = 0
    wall_s: float = 0.0


#: Tries of a run whose graph fails to come up (e.g. a port taken by another process
#: between choosing it and binding it); each try gets fresh ports and addresses.
STARTUP_TRIES = 3


def run_once(
    scenario: Scenario,
    law: Law,
    run_dir: Path,
    *,
    duration_s: float,
    progress: Callable[[str], None] | None = None,
) -> RunRecord:
    """Fly ``scenario`` once with ``law``; everything goes into ``run_dir``.

    A graph that fails before take-off is tried again (up to :data:`STARTUP_TRIES`
    times in all, the failed try kept as ``run_dir``-try-N); a run that fails later
    is not: it is recorded as failed, with why and where its logs are.
    """
    say = progress or (lambda text: log.info("%s", text))
    began = time.monotonic()
    run_dir = run_dir.resolve()
    rates = scenario.rates(law)
    base: dict[str, Any] = {
        "scenario": scenario.name,
        "law": law,
        "mocap_hz": rates["mocap_hz"],
        "control_hz": rates["control_hz"],
        "duration_s": duration_s,
        "run_dir": str(run_dir),
    }
    tag = f"{scenario.name} [{law}]"
    recording = run_dir / RECORDING_NAME
    attempt: _Attempt | None = None
    try:
        if recording.exists():
            raise RunError(f"{recording} exists already; use a fresh output directory")
        for n in range(1, STARTUP_TRIES + 1):
            attempt = _Attempt(scenario, law, run_dir, duration_s, say)
            try:
                attempt.fly()
                break
            except RunError as err:
                if not err.startup or n == STARTUP_TRIES:
                    raise
                kept = run_dir.with_name(f"{run_dir.name}-try-{n}")
                say(f"{tag}: the graph did not come up ({err}); trying again (kept in {kept})")
                if kept.exists():
                    shutil.rmtree(kept)
                run_dir.rename(kept)
        assert attempt is not None
        say(f"{tag}: building the report")
        summary = build_report(
            recording,
            run_dir / "report",
            scenario.reference,
            steady_window_s=scenario.steady_window_s,
        )
        slaves = slave_results(scenario, recording, attempt.endpoints.prefix, summary, duration_s)
    except (WingmanError, OSError, ValueError, McapError) as err:
        say(f"{tag}: FAILED: {err}")
        return RunRecord(
            **base,
            status="failed",
            error=str(err),
            recording=str(recording) if recording.is_file() else None,
            timeline_s=attempt.timeline if attempt else {},
            pointer_poses_sent=attempt.sent if attempt else 0,
            wall_s=round(time.monotonic() - began, 3),
        )
    by_drone = {r.drone: r for r in summary.slaves}
    met, detail = scenario.goal.check([by_drone[d] for d in scenario.drones if d in by_drone])
    return RunRecord(
        **base,
        status="completed",
        recording=str(recording),
        report=str(run_dir / "report" / summary.html),
        slaves=slaves,
        goal_met=met,
        goal_detail=detail,
        timeline_s=attempt.timeline,
        pointer_poses_sent=attempt.sent,
        wall_s=round(time.monotonic() - began, 3),
    )


class _Attempt:
    """One try of a run: its files, its launcher, its timeline."""

    def __init__(
        self,
        scenario: Scenario,
        law: Law,
        run_dir: Path,
        duration_s: float,
        say: Callable[[str], None],
    ) -> None:
        self.scenario = scenario
        self.law = law
        self.run_dir = run_dir
        self.duration_s = duration_s
        self.say = say
        self.tag = f"{scenario.name} [{law}]"
        self.timeline: dict[str, float] = {}
        self.sent = 0
        self.flying = False  # past the take-off: a failure is no longer a start-up one
        self.endpoints = Endpoints.allocate(len(scenario.slaves), f"{scenario.name}-{law}")
        self.project = self.endpoints.prefix
        up_args = [
            "--sim",
            "-f", str(run_dir / COMPOSE_NAME),
            "--project-directory", str(run_dir),
            "--state-dir", str(run_dir / "state"),
            "--connect", self.endpoints.router,
            "--api-url", self.endpoints.api_url,
            "--log-dir", str(run_dir / "logs"),
            "--no-color",
        ]  # fmt: skip
        self.graph = Graph(
            up_args,
            state=RunDir(run_dir / "state", self.project),
            output=run_dir / "launcher.log",
            env=scrubbed_environ(),
            cwd=run_dir,
            stop_timeout_s=STOP_TIMEOUT_S,
        )
        self._started = 0.0

    # ------------------------------------------------------------ the graph

    def fly(self) -> None:
        """Start the graph, fly the timeline, stop the graph; RunError if it cannot."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        fleet_file, _ = write_run_files(
            self.scenario, self.law, self.endpoints, self.run_dir, self.project
        )
        fleet = load_fleet(fleet_file)
        self.graph.start()
        self._started = time.monotonic()
        try:
            self._fly(fleet)
            self.graph.check()
        except GraphError as err:
            raise self._error(err.message) from None
        finally:
            code = self.graph.stop()
            self.mark("stopped")
            # The launcher's own bookkeeping (lock, state, a second copy of the logs).
            shutil.rmtree(self.run_dir / "state", ignore_errors=True)
        if code not in (0, -signal.SIGTERM):
            raise RunError(f"the launcher exited with {code}; see {self.run_dir}/logs")
        if not (self.run_dir / RECORDING_NAME).is_file():
            raise RunError(f"no recording; see {self.run_dir}/logs/record.log")

    def mark(self, step: str) -> None:
        """Note when ``step`` began."""
        self.timeline[step] = round(time.monotonic() - self._started, 3)

    def _error(self, what: str) -> RunError:
        return RunError(f"{what}; see {self.run_dir}/logs", startup=not self.flying)

    def _wait(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        self.graph.wait_until(condition, timeout_s, what, ignore=API_ERRORS)

    # ------------------------------------------------------------ the timeline

    def _fly(self, fleet: Fleet) -> None:
        scenario, law, tag, endpoints = self.scenario, self.law, self.tag, self.endpoints
        api = ApiClient(endpoints.api_url, actor="experiment")
        self._wait(api.ready, API_TIMEOUT_S, "the API")
        self.mark("api_ready")
        swarm = Swarm(endpoints.api_url, actor="experiment")
        drones = scenario.drones
        rate = 2.0 * scenario.mocap_rate_hz
        with Bus(ZenohOptions(connect=(endpoints.router,), prefix=endpoints.prefix)) as bus:
            publisher = bus.publisher(bus.keys.sim_pointer_set())
            self._wait(lambda: all(d.linked() for d in swarm), LINK_TIMEOUT_S, "every link")
            self.mark("linked")
            self.say(f"{tag}: every drone linked; taking off")
            if not swarm.wait_flying(timeout_s=TAKEOFF_TIMEOUT_S, retry_s=3.0):
                raise self._error(f"not every drone is flying after {TAKEOFF_TIMEOUT_S:.0f} s")
            self._wait(
                lambda: all(_altitude(swarm, d) >= TAKEOFF_ALTITUDE_M - 0.1 for d in drones),
                CLIMB_TIMEOUT_S,
                "every drone at its take-off height",
            )
            self.flying = True
            self.mark("flying")
            self.graph.sleep(SETTLE_S)
            origin = start_pose(fleet)
            if scenario.lead_script:
                self.say(f"{tag}: pointer: {scenario.lead_script}")
                self.mark("lead")
                lead = PointerPlayer(
                    RelativeScript(scenario.lead_script, fleet, origin),
                    publisher.put,
                    rate,
                    duration_s=scenario.lead_s,
                ).start()
                lead.wait(scenario.lead_s + 5.0)
                origin = lead.stop()
                self.sent += lead.sent
                self.graph.sleep(AFTER_LEAD_S)
            swarm.assign(scenario.specs(law), replace=True)
            t0 = time.monotonic()
            self.mark("assigned")
            self.say(f"{tag}: formations assigned (t = 0); flying {self.duration_s:g} s")
            motion: PointerPlayer | None = None
            try:
                if scenario.motion_script and scenario.motion_delay_s < self.duration_s:
                    self.graph.sleep(scenario.motion_delay_s)
                    self.mark("motion")
                    self.say(f"{tag}: pointer: {scenario.motion_script}")
                    motion = PointerPlayer(
                        RelativeScript(scenario.motion_script, fleet, origin), publisher.put, rate
                    ).start()
                self.graph.sleep(max(0.0, t0 + self.duration_s - time.monotonic()))
                self.mark("end")
            finally:
                if motion is not None:
                    motion.stop()
                    self.sent += motion.sent
            with contextlib.suppress(*API_ERRORS):
                swarm.assign(dict.fromkeys(drones), replace=False)
                swarm.land()
            self.graph.sleep(LANDING_S)


def _altitude(swarm: Swarm, drone: str) -> float:
    pose = (swarm[drone].status().get("pose") or {}).get("message") or {}
    position = pose.get("position") or (0.0, 0.0, 0.0)
    return float(position[2]) if pose.get("tracked", True) else 0.0


def slave_results(
    scenario: Scenario, recording: Path, prefix: str, summary: ReportSummary, duration_s: float
) -> list[SlaveResult]:
    """Each slave's numbers, in the scenario's order: the report's, the first time in
    band (the report's metrics with a hold window of 0), and its pose and command
    rates over the episode (assignment to the end), from the recording."""
    flight = load_flight(recording)
    keys = Keys(prefix)
    by_drone = {r.drone: r for r in summary.slaves}
    out: list[SlaveResult] = []
    for drone in scenario.drones:
        report = by_drone.get(drone)
        if report is None:
            continue
        episode = episode_of(flight, drone)
        first = compute_metrics(
            episode.series,
            episode.tolerances,
            hold_s=0.0,
            steady_window_s=scenario.steady_window_s,
        )
        start, end = report.start_ns, report.start_ns + int(duration_s * 1e9)
        poses = commands = 0
        pose_key = keys.body_pose(drone)
        for message in read_messages(recording, [pose_key, keys.command(drone)]):
            if not start <= message.log_time_ns < end:
                continue
            if message.key == pose_key:
                poses += 1
            elif getattr(message.message, "source", None) == "controller":
                commands += 1
        out.append(
            SlaveResult(
                drone=drone,
                master=report.master,
                metrics=report.metrics,
                reached_s=first.time_to_converge_s,
                reached_translation_s=first.translation_converge_s,
                reached_yaw_s=first.yaw_converge_s,
                mocap_hz=round(poses / duration_s, 1),
                control_hz=round(commands / duration_s, 1),
            )
        )
    return out
