"""Fingertips that play back the raw frames of a recording, tick by tick.

Every recorded frame carries the control tick whose contact detection
consumed it, so a replay hands the detector exactly the batches the run
did: ``ReplaySession.seek(tick)`` moves the shared cursor to a tick, and
each fingertip's ``poll()`` then returns the frames of every tick up to it
not returned yet. Reading stops quietly at the end of a file
cut short by a killed run.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory

from drivers.base import FINGERS, Fingertip, FingertipFrame
from drivers.errors import DriverError
from drivers.fingertips.registry import find_fingertip, fingertip_names
from drivers.replay.format import finger_of_topic
from drivers.replay.salvage import CUT_ERRORS, records, summary_of


@dataclass
class _Track:
    ticks: list[int] = field(default_factory=list)
    frames: list[FingertipFrame] = field(default_factory=list)


class ReplayFingertip(Fingertip):
    """One finger's recorded frames, released as the session's cursor moves on."""

    def __init__(self, session: ReplaySession, finger: str, kind: str, track: _Track) -> None:
        self.session, self.finger, self.kind = session, finger, kind
        self._track = track
        self._next = 0
        self._last: float | None = None

    def poll(self) -> list[FingertipFrame]:
        end = bisect.bisect_right(self._track.ticks, self.session.tick)
        out = self._track.frames[self._next:end]
        self._next = max(self._next, end)
        if out:
            self._last = out[-1].receive_time_s
        return out

    def last_receive_time(self) -> float | None:
        return self._last

    def rewind(self) -> None:
        self._next, self._last = 0, None


class ReplaySession:
    """The recorded frames of one run: a fingertip per finger and a cursor."""

    def __init__(self, tracks: dict[str, _Track], kind: str, problem: str | None,
                 damaged: list[str] | None = None) -> None:
        self.kind = kind
        self.tick = -1
        self.problem = problem
        """Why reading stopped early (a file cut short), or None."""
        self.damaged = damaged or []
        """The damaged parts of the file that were skipped (their frames lost), each with where and why."""
        self.fingertips: dict[str, ReplayFingertip] = {
            f: ReplayFingertip(self, f, kind, tracks.get(f, _Track())) for f in FINGERS
        }

    def seek(self, tick: int) -> None:
        """Move to ``tick`` (forwards only; ``rewind`` to start again)."""
        if tick < self.tick:
            raise ValueError(f"replay cannot go back from tick {self.tick} to {tick}; rewind first")
        self.tick = tick

    def rewind(self) -> None:
        self.tick = -1
        for tip in self.fingertips.values():
            tip.rewind()


def open_replay(path: str | Path) -> ReplaySession:
    """Load the fingertip frames of a ``run.mcap`` (or a run folder holding one).

    Raises DriverError naming the file when it cannot be read or holds no frames.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "run.mcap"
    if not path.is_file():
        raise DriverError(f"replay: {path}: no such recording")
    tracks: dict[str, _Track] = {}
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    decoders: dict[int, object] = {}
    factory = DecoderFactory()
    kinds: set[str] = set()
    problem = None
    damaged: list[str] = []
    with open(path, "rb") as f:
        summary = summary_of(f)
        if summary is not None:  # its copies: the chunk that declares the channels may be damaged
            schemas.update(summary.schemas)
            channels.update(summary.channels)
        try:
            for record in records(f, summary, damaged):
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    finger = None if channel is None else finger_of_topic(channel.topic)
                    if finger is None:
                        continue
                    decode = decoders.get(record.channel_id)
                    if decode is None:
                        decode = factory.decoder_for(channel.message_encoding, schemas.get(channel.schema_id))
                        decoders[record.channel_id] = decode
                    msg = decode(record.data)  # type: ignore[operator]
                    kinds.add(msg.sensor_type)
                    track = tracks.setdefault(finger, _Track())
                    track.ticks.append(int(msg.tick))
                    track.frames.append(FingertipFrame(
                        finger, msg.sensor_type, np.asarray(msg.values, dtype=np.uint16),
                        float(msg.device_time_s), float(msg.receive_time_s)))
        except CUT_ERRORS as exc:
            problem = f"{type(exc).__name__}: {exc}"
            if not channels:
                raise DriverError(f"replay: {path}: not a readable MCAP recording ({problem})") from None
    if not tracks:
        raise DriverError(f"replay: {path}: the recording holds no fingertip frames")
    if len(kinds) != 1:
        raise DriverError(f"replay: {path}: frames of several fingertip types ({', '.join(sorted(kinds))})")
    for track in tracks.values():  # file order is chunk order; ticks must be ascending for bisect
        order = np.argsort(np.asarray(track.ticks), kind="stable")
        track.ticks = [track.ticks[i] for i in order]
        track.frames = [track.frames[i] for i in order]
    kind = kinds.pop()
    if find_fingertip(kind) is None:
        raise DriverError(f"replay: {path}: frames of an unknown fingertip type {kind!r}; known: "
                          f"{', '.join(fingertip_names())}")
    return ReplaySession(tracks, kind, problem, damaged)
