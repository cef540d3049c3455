"""``TickEncoder``: a batch of captured ticks -> the per-tick topics' messages, a topic at a time.

The recorder captures references (and copies of what may change) each tick into a list per
topic (``TickColumns``); here a batch of ticks becomes, per topic, columns of values (stamps,
ticks, arrays stacked into one array) and then one block of MCAP records (``RecordTable``): a
few numpy operations per topic and batch instead of Python work per message and field. A
topic's messages keep their order; a change of layout (another phase on
``/graspapp/grasp_command``, another frame length) starts a new template.

Stamps are ``origin_ns + round((t - clock0) * 1e9)`` split into sec and nanosec, positions
float64, activations float32 and their counts against ζ taken on the arrays as captured. A
column that does not fit its field's fast path goes through the checking encoder message by
message (``slow_messages``), which names the field of a value that is not valid.

Only the first message of a template is encoded on its own (the template's prototype, checked in
full); a block's bytes equal the checking encoder's for the same values
(tests/test_recording_blocks.py).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import accumulate, chain, pairwise
from typing import Any

import numpy as np

from app.recording import messages as m
from app.recording.batch_writer import Batch
from app.recording.cdr import Encoder, Path, Template
from app.recording.record_table import RecordTable
from drivers.base import ARM_JOINTS, FINGERS, HAND_JOINTS, quaternion_from_yaw_pitch
from drivers.replay.format import fingertip_topic


def orientation_from_yaw_pitch(yaw: float, pitch: float) -> dict[str, float]:
    """A message's ``orientation`` of yaw and pitch, roll 0 (the IMU gives yaw and pitch only)."""
    return dict(zip("xyzw", quaternion_from_yaw_pitch(yaw, pitch), strict=True))


def _hdr(sec: int, nanosec: int, frame_id: str) -> dict[str, Any]:
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


_STAMP: list[Path] = [("header", "stamp", "sec"), ("header", "stamp", "nanosec")]
_FRAME_VARS: list[Path] = [*_STAMP, ("tick",), ("values",), ("device_time_s",), ("receive_time_s",)]
_CONTACT_VARS: list[Path] = [*_STAMP, ("tick",), ("thumb",), ("index",), ("ring",),
                             *[path for k in range(3) for path in (("fingers", k, "updated"),
                                                                   ("fingers", k, "activation"),
                                                                   ("fingers", k, "active"))]]
_JOINT_VARS: list[Path] = [*_STAMP, ("position",)]
_COMMAND_VARS: list[Path] = [*_STAMP, ("tick",), ("targets",), ("hold",), ("min_detector",), ("complete",)]
_TRUTH_VARS: list[Path] = [*_STAMP, ("tick",), ("slip_mm",), ("dropped",)]
_IMU_VARS: list[Path] = [*_STAMP, ("orientation", "x"), ("orientation", "y"), ("orientation", "z"),
                         ("orientation", "w")]


class Rows:
    """Arrays of one layout (``dtype``, ``shape``; for frames also ``kind``), a row each, in a buffer
    allocated for a batch and doubled when full; ``rows``: each one's tick as its row in the batch.
    For fingertip frames, ``device`` and ``receive`` hold each frame's times."""

    __slots__ = ("kind", "dtype", "shape", "data", "n", "rows", "device", "receive")

    def __init__(self, like: np.ndarray, capacity: int, kind: str = "") -> None:
        self.kind, self.dtype, self.shape = kind, like.dtype, like.shape
        self.data = np.empty((max(1, capacity), *like.shape), dtype=like.dtype)
        self.n = 0
        self.rows: list[int] = []
        self.device: list[float] = []
        self.receive: list[float] = []

    def fits(self, value: np.ndarray) -> bool:
        return (value.dtype is self.dtype or value.dtype == self.dtype) and value.shape == self.shape

    def put(self, row: int, value: np.ndarray) -> None:
        n = self.n
        if n == len(self.data):
            self.data = np.concatenate([self.data, np.empty_like(self.data)])
        self.data[n] = value
        self.n = n + 1
        self.rows.append(row)

    def values(self) -> np.ndarray:
        return self.data[:self.n]

    def reset(self) -> None:
        self.n = 0
        for held in (self.rows, self.device, self.receive):
            held.clear()


