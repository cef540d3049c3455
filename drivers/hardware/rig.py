"""The hardware backend: open every device the task needs, on wall time.

Reads the typed ``hardware:`` section (``drivers.hardware.config``, validated
once at load, documents each key). The BioTac,
Sawyer, camera and IMU drivers are imported only when used, so a WTS-FT run
never loads the Cheetah library and tests of one device need no other.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import threading
from collections.abc import Callable
from typing import Any, TypeVar

from drivers.base import FINGERS, Arm, Camera, Fingertip, Hand, Imu, Rig
from drivers.clock import Clock, WallClock
from drivers.errors import DriverError, import_driver
from drivers.fingertips.registry import fingertip_type
from drivers.hardware.ar10 import Ar10Hand
from drivers.hardware.ar10_calibration import read_calibration
from drivers.hardware.config import (
    Ar10Hardware,
    BiotacHardware,
    CameraHardware,
    ImuHardware,
    SawyerHardware,
    WtsFtHardware,
)
from drivers.hardware.wts_ft import WtsFingertip
from drivers.model import ArmSpec
from drivers.registry import RigSpec

log = logging.getLogger(__name__)

_Part = TypeVar("_Part")


class TickPacer:
    """``Rig.advance``: wait until the next tick is due, ``dt`` after the previous one, or until woken.

    ``wake()`` (any thread; the contact watch calls it when a fingertip frame changes a finger's
    contact state) ends the wait at once: that tick runs now and the schedule restarts from it, the
    next tick one period later. Ticks stay one period apart, so the per-tick gains close the hand
    as fast as before; only the phase moves. A wake that comes while a tick runs makes the next
    ``advance`` return at once (its frame may have come after the tick read the fingertips).

    A tick that overran by more than a whole period restarts the schedule from now instead of
    firing a burst of late ticks.

    ``wait(timeout_s) -> woken`` replaces the wait on the wake event (tests, with a fake clock).
    """

    def __init__(self, clock: Clock, tick_s: float, wait: Callable[[float], bool] | None = None) -> None:
        self._clock = clock
        self._tick_s = tick_s
        self._woken = threading.Event()
        self._wait = wait if wait is not None else self._woken.wait
        self._next: float | None = None
        self.overruns = 0
        self.woken_ticks = 0
        """Ticks that ran early, on a wake."""

    def wake(self) -> None:
        """Run the next tick now."""
        self._woken.set()

    def __call__(self, dt_s: float) -> None:
        dt = dt_s if dt_s > 0 else self._tick_s
        now = self._clock.now()
        if self._next is None:
            self._next = now
        elif self._next < now - dt:
            self.overruns += 1
            log.debug("tick overran by %.1f ms", (now - self._next) * 1000)
            self._next = now
        if self._next > now and self._wait(self._next - now):
            self.woken_ticks += 1
            self._next = self._clock.now()  # the schedule restarts from this tick
        # Cleared before the tick reads the fingertips: a frame queued before this point is seen by
        # this tick; one queued later wakes the next advance.
        self._woken.clear()
        self._next += dt


def open_wts_fingertip(wts: WtsFtHardware, finger: str, clock: Clock) -> WtsFingertip:
    """The WTS-FT of one finger from a ``hardware.wts_ft`` section."""
    return WtsFingertip(finger, getattr(wts.ports, finger), clock, rate_hz=wts.rate_hz, mode=wts.mode)


def open_wts_fingertips(wts: WtsFtHardware, clock: Clock) -> dict[str, Fingertip]:
    """One WtsFingertip per finger from a ``hardware.wts_ft`` section."""
    out: dict[str, Fingertip] = {}
    try:
        for finger in FINGERS:
            out[finger] = open_wts_fingertip(wts, finger, clock)
    except BaseException:
        _close_all(out.values())
        raise
    return out


def open_ar10(ar10: Ar10Hardware, calibrated: bool = True) -> Ar10Hand:
    """The hand from a ``hardware.ar10`` section, with its calibration file unless not ``calibrated``."""
    calibration = read_calibration(ar10.calibration_file) if calibrated else None
    return Ar10Hand(ar10.port, calibration, speed=ar10.speed, acceleration=ar10.acceleration,
                    error_poll_s=ar10.error_poll_s)


def open_biotacs(biotac: BiotacHardware, clock: Clock) -> dict[str, Fingertip]:
    module = import_driver("drivers.hardware.biotac", "the BioTac SP driver")
    return module.open_biotacs(biotac.cheetah_library, biotac.selects.model_dump(), clock, biotac.bitrate_khz)


def open_sawyer(sawyer: SawyerHardware, arm: ArmSpec, clock: Clock) -> Arm:
    """The Sawyer from ``hardware.sawyer`` and the task's ``robot.arm`` limits and speeds."""
    module = import_driver("drivers.hardware.sawyer", "the Sawyer driver")
    return module.SawyerArm(sawyer.rosbridge_host, sawyer.rosbridge_port, clock, sawyer.command_rate_hz, arm,
                            stale_after_s=sawyer.stale_after_s)


