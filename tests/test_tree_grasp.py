"""Tree-tick tests: the compiled task against scripted stub drivers."""

from __future__ import annotations

import numpy as np
import pytest

from app.runner import Outcome, RunResult, run_task
from app.task_loader import load_task
from drivers.base import FINGERS
from drivers.stub import StubEvent, StubWorld, open_stub_rig
from tests.conftest import TASKS, top_view_of_a_box

SHORT_SHAKE = {"task.shake.oscillations": [{"axis": "horizontal", "joint": "right_j0", "count": 1}]}


def run(world: StubWorld, fingertip: str = "biotac_sp", **overrides) -> tuple[RunResult, StubWorld]:
    loaded = load_task(TASKS / "can_850g.yaml", overrides={**SHORT_SHAKE, "task.fingertip": fingertip, **overrides})
    world.kind = fingertip
    rig = open_stub_rig(world)
    return run_task(loaded, rig=rig), world


def phase_start(result: RunResult, name: str) -> float:
    return next(p["start_s"] for p in result.phases if p["name"] == name)


@pytest.mark.parametrize("fingertip", ["biotac_sp", "wts_ft"])
def test_grasp_completes_when_all_three_fingers_touch(fingertip) -> None:
    result, world = run(StubWorld(), fingertip)
    assert result.outcome is Outcome.HELD
    assert [p["name"] for p in result.phases] == [
        "idle", "pick_up", "grasp", "lift", "shake", "drop_off", "release", "home"]
    made = {e["finger"]: e["time_s"] for e in result.contact_events if e["made"]}
    assert set(made) == set(FINGERS)
    assert max(made.values()) <= phase_start(result, "lift")
    assert world.arm.stops == 0


def test_finger_at_its_limit_without_contact_sets_min_detector_and_grasp_completes() -> None:
    surface = {"thumb": 6000.0, "index": 6000.0, "ring": None}
    result, world = run(StubWorld(surface=surface))
    assert result.outcome is Outcome.HELD
    assert "ring" not in {e["finger"] for e in result.contact_events}
    # the ring closed all the way to s_min = 4300 before lift began
    lift_tick = round(phase_start(result, "lift") / world.tick_s)
    last_before_lift = max(i for i, t in enumerate(world.hand.command_ticks) if t < lift_tick)
    assert world.hand.commands[last_before_lift][4:].tolist() == [4300.0, 4300.0]


def test_finger_that_loses_contact_is_reclosed_with_kp2_while_the_others_hold() -> None:
    kp2 = 5.0
    world = StubWorld(events=[StubEvent(300, "move_surface", "ring", 200.0)])
    result, world = run(world, **{"task.gains.kp2": kp2})
    assert result.outcome is Outcome.HELD
    ring = [e for e in result.contact_events if e["finger"] == "ring"]
    assert [e["made"] for e in ring][:3] == [True, False, True]
    lost_tick, regained_tick = round(ring[1]["time_s"] / 0.01), round(ring[2]["time_s"] / 0.01)
    ticks = np.array(world.hand.command_ticks)
    during = np.array(world.hand.commands)[(ticks > lost_tick) & (ticks < regained_tick)]
    assert len(during) > 10
    steps = -np.diff(during[:, 4])
    assert np.allclose(steps, kp2)  # the ring closes by Kp2 per tick ...
    assert np.all(during[:, :4] == during[0, :4])  # ... while thumb and index hold


def test_targets_never_leave_the_pre_grasp_limits() -> None:
    world = StubWorld(surface={"thumb": 5000.0, "index": None, "ring": 4500.0},
                      events=[StubEvent(250, "move_surface", "thumb", 400.0)])
    run(world)
    doc = load_task(TASKS / "can_850g.yaml").document
    grasp = doc.pre_grasps["large_diameter"]
    closing = np.array(world.hand.commands)
    closing = closing[np.any(closing != np.asarray(doc.robot.hand.open), axis=1)]
    assert np.all(closing >= np.asarray(grasp.s_min)) and np.all(closing <= np.asarray(grasp.s_max))


def test_losing_the_object_ends_in_safe_stop() -> None:
    result, world = run(StubWorld(events=[StubEvent(300, "drop")]))
    assert result.outcome is Outcome.DROPPED and result.outcome.exit_code == 1
    assert result.phases[-1]["name"] == "safe_stop"
    assert "object lost" in result.reason
    assert world.arm.stops >= 1  # the shake was cancelled