class Column:
    """One value's arrays over a batch: ``segments`` in order, a new one for each new layout, so
    that the drain takes each segment's rows as one slice (the last segment's buffer is reused)."""

    __slots__ = ("segments", "capacity")

    def __init__(self, capacity: int) -> None:
        self.segments: list[Rows] = []
        self.capacity = capacity

    def put(self, row: int, value: Any, dtype: np.dtype | None = None) -> None:
        """``value`` (converted to ``dtype`` when given: a copy) as row ``row``'s."""
        if type(value) is not np.ndarray or (dtype is not None and value.dtype is not dtype):
            value = np.asarray(value, dtype=dtype)
        segments = self.segments
        if not segments or not segments[-1].fits(value):
            segments.append(Rows(value, self.capacity))
        segments[-1].put(row, value)

    def put_frames(self, row: int, frames: list) -> None:
        """New fingertip frames (``FingertipFrame``) of row ``row``: their values and times."""
        segments = self.segments
        last = segments[-1] if segments else None
        for frame in frames:
            values = frame.values
            if type(values) is not np.ndarray:
                values = np.asarray(values)
            if last is None or not last.fits(values) or frame.kind != last.kind:
                last = Rows(values, self.capacity, frame.kind)
                segments.append(last)
            last.put(row, values)
            last.device.append(frame.device_time_s)
            last.receive.append(frame.receive_time_s)

    def __len__(self) -> int:
        return sum(s.n for s in self.segments)

    def clear(self) -> None:
        if self.segments:
            last = self.segments[-1]
            last.reset()
            self.segments = [last]


