"""``wingman record`` as a real subprocess, behind a real router."""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

from shared.bus import Bus
from shared.models import BodyPose, FlightCommand
from shared.recording import Recording, read_messages
from shared.recording.reader import recording_parts
from shared.recording.schemas import model_for_schema_name
from tests.recording.test_frame_poses import ingested
from tests.support.procs import ROOT, env_for_child, running, wait_for, wingman_command

pytestmark = pytest.mark.integration

#: The derived Foxglove channels of a recording under the default prefix, by topic.
FOXGLOVE_SCHEMAS = {
    "/wingman/tf": "foxglove.FrameTransform",
    "/wingman/scene": "foxglove.SceneUpdate",
}
#: A key of no Wingman model: recorded with no schema when its payload is JSON.
OTHER_KEY = "wingman/lab/notes"


def recorder(out: Path, endpoint: str, *extra: str) -> list[str]:
    return wingman_command("record", "-o", str(out), "--connect", endpoint, *extra)


def wait_ready(bus: Bus, proc: subprocess.Popen[bytes], log: Path) -> None:
    """Until the recorder's liveliness token is up (it is declared after its subscriber)."""

    def ready() -> bool:
        if proc.poll() is not None:
            raise AssertionError(f"the recorder exited: {log.read_text()}")
        return bool(bus.alive_now(bus.keys.alive("record", "*"), timeout_s=0.3))

    wait_for(ready, timeout=20, what="the recorder's liveliness token")


def recorded_so_far(base: Path) -> list:
    """Every message flushed so far, from a recording still being written."""
    try:
        return list(read_messages(base))
    except (FileNotFoundError, OSError):
        return []


def stop(proc: subprocess.Popen[bytes], log: Path) -> None:
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(15) == 0, log.read_text()


def test_record_then_read_back(bus: Bus, zenoh_router: str, tmp_path: Path, samples) -> None:
    out = tmp_path / "runs" / "flight.mcap"
    log = tmp_path / "record.log"
    sent = [(key, msg) for i in range(4) for key, msg in samples(i)]
    with running(recorder(out, zenoh_router), log=log) as proc:
        wait_ready(bus, proc, log)
        for key, message in sent:
            bus.put(key, message)
        bus.put(OTHER_KEY, b'{"rate_hz": 120.0}')
        bus.put(OTHER_KEY, b"not json: skipped")
        # The flush timer makes them readable within a second, while it still records.
        wait_for(lambda: len(recorded_so_far(out)) == len(sent) + 1, what="every message on disk")
        stop(proc, log)
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "a clean stop writes the summary"
        assert summary.chunk_indexes, "and the chunk index"
        by_topic = {c.topic: c for c in summary.channels.values()}
        # Beside the keys, the derived Foxglove channels of the poses.
        assert set(by_topic) == {key for key, _ in sent} | {OTHER_KEY} | set(FOXGLOVE_SCHEMAS)
        got: dict[str, list] = {}
        derived: Counter[str] = Counter()
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json"
            if channel.topic in FOXGLOVE_SCHEMAS:
                assert schema is not None and schema.name == FOXGLOVE_SCHEMAS[channel.topic]
                derived[channel.topic] += 1
                continue
            if channel.topic == OTHER_KEY:
                assert schema is None and channel.schema_id == 0
                assert message.data == b'{"rate_hz": 120.0}'
                continue
            assert schema is not None and schema.encoding == "jsonschema"
            model = model_for_schema_name(schema.name)
            decoded = model.model_validate_json(message.data)
            got.setdefault(channel.topic, []).append(decoded)
            stamp = getattr(decoded, "stamp_ns", None) or decoded.assigned_at_ns  # type: ignore[attr-defined]  # a FormationAssignment
            assert message.publish_time == stamp
            assert abs(message.log_time - time.time_ns()) < 60e9
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    expected: dict[str, list] = {}
    for key, message in sent:
        expected.setdefault(key, []).append(message)
    assert got == expected
    # The samples' stamps are 1 ns apart: within a derived period, so each body's first
    # pose is derived and the rest are thinned out (every pose itself is kept, above).
    poses = len({m.body for _, m in sent if isinstance(m, BodyPose)})
    assert derived == {"/wingman/tf": poses, "/wingman/scene": poses}
    assert metadata["wingman"]["fleet"] == (ROOT / "config" / "fleet.yaml").read_text()
    assert metadata["wingman"]["keys"] == "wingman/**"
    text = log.read_text()
    assert "1 skipped" in text and f"recorded {len(sent) + 1} messages" in text
    assert f"/wingman/tf: {poses} (derived, for Foxglove)" in text


