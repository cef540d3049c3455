"""The hardware rig factory: devices from the ``hardware:`` section, pacing, clean failure."""

from __future__ import annotations

import sys
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.task_loader import load_task
from drivers.base import FINGERS, Arm, MotionState
from drivers.clock import ManualClock
from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.emulators.wts_emulator import WtsEmulator
from drivers.errors import DeviceNotFound, DriverError
from drivers.hardware.ar10 import Ar10Hand
from drivers.hardware.ar10_calibration import Ar10Calibration, JointFit, write_calibration
from drivers.hardware.config import CameraHardware, HardwareSpec
from drivers.hardware.rig import TickPacer, open_rig
from drivers.hardware.wts_ft import WtsFingertip
from drivers.registry import RigSpec
from tests.waiting import wait_until

CAN = load_task(Path(__file__).resolve().parents[1] / "tasks" / "can_850g.yaml").document
"""A task's robot and object: the hardware rig reads only its ``hardware`` section and the arm."""


class FakeArm(Arm):
    """Stands in for the Sawyer driver another module provides."""

    instances: list[FakeArm] = []

    def __init__(self, host: str, port: int, clock: Any, command_rate_hz: float, arm: Any,
                 stale_after_s: float = 0.5) -> None:
        self.args = (host, port, command_rate_hz, arm)
        self.stale_after_s = stale_after_s
        self.closed = False
        FakeArm.instances.append(self)

    def move_to(self, positions: np.ndarray, speed_fraction: float) -> None: ...
    def follow(self, trajectory: Any) -> None: ...
    def motion_state(self) -> MotionState:
        return MotionState.IDLE
    def joint_positions(self) -> np.ndarray:
        return np.zeros(7)
    def stop(self) -> None: ...
    def close(self) -> None:
        self.closed = True


@pytest.fixture
def fake_sawyer(monkeypatch: pytest.MonkeyPatch) -> type[FakeArm]:
    module = types.ModuleType("drivers.hardware.sawyer")
    module.SawyerArm = FakeArm  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "drivers.hardware.sawyer", module)
    FakeArm.instances = []
    return FakeArm


@pytest.fixture
def devices(tmp_path: Path) -> Iterator[dict[str, Any]]:
    tips = {f: WtsEmulator(pattern=np.full(32, i + 1)) for i, f in enumerate(FINGERS)}
    maestro = MaestroEmulator()
    cal = tmp_path / "ar10.txt"
    write_calibration(cal, Ar10Calibration({j: JointFit(*maestro.calibration[j]) for j in range(10)}))
    yield {"tips": tips, "maestro": maestro, "calibration": cal}
    for em in [*tips.values(), maestro]:
        em.close()


def _hardware(devices: dict[str, Any], **changes: Any) -> dict[str, Any]:
    hardware: dict[str, Any] = {
        "wts_ft": {"ports": {f: em.device_path for f, em in devices["tips"].items()}, "rate_hz": 100},
        "ar10": {"port": devices["maestro"].device_path, "calibration_file": str(devices["calibration"])},
        "sawyer": {"rosbridge_host": "robot.local"},
    }
    hardware.update(changes)
    return hardware


def _spec(hardware: dict[str, Any] | None, fingertip: str = "wts_ft") -> RigSpec:
    """The spec the runner hands the backend: every section validated, as at load."""
    return RigSpec("hardware", fingertip, 0, 0.01, CAN.robot, CAN.object, CAN.task.mass_g,
                   hardware=None if hardware is None else HardwareSpec.model_validate(hardware))


def test_open_rig_builds_every_configured_device(
    devices: dict[str, Any], fake_sawyer: type[FakeArm]
) -> None:
    rig = open_rig(_spec(_hardware(devices)))
    try:
        assert rig.backend == "hardware"
        assert set(rig.fingertips) == set(FINGERS)
        assert all(isinstance(t, WtsFingertip) for t in rig.fingertips.values())
        assert isinstance(rig.hand, Ar10Hand)
        (arm,) = fake_sawyer.instances
        assert arm.args == ("robot.local", 9090, 100.0, CAN.robot.arm)  # the task's validated robot.arm
        assert arm.args[3].limits_rad.of("right_j0") == (-3.0503, 3.0503)
        assert rig.camera is None and rig.imu is None and rig.tracker is None
        assert wait_until(lambda: rig.fingertips["ring"].poll())
        assert rig.fingertips["index"].info.matrix.res_y == 8
    finally:
        rig.close()
    assert arm.closed
    assert wait_until(lambda: not any(em.streaming for em in devices["tips"].values()))


