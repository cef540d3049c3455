"""One pull of the slip test in the simulated world: it starts where the task's lift left the object,
and the tree (its grasp guard) keeps running through it."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("mujoco")

from app.experiments.slip import SlipConfig, trial_list  # noqa: E402
from app.experiments.slip_sim import run_trial  # noqa: E402

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.mark.parametrize("task", ["hold_30s.yaml"])  # the study task: tests/test_experiment_sim.py
def test_a_light_pull_on_a_lifted_object_is_measured_at_every_level(task: str) -> None:
    config = SlipConfig(task=TASKS / task, reps=1, fingertips=("biotac_sp",), forces_n=(0.0, 0.5), hold_s=0.2)
    record = run_trial(trial_list(config)[0])
    assert record.outcome == "ok", record.reason
    assert record.extra["forces_n"] == [0.0, 0.5]
    slips = record.extra["slip_mm"]
    assert all(s is not None and 0.0 <= s < 5.0 for s in slips), slips  # half a newton does not pull it out
    assert record.extra["dropped_at_n"] is None


def test_a_pull_during_a_step_that_moves_the_arm_is_not_measured() -> None:
    config = SlipConfig(task=TASKS / "pick_and_place.yaml", reps=1, fingertips=("biotac_sp",), forces_n=(0.0,))
    record = run_trial(trial_list(config)[0])
    assert record.outcome == "aborted" and "'move'" in record.reason and record.extra["forces_n"] == []
