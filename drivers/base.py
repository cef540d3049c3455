"""One interface per device kind, and the rig that bundles them for a run.

Units are the devices' own wherever a task file speaks them, so that numbers
mean the same in simulation and on the robot:

- hand joint positions and targets: Maestro targets in quarter-microseconds,
  4200..7950, larger = more open;
- arm joints: radians, Sawyer joint names ``right_j0``..``right_j6``;
- fingertip samples: raw 12-bit counts (0..4095) in the device's frame layout;
- time: seconds on the rig's clock (simulated or wall).

Backends implement these classes; leaves of the tree call them and nothing
else. Motions are started and then polled, never waited for. What a call costs
on hardware is said per method: most return at once (a cached value, a
command queued); ``Hand.positions`` waits for a serial round trip (a few ms)
and ``Camera.capture`` for a frame (the tree uses ``start_capture`` instead).
"""

from __future__ import annotations

import enum
import logging
import math
import threading
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.clock import Clock

FINGERS: tuple[str, ...] = ("thumb", "index", "ring")
"""The three fingers graspapp uses, in contact-vector order."""

HAND_JOINTS: tuple[str, ...] = (
    "thumb_proximal",
    "thumb_distal",
    "index_proximal",
    "index_distal",
    "ring_proximal",
    "ring_distal",
)
"""The six used AR10 joints, two per finger, in the order of every 6-vector."""

AR10_JOINT_IDS: tuple[int, ...] = (0, 1, 8, 9, 4, 5)
"""AR10 joint numbers (0..9) of ``HAND_JOINTS``; servo channel = id + 10,
feedback analog input = id (see docs/devices.md)."""

FINGER_OF_JOINT: tuple[int, ...] = (0, 0, 1, 1, 2, 2)
"""Index into ``FINGERS`` of each hand joint."""

ARM_JOINTS: tuple[str, ...] = tuple(f"right_j{i}" for i in range(7))

# The Sawyer's published joint limits, ``ARM_JOINTS`` order: Rethink Robotics'
# URDF (github.com/RethinkRobotics/sawyer_robot, sawyer_description/urdf/
# sawyer_base.urdf.xacro, each joint's <limit lower upper velocity>), the values
# Intera enforces. Task files may ask for less, never for more.
SAWYER_LIMITS_RAD: tuple[tuple[float, float], ...] = (
    (-3.0503, 3.0503),
    (-3.8095, 2.2736),
    (-3.0426, 3.0426),
    (-3.0439, 3.0439),
    (-2.9761, 2.9761),
    (-2.9761, 2.9761),
    (-4.7124, 4.7124),
)
SAWYER_MAX_SPEED_RAD_S: tuple[float, ...] = (1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545)
SAWYER_REACH_M = 1.26
"""The Sawyer's published maximum reach from its base (Rethink Robotics' Sawyer datasheet: 1260 mm)."""

MAESTRO_MIN = 4200
MAESTRO_MAX = 7950
AR10_SLOPE_RANGE = (-20.0, -2.0)
"""What a sensible AR10 feedback fit (target = intercept + slope · raw) looks like; far outside is a fault."""

# BioTac SP frame: 54 samples, PAC interleaved with every other channel
# (E1, PAC, E2, PAC, ..., E24, PAC, PDC, PAC, TAC, PAC, TDC, PAC).
BIOTAC_FRAME_CHANNELS: tuple[str, ...] = tuple(
    name
    for ch in [f"E{i}" for i in range(1, 25)] + ["PDC", "TAC", "TDC"]
    for name in (ch, "PAC")
)
BIOTAC_ELECTRODE_SLOTS: tuple[int, ...] = tuple(range(0, 48, 2))
BIOTAC_PAC_SLOTS: tuple[int, ...] = tuple(range(1, 54, 2))
BIOTAC_PDC_SLOT, BIOTAC_TAC_SLOT, BIOTAC_TDC_SLOT = 48, 50, 52
BIOTAC_FRAME_RATE_HZ = 4400.0 / 54.0

