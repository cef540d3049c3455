"""The hardware backend: open every device the task needs, on wall time.

Reads the ``hardware:`` section of the resolved task document (plain data;
``app.hardware_model`` validated it and documents each key). The BioTac,
Sawyer, camera and IMU drivers are imported only when used, so a WTS-FT run
never loads the Cheetah library and tests of one device need no other.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import time
from collections.abc import Callable, Mapping
from typing import Any

from drivers.base import FINGERS, Arm, Camera, Fingertip, FingertipKind, Hand, Imu, Rig
from drivers.clock import Clock, WallClock
from drivers.errors import DriverError
from drivers.hardware import defaults
from drivers.hardware.ar10 import Ar10Hand
from drivers.hardware.ar10_calibration import read_calibration
from drivers.hardware.wts_ft import WtsFingertip
from drivers.registry import RigSpec

log = logging.getLogger(__name__)

Section = Mapping[str, Any]


class TickPacer:
    """``Rig.advance``: sleep until the next tick is due, ``dt`` after the previous one.

    A tick that overran by more than a whole period restarts the schedule from
    now instead of firing a burst of late ticks.
    """

    def __init__(self, clock: Clock, tick_s: float, sleep: Callable[[float], None] = time.sleep) -> None:
        self._clock = clock
        self._tick_s = tick_s
        self._sleep = sleep
        self._next: float | None = None
        self.overruns = 0

    def __call__(self, dt_s: float) -> None:
        dt = dt_s if dt_s > 0 else self._tick_s
        now = self._clock.now()
        if self._next is None:
            self._next = now
        elif self._next < now - dt:
            self.overruns += 1
            log.debug("tick overran by %.1f ms", (now - self._next) * 1000)
            self._next = now
        if self._next > now:
            self._sleep(self._next - now)
        self._next += dt


def section(data: Section, key: str, why: str) -> Section:
    """``data[key]`` as a mapping, or a DriverError saying which section is missing and why it is needed."""
    value = data.get(key)
    if not isinstance(value, Mapping):
        raise DriverError(f"hardware.{key} is missing: {why} (see tasks/hardware/lab.yaml)")
    return value


def open_wts_fingertip(wts: Section, finger: str, clock: Clock) -> WtsFingertip:
    """The WTS-FT of one finger from a ``hardware.wts_ft`` section."""
    ports = section(wts, "ports", "the WTS-FT fingertips need a port per finger")
    if finger not in ports:
        raise DriverError(f"hardware.wts_ft.ports.{finger} is missing: every finger needs its port")
    return WtsFingertip(
        finger,
        str(ports[finger]),
        clock,
        rate_hz=float(wts.get("rate_hz", defaults.WTS_RATE_HZ)),
        mode=wts.get("mode", defaults.WTS_MODE),
    )


def open_wts_fingertips(wts: Section, clock: Clock) -> dict[str, Fingertip]:
    """One WtsFingertip per finger from a ``hardware.wts_ft`` section."""
    out: dict[str, Fingertip] = {}
    try:
        for finger in FINGERS:
            out[finger] = open_wts_fingertip(wts, finger, clock)
    except BaseException:
        _close_all(out.values())
        raise
    return out


def open_ar10(ar10: Section, calibrated: bool = True) -> Ar10Hand:
    """The hand from a ``hardware.ar10`` section, with its calibration file unless not ``calibrated``."""
    if "port" not in ar10:
        raise DriverError("hardware.ar10.port is missing: the Maestro's command port")
    calibration = None
    if calibrated:
        if "calibration_file" not in ar10:
            raise DriverError(
                "hardware.ar10.calibration_file is missing: run `graspapp calibrate ar10` first"
            )
        calibration = read_calibration(ar10["calibration_file"])
    return Ar10Hand(
        str(ar10["port"]),
        calibration,
        speed=int(ar10.get("speed", defaults.AR10_SPEED)),
        acceleration=int(ar10.get("acceleration", defaults.AR10_ACCELERATION)),
        error_poll_s=float(ar10.get("error_poll_s", defaults.AR10_ERROR_POLL_S)),
    )


def open_biotacs(biotac: Section, clock: Clock) -> dict[str, Fingertip]:
    module = _driver_module("drivers.hardware.biotac", "BioTac SP")
    if "cheetah_library" not in biotac:
        raise DriverError("hardware.biotac.cheetah_library is missing: the path to Total Phase's cheetah.so")
    selects = {**defaults.BIOTAC_SELECTS, **dict(biotac.get("selects") or {})}
    return module.open_biotacs(
        str(biotac["cheetah_library"]),
        {f: int(selects[f]) for f in FINGERS},
        clock,
        int(biotac.get("bitrate_khz", defaults.BIOTAC_BITRATE_KHZ)),
    )


def open_sawyer(sawyer: Section, arm_spec: Section, clock: Clock) -> Arm:
    """The Sawyer from ``hardware.sawyer`` and the task's ``robot.arm`` limits and speeds."""
    module = _driver_module("drivers.hardware.sawyer", "Sawyer")
    if "rosbridge_host" not in sawyer:
        raise DriverError("hardware.sawyer.rosbridge_host is missing: the machine running rosbridge")
    limits = {str(k): (float(v[0]), float(v[1])) for k, v in dict(arm_spec.get("limits_rad") or {}).items()}
    return module.SawyerArm(
        str(sawyer["rosbridge_host"]),
        int(sawyer.get("rosbridge_port", defaults.SAWYER_ROSBRIDGE_PORT)),
        clock,
        float(sawyer.get("command_rate_hz", defaults.SAWYER_COMMAND_RATE_HZ)),
        limits,
        [float(v) for v in arm_spec.get("max_speed_rad_s") or []],
    )


