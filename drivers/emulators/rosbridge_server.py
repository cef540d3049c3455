"""A minimal rosbridge v2 server standing in for a Sawyer's ROS machine (tests, ``graspapp emulate all``).

It speaks the rosbridge JSON protocol over WebSocket (RFC 6455, served by the
``websockets`` library) on 127.0.0.1 at a free port, so the real ``roslibpy``
client (autobahn/twisted) talks to it exactly as to ``rosbridge_server``:

- ops ``advertise``, ``unadvertise``, ``publish``, ``subscribe``,
  ``unsubscribe``; anything else is recorded in ``errors``;
- ``/robot/set_super_enable`` (std_msgs/Bool) enables the arm,
  ``/robot/set_super_stop`` (std_msgs/Empty) disables it;
- ``/robot/limb/right/joint_command`` (intera_core_msgs/JointCommand, mode 1)
  sets position targets; every command is recorded. Like Intera, the arm
  only moves while commands keep arriving: a target older than the command
  timeout (0.2 s) is dropped and the arm holds where it is;
- the arm moves toward its target at up to each joint's max speed and
  ``/robot/joint_states`` (sensor_msgs/JointState, with ``head_pan`` as on
  the real robot) is published at ``rate_hz``; ``sensor_msgs/Imu`` goes out
  on ``imu_topic`` with an orientation from ``imu_orientation(t)``, or, with
  ``imu_follows_arm``, as the hand turns with the arm (the Sawyer's forward
  kinematics), zeroed at the starting pose.

Threads are bounded: everything stops on ``stop()``, on leaving the context
manager, or by itself after ``max_lifetime_s`` (``None``: until stopped, as
``graspapp emulate all`` runs it).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.server import Server, ServerConnection, serve

from drivers.base import ARM_JOINTS, SAWYER_MAX_SPEED_RAD_S, quaternion_from_yaw_pitch
from drivers.hardware.sawyer import ENABLE_TOPIC, JOINT_COMMAND_TOPIC, JOINT_STATES_TOPIC, STOP_TOPIC
from drivers.sim.sawyer import forward, matrix_quat

LOG = logging.getLogger(__name__)

SAWYER_NEUTRAL = (0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161)

TOPIC_TYPES = {
    JOINT_STATES_TOPIC: "sensor_msgs/JointState",
    JOINT_COMMAND_TOPIC: "intera_core_msgs/JointCommand",
    ENABLE_TOPIC: "std_msgs/Bool",
    STOP_TOPIC: "std_msgs/Empty",
}

Quaternion = tuple[float, float, float, float]


class _HandTurn:
    """The hand IMU's orientation as the arm turns it: the flange's rotation since ``start``, in the
    arm's base frame (an IMU zeroed when the emulator started)."""

    def __init__(self, start: Sequence[float]) -> None:
        self._start = forward(start)[1]

    def orientation(self, positions: Sequence[float]) -> Quaternion:
        w, x, y, z = matrix_quat(forward(positions)[1] @ self._start.T)
        return (float(x), float(y), float(z), float(w))


@dataclass
class _Client:
    conn: ServerConnection
    lock: threading.Lock = field(default_factory=threading.Lock)
    subscriptions: set[str] = field(default_factory=set)
    advertised: set[str] = field(default_factory=set)

    def send(self, message: dict[str, Any]) -> bool:
        try:
            with self.lock:
                self.conn.send(json.dumps(message))
            return True
        except (ConnectionClosed, OSError, RuntimeError):
            return False