WTS_ROWS, WTS_COLS = 8, 4
"""WTS-FT cell matrix: 4 wide (x) by 8 long (y), row-major, x fastest."""
WTS_CELLS = WTS_ROWS * WTS_COLS


@dataclass(frozen=True, slots=True)
class FingertipFrame:
    """One complete frame from one fingertip, exactly as the device sent it.

    ``values`` are raw 12-bit counts (uint16): for the BioTac SP the 54 words
    of one acquisition frame in ``BIOTAC_FRAME_CHANNELS`` order, for the
    WTS-FT the 32 cells row-major. ``device_time_s`` is the device's own
    timestamp (or the sample time the backend assigned), ``receive_time_s``
    when the host had it, on the rig's clock.
    """

    finger: str
    kind: str
    """The fingertip type's registered name (``drivers.fingertips``)."""
    values: np.ndarray
    device_time_s: float
    receive_time_s: float


FrameListener = Callable[[FingertipFrame], None]
"""Told of each new frame as its driver queues it, on the thread that received it."""


class Fingertip(ABC):
    """One tactile fingertip on one finger."""

    finger: str
    kind: str
    hears_frames = False
    """True for a driver that tells its listener (``listen``) of every frame it queues."""
    _listener: FrameListener | None = None

    def listen(self, listener: FrameListener | None) -> None:
        """Call ``listener`` with every new frame as soon as it is queued for ``poll``, on the driver's own
        thread (a serial reader, a Zenoh callback); None stops. Only drivers that receive frames on a
        thread of their own call it (``hears_frames``); a simulated or stubbed fingertip fills its
        queue in ``advance`` and never does. The listener must be quick: the reader waits for it."""
        self._listener = listener

    def _heard(self, frame: FingertipFrame) -> None:
        """Drivers: a frame was just queued. A listener that raises is dropped (logged), never the reader."""
        listener = self._listener
        if listener is None:
            return
        try:
            listener(frame)
        except Exception:  # noqa: BLE001 - the device goes on; only the listener is broken
            logging.getLogger(__name__).exception("frame listener of fingertip %s raised; it is dropped",
                                                  frame.finger)
            self._listener = None

    @abstractmethod
    def poll(self) -> list[FingertipFrame]:
        """Frames completed since the previous call, oldest first. Never blocks: a reader thread
        (hardware) or the simulation's ``advance`` fills the queue this empties."""

    @abstractmethod
    def last_receive_time(self) -> float | None:
        """Clock time of the newest frame received, or None before the first."""

    def fault(self) -> str | None:
        """A description of a device fault (port gone, too many bad packets), or None."""
        return None

    def close(self) -> None:
        """Stop acquisition and release the device."""


class QueuedFingertip(Fingertip):
    """A fingertip whose frames arrive on a thread of the driver's own (a serial reader, a Zenoh
    callback) and wait in a bounded queue for ``poll``: nobody polling drops the oldest, never grows
    memory. deque's append and popleft are atomic, so the reader and ``poll`` need no lock."""

    hears_frames = True

    def __init__(self, max_queued: int) -> None:
        self._frames: deque[FingertipFrame] = deque(maxlen=max_queued)
        self._last_receive: float | None = None

    def _queue(self, frame: FingertipFrame) -> None:
        """Drivers (on their thread): queue ``frame`` for ``poll`` and tell the listener."""
        self._frames.append(frame)
        self._last_receive = frame.receive_time_s
        self._heard(frame)

    def poll(self) -> list[FingertipFrame]:
        out: list[FingertipFrame] = []
        while self._frames:
            out.append(self._frames.popleft())
        return out

    def last_receive_time(self) -> float | None:
        return self._last_receive


def hand_targets(targets: np.ndarray) -> np.ndarray:
    """Six finite Maestro values as floats (a hand driver's input), else ValueError naming the joints."""
    t = np.asarray(targets, dtype=float).reshape(-1)
    if t.shape != (6,) or not np.isfinite(t).all():
        raise ValueError(f"a hand target needs 6 values, all finite ({', '.join(HAND_JOINTS)}), got {t.tolist()}")
    return t


