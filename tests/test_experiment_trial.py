"""A perturbation trial ends after the shake (RunOptions.end_after_phase), judged on what happened."""

from __future__ import annotations

from app.runner import Outcome, RunOptions, run_task
from app.task_loader import load_task
from drivers.stub import StubEvent, StubWorld, open_stub_rig
from tests.conftest import TASKS

SHORT_SHAKE = {"task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


def run(world: StubWorld, **options):
    loaded = load_task(TASKS / "can_850g.yaml", overrides=SHORT_SHAKE)
    return run_task(loaded, rig=open_stub_rig(world), options=RunOptions(**options))


def test_the_run_ends_when_the_shake_is_over_and_is_judged_held() -> None:
    full = run(StubWorld())
    world = StubWorld()
    short = run(world, end_after_phase="shake")
    assert full.outcome is Outcome.HELD and short.outcome is Outcome.HELD
    names = [p["name"] for p in short.phases]
    assert names[-2:] == ["shake", "drop_off"] and "release" not in names
    assert short.sim_time_s < full.sim_time_s
    assert world.arm.stops >= 1  # the carry to drop-off was cancelled
    assert short.reason is None


def test_a_drop_during_the_run_is_still_a_drop() -> None:
    result = run(StubWorld(events=[StubEvent(300, "drop")]), end_after_phase="shake")
    assert result.outcome is Outcome.DROPPED
    assert result.phases[-1]["name"] == "safe_stop"
