"""Contact-event ticks: the pacer wakes early on a contact change and re-phases its schedule.

The pacer's schedule is checked on a fake clock (its wait injected); the real wake, across threads,
only for causality: a woken advance returns long before the period's deadline would have come.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from app.contact_wake import ContactWake, contact_wake, task_contact_wake
from app.task_loader import load_task
from drivers.base import FINGERS, FingertipFrame, Rig
from drivers.clock import ManualClock, WallClock
from drivers.hardware.config import HardwareSpec
from drivers.hardware.rig import TickPacer
from tests.fake_fingertip import HearingFingertip
from trees.numerics.detector import ContactDetector

PERIOD_S = 0.01
FULL_SCALE = 4095.0


class FakeWait:
    """The pacer's wait on a ManualClock: woken at the first of ``wakes_at`` inside the timeout."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock
        self.wakes_at: list[float] = []
        self.timeouts: list[float] = []

    def __call__(self, timeout_s: float) -> bool:
        self.timeouts.append(round(timeout_s, 9))
        deadline = self.clock.now() + timeout_s
        due = [t for t in self.wakes_at if t <= deadline]
        if due:
            self.wakes_at.remove(due[0])
            self.clock.set(max(due[0], self.clock.now()))
            return True
        self.clock.set(deadline)
        return False


def test_a_wake_runs_the_tick_before_its_deadline_and_restarts_the_schedule_there() -> None:
    clock = ManualClock()
    wait = FakeWait(clock)
    pace = TickPacer(clock, PERIOD_S, wait)
    pace(PERIOD_S)  # first tick at 0
    clock.advance(0.001)  # the tick took 1 ms
    wait.wakes_at.append(0.004)  # a frame changes a contact at 4 ms
    pace(PERIOD_S)
    assert clock.now() == pytest.approx(0.004)  # ran at the wake, before the 10 ms deadline
    assert pace.woken_ticks == 1
    clock.advance(0.001)
    pace(PERIOD_S)  # no wake: one period after the woken tick, not on the old 20 ms grid
    assert clock.now() == pytest.approx(0.014)
    assert wait.timeouts[-1] == pytest.approx(0.009)
    clock.advance(0.002)
    pace(PERIOD_S)
    assert clock.now() == pytest.approx(0.024) and pace.woken_ticks == 1 and pace.overruns == 0


def test_ticks_stay_a_period_apart_apart_from_the_re_phase() -> None:
    """Over a second with two contact changes the pacer ticks as often as without them, give or take one each."""
    def ticks_in_one_second(wakes: list[float]) -> int:
        clock = ManualClock()
        wait = FakeWait(clock)
        wait.wakes_at.extend(wakes)
        pace = TickPacer(clock, PERIOD_S, wait)
        n = 0
        while clock.now() < 1.0:
            pace(PERIOD_S)
            n += 1
        return n

    plain = ticks_in_one_second([])
    woken = ticks_in_one_second([0.2035, 0.6071])
    assert plain == 100 or plain == 101
    assert plain <= woken <= plain + 2


def test_the_real_wake_ends_the_wait_from_another_thread() -> None:
    clock = WallClock()
    long_period = 30.0  # far longer than any stall of a busy machine: returning at all is the wake's doing
    pace = TickPacer(clock, long_period)
    pace(long_period)  # the first tick is now; the next is due in 30 s
    returned = threading.Event()
    ticker = threading.Thread(target=lambda: (pace(long_period), returned.set()), daemon=True)
    ticker.start()
    pace.wake()
    assert returned.wait(10.0), "the woken tick did not run"
    assert clock.now() < long_period and pace.woken_ticks == 1


def test_a_wake_during_a_tick_makes_the_next_advance_return_at_once() -> None:
    clock = WallClock()
    pace = TickPacer(clock, 30.0)
    pace(30.0)
    pace.wake()  # a frame came while the tree was ticking
    pace(30.0)  # returns at once (waiting out 30 s would time the test out)
    assert pace.woken_ticks == 1 and clock.now() < 30.0


def _frame(finger: str, pressed_cells: int, at_s: float, counts: float = 0.5 * FULL_SCALE) -> FingertipFrame:
    values = np.zeros(32, dtype=np.uint16)
    values[:pressed_cells] = counts
    return FingertipFrame(finger, "wts_ft", values, at_s, at_s)


def _detector() -> ContactDetector:
    return ContactDetector("wts_ft", zeta=0.3, psi=3, channels=["cells"], full_scale_counts=FULL_SCALE)