def test_the_rig_wakes_its_pacer_on_contact_unless_the_config_says_not(
    devices: dict[str, Any], fake_sawyer: type[FakeArm]
) -> None:
    rig = open_rig(_spec(_hardware(devices)))
    try:
        assert isinstance(rig.advance_fn, TickPacer) and rig.wake_fn == rig.advance_fn.wake
    finally:
        rig.close()
    rig = open_rig(_spec(_hardware(devices, tick={"wake_on_contact": False})))
    try:
        assert isinstance(rig.advance_fn, TickPacer) and rig.wake_fn is None
    finally:
        rig.close()


def test_the_registry_opens_the_hardware_backend(
    devices: dict[str, Any], fake_sawyer: type[FakeArm]
) -> None:
    from drivers.registry import open_rig as registry_open_rig

    rig = registry_open_rig(_spec(_hardware(devices)))
    rig.close()
    assert fake_sawyer.instances[0].closed


def test_a_missing_device_closes_the_ones_already_open(
    devices: dict[str, Any], fake_sawyer: type[FakeArm]
) -> None:
    gone = {"port": "/dev/ttyACM-gone", "calibration_file": str(devices["calibration"])}
    with pytest.raises(DeviceNotFound, match="/dev/ttyACM-gone.*devices list"):
        open_rig(_spec(_hardware(devices, ar10=gone)))
    assert wait_until(lambda: not any(em.streaming for em in devices["tips"].values()))
    assert fake_sawyer.instances == []


def test_missing_sections_say_what_is_needed(devices: dict[str, Any]) -> None:
    with pytest.raises(DriverError, match="no hardware: section.*include tasks/hardware/lab.yaml"):
        open_rig(_spec(None))
    hardware = _hardware(devices)
    del hardware["sawyer"]
    with pytest.raises(DriverError, match="hardware.sawyer is missing"):
        open_rig(_spec(hardware))
    with pytest.raises(DriverError, match="hardware.biotac is missing"):
        open_rig(_spec(_hardware(devices), "biotac_sp"))


def test_tick_pacer_sleeps_until_the_next_tick_and_does_not_burst() -> None:
    clock = ManualClock()
    slept: list[float] = []

    def sleep(s: float) -> bool:  # waits out the timeout: never woken
        slept.append(round(s, 9))
        clock.advance(s)
        return False

    pace = TickPacer(clock, 0.01, sleep)
    pace(0.01)  # first tick: now
    clock.advance(0.004)  # the tick took 4 ms
    pace(0.01)
    assert slept == [0.006]
    clock.advance(0.05)  # a tick overran by several periods
    pace(0.01)
    assert slept == [0.006] and pace.overruns == 1
    clock.advance(0.002)
    pace(0.01)
    assert slept == [0.006, 0.008]


def test_biotac_and_an_absent_imu_driver(devices: dict[str, Any], fake_sawyer: type[FakeArm],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple] = []

    def open_biotacs(library_path: str, selects: dict[str, int], clock: Any, bitrate_khz: int) -> dict:
        calls.append((library_path, selects, bitrate_khz))
        return {}

    module = types.ModuleType("drivers.hardware.biotac")
    module.open_biotacs = open_biotacs  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "drivers.hardware.biotac", module)
    monkeypatch.setitem(sys.modules, "drivers.hardware.ros_imu", None)  # import fails: driver absent
    hardware = _hardware(devices, biotac={"cheetah_library": "/opt/cheetah.so", "selects": {"ring": 2, "index": 4}},
                         imu={"topic": "/imu"})
    rig = open_rig(_spec(hardware, "biotac_sp"))
    try:
        assert calls == [("/opt/cheetah.so", {"thumb": 1, "index": 4, "ring": 2}, 4400)]
        assert rig.imu is None
    finally:
        rig.close()


def test_a_validated_document_opens_with_driver_defaults_for_unset_keys(
    devices: dict[str, Any], fake_sawyer: type[FakeArm], monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[CameraHardware] = []
    module = types.ModuleType("drivers.hardware.cameras")
    module.open_camera = seen.append  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "drivers.hardware.cameras", module)
    spec = _spec(_hardware(devices, camera={"kind": "opencv", "device": 2, "width": 320}))
    assert spec.hardware is not None and spec.hardware.camera is not None
    assert spec.hardware.camera.height is None and spec.hardware.imu is None
    rig = open_rig(spec)
    try:
        assert seen == [CameraHardware(kind="opencv", device=2, width=320)]
        assert rig.fingertips["thumb"].rate_hz == 100
        assert rig.imu is None
    finally:
        rig.close()
