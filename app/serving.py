"""Serving devices over Zenoh: the computer the devices are plugged into (``graspapp serve``).

The hand (``ar10`` with ``transport: zenoh``) is served as ``drivers.zenoh.hand`` describes:
commands in, positions and motion answered to queries. When its command stream stops for
``COMMAND_TIMEOUT_S`` (the workstation killed, the network down) the hand is held where it is
(its targets set to its measured positions); it is never sent home.

Every fingertip section of the hardware file with ``transport: zenoh`` is opened here with its
local driver, and each of its frames is published on the finger's topic key as the recordings'
``graspapp_msgs/msg/FingertipFrame`` (CDR, ``app.recording``), with rmw_zenoh's attachment, by the
driver's reader thread as it queues the frame (``Fingertip.listen``: no poll period in between); a
liveliness token per fingertip says it is served. A fingertip whose driver reports a fault
(port gone, reader thread dead) loses its token, so the workstation stops the task naming it.
The session listens on the section's ``endpoints``; the workstation connects to them.

The camera and the IMU (``camera`` and ``imu`` with ``transport: zenoh``) are served as
``app.serving_sensors`` describes: captures answered to queries, IMU samples published.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from app.recording import messages as m
from app.serving_sensors import ServedCamera, ServedImu
from drivers.base import Fingertip, FingertipFrame, Hand
from drivers.clock import Clock, WallClock
from drivers.errors import DriverError
from drivers.fingertips.registry import fingertip_names, fingertip_type
from drivers.hardware.config import Ar10Hardware, CameraHardware, HardwareSpec, ImuHardware
from drivers.hardware.rig import open_ar10, open_local_camera, open_local_imu
from drivers.replay.format import fingertip_topic
from drivers.zenoh.hand import COMMAND_TOPIC, STATE_TOPIC, joint_state
from drivers.zenoh.keys import node_token, pack_attachment, publisher_token, topic_key
from drivers.zenoh.session import peer_config, undeclare, zenoh_module
from drivers.zenoh.wire import JOINT_STATE_TYPE, decoder, encode_fingertip_frame, encoder

log = logging.getLogger(__name__)

_Section = TypeVar("_Section", Ar10Hardware, CameraHardware, ImuHardware)

COMMAND_TIMEOUT_S = 0.5
"""A command stream silent this long has stopped (the workstation repeats its targets at 20 Hz)."""
POLL_S = 0.0005
"""How often the loop looks at the drivers: faults, and the queues of drivers that do not tell of each
frame as it comes (``Fingertip.hears_frames``; the others' frames are published by their readers at
once), well under a WTS-FT frame period (2.5 ms at 400 Hz), so serving adds little to a frame's latency."""


@dataclass
class ServedFingertip:
    finger: str
    kind: str
    driver: Fingertip
    key: str
    publisher: Any = None
    publish: Callable[[FingertipFrame], None] | None = None
    token: Any = None
    sequence: int = 0
    fault: str | None = None
    publish_failed: str | None = None
    """Why a publication raised (on whichever thread published): the loop then stops serving the tip."""
    lock: threading.Lock = field(default_factory=threading.Lock)
    """A frame is published (by the driver's reader) under it, and the token goes under it: once the
    token is gone no publication is under way, and the publisher and session may close."""


