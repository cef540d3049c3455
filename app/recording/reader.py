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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap_ros2.decoder import DecoderFactory

from app.cli_io import InputError
from app.recording.messages import SCHEMAS, TOPICS
from app.recording.recorder import MCAP_NAME, RESULT_NAME, TASK_NAME
from drivers.replay.salvage import CUT_ERRORS, records, summary_of

REPAIR_METADATA = "graspapp_repair"
"""Name of the metadata record ``graspapp runs --repair`` adds to a file it closed (see ``repair.py``)."""


class RecordingError(InputError):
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
    """Why the read ended before the file's end (a file cut short), or None."""
    damaged: list[str] = field(default_factory=list)
    """What was skipped as damaged (chunks whose bytes do not check), each with where and why."""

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

    @property
    def cut_short(self) -> bool:
        """The run's recording ended early: the file is cut, or was cut and then repaired."""
        return not self.complete or REPAIR_METADATA in self.metadata

    def span_s(self) -> tuple[float, float] | None:
        """First and last task time of the decoded messages, or None when there are none."""
        times = [ns for msgs in self.messages.values() for ns in (msgs[0][0], msgs[-1][0]) if msgs]
        return (self.t(min(times)), self.t(max(times))) if times else None


def mcap_path(path: str | Path) -> Path:
    """The recording file at ``path``: ``path`` itself, or the ``run.mcap`` of the run folder ``path``."""
    path = Path(path)
    return path / MCAP_NAME if path.is_dir() else path


def _field_names(schema_text: str) -> set[str]:
    """Top-level field names of a ROS 2 .msg definition (constants and nested sections left out)."""
    names = set()
    for line in schema_text.split("\n"):
        if line.startswith("====="):
            break
        words = line.split("#", 1)[0].split()
        if len(words) >= 2 and "=" not in words[1]:
            names.add(words[1])
    return names


def check_schema(path: Path, channel: Channel, schema: Schema | None) -> None:
    """Refuse a channel on one of graspapp's topics whose schema is not graspapp's type for it.

    A file from another tool can reuse the topic names; decoding its messages as ours would
    fail deep inside a plot or table. The type name must match and the recorded definition must
    have every field graspapp reads (more fields are fine: what graspapp reads still decodes).
    """
    kind = TOPICS.get(channel.topic)
    if kind is None:
        return
    if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
        found = "no schema" if schema is None else f"{schema.encoding or 'no'} schema {schema.name!r}"
        raise RecordingError(f"{path}: topic {channel.topic}: {channel.message_encoding} messages with {found}; "
                             f"graspapp records {kind} as cdr with a ros2msg schema")
    if schema.name != kind:
        raise RecordingError(f"{path}: topic {channel.topic}: messages are {schema.name}, graspapp records {kind} "
                             "there (not a graspapp recording?)")
    missing = _field_names(SCHEMAS[kind]) - _field_names(schema.data.decode("utf-8", "replace"))
    if missing:
        raise RecordingError(f"{path}: topic {channel.topic}: its {kind} definition lacks the field(s) "
                             f"{', '.join(sorted(missing))}")