def open_local_camera(camera: CameraHardware) -> Camera:
    """The camera of a ``hardware.camera`` section on this computer; keys left unset take the driver's defaults."""
    return import_driver("drivers.hardware.cameras", "the camera driver").open_camera(camera)


def open_camera(camera: CameraHardware) -> Camera:
    """The camera on this computer, or served over Zenoh (``transport: zenoh``)."""
    if camera.transport == "zenoh":
        return import_driver("drivers.zenoh.camera", "the Zenoh transport driver").open_zenoh_camera(
            camera.endpoints, camera.zenoh_connect_timeout_s)
    return open_local_camera(camera)


def open_imu(imu: ImuHardware, sawyer: SawyerHardware | None, clock: Clock) -> Imu | None:
    """The hand's IMU: over rosbridge, or served over Zenoh (``transport: zenoh``)."""
    if imu.transport == "zenoh":
        return import_driver("drivers.zenoh.imu", "the Zenoh transport driver").open_zenoh_imu(
            imu.endpoints, clock, imu.stale_after_s, imu.zenoh_connect_timeout_s)
    return open_local_imu(imu, sawyer, clock)


def open_local_imu(imu: ImuHardware, sawyer: SawyerHardware | None, clock: Clock) -> Imu | None:
    """The hand's IMU over this computer's connection to the Sawyer's rosbridge, or None (logged)
    if its driver is not in this build."""
    try:
        module = importlib.import_module("drivers.hardware.ros_imu")
    except ImportError as exc:
        log.warning("hardware.imu is configured but its driver is not available (%s); "
                    "running without it", exc)
        return None
    if sawyer is None:
        raise DriverError("hardware.imu is read over the Sawyer's rosbridge: set hardware.sawyer.rosbridge_host")
    stale = {} if imu.stale_after_s is None else {"stale_after_s": imu.stale_after_s}
    return module.RosImu(host=sawyer.rosbridge_host, port=sawyer.rosbridge_port, topic=imu.topic, clock=clock, **stale)


def open_fingertips(kind: str, section: Any, open_local: Callable[[], dict[str, Fingertip]],
                    clock: Clock) -> dict[str, Fingertip]:
    """A fingertip section's devices: on this computer's ports, or served over Zenoh
    (``transport: zenoh``) by ``graspapp serve`` on the computer they are plugged into."""
    if getattr(section, "transport", "local") == "zenoh":
        served = import_driver("drivers.zenoh.fingertip", "the Zenoh transport driver")
        return served.open_zenoh_fingertips(kind, section.endpoints, clock, section.zenoh_connect_timeout_s)
    return open_local()


def open_hand(ar10: Ar10Hardware) -> Hand:
    """The hand on this computer's Maestro port, or served over Zenoh (``transport: zenoh``)."""
    if ar10.transport == "zenoh":
        return import_driver("drivers.zenoh.hand", "the Zenoh transport driver").open_zenoh_hand(
            ar10.endpoints, ar10.zenoh_connect_timeout_s)
    return open_ar10(ar10)


def _needed(part: _Part | None, key: str, why: str) -> _Part:
    """``hardware.<key>``, or a DriverError saying that it is missing and why the run needs it."""
    if part is None:
        raise DriverError(f"hardware.{key} is missing: {why} (see tasks/hardware/lab.yaml)")
    return part


def open_rig(spec: RigSpec) -> Rig:
    """Open every device the task needs; on any failure close what was opened and re-raise."""
    hw = spec.hardware
    if hw is None:
        raise DriverError(
            "the task has no hardware: section saying where the devices are; "
            "include tasks/hardware/lab.yaml (or write your own) in the task file"
        )
    clock = WallClock()
    opened: list[Any] = []
    try:
        tip = fingertip_type(spec.fingertip)
        key = tip.hardware_section or tip.name
        section = _needed(getattr(hw, key, None), key, f"task.fingertip is {tip.name}")
        fingertips = open_fingertips(tip.name, section, lambda: tip.open_hardware(section, clock), clock)
        opened.extend(fingertips.values())
        hand = open_hand(_needed(hw.ar10, "ar10", "the hand is driven through its Maestro"))
        opened.append(hand)
        sawyer = _needed(hw.sawyer, "sawyer", "the arm is driven through rosbridge")
        arm = open_sawyer(sawyer, spec.robot.arm, clock)
        opened.append(arm)
        camera = open_camera(hw.camera) if hw.camera is not None else None
        opened.append(camera)
        imu = open_imu(hw.imu, sawyer, clock) if hw.imu is not None else None
    except BaseException:
        _close_all(reversed(opened))
        raise
    pacer = TickPacer(clock, spec.tick_s)
    return Rig(
        backend="hardware",
        clock=clock,
        fingertips=fingertips,
        hand=hand,
        arm=arm,
        camera=camera,
        imu=imu,
        tracker=None,
        advance_fn=pacer,
        paced=True,
        wake_fn=pacer.wake if hw.tick.wake_on_contact else None,
    )


def _close_all(parts: Any) -> None:
    for part in parts:
        if part is not None:
            with contextlib.suppress(Exception):
                part.close()
