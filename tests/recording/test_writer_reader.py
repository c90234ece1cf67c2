"""FlightRecorder and the reader on real files, without Zenoh."""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from shared.keys import Keys
from shared.models import FlightCommand
from shared.recording import FlightRecorder, Recording, part_path, read_messages
from shared.recording.foxglove import is_derived_topic
from shared.recording.reader import recording_parts
from shared.recording.schemas import model_for_schema_name
from shared.recording.writer import METADATA_NAME, wingman_version

T0 = 1_700_000_000_000_000_000


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def command(seq: int, stamp_ns: int = T0) -> bytes:
    return (
        FlightCommand(drone="d1", seq=seq, stamp_ns=stamp_ns, mode="hover", source="t")
        .model_dump_json()
        .encode()
    )


def test_a_recording_reads_back_with_mcaps_reader(tmp_path: Path, samples) -> None:
    path = tmp_path / "run.mcap"
    written = []
    with FlightRecorder(path, fleet_text="drones: []\n", metadata={"note": "x"}) as rec:
        for i in range(5):
            for key, message in samples(i):
                log_time = T0 + 10_000_000 * i
                assert rec.write(key, message.model_dump_json().encode(), log_time)
                written.append((key, message, log_time))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        derived = sum(rec.stats.derived.values())  # the poses' Foxglove messages
        assert summary is not None
        assert summary.statistics.message_count == len(written) + derived
        topics = {c.topic: c for c in summary.channels.values()}
        assert {t for t in topics if not is_derived_topic(t)} == {key for key, _, _ in written}
        for channel in topics.values():
            assert channel.message_encoding == "json"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema"
            json.loads(schema.data)
        got = [
            (channel.topic, model_for_schema_name(schema.name).model_validate_json(m.data), m)
            for schema, channel, m in reader.iter_messages(log_time_order=False)
            if not is_derived_topic(channel.topic)
        ]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert [(k, msg) for k, msg, _ in got] == [(k, msg) for k, msg, _ in written]
    for (_, message, log_time), (_, _, record) in zip(written, got, strict=True):
        assert record.log_time == log_time
        stamp = getattr(message, "stamp_ns", None) or message.assigned_at_ns
        assert record.publish_time == stamp
    assert metadata[METADATA_NAME]["fleet"] == "drones: []\n"
    assert metadata[METADATA_NAME]["wingman_version"] == wingman_version() != "unknown"
    assert metadata[METADATA_NAME]["note"] == "x"


def test_our_reader_decodes_models_and_raw_json(tmp_path: Path, samples) -> None:
    path = tmp_path / "run.mcap"
    key, pose = samples(1)[1]
    with FlightRecorder(path) as rec:
        rec.write(key, pose.model_dump_json().encode(), T0)
        rec.write("wingman/lab/notes", b'{"rate_hz": 120.0, "stamp_ns": 42}', T0 + 1)
        rec.write("wingman/lab/notes", b'{"rate_hz": 119.0}', T0 + 2)
    got = list(read_messages(path))
    assert [(m.key, m.log_time_ns, m.publish_time_ns) for m in got] == [
        (key, T0, pose.stamp_ns),
        ("wingman/lab/notes", T0 + 1, 42),
        ("wingman/lab/notes", T0 + 2, T0 + 2),
    ]
    assert got[0].message == pose and got[0].is_model
    assert got[1].message == {"rate_hz": 120.0, "stamp_ns": 42} and not got[1].is_model
    with Recording(path) as recording:
        assert recording.complete
        assert recording.channels() == {
            key: "wingman.BodyPose",
            "wingman/lab/notes": "",
            "/wingman/tf": "foxglove.FrameTransform",
            "/wingman/scene": "foxglove.SceneUpdate",
        }
        assert [m.key for m in recording.messages(["**/lab/**"])] == ["wingman/lab/notes"] * 2


