"""``wingman replay`` and the mocap replay function, behind a real router."""

from __future__ import annotations

import itertools
import signal
import statistics
import subprocess
import threading
import time
from pathlib import Path

import pytest

from shared.bus import Bus, ZenohOptions
from shared.keys import Keys
from shared.models import BodyPose, FlightCommand
from shared.recording import FlightRecorder, Recording
from shared.recording.player import replay, replay_mocap
from tests.support.procs import ROOT, env_for_child, running, wait_for, wingman_command

pytestmark = pytest.mark.integration

T0 = 1_700_000_000_000_000_000
#: Irregular gaps, ms: bursts, a 1 ms gap, long pauses.
OFFSETS_MS = [0, 10, 15, 40, 41, 90, 150, 155, 200, 260, 300, 301, 302, 350, 500]
#: A message may arrive this far from its scaled recorded time, relative to the first.
TOLERANCE_MS = 5.0


def command(seq: int) -> bytes:
    cmd = FlightCommand(drone="d1", seq=seq, stamp_ns=T0, mode="hover", source="t")
    return cmd.model_dump_json().encode()


@pytest.fixture
def recording(tmp_path: Path, samples) -> Path:
    """Commands at OFFSETS_MS, and between each two a pose (on another key)."""
    path = tmp_path / "timed.mcap"
    _, pose = samples(0)[1]
    with FlightRecorder(path) as rec:
        for seq, offset in enumerate(OFFSETS_MS):
            rec.write(Keys().command("d1"), command(seq), T0 + offset * 1_000_000)
            rec.write(
                Keys().body_pose("d1"),
                pose.model_copy(update={"frame_seq": seq}).model_dump_json().encode(),
                T0 + offset * 1_000_000 + 500_000,
            )
    return path


