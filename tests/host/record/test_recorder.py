"""Recorder: every topic round-trips (schema, encodings, JSON content, NaN as null), the schemas
describe the messages, a message that does not fit its topic is refused, flushing, rotation."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from record_samples import as_json, sample, schema_errors
from uwbswarm.record import TOPICS, Recorder, read_log
from uwbswarm.record import foxglove as fx


def record_every_topic(path: Path, count: int = 3, **options) -> Recorder:
    recorder = Recorder(path, drone_id=7, metadata={"run": "test"}, **options)
    for k in range(count):
        for topic in TOPICS:
            recorder.write(topic, 10.0 + k, sample(topic, k))
    return recorder


def test_every_topic_round_trips_with_its_schema_and_nan_as_null(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    record_every_topic(path).close()
    log = read_log(path)
    assert log.complete and log.recovery == f"complete, {3 * len(TOPICS)} messages"
    assert log.metadata["uwbswarm"]["drone_id"] == "7" and log.metadata["uwbswarm"]["run"] == "test"
    for topic, spec in TOPICS.items():
        assert log.encodings[topic] == "json"
        schema = log.schemas[topic]
        assert (schema.name, schema.encoding) == (spec.schema_name, "jsonschema")
        assert schema.document() == spec.schema
        messages = log.topic(topic)
        assert [m.log_time_ns for m in messages] == [10_000_000_000, 11_000_000_000, 12_000_000_000]
        for k, message in enumerate(messages):
            expected = {**as_json(sample(topic, k)), "t_s": 10.0 + k}
            assert message.data == expected, topic
            assert schema_errors(message.data, spec.schema) == [], topic
    # NaN became null, not the non-JSON token NaN
    assert log.topic("/ranges")[0].data["distance_m"][0][2] is None
    assert log.topic("/estimate/tracks")[0].data["positions_enu_m"][2] == [None, None, None]


def test_finished_log_opens_with_make_reader_and_lists_schemas_and_channels(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    record_every_topic(path).close()
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        assert summary.statistics.message_count == 3 * len(TOPICS)
        count = sum(1 for _ in reader.iter_messages())
    assert count == 3 * len(TOPICS)
    assert set(topics) == set(TOPICS)
    for topic, schema in topics.items():
        assert (schema.name, schema.encoding) == (TOPICS[topic].schema_name, "jsonschema")
        assert json.loads(schema.data)["title"] == schema.name
    # /board/rx and /board/tx share one schema record
    assert len(summary.schemas) == len({spec.schema_name for spec in TOPICS.values()})


def test_only_written_topics_get_a_channel(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    with Recorder(path, drone_id=1) as recorder:
        recorder.write("/status", 1.0, sample("/status", 0))
    assert read_log(path).topics == ["/status"]


@pytest.mark.parametrize("topic", list(TOPICS))
def test_missing_required_key_is_refused_naming_topic_and_key(tmp_path: Path, topic: str) -> None:
    recorder = Recorder(tmp_path / "log.mcap", drone_id=1)
    for key in TOPICS[topic].required:
        message = dict(sample(topic, 0))
        del message[key]
        with pytest.raises(ValueError, match=f"{topic}: message lacks required key '{key}'"):
            recorder.write(topic, 1.0, message)
    recorder.close()
    assert read_log(tmp_path / "log.mcap").messages == []


def test_required_lists_are_the_keys_the_samples_have() -> None:
    # a schema requiring a key the daemon's message lacks would raise in flight; every sample
    # carries every required key, and the Foxglove ones require what Foxglove requires
    assert TOPICS["/estimate/self"].required == ("timestamp", "frame_id", "pose")
    assert TOPICS["/events"].required == ("timestamp", "level", "message", "name", "file", "line")
    assert TOPICS["/ranges"].required == ("node_ids", "distance_m", "sigma_m", "age_s")


def test_bad_topic_time_or_value_is_refused(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "log.mcap", drone_id=1)
    with pytest.raises(ValueError, match="unknown topic '/nope'"):
        recorder.write("/nope", 1.0, {})
    with pytest.raises(ValueError, match="/status: a message must be a mapping"):
        recorder.write("/status", 1.0, ["state"])  # type: ignore[arg-type]
    for now_s in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="now_s must be a finite number of seconds >= 0"):
            recorder.write("/status", now_s, sample("/status", 0))
    with pytest.raises(ValueError, match=r"/commands: fields\.when: a value of type object has no JSON form"):
        recorder.write("/commands", 1.0, {**sample("/commands", 0), "fields": {"when": object()}})
    recorder.close()
    with pytest.raises(ValueError, match="closed"):
        recorder.write("/status", 2.0, sample("/status", 0))


def test_infinities_become_null_and_given_t_s_is_kept(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    with Recorder(path, drone_id=1) as recorder:
        recorder.write("/formation/error", 3.0, {"error_m": math.inf, "target_enu_m": None,
                                                 "estimate_enu_m": np.array([1.0, -np.inf, 2.0]),
                                                 "t_s": 2.5, "node_id": np.int64(4)})
    data = read_log(path).topic("/formation/error")[0].data
    assert data == {"error_m": None, "target_enu_m": None, "estimate_enu_m": [1.0, None, 2.0],
                    "t_s": 2.5, "node_id": 4}


def test_foxglove_builders_fit_the_foxglove_schemas() -> None:
    positions = [[1.0, 2.0, 3.0], [math.nan] * 3]
    update = fx.scene_update_spheres(1.5, [4, 5], positions)
    assert [e["id"] for e in update["entities"]] == ["node-4"]  # the NaN node is left out
    assert schema_errors(update, fx.SCENE_UPDATE) == []
    pose = fx.pose_in_frame(1.5, [1, 2, 3], yaw_enu_rad=math.pi / 2)
    assert pose["timestamp"] == {"sec": 1, "nsec": 500_000_000}
    assert pose["pose"]["orientation"]["z"] == pytest.approx(math.sqrt(0.5))
    assert schema_errors(pose, fx.POSE_IN_FRAME) == []
    assert schema_errors(fx.location_fix(2.0, 47.0, 8.0, 400.0), fx.LOCATION_FIX) == []
    assert schema_errors(fx.log_entry(2.0, 4, "boom", "daemon"), fx.LOG) == []
    assert fx.log_entry(2.0, "warning", "x", "d")["level"] == 3
    with pytest.raises(ValueError, match="log level 'loud'"):
        fx.log_entry(2.0, "loud", "x", "d")
    with pytest.raises(ValueError, match="finite time >= 0"):
        fx.timestamp(-1.0)
    assert fx.timestamp(2.9999999999) == {"sec": 3, "nsec": 0}


def _structure(node: object, path: str, out: list[str]) -> list[str]:
    """What of a JSON Schema a reader of the messages depends on (not the descriptions)."""
    if isinstance(node, dict):
        for key in ("type", "title", "required", "const", "minimum", "maximum", "minItems",
                    "maxItems", "contentEncoding"):
            if key in node:
                out.append(f"{path}/{key} {json.dumps(node[key])}")
        for key, value in node.get("properties", {}).items():
            _structure(value, f"{path}.{key}", out)
        if "items" in node:
            _structure(node["items"], f"{path}[]", out)
        for k, value in enumerate(node.get("oneOf", [])):
            _structure(value, f"{path}|{k}", out)
    return out


# sha256 (first 16 hex digits) of _structure() of foxglove/foxglove-sdk's own
# schemas/jsonschema/*.json at commit ca8a1ced73b2 (August 2026), computed from those files.
FOXGLOVE_STRUCTURE = {"foxglove.SceneUpdate": "11c605d77ba9fa70",
                      "foxglove.PoseInFrame": "ba5006423b00d3e4",
                      "foxglove.LocationFix": "87602bb3ba2fbf56",
                      "foxglove.Log": "699e72d6f340c69b"}


@pytest.mark.parametrize("name", list(FOXGLOVE_STRUCTURE))
def test_foxglove_schemas_have_foxglove_s_structure(name: str) -> None:
    text = "\n".join(sorted(_structure(fx.SCHEMAS[name], "", [])))
    assert hashlib.sha256(text.encode()).hexdigest()[:16] == FOXGLOVE_STRUCTURE[name]


def test_mcap_writer_flush_still_closes_the_open_chunk(tmp_path: Path) -> None:
    # maybe_flush() relies on the public Writer.flush() of mcap 1.6.0 writing the open chunk;
    # if a later mcap stops doing so, crash recovery silently loses up to a chunk: fail here.
    path = tmp_path / "raw.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream, chunk_size=1 << 20)
        writer.start()
        schema = writer.register_schema("s", "jsonschema", b"{}")
        channel = writer.register_channel("/t", "json", schema)
        writer.add_message(channel, log_time=1, data=b"{}", publish_time=1)
        size_before = stream.tell()
        writer.flush()
        assert stream.tell() > size_before
        log = read_log(path)
    assert len(log.messages) == 1 and not log.complete


def test_maybe_flush_every_flush_every_s_puts_messages_on_disk(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    recorder = Recorder(path, drone_id=1, flush_every_s=1.0)
    flushed_at = []
    for k in range(50):
        now_s = 100.0 + 0.1 * k
        recorder.write("/status", now_s, sample("/status", k))
        if recorder.maybe_flush(now_s):
            flushed_at.append(k)
            assert len(read_log(path).messages) == k + 1  # readable now, before close()
    assert flushed_at == [10, 20, 30, 40]
    assert recorder.flushes == 4 and recorder.messages_flushed == 41
    assert recorder.maybe_flush(200.0) and recorder.messages_flushed == 50
    assert not recorder.maybe_flush(300.0)  # nothing new: no flush
    recorder.close()
    assert read_log(path).complete


def test_rotation_by_duration_and_size_never_overwrites(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    path.write_bytes(b"an earlier flight")  # kept: the recorder takes the next free name
    recorder = Recorder(path, drone_id=2, rotate_after_s=10.0)
    for k in range(35):
        recorder.write("/status", float(k), sample("/status", k))
    recorder.close()
    assert path.read_bytes() == b"an earlier flight"
    assert [p.name for p in recorder.paths] == ["flight-001.mcap", "flight-002.mcap",
                                                "flight-003.mcap", "flight-004.mcap"]
    logs = [read_log(p) for p in recorder.paths]
    assert all(log.complete and log.schemas["/status"].name == "uwbswarm.Status" for log in logs)
    assert [len(log.messages) for log in logs] == [10, 10, 10, 5]
    assert [m.data["t_s"] for log in logs for m in log.messages] == [float(k) for k in range(35)]

    by_size = Recorder(tmp_path / "big.mcap", drone_id=2, rotate_bytes=4000, flush_every_s=1.0)
    for k in range(400):
        by_size.write("/ranges", 0.25 * k, sample("/ranges", k))
        by_size.maybe_flush(0.25 * k)
    by_size.close()
    sizes = [p.stat().st_size for p in by_size.paths]
    assert len(sizes) > 3
    counts = [len(read_log(p).messages) for p in by_size.paths]
    assert sum(counts) == 400
    # a file is cut at the first write after its size on disk passes rotate_bytes, so it
    # overshoots by at most one flush interval's chunk (4 messages) and its summary
    assert all(4000 <= size < 4000 + 4 * 600 + 2000 for size in sizes[:-1]), sizes


def test_recorder_refuses_bad_options(tmp_path: Path) -> None:
    for options, match in (({"flush_every_s": 0.0}, "flush_every_s"),
                           ({"rotate_bytes": 0}, "rotate_bytes"),
                           ({"rotate_after_s": -1.0}, "rotate_after_s"),
                           ({"compression": "gzip"}, "compression")):
        with pytest.raises(ValueError, match=match):
            Recorder(tmp_path / "x.mcap", drone_id=1, **options)
