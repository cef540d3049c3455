"""Read a graspapp recording back, whole or cut short.

The MCAP is read sequentially (not through its summary), so a file whose
writer was killed reads back up to its last complete chunk; ``complete``
says whether the file ended properly and ``problem`` what stopped the read.
Messages are decoded with ``mcap_ros2.decoder.DecoderFactory``: what any
ROS 2 tool would see.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from app.recording.recorder import MCAP_NAME, RESULT_NAME, TASK_NAME


class RecordingError(Exception):
    """A run folder or its recording cannot be read; the message names the file."""


@dataclass
class Recording:
    """Decoded messages of one ``run.mcap``, per topic in file order."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    """topic -> [(log_time_ns, decoded message)]"""
    complete: bool = False
    problem: str | None = None

    @property
    def info(self) -> dict[str, str]:
        """The ``graspapp`` metadata record (task, seed, fingertip, units, time origin …)."""
        return self.metadata.get("graspapp", {})

    @property
    def origin_ns(self) -> int:
        return int(self.info.get("time_origin_unix_ns", "0"))

    def t(self, log_time_ns: int) -> float:
        """Task time (s since the run started) of a log time."""
        return (log_time_ns - self.origin_ns) / 1e9

    def topic(self, name: str) -> list[tuple[int, Any]]:
        return self.messages.get(name, [])


def read_recording(path: str | Path, topics: Iterable[str] | None = None) -> Recording:
    """Read ``path`` (a ``run.mcap`` or a run folder). Only ``topics`` are decoded if given.

    Raises RecordingError when the file is missing or is not an MCAP at all.
    """
    path = Path(path)
    if path.is_dir():
        path = path / MCAP_NAME
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    wanted = None if topics is None else set(topics)
    rec = Recording(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}
    factory = DecoderFactory()
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        records = reader.records
        try:
            for record in records:
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or (wanted is not None and channel.topic not in wanted):
                        continue
                    decoder = decoders.get(record.channel_id)
                    if decoder is None:
                        decoder = factory.decoder_for(channel.message_encoding, schemas.get(channel.schema_id))
                        if decoder is None:
                            continue
                        decoders[record.channel_id] = decoder
                    rec.messages.setdefault(channel.topic, []).append((record.log_time, decoder(record.data)))
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    rec.attachments[record.name] = record.data
                elif isinstance(record, Footer):
                    rec.complete = True
        except (McapError, EOFError, struct.error, zlib.error, ValueError, IndexError) as exc:
            # A killed writer leaves a partial chunk (or record) at the end.
            rec.problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            nothing = not rec.messages and not rec.metadata and not schemas
            if nothing and isinstance(exc, McapError) and "magic" in type(exc).__name__.lower():
                raise RecordingError(f"{path}: not an MCAP file") from None
    return rec


@dataclass(frozen=True)
class RunFolder:
    """One run folder: ``run.mcap``, ``result.json`` (absent if the run crashed), ``task.yaml``."""

    path: Path

    @property
    def mcap(self) -> Path:
        return self.path / MCAP_NAME

    @property
    def task_yaml(self) -> Path:
        return self.path / TASK_NAME

    def result(self) -> dict[str, Any] | None:
        try:
            return json.loads((self.path / RESULT_NAME).read_text())
        except (OSError, ValueError):
            return None


def open_run(path: str | Path) -> RunFolder:
    """The run folder at ``path`` (or holding the ``run.mcap`` at ``path``); RecordingError if none."""
    path = Path(path)
    if path.is_file() and path.name == MCAP_NAME:
        path = path.parent
    if not (path / MCAP_NAME).is_file():
        raise RecordingError(f"{path}: not a run folder (no {MCAP_NAME})")
    return RunFolder(path)


def read_run(path: str | Path, topics: Iterable[str] | None = None) -> tuple[RunFolder, Recording]:
    """The run folder at ``path`` and its decoded recording (only ``topics`` if given).

    Raises RecordingError when there is no run folder or it holds no messages.
    """
    folder = open_run(path)
    rec = read_recording(folder.mcap, topics=topics)
    if not rec.messages:
        raise RecordingError(f"{folder.mcap}: no messages" + (f" ({rec.problem})" if rec.problem else ""))
    return folder, rec


def cut_note(rec: Recording) -> str:
    """'' for a finished recording, else a note saying where it was cut short."""
    return "" if rec.complete else f" (recording cut short: {rec.problem})"


def yaw_pitch(q: Any) -> tuple[float, float]:
    """Yaw and pitch (rad) back from an ``Imu.orientation`` written as Rz(yaw)·Ry(pitch), roll 0.

    Such a quaternion is (w, x, y, z) = (cy·cp, −sy·sp, cy·sp, sy·cp) with c/s of the
    half angles, so yaw/2 is the angle of (w, z) and of (y, −x) alike: the longer pair
    is used, which keeps yaw exact at pitch ±90° where the usual Euler formula fails.
    """
    w, x, y, z = q.w, q.x, q.y, q.z
    half_yaw = math.atan2(z, w) if w * w + z * z >= x * x + y * y else math.atan2(-x, y)
    cy, sy = math.cos(half_yaw), math.sin(half_yaw)
    pitch = 2.0 * math.atan2(y * cy - x * sy, w * cy + z * sy)
    return _wrap_angle(2.0 * half_yaw), _wrap_angle(pitch)


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def read_info(path: str | Path) -> dict[str, str]:
    """The ``graspapp`` metadata of a recording, read from the start of the file only
    (it is written before any message), or {} when there is none."""
    try:
        with open(path, "rb") as f:
            for i, record in enumerate(StreamReader(f).records):
                if isinstance(record, Metadata) and record.name == "graspapp":
                    return dict(record.metadata)
                if i > 200 or isinstance(record, Message):
                    break
    except (OSError, McapError, EOFError, struct.error, zlib.error, ValueError, IndexError):
        pass
    return {}


def list_runs(root: str | Path) -> list[dict[str, str]]:
    """One row of text per run folder under ``root``, oldest first (folder names start with UTC time)."""
    rows = []
    for path in sorted(Path(root).iterdir()):
        if not (path / MCAP_NAME).is_file():
            continue
        result = RunFolder(path).result()
        size = f"{(path / MCAP_NAME).stat().st_size / 1e6:.2f}"
        if result is None:  # crashed or killed: what the recording itself says
            info = read_info(path / MCAP_NAME)
            rows.append({"run": path.name, "task": info.get("task", path.name.split("-", 1)[-1]),
                         "fingertip": info.get("fingertip", ""), "mass_g": info.get("mass_g", ""),
                         "seed": info.get("seed", ""), "backend": info.get("backend", ""), "outcome": "incomplete",
                         "slip_mm": "", "sim_s": "", "mb": size})
            continue
        slip = result.get("max_slip_mm")
        rows.append({
            "run": path.name, "task": str(result.get("task", "")), "fingertip": str(result.get("fingertip", "")),
            "mass_g": f"{result.get('mass_g', 0):g}", "seed": str(result.get("seed", "")),
            "backend": str(result.get("backend", "")), "outcome": str(result.get("outcome", "?")),
            "slip_mm": "" if slip is None else f"{slip:.1f}", "sim_s": f"{result.get('sim_time_s', 0):.1f}",
            "mb": size})
    return rows
