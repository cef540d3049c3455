"""The whole task on ``backend: hardware`` against every emulator at once.

Three WTS-FT fingertip emulators and the Maestro on pseudo-terminals, the
Sawyer and the hand's IMU behind a rosbridge emulator on loopback: the real
drivers, the real rig factory, the real tree. The fingertips feel pressure
when the Maestro emulator's fingers close past a scripted object surface.
Poses are placed close together and the shake is one quick oscillation, so
the run takes a few seconds of wall time.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from app.runner import Outcome, RunResult, rig_spec, run_task
from app.task_loader import load_task
from drivers.emulators.bench_rig import EmulatedHand, start_emulated_hand
from drivers.emulators.rosbridge_server import RosbridgeEmulator
from drivers.hardware.ar10 import Ar10Hand
from drivers.hardware.rig import TickPacer, open_rig
from tests.conftest import LIBRARY

pytest.importorskip("roslibpy")

OBJECT_AT = 6000.0
NEUTRAL = [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161]
STALE_AFTER_S = 1.0
"""The emulated rig's fingertip staleness limit (s): see the task's comment."""
HAND_MOVE_TIMEOUT_S = 60.0
"""The hand's open/close phase limit on these rigs (the library's is 10 s): see the task's comment."""


def _pose(offset: float) -> str:
    return str([round(q + offset, 4) for q in NEUTRAL])


def _task(tmp_path: Path, emu: Path, port: int, stale_after_s: float = STALE_AFTER_S) -> Path:
    includes = "".join(f"  - {LIBRARY / f}\n" for f in ("objects.yaml", "pre_grasps.yaml", "fingertips.yaml",
                                                      "robot.yaml"))
    path = tmp_path / "task.yaml"
    path.write_text("include:\n" + includes + f"""\
task:
  name: emulated_can
  object: can
  mass_g: 300
  fingertip: wts_ft
  pre_grasp: large_diameter
  gains: {{kp1: 10, kp2: 5}}
  shake:
    speed_start_rad_s: 0.3
    speed_peak_rad_s: 0.5
    amplitude_deg: 3
    oscillations: [{{axis: horizontal, joint: right_j0, count: 1}}]
  success: {{max_slip_mm: 10}}
  backend: hardware
fingertips:
  # The emulators, their reader threads and the tree share one Python process here (one GIL on a
  # shared, busy CI machine), so frames can arrive in bursts; the staleness check is the same, its
  # limit looser than a real rig's 50 ms. A killed emulator is stale for good either way.
  wts_ft: {{stale_after_s: {stale_after_s}}}
robot:
  arm: {{speed_fraction: 0.5}}
  # The hand's phases are bounded on the wall clock: a grasp closes in a number of ticks, and a starved
  # machine stretches each tick (a served hand's take 20 ms at load 5, so its grasp ran 4 s of the
  # library's 10 s limit, and timed out at load 10). A deadline here, not a timing claim.
  hand: {{move_timeout_s: {HAND_MOVE_TIMEOUT_S:g}}}
  poses:
    home: {_pose(0.0)}
    pick_up: {_pose(0.05)}
    lift: {_pose(0.08)}
    drop_off: {_pose(0.03)}
    retreat: {_pose(0.02)}
hardware:
  wts_ft:
    ports: {{thumb: {emu}/wts_thumb, index: {emu}/wts_index, ring: {emu}/wts_ring}}
    rate_hz: 200
  ar10: {{port: {emu}/maestro, calibration_file: {emu}/ar10_calibration.txt, speed: 0, acceleration: 0}}
  sawyer: {{rosbridge_host: 127.0.0.1, rosbridge_port: {port}}}
  imu: {{topic: /imu}}
""")
    return path


@pytest.fixture
def emulators(tmp_path: Path):
    hand = start_emulated_hand(tmp_path / "emu", object_at=OBJECT_AT)
    ros = RosbridgeEmulator(initial_positions=NEUTRAL).start()
    try:
        yield hand, ros
    finally:
        ros.stop()
        hand.close()


def _run(task: Path, hand: EmulatedHand, during=None) -> tuple[RunResult, object]:
    loaded = load_task(task)
    rig = open_rig(rig_spec(loaded))
    assert isinstance(rig.hand, Ar10Hand) and rig.imu is not None
    observers = [] if during is None else [during]
    try:
        return run_task(loaded, rig=rig, observers=observers), rig
    finally:
        rig.close()


def test_the_grasp_task_runs_on_all_emulators(tmp_path: Path, emulators, monkeypatch: pytest.MonkeyPatch) -> None:
    hand, ros = emulators
    wakes: list[float] = []
    plain_wake = TickPacer.wake

    def wake(pacer: TickPacer) -> None:
        wakes.append(time.monotonic())
        plain_wake(pacer)

    monkeypatch.setattr(TickPacer, "wake", wake)
    result, rig = _run(_task(tmp_path, tmp_path / "emu", ros.port), hand)
    assert result.outcome is Outcome.HELD, result.reason
    assert result.backend == "hardware"
    names = [p["name"] for p in result.phases]
    assert names == ["idle", "pick_up", "grasp", "lift", "shake", "drop_off", "release", "home"]
    touched = {e["finger"] for e in result.contact_events if e["made"]}
    assert touched == {"thumb", "index", "ring"}
    # Each finger's contact woke the pacer (tick: wake_on_contact is on by default; whether a wake
    # ended a wait or found the tick already due depends on the machine), and the watch let go after.
    assert len(wakes) >= len(touched)
    assert all(tip._listener is None for tip in rig.fingertips.values())  # noqa: SLF001
    assert hand.maestro.errors == 0
    # The arm went home through rosbridge, and its commands were re-sent many times.
    assert np.allclose(ros.positions(), NEUTRAL, atol=0.0087 * 2)
    assert len(ros.joint_commands) > 50


class _KillFingertipDuringShake:
    """Kill the index fingertip's emulator once the shake starts (a vanished device)."""

    def __init__(self, hand: EmulatedHand) -> None:
        self.hand, self.done = hand, False
        self.killed_at_s: float | None = None

    def on_start(self, *args) -> None:  # noqa: ANN002 - RunObserver
        pass

    def on_tick(self, now_s: float, state) -> None:  # noqa: ANN001
        if state.phase == "shake" and not self.done:
            self.hand.fingertips["index"].close()
            self.done, self.killed_at_s = True, now_s

    def on_finish(self, result) -> None:  # noqa: ANN001
        pass


def test_a_vanished_fingertip_ends_in_safe_stop_naming_it(tmp_path: Path, emulators) -> None:
    hand, ros = emulators
    kill = _KillFingertipDuringShake(hand)
    result, _ = _run(_task(tmp_path, tmp_path / "emu", ros.port), hand, during=kill)
    assert result.outcome is Outcome.ABORTED
    assert result.phases[-1]["name"] == "safe_stop"
    assert "fingertip index" in result.reason
    # Stopped by the staleness limit after the kill, not at the end of the shake: timed from the
    # kill (on the run's wall clock), with 2 s for a starved machine's scheduling.
    assert kill.killed_at_s is not None
    assert result.phases[-1]["start_s"] - kill.killed_at_s < STALE_AFTER_S + 2.0