def test_payloads_that_are_not_json_are_skipped_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with FlightRecorder(path) as rec:
        assert not rec.write("wingman/lab/notes", b"\xff\xfe binary", T0)
        assert not rec.write("wingman/drones/d1/cmd", b"not json", T0)
        assert not rec.write("wingman/drones/d1/cmd", b'{"x": NaN}', T0)
        # JSON, but not a FlightCommand: kept as it was, stamped with log time.
        assert rec.write("wingman/drones/d1/cmd", b'{"seq": -1, "stamp_ns": 5}', T0 + 7)
    assert rec.stats.skipped == Counter({"wingman/drones/d1/cmd": 2, "wingman/lab/notes": 1})
    assert rec.stats.invalid == Counter({"wingman/drones/d1/cmd": 1})
    (only,) = read_messages(path)
    assert only.publish_time_ns == T0 + 7 and only.message == {"seq": -1, "stamp_ns": 5}


def test_explicit_publish_time_and_invalid_stamps(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with FlightRecorder(path) as rec:
        rec.write("wingman/drones/d1/cmd", command(1), T0, publish_time_ns=T0 - 5)
        rec.write("wingman/x", b'{"stamp_ns": -3}', T0 + 1)
        rec.write("wingman/x", b'{"stamp_ns": true}', T0 + 2)
        rec.write("wingman/x", b'{"stamp_ns": 1e9}', T0 + 3)
        with pytest.raises(ValueError, match="log_time_ns"):
            rec.write("wingman/x", b"{}", -1)
    assert [m.publish_time_ns for m in read_messages(path)] == [T0 - 5, T0 + 1, T0 + 2, T0 + 3]


def test_recordings_are_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        FlightRecorder(path)
    assert path.read_bytes() == b"precious"


def test_the_flush_timer_closes_the_open_chunk(tmp_path: Path) -> None:
    clock = FakeClock()
    path = tmp_path / "run.mcap"
    rec = FlightRecorder(path, flush_interval_s=1.0, clock=clock)
    for seq in range(3):
        rec.write("wingman/drones/d1/cmd", command(seq), T0 + seq)
    # Still in the open chunk (1 MiB): nothing readable yet.
    with Recording(path) as live:
        assert not live.complete and list(live.messages()) == []
    assert rec.seconds_until_flush() == pytest.approx(1.0)
    clock.now += 1.0
    assert rec.seconds_until_flush() == 0.0
    assert rec.flush_if_due()
    with Recording(path) as live:
        assert not live.complete
        assert [m.message.seq for m in live.messages()] == [0, 1, 2]
        assert live.metadata()["prefix"] == "wingman"
    # Written after a flush, checked by the next write once the interval has passed.
    rec.write("wingman/drones/d1/cmd", command(3), T0 + 3)
    clock.now += 1.5
    rec.write("wingman/drones/d1/cmd", command(4), T0 + 4)
    with Recording(path) as live:
        assert [m.message.seq for m in live.messages()] == [0, 1, 2, 3, 4]
    assert rec.stats.timed_flushes == 2
    assert not rec.flush_if_due()  # not due again yet
    rec.close()
    with Recording(path) as done:
        assert done.complete and len(list(done.messages())) == 5


def test_a_file_cut_anywhere_reads_up_to_its_last_complete_chunk(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    ends = []  # file size after each chunk, and how many messages it held by then
    with FlightRecorder(path, fsync=False) as rec:
        for seq in range(60):
            rec.write("wingman/drones/d1/cmd", command(seq), T0 + seq)
            if seq % 10 == 9:
                rec.flush()
                ends.append((path.stat().st_size, seq + 1))
    data = path.read_bytes()
    header_end = ends[0][0] - 1  # somewhere inside the first chunk
    for cut in [header_end, *range(ends[0][0], len(data), 97)]:
        damaged = tmp_path / f"cut-{cut}.mcap"
        damaged.write_bytes(data[:cut])
        expected = max([n for size, n in ends if size <= cut], default=0)
        with Recording(damaged) as recording:
            seqs = [m.message.seq for m in recording.messages()]
        # Every complete chunk, and nothing more than was written.
        assert seqs[:expected] == list(range(expected)), cut
        assert seqs == list(range(len(seqs))), cut


def test_zeros_after_a_crash_end_the_readable_part(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    rec = FlightRecorder(path)
    rec.write("wingman/drones/d1/cmd", command(1), T0)
    rec.flush()
    with open(path, "ab") as f:
        f.write(b"\0" * 4096)
    with Recording(path) as recording:
        assert [m.message.seq for m in recording.messages()] == [1]
        assert recording.truncated_bytes == 4096
    rec.close()


def test_rotation_by_size_splits_into_parts_that_hold_every_message(tmp_path: Path) -> None:
    base = tmp_path / "run.mcap"
    split = 20_000
    with FlightRecorder(base, split_size_bytes=split, keys=Keys()) as rec:
        for seq in range(2000):
            key = f"wingman/drones/d{seq % 3 + 1}/cmd"
            rec.write(key, command(seq, T0 + seq), T0 + seq)
    parts = recording_parts(base)
    assert not base.exists()
    assert parts == rec.stats.parts == [part_path(base, i) for i in range(len(parts))]
    assert len(parts) >= 5
    seqs = []
    for index, part in enumerate(parts):
        assert part.stat().st_size <= split
        with Recording(part) as recording:
            assert recording.complete
            assert recording.metadata()["part"] == str(index)
            # Every part stands alone: its own schemas and channels.
            assert set(recording.channels().values()) == {"wingman.FlightCommand"}
            seqs += [m.message.seq for m in recording.messages()]
    assert seqs == list(range(2000))
    assert [m.message.seq for m in read_messages(base)] == seqs


def test_rotation_by_duration(tmp_path: Path) -> None:
    base = tmp_path / "run.mcap"
    with FlightRecorder(base, split_duration_s=1.0) as rec:
        for i in range(36):  # 0 .. 3.5 s of log time
            rec.write("wingman/drones/d1/cmd", command(i), T0 + i * 100_000_000)
    spans = []
    for part in recording_parts(base):
        times = [m.log_time_ns for m in read_messages(part)]
        spans.append((len(times), times[-1] - times[0]))
    assert [n for n, _ in spans] == [10, 10, 10, 6]
    assert all(span < 1_000_000_000 for _, span in spans)


def test_a_part_is_fsynced_and_closed_on_close(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    rec = FlightRecorder(path)
    rec.write("wingman/drones/d1/cmd", command(1), T0)
    rec.close()
    rec.close()
    with pytest.raises(RuntimeError):
        rec.write("wingman/drones/d1/cmd", command(2), T0)
    assert os.path.getsize(path) > 0


@pytest.mark.parametrize("content", [b"", b"\x89MC"])
def test_a_file_cut_before_its_first_record_is_an_empty_recording(
    tmp_path: Path, content: bytes
) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(content)
    with Recording(path) as recording:
        assert not recording.complete
        assert list(recording.messages()) == [] and recording.metadata() == {}


def test_a_file_that_is_not_mcap_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(b"PK\x03\x04 a zip file")
    with pytest.raises(McapError):
        Recording(path)


def test_keys_that_derive_nothing_are_checked_once_a_second_and_all_recorded(
    tmp_path: Path,
) -> None:
    """A command stream at 100 Hz: the first payload and then one a second (by their own
    stamps) are validated, so a bad payload between two checks is recorded uncounted,
    and a stream gone bad is counted within a second; every payload is recorded. (Poses
    are sampled at 20 Hz: test_foxglove.py.)"""
    path = tmp_path / "run.mcap"
    bad = b'{"v":1,"drone":"d1","seq":-1,"stamp_ns":%d,"mode":"hover","source":"t"}'
    with FlightRecorder(path) as rec:
        for i in range(300):  # 3 s
            stamp = T0 + i * 10_000_000
            payload = bad % stamp if i == 50 or i >= 150 else command(i, stamp)
            assert rec.write("wingman/drones/d1/cmd", payload, stamp + 1)
    # Checked at 0 s and 0.9 s (a period on, less a tenth for jitter): valid; then at
    # 1.8 s: bad, which is no sample, so every payload from then on is checked. The
    # bad payloads at 0.5 s and from 1.5 s to 1.8 s went unseen, and kept their stamps.
    assert rec.stats.invalid["wingman/drones/d1/cmd"] == 120
    assert rec.stats.written["wingman/drones/d1/cmd"] == 300
    times = [m.publish_time_ns for m in read_messages(path)]
    assert times == [T0 + i * 10_000_000 for i in range(180)] + [
        T0 + i * 10_000_000 + 1 for i in range(180, 300)
    ]