def open_camera(camera: Section) -> Camera:
    """The camera of a ``hardware.camera`` section; keys left unset (None) take the driver's defaults."""
    given = {k: v for k, v in camera.items() if v is not None}
    return _driver_module("drivers.hardware.cameras", "camera").open_camera(given)


def open_imu(imu: Section, sawyer: Section | None, clock: Clock) -> Imu | None:
    """The hand's IMU over rosbridge, or None (logged) if its driver is not in this build."""
    try:
        module = importlib.import_module("drivers.hardware.ros_imu")
    except ImportError as exc:
        log.warning("hardware.imu is configured but its driver is not available (%s); "
                    "running without it", exc)
        return None
    if not sawyer or not sawyer.get("rosbridge_host"):
        raise DriverError("hardware.imu is read over the Sawyer's rosbridge: set hardware.sawyer.rosbridge_host")
    port = sawyer.get("rosbridge_port") or defaults.SAWYER_ROSBRIDGE_PORT
    return module.RosImu(host=str(sawyer["rosbridge_host"]), port=int(port), topic=str(imu["topic"]), clock=clock)


def open_rig(spec: RigSpec) -> Rig:
    """Open every device the task needs; on any failure close what was opened and re-raise."""
    document = spec.document
    hw = document.get("hardware")
    if not isinstance(hw, Mapping):
        raise DriverError(
            "the task has no hardware: section saying where the devices are; "
            "include tasks/hardware/lab.yaml (or write your own) in the task file"
        )
    arm_spec = document.get("robot", {}).get("arm", {}) if isinstance(document.get("robot"), Mapping) else {}
    clock = WallClock()
    opened: list[Any] = []
    try:
        if spec.fingertip is FingertipKind.WTS_FT:
            fingertips = open_wts_fingertips(section(hw, "wts_ft", "task.fingertip is wts_ft"), clock)
        else:
            fingertips = open_biotacs(section(hw, "biotac", "task.fingertip is biotac_sp"), clock)
        opened.extend(fingertips.values())
        hand: Hand = open_ar10(section(hw, "ar10", "the hand is driven through its Maestro"))
        opened.append(hand)
        sawyer = section(hw, "sawyer", "the arm is driven through rosbridge")
        arm = open_sawyer(sawyer, arm_spec, clock)
        opened.append(arm)
        camera = open_camera(hw["camera"]) if isinstance(hw.get("camera"), Mapping) else None
        opened.append(camera)
        imu = open_imu(hw["imu"], sawyer, clock) if isinstance(hw.get("imu"), Mapping) else None
    except BaseException:
        _close_all(reversed(opened))
        raise
    return Rig(
        backend="hardware",
        clock=clock,
        fingertips=fingertips,
        hand=hand,
        arm=arm,
        camera=camera,
        imu=imu,
        tracker=None,
        advance_fn=TickPacer(clock, spec.tick_s),
    )


def _driver_module(name: str, what: str) -> Any:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        raise DriverError(f"the {what} driver ({name}) is not available in this build: {exc}") from exc


def _close_all(parts: Any) -> None:
    for part in parts:
        if part is not None:
            with contextlib.suppress(Exception):
                part.close()
