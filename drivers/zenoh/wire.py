"""What goes over the wire: the schema texts of the messages, and their CDR codecs.

The same texts as the recordings' (``app.recording.messages``, which drivers may not import);
tests/test_zenoh_keys.py checks that they stay equal. Decoding uses ``mcap_ros2``'s decoder (as
the replay backend does for recordings); encoding its dynamic serializer, the function its MCAP
writer uses (its bytes equal the recorder's encoder's, which the same test checks).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

import numpy as np

from drivers.replay.format import FINGERTIP_FRAME_MSG, FINGERTIP_FRAME_TYPE, IMAGE_MSG, IMU_MSG

JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
IMU_TYPE = "sensor_msgs/msg/Imu"
IMAGE_TYPE = "sensor_msgs/msg/Image"
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"

_SEP = "=" * 80
_HEADER_DEPS = (f"\n{_SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"
                f"\n{_SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n")
FINGERTIP_FRAME_SCHEMA = FINGERTIP_FRAME_MSG.rstrip("\n") + _HEADER_DEPS
JOINT_STATE_SCHEMA = """\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort""" + _HEADER_DEPS
_QUATERNION = f"{_SEP}\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_VECTOR3 = f"{_SEP}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
IMU_SCHEMA = IMU_MSG.rstrip("\n") + _HEADER_DEPS + _QUATERNION + _VECTOR3
IMAGE_SCHEMA = IMAGE_MSG.rstrip("\n") + _HEADER_DEPS
CAMERA_INFO_SCHEMA = """\
std_msgs/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
RegionOfInterest roi""" + _HEADER_DEPS + f"""{_SEP}
MSG: sensor_msgs/RegionOfInterest
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
"""
"""ROS 2's sensor_msgs/CameraInfo: the camera's intrinsics, which an Image does not carry (not a
recordings' type: a recording keeps its images only)."""
SCHEMAS = {FINGERTIP_FRAME_TYPE: FINGERTIP_FRAME_SCHEMA, JOINT_STATE_TYPE: JOINT_STATE_SCHEMA,
           IMU_TYPE: IMU_SCHEMA, IMAGE_TYPE: IMAGE_SCHEMA, CAMERA_INFO_TYPE: CAMERA_INFO_SCHEMA}


def decoder(ros_type: str) -> Callable[[bytes], Any]:
    """bytes (CDR) → a message object of ``ros_type`` (fields as attributes)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=ros_type, encoding="ros2msg", data=SCHEMAS[ros_type].encode())
    decode = DecoderFactory().decoder_for("cdr", schema)
    assert decode is not None
    return decode


def encoder(ros_type: str) -> Callable[[dict[str, Any]], bytes]:
    """A message of ``ros_type`` as nested dicts → bytes (CDR with its encapsulation header)."""
    from mcap_ros2._dynamic import serialize_dynamic  # the serializer of mcap_ros2's own Writer

    return serialize_dynamic(ros_type, SCHEMAS[ros_type])[ros_type]


def stamp(time_ns: int) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` from ns since the Unix epoch."""
    return {"sec": time_ns // 1_000_000_000, "nanosec": time_ns % 1_000_000_000}


CDR_LE = b"\x00\x01\x00\x00"
"""The encapsulation header of little-endian plain CDR, the only one the encoders write."""
_U32 = struct.Struct("<I")
_F64 = struct.Struct("<d")
_TIME = struct.Struct("<iI")


def encode_fingertip_frame(stamp_ns: int, finger: str, kind: str, values: np.ndarray, device_time_s: float,
                           receive_time_s: float) -> bytes:
    """A ``FingertipFrame`` (frame_id the finger, tick 0: as ``graspapp serve`` publishes it) as CDR bytes.

    Written at that one type's fixed layout, as ``graspapp serve`` does for every frame on its way to
    the workstation: the generic encoders take about three times as long. Its bytes are the
    recordings' encoder's (tests/test_zenoh_wire.py). ValueError if a value is not a uint16."""
    counts = np.asarray(values)
    if counts.dtype != np.uint16:
        if counts.size and (not np.issubdtype(counts.dtype, np.integer) or counts.min() < 0 or counts.max() > 0xFFFF):
            raise ValueError(f"FingertipFrame.values must be uint16 counts, got {counts.dtype} {counts.tolist()}")
        counts = counts.astype(np.uint16)
    out = bytearray(CDR_LE)
    out += _TIME.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    for text in (finger, finger, kind):  # header.frame_id, finger, sensor_type
        _pad(out, 4)
        data = text.encode()
        out += _U32.pack(len(data) + 1)
        out += data
        out.append(0)
    _pad(out, 4)
    out += _U32.pack(0)  # tick: the server's frames are consumed by no tick yet
    out += _U32.pack(counts.size)
    out += counts.astype("<u2", copy=False).tobytes()
    _pad(out, 8)
    out += _F64.pack(device_time_s) + _F64.pack(receive_time_s)
    return bytes(out)


def _pad(out: bytearray, size: int) -> None:
    """Zero bytes up to the next multiple of ``size`` after the encapsulation header."""
    body = len(out) - len(CDR_LE)
    out += bytes(_aligned(body, size) - body)


def decode_fingertip_frame(payload: bytes) -> tuple[str, np.ndarray, float]:
    """A ``FingertipFrame``'s sensor_type, values (uint16) and device_time_s from its CDR bytes.

    Read at that one type's fixed layout, as the workstation's Zenoh fingertips do for every frame:
    the generic ``decoder`` takes about five times as long, on the frame's way to the contact watch.
    ValueError names what is wrong with a payload that is not such a message (tests/test_zenoh_wire.py
    checks it against ``decoder`` on the encoders' bytes)."""
    if payload[:4] != CDR_LE:
        raise ValueError(f"not little-endian CDR (header {bytes(payload[:4]).hex()})")
    body = memoryview(payload)[4:]
    try:
        pos = 8  # header.stamp: int32 sec, uint32 nanosec
        for _ in ("header.frame_id", "finger"):
            pos = _after_string(body, pos)
        sensor_type, pos = _string(body, pos)
        pos = _aligned(pos, 4) + 4  # tick
        pos = _aligned(pos, 4)
        (count,) = _U32.unpack_from(body, pos)
        pos += 4
        if pos + 2 * count > len(body):
            raise ValueError(f"values: {count} announced, {(len(body) - pos) // 2} present")
        values = np.frombuffer(body, dtype="<u2", count=count, offset=pos).astype(np.uint16)
        pos = _aligned(pos + 2 * count, 8)
        (device_time_s,) = _F64.unpack_from(body, pos)
        _F64.unpack_from(body, pos + 8)  # receive_time_s (the workstation's own time is used): present
    except struct.error as exc:
        raise ValueError(f"truncated at {len(payload)} bytes ({exc})") from exc
    return sensor_type, values, device_time_s


def _aligned(pos: int, size: int) -> int:
    return pos + (-pos) % size


def _after_string(body: memoryview, pos: int) -> int:
    pos = _aligned(pos, 4)
    (size,) = _U32.unpack_from(body, pos)  # the length counts the terminating NUL
    end = pos + 4 + size
    if size == 0 or end > len(body):
        raise ValueError(f"a string at byte {pos + 4} of {size} bytes does not fit in {len(body)}")
    return end


def _string(body: memoryview, pos: int) -> tuple[str, int]:
    end = _after_string(body, pos)
    start = _aligned(pos, 4) + 4
    return bytes(body[start:end - 1]).decode(), end
