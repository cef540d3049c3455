"""The recorder: a run observer that writes ``run.mcap``, ``task.yaml`` and ``result.json``.

Per tick it writes what changed (fingertip frames, the contact vector with
its activations, the controller's command and the hand positions it read,
hand targets, phases), the arm joints and the IMU when the tree sampled them,
camera images, the ground truth the runner read, and the tree's status at
phase changes and ``tree_status_hz``. The per-tick topics are encoded a batch
of ticks at a time (``tick_encoder``: columns per topic, then one block of MCAP
records per template), everything else through the checking encoder of
``cdr.py``. It touches no device: all of it comes from the run's ``GraspState``
and its tick record (``trees.state``), the very values the tree read, so
recording cannot change a run.
The MCAP is chunked: a chunk is closed and flushed to the OS every
``flush_every_s`` of wall time or when it reaches ``chunk_size`` bytes, so a
killed run leaves a file readable up to its last complete chunk
(``reader.read_recording`` reads such a file). Chunks are LZ4-compressed by
default: with zstd (mcap's level 3) compressing was the largest single cost of
recording, 22-30 µs a tick; LZ4 takes 5-6 µs for a file about 25 % larger
(``compression=CompressionType.ZSTD`` trades back). The recorder installs no signal
handler: under ``graspapp run`` a signal only requests the safe stop
(``app.signals``), and the forced stop of a second signal is held back while
a record is written or the file finished (``uninterrupted``), so an
interrupted run ends with a finished file.

With ``live`` (``graspapp run --foxglove``), every message written to the file
also goes, as the same bytes, to a live sink (``foxglove_live``).

A recording problem (disk full, a message that does not validate) must not
stop a robot mid-motion: the recorder logs it once, stops recording, and
keeps ``error`` for the command to report. ``strict=True`` (tests) raises.

Other MCAP tools need the summary and footer a killed run never wrote:
``repair.repair`` (``graspapp runs --repair``) adds them. The file is locked
while it is written (``filelock``), so a repair leaves a live recording alone.
"""

from __future__ import annotations

import contextlib
import json
import logging
import operator
import re
import subprocess
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np
import py_trees
import yaml
from mcap.writer import CompressionType, Writer

from app import __version__
from app.recording import messages as m
from app.recording.batch_writer import Batch, add_messages
from app.recording.cdr import compile_encoder
from app.recording.filelock import hold_lock
from app.recording.scene import PoseBatcher, model_xml, scene_update
from app.recording.tick_encoder import TickColumns, TickEncoder, orientation_from_yaw_pitch
from app.recording.tree_status import TreeStatusEncoder
from app.recording.tree_xml import BT_STATUS, tree_xml
from app.signals import uninterrupted
from drivers.base import ARM_JOINTS, FINGERS, HAND_JOINTS, CameraImage
from drivers.fingertips.registry import fingertip_type
from drivers.zenoh.camera import image_messages
from trees.leaves.sensing import SAMPLE_EVERY_TICKS

log = logging.getLogger(__name__)

MCAP_NAME, RESULT_NAME, TASK_NAME = "run.mcap", "result.json", "task.yaml"
WORLD_NAME = "world.xml"
"""The attachment holding a simulated run's MuJoCo model (MJCF), as it was compiled."""


def default_run_dir(task: str, root: str | Path = "runs", now: datetime | None = None) -> Path:
    """A new, empty ``<root>/<UTC time>-<task>/``, with a numeric suffix if that folder exists.

    The folder is created here, atomically, so two runs started in the same second (two terminals,
    parallel tests) cannot both claim it.
    """
    now = now or datetime.now(UTC)
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", task) or "task"
    base = Path(root) / f"{now:%Y%m%dT%H%M%SZ}-{safe}"
    Path(root).mkdir(parents=True, exist_ok=True)
    path, n = base, 2
    while True:
        try:
            path.mkdir()
            return path
        except FileExistsError:
            path, n = Path(f"{base}-{n}"), n + 1