def test_stale_fingertip_stream_ends_in_safe_stop_within_its_timeout() -> None:
    stop_tick = 300
    result, world = run(StubWorld(events=[StubEvent(stop_tick, "stop_stream", "index")]))
    assert result.outcome is Outcome.ABORTED and result.outcome.exit_code == 3
    assert "fingertip index" in result.reason and "stale" in result.reason
    stale_after = load_task(TASKS / "can_850g.yaml").document.fingertip.stale_after_s
    delay = phase_start(result, "safe_stop") - stop_tick * world.tick_s
    assert 0 < delay <= stale_after + 2 * world.tick_s
    assert world.arm.stops >= 1


def test_hand_fault_ends_in_safe_stop_and_holds_the_hand() -> None:
    world = StubWorld(events=[StubEvent(400, "hand_fault", message="error bits: serial timeout")])
    result, world = run(world)
    assert result.outcome is Outcome.ABORTED
    assert result.reason == "hand: error bits: serial timeout - safe stop: arm stopped, hand held"
    assert np.array_equal(world.hand.commands[-1], world.hand.commands[-2])  # held, not opened


def test_nothing_to_grasp_fails_the_grasp() -> None:
    result, world = run(StubWorld(surface={f: None for f in FINGERS}))
    assert result.outcome is Outcome.DROPPED
    assert "without contact" in result.reason
    assert "lift" not in [p["name"] for p in result.phases]


def test_same_script_same_result() -> None:
    a, _ = run(StubWorld(events=[StubEvent(300, "move_surface", "ring", 200.0)]))
    b, _ = run(StubWorld(events=[StubEvent(300, "move_surface", "ring", 200.0)]))
    assert a.contact_events == b.contact_events and a.phases == b.phases


def test_auto_pre_grasp_comes_from_the_camera() -> None:
    from drivers.stub.world import StubCamera

    loaded = load_task(TASKS / "cube_box.yaml", overrides=SHORT_SHAKE)
    assert loaded.document.task.pre_grasp == "auto"
    world = StubWorld()
    result = run_task(loaded, rig=open_stub_rig(world, camera=StubCamera(top_view_of_a_box())))
    assert result.shape_class == "cuboid"
    assert result.pre_grasp == "precision_disk"
    assert result.phases[1]["name"] == "detect"
    assert result.outcome is Outcome.HELD


def test_auto_without_a_camera_is_a_clear_fault() -> None:
    loaded = load_task(TASKS / "cube_box.yaml", overrides=SHORT_SHAKE)
    result = run_task(loaded, rig=open_stub_rig(StubWorld()))
    assert result.outcome is Outcome.ABORTED
    assert "no camera" in result.reason


def test_a_pre_shape_halted_mid_move_holds_the_hand_where_it_is() -> None:
    from py_trees.common import Status

    from trees.leaves.hand import MoveHand
    from trees.state import GraspState

    world = StubWorld()
    rig, state = open_stub_rig(world), GraspState()
    leaf = MoveHand("pre-shape", hand=rig.hand, targets=lambda: np.full(6, 5000.0), clock=rig.clock, state=state,
                    timeout_s=None)
    for _ in range(5):
        rig.advance(world.tick_s)
        leaf.tick_once()
    assert leaf.status is Status.RUNNING
    where = rig.hand.positions()
    assert np.all(where > 5000.0)  # on its way, not there yet
    leaf.stop(Status.INVALID)  # halted (a fault elsewhere, the time limit)
    assert np.array_equal(world.hand.commands[-1], where)
    assert np.array_equal(state.targets, where) and np.array_equal(state.record.hand_positions[-1], where)
    rig.advance(world.tick_s)
    assert np.array_equal(rig.hand.positions(), where)  # it stays


def test_a_camera_that_blocks_captures_on_a_thread_while_the_tree_ticks() -> None:
    import threading
    import time

    from py_trees.common import Status

    from drivers.stub.world import StubCamera
    from trees.leaves.task import DetectObject
    from trees.state import GraspState

    release = threading.Event()

    class SlowCamera(StubCamera):
        capture_blocks = True

        def capture(self):  # noqa: ANN202
            release.wait(30.0)
            return super().capture()

    world = StubWorld()
    rig, state = open_stub_rig(world), GraspState()
    leaf = DetectObject("detect", camera=SlowCamera(top_view_of_a_box()), choose=lambda cls: f"for {cls}",
                        clock=rig.clock, state=state)
    for _ in range(3):  # each tick returns at once while the capture waits
        leaf.tick_once()
        assert leaf.status is Status.RUNNING and not state.record.images
    release.set()
    deadline = time.monotonic() + 30.0
    while leaf.status is Status.RUNNING and time.monotonic() < deadline:
        leaf.tick_once()
    assert leaf.status is Status.SUCCESS
    assert state.shape_class == "cuboid" and state.pre_grasp == "for cuboid" and len(state.record.images) == 1