class ServedHand:
    """The hand's side of the command stream: targets in, positions and motion out, and the hold."""

    def __init__(self, driver: Hand, session: Any, host: str, zid: str, entity: int) -> None:
        self.driver = driver
        self.lock = threading.Lock()
        """The Maestro's serial link is used by the zenoh threads (commands, queries) and the loop."""
        self.last_command: float | None = None
        self.held = False
        self.fault: str | None = None
        self._encode, self._decode = encoder(JOINT_STATE_TYPE), decoder(JOINT_STATE_TYPE)
        state_key = topic_key(STATE_TOPIC, JOINT_STATE_TYPE)
        self.key = topic_key(COMMAND_TOPIC, JOINT_STATE_TYPE)
        self.entities = [
            session.declare_subscriber(self.key, self._on_command),
            session.declare_queryable(state_key, self._on_query),
        ]
        self.token = session.liveliness().declare_token(
            publisher_token(zid, 0, entity, host, STATE_TOPIC, JOINT_STATE_TYPE))

    def _on_command(self, sample: Any) -> None:
        try:
            targets = np.asarray(self._decode(bytes(sample.payload.to_bytes())).position, dtype=float)
        except Exception as exc:  # noqa: BLE001 - anyone on the network can put there: named and dropped
            log.error("hand: a command on %s does not decode as %s (%s: %s); dropped", sample.key_expr,
                      JOINT_STATE_TYPE, type(exc).__name__, exc)
            return
        with self.lock:
            try:
                self.driver.set_targets(targets)
            except (ValueError, OSError, DriverError) as exc:
                log.error("hand: command %s refused: %s", targets.tolist(), exc)
                return
            self.last_command, self.held = time.monotonic(), False

    def _on_query(self, query: Any) -> None:
        what = str(query.parameters)
        try:
            with self.lock:
                if "what=speed" in what:
                    asked = self._decode(bytes(query.payload.to_bytes()))
                    self.driver.set_speed(int(asked.velocity[0]), int(asked.effort[0]))
                if "what=moving" in what:
                    msg = joint_state(velocity=[1.0 if self.driver.is_moving() else 0.0] * 6)
                else:
                    msg = joint_state(self.driver.positions())
        except Exception as exc:  # noqa: BLE001 - the workstation gets the reason as the reply's error
            query.reply_err(f"{type(exc).__name__}: {exc}".encode())
            return
        query.reply(query.key_expr, self._encode(msg))

    def watch(self) -> None:
        """Hold the hand once its command stream has stopped; withdraw it on a controller fault."""
        last = self.last_command
        if last is not None and not self.held and time.monotonic() - last > COMMAND_TIMEOUT_S:
            with self.lock:
                self.driver.set_targets(self.driver.positions())
                self.held = True
            log.warning("hand: no command for %.1f s - holding it at its measured position", COMMAND_TIMEOUT_S)
        fault = self.driver.fault()
        if fault and self.token is not None:
            log.error("hand: %s - no longer served", fault)
            self.fault = fault
            undeclare(self.token)
            self.token = None

    def close(self) -> None:
        undeclare(self.token, *self.entities)
        self.token = None


@dataclass
class Served:
    """The devices of one hardware file that are served, grouped by the endpoints they listen on."""

    groups: dict[tuple[str, ...], list[ServedFingertip]] = field(default_factory=dict)
    hand: ServedHand | None = None
    hand_endpoints: tuple[str, ...] = ()
    camera: ServedCamera | None = None
    camera_endpoints: tuple[str, ...] = ()
    imu: ServedImu | None = None
    imu_endpoints: tuple[str, ...] = ()

    @property
    def fingertips(self) -> list[ServedFingertip]:
        return [tip for tips in self.groups.values() for tip in tips]


def served_sections(spec: HardwareSpec) -> list[tuple[str, Any]]:
    """(fingertip type, section) of every fingertip section with ``transport: zenoh``."""
    out = []
    for name in fingertip_names():
        tip = fingertip_type(name)
        section = getattr(spec, tip.hardware_section or tip.name, None)
        if section is not None and getattr(section, "transport", "local") == "zenoh":
            out.append((name, section))
    return out


def zenoh_section(section: _Section | None) -> _Section | None:
    """A device section (``ar10``, ``camera``, ``imu``) when its device is served (``transport: zenoh``);
    a served IMU is read here over ``hardware.sawyer``'s rosbridge."""
    return section if section is not None and section.transport == "zenoh" else None


def serves_anything(spec: HardwareSpec) -> bool:
    return bool(served_sections(spec)) or any(zenoh_section(s) is not None for s in (spec.ar10, spec.camera, spec.imu))


