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


def _can_held(fingertip: str, mass_g: float, seeds: range) -> list[bool]:
    """Held through grasp, lift and the full shake (the perturbation test's trial), per seed."""
    held = []
    for seed in seeds:
        loaded = load_task(TASKS / "can_850g.yaml",
                           overrides={"task.fingertip": fingertip, "task.mass_g": mass_g, "task.seed": seed})
        held.append(run_task(loaded, options=RunOptions(end_after_phase="shake")).outcome is Outcome.HELD)
    return held


def test_the_biotac_sp_holds_the_850_g_can_the_wts_ft_cannot() -> None:
    """The study's can result (BioTac SP 850 g, WTS-FT 300 g): at 850 g the BioTac SP holds the
    can in every seed and the WTS-FT in none."""
    assert _can_held("biotac_sp", 850, range(1, 4)) == [True, True, True]
    assert _can_held("wts_ft", 850, range(1, 4)) == [False, False, False]
