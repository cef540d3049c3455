"""Every message type of a recording: encoded by graspapp's checking encoder, byte-identical
to mcap_ros2's, written to MCAP and read back with the mcap reader + mcap_ros2's DecoderFactory."""

from __future__ import annotations

import io
import math
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from app.recording import messages as m
from app.recording.batch_writer import Batch, Block, add_messages
from app.recording.cdr import MessageValidationError, Template, compile_encoder
from app.recording.reader import yaw_pitch
from app.recording.record_table import RecordTable
from app.recording.recorder import orientation_from_yaw_pitch


def _hdr(frame: str = "hand") -> dict:
    return {"stamp": {"sec": 1_765_000_000, "nanosec": 123_456_789}, "frame_id": frame}


SAMPLES: dict[str, dict] = {
    m.JOINT_STATE: {"header": _hdr(), "name": ["thumb_proximal", "thumb_distal"],
                    "position": np.array([7950.0, 4200.5]), "velocity": np.zeros(0), "effort": np.zeros(0)},
    m.IMU: {"header": _hdr("imu"), "orientation": orientation_from_yaw_pitch(0.1, -0.2),
            "orientation_covariance": np.zeros(9), "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
            "angular_velocity_covariance": np.array([-1.0] + [0.0] * 8),
            "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.81},
            "linear_acceleration_covariance": np.array([-1.0] + [0.0] * 8)},
    m.IMAGE: {"header": _hdr("camera"), "height": 2, "width": 3, "encoding": "bgr8", "is_bigendian": 0,
              "step": 9, "data": bytes(range(18))},
    m.FINGERTIP_FRAME: {"header": _hdr("thumb"), "finger": "thumb", "sensor_type": "biotac_sp", "tick": 7,
                        "values": np.arange(54, dtype=np.uint16) * 75, "device_time_s": 0.123,
                        "receive_time_s": 0.125},
    m.CONTACT: {"header": _hdr(), "tick": 9, "thumb": True, "index": False, "ring": True, "zeta": 0.3, "psi": 3,
                "fingers": [{"finger": f, "sensor_type": "wts_ft", "updated": f != "ring",
                             "activation": np.linspace(0, 1, 32, dtype=np.float32) * (k + 1), "active": 10 + k}
                            for k, f in enumerate(("thumb", "index", "ring"))]},
    m.GRASP_COMMAND: {"header": _hdr(), "tick": 10, "phase": "grasp", "joint_names": ["a", "b", "c", "d", "e", "f"],
                      "targets": np.array([6000.0, 6001, 6002, 6003, 6004, 6005]),
                      "hold": np.array([6000.0, np.nan, np.nan, np.nan, 1.5, 2.5]),
                      "min_detector": np.array([False, True, False]), "complete": False},
    m.TREE_STATUS: {"header": _hdr("tree"), "tick": 11, "phase": "shake", "fault": "",
                    "nodes": [{"name": "graspapp", "type": "Selector", "parent": -1, "status": "RUNNING",
                               "feedback": ""},
                              {"name": "close with Kp1", "type": "CloseGrasp", "parent": 0, "status": "SUCCESS",
                               "feedback": "ok"}]},
    m.PHASE_CHANGE: {"header": _hdr("task"), "tick": 12, "phase": "lift", "previous": "grasp", "task_time_s": 0.98},
    m.GROUND_TRUTH: {"header": _hdr("object"), "tick": 13, "slip_mm": 1.25, "dropped": False},
    m.TF_MESSAGE: {"transforms": [
        {"header": _hdr(parent), "child_frame_id": child,
         "transform": {"translation": {"x": 0.1 * k, "y": -0.2, "z": 0.3},
                       "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(k / 2), "w": math.cos(k / 2)}}}
        for k, (parent, child) in enumerate([("world", "object"), ("right_l5", "right_l6"), ("hand", "ab")])]},
    m.STRING: {"data": '<root BTCPP_format="4"/>'},
    m.BT_LOG: {"timestamp": _hdr()["stamp"], "event_log": [
        {"timestamp": _hdr()["stamp"], "node_name": "close with Kp1", "uid": 17, "previous_status": "IDLE",
         "current_status": "RUNNING"}]},
    m.SCENE_UPDATE: {"deletions": [{"timestamp": _hdr()["stamp"], "type": 1, "id": ""}], "entities": [
        {"timestamp": _hdr()["stamp"], "frame_id": "object", "id": "object", "lifetime": {"sec": 0, "nanosec": 0},
         "frame_locked": True, "metadata": [{"key": "geom", "value": "can"}],
         "arrows": [{"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                              "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                     "shaft_length": 0.1, "shaft_diameter": 0.01, "head_length": 0.02, "head_diameter": 0.02,
                     "color": {"r": 1.0, "g": 0.0, "b": 0.0, "a": 1.0}}],
         "cubes": [{"pose": {"position": {"x": 0.5, "y": 0.0, "z": -0.1},
                             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "size": {"x": 1.0, "y": 2.0, "z": 0.04}, "color": {"r": 0.5, "g": 0.4, "b": 0.3, "a": 1.0}}],
         "spheres": [], "cylinders": [
             {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.06},
                       "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
              "size": {"x": 0.066, "y": 0.066, "z": 0.12}, "bottom_scale": 1.0, "top_scale": 1.0,
              "color": {"r": 0.1, "g": 0.2, "b": 0.8, "a": 1.0}}],
         "lines": [], "triangles": [], "texts": [], "models": []}]},
}


def test_every_schema_has_a_sample() -> None:
    assert set(SAMPLES) == set(m.SCHEMAS)
    assert set(m.TOPICS.values()) <= set(m.SCHEMAS)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_encoding_matches_mcap_ros2(name: str) -> None:
    ours = compile_encoder(name, m.SCHEMAS[name])(SAMPLES[name])
    reference = serialize_dynamic(name, m.SCHEMAS[name])[name](_plain(SAMPLES[name]))
    assert ours == reference


def _same(decoded, expected) -> None:
    if isinstance(expected, dict):
        for key, value in expected.items():
            _same(getattr(decoded, key), value)
    elif isinstance(expected, list) and expected and isinstance(expected[0], dict):
        assert len(decoded) == len(expected)
        for d, e in zip(decoded, expected, strict=True):
            _same(d, e)
    elif isinstance(expected, bytes):
        assert bytes(decoded) == expected
    elif isinstance(expected, list) and expected and isinstance(expected[0], str):
        assert list(decoded) == expected
    elif isinstance(expected, np.ndarray | list):
        assert len(decoded) == len(expected)
        np.testing.assert_allclose(np.asarray(decoded, dtype=float), np.asarray(expected, dtype=float),
                                   rtol=1e-6, equal_nan=True)
    elif isinstance(expected, float):
        assert math.isclose(decoded, expected, rel_tol=1e-6)
    else:
        assert decoded == expected


def test_round_trip_through_mcap() -> None:
    buf = io.BytesIO()
    writer = Writer(buf)
    writer.start(profile="ros2", library="test")
    channels = {}
    for i, name in enumerate(sorted(SAMPLES)):
        schema = writer.register_schema(name, "ros2msg", m.SCHEMAS[name].encode())
        channels[name] = writer.register_channel(f"/t{i}", "cdr", schema)
    for name, sample in SAMPLES.items():
        data = compile_encoder(name, m.SCHEMAS[name])(sample)
        writer.add_message(channels[name], 1000, data, 1000)
    writer.finish()
    buf.seek(0)
    seen = {}
    for schema, _channel, _message, decoded in make_reader(buf, decoder_factories=[DecoderFactory()]) \
            .iter_decoded_messages():
        seen[schema.name] = decoded
    assert set(seen) == set(SAMPLES)
    for name, sample in SAMPLES.items():
        _same(seen[name], sample)


@pytest.mark.parametrize(("yaw", "pitch"), [(0.3, -0.25), (0.0, 0.0), (-3.0, 1.2), (0.2, -math.pi / 2),
                                            (1.0, math.pi / 2), (-0.01, -1.5707)])
def test_imu_orientation_round_trips_yaw_and_pitch(yaw: float, pitch: float) -> None:
    """Also at pitch ±90°, where the textbook Euler extraction loses yaw."""
    class Q:
        pass

    q = Q()
    for k, v in orientation_from_yaw_pitch(yaw, pitch).items():
        setattr(q, k, v)
    got_yaw, got_pitch = yaw_pitch(q)
    assert got_yaw == pytest.approx(yaw, abs=1e-9) and got_pitch == pytest.approx(pitch, abs=1e-9)


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_template_encoding_equals_full_encoding(name: str) -> None:
    sample = SAMPLES[name]
    numeric = [(k,) for k, v in sample.items() if isinstance(v, int | float | np.ndarray) and not isinstance(v, bool)]
    if "header" in sample:
        numeric += [("header", "stamp", "sec"), ("header", "stamp", "nanosec")]
    if name == m.TF_MESSAGE:  # a transform's numbers deep in an array of nested messages
        numeric += [("transforms", 1, "transform", "rotation", "z"), ("transforms", 2, "header", "stamp", "sec")]
    if name == m.CONTACT:  # values inside an array of nested messages
        numeric += [("fingers", 1, "activation"), ("fingers", 2, "updated"), ("fingers", 0, "active")]
    values = tuple(_get(sample, p) for p in numeric)
    assert _record_of(name, sample, numeric, values) == compile_encoder(name, m.SCHEMAS[name])(sample)


def _record_of(name: str, prototype: dict, variable: list, values: tuple) -> bytes | None:
    """The message a ``RecordTable`` of ``prototype``'s template writes with ``values`` in the
    ``variable`` fields (a block of one record), or None when a value is off its fast path."""
    table = RecordTable(1, Template(name, m.SCHEMAS[name], prototype, variable), variable)
    block = table.block(np.array([7], dtype=np.int64), [[v] for v in values])
    if block is None:
        return None
    [(_, t, data)] = block.messages()
    assert t == 7
    return data


def _get(msg, path):
    for p in path:
        msg = msg[p]
    return msg


def test_template_falls_back_instead_of_writing_a_wrong_value() -> None:
    sample, name, fields = SAMPLES[m.FINGERTIP_FRAME], m.FINGERTIP_FRAME, [("tick",), ("values",)]
    other = _record_of(name, sample, fields, (7, sample["values"].astype(np.int64)))
    assert other is None  # other dtype: the full encoder decides
    assert _record_of(name, sample, fields, (-1, sample["values"])) is None  # out of uint32 range
    assert _record_of(name, sample, fields, (7, sample["values"][:10])) is None  # another length
    assert _record_of(name, sample, fields, (8, sample["values"])) == \
        compile_encoder(name, m.SCHEMAS[name])({**sample, "tick": 8})


def _broken(name: str, path: tuple, value) -> dict:
    import copy

    msg = copy.deepcopy(SAMPLES[name])
    target = msg
    for p in path[:-1]:
        target = target[p]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return msg


@pytest.mark.parametrize(("name", "path", "value", "expected"), [
    (m.FINGERTIP_FRAME, ("tick",), KeyError, "FingertipFrame: missing field(s) tick"),
    (m.FINGERTIP_FRAME, ("header", "stamp", "nanosec"), KeyError, "FingertipFrame.header.stamp: missing"),
    (m.FINGERTIP_FRAME, ("values",), np.array([1, 70000]), "FingertipFrame.values: values out of range"),
    (m.FINGERTIP_FRAME, ("values",), [1.5, 2.0], "FingertipFrame.values: expected integers"),
    (m.FINGERTIP_FRAME, ("finger",), 3, "FingertipFrame.finger: expected a string"),
    (m.FINGERTIP_FRAME, ("tick",), -1, "FingertipFrame.tick: -1 is out of range"),
    (m.FINGERTIP_FRAME, ("device_time_s",), "0.1", "FingertipFrame.device_time_s: expected a float64"),
    (m.CONTACT, ("thumb",), 1, "ContactVector.thumb: expected a bool"),
    (m.CONTACT, ("fingers",), [], "ContactVector.fingers: expected exactly 3 items"),
    (m.CONTACT, ("fingers", 2, "active"), 70000, "ContactVector.fingers[2].active: 70000 is out of range"),
    (m.GRASP_COMMAND, ("targets",), np.zeros(5), "GraspCommand.targets: expected exactly 6"),
    (m.GRASP_COMMAND, ("min_detector",), np.array([1.0, 0.0, 0.0]), "GraspCommand.min_detector: expected bools"),
    (m.TREE_STATUS, ("nodes", 1, "status"), None, "TreeStatus.nodes[1].status: expected a string"),
    (m.IMU, ("orientation_covariance",), np.zeros(3), "Imu.orientation_covariance: expected exactly 9"),
    (m.CONTACT, ("pinky",), True, "ContactVector: unknown field(s) pinky"),
])
def test_invalid_messages_are_refused_naming_the_field(name, path, value, expected) -> None:
    with pytest.raises(MessageValidationError) as err:
        compile_encoder(name, m.SCHEMAS[name])(_broken(name, path, value))
    assert expected in str(err.value)


def test_a_template_without_variable_fields_repeats_its_prototype() -> None:
    sample = SAMPLES[m.PHASE_CHANGE]
    expected = compile_encoder(m.PHASE_CHANGE, m.SCHEMAS[m.PHASE_CHANGE])(sample)
    assert _record_of(m.PHASE_CHANGE, sample, [], ()) == expected


def _write_file(parts: list[Batch], batched: bool, chunk_size: int) -> bytes:
    """An MCAP with three channels and ``parts`` added with ``add_messages`` (``batched``) or
    message by message with ``Writer.add_message``."""
    out = io.BytesIO()
    writer = Writer(out, chunk_size=chunk_size)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("s", "ros2msg", b"int32 a")
    assert [writer.register_channel(f"/t{k}", "cdr", schema) for k in range(3)] == [1, 2, 3]
    for part in parts:
        if batched:
            add_messages(writer, chunk_size, part)
        else:
            for channel, t, data in part:
                writer.add_message(channel, t, data, t)
    writer.finish()
    return out.getvalue()


def test_batched_messages_make_the_same_file_as_mcaps_own_writer() -> None:
    """``add_messages`` writes what ``Writer.add_message`` writes, byte for byte, across chunk
    boundaries, out-of-order times and several channels."""
    rng = np.random.default_rng(3)
    messages = [(int(c), int(t), rng.bytes(int(n))) for c, t, n in
                zip(rng.integers(0, 3, 400), rng.integers(1, 10**9, 400), rng.integers(0, 300, 400), strict=True)]
    # Batches of several sizes meet the chunk limit anywhere (channel ids 1, 2, 3 as registered).
    parts = []
    for lo in range(0, len(messages), 37):
        parts.append(Batch())
        for c, t, d in messages[lo:lo + 37]:
            parts[-1].add(c + 1, t, d)
    batched = _write_file(parts, True, 4096)
    assert batched == _write_file(parts, False, 4096)
    assert len(list(make_reader(io.BytesIO(batched)).iter_messages())) == len(messages)


def _block(rng: np.random.Generator, channel: int, n: int) -> Block:
    """``n`` records of random sizes on ``channel``, each with its header, as one block."""
    sizes = rng.integers(0, 120, n)
    times = rng.integers(1, 10**9, n).astype(np.int64)
    data = b"".join(struct.pack("<BQHIQQ", 5, 22 + int(k), channel, 0, int(t), int(t)) + rng.bytes(int(k))
                    for k, t in zip(sizes, times, strict=True))
    return Block(channel, times, np.frombuffer(data, dtype=np.uint8), np.cumsum(31 + sizes))


def test_blocks_make_the_same_file_as_the_messages_they_hold() -> None:
    """A ``Batch`` of blocks (records of several sizes, as /tf's) and messages writes what the same
    messages one by one write, across chunk boundaries."""
    rng = np.random.default_rng(5)
    parts = []
    for _ in range(12):
        batch = Batch()
        batch.add_block(_block(rng, 2, int(rng.integers(1, 60))))
        batch.add(3, int(rng.integers(1, 10**9)), rng.bytes(50))
        batch.add_block(_block(rng, 1, int(rng.integers(1, 60))))
        parts.append(batch)
    batched = _write_file(parts, True, 2048)
    assert batched == _write_file(parts, False, 2048)
    assert len(list(make_reader(io.BytesIO(batched)).iter_messages())) == sum(map(len, parts))
