"""Contact-event ticks over the pseudo-terminal emulators: the hold command follows the crossing frame.

The WTS-FT and Maestro emulators with an object the fingers close on (``bench_rig``), the real serial
drivers, the real leaves (sensing, closing), paced by the hardware rig's ``TickPacer`` with a tick
period far longer than the test: one closing step takes the fingers past the contact point, and
the hold must then come from a tick the crossing frame woke, never from the next scheduled tick.
Timing is only compared with that 5 s deadline, and the hold with the crossing (causality).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import ParallelPolicy, Status

from app.contact_wake import ContactWake
from drivers.base import AR10_JOINT_IDS, FINGER_OF_JOINT, FINGERS, Hand
from drivers.clock import Clock, WallClock
from drivers.emulators.bench_rig import object_pattern, start_emulated_hand
from drivers.hardware.ar10 import Ar10Hand
from drivers.hardware.ar10_calibration import read_calibration
from drivers.hardware.rig import TickPacer
from drivers.hardware.wts_ft import WtsFingertip
from trees.leaves.hand import CloseGrasp, GraspLimits
from trees.leaves.sensing import SenseFingertips
from trees.numerics.detector import ContactDetector
from trees.state import GraspState

OBJECT_AT, PRE_SHAPE, OPEN, S_MIN = 6000.0, 5900.0, 7950.0, 4300.0
"""The pre-shape already presses the object a little (800 counts, under ζ): one step makes contact."""
ZETA, PSI, FULL_SCALE = 0.30, 3, 4095.0
KP = 100.0
"""One step from the pre-shape goes 200 units past the object: 1600 counts, over ζ, in one tick. A
finger whose crossing a tick woken by another finger's has not seen yet closes a step or two more
before it holds, far from S_MIN."""
PERIOD_S = 5.0
"""The tick period: the scheduled second tick is this far away, so only a wake can hold sooner."""


class _RecordingHand:
    """The hand driver, with each command's time on the rig's clock."""

    def __init__(self, hand: Hand, clock: Clock) -> None:
        self._hand, self._clock = hand, clock
        self.commands: list[tuple[float, np.ndarray]] = []

    def set_targets(self, targets: np.ndarray) -> None:
        self._hand.set_targets(targets)
        self.commands.append((self._clock.now(), np.array(targets, dtype=float)))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._hand, name)


def _crossings(emu: Any, clock: Clock) -> tuple[dict[str, float], Any]:
    crossed: dict[str, float] = {}
    lock = threading.Lock()

    def watch(finger: str, pattern: Any) -> Any:
        def cells(t: float) -> np.ndarray:
            out = pattern(t)
            if np.count_nonzero(out >= ZETA * FULL_SCALE) >= PSI:
                with lock:
                    crossed.setdefault(finger, clock.now())
            return out

        return cells

    for k, finger in enumerate(FINGERS):
        proximal = next(j for j, f in zip(AR10_JOINT_IDS, FINGER_OF_JOINT, strict=True) if f == k)
        emu.fingertips[finger].set_pattern(watch(finger, object_pattern(emu.maestro, proximal, OBJECT_AT)))
    return crossed, lock


@pytest.fixture
def rig(tmp_path: Path):
    emu = start_emulated_hand(tmp_path, object_at=OBJECT_AT)
    clock = WallClock()
    tips: dict[str, WtsFingertip] = {}
    hand = None
    try:
        crossed, lock = _crossings(emu, clock)
        for finger in FINGERS:
            tips[finger] = WtsFingertip(finger, str(tmp_path / f"wts_{finger}"), clock, rate_hz=400)
        hand = Ar10Hand(str(tmp_path / "maestro"), read_calibration(tmp_path / "ar10_calibration.txt"),
                        speed=0, acceleration=0)
        yield clock, tips, _RecordingHand(hand, clock), crossed, lock
    finally:
        for tip in tips.values():
            tip.close()
        if hand is not None:
            hand.close()
        emu.close()


def _held_from(commands: list[tuple[float, np.ndarray]], joint: int) -> tuple[float, float]:
    """The time of the first command from which ``joint``'s target stays put, and that target."""
    held = commands[-1][1][joint]
    start = len(commands) - 1
    while start > 0 and commands[start - 1][1][joint] == held:
        start -= 1
    return commands[start][0], held


def test_the_hold_follows_the_crossing_frame_not_the_tick_schedule(rig) -> None:  # noqa: ANN001
    clock, tips, hand, crossed, lock = rig
    hand.set_targets(np.full(6, PRE_SHAPE))
    detector = ContactDetector("wts_ft", zeta=ZETA, psi=PSI, channels=["cells"], full_scale_counts=FULL_SCALE)
    pacer = TickPacer(clock, PERIOD_S)
    watch = ContactWake(ContactDetector("wts_ft", zeta=ZETA, psi=PSI, channels=["cells"],
                                        full_scale_counts=FULL_SCALE), pacer.wake, PERIOD_S)
    for tip in tips.values():
        tip.listen(watch.on_frame)
    state = GraspState(targets=np.full(6, PRE_SHAPE))
    limits = GraspLimits(np.full(6, PRE_SHAPE), np.full(6, S_MIN), np.full(6, OPEN))
    sense = SenseFingertips("sense", fingertips=tips, detector=detector, clock=clock, state=state,
                            stale_after_s=3 * PERIOD_S)
    close = CloseGrasp("close", hand=hand, limits=lambda: limits, kp=np.full(6, KP), timeout_s=6 * PERIOD_S,
                       clock=clock, state=state)
    root = py_trees.composites.Parallel("grasp", policy=ParallelPolicy.SuccessOnSelected([close]),
                                        children=[sense, close])
    first_tick: float | None = None
    while root.status in (Status.INVALID, Status.RUNNING) and clock.now() < (first_tick or 0.0) + 3 * PERIOD_S:
        pacer(PERIOD_S)
        first_tick = clock.now() if first_tick is None else first_tick
        root.tick_once()
    for tip in tips.values():
        tip.listen(None)

    assert root.status is Status.SUCCESS, state.fault
    assert pacer.woken_ticks >= 1 and watch.wakes >= len(FINGERS)
    assert first_tick is not None
    assert state.command is not None and np.isfinite(state.command.hold).all()  # every finger holds on contact
    with lock:
        assert set(crossed) == set(FINGERS)
        for k, finger in enumerate(FINGERS):
            held_at, target = _held_from(hand.commands, 2 * k)  # the finger's proximal joint
            assert crossed[finger] <= held_at < first_tick + PERIOD_S, finger
            assert S_MIN < target < OBJECT_AT, (finger, target)  # held where it touched, not at its limit