def git_commit() -> str:
    """The commit of the graspapp checkout, or '' when not in a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=2, check=False)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""



__all__ = ["Recorder", "default_run_dir", "git_commit", "orientation_from_yaw_pitch"]


def _preorder(root: py_trees.behaviour.Behaviour) -> list[py_trees.behaviour.Behaviour]:
    out, stack = [], [root]
    while stack:
        node = stack.pop()
        out.append(node)
        stack.extend(reversed(node.children))
    return out


class LiveSink(Protocol):
    """Where the recorder also sends what it writes, as it writes it (``foxglove_live.FoxgloveLive``).

    It must not raise: a problem there must not stop the recording.
    """

    def add_channels(self, channels: list[tuple[int, str, str, dict[str, str]]]) -> None:
        """The recording's channels: (channel id, topic, message type, metadata)."""

    def publish(self, messages: list[tuple[int, int, bytes]]) -> None:
        """Messages as written: (channel id, log time ns, CDR bytes)."""


class Recorder:
    """Records one run into ``out_dir`` (created). Implements ``RunObserver``.

    ``live``: a sink that gets the channels and every message as written (``--foxglove``).
    ``batch_ticks`` and ``pose_batch_ticks``: ticks gathered before their messages are made
    (and before ``/tf``'s): the larger, the cheaper per tick, and the later a live sink sees them.
    """

    def __init__(
        self,
        out_dir: str | Path,
        *,
        strict: bool = False,
        tree_status_hz: float = 1.0,
        flush_every_s: float = 1.0,
        batch_ticks: int = 128,
        chunk_size: int = 256 * 1024,
        compression: CompressionType = CompressionType.LZ4,
        live: LiveSink | None = None,
        pose_batch_ticks: int = PoseBatcher.BATCH,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.strict = strict
        self.tree_status_hz = tree_status_hz
        self.flush_every_s = flush_every_s
        self.batch_ticks = max(1, int(batch_ticks))
        self.chunk_size = chunk_size
        self.compression = compression
        self._live = live
        self.pose_batch_ticks = max(1, int(pose_batch_ticks))
        self.error: str | None = None
        self.finished = False
        self._writer: Writer | None = None
        self._file: IO[bytes] | None = None
        self._columns = TickColumns()
        # Per finger: its name and the columns' appends, bound once (three of each, every tick).
        c = self._columns
        self._finger_columns = [(f, c.frames[k].extend, c.frame_counts[k].append, c.activations[k].append)
                                for k, f in enumerate(FINGERS)]
        self._encoder: TickEncoder | None = None
        self._poses: PoseBatcher | None = None  # a simulated run's /tf (set in _scene_start)
        self._bt_changes: list[tuple[int, list, list]] = []

    @property
    def slow_messages(self) -> int:
        """Messages that missed their fast path (a value of another type): correct, but slower."""
        return 0 if self._encoder is None else self._encoder.slow_messages

    @property
    def mcap_path(self) -> Path:
        return self.out_dir / MCAP_NAME

    # -- RunObserver -------------------------------------------------------------------------
    def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001 - RunObserver protocol
        try:
            self._start(loaded, rig, compiled)
        except Exception as exc:  # noqa: BLE001 - see the module docstring
            self._fail(exc)

    def on_tick(self, now_s: float, state) -> None:  # noqa: ANN001 - RunObserver protocol
        if self._writer is None:
            return
        with uninterrupted():  # a forced stop waits for the record (module docstring)
            try:
                self._tick_record(now_s, state)
            except Exception as exc:  # noqa: BLE001 - see the module docstring
                self._fail(exc)

    def on_finish(self, result) -> None:  # noqa: ANN001 - RunObserver protocol
        with uninterrupted():  # a forced stop waits until the file is finished
            self._finish(result)

    def _finish(self, result) -> None:  # noqa: ANN001
        try:
            summary = json.dumps(result.to_json(), indent=2)
            if self._writer is not None:
                self._look_at_statuses(self._last_now)
                self._drain(final=True)
                self._tree_status(self._last_now, self._state_ref, final=True)
                # The file stands alone too: the result as metadata next to the task attachment.
                self._writer.add_metadata("graspapp_result", {"outcome": result.outcome.value, "json": summary})
            (self.out_dir / RESULT_NAME).write_text(summary + "\n")
        except Exception as exc:  # noqa: BLE001 - see the module docstring
            self._fail(exc)
        self.close()

    def close(self) -> None:
        """Finish the MCAP (summary, index) and close it; safe to call more than once."""
        with uninterrupted():  # a forced stop waits until the file is finished
            self._close()

    def _close(self) -> None:
        try:
            if self._writer is not None:
                try:
                    self._drain(final=True)
                except Exception as exc:  # noqa: BLE001
                    self._fail(exc)
            if self._writer is not None:
                writer, self._writer = self._writer, None
                try:
                    writer.finish()
                except Exception as exc:  # noqa: BLE001
                    self._fail(exc)
        finally:
            if self._file is not None:
                self._file.close()
                self._file = None
            self.finished = True

    # -- setup -------------------------------------------------------------------------------
    def _start(self, loaded, rig, compiled) -> None:  # noqa: ANN001
        doc = loaded.document
        self.out_dir.mkdir(parents=True, exist_ok=True)
        dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml when there: 20x faster than Python's
        (self.out_dir / TASK_NAME).write_text(yaml.dump(loaded.resolved, Dumper=dumper, sort_keys=False))
        self._state_ref = compiled.state
        self._clock0 = self._last_now = rig.clock.now()
        self._origin_ns = time.time_ns()
        self._tick = 0
        tick_hz = doc.robot.control.tick_hz
        self._tree_every = max(1, round(tick_hz / self.tree_status_hz)) if self.tree_status_hz > 0 else 0
        self._file = open(self.mcap_path, "wb")  # noqa: SIM115 - closed in close()
        hold_lock(self._file)  # `graspapp runs --repair` leaves a file alone while it is written
        writer = Writer(self._file, chunk_size=self.chunk_size, compression=self.compression)
        writer.start(profile="ros2", library=f"graspapp {__version__}")
        schema_ids = {name: writer.register_schema(name, "ros2msg", text.encode()) for name, text in m.SCHEMAS.items()}
        self._encoders = {name: compile_encoder(name, text) for name, text in m.SCHEMAS.items()}
        self._tree_encoder = TreeStatusEncoder(self._encoders[m.TREE_STATUS])
        qos = {topic: {"offered_qos_profiles": m.offered_qos_profiles(topic)} for topic in m.TOPICS}
        self._channels = {topic: writer.register_channel(topic, "cdr", schema_ids[kind], qos[topic])
                          for topic, kind in m.TOPICS.items()}
        self._writer = writer
        if self._live is not None:
            self._live.add_channels([(channel, topic, m.TOPICS[topic], qos[topic])
                                     for topic, channel in self._channels.items()])
        profile, tip = doc.fingertip, fingertip_type(doc.task.fingertip)
        det = compiled.detector
        meta = {
            "task": doc.task.name, "object": doc.task.object, "mass_g": f"{doc.task.mass_g:g}",
            "fingertip": doc.task.fingertip, "seed": str(doc.task.seed), "backend": rig.backend,
            "pre_grasp": str(doc.task.pre_grasp), "graspapp_version": __version__, "git_commit": git_commit(),
            "task_file": str(loaded.path), "tick_s": repr(1.0 / tick_hz),
            "time_origin_unix_ns": str(self._origin_ns), "clock_at_start_s": repr(self._clock0),
            "zeta": repr(det.zeta), "psi": str(det.psi), "full_scale_counts": repr(det.full_scale),
            "filter_p": "" if profile.filter is None else repr(profile.filter.p),
            "channels": ",".join(profile.channels),
            "sensors": ",".join(tip.sensor_names(profile.channels)),
            "hand_joints": ",".join(HAND_JOINTS), "arm_joints": ",".join(ARM_JOINTS),
            "hand_position_units": "Maestro targets in quarter-microseconds (4200..7950, larger = more open), "
                                   "not rad: /hand/joint_states and /hand/targets position",
            "arm_position_units": "rad",
            "arm_imu_every_ticks": str(SAMPLE_EVERY_TICKS),
            "fingertip_frame_layout": f"{tip.name}: {tip.layout}",
        }
        writer.add_metadata("graspapp", meta)
        task_yaml = (self.out_dir / TASK_NAME).read_bytes()
        writer.add_attachment(self._origin_ns, self._origin_ns, TASK_NAME, "application/yaml", task_yaml)
        # The tree: a flat node list with parent indices, built once.
        self._nodes: list[py_trees.behaviour.Behaviour] = _preorder(compiled.root)
        index = {id(n): i for i, n in enumerate(self._nodes)}
        self._parents = [index.get(id(n.parent), -1) if n.parent is not None else -1 for n in self._nodes]
        self._node_types = [type(n).__name__ for n in self._nodes]
        # Each node's status read from its __dict__: half the cost of the attribute lookup through
        # the classes of a deep py_trees hierarchy, on every tick (a node without one: the lookup).
        if all("status" in getattr(n, "__dict__", ()) for n in self._nodes):
            self._status_of, self._status_src = operator.itemgetter("status"), [n.__dict__ for n in self._nodes]
        else:
            self._status_of, self._status_src = operator.attrgetter("status"), self._nodes
        self._statuses = list(map(self._status_of, self._status_src))
        t0 = self._origin_ns
        self._write("/graspapp/tree_xml", m.STRING, {"data": tree_xml(compiled.root, self._nodes, doc.task.name)}, t0)
        self._scene_start(rig, writer, t0)
        # What was seen last, compared by identity: the tree assigns new objects when it acts.
        self._last_frames = [compiled.state.frames[f] for f in FINGERS]
        self._last_contact = compiled.state.contact
        self._last_targets: Any = None
        self._last_command: Any = None
        self._phase: str | None = None
        self._n_phases = 0
        self._zeta = float(det.zeta)
        self._encoder = TickEncoder(self._channels, self._encoders, origin_ns=self._origin_ns, clock0=self._clock0,
                                    zeta=self._zeta, psi=int(det.psi), kind=doc.task.fingertip)
        self._next_flush = time.perf_counter() + self.flush_every_s

    # -- per tick ----------------------------------------------------------------------------
    def _ns(self, t_s: float) -> int:
        return self._origin_ns + round((t_s - self._clock0) * 1e9)

    @staticmethod
    def _header(ns: int, frame_id: str) -> dict[str, Any]:
        return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": frame_id}

    def _write(self, topic: str, kind: str, msg: dict[str, Any], ns: int) -> None:
        self._add(self._channels[topic], ns, self._encoders[kind](msg))

    def _add(self, channel: int, ns: int, data: bytes) -> None:
        """One message, now (not batched), to the file and the live sink."""
        assert self._writer is not None
        self._writer.add_message(channel, ns, data, ns)
        if self._live is not None:
            self._live.publish([(channel, ns, data)])

    def _tick_record(self, now_s: float, state) -> None:  # noqa: ANN001
        """Capture this tick: references to what the tree made new, copies of what may change.

        Everything else (timestamps, templates, encoding, writing) happens in ``_drain``, once
        every ``batch_ticks``: between two ticks the simulation runs its physics, and the same
        Python work done in one go for many ticks ran several times faster than spread out
        (the interpreter's caches stay warm), and a topic's messages of a batch are encoded
        together (``TickEncoder``): 128 ticks pay for its fixed numpy cost, while what they hold
        stays under the garbage collector's threshold of 700 new objects (the columns hold about
        four a tick: frames, commands, IMU samples; with a tuple a tick it was 11, and at 128 ticks
        a collection ran every batch). A killed run loses at most that batch (1.28 s of a paced
        run), as it loses the chunk that ``flush_every_s`` had not yet written.
        """
        tick = self._tick
        self._tick += 1
        if self._poses is not None:
            self._poses.capture(self._sim_qpos)  # a view of the live MjData, bound once
        self._look_at_statuses(now_s)
        columns = self._columns  # TickColumns: a list per topic, appended in place
        row = len(columns.ticks)
        columns.ticks.append(tick)
        columns.times.append(now_s)
        frames, last = state.frames, self._last_frames
        for k, (finger, add_frames, add_count, _) in enumerate(self._finger_columns):
            got = frames[finger]
            if got is last[k]:  # the tree assigns a new list when frames arrived
                add_count(0)
            else:
                last[k] = got
                add_frames(got)
                add_count(len(got))
        if state.contact is not self._last_contact:
            columns.contact_rows.append(row)
            columns.contacts.append(state.contact)
            self._last_contact = state.contact
            activation = state.activation
            # Copied now: a detector may update its arrays in place (counted and converted in _drain).
            for finger, _, _, add_activation in self._finger_columns:
                add_activation(activation[finger].copy())
        record = state.record
        # What the controller read this tick, in order; the runner starts a new list each tick.
        reads = record.hand_positions
        if reads:
            columns.reads.extend(reads)
            columns.read_rows.extend([row] * len(reads))
        # Every change of the commanded targets, the controller's too: the whole run on /hand/targets.
        targets = state.targets
        if targets is not None and targets is not self._last_targets:
            self._last_targets = targets
            columns.target_rows.append(row)
            columns.targets.append(np.array(targets, dtype=np.float64))
        command = state.command
        if command is not None and command is not self._last_command:
            self._last_command = command
            columns.command_rows.append(row)
            columns.commands.append(command)
            columns.phases.append(state.phase or "")
        if record.arm_joints is not None:
            columns.arm_rows.append(row)
            columns.arms.append(np.asarray(record.arm_joints, dtype=np.float64))
        if record.imu is not None:
            columns.imu_rows.append(row)
            columns.imus.append(record.imu)
        if record.truth is not None:
            columns.truth_rows.append(row)
            columns.truths.append(record.truth)
        self._last_now = now_s
        for image in record.images:
            self._image(now_s, image)
        if len(state.phases) != self._n_phases:
            # Several phases can begin in one tick (idle ends at once when a grasp is requested).
            for span in state.phases[self._n_phases:]:
                t = self._ns(span.start_s)
                self._write("/graspapp/phase", m.PHASE_CHANGE, {
                    "header": self._header(t, "task"), "tick": tick, "phase": span.name,
                    "previous": self._phase or "", "task_time_s": span.start_s - self._clock0}, t)
                self._phase = span.name
            self._n_phases = len(state.phases)
            self._tree_status(now_s, state)
        elif self._tree_every and tick % self._tree_every == 0:
            self._tree_status(now_s, state)
        if tick % self.batch_ticks == 0:
            self._drain()
            if time.perf_counter() >= self._next_flush:
                self._next_flush = time.perf_counter() + self.flush_every_s
                assert self._writer is not None
                self._writer.flush()

    def _look_at_statuses(self, now_s: float) -> None:
        """Keep the nodes' statuses when one changed since the last look (``/behavior_tree_log``)."""
        statuses = list(map(self._status_of, self._status_src))
        if statuses != self._statuses:  # compared by identity first: cheap when nothing changed
            self._bt_changes.append((self._ns(now_s), self._statuses, statuses))
            self._statuses = statuses

    def _drain(self, final: bool = False) -> None:
        """Turn the captured ticks into messages, encode and write them (``final``: all of them,
        the poses too, which otherwise wait for a larger batch: ``pose_batch_ticks``)."""
        columns = self._columns
        assert self._encoder is not None and self._writer is not None
        ns = self._encoder.stamps(columns.times)
        batch = Batch()
        if self._poses is not None:  # one qpos per captured tick (both are taken in _tick_record)
            poses = self._poses.records(ns.tolist(), self._channels["/tf"], final)
            if poses is not None:
                batch.add_block(poses)
        if self._bt_changes:
            changes, self._bt_changes = self._bt_changes, []
            encode, channel = self._encoders[m.BT_LOG], self._channels["/behavior_tree_log"]
            for t, before, after in changes:
                batch.add(channel, t, encode(self._bt_log(t, before, after)))
        self._encoder.encode(columns, ns, batch)
        columns.clear()
        add_messages(self._writer, self.chunk_size, batch)
        if self._live is not None:
            self._live.publish(list(batch))

    def _bt_log(self, ns: int, before: list, after: list) -> dict[str, Any]:
        stamp = {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}
        return {"timestamp": stamp, "event_log": [
            {"timestamp": stamp, "node_name": node.name, "uid": i + 1, "previous_status": BT_STATUS[a],
             "current_status": BT_STATUS[b]}
            for i, (node, a, b) in enumerate(zip(self._nodes, before, after, strict=True)) if a is not b]}

    def _scene_start(self, rig, writer: Writer, ns: int) -> None:  # noqa: ANN001
        """A simulated rig: the model (attached, for ``graspapp render``), its geoms as a scene,
        the fixed bodies on ``/tf_static`` and the moving ones at their start on ``/tf``."""
        world = getattr(rig, "scene", None)
        if world is None:
            return
        model, data = world.model, world.data
        writer.add_attachment(ns, ns, WORLD_NAME, "application/xml", model_xml(world).encode())
        sec, nsec = divmod(ns, 1_000_000_000)
        self._write("/graspapp/scene", m.SCENE_UPDATE, scene_update(model, sec, nsec), ns)
        try:
            self._poses = PoseBatcher(model, self.pose_batch_ticks)
        except ValueError as exc:  # a model whose bodies are not one joint each: record without the scene
            log.warning("recording without /tf: %s", exc)
            return
        self._sim_qpos = data.qpos
        self._add(self._channels["/tf_static"], ns, self._poses.static_message(data.xpos, data.xquat, ns))

    def _tree_status(self, now_s: float, state, final: bool = False) -> None:  # noqa: ANN001
        ns = self._ns(now_s)
        nodes = [{"name": n.name, "type": t, "parent": p, "status": n.status.value,
                  "feedback": n.feedback_message or ""}
                 for n, t, p in zip(self._nodes, self._node_types, self._parents, strict=True)]
        self._add(self._channels["/graspapp/tree"], ns, self._tree_encoder.encode({
            "header": self._header(ns, "final" if final else "tree"), "tick": max(self._tick - 1, 0),
            "phase": state.phase or "", "fault": state.fault or "", "nodes": nodes}))

    def _image(self, now_s: float, image: CameraImage) -> None:
        ns = self._ns(now_s)
        for topic, (kind, msg) in image_messages(image, ns).items():
            if topic in self._channels:  # the colour and depth images; the recording has no camera_info
                self._write(topic, kind, msg, ns)

    def _fail(self, exc: Exception) -> None:
        if self.strict:
            raise exc
        if self.error is None:
            self.error = f"{type(exc).__name__}: {exc}"
            log.error("recording to %s stopped: %s", self.out_dir, self.error)
        self._bt_changes, self._poses = [], None
        self._columns.clear()
        writer, self._writer = self._writer, None
        if writer is not None:
            with contextlib.suppress(Exception):  # the file keeps its complete chunks either way
                writer.finish()