def read_recording(path: str | Path, topics: Iterable[str] | None = None,
                   first: Mapping[str, int] | None = None) -> Recording:
    """Read ``path`` (a ``run.mcap`` or a run folder). Only ``topics`` are decoded if given, and
    of a topic in ``first`` only its first ``first[topic]`` messages.

    Raises RecordingError naming the file when it is missing, unreadable or not an MCAP, when a
    graspapp topic carries another message type, or when a message does not decode.
    """
    path = mcap_path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: " + ("is a folder, not a recording" if path.is_dir() else "no such recording"))
    wanted = None if topics is None else set(topics)
    rec = Recording(path)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}
    factory = DecoderFactory()
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    with f:
        summary = summary_of(f)
        if summary is not None:
            # The summary's copies first: if the chunk that declares the channels is damaged, the
            # messages in the chunks after it still decode. A file cut short has no summary.
            schemas.update(summary.schemas)
            for channel in summary.channels.values():
                check_schema(path, channel, schemas.get(channel.schema_id))
                channels[channel.id] = channel
        try:
            for record in records(f, summary, rec.damaged):
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None or (wanted is not None and channel.topic not in wanted):
                        continue
                    limit = None if first is None else first.get(channel.topic)
                    if limit is not None and len(rec.messages.get(channel.topic, ())) >= limit:
                        continue
                    decoder = decoders.get(record.channel_id)
                    if decoder is None:
                        decoder = factory.decoder_for(channel.message_encoding, schemas.get(channel.schema_id))
                        if decoder is None:
                            continue
                        decoders[record.channel_id] = decoder
                    rec.messages.setdefault(channel.topic, []).append(
                        (record.log_time, _decode(path, channel, decoder, record)))
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    check_schema(path, record, schemas.get(record.schema_id))
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    rec.attachments[record.name] = record.data
                elif isinstance(record, Footer):
                    rec.complete = True
        except CUT_ERRORS as exc:
            # A killed writer leaves a partial chunk (or record) at the end.
            rec.problem = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            nothing = not rec.messages and not rec.metadata and not schemas
            if nothing and isinstance(exc, McapError) and "magic" in type(exc).__name__.lower():
                raise RecordingError(f"{path}: not an MCAP file") from None
        except OSError as exc:
            raise RecordingError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return rec


def _decode(path: Path, channel: Channel, decoder: Any, record: Message) -> Any:
    """One message decoded; RecordingError naming the file, topic and log time when it does not decode."""
    try:
        return decoder(record.data)
    except Exception as exc:  # noqa: BLE001 - a decoder of foreign bytes can raise anything
        raise RecordingError(f"{path}: topic {channel.topic}: the message logged at {record.log_time} ns does not "
                             f"decode ({type(exc).__name__}: {exc})") from None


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
            result = json.loads((self.path / RESULT_NAME).read_text())
        except (OSError, ValueError):
            return None
        return result if isinstance(result, dict) else None


def open_run(path: str | Path) -> RunFolder:
    """The run folder at ``path`` (or holding the ``run.mcap`` at ``path``); RecordingError if none."""
    path = Path(path)
    if path.is_file() and path.name == MCAP_NAME:
        path = path.parent
    if not path.exists():
        raise RecordingError(f"{path}: no such run folder")
    if not path.is_dir():
        raise RecordingError(f"{path}: not a run folder (give the folder holding {MCAP_NAME})")
    if (path / MCAP_NAME).is_dir():
        raise RecordingError(f"{path / MCAP_NAME}: is a folder, not a recording")
    if not (path / MCAP_NAME).is_file():
        raise RecordingError(f"{path}: not a run folder (no {MCAP_NAME})")
    return RunFolder(path)


def read_run(path: str | Path, topics: Iterable[str] | None = None,
             first: Mapping[str, int] | None = None) -> tuple[RunFolder, Recording]:
    """The run folder at ``path`` and its decoded recording (only ``topics`` if given; see
    ``read_recording`` for ``first``).

    Raises RecordingError when there is no run folder or it holds no messages.
    """
    folder = open_run(path)
    rec = read_recording(folder.mcap, topics=topics, first=first)
    if not rec.messages:
        raise RecordingError(no_messages(rec))
    return folder, rec


def no_messages(rec: Recording) -> str:
    """Why a recording without messages has none, naming the file."""
    size = rec.path.stat().st_size if rec.path.is_file() else 0
    if size == 0:
        return f"{rec.path}: empty file (0 bytes), no messages"
    if rec.damaged:
        return f"{rec.path}: no message could be read ({damage_note(rec)})"
    if rec.problem:
        return f"{rec.path}: cut short after {size} bytes, before its first message ({rec.problem})"
    return f"{rec.path}: holds no graspapp messages"


