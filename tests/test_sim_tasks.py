"""Every study task on the simulated robot, through the real tree and runner."""

from __future__ import annotations

import pytest

from app.runner import Outcome, RunOptions, rig_spec, run_task
from app.task_loader import load_task
from drivers.registry import open_rig
from tests.conftest import TASKS
from trees.numerics.shape_classifier import classify_shape

STUDY_TASKS = ["can_850g", "tea_cup", "plastic_cup", "water_bottle", "cube_box"]
SHORT_SHAKE = {"task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1},
                                           {"axis": "vertical", "joint": "right_j5", "count": 1}]}


@pytest.mark.parametrize("name", STUDY_TASKS)
def test_every_study_task_runs_to_an_outcome(name: str) -> None:
    loaded = load_task(TASKS / f"{name}.yaml", overrides=SHORT_SHAKE)
    result = run_task(loaded, options=RunOptions(max_time_s=120))
    assert result.backend == "sim"
    assert result.outcome is not Outcome.ABORTED, result.reason  # the sim has no device to lose
    names = [p["name"] for p in result.phases]
    assert names[:3] == ["idle", "detect" if loaded.document.task.pre_grasp == "auto" else "pick_up",
                         "pick_up" if loaded.document.task.pre_grasp == "auto" else "grasp"]
    assert result.sim_time_s > 10


@pytest.mark.parametrize("name", STUDY_TASKS)
def test_the_top_camera_classifies_each_study_object(name: str) -> None:
    loaded = load_task(TASKS / f"{name}.yaml")
    rig = open_rig(rig_spec(loaded))
    try:
        assert rig.camera is not None
        result = classify_shape(rig.camera.capture())
    finally:
        rig.close()
    assert result.shape_class == loaded.document.object.shape_class.value, result.reason


def _can_held(fingertip: str, seeds: range) -> list[bool]:
    held = []
    for seed in seeds:
        loaded = load_task(TASKS / "can_850g.yaml", overrides={"task.fingertip": fingertip, "task.seed": seed})
        held.append(run_task(loaded).outcome is Outcome.HELD)
    return held


def test_biotac_sp_holds_the_can_at_850_g() -> None:
    """The study's can result, BioTac side: held while shaken (2 of 2 seeds)."""
    assert _can_held("biotac_sp", range(1, 3)) == [True, True]


@pytest.mark.xfail(strict=True, reason="the simulated WTS-FT is too strong under the seated power grasp: it holds "
                   "the 850 g can (study: 300 g); see docs/calibration.md")
def test_wts_ft_does_not_hold_the_can_at_850_g() -> None:
    """The study's can result, WTS-FT side: not held at 850 g (a majority of 3 seeds)."""
    assert sum(_can_held("wts_ft", range(1, 4))) <= 1
