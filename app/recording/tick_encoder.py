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

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import chain
from operator import attrgetter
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


class TickColumns:
    """A batch's captured ticks, a list per topic: the recorder appends to them each tick
    (``Recorder._tick_record``, no per-tick tuple), ``TickEncoder.encode`` reads them, ``clear``
    empties them for the next batch. A ``*_rows`` list holds each value's tick as its row in the
    batch (its place in ``ticks``); only the objects a topic needs are held until the batch is
    written (each counts towards the garbage collector's threshold)."""

    __slots__ = ("ticks", "times", "frames", "frame_counts", "contact_rows", "contacts", "activations",
                 "read_rows", "reads", "target_rows", "targets", "command_rows", "commands", "phases",
                 "arm_rows", "arms", "imu_rows", "imus", "truth_rows", "truths")

    def __init__(self) -> None:
        self.ticks: list[int] = []
        self.times: list[float] = []
        """The rig time (s) of each tick."""
        self.frames: tuple[list, ...] = tuple([] for _ in FINGERS)
        """Per finger, its new frames in order; ``frame_counts``: per finger, how many each tick."""
        self.frame_counts: tuple[list[int], ...] = tuple([] for _ in FINGERS)
        self.contact_rows: list[int] = []
        self.contacts: list[np.ndarray] = []
        """The contact vectors of the ticks with a detection; ``activations``: per finger, copies."""
        self.activations: tuple[list[np.ndarray], ...] = tuple([] for _ in FINGERS)
        self.read_rows: list[int] = []
        self.reads: list[np.ndarray] = []
        """Every hand position the controller read, in order (several on one tick: one row each)."""
        self.target_rows: list[int] = []
        self.targets: list[np.ndarray] = []
        """New commanded targets (float64 copies)."""
        self.command_rows: list[int] = []
        self.commands: list[Any] = []
        """New controller commands (``GraspCommand``) and the phase of each (``phases``)."""
        self.phases: list[str] = []
        self.arm_rows: list[int] = []
        self.arms: list[np.ndarray] = []
        self.imu_rows: list[int] = []
        self.imus: list[Any] = []
        self.truth_rows: list[int] = []
        self.truths: list[Any] = []

    def __len__(self) -> int:
        return len(self.ticks)

    def clear(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            for column in value if isinstance(value, tuple) else (value,):
                column.clear()


_KIND, _VALUES, _DTYPE, _SHAPE = attrgetter("kind"), attrgetter("values"), attrgetter("dtype"), attrgetter("shape")
_DEVICE_TIME, _RECEIVE_TIME = attrgetter("device_time_s"), attrgetter("receive_time_s")
_TARGETS, _HOLD, _MIN_DETECTOR = attrgetter("targets"), attrgetter("hold"), attrgetter("min_detector")
_FLOAT64 = np.dtype(np.float64)


def _stacked(arrays: list, dtype: np.dtype | None = None) -> np.ndarray:
    """Equal-length 1-D arrays as one (n, length) array of ``dtype`` (None: their own): concatenated
    when they are all ndarrays of one such dtype (a third faster than ``np.array``, the same
    values), else ``np.array``'s conversion."""
    if arrays and set(map(type, arrays)) == {np.ndarray}:
        dtypes, shapes = set(map(_DTYPE, arrays)), set(map(_SHAPE, arrays))
        if len(dtypes) == 1 and (dtype is None or dtypes == {dtype}) and len(shapes) == 1 and \
                len(next(iter(shapes))) == 1:
            return np.concatenate(arrays).reshape(len(arrays), -1)
    return np.array(arrays, dtype=dtype)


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
        self._hand(columns, at, batch)
        self._joints(columns.target_rows, columns.targets, "targets", "/hand/targets", at, batch)
        self._command(columns, at, batch)
        self._joints(columns.arm_rows, columns.arms, "arm", "/arm/joint_states", at, batch)
        self._imu(columns, at, batch)
        self._truth(columns, at, batch)

    # -- topics ------------------------------------------------------------------------------
    def _frames(self, columns: TickColumns, tick: np.ndarray, batch: Batch) -> np.ndarray:
        """Each finger's new frames, stamped with their receive times (all fingers' at once).
        Returns (ticks, 3): whether the finger had new frames on that tick."""
        counts = np.array(columns.frame_counts, dtype=np.int64)  # (3, ticks)
        per_finger = columns.frames
        everything = list(chain.from_iterable(per_finger))
        if not everything:
            return (counts > 0).T
        owners = np.repeat(np.broadcast_to(tick, counts.shape).reshape(-1), counts.reshape(-1))
        recv = np.array(list(map(_RECEIVE_TIME, everything)), dtype=np.float64)
        device = np.array(list(map(_DEVICE_TIME, everything)), dtype=np.float64)
        at = _Stamps.of(self.stamps(recv), owners)
        start = 0
        for finger, frames in zip(FINGERS, per_finger, strict=True):
            values = list(map(_VALUES, frames))
            kinds, sizes = list(map(_KIND, frames)), list(map(len, values))
            one = kinds.count(kinds[0]) == len(kinds) and sizes.count(sizes[0]) == len(sizes) if frames else True
            for (kind, n), a, b in ([((kinds[0], sizes[0]), 0, len(frames))] if frames and one else
                                    _runs(list(zip(kinds, sizes, strict=True)))):
                rows = slice(start + a, start + b)
                self._add(batch, (finger, kind, n), fingertip_topic(finger), m.FINGERTIP_FRAME,
                          lambda v, finger=finger, kind=kind: {
                              "header": _hdr(v[0], v[1], finger), "finger": finger, "sensor_type": kind,
                              "tick": v[2], "values": v[3], "device_time_s": v[4], "receive_time_s": v[5]},
                          _FRAME_VARS, at.ns[rows],
                          [*at.stamp(rows), at.tick[rows], values[a:b], device[rows], recv[rows]])
            start += len(frames)
        return (counts > 0).T

    def _contact(self, columns: TickColumns, at: _Stamps, updated: np.ndarray, batch: Batch) -> None:
        """``updated``: (ticks, 3) whether a finger had new frames on that tick."""
        rows, contacts, columns_of = columns.contact_rows, columns.contacts, columns.activations
        if not rows:
            return
        same = all(len(set(map(len, arrays))) == 1 and len(set(map(_DTYPE, arrays))) == 1 for arrays in columns_of)
        keys = [tuple(len(arrays[0]) for arrays in columns_of)] * len(rows) if same else \
            [(*map(len, acts), *map(_DTYPE, acts)) for acts in zip(*columns_of, strict=True)]
        for key, a, b in _runs(keys):
            sel, n = rows[a:b], b - a
            contact = np.concatenate(contacts[a:b])
            if contact.shape != (3 * n,):
                raise ValueError(f"recorder: contact vectors of {contact.size} values for {n} ticks, expected 3 each")
            contact = contact.reshape(n, 3)
            values: list[Any] = [*at.stamp(sel), at.tick[sel], contact[:, 0], contact[:, 1], contact[:, 2]]
            for f in range(3):
                activation = np.concatenate(columns_of[f][a:b]).reshape(n, key[f])
                # Counted and converted as one array: the same elementwise operations as per message.
                active = np.count_nonzero(activation >= self._zeta, axis=1)  # at most the sensors counted
                values += [updated[sel, f], activation.astype(np.float32),
                           active.astype(np.uint16) if key[f] <= 0xFFFF else active]
            self._add(batch, ("contact", key[:3]), "/graspapp/contact", m.CONTACT, self._contact_msg,
                      _CONTACT_VARS, at.ns[sel], values)

    def _hand(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        """What the controller read, in order: several reads in a tick are several messages."""
        rows, positions = columns.read_rows, columns.reads
        for n, a, b in _runs(list(map(len, positions))):
            sel = rows[a:b]
            self._add(batch, ("hand", n), "/hand/joint_states", m.JOINT_STATE, self._joint_state, _JOINT_VARS,
                      at.ns[sel], [*at.stamp(sel), _stacked(positions[a:b], _FLOAT64)])

    def _joints(self, rows: list[int], arrays: list[np.ndarray], name: str, topic: str, at: _Stamps,
                batch: Batch) -> None:
        """``/hand/targets`` or ``/arm/joint_states``: one float64 array a tick when there is one."""
        frame = "arm" if name == "arm" else "hand"
        for n, a, b in _runs(list(map(len, arrays))):
            sel = rows[a:b]
            self._add(batch, (name, n), topic, m.JOINT_STATE, lambda v, frame=frame: self._joint_state(v, frame),
                      _JOINT_VARS, at.ns[sel], [*at.stamp(sel), _stacked(arrays[a:b], _FLOAT64)])

    def _command(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        rows = columns.command_rows
        for phase, a, b in _runs(columns.phases):
            sel, commands = rows[a:b], columns.commands[a:b]
            hold = _stacked(list(map(_HOLD, commands)))
            min_detector = _stacked(list(map(_MIN_DETECTOR, commands)))
            # GraspCommand.complete: each finger holds with both joints (not NaN: x == x) or is at its limit.
            holding = (hold[:, 0::2] == hold[:, 0::2]) & (hold[:, 1::2] == hold[:, 1::2])
            complete = np.all(holding | min_detector.astype(bool), axis=1)
            self._add(batch, ("command", phase), "/graspapp/grasp_command", m.GRASP_COMMAND,
                      lambda v, phase=phase: {
                          "header": _hdr(v[0], v[1], "hand"), "tick": v[2], "phase": phase,
                          "joint_names": self._hand_names, "targets": v[3], "hold": v[4], "min_detector": v[5],
                          "complete": v[6]},
                      _COMMAND_VARS, at.ns[sel],
                      [*at.stamp(sel), at.tick[sel], _stacked(list(map(_TARGETS, commands))), hold, min_detector,
                       complete])

    def _imu(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        rows = columns.imu_rows
        if not rows:
            return
        q = np.array([quaternion_from_yaw_pitch(float(s.yaw_rad), float(s.pitch_rad)) for s in columns.imus],
                     dtype=np.float64)  # columns x y z w
        self._add(batch, "imu", "/imu/data", m.IMU, self._imu_msg, _IMU_VARS, at.ns[rows],
                  [*at.stamp(rows), q[:, 0], q[:, 1], q[:, 2], q[:, 3]])

    def _truth(self, columns: TickColumns, at: _Stamps, batch: Batch) -> None:
        rows, truths = columns.truth_rows, columns.truths
        if not rows:
            return
        self._add(batch, "truth", "/graspapp/ground_truth", m.GROUND_TRUTH, lambda v: {
            "header": _hdr(v[0], v[1], "object"), "tick": v[2], "slip_mm": v[3], "dropped": v[4]},
            _TRUTH_VARS, at.ns[rows], [*at.stamp(rows), at.tick[rows],
                                np.array([float(t.slip_mm) for t in truths], dtype=np.float64),
                                np.array([bool(t.dropped) for t in truths], dtype=bool)])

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
        return m.imu_message(_hdr(v[0], v[1], "imu"), {"x": v[2], "y": v[3], "z": v[4], "w": v[5]})