def test_the_watch_wakes_on_each_change_of_a_fingers_contact_by_the_tasks_rule() -> None:
    wakes: list[str] = []
    watch = ContactWake(_detector(), lambda: wakes.append("wake"), PERIOD_S)
    watch.on_frame(_frame("index", 2, 0.000))  # two cells over zeta: psi is 3, no contact
    watch.on_frame(_frame("index", 3, 0.001, counts=0.29 * FULL_SCALE))  # three cells, under zeta
    assert wakes == []
    watch.on_frame(_frame("index", 3, 0.002))  # contact made
    assert wakes == ["wake"]
    watch.on_frame(_frame("index", 5, 0.003))  # still in contact: nothing changes
    watch.on_frame(_frame("thumb", 0, 0.003))  # another finger, no contact
    assert wakes == ["wake"]
    watch.on_frame(_frame("thumb", 4, 0.004))  # the thumb's own contact wakes at once
    assert len(wakes) == 2
    watch.on_frame(_frame("index", 0, 0.050))  # contact lost: a change too
    assert len(wakes) == 3 and watch.wakes == 3


def test_a_flickering_finger_wakes_at_most_once_a_period() -> None:
    wakes: list[float] = []
    watch = ContactWake(_detector(), lambda: wakes.append(1.0), PERIOD_S)
    for i in range(40):  # 400 frames/s flipping in and out of contact for 0.1 s
        watch.on_frame(_frame("ring", 4 if i % 2 == 0 else 0, i * 0.0025))
    assert 1 <= len(wakes) <= 11  # at most one a 10 ms period, never one a frame (40)


def _rig(wake) -> Rig:  # noqa: ANN001
    return Rig(backend="hardware", clock=WallClock(), fingertips={f: HearingFingertip(f) for f in FINGERS},
               hand=None, arm=None, wake_fn=wake)  # type: ignore[arg-type]


def test_the_watch_listens_to_the_rigs_fingertips_while_the_run_lasts() -> None:
    wakes: list[int] = []
    rig = _rig(lambda: wakes.append(1))
    with contact_wake(rig, _detector(), PERIOD_S) as watch:
        assert watch is not None
        rig.fingertips["thumb"].receive(_frame("thumb", 4, 0.0))
        assert wakes == [1]
    rig.fingertips["index"].receive(_frame("index", 4, 0.1))  # after the run: nobody listens
    assert wakes == [1]


def test_a_rig_that_cannot_be_woken_gets_no_watch() -> None:
    document = load_task(Path(__file__).resolve().parents[1] / "tasks" / "can_850g.yaml").document
    rig = _rig(None)
    with task_contact_wake(rig, document, PERIOD_S) as watch:
        assert watch is None
    assert all(tip._listener is None for tip in rig.fingertips.values())  # noqa: SLF001


def test_a_listener_that_raises_is_dropped_and_the_driver_goes_on(caplog: pytest.LogCaptureFixture) -> None:
    tip = HearingFingertip("ring")
    calls: list[int] = []

    def broken(frame: FingertipFrame) -> None:
        calls.append(1)
        raise RuntimeError("boom")

    tip.listen(broken)
    tip.receive(_frame("ring", 4, 0.0))
    tip.receive(_frame("ring", 4, 0.1))
    assert calls == [1]
    assert "frame listener of fingertip ring raised" in caplog.text


def test_the_hardware_config_turns_the_wake_on_by_default_and_refuses_a_bad_value() -> None:
    assert HardwareSpec.model_validate({}).tick.wake_on_contact is True
    assert HardwareSpec.model_validate({"tick": {"wake_on_contact": False}}).tick.wake_on_contact is False
    with pytest.raises(ValidationError, match="tick.wake_on_contact"):
        HardwareSpec.model_validate({"tick": {"wake_on_contact": "sometimes"}})
    with pytest.raises(ValidationError, match="tick.wake_on_frame"):
        HardwareSpec.model_validate({"tick": {"wake_on_frame": True}})


def test_the_watch_runs_the_tasks_filtered_rule_and_agrees_with_the_trees_detector() -> None:
    """The BioTac SP of can_850g: eq. 1's filter, frame by frame in the watch and in batches in the tree."""
    from drivers.fingertips.biotac_sp import BIOTAC_SP
    from trees.builder import detector_for

    document = load_task(Path(__file__).resolve().parents[1] / "tasks" / "can_850g.yaml").document
    assert document.task.fingertip == "biotac_sp"
    wakes: list[float] = []
    watch = ContactWake(detector_for(document), lambda: wakes.append(1.0), PERIOD_S)
    tree = detector_for(document)
    pressed = [False] * 60 + [True] * 60 + [False] * 60  # rest, a press held, released; 81.5 frames/s
    frames = [FingertipFrame("index", "biotac_sp", BIOTAC_SP.stub_frame(p), i / 81.5, i / 81.5)
              for i, p in enumerate(pressed)]
    states: list[tuple[bool, bool]] = []
    for start in range(0, len(frames), 2):  # the tree sees two frames a tick
        batch = frames[start:start + 2]
        for frame in batch:
            watch.on_frame(frame)
        tree_contact = bool(tree.update({"index": batch})[1])
        states.append((watch._contact[1], tree_contact))  # noqa: SLF001
    assert [w for w, _ in states] == [t for _, t in states]  # the same contact, tick by tick
    assert len(wakes) == 2  # made once (held: the reference is frozen), lost once
