"""``wingman pointer goto X Y Z [--yaw DEG] | play SCRIPT|FILE | teleop``: the simulated
pointer, moved live.

Talks to the simulator over Zenoh, on the fleet file's endpoints and prefix
(``--config``, or the Zenoh options): it reads where the pointer is from
``{prefix}/sim/truth`` and puts ``PointerSet`` messages on
``{prefix}/sim/pointer/set`` (:mod:`services.sim.live_pointer`), which the
simulator follows when it runs with ``--live``, as under ``wingman up --sim``.
The pointer moves as a hand would carry it, never jumps:

* ``goto X Y Z [--yaw DEG]``: in a straight line at ``--speed`` (0.5 m/s), turning
  the short way to the yaw (default: it keeps its own); it ends there.
* ``play SCRIPT``: one of the simulator's scripts (``services/sim/pointer.py``:
  ``line:dir=x,length=1,speed=0.25``, ``circle:radius=0.5,speed=0.25``,
  ``fig4[:toward=d1,...]``, ``fig5[:...]``), played from where the pointer is
  (``fig4`` and ``fig5`` toward or away from where the drone is now); ``line`` and
  ``circle`` go on until Ctrl-C, the others end. Or a trajectory FILE (``.csv``:
  a header ``t,x,y,z,yaw_deg`` or ``t,x,y,z,qx,qy,qz,qw``; ``.tum``/``.txt``: ``t x y
  z qx qy qz qw`` lines; ``shared/trajectory.py``): world poses, times in s from
  its first row, glided to first; its last pose is held.
* ``teleop``: the keyboard, in a terminal (``services/sim/teleop.py``).

Inside the fleet file's geofence (``control.geofence``), if it has one: a goal
or a path that leaves it is refused before anything moves (exit 2), and teleop
stops at its faces. Exit 1 when no simulator answers, or it does not take the
poses (it runs without ``--live``).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

from pydantic import BaseModel

from services.sim.live_pointer import (
    FileTrack,
    GeofenceError,
    Glide,
    PointerPath,
    PointerPlayer,
    PointerPose,
    RelativeScript,
    check_fence,
    put_rate_hz,
    wrap,
)
from services.sim.pointer import pointer_body
from services.sim.teleop import QUIT, Teleop, keys_of
from shared.bus import Bus, Publisher, SessionError, add_zenoh_arguments, zenoh_options
from shared.errors import WingmanError
from shared.fleet import Fleet, StartPose, add_fleet_argument, load_fleet
from shared.models import SimTruth
from shared.terminal import RawTerminal

#: How long to wait for the simulator's first truth, s.
TRUTH_TIMEOUT_S = 3.0
#: How long the simulator may take to show the last pose put, s.
SETTLE_TIMEOUT_S = 2.0
#: How close the simulator's pointer must come to the last pose put, m and rad (it takes
#: the very numbers put).
AT_POSE_M = 1e-3
AT_POSE_RAD = math.radians(0.2)
#: How far the poses put must have gone for a pointer that has not moved to be news, m, rad.
MOVED_M = 0.02
MOVED_RAD = math.radians(2.0)
#: A pointer that has not moved this long after the poses put have: not live, s (a loaded
#: host, the suite on 2 cores, once took longer than 1.5 s to show a live pointer move).
NOT_LIVE_AFTER_S = 3.0
PLAY_HELP = (
    "line:dir=x,length=1,speed=0.25 | circle:radius=0.5,speed=0.25[,face=tangent] | "
    "fig4[:toward=d1,distance=1.0,hold=2,move=1] | fig5[:...] | FILE.csv | FILE.tum"
)
#: Suffixes of trajectory files ``play`` takes.
TRAJECTORY_SUFFIXES = (".csv", ".tum", ".txt")


class NoSimulatorError(WingmanError):
    """No ``SimTruth`` with the pointer came in time."""

    def __init__(self, key: str, body: str, bodies: list[str] | None) -> None:
        if bodies is None:
            why = f"no simulator answers on {key} within {TRUTH_TIMEOUT_S:g} s"
        else:
            why = f"the simulator on {key} has no body '{body}' (it has {', '.join(bodies)})"
        super().__init__(
            f"{why}: is `wingman up --sim` running on this fleet file (--config, or "
            "$WINGMAN_FLEET, and the Zenoh options)?"
        )


class NoRouterError(WingmanError):
    """No Zenoh router answers at the endpoints."""

    def __init__(self, endpoints: Sequence[str], reason: object) -> None:
        super().__init__(
            f"cannot reach a Zenoh router at {', '.join(endpoints)} ({reason}): is `wingman up "
            "--sim` running on this fleet file (--config, or $WINGMAN_FLEET, or --connect)?"
        )


class NotLiveError(WingmanError):
    """The simulator does not put the pointer where it is told."""

    def __init__(self, at: PointerPose) -> None:
        x, y, z = at.position
        super().__init__(
            f"the simulator does not move the pointer (it stays at ({x:.2f}, {y:.2f}, {z:.2f})): "
            "it runs without --live (`wingman sim --live`; `wingman up --sim` runs it so)"
        )


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def configure(parser: argparse.ArgumentParser) -> None:
    """The pointer command's actions and options."""
    common = argparse.ArgumentParser(add_help=False)
    add_fleet_argument(common)
    common.add_argument(
        "--speed",
        type=_positive,
        default=0.5,
        metavar="M/S",
        help="how fast the pointer glides to a goal, a file's first pose or the keys' "
        "target (default 0.5)",
    )
    add_zenoh_arguments(common)
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    goto = actions.add_parser(
        "goto",
        parents=[common],
        help="glide the pointer to X Y Z (m, world, z up)",
        description="Glide the simulated pointer to X Y Z (m, world frame, z up) at --speed.",
    )
    for axis in ("x", "y", "z"):
        goto.add_argument(axis, type=_finite, metavar=axis.upper(), help=f"{axis}, m")
    goto.add_argument(
        "--yaw",
        dest="yaw_deg",
        type=_finite,
        default=None,
        metavar="DEG",
        help="heading, degrees CCW from world x (default: the pointer keeps its own)",
    )
    play = actions.add_parser(
        "play",
        parents=[common],
        help="play a pointer script or a trajectory file, from where the pointer is",
        description="Play one of the simulator's pointer scripts from where the pointer is "
        "(line and circle until Ctrl-C), or a trajectory file of world poses: .csv with a "
        "header t,x,y,z,yaw_deg (or t,x,y,z,qx,qy,qz,qw), or .tum lines 't x y z qx qy qz qw'.",
    )
    play.add_argument("script", metavar="SCRIPT|FILE", help=PLAY_HELP)
    teleop = actions.add_parser(
        "teleop",
        parents=[common],
        help="drive the pointer from the keyboard (a terminal)",
        description="W/S or up/down: forward/back; A/D or left/right: left/right; Q/E: turn "
        "left/right; +/-: up/down; space: stop; X, Esc or Ctrl-C: quit.",
    )
    teleop.add_argument(
        "--step", type=_positive, default=0.1, metavar="M", help="one key's step, m (0.1)"
    )
    teleop.add_argument(
        "--turn-step",
        type=_positive,
        default=15.0,
        metavar="DEG",
        help="one key's turn, deg (15)",
    )