def cut_note(rec: Recording) -> str:
    """'' for a finished, undamaged recording, else a note saying where it was cut short or damaged."""
    damage = f" ({damage_note(rec)})" if rec.damaged else ""
    if not rec.complete:
        return (f" (recording cut short: {rec.problem}; `graspapp runs --repair` closes the file for other "
                f"tools){damage}")
    repair = rec.metadata.get(REPAIR_METADATA)
    return (f" (recording cut short, repaired: {repair.get('problem', '')})" if repair is not None else "") + damage


def damage_note(rec: Recording) -> str:
    """What of ``rec`` was damaged and skipped ('' when nothing was)."""
    if not rec.damaged:
        return ""
    n = len(rec.damaged)
    more = f"; and {n - 1} more" if n > 1 else ""
    return f"recording damaged: {n} part{'s' if n > 1 else ''} skipped, their messages lost ({rec.damaged[0]}{more})"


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
    return probe(path)[0]


def probe(path: str | Path) -> tuple[dict[str, str], str | None]:
    """The ``graspapp`` metadata of a recording and why it is not one (None: it is), from the start of
    the file only (metadata, schemas and channels come before the first message).

    An empty file or one cut before its first message is a run killed as it began: not a problem
    here (``runs`` lists it as incomplete). Another format or other message types are.
    """
    path = Path(path)
    info: dict[str, str] = {}
    schemas: dict[int, Schema] = {}
    try:
        if path.stat().st_size == 0:
            return info, None
        with open(path, "rb") as f:
            for i, record in enumerate(records(f, None, [])):
                if isinstance(record, Metadata) and record.name == "graspapp":
                    info = dict(record.metadata)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    check_schema(path, record, schemas.get(record.schema_id))
                elif i > 200 or isinstance(record, Message):
                    return info, None
    except RecordingError as exc:
        return info, str(exc)
    except OSError as exc:
        return info, f"{path}: cannot read: {exc.strerror or exc}"
    except CUT_ERRORS as exc:
        if not info and not schemas and "magic" in type(exc).__name__.lower():
            return info, f"{path}: not an MCAP file"
    return info, None


def list_runs(root: str | Path) -> list[dict[str, str]]:
    """One row of text per run folder under ``root``, oldest first (folder names start with UTC time).

    A run without ``result.json`` (crashed or killed) is described by what its recording says;
    ``problem`` names what makes a recording unreadable ('' when nothing does).
    """
    rows = []
    for path in sorted(Path(root).iterdir()):
        if not (path / MCAP_NAME).is_file():
            continue
        result = RunFolder(path).result()
        size = f"{(path / MCAP_NAME).stat().st_size / 1e6:.2f}"
        if result is None:  # crashed or killed: what the recording itself says
            info, problem = probe(path / MCAP_NAME)
            rows.append({"run": path.name, "task": info.get("task", path.name.split("-", 1)[-1]),
                         "fingertip": info.get("fingertip", ""), "mass_g": info.get("mass_g", ""),
                         "seed": info.get("seed", ""), "backend": info.get("backend", ""),
                         "outcome": "unreadable" if problem else "incomplete",
                         "slip_mm": "", "sim_s": "", "mb": size, "problem": problem or ""})
            continue
        slip = result.get("max_slip_mm")
        rows.append({
            "run": path.name, "task": str(result.get("task", "")), "fingertip": str(result.get("fingertip", "")),
            "mass_g": _fmt(result.get("mass_g", 0), "g"), "seed": str(result.get("seed", "")),
            "backend": str(result.get("backend", "")), "outcome": str(result.get("outcome", "?")),
            "slip_mm": "" if slip is None else _fmt(slip, ".1f"), "sim_s": _fmt(result.get("sim_time_s", 0), ".1f"),
            "mb": size, "problem": ""})
    return rows


def _fmt(value: Any, spec: str) -> str:
    """``value`` formatted as a number, or as it is when a hand-edited result.json holds something else."""
    try:
        return format(value, spec)
    except (TypeError, ValueError):
        return str(value)