def run_replay(endpoint: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        wingman_command("replay", *args, "--connect", endpoint),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def timing_errors(arrivals: list[tuple[int, bytes]], speed: float) -> tuple[float, float]:
    """(worst arrival error, worst inter-arrival error), ms, against the recorded times.

    Relative times only: each arrival and each recorded time counts from its first.
    The first message may itself be a little late or early, so arrival errors are
    centred on their median.
    """
    first = arrivals[0][0]
    relative = [(at - first) / 1e6 for at, _ in arrivals]
    expected = [offset / speed for offset in OFFSETS_MS]
    errors = [got - want for got, want in zip(relative, expected, strict=True)]
    centre = statistics.median(errors)
    gaps = [b - a for a, b in itertools.pairwise(relative)]
    want_gaps = [b - a for a, b in itertools.pairwise(expected)]
    return (
        max(abs(e - centre) for e in errors),
        max(abs(g - w) for g, w in zip(gaps, want_gaps, strict=True)),
    )


@pytest.mark.parametrize("speed", [1.0, 2.0])
def test_replay_keeps_the_recorded_timing(
    bus: Bus, zenoh_router: str, recording: Path, speed: float
) -> None:
    """Within a few ms, through a real router.

    A test box running other tests beside this one can stall any process for
    tens of ms, which is no fault of the player; so the best of five replays
    must be within tolerance, and every replay must deliver every message in order.
    """
    arrivals: list[tuple[int, bytes]] = []
    poses: list[bytes] = []
    # Time first, decode later: the arrival time is all the callback measures.
    bus.subscribe_raw(
        bus.keys.command("*"), lambda _key, data: arrivals.append((time.monotonic_ns(), data))
    )
    bus.subscribe_raw(bus.keys.body_pose("*"), lambda _key, data: poses.append(data))
    attempts = []
    for _ in range(5):
        arrivals.clear()
        result = run_replay(
            zenoh_router, str(recording), "--keys", "wingman/drones/*/cmd", "--speed", str(speed)
        )
        assert result.returncode == 0, result.stderr
        wait_for(lambda: len(arrivals) == len(OFFSETS_MS), what="every command")
        seqs = [FlightCommand.model_validate_json(data).seq for _, data in arrivals]
        assert seqs == list(range(len(OFFSETS_MS)))
        assert poses == [], "--keys filters"
        attempts.append(timing_errors(arrivals, speed))
        if max(attempts[-1]) < TOLERANCE_MS:
            break
    assert min(max(a) for a in attempts) < TOLERANCE_MS, attempts


def test_replay_without_keys_plays_every_key_byte_for_byte(
    bus: Bus, zenoh_router: str, recording: Path
) -> None:
    got: list[tuple[str, bytes]] = []
    bus.subscribe_raw("wingman/**", lambda key, data: got.append((key, data)))
    result = run_replay(zenoh_router, str(recording), "--speed", "10")
    assert result.returncode == 0, result.stderr
    wait_for(lambda: len(got) == 2 * len(OFFSETS_MS), what="every message")
    assert [k for k, _ in got[:2]] == ["wingman/drones/d1/cmd", "wingman/bodies/d1/pose"]
    assert got[0][1] == command(0)
    assert "replayed 30 messages" in result.stderr


def test_replay_with_no_match_fails(zenoh_router: str, recording: Path) -> None:
    result = run_replay(zenoh_router, str(recording), "--keys", "wingman/nothing/**")
    assert result.returncode == 1
    assert "no message matched" in result.stderr


def test_loop_plays_again_until_stopped(bus: Bus, zenoh_router: str, recording: Path) -> None:
    seqs: list[int] = []
    bus.subscribe(bus.keys.command("*"), FlightCommand, lambda c: seqs.append(c.seq))
    command_line = wingman_command(
        "replay", str(recording), "--loop", "--speed", "5", "--keys", "**/cmd"
    )
    with running([*command_line, "--connect", zenoh_router]) as proc:
        wait_for(lambda: len(seqs) > 2 * len(OFFSETS_MS), what="a second pass")
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    n = len(OFFSETS_MS)
    assert seqs[: 2 * n] == list(range(n)) * 2


def test_replay_mocap_plays_only_mocap_keys(zenoh_router: str, recording: Path) -> None:
    poses: list[BodyPose] = []
    commands: list[FlightCommand] = []
    options = ZenohOptions(connect=(zenoh_router,))
    with Bus(options) as listener, Bus(options) as player:
        listener.subscribe(listener.keys.body_pose("*"), BodyPose, poses.append)
        listener.subscribe(listener.keys.command("*"), FlightCommand, commands.append)
        stats = replay_mocap(player, recording, speed=10.0)
        wait_for(lambda: len(poses) == len(OFFSETS_MS), what="every pose")
    assert stats.total() == len(OFFSETS_MS) and stats.passes == 1
    assert [p.frame_seq for p in poses] == list(range(len(OFFSETS_MS)))
    assert commands == []


def test_replay_can_move_a_recording_to_another_prefix(zenoh_router: str, recording: Path) -> None:
    got: list[str] = []
    options = ZenohOptions(connect=(zenoh_router,))
    with Bus(options) as listener, Bus(options) as player:
        listener.subscribe_raw("**", lambda key, _data: got.append(key))
        stop = threading.Event()
        replay(
            player,
            recording,
            keys=["**/cmd"],
            speed=20.0,
            stop=stop,
            from_prefix="wingman",
            to_prefix="lab-b",
        )
        wait_for(lambda: len(got) == len(OFFSETS_MS), what="every command")
    assert set(got) == {"lab-b/drones/d1/cmd"}


def test_replay_never_republishes_the_derived_foxglove_channels(
    zenoh_router: str, recording: Path
) -> None:
    """They are in the file beside the poses, but they are not keys."""
    with Recording(recording) as file:
        channels = file.channels()
    assert channels["/wingman/tf"] == "foxglove.FrameTransform"
    assert channels["/wingman/scene"] == "foxglove.SceneUpdate"
    got: list[str] = []
    options = ZenohOptions(connect=(zenoh_router,))
    with Bus(options) as listener, Bus(options) as player:
        listener.subscribe_raw("**", lambda key, _data: got.append(key))
        stats = replay(player, recording, speed=20.0)
        wait_for(lambda: len(got) == 2 * len(OFFSETS_MS), timeout=30, what="every message")
        time.sleep(0.2)  # nothing more comes
    assert set(stats.published) == set(got) == {"wingman/drones/d1/cmd", "wingman/bodies/d1/pose"}
    assert stats.total() == len(got) == 2 * len(OFFSETS_MS)


def test_stop_ends_a_replay_early(zenoh_router: str, tmp_path: Path) -> None:
    path = tmp_path / "long.mcap"
    with FlightRecorder(path) as rec:
        rec.write("wingman/drones/d1/cmd", command(0), T0)
        rec.write("wingman/drones/d1/cmd", command(1), T0 + 3_600 * 10**9)  # an hour later
    stop = threading.Event()
    with Bus(ZenohOptions(connect=(zenoh_router,))) as player:
        timer = threading.Timer(0.2, stop.set)
        timer.start()
        started = time.monotonic()
        stats = replay(player, path, stop=stop)
        timer.join()
    assert time.monotonic() - started < 5
    assert stats.total() == 1


def test_a_replay_stopped_before_its_first_pass_still_returns_its_stats(
    zenoh_router: str, recording: Path
) -> None:
    stop = threading.Event()
    stop.set()  # SIGTERM before the first message, or between two passes of a loop
    with Bus(ZenohOptions(connect=(zenoh_router,))) as player:
        stats = replay(player, recording, loop=True, stop=stop)
    assert stats.total() == 0
    assert stats.passes == 0


def test_the_bad_speeds_and_key_expressions_are_refused(zenoh_router: str, recording: Path) -> None:
    assert run_replay(zenoh_router, str(recording), "--speed", "0").returncode == 2
    assert run_replay(zenoh_router, str(recording), "--keys", "a//b").returncode == 2
    with pytest.raises(ValueError, match="speed"):
        replay(None, recording, speed=-1)
