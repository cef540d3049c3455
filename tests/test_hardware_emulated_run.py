"""A whole task on the hardware backend: the real serial drivers over the emulators
(three WTS-FT fingertips, the AR10's Maestro with an object at 6000), a stand-in arm."""

from __future__ import annotations

import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from app.runner import Outcome, rig_spec, run_task
from app.task_loader import load_task
from drivers.base import Arm, MotionState
from drivers.emulators.bench_rig import start_emulated_hand
from drivers.hardware.ar10 import Ar10Hand
from drivers.hardware.rig import open_rig
from tests.conftest import LIBRARY

OBJECT_AT = 6000.0


class InstantArm(Arm):
    """The Sawyer's stand-in: every motion is done 0.1 s after it starts."""

    def __init__(self, *args: object) -> None:
        self.q = np.zeros(7)
        self.started: float | None = None

    def move_to(self, positions: np.ndarray, speed_fraction: float) -> None:
        self.q, self.started = np.asarray(positions, dtype=float), time.monotonic()

    def follow(self, trajectory) -> None:  # noqa: ANN001
        self.q, self.started = trajectory.positions[-1], time.monotonic()

    def motion_state(self) -> MotionState:
        if self.started is None:
            return MotionState.IDLE
        return MotionState.DONE if time.monotonic() - self.started > 0.1 else MotionState.MOVING

    def joint_positions(self) -> np.ndarray:
        return self.q

    def stop(self) -> None:
        self.started = None


def test_a_grasp_on_the_emulated_hand_is_held(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sawyer = types.ModuleType("drivers.hardware.sawyer")
    sawyer.SawyerArm = InstantArm  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "drivers.hardware.sawyer", sawyer)
    emu = tmp_path / "emu"
    includes = "".join(f"  - {LIBRARY / f}\n" for f in ("objects.yaml", "pre_grasps.yaml", "fingertips.yaml",
                                                      "robot.yaml"))
    task = tmp_path / "task.yaml"
    task.write_text(
        "include:\n" + includes + f"""\
task:
  name: emulated_can
  object: can
  mass_g: 300
  fingertip: wts_ft
  pre_grasp: large_diameter
  gains: {{kp1: 10, kp2: 5}}
  shake:
    speed_start_rad_s: 0.10
    speed_peak_rad_s: 0.13
    amplitude_deg: 10
    oscillations: [{{axis: horizontal, joint: right_j0, count: 1}}]
  success: {{max_slip_mm: 10}}
  backend: hardware
hardware:
  wts_ft:
    ports: {{thumb: {emu}/wts_thumb, index: {emu}/wts_index, ring: {emu}/wts_ring}}
    rate_hz: 200
  ar10: {{port: {emu}/maestro, calibration_file: {emu}/ar10_calibration.txt, speed: 0, acceleration: 0}}
  sawyer: {{rosbridge_host: stand-in}}
""")
    hand = start_emulated_hand(emu, object_at=OBJECT_AT)
    try:
        loaded = load_task(task)
        rig = open_rig(rig_spec(loaded))
        assert isinstance(rig.hand, Ar10Hand)
        try:
            result = run_task(loaded, rig=rig)
            assert rig.hand.fault() is None
            assert all(t.fault() is None for t in rig.fingertips.values())
        finally:
            rig.close()
    finally:
        hand.close()
    assert result.outcome is Outcome.HELD, result.reason
    touched = {e["finger"] for e in result.contact_events if e["made"]}
    assert touched == {"thumb", "index", "ring"}
    assert hand.maestro.errors == 0
    names = [p["name"] for p in result.phases]
    assert {"grasp", "lift", "shake", "drop_off", "release"} <= set(names) and "safe_stop" not in names
