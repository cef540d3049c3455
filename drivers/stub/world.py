"""The stub world and its drivers (see the package docstring)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drivers.base import (
    FINGER_OF_JOINT,
    FINGERS,
    MAESTRO_MAX,
    MAESTRO_MIN,
    Arm,
    Camera,
    CameraImage,
    Fingertip,
    FingertipFrame,
    GroundTruth,
    Hand,
    Imu,
    ImuSample,
    JointTrajectory,
    MotionState,
    ObjectTracker,
    Rig,
)
from drivers.clock import ManualClock
from drivers.fingertips.biotac_sp import BIOTAC_SP
from drivers.fingertips.registry import fingertip_type


@dataclass(frozen=True, slots=True)
class StubEvent:
    """Something that happens at the start of tick ``tick``.

    kinds: ``move_surface`` (finger, delta: the object moved away from that
    finger by ``delta`` Maestro units), ``drop`` (the object is gone),
    ``stop_stream`` (finger, or all when finger is None, stops sending
    frames), ``hand_fault`` / ``arm_fault`` (the device reports ``message``),
    ``arm_stall`` (the arm stops moving; its motion stays MOVING), ``raise``
    (from now on ``device.method()`` raises ``error``; ``device`` is
    ``hand``, ``arm``, ``imu``, ``camera``, ``tracker`` or a finger — fault injection).
    """

    tick: int
    kind: str
    finger: str | None = None
    delta: float = 0.0
    message: str = ""
    device: str | None = None
    method: str | None = None
    error: Exception | None = None


@dataclass
class StubWorld:
    kind: str = BIOTAC_SP.name
    surface: dict[str, float | None] = field(default_factory=lambda: {f: 6000.0 for f in FINGERS})
    """Per finger: the joint position where it meets the object (None: nothing there)."""
    events: list[StubEvent] = field(default_factory=list)
    tick_s: float = 0.01
    hand_speed_units_per_tick: float = 40.0
    arm_move_ticks: int = 5

    def __post_init__(self) -> None:
        self.clock = ManualClock()
        self.tick = 0
        self.stopped_streams: set[str] = set()
        self.hand_fault: str | None = None
        self.arm_fault: str | None = None
        self.arm_stalled = False
        self.dropped = False
        self.surface = dict(self.surface)

    def advance(self, dt_s: float) -> None:
        self.clock.advance(dt_s)
        self.tick += 1
        for event in self.events:
            if event.tick == self.tick:
                self._apply(event)
        self.hand._move()
        self.arm._move(dt_s)

    def _apply(self, event: StubEvent) -> None:
        if event.kind == "move_surface":
            assert event.finger is not None
            current = self.surface[event.finger]
            self.surface[event.finger] = None if current is None else current - event.delta
        elif event.kind == "drop":
            self.surface = {f: None for f in FINGERS}
            self.dropped = True
        elif event.kind == "stop_stream":
            self.stopped_streams |= set(FINGERS) if event.finger is None else {event.finger}
        elif event.kind == "hand_fault":
            self.hand_fault = event.message
        elif event.kind == "arm_fault":
            self.arm_fault = event.message
        elif event.kind == "arm_stall":
            self.arm_stalled = True
        elif event.kind == "raise":
            self._inject(event)
        else:
            raise ValueError(f"unknown stub event kind {event.kind!r}")

    def _inject(self, event: StubEvent) -> None:
        """Make ``event.device``'s ``event.method`` raise ``event.error`` on every later call."""
        devices = {"hand": self.hand, "arm": self.arm, "imu": self.imu, "camera": self.camera,
                   "tracker": self.tracker, **self.fingertips}
        device = devices.get(event.device or "")
        if device is None or event.error is None or not callable(getattr(device, event.method or "", None)):
            raise ValueError(f"stub 'raise' event needs a device of {sorted(devices)} that is there, "
                             f"one of its methods and an error; got {event.device!r}.{event.method!r}")
        error = event.error

        def raising(*args: object, **kwargs: object) -> None:
            raise error

        setattr(device, event.method, raising)  # type: ignore[arg-type] - checked above

    def touching(self, finger: str) -> bool:
        surface = self.surface[finger]
        k = FINGERS.index(finger)
        return surface is not None and self.hand.position[2 * k] <= surface + 1e-9