def test_kill_9_keeps_everything_but_the_last_second(
    bus: Bus, zenoh_router: str, tmp_path: Path
) -> None:
    out = tmp_path / "crash.mcap"
    log = tmp_path / "record.log"
    sent: list[tuple[int, int]] = []  # (seq, sent at ns)
    done = threading.Event()

    def publish() -> None:
        # Blocking, not dropping, when Zenoh's queues are full (a loaded test box): a
        # message missing from the file is then the recorder's loss, not the network's.
        pub = bus.raw_publisher(bus.keys.command("d1"), express=False, block=True)
        seq = 0
        while not done.wait(0.005):  # ~200 Hz
            now = time.time_ns()
            cmd = FlightCommand(drone="d1", seq=seq, stamp_ns=now, mode="hover", source="t")
            pub.put(cmd.model_dump_json().encode())
            sent.append((seq, now))
            seq += 1

    with running(recorder(out, zenoh_router), log=log) as proc:
        wait_ready(bus, proc, log)
        publisher = threading.Thread(target=publish, daemon=True)
        publisher.start()
        try:
            # Until the file on disk covers 2 s of publishing: ~3 s in all.
            wait_for(
                lambda: (m := recorded_so_far(out)) and m[-1].log_time_ns - m[0].log_time_ns > 2e9,
                timeout=20,
                what="2 s on disk",
            )
            proc.kill()
            killed_at = time.time_ns()
            proc.wait(10)
        finally:
            done.set()
            publisher.join()
    with Recording(out) as recording:
        assert not recording.complete, "kill -9 leaves no summary"
        seqs = [m.message.seq for m in recording.messages()]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    first = seqs[0]
    assert dict(sent)[first] - sent[0][1] < 0.5e9, "recording began with the publishing"
    must_have = {seq for seq, at in sent if seq >= first and at <= killed_at - 1.5e9}
    assert must_have, "published for more than 1.5 s"
    sent_at = dict(sent)
    assert must_have <= set(seqs), (
        f"{len(must_have - set(seqs))} missing, first {min(must_have - set(seqs))}; "
        f"the last recorded was sent {(killed_at - sent_at[seqs[-1]]) / 1e9:.2f} s before the kill"
    )


def test_split_size_records_numbered_parts(bus: Bus, zenoh_router: str, tmp_path: Path) -> None:
    out = tmp_path / "split.mcap"
    log = tmp_path / "record.log"
    count = 600
    with running(recorder(out, zenoh_router, "--split-size", "0.02"), log=log) as proc:
        wait_ready(bus, proc, log)
        # A burst this size overflows Zenoh's queues, which drop by default: block instead.
        pub = bus.raw_publisher(bus.keys.command("d1"), express=False, block=True)
        for seq in range(count):
            cmd = FlightCommand(drone="d1", seq=seq, stamp_ns=seq, mode="hover", source="t")
            pub.put(cmd.model_dump_json().encode())
        wait_for(lambda: len(recorded_so_far(out)) == count, what="every message on disk")
        stop(proc, log)
    parts = recording_parts(out)
    assert len(parts) >= 3
    seqs = []
    for part in parts:
        assert part.stat().st_size <= 20_000
        with Recording(part) as recording:
            assert recording.complete
            seqs += [m.message.seq for m in recording.messages()]
    assert sorted(seqs) == list(range(count))


def test_an_existing_file_is_refused(zenoh_router: str, tmp_path: Path) -> None:
    out = tmp_path / "exists.mcap"
    out.write_bytes(b"keep me")
    result = subprocess.run(
        recorder(out, zenoh_router),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert result.returncode == 1
    assert "never overwritten" in result.stderr
    assert out.read_bytes() == b"keep me"


def test_an_output_that_cannot_be_created_is_an_error(zenoh_router: str, tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    result = subprocess.run(
        recorder(blocker / "run.mcap", zenoh_router),
        env=env_for_child(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert result.returncode == 1
    assert "cannot create" in result.stderr


def test_help_lists_record_and_replay() -> None:
    out = subprocess.run(
        wingman_command("--help"), env=env_for_child(), capture_output=True, text=True, check=True
    ).stdout
    assert "record" in out and "replay" in out


def test_body_pose_keys_are_heard_only_while_no_frame_comes(
    bus: Bus, zenoh_router: str, tmp_path: Path
) -> None:
    """With frames coming the recorder writes their bodies on the pose keys and stops
    hearing those keys, so that mocap's own pose puts match no subscriber and go
    nowhere; each pose is in the recording once. Frames stop: it hears the keys again."""
    out = tmp_path / "poses.mcap"
    log = tmp_path / "record.log"
    frame_pub = bus.raw_publisher(bus.keys.mocap_frame())
    pose_pubs = {b: bus.raw_publisher(bus.keys.body_pose(b)) for b in ("d1", "pointer")}
    sent: list[bytes] = []
    with running(recorder(out, zenoh_router), log=log) as proc:
        wait_ready(bus, proc, log)
        wait_for(lambda: pose_pubs["d1"].matching(), what="the recorder hearing the pose keys")
        seq = 0

        def publish_frame() -> bool:
            nonlocal seq
            seq += 1
            frame, poses = ingested(["d1", "pointer"], seq=seq, stamp=time.time_ns())
            frame_pub.put(frame)  # as mocap ingestion does: the frame, then each pose
            for body, pose in zip(("d1", "pointer"), poses, strict=True):
                pose_pubs[body].put(pose)
            sent.extend(poses)
            return not pose_pubs["d1"].matching()

        wait_for(publish_frame, interval=0.01, what="the pose keys unheard while frames come")
        for _ in range(20):
            publish_frame()
        wait_for(lambda: pose_pubs["d1"].matching(), what="the pose keys heard once frames stop")
        _, after = ingested(["d1"], seq=seq + 1, stamp=time.time_ns())
        pose_pubs["d1"].put(after[0])
        sent.append(after[0])
        wait_for(
            lambda: sum(m.key.endswith("/pose") for m in recorded_so_far(out)) == len(sent),
            what="every pose on disk",
        )
        stop(proc, log)
    poses = [m.data for m in read_messages(out) if m.key.endswith("/pose")]
    assert sorted(poses) == sorted(sent)  # each once: from its frame, or (the last) its key
    text = log.read_text()
    assert "MocapFrames come: recording the bodies' poses from them" in text
    assert "no MocapFrame: hearing each body's own pose key" in text
