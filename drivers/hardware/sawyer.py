"""The Rethink Sawyer arm through rosbridge (roslibpy), in joint space.

Intera is a ROS 1 (rospy) SDK, not installable from PyPI; from a ROS-free
workstation the arm is reached through ``rosbridge_server`` on the robot's ROS
machine. Topics (docs/devices.md):

- enable: ``std_msgs/Bool`` True on ``/robot/set_super_enable``;
- state: ``sensor_msgs/JointState`` on ``/robot/joint_states`` (the message
  also carries ``head_pan``; joints are matched by name);
- motion: ``intera_core_msgs/JointCommand`` mode 1 (position), names
  ``right_j0``..``right_j6``, on ``/robot/limb/right/joint_command``, re-sent
  at ``command_rate_hz`` from a background thread: Intera drops back to
  holding position when commands stop arriving (its command timeout).

``move_to`` streams a straight joint-space ramp from the measured pose to the
goal, every joint arriving together with the slowest at ``speed_fraction``
of its max speed; it is DONE once every joint is within 0.0087 rad of the
goal, FAILED when that takes longer than the ramp plus ``settle_timeout_s``.
``follow`` streams a trajectory's rows, interpolated, at their times.

Stopping, by choice: ``stop()`` sends one position command at the measured
pose and stops streaming, so the arm holds where it is and stays enabled.
``/robot/set_super_stop`` disables the motors (the arm brakes and may sag),
so it is used only by ``emergency_stop()``.

Targets outside the configured joint limits, and trajectories faster than
the joints' max speeds, are refused *before* anything is sent: the motion
is FAILED and ``failure_reason`` names the joint. A dropped rosbridge
connection (sticky) or joint states older than ``stale_after_s`` are
reported by ``fault()`` and fail any motion in progress; so is a command
streaming thread that died (whatever it raised, at once: the arm would
otherwise sit in Intera's hold while the motion looked MOVING).

The clock must be a wall clock (hardware): ramps are timed on it.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.base import ARM_JOINTS, Arm, JointTrajectory, MotionState
from drivers.clock import Clock
from drivers.errors import describe
from drivers.hardware import ros_connection
from drivers.hardware.config import SAWYER_STALE_AFTER_S
from drivers.model import ArmSpec

LOG = logging.getLogger(__name__)

JOINT_STATES_TOPIC = "/robot/joint_states"
JOINT_COMMAND_TOPIC = "/robot/limb/right/joint_command"
ENABLE_TOPIC = "/robot/set_super_enable"
STOP_TOPIC = "/robot/set_super_stop"
POSITION_MODE = 1
GOAL_TOLERANCE_RAD = 0.0087
"""A move is done when every joint is this close to its goal (Intera's own threshold, ≈ 0.5°)."""
MAX_TRAJECTORY_START_JUMP_S = 0.1
"""A trajectory's first row may be at most this many seconds of max-speed travel from the measured pose."""


@dataclass
class _Motion:
    """One streamed motion: ``command_at(t)`` gives the joint command ``t`` s after start."""

    goal: np.ndarray
    command_at: Callable[[float], np.ndarray]
    duration_s: float
    t0: float
    state: MotionState = MotionState.MOVING


class SawyerArm(Arm):
    """Sawyer's right arm over rosbridge at ``host:port``; joints in ``ARM_JOINTS`` order, rad."""

    def __init__(
        self,
        host: str,
        port: int,
        clock: Clock,
        command_rate_hz: float,
        arm: ArmSpec,
        *,
        connect_timeout_s: float = 5.0,
        stale_after_s: float = SAWYER_STALE_AFTER_S,
        settle_timeout_s: float = 3.0,
    ) -> None:
        self._clock = clock
        self._where = ros_connection.url(host, port)
        # Both validated at load: hardware.sawyer's rate, the task's robot.arm limits and speeds.
        self._rate_hz = float(command_rate_hz)
        limits = np.array([arm.limits_rad.of(j) for j in ARM_JOINTS], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._vmax = np.asarray(arm.max_speed_rad_s, dtype=float)
        self._stale_after_s = stale_after_s
        self._settle_timeout_s = settle_timeout_s
        self._lock = threading.Lock()
        self._positions: np.ndarray | None = None
        self._state_time: float | None = None
        self._motion: _Motion | None = None
        self._idle_state = MotionState.IDLE
        self.failure_reason: str | None = None
        """Why the last motion FAILED (names the joint or the fault), else None."""
        self._lost: str | None = None
        self._stream_died: str | None = None
        self._thread: threading.Thread | None = None
        """The command stream; started last in the constructor."""
        self._closing = threading.Event()
        self._wake = threading.Event()

        roslibpy = ros_connection.import_roslibpy()
        self._roslibpy = roslibpy
        self._ros = ros_connection.connect(host, port, connect_timeout_s)
        self._ros.on("close", self._on_connection_lost)
        self._states = roslibpy.Topic(self._ros, JOINT_STATES_TOPIC, "sensor_msgs/JointState")
        self._command = roslibpy.Topic(self._ros, JOINT_COMMAND_TOPIC, "intera_core_msgs/JointCommand")
        self._enable = roslibpy.Topic(self._ros, ENABLE_TOPIC, "std_msgs/Bool")
        self._super_stop = roslibpy.Topic(self._ros, STOP_TOPIC, "std_msgs/Empty")
        self._states.subscribe(self._on_joint_state)
        self._command.advertise()
        self._enable.publish(roslibpy.Message({"data": True}))
        ros_connection.wait_for_first(
            self._ros,
            lambda: self._positions is not None,
            connect_timeout_s,
            f"rosbridge at {self._where} answers but no sensor_msgs/JointState with right_j0..right_j6 "
            f"arrived on {JOINT_STATES_TOPIC} (is the robot up?)",
        )
        thread = threading.Thread(target=self._stream, name="sawyer-command-stream", daemon=True)
        thread.start()
        self._thread = thread

    # -- callbacks (reactor thread) --------------------------------------------------------------
    def _on_joint_state(self, msg: Mapping[str, Any]) -> None:
        try:
            index = {name: i for i, name in enumerate(msg["name"])}
            if not all(j in index for j in ARM_JOINTS):
                return  # e.g. a gripper-only message
            pos = np.array([float(msg["position"][index[j]]) for j in ARM_JOINTS])
            if not np.all(np.isfinite(pos)):
                raise ValueError("non-finite position")
        except (KeyError, IndexError, TypeError, ValueError):
            return
        now = self._clock.now()
        with self._lock:
            self._positions = pos
            self._state_time = now

    def _on_connection_lost(self, *_args: Any) -> None:
        if self._closing.is_set():
            return
        self._lost = f"rosbridge connection to {self._where} lost"
        LOG.error(self._lost)
        # Never let roslibpy reconnect and flush commands queued while the link was down.
        ros_connection.stop_reconnecting(self._ros)
        self._wake.set()

    # -- Arm ---------------------------------------------------------------------------------------
    def fault(self) -> str | None:
        if self._lost is not None:
            return self._lost
        if self._stream_died is not None:
            return self._stream_died
        thread = self._thread
        if thread is not None and not thread.is_alive() and not self._closing.is_set():
            return f"Sawyer command stream to {self._where} stopped unexpectedly"
        if not self._ros.is_connected and not self._closing.is_set():
            return f"rosbridge connection to {self._where} is down"
        with self._lock:
            t = self._state_time
        if t is not None:
            age = self._clock.now() - t
            if age > self._stale_after_s:
                return f"no joint states on {JOINT_STATES_TOPIC} from {self._where} for {age:.2f} s"
        return None

    def joint_positions(self) -> np.ndarray:
        with self._lock:
            assert self._positions is not None  # the constructor waited for the first state
            return self._positions.copy()

    def motion_state(self) -> MotionState:
        with self._lock:
            return self._motion.state if self._motion is not None else self._idle_state

    def move_to(self, positions: np.ndarray, speed_fraction: float) -> None:
        try:
            goal = np.asarray(positions, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            goal = np.full(0, np.nan)
        if goal.shape != (7,) or not np.all(np.isfinite(goal)):
            self._fail_now(f"move_to needs 7 finite joint angles (rad), got {positions!r}")
            return
        if not 0.0 < speed_fraction <= 1.0:
            self._fail_now(f"move_to speed_fraction must be in (0, 1], got {speed_fraction}")
            return
        reason = self._limit_violation(goal)
        if reason is not None:
            self._fail_now(f"move_to target refused: {reason}")
            return
        start = self.joint_positions()
        delta = goal - start
        duration = float(np.max(np.abs(delta) / (self._vmax * speed_fraction)))

        def ramp(t: float) -> np.ndarray:
            return goal.copy() if duration <= 0 or t >= duration else start + delta * (t / duration)

        self._begin(_Motion(goal=goal, command_at=ramp, duration_s=duration, t0=self._clock.now()))

    def follow(self, trajectory: JointTrajectory) -> None:
        try:
            rows = np.asarray(trajectory.positions, dtype=float)
            dt = float(trajectory.dt_s)
        except (TypeError, ValueError):
            rows, dt = np.full((0, 7), np.nan), 0.0
        if rows.ndim != 2 or rows.shape[1] != 7 or len(rows) == 0 or not np.all(np.isfinite(rows)):
            self._fail_now(f"follow needs an (n, 7) array of finite joint angles, got shape {rows.shape}")
            return
        if len(rows) > 1 and not dt > 0:
            self._fail_now(f"follow needs dt_s > 0, got {dt}")
            return
        for i, row in enumerate(rows):
            reason = self._limit_violation(row)
            if reason is not None:
                self._fail_now(f"trajectory row {i} refused: {reason}")
                return
        if len(rows) > 1:
            speed = np.abs(np.diff(rows, axis=0)) / dt
            over = np.argwhere(speed > self._vmax * (1 + 1e-9))
            if len(over):
                i, j = over[0]
                self._fail_now(
                    f"trajectory rows {i}->{i + 1} refused: {ARM_JOINTS[j]} at {speed[i, j]:.3f} rad/s "
                    f"exceeds its max speed {self._vmax[j]:.3f} rad/s"
                )
                return
        jump = np.abs(rows[0] - self.joint_positions())
        allowed = self._vmax * max(dt, MAX_TRAJECTORY_START_JUMP_S)
        if np.any(jump > np.maximum(allowed, GOAL_TOLERANCE_RAD)):
            j = int(np.argmax(jump - allowed))
            self._fail_now(
                f"trajectory refused: it starts {jump[j]:.3f} rad away from the measured {ARM_JOINTS[j]} "
                "(move there first)"
            )
            return
        times = np.arange(len(rows)) * dt

        def interpolate(t: float) -> np.ndarray:
            if len(rows) == 1 or t >= times[-1]:
                return rows[-1].copy()
            return np.array([np.interp(t, times, rows[:, j]) for j in range(7)])

        self._begin(
            _Motion(
                goal=rows[-1].copy(),
                command_at=interpolate,
                duration_s=float(times[-1]),
                t0=self._clock.now(),
            )
        )

    def stop(self) -> None:
        with self._lock:
            was_moving = self._motion is not None and self._motion.state == MotionState.MOVING
            self._motion = None
            self._idle_state = MotionState.IDLE
            hold = None if self._positions is None else self._positions.copy()
        if was_moving and hold is not None and self.fault() is None:
            self._publish_command(hold)

    def emergency_stop(self) -> None:
        """Disable the motors via ``/robot/set_super_stop`` (the arm brakes; re-enable needed)."""
        with self._lock:
            self._motion = None
        if self._ros.is_connected:
            self._super_stop.publish(self._roslibpy.Message({}))

    def close(self) -> None:
        """Stop streaming and disconnect; the arm holds its last position."""
        self.stop()
        self._closing.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        ros_connection.close(self._ros)

    # -- internals ---------------------------------------------------------------------------------
    def _limit_violation(self, q: np.ndarray) -> str | None:
        for j, name in enumerate(ARM_JOINTS):
            if not self._lo[j] <= q[j] <= self._hi[j]:
                return f"{name} = {q[j]:.4f} rad is outside its limits [{self._lo[j]:.4f}, {self._hi[j]:.4f}]"
        return None

    def _fail_now(self, reason: str) -> None:
        LOG.warning("Sawyer: %s", reason)
        with self._lock:
            self._failed_locked(reason)

    def _failed_locked(self, reason: str) -> None:
        """No motion, FAILED for ``reason``; the caller holds the lock."""
        self._motion = None
        self._idle_state = MotionState.FAILED
        self.failure_reason = reason

    def _begin(self, motion: _Motion) -> None:
        fault = self.fault()
        if fault is not None:
            self._fail_now(f"cannot start a motion: {fault}")
            return
        with self._lock:
            if self._stream_died is not None:  # died since the check above: nothing would stream it
                self._failed_locked(f"cannot start a motion: {self._stream_died}")
                return
            self._motion = motion
            self.failure_reason = None
        self._wake.set()

    def _publish_command(self, q: np.ndarray) -> None:
        if not self._ros.is_connected:
            return  # never queue commands for a reconnect
        self._command.publish(
            self._roslibpy.Message({"mode": POSITION_MODE, "names": list(ARM_JOINTS), "position": q.tolist()})
        )

    def _stream(self) -> None:
        """The streaming thread: it must report its death, never vanish (see the module docstring)."""
        try:
            self._stream_loop()
        except Exception as exc:  # noqa: BLE001 - whatever it was, the arm is no longer commanded
            reason = f"Sawyer command stream to {self._where} died ({describe(exc)})"
            LOG.exception("%s", reason)
            with self._lock:
                m = self._motion
                if m is not None and m.state == MotionState.MOVING:
                    m.state, self.failure_reason = MotionState.FAILED, f"motion aborted: {reason}"
                # Told after the motion failed (``fault()`` reads it unlocked): whoever sees the fault
                # finds the motion FAILED, never still MOVING; under the lock, so ``_begin`` sees it.
                self._stream_died = reason

    def _stream_loop(self) -> None:
        period = 1.0 / self._rate_hz
        next_t = time.monotonic()
        while not self._closing.is_set():
            if not self._step():
                # Nothing to stream: sleep until a motion starts (or a periodic re-check).
                self._wake.wait(0.1)
                self._wake.clear()
                next_t = time.monotonic()
                continue
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:
                next_t = time.monotonic()  # fell behind: do not burst to catch up
            self._closing.wait(max(0.0, delay))

    def _step(self) -> bool:
        """One streaming cycle; returns False when there is no motion to stream."""
        fault = self.fault()
        with self._lock:
            m = self._motion
            if m is None or m.state != MotionState.MOVING:
                return False
            if fault is not None:
                m.state, self.failure_reason = MotionState.FAILED, f"motion aborted: {fault}"
                return False
            t = self._clock.now() - m.t0
            measured = self._positions.copy() if self._positions is not None else None
        if measured is not None and t >= m.duration_s:
            error = np.abs(measured - m.goal)
            if np.all(error < GOAL_TOLERANCE_RAD):
                # The goal itself, once more: a loop that fell behind may have skipped the last rows,
                # and the robot holds the last command it got.
                self._publish_command(m.command_at(t))
                with self._lock:
                    m.state = MotionState.DONE
                return False
            if t > m.duration_s + self._settle_timeout_s:
                j = int(np.argmax(error))
                reason = (
                    f"{ARM_JOINTS[j]} still {error[j]:.4f} rad from its goal "
                    f"{t - m.duration_s:.1f} s after the motion should have ended"
                )
                LOG.warning("Sawyer: %s", reason)
                with self._lock:
                    m.state, self.failure_reason = MotionState.FAILED, reason
                return False
        self._publish_command(m.command_at(t))
        return True