def hand_limits(s_min: np.ndarray, s_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Hand.set_limits``'s arguments checked (``hand_targets`` each, s_min <= s_max) and
    intersected with MAESTRO_MIN..MAESTRO_MAX."""
    lo, hi = hand_targets(s_min), hand_targets(s_max)
    if np.any(lo > hi):
        raise ValueError(f"hand limits need s_min <= s_max (got {lo.tolist()}, {hi.tolist()})")
    return np.clip(lo, MAESTRO_MIN, MAESTRO_MAX), np.clip(hi, MAESTRO_MIN, MAESTRO_MAX)


class Hand(ABC):
    """The AR10's six used joints, in Maestro units (``HAND_JOINTS`` order)."""

    @abstractmethod
    def set_targets(self, targets: np.ndarray) -> None:
        """Command six targets (quarter-µs). Backends clamp to 4200..7950. Returns once the
        command is written (hardware: one serial write, no reply awaited)."""

    @abstractmethod
    def targets(self) -> np.ndarray:
        """The six targets last commanded."""

    @abstractmethod
    def positions(self) -> np.ndarray:
        """The six measured joint positions in Maestro units (from feedback). Blocks on
        hardware: a serial request and its reply (a few ms), so the tree reads it once a tick."""

    @abstractmethod
    def set_speed(self, speed: int, acceleration: int) -> None:
        """Maestro speed (0.25 µs / 10 ms, 0 = unlimited) and acceleration (0..255)."""

    @abstractmethod
    def is_moving(self) -> bool:
        """True while any joint is still travelling to its target (hardware: a serial round trip)."""

    def set_limits(self, s_min: np.ndarray, s_max: np.ndarray) -> None:
        """Clamp every later target to these per-joint limits (Maestro units), as a
        safety net under the controller's own clamping. Backends that cannot
        over-squeeze (simulation, stubs) may ignore it."""

    def fault(self) -> str | None:
        """A description of a controller fault (error bits, lost port), or None."""
        return None

    def close(self) -> None:
        """Release the device; the hand keeps its last targets."""


class MotionState(enum.StrEnum):
    IDLE = "idle"
    MOVING = "moving"
    DONE = "done"
    FAILED = "failed"


@dataclass(frozen=True, slots=True)
class JointTrajectory:
    """Arm joint targets sampled on a uniform time grid, starting when sent.

    ``positions`` is (n, 7) in rad, ``dt_s`` the spacing of its rows.
    """

    positions: np.ndarray
    dt_s: float

    @property
    def duration_s(self) -> float:
        return (len(self.positions) - 1) * self.dt_s


class Arm(ABC):
    """The 7-joint arm in joint space (``ARM_JOINTS`` order, rad)."""

    @abstractmethod
    def move_to(self, positions: np.ndarray, speed_fraction: float) -> None:
        """Start a joint move; ``speed_fraction`` scales each joint's max speed. Returns at once."""

    @abstractmethod
    def follow(self, trajectory: JointTrajectory) -> None:
        """Start streaming a joint trajectory (the shake); a thread streams it, this returns at once."""

    @abstractmethod
    def motion_state(self) -> MotionState:
        """State of the motion started last."""

    @abstractmethod
    def joint_positions(self) -> np.ndarray:
        """Measured joint angles (rad): the latest state received (hardware), never waits."""

    @abstractmethod
    def stop(self) -> None:
        """Stop now and hold position (hardware: one message sent, not waited on)."""

    def fault(self) -> str | None:
        return None

    def close(self) -> None:
        """Release the connection; the arm holds position."""


@dataclass(frozen=True, slots=True)
class CameraImage:
    """A colour image (BGR uint8, HxWx3) with depth aligned to it (metres, HxW
    float32, 0 = no return) and the pinhole intrinsics (fx, fy, cx, cy) in px."""

    color_bgr: np.ndarray
    depth_m: np.ndarray
    intrinsics: tuple[float, float, float, float]


class Camera(ABC):
    """A camera looking down at the table."""

    capture_blocks = False
    """True when ``capture`` waits for the device: ``start_capture`` then runs it on a thread."""

    @abstractmethod
    def capture(self) -> CameraImage:
        """One aligned colour + depth frame. May block until the device delivers one."""

    def start_capture(self) -> Future[CameraImage]:
        """``capture`` as a device action, never blocking: on a thread when ``capture_blocks``,
        else at once (the simulation: the frame of this instant of simulated time)."""
        future: Future[CameraImage] = Future()

        def take() -> None:
            try:
                future.set_result(self.capture())
            except Exception as exc:  # noqa: BLE001 - raised again by future.result()
                future.set_exception(exc)

        if self.capture_blocks:
            threading.Thread(target=take, name=f"{type(self).__name__} capture", daemon=True).start()
        else:
            take()
        return future

    def close(self) -> None:
        pass


@dataclass(frozen=True, slots=True)
class ImuSample:
    """Orientation of the back of the hand: yaw (about vertical) and pitch, rad."""

    time_s: float
    yaw_rad: float
    pitch_rad: float


def quaternion_from_yaw_pitch(yaw: float, pitch: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z then ``pitch`` about the new y (rad), roll 0."""
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return (-sy * sp, cy * sp, sy * cp, cy * cp)


class Imu(ABC):
    @abstractmethod
    def read(self) -> ImuSample:
        """The latest sample received; never waits for a new one."""

    def fault(self) -> str | None:
        """A description of a fault (stale topic, lost connection, a read that raised), or None."""
        return None

    def close(self) -> None:
        pass


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """What only a simulation knows: where the object is relative to the hand."""

    slip_mm: float
    """Displacement of the object in the hand frame since the grasp closed (mm)."""
    dropped: bool
    """The object left the hand (fell to the table or away)."""


class ObjectTracker(ABC):
    """Ground truth about the grasped object; only simulated rigs have one."""

    @abstractmethod
    def mark_grasp_closed(self) -> None:
        """Take the object's current pose in the hand frame as the zero of slip."""

    @abstractmethod
    def read(self) -> GroundTruth:
        """Slip since ``mark_grasp_closed`` and whether the object was dropped."""


@dataclass
class Rig:
    """All drivers of one run, their shared clock, and how time moves on.

    ``advance(dt)`` is called once per tree tick, before the tick: the sim
    steps physics by ``dt``, hardware sleeps until the next tick is due,
    stubs move their scripts on.
    """

    backend: str
    clock: Clock
    fingertips: dict[str, Fingertip]
    hand: Hand
    arm: Arm
    camera: Camera | None = None
    imu: Imu | None = None
    tracker: ObjectTracker | None = None
    scene: Any = None
    """A simulated rig's world, for observers that draw it: its MuJoCo ``model`` and ``data``,
    read only (the recorder's ``/tf``). None on hardware and stubs."""
    advance_fn: Callable[[float], None] | None = None
    paced: bool = False
    """Whether ``advance`` already keeps to the wall clock (hardware): the runner's ``--realtime``
    pacing is then not added on top."""
    wake_fn: Callable[[], None] | None = None
    """A paced rig's (hardware's) "tick now": callable from any thread, it makes the ``advance`` under
    way return at once and restarts the tick schedule there. None where time is stepped (sim, stubs)
    or the hardware config turns it off (``tick.wake_on_contact``)."""
    close_fn: Callable[[], None] | None = None

    def advance(self, dt_s: float) -> None:
        if self.advance_fn is not None:
            self.advance_fn(dt_s)

    def close(self) -> None:
        """Release every device, each even if another fails to close."""
        parts: list[Any] = [*self.fingertips.values(), self.hand, self.arm, self.camera, self.imu]
        for part in parts:
            if part is not None:
                try:
                    part.close()
                except Exception:  # noqa: BLE001 - closing must reach every device
                    logging.getLogger(__name__).exception("closing %s failed", part)
        if self.close_fn is not None:
            self.close_fn()
