"""Every study task on the simulated robot, through the real tree and runner."""

from __future__ import annotations

import numpy as np
import pytest

from app.runner import Outcome, RunOptions, rig_spec, run_task
from app.task_loader import load_task
from drivers.registry import open_rig
from drivers.sim.rig import open_world
from tests.conftest import TASKS
from trees.numerics.shape_classifier import classify_shape
from trees.state import GraspState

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


def _outcomes(task: str, fingertip: str, mass_g: float | None, seeds: range) -> list[str]:
    """Per seed, the perturbation test's trial (grasp, lift, the full shake): 'held' or why not.
    ``mass_g`` None: the object empty."""
    if mass_g is None:
        mass_g = load_task(TASKS / f"{task}.yaml").document.object.empty_mass_g
    out = []
    for seed in seeds:
        overrides = {"task.fingertip": fingertip, "task.seed": seed, "task.mass_g": mass_g}
        result = run_task(load_task(TASKS / f"{task}.yaml", overrides=overrides),
                          options=RunOptions(end_after_phase="shake"))
        out.append("held" if result.outcome is Outcome.HELD else f"{result.outcome.value}: {result.reason}")
    return out


_WTS_BOX = pytest.mark.xfail(strict=True, reason=(
    "issue 12: the index's and ring's WTS-FT pads meet the cube box's tapered faces at a corner and light "
    "one cell (psi 3), so they close on at stall, back-drive the thumb open and push the box across the "
    "table; seed 1 holds only on the thumb's joint stop; docs/calibration.md, ninth step"))


@pytest.mark.parametrize(("name", "fingertip"), [
    pytest.param(n, tip, marks=_WTS_BOX) if (n, tip) == ("cube_box", "wts_ft") else (n, tip)
    for n in STUDY_TASKS for tip in ("biotac_sp", "wts_ft")])
def test_each_fingertip_grasps_lifts_and_shakes_each_empty_study_object(name: str, fingertip: str) -> None:
    """The study grasped, lifted and shook every object with both fingertips, empty and heavier."""
    assert _outcomes(name, fingertip, None, range(1, 4)) == ["held"] * 3


def test_the_biotac_sp_holds_the_850_g_can() -> None:
    """The study's can result for the BioTac SP: 850 g held (in every seed here)."""
    assert _outcomes("can_850g", "biotac_sp", 850, range(1, 4)) == ["held"] * 3


def test_the_wts_ft_cannot_hold_the_850_g_can() -> None:
    """The study's WTS-FT let the can go from 300 g."""
    assert "held" not in _outcomes("can_850g", "wts_ft", 850, range(1, 4))


def test_the_hand_backs_off_and_goes_home_without_touching_the_object_it_set_down() -> None:
    """After the release the object stays where it was set down: the retreat and the move home
    keep the open hand clear of it (the move home used to sweep a finger into the can)."""
    loaded = load_task(TASKS / "can_850g.yaml", overrides={**SHORT_SHAKE, "task.mass_g": 300})
    rig, world = open_world(rig_spec(loaded))
    set_down: list[np.ndarray] = []

    class AtHome:
        def on_start(self, *args: object) -> None: ...
        def on_finish(self, *args: object) -> None: ...

        def on_tick(self, now: float, state: GraspState) -> None:
            if state.phase == "home" and not set_down:
                set_down.append(world.object_pos())

    try:
        result = run_task(loaded, rig=rig, observers=[AtHome()])
        assert result.outcome is Outcome.HELD
        assert [p["name"] for p in result.phases][-1] == "home"
        assert np.linalg.norm(world.object_pos() - set_down[0]) < 1e-3
    finally:
        rig.close()