class StubHand(Hand):
    def __init__(self, world: StubWorld) -> None:
        self.world = world
        self.position = np.full(6, float(MAESTRO_MAX))
        self._targets = self.position.copy()
        self.commands: list[np.ndarray] = []
        self.command_ticks: list[int] = []
        """The world tick at which each of ``commands`` was sent."""

    def set_targets(self, targets: np.ndarray) -> None:
        self._targets = np.clip(np.asarray(targets, dtype=np.float64), MAESTRO_MIN, MAESTRO_MAX)
        self.commands.append(self._targets.copy())
        self.command_ticks.append(self.world.tick)

    def targets(self) -> np.ndarray:
        return self._targets.copy()

    def positions(self) -> np.ndarray:
        return self.position.copy()

    def set_speed(self, speed: int, acceleration: int) -> None:
        pass

    def is_moving(self) -> bool:
        return bool(np.any(np.abs(self._targets - self.position) > 1.0))

    def fault(self) -> str | None:
        return self.world.hand_fault

    def _move(self) -> None:
        step = np.clip(self._targets - self.position, -self.world.hand_speed_units_per_tick,
                       self.world.hand_speed_units_per_tick)
        moved = self.position + step
        for j, k in enumerate(FINGER_OF_JOINT):
            surface = self.world.surface[FINGERS[k]]
            if surface is not None and j % 2 == 0:
                moved[j] = max(moved[j], surface)  # the surface is rigid: a blocked finger stops on it
        self.position = moved


class StubFingertip(Fingertip):
    """One frame per tick, in the device's layout: the fingertip type's own rest and pressed
    frames (``FingertipType.stub_frame``)."""

    def __init__(self, world: StubWorld, finger: str) -> None:
        self.world, self.finger, self.kind = world, finger, world.kind
        self._last: float | None = None
        tip = fingertip_type(self.kind)
        self._rest = tip.stub_frame(False)
        self._pressed = tip.stub_frame(True)

    def poll(self) -> list[FingertipFrame]:
        if self.finger in self.world.stopped_streams:
            return []
        now = self.world.clock.now()
        if self._last is not None and now <= self._last:
            return []
        self._last = now
        values = self._pressed if self.world.touching(self.finger) else self._rest
        return [FingertipFrame(self.finger, self.kind, values.copy(), now, now)]

    def last_receive_time(self) -> float | None:
        return self._last


class StubArm(Arm):
    def __init__(self, world: StubWorld) -> None:
        self.world = world
        self.q = np.zeros(7)
        self._state = MotionState.IDLE
        self._remaining = 0.0
        self.moves: list[np.ndarray] = []
        self.stops = 0

    def move_to(self, positions: np.ndarray, speed_fraction: float) -> None:
        self.moves.append(np.asarray(positions, dtype=np.float64))
        self._goal = self.moves[-1]
        self._remaining = self.world.arm_move_ticks * self.world.tick_s
        self._state = MotionState.MOVING

    def follow(self, trajectory: JointTrajectory) -> None:
        self._goal = trajectory.positions[-1]
        self._remaining = trajectory.duration_s
        self._state = MotionState.MOVING

    def motion_state(self) -> MotionState:
        return self._state

    def joint_positions(self) -> np.ndarray:
        return self.q.copy()

    def stop(self) -> None:
        self.stops += 1
        if self._state is MotionState.MOVING:
            self._state = MotionState.IDLE

    def fault(self) -> str | None:
        return self.world.arm_fault

    def _move(self, dt_s: float) -> None:
        if self._state is MotionState.MOVING and not self.world.arm_stalled:
            self._remaining -= dt_s
            if self._remaining <= 1e-9:
                self.q = self._goal.copy()
                self._state = MotionState.DONE


class StubCamera(Camera):
    """A flat table with one drawn object seen from above, for ``auto`` tests."""

    def __init__(self, image: CameraImage) -> None:
        self.image = image

    def capture(self) -> CameraImage:
        return self.image


class StubImu(Imu):
    def __init__(self, world: StubWorld) -> None:
        self.world = world

    def read(self) -> ImuSample:
        return ImuSample(self.world.clock.now(), 0.0, 0.0)


class StubTracker(ObjectTracker):
    def __init__(self, world: StubWorld) -> None:
        self.world = world
        self.closed = False

    def mark_grasp_closed(self) -> None:
        self.closed = True

    def read(self) -> GroundTruth:
        return GroundTruth(slip_mm=0.0, dropped=self.world.dropped)


def open_stub_rig(world: StubWorld, camera: Camera | None = None) -> Rig:
    """A rig whose drivers all act on ``world``; ``rig.advance`` runs its script."""
    world.hand = StubHand(world)
    world.arm = StubArm(world)
    world.fingertips = {f: StubFingertip(world, f) for f in FINGERS}
    world.imu = StubImu(world)
    world.camera = camera
    world.tracker = StubTracker(world)
    return Rig(
        backend="stub",
        clock=world.clock,
        fingertips=dict(world.fingertips),
        hand=world.hand,
        arm=world.arm,
        camera=camera,
        imu=world.imu,
        tracker=world.tracker,
        advance_fn=world.advance,
    )