def serve(spec: HardwareSpec, host: str, stop: threading.Event,
          on_ready: Callable[[Served], None] | None = None, clock: Clock | None = None) -> Served:
    """Open the served devices and publish until ``stop`` is set; everything is closed on return."""
    zenoh = zenoh_module()
    clock = clock or WallClock()
    served = Served()
    with contextlib.ExitStack() as stack:
        for kind, section in served_sections(spec):
            drivers = fingertip_type(kind).open_hardware(section, clock)
            for driver in drivers.values():
                stack.callback(driver.close)
            tips = served.groups.setdefault(tuple(section.endpoints), [])
            tips += [ServedFingertip(f, kind, d, topic_key(fingertip_topic(f), m.FINGERTIP_FRAME))
                     for f, d in drivers.items()]
        hand_section = zenoh_section(spec.ar10)
        if hand_section is not None:
            hand = open_ar10(hand_section)
            stack.callback(hand.close)
            served.groups.setdefault(tuple(hand_section.endpoints), [])
        camera_section, imu_section = zenoh_section(spec.camera), zenoh_section(spec.imu)
        if camera_section is not None:
            camera = open_local_camera(camera_section)
            stack.callback(camera.close)
            served.groups.setdefault(tuple(camera_section.endpoints), [])
        if imu_section is not None:
            imu = open_local_imu(imu_section, spec.sawyer, clock)
            if imu is None:
                raise DriverError("hardware.imu has transport: zenoh but the IMU driver is not in this build")
            stack.callback(imu.close)
            served.groups.setdefault(tuple(imu_section.endpoints), [])
        for endpoints, tips in served.groups.items():
            try:
                session = stack.enter_context(zenoh.open(peer_config(listen=endpoints)))
            except Exception as exc:  # zenoh's ZError: a port in use, an address not of this computer
                raise DriverError(f"zenoh: cannot listen on {', '.join(endpoints)}: {exc}") from exc
            zid = str(session.info.zid())
            stack.enter_context(_undeclaring(session.liveliness().declare_token(node_token(zid, 0, host))))
            entities = itertools.count(1)  # each token's entity id, unique in its session
            for tip in tips:
                tip.publisher = stack.enter_context(_undeclaring(session.declare_publisher(tip.key, express=True)))
                tip.token = session.liveliness().declare_token(publisher_token(
                    zid, 0, next(entities), host, fingertip_topic(tip.finger), m.FINGERTIP_FRAME))
                stack.callback(_undeclare, tip)
            if hand_section is not None and endpoints == tuple(hand_section.endpoints):
                served.hand = ServedHand(hand, session, host, zid, entity=next(entities))
                served.hand_endpoints = endpoints
                stack.callback(served.hand.close)
            if camera_section is not None and endpoints == tuple(camera_section.endpoints):
                served.camera = ServedCamera(camera, session, host, zid, entities)
                served.camera_endpoints = endpoints
                stack.callback(served.camera.close)
            if imu_section is not None and endpoints == tuple(imu_section.endpoints):
                served.imu = ServedImu(imu, session, host, zid, entity=next(entities))
                served.imu_endpoints = endpoints
                stack.callback(served.imu.close)
        if on_ready is not None:
            on_ready(served)
        gid = os.urandom(16)
        origin_ns = time.time_ns() - round(clock.now() * 1e9)
        for tip in served.fingertips:
            tip.publish = _publisher(tip, gid, origin_ns)
            if tip.driver.hears_frames:  # published by its reader as it queues them, not a poll later
                tip.driver.listen(tip.publish)
                stack.callback(tip.driver.listen, None)
        while not stop.is_set():
            for tip in served.fingertips:
                if tip.token is not None:
                    _publish(tip)
            if served.hand is not None:
                served.hand.watch()
            if served.imu is not None:
                served.imu.publish(origin_ns)
            stop.wait(POLL_S)
    return served


def _publisher(tip: ServedFingertip, gid: bytes, origin_ns: int) -> Callable[[FingertipFrame], None]:
    """Publishes one frame of ``tip`` (from its reader's thread, or the loop's for a driver that
    does not hear its frames): the recordings' message (encoded at its fixed layout, the same
    bytes as the recordings' encoder in a third of the time), rmw_zenoh's attachment."""

    def publish(frame: FingertipFrame) -> None:
        stamp_ns = origin_ns + round(frame.receive_time_s * 1e9)
        payload = encode_fingertip_frame(stamp_ns, tip.finger, frame.kind, frame.values,
                                         float(frame.device_time_s), float(frame.receive_time_s))
        with tip.lock:
            if tip.token is None or tip.publish_failed is not None:  # no longer served, or stopping
                return
            tip.sequence += 1
            try:
                tip.publisher.put(payload, attachment=pack_attachment(tip.sequence, stamp_ns, gid))
            except Exception as exc:  # noqa: BLE001 - the loop withdraws the token, naming the reason
                tip.publish_failed = f"publishing its frames failed ({type(exc).__name__}: {exc})"

    return publish


def _publish(tip: ServedFingertip) -> None:
    """The loop's turn for ``tip``: publish what its driver queued (already published as they came,
    for a driver that hears its frames: then only emptied), and notice a fault."""
    frames: list[FingertipFrame] = tip.driver.poll()
    if not tip.driver.hears_frames and tip.publish is not None:
        for frame in frames:
            tip.publish(frame)
    fault = tip.publish_failed or tip.driver.fault()
    if fault:
        # Its token goes: the workstation's guard stops the task naming this fingertip.
        log.error("fingertip %s (%s): %s - no longer served", tip.finger, tip.kind, fault)
        tip.fault = fault
        _undeclare(tip)


def _undeclare(tip: ServedFingertip) -> None:
    with tip.lock:
        token, tip.token = tip.token, None
    undeclare(token)


@contextlib.contextmanager
def _undeclaring(entity: Any):  # noqa: ANN202 - a context manager of a zenoh entity
    try:
        yield entity
    finally:
        with contextlib.suppress(Exception):
            entity.undeclare()