class TickColumns:
    """A batch's captured ticks: the recorder copies each tick's values into them
    (``Recorder._tick_record``), ``TickEncoder.encode`` reads them a slice per topic, ``clear``
    empties them for the next batch. Arrays go into preallocated buffers (``Column``), numbers
    into lists; nothing here keeps an object the tree made (none counts towards the garbage
    collector's threshold, none is freed in the drain)."""

    __slots__ = ("ticks", "times", "frames", "contacts", "activations", "reads", "targets", "command_targets",
                 "command_holds", "command_limits", "phases", "arms", "imu_rows", "yaws", "pitches", "truth_rows",
                 "slips", "drops")

    def __init__(self, capacity: int = 1) -> None:
        self.ticks: list[int] = []
        self.times: list[float] = []
        """The rig time (s) of each tick."""
        self.frames = tuple(Column(capacity) for _ in FINGERS)
        """Per finger, its new frames in order."""
        self.contacts = Column(capacity)
        """The contact vectors of the ticks with a detection; ``activations``: per finger, theirs."""
        self.activations = tuple(Column(capacity) for _ in FINGERS)
        self.reads = Column(capacity)
        """Every hand position the controller read, in order (several on one tick: one row each)."""
        self.targets = Column(capacity)
        """New commanded targets (float64)."""
        self.command_targets, self.command_holds, self.command_limits = (Column(capacity) for _ in range(3))
        """New controller commands (``GraspCommand``'s arrays) and the phase of each (``phases``)."""
        self.phases: list[str] = []
        self.arms = Column(capacity)
        self.imu_rows: list[int] = []
        self.yaws: list[float] = []
        self.pitches: list[float] = []
        self.truth_rows: list[int] = []
        self.slips: list[float] = []
        self.drops: list[bool] = []

    def __len__(self) -> int:
        return len(self.ticks)

    def clear(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            for column in value if isinstance(value, tuple) else (value,):
                column.clear()


def _aligned(columns: Sequence[Column], keys: list | None = None) -> list[tuple[Any, int, int, list[np.ndarray]]]:
    """Runs of rows that every one of ``columns`` (filled in step: one row each at a time) holds in
    one segment, and of one key (``keys``, one per row): (key, start, stop, each column's values)."""
    cuts = {0}
    for column in columns:
        cuts.update(accumulate(s.n for s in column.segments))
    if keys is not None:
        cuts.update(stop for _, _, stop in _runs(keys))
    bounds = sorted(cuts)
    out = []
    starts = [list(accumulate((s.n for s in column.segments), initial=0)) for column in columns]
    for a, b in pairwise(bounds):
        if a == b:
            continue
        values = []
        for column, at in zip(columns, starts, strict=True):
            k = bisect_right(at, a) - 1
            values.append(column.segments[k].data[a - at[k]:b - at[k]])
        out.append((None if keys is None else keys[a], a, b, values))
    return out


def _rows(segments: list[Rows]) -> np.ndarray:
    """The rows of every segment's values, in order."""
    return np.array(list(chain.from_iterable(s.rows for s in segments)), dtype=np.intp)


@dataclass(frozen=True, slots=True, eq=False)
class _Fast:
    """A template's fast path: the template, its records (``table``), channel, checking encoder and
    message builder. Compared and hashed by identity (one per template key)."""

    template: Template
    table: RecordTable
    channel: int
    encoder: Encoder
    build: Callable[[tuple], dict[str, Any]]


def _narrow(values: np.ndarray, dtype: type) -> np.ndarray:
    """``values`` as ``dtype`` when they all fit (then the record table need not check them again)."""
    info = np.iinfo(dtype)
    return values.astype(dtype) if len(values) and info.min <= values.min() and values.max() <= info.max else values


@dataclass(frozen=True, slots=True)
class _Stamps:
    """Messages' log times (ns), header stamps (sec, nanosec) and tick numbers."""

    ns: np.ndarray
    sec: np.ndarray
    nsec: np.ndarray
    tick: np.ndarray

    @classmethod
    def of(cls, ns: np.ndarray, tick: np.ndarray) -> _Stamps:
        sec, nsec = np.divmod(ns, 1_000_000_000)
        return cls(ns, _narrow(sec, np.int32), nsec.astype(np.uint32), _narrow(tick, np.uint32))

    def stamp(self, rows: list[int] | slice) -> tuple[np.ndarray, np.ndarray]:
        return self.sec[rows], self.nsec[rows]


def _runs(keys: list) -> list[tuple[Any, int, int]]:
    """(key, start, stop) of each run of equal consecutive keys."""
    n = len(keys)
    if n == 0:
        return []
    if keys.count(keys[0]) == n:
        return [(keys[0], 0, n)]
    out, start = [], 0
    for i in range(1, n):
        if keys[i] != keys[i - 1]:
            out.append((keys[start], start, i))
            start = i
    out.append((keys[start], start, n))
    return out


class TickEncoder:
    """Encodes captured ticks (``TickColumns``) into a ``Batch``.

    ``channels``: topic -> channel id; ``encoders``: message type -> checking encoder; times
    become log times as ``origin_ns + round((t - clock0) * 1e9)``.
    """

    def __init__(self, channels: dict[str, int], encoders: dict[str, Encoder], *, origin_ns: int, clock0: float,
                 zeta: float, psi: int, kind: str) -> None:
        self._channels, self._encoders = channels, encoders
        self._origin_ns, self._clock0 = origin_ns, clock0
        self._zeta, self._psi, self._kind = zeta, psi, kind
        self._templates: dict[Any, _Fast] = {}
        self._hand_names, self._arm_names = list(HAND_JOINTS), list(ARM_JOINTS)
        self._empty = np.zeros(0)
        self._cov_none = np.array([-1.0] + [0.0] * 8)
        self._cov_zero = np.zeros(9)
        self._zero3 = {"x": 0.0, "y": 0.0, "z": 0.0}
        self.slow_messages = 0
        """Messages that missed their fast path (a value of another type): correct, but slower."""

    def stamps(self, times_s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Log times (ns, int64) of rig times (s)."""
        t = (np.asarray(times_s, dtype=np.float64) - self._clock0) * 1e9
        if not np.all(np.isfinite(t)):
            raise ValueError(f"recorder: a time that is not a finite number of seconds ({t[~np.isfinite(t)][0]})")
        return self._origin_ns + np.rint(t).astype(np.int64)

    def encode(self, columns: TickColumns, ns: np.ndarray, batch: Batch) -> None:
        """Add the messages of the captured ticks (``columns``, their log times ``ns``) to ``batch``,
        a topic at a time."""
        if not len(columns):
            return
        tick = np.array(columns.ticks, dtype=np.int64)
        updated = self._frames(columns, tick, batch)
        at = _Stamps.of(ns, tick)
        self._contact(columns, at, updated, batch)
        self._joints(columns.reads, "hand", "/hand/joint_states", at, batch)
        self._joints(columns.targets, "targets", "/hand/targets", at, batch)
        self._command(columns, at, batch)
        self._joints(columns.arms, "arm", "/arm/joint_states", at, batch)
        self._imu(columns, at, batch)
        self._truth(columns, at, batch)

    # -- topics ------------------------------------------------------------------------------
    def _frames(self, columns: TickColumns, tick: np.ndarray, batch: Batch) -> np.ndarray:
        """Each finger's new frames, stamped with their receive times (all fingers' at once), a
        segment (one layout) at a time. Returns (ticks, 3): whether the finger had new frames then."""
        updated = np.zeros((len(tick), len(FINGERS)), dtype=bool)
        segments = [s for column in columns.frames for s in column.segments if s.n]
        if not segments:
            return updated
        rows = _rows(segments)
        recv = np.array(list(chain.from_iterable(s.receive for s in segments)), dtype=np.float64)
        device = np.array(list(chain.from_iterable(s.device for s in segments)), dtype=np.float64)
        at = _Stamps.of(self.stamps(recv), tick[rows])
        start = 0
        for finger, column in zip(FINGERS, columns.frames, strict=True):
            for seg in column.segments:
                if not seg.n:
                    continue
                sel = slice(start, start + seg.n)
                updated[rows[sel], FINGERS.index(finger)] = True
                kind, n = seg.kind, seg.shape[0] if seg.shape else 0
                self._add(batch, (finger, kind, n), fingertip_topic(finger), m.FINGERTIP_FRAME,
                          lambda v, finger=finger, kind=kind: {
                              "header": _hdr(v[0], v[1], finger), "finger": finger, "sensor_type": kind,
                              "tick": v[2], "values": v[3], "device_time_s": v[4], "receive_time_s": v[5]},
                          _FRAME_VARS, at.ns[sel], [*at.stamp(sel), at.tick[sel], seg.values(), device[sel], recv[sel]])
                start += seg.n
        return updated

    def _contact(self, columns: TickColumns, at: _Stamps, updated: np.ndarray, batch: Batch) -> None:
        """``updated``: (ticks, 3) whether a finger had new frames on that tick."""
        if not len(columns.contacts):
            return
        rows = _rows(columns.contacts.segments)
        for _, a, b, (contact, *activations) in _aligned([columns.contacts, *columns.activations]):
            sel, n = rows[a:b], b - a
            if contact.shape[1:] != (3,):
                raise ValueError(f"recorder: contact vectors of {contact.size} values for {n} ticks, expected 3 each")
            values: list[Any] = [*at.stamp(sel), at.tick[sel], contact[:, 0], contact[:, 1], contact[:, 2]]
            for f, activation in enumerate(activations):
                if activation.ndim != 2:
                    raise ValueError(f"recorder: {FINGERS[f]}'s activations of shape {activation.shape[1:]}, "
                                     "expected one value per sensor")
                # Counted and converted as one array: the same elementwise operations as per message.
                active = np.count_nonzero(activation >= self._zeta, axis=1)  # at most the sensors counted
                values += [updated[sel, f], activation.astype(np.float32),
                           active.astype(np.uint16) if activation.shape[1] <= 0xFFFF else active]
            key = tuple(activation.shape[1] for activation in activations)
            self._add(batch, ("contact", key), "/graspapp/contact", m.CONTACT, self._contact_msg,
                      _CONTACT_VARS, at.ns[sel], values)

    def _joints(self, column: Column, name: str, topic: str, at: _Stamps, batch: Batch) -> None:
        """``/hand/joint_states`` (what the controller read, in order: several reads in a tick are
        several messages), ``/hand/targets`` or ``/arm/joint_states``: float64 arrays."""
        frame = "arm" if name == "arm" else "hand"
        for seg in column.segments:
            if not seg.n:
                continue
            sel = np.array(seg.rows, dtype=np.intp)
            self._add(batch, (name, seg.shape), topic, m.JOINT_STATE,
                      lambda v, frame=frame: self._joint_state(v, frame),
                      _JOINT_VARS, at.ns[sel], [*at.stamp(sel), seg.values()])

    def _command(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        parts = (columns.command_targets, columns.command_holds, columns.command_limits)
        if not columns.phases:
            return
        rows = _rows(columns.command_targets.segments)
        for phase, a, b, (targets, hold, min_detector) in _aligned(parts, columns.phases):
            sel = rows[a:b]
            # GraspCommand.complete: each finger holds with both joints (not NaN: x == x) or is at its limit.
            holding = (hold[:, 0::2] == hold[:, 0::2]) & (hold[:, 1::2] == hold[:, 1::2])
            complete = np.all(holding | min_detector.astype(bool), axis=1)
            self._add(batch, ("command", phase), "/graspapp/grasp_command", m.GRASP_COMMAND,
                      lambda v, phase=phase: {
                          "header": _hdr(v[0], v[1], "hand"), "tick": v[2], "phase": phase,
                          "joint_names": self._hand_names, "targets": v[3], "hold": v[4], "min_detector": v[5],
                          "complete": v[6]},
                      _COMMAND_VARS, at.ns[sel], [*at.stamp(sel), at.tick[sel], targets, hold, min_detector, complete])

    def _imu(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        rows = columns.imu_rows
        if not rows:
            return
        q = np.array(list(map(quaternion_from_yaw_pitch, columns.yaws, columns.pitches)),
                     dtype=np.float64)  # columns x y z w
        self._add(batch, "imu", "/imu/data", m.IMU, self._imu_msg, _IMU_VARS, at.ns[rows],
                  [*at.stamp(rows), q[:, 0], q[:, 1], q[:, 2], q[:, 3]])

    def _truth(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        rows = columns.truth_rows
        if not rows:
            return
        self._add(batch, "truth", "/graspapp/ground_truth", m.GROUND_TRUTH, lambda v: {
            "header": _hdr(v[0], v[1], "object"), "tick": v[2], "slip_mm": v[3], "dropped": v[4]},
            _TRUTH_VARS, at.ns[rows], [*at.stamp(rows), at.tick[rows], np.array(columns.slips, dtype=np.float64),
                                       np.array(columns.drops, dtype=bool)])

    # -- templates and blocks ----------------------------------------------------------------
    def _add(self, batch: Batch, key: Any, topic: str, kind: str, build: Callable[[tuple], dict[str, Any]],
             variable: list[Path], ns: np.ndarray, columns: list[Any]) -> None:
        """One run of messages of one template: ``columns`` in ``variable``'s order, log times ``ns``."""
        entry = self._templates.get(key)
        if entry is None:  # its first message, validated in full by the checking encoder
            template = Template(kind, m.SCHEMAS[kind], build(tuple(c[0] for c in columns)), variable)
            channel = self._channels[topic]
            entry = self._templates[key] = _Fast(template, RecordTable(channel, template, variable), channel,
                                                 self._encoders[kind], build)
        block = entry.table.block(ns, columns)
        if block is not None:
            batch.add_block(block)
            return
        # A value outside the fast path: the checking encoder decides, message by message.
        for values, t in zip(zip(*columns, strict=True), ns.tolist(), strict=True):
            batch.add(entry.channel, t, entry.encoder(entry.build(values)))
            self.slow_messages += 1

    def _contact_msg(self, v: tuple) -> dict[str, Any]:
        return {"header": _hdr(v[0], v[1], "hand"), "tick": v[2], "thumb": v[3], "index": v[4], "ring": v[5],
                "zeta": self._zeta, "psi": self._psi,
                "fingers": [{"finger": f, "sensor_type": self._kind, "updated": v[6 + 3 * k],
                             "activation": v[7 + 3 * k], "active": v[8 + 3 * k]} for k, f in enumerate(FINGERS)]}

    def _joint_state(self, v: tuple, frame_id: str = "hand") -> dict[str, Any]:
        return {"header": _hdr(v[0], v[1], frame_id), "name": self._arm_names if frame_id == "arm" else
                self._hand_names, "position": v[2], "velocity": self._empty, "effort": self._empty}

    def _imu_msg(self, v: tuple) -> dict[str, Any]:
        return {"header": _hdr(v[0], v[1], "imu"), "orientation": {"x": v[2], "y": v[3], "z": v[4], "w": v[5]},
                "orientation_covariance": self._cov_zero, "angular_velocity": self._zero3,
                "angular_velocity_covariance": self._cov_none, "linear_acceleration": self._zero3,
                "linear_acceleration_covariance": self._cov_none}