class RosbridgeEmulator:
    """A fake Sawyer behind rosbridge; ``start()`` it, connect to ``port``, ``stop()`` it."""

    def __init__(
        self,
        *,
        initial_positions: Sequence[float] = SAWYER_NEUTRAL,
        max_speed_rad_s: Sequence[float] = SAWYER_MAX_SPEED_RAD_S,
        rate_hz: float = 100.0,
        command_timeout_s: float = 0.2,
        imu_topic: str = "/imu",
        imu_orientation: Callable[[float], Quaternion] | None = None,
        imu_follows_arm: bool = False,
        max_lifetime_s: float | None = 60.0,
        port: int = 0,
    ) -> None:
        self._positions = np.array(initial_positions, dtype=float)
        self._max_speed = np.array(max_speed_rad_s, dtype=float)
        self._rate_hz = rate_hz
        self._command_timeout_s = command_timeout_s
        self.imu_topic = imu_topic
        self._imu_orientation = imu_orientation or (lambda t: quaternion_from_yaw_pitch(0.0, 0.0))
        self._imu_from_arm = _HandTurn(initial_positions) if imu_follows_arm else None
        self._max_lifetime_s = math.inf if max_lifetime_s is None else max_lifetime_s
        self._requested_port = port
        """0: a free port (``port`` says which once started)."""
        self._lock = threading.Lock()
        self._clients: list[_Client] = []
        self._stop = threading.Event()
        self._server: Server | None = None
        self._threads: list[threading.Thread] = []
        self._target: np.ndarray | None = None
        self._target_time = -math.inf
        self._commanded_since = -math.inf
        """When the current run of fresh commands began (emulator time): the arm moves from then on."""
        self._t0 = time.monotonic()
        self._seq = 0
        self.port = 0
        self.enabled = False
        self.joint_states_frozen = False
        self.imu_frozen = False
        """Tests: no IMU samples while set (a stalled sensor, the connection kept)."""
        # Records for tests.
        self.joint_commands: list[tuple[float, dict[str, Any]]] = []
        self.enable_messages: list[dict[str, Any]] = []
        self.stop_messages: list[dict[str, Any]] = []
        self.ops: list[str] = []
        self.errors: list[str] = []

    # -- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> RosbridgeEmulator:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", self._requested_port))
            sock.listen(8)
        except OSError:
            sock.close()
            raise
        self.port = sock.getsockname()[1]
        self._server = serve(self._handle, sock=sock, ping_interval=None, close_timeout=1, compression=None)
        self._t0 = time.monotonic()
        for target, name in ((self._server.serve_forever, "serve"), (self._simulate, "sim")):
            t = threading.Thread(target=target, name=f"rosbridge-emulator-{name}", daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def __enter__(self) -> RosbridgeEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        """Close every connection, stop listening and join the threads."""
        self._stop.set()
        self.drop_connections()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(timeout=3.0)

    def drop_connections(self) -> None:
        """The ROS machine vanishes: close all connections and refuse new ones."""
        if self._server is not None:
            self._server.shutdown()
        with self._lock:
            clients = list(self._clients)
            self._clients.clear()
        for c in clients:
            with contextlib.suppress(ConnectionClosed, OSError, RuntimeError):
                c.conn.close()

    # -- state for tests ---------------------------------------------------------------------------
    def positions(self) -> np.ndarray:
        with self._lock:
            return self._positions.copy()

    def now(self) -> float:
        return time.monotonic() - self._t0

    # -- protocol ----------------------------------------------------------------------------------
    def _handle(self, conn: ServerConnection) -> None:
        client = _Client(conn)
        with self._lock:
            self._clients.append(client)
        try:
            for raw in conn:
                if self._stop.is_set():
                    break
                self._dispatch(client, raw)
        except ConnectionClosed:
            pass
        finally:
            with self._lock:
                if client in self._clients:
                    self._clients.remove(client)

    def _dispatch(self, client: _Client, raw: str | bytes) -> None:
        try:
            message = json.loads(raw)
            op = message["op"]
        except (ValueError, TypeError, KeyError):
            self.errors.append(f"not a rosbridge message: {raw!r:.80}")
            return
        self.ops.append(op)
        topic = message.get("topic")
        expected_type = TOPIC_TYPES.get(topic)
        if op in ("advertise", "subscribe"):
            if not isinstance(topic, str):
                self.errors.append(f"{op} without a topic")
                return
            given = message.get("type")
            if expected_type is not None and given not in (None, expected_type):
                self.errors.append(f"{op} {topic} as {given}, expected {expected_type}")
                return
            (client.advertised if op == "advertise" else client.subscriptions).add(topic)
        elif op == "unadvertise":
            client.advertised.discard(topic)
        elif op == "unsubscribe":
            client.subscriptions.discard(topic)
        elif op == "publish":
            if topic not in client.advertised:
                self.errors.append(f"publish on {topic} before advertise")
            self._on_publish(topic, message.get("msg", {}))
        else:
            self.errors.append(f"unsupported op {op!r}")

    def _on_publish(self, topic: str, msg: dict[str, Any]) -> None:
        with self._lock:
            if topic == ENABLE_TOPIC:
                self.enable_messages.append(msg)
                self.enabled = bool(msg.get("data", False))
            elif topic == STOP_TOPIC:
                self.stop_messages.append(msg)
                self.enabled = False
                self._target = None
            elif topic == JOINT_COMMAND_TOPIC:
                self.joint_commands.append((self.now(), msg))
                self._on_joint_command(msg)

    def _on_joint_command(self, msg: dict[str, Any]) -> None:
        names, position = msg.get("names"), msg.get("position")
        if msg.get("mode") != 1 or not isinstance(names, list) or not isinstance(position, list):
            self.errors.append(f"joint command is not a mode-1 position command: {msg!r:.120}")
            return
        if len(names) != len(position) or any(n not in ARM_JOINTS for n in names):
            self.errors.append(f"joint command names/positions do not match: {names}")
            return
        if not self.enabled:
            return  # a disabled Sawyer ignores commands
        target = self._positions.copy() if self._target is None else self._target.copy()
        for n, p in zip(names, position, strict=True):
            target[ARM_JOINTS.index(n)] = float(p)
        now = self.now()
        if now - self._target_time > self._command_timeout_s:
            self._commanded_since = now  # the arm was holding: it starts moving now, not at the last step
        self._target = target
        self._target_time = now

    # -- simulation --------------------------------------------------------------------------------
    def _simulate(self) -> None:
        period = 1.0 / self._rate_hz
        last = self.now()
        while not self._stop.wait(period):
            if self.now() > self._max_lifetime_s:
                LOG.warning("rosbridge emulator reached its %.0f s lifetime; stopping", self._max_lifetime_s)
                threading.Thread(target=self.stop, daemon=True).start()
                return
            with self._lock:
                start, last = last, self.now()
                self._move(start, last)
                positions = self._positions.tolist()
                clients = list(self._clients)
            t = self.now()
            header = self._header(t)
            if not self.joint_states_frozen:
                js = {
                    "header": header,
                    "name": ["head_pan", *ARM_JOINTS],
                    "position": [0.0, *positions],
                    "velocity": [0.0] * 8,
                    "effort": [0.0] * 8,
                }
                self._publish(clients, JOINT_STATES_TOPIC, js)
            if self.imu_frozen:
                continue
            x, y, z, w = (self._imu_orientation(t) if self._imu_from_arm is None
                          else self._imu_from_arm.orientation(positions))
            imu = {
                "header": header,
                "orientation": {"x": x, "y": y, "z": z, "w": w},
                "orientation_covariance": [0.0] * 9,
                "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
                "angular_velocity_covariance": [0.0] * 9,
                "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.81},
                "linear_acceleration_covariance": [0.0] * 9,
            }
            self._publish(clients, self.imu_topic, imu)

    def _move(self, start: float, end: float) -> None:
        """Move the arm over the step from ``start`` to ``end`` (emulator time; the lock held).

        Only while a command is fresh: from the start of the run of commands to the command timeout.
        A step made late by a stall would otherwise move the arm for time before the command came,
        or after it went stale.
        """
        dt = min(end, self._target_time + self._command_timeout_s) - max(start, self._commanded_since)
        if self.enabled and self._target is not None and dt > 0:
            step = np.clip(self._target - self._positions, -self._max_speed * dt, self._max_speed * dt)
            self._positions += step

    def _header(self, t: float) -> dict[str, Any]:
        self._seq += 1
        return {"seq": self._seq, "stamp": {"secs": int(t), "nsecs": int((t % 1) * 1e9)}, "frame_id": ""}

    def _publish(self, clients: list[_Client], topic: str, msg: dict[str, Any]) -> None:
        for c in clients:
            if topic in c.subscriptions:
                c.send({"op": "publish", "topic": topic, "msg": msg})