class PointerTruth:
    """The latest ``SimTruth``, and the pointer's pose in it; from Zenoh's threads."""

    def __init__(self, body: str) -> None:
        self.body = body
        self.latest: SimTruth | None = None
        self.first: PointerPose | None = None
        self._lock = threading.Lock()
        self._seen = threading.Event()

    def __call__(self, truth: SimTruth) -> None:
        with self._lock:
            self.latest = truth
            if self.first is None:
                self.first = self._pose(truth)
        self._seen.set()

    def _pose(self, truth: SimTruth) -> PointerPose | None:
        for seen in truth.bodies:
            if seen.body == self.body:
                return PointerPose(seen.position, seen.yaw)
        return None

    def wait(self, timeout_s: float) -> SimTruth | None:
        """The first truth, waiting at most ``timeout_s``."""
        self._seen.wait(timeout_s)
        with self._lock:
            return self.latest

    def now(self) -> PointerPose | None:
        """The pointer's pose in the latest truth."""
        with self._lock:
            return None if self.latest is None else self._pose(self.latest)

    def moved(self) -> bool:
        """Whether the pointer has moved since the first truth (by more than a mm)."""
        now, first = self.now(), self.first
        return now is not None and first is not None and _apart(now, first, 1e-3, 1e-3)


def _apart(a: PointerPose, b: PointerPose, metres: float, radians: float) -> bool:
    return math.dist(a.position, b.position) > metres or abs(wrap(a.yaw - b.yaw)) > radians


def fleet_now(fleet: Fleet, truth: SimTruth) -> Fleet:
    """``fleet`` with every body's start pose where the truth has it (for the scripts that
    aim at a drone, and start from the pointer's pose)."""
    at = {b.body: b for b in truth.bodies}

    def moved(member: BaseModel) -> BaseModel:
        seen = at.get(getattr(member, "id", ""))
        if seen is None:
            return member
        start = StartPose(position=seen.position, yaw_deg=math.degrees(seen.yaw))
        return member.model_copy(update={"start": start})

    return fleet.model_copy(
        update={
            "drones": [moved(d) for d in fleet.drones],
            "bodies": [moved(b) for b in fleet.bodies],
        }
    )


def _describe(pose: PointerPose) -> str:
    x, y, z = pose.position
    return f"({x:.2f}, {y:.2f}, {z:.2f}) m, yaw {math.degrees(pose.yaw):.0f}°"


@contextmanager
def _interrupted_by_term() -> Iterator[None]:
    """SIGTERM and SIGHUP raise KeyboardInterrupt in the block, as Ctrl-C does, so that
    the block's clean-up (a terminal's mode) runs."""

    def interrupt(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    saved = {s: signal.signal(s, interrupt) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


class PointerSession:
    """One ``wingman pointer`` action on an open bus."""

    def __init__(self, bus: Bus, fleet: Fleet, body: str, args: argparse.Namespace) -> None:
        self.bus = bus
        self.fleet = fleet
        self.body = body
        self.args = args
        self.truth = PointerTruth(body)
        self.publisher: Publisher[BaseModel] = bus.publisher(bus.keys.sim_pointer_set())

    def origin(self) -> tuple[PointerPose, SimTruth]:
        """Where the pointer is now, and the truth it is in."""
        key = self.bus.keys.sim_truth()
        self.bus.subscribe(key, SimTruth, self.truth)
        truth = self.truth.wait(TRUTH_TIMEOUT_S)
        if truth is None:
            raise NoSimulatorError(key, self.body, None)
        now = self.truth.now()
        if now is None:
            raise NoSimulatorError(key, self.body, [b.body for b in truth.bodies])
        return now, truth

    def player(self, path: PointerPath, duration_s: float | None) -> PointerPlayer:
        return PointerPlayer(
            path, self.publisher.put, put_rate_hz(self.fleet), duration_s, body=self.body
        )

    def follow(self, player: PointerPlayer, origin: PointerPose) -> PointerPose:
        """Play until the path ends or Ctrl-C; then check the simulator took the last pose,
        and return where the pointer is."""
        began = time.monotonic()
        player.start()
        try:
            with _interrupted_by_term():
                while player.running:
                    player.wait(0.05)
                    self._check_live(player.last, origin, began)
        except KeyboardInterrupt:
            pass
        last = player.stop()
        if player.failed is not None:
            raise player.failed
        return self.settle(last)

    def _check_live(self, last: PointerPose, origin: PointerPose, began: float) -> None:
        late = time.monotonic() - began > NOT_LIVE_AFTER_S
        if late and _apart(last, origin, MOVED_M, MOVED_RAD) and not self.truth.moved():
            raise NotLiveError(self.truth.now() or origin)

    def settle(self, last: PointerPose) -> PointerPose:
        """Wait for the simulator's pointer at ``last``; NotLiveError if it is not."""
        deadline = time.monotonic() + SETTLE_TIMEOUT_S
        while True:
            now = self.truth.now()
            if now is not None and not _apart(now, last, AT_POSE_M, AT_POSE_RAD):
                return now
            if time.monotonic() > deadline:
                raise NotLiveError(now or last)
            time.sleep(0.02)

    # ------------------------------------------------------------------ actions

    def goto(self) -> int:
        args = self.args
        origin, _ = self.origin()
        yaw = origin.yaw if args.yaw_deg is None else wrap(math.radians(args.yaw_deg))
        glide = Glide(origin, PointerPose((args.x, args.y, args.z), yaw), args.speed)
        check_fence("the goal", glide, glide.span_s, self.fleet.control.geofence)
        print(f"pointer: {_describe(origin)} -> {_describe(glide.end)} in {glide.span_s:.1f} s")
        at = self.follow(self.player(glide, glide.span_s), origin)
        print(f"pointer at {_describe(at)}")
        return 0

    def play(self) -> int:
        spec: str = self.args.script
        origin, truth = self.origin()
        path: PointerPath
        if spec.startswith("file:") or Path(spec).suffix.lower() in TRAJECTORY_SUFFIXES:
            file = Path(spec.removeprefix("file:"))
            track = FileTrack(file, self.body, origin, self.args.speed)
            path, span, repeats, what = track, track.span_s, False, str(file)
        else:
            script = RelativeScript(spec, fleet_now(self.fleet, truth), origin)
            path, span, repeats, what = script, script.span_s, script.repeats, spec
        check_fence(what, path, span, self.fleet.control.geofence)
        until = "until Ctrl-C" if repeats else f"for {span:.1f} s"
        print(f"pointer: playing {what} from {_describe(origin)}, {until}")
        at = self.follow(self.player(path, None if repeats else span), origin)
        print(f"pointer at {_describe(at)}")
        return 0

    def teleop(self) -> int:
        args = self.args
        origin, _ = self.origin()
        keys = Teleop(
            origin,
            self.fleet.control.geofence,
            step_m=args.step,
            turn_step_deg=args.turn_step,
            speed_m_s=args.speed,
        )
        player = self.player(keys, None)
        out = sys.stdout
        print(
            "W/S ↑/↓ forward/back, A/D ←/→ left/right, Q/E turn, +/- up/down, "
            "space stop, X or Esc quit",
            flush=True,
        )
        began = time.monotonic()
        player.start()
        try:
            with _interrupted_by_term(), RawTerminal(sys.stdin.fileno()) as terminal:
                while player.running:
                    pressed = keys_of(terminal.read(0.1))
                    if any(k in QUIT for k in pressed):
                        break
                    for key in pressed:
                        keys.press(key)
                    self._check_live(player.last, origin, began)
                    notes = " [at the geofence]" if keys.fenced else ""
                    out.write(f"\r\x1b[Kpointer {_describe(player.last)}{notes}")
                    out.flush()
        except KeyboardInterrupt:
            pass
        finally:
            last = player.stop()
            out.write("\n")
            out.flush()
        if player.failed is not None:
            raise player.failed
        print(f"pointer at {_describe(self.settle(last))}")
        return 0


ACTIONS: dict[str, Callable[[PointerSession], int]] = {
    "goto": PointerSession.goto,
    "play": PointerSession.play,
    "teleop": PointerSession.teleop,
}


def run(args: argparse.Namespace) -> int:
    """Do the action; 0 once the pointer is where it was sent."""
    name = f"wingman pointer {args.action}"
    try:
        fleet = load_fleet(args.config)
        body = pointer_body(fleet)
        if body is None:
            print(f"{name}: the fleet file has no pointer (a body not a drone)", file=sys.stderr)
            return 2
        fence = fleet.control.geofence
        if args.action == "goto" and fence is not None:
            breach = fence.breach((args.x, args.y, args.z))
            if breach:
                raise GeofenceError(f"the goal ({args.x:g}, {args.y:g}, {args.z:g})", breach)
        if args.action == "teleop" and not sys.stdin.isatty():
            print(f"{name}: needs a terminal (stdin is not one)", file=sys.stderr)
            return 2
        options = zenoh_options(args, fleet.zenoh)
        try:
            bus = Bus(options).open()
        except SessionError as err:
            raise NoRouterError(options.connect, err.reason.rstrip("!")) from None
        with bus:
            return ACTIONS[args.action](PointerSession(bus, fleet, body.id, args))
    except GeofenceError as err:
        print(f"{name}: {err}", file=sys.stderr)
        return 2
    except ValueError as err:  # a script that does not parse
        print(f"{name}: {err}", file=sys.stderr)
        return 2
    except (WingmanError, OSError) as err:
        print(f"{name}: {err}", file=sys.stderr)
        return 1
