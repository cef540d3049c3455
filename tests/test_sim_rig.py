"""The sim rig: opens, steps, streams frames at device rates, moves the arm within its limits."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sim_scripted import REPO, open_at_pick_up

from app.runner import rig_spec
from app.task_loader import load_task
from drivers.base import (
    ARM_JOINTS,
    BIOTAC_FRAME_RATE_HZ,
    FINGERS,
    JointTrajectory,
    MotionState,
)
from drivers.errors import DriverError
from drivers.registry import RigSpec, open_rig
from drivers.sim import poses, sawyer, world
from drivers.sim.rig import CAMERA_HEIGHT_M, open_world

CAN = REPO / "tasks" / "can_850g.yaml"


def _spec(fingertip: str = "biotac_sp", seed: int = 1) -> RigSpec:
    return rig_spec(load_task(CAN, {"task.fingertip": fingertip, "task.seed": seed}))


@pytest.mark.parametrize(("kind", "rate_hz", "words"), [("biotac_sp", BIOTAC_FRAME_RATE_HZ, 54),
                                                        ("wts_ft", 400.0, 32)])
def test_frames_arrive_at_the_device_rate_in_the_device_format(kind: str, rate_hz: float, words: int) -> None:
    rig = open_rig(_spec(kind))
    frames: dict[str, list] = {f: [] for f in FINGERS}
    for _ in range(100):
        rig.advance(0.01)
        for f in FINGERS:
            frames[f] += rig.fingertips[f].poll()
    assert rig.clock.now() == pytest.approx(1.0)
    for f in FINGERS:
        # The streams already run when the task starts: the first poll brings older frames.
        assert got_before_start(frames[f])
        got = [fr for fr in frames[f] if fr.device_time_s > 0]
        latency = got[0].receive_time_s - got[0].device_time_s
        assert len(got) == pytest.approx(rate_hz * (1.0 - latency), abs=2)
        times = np.array([fr.device_time_s for fr in got])
        assert np.allclose(np.diff(times), 1.0 / rate_hz, atol=1e-9)
        assert all(fr.values.shape == (words,) and fr.values.dtype == np.uint16 for fr in got)
        assert all(fr.finger == f and fr.kind == kind for fr in got)
        assert all(fr.receive_time_s <= rig.clock.now() + 1e-9 for fr in got)
        assert rig.fingertips[f].last_receive_time() == pytest.approx(got[-1].receive_time_s)
    rig.close()


def got_before_start(frames: list) -> bool:
    return any(fr.device_time_s <= 0 for fr in frames)


def test_the_registry_opens_the_sim_backend_and_refuses_a_task_without_sim_settings() -> None:
    spec = _spec()
    assert open_rig(spec).backend == "sim"
    with pytest.raises(DriverError, match="sim"):
        open_rig(dataclasses.replace(spec, sim=None))


def test_the_seed_decides_placement_and_noise() -> None:
    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        rig, w = open_world(_spec(seed=seed))
        rig.hand.set_targets(np.full(6, 6000.0))
        for _ in range(30):
            rig.advance(0.01)
        return w.object_pos(), np.stack([fr.values for fr in rig.fingertips["index"].poll()])

    a, b, c = run(3), run(3), run(4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.allclose(a[0][:2], c[0][:2], atol=1e-6)
    assert not np.array_equal(a[1], c[1])


def test_a_joint_move_is_synchronised_and_within_the_speed_limit() -> None:
    rig, w = open_world(_spec())
    robot = w.config.robot
    vmax = np.asarray(robot.arm.max_speed_rad_s)
    start = rig.arm.joint_positions()
    goal = np.asarray(robot.poses["pick_up"])
    assert rig.arm.motion_state() is MotionState.IDLE
    rig.arm.move_to(goal, 0.3)
    dt, t, qs = 0.01, 0.0, [start]
    while rig.arm.motion_state() is MotionState.MOVING:
        rig.advance(dt)
        t += dt
        qs.append(w.data.qpos[w.h.arm_qpos].copy())
    speeds = np.abs(np.diff(np.array(qs), axis=0)) / dt
    assert np.all(speeds <= 0.3 * vmax * 1.01)
    assert t >= float(np.max(np.abs(goal - start) / (0.3 * vmax))) - dt
    assert np.allclose(rig.arm.joint_positions(), goal, atol=1e-6)
    assert rig.arm.motion_state() is MotionState.DONE
    # All joints arrive together: halfway in time, every joint is halfway (min-jerk is symmetric).
    mid = np.array(qs)[len(qs) // 2]
    frac = (mid - start) / np.where(np.abs(goal - start) > 1e-6, goal - start, 1.0)
    moving = np.abs(goal - start) > 1e-3
    assert np.allclose(frac[moving], frac[moving][0], atol=0.03)


def test_the_arm_refuses_poses_outside_its_limits_and_stops_on_request() -> None:
    rig, _ = open_world(_spec())
    bad = np.zeros(7)
    bad[1] = 3.0
    with pytest.raises(DriverError, match="right_j1"):
        rig.arm.move_to(bad, 0.5)
    rig.arm.move_to(np.zeros(7), 0.5)
    rig.advance(0.5)
    here = rig.arm.joint_positions()
    rig.arm.stop()
    rig.advance(0.5)
    assert np.allclose(rig.arm.joint_positions(), here, atol=1e-9)
    assert rig.arm.motion_state() is MotionState.DONE


def test_follow_streams_a_trajectory() -> None:
    rig, w = open_world(_spec())
    start = rig.arm.joint_positions()
    rows = np.tile(start, (101, 1))
    rows[:, 0] += np.linspace(0.0, 0.1, 101)
    rig.arm.follow(JointTrajectory(rows, 0.01))
    rig.advance(0.5)
    assert rig.arm.joint_positions()[0] == pytest.approx(start[0] + 0.05, abs=1e-3)
    rig.advance(0.6)
    assert rig.arm.motion_state() is MotionState.DONE
    assert w.data.qpos[w.h.arm_qpos][0] == pytest.approx(start[0] + 0.1, abs=1e-6)


def test_library_poses_are_the_ik_solutions_and_place_the_hand_at_the_grasp_region() -> None:
    doc = load_task(CAN).document
    assert doc.sim is not None
    computed = poses.compute_poses(doc.sim.world, doc.robot.arm)
    targets = poses.grasp_targets(doc.sim.world)
    for name, q in computed.items():
        assert np.allclose(doc.robot.poses[name], q, atol=2e-3), name
        pos, rot = sawyer.forward(doc.robot.poses[name], world.hand_tool())
        assert np.allclose(pos, targets[name], atol=2e-3), name
        assert np.allclose(rot, poses.HAND_ROTATION, atol=5e-3), name
    assert doc.robot.poses["home"] == [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161]
    lift = targets["lift"][2] - targets["pick_up"][2]
    assert lift == pytest.approx(0.15)


def _precision_probe():  # bench/probe_precision_pose.py is a script, not a package module
    import importlib.util
    spec = importlib.util.spec_from_file_location("probe_precision_pose", REPO / "bench" / "probe_precision_pose.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("fingertip", ["biotac_sp", "wts_ft"])
def test_the_precision_pose_brings_the_pads_to_the_cube_box_before_any_link(fingertip: str) -> None:
    """Along the precision disk's closing path, each finger meets the box with its pad at the
    precision pose; 10 mm nearer the palm, the index's link meets it first."""
    probe = _precision_probe()
    loaded = load_task(REPO / "tasks" / "cube_box.yaml", {"task.fingertip": fingertip})
    grasp = loaded.document.pre_grasps["precision_disk"]
    assert grasp.approach_pose == "precision_pick_up"
    rig, w = open_world(rig_spec(loaded), arm_start="pick_up")
    scene = probe.Scene(w)
    pre, s_min = np.asarray(grasp.pre_shape, float), np.asarray(grasp.s_min, float)
    gains = loaded.document.task.gains
    assert gains is not None
    kp = float(gains.kp1)  # the closing rate the tree drives
    scene.place(poses.PRECISION_STANDOFF_H[0], poses.PRECISION_STANDOFF_H[2])
    first = probe.first_touches(scene, pre, s_min, kp)
    assert first is not None and [first[f][0] for f in FINGERS] == ["P", "P", "P"]
    assert max(first[f][1] for f in FINGERS) < 20.0  # degrees between each pad and its face
    scene.place(poses.PRECISION_STANDOFF_H[0], poses.PRECISION_STANDOFF_H[2] - 0.010)
    first = probe.first_touches(scene, pre, s_min, kp)
    assert first is not None and first["index"][0] == "p"
    rig.close()


def test_mujoco_chain_matches_the_kinematics_module() -> None:
    rig, w, _ = open_at_pick_up()
    pos, rot = w.hand_pose()
    q = rig.arm.joint_positions()
    fk_pos, fk_rot = sawyer.forward(q, world.hand_tool())
    assert np.allclose(pos, fk_pos, atol=1e-6) and np.allclose(rot, fk_rot, atol=1e-6)
    assert len(ARM_JOINTS) == len(q)


def test_imu_reports_the_hand_orientation_and_tracker_waits_for_the_grasp() -> None:
    rig, _ = open_world(_spec())
    assert rig.imu is not None and rig.tracker is not None
    sample = rig.imu.read()
    # At home the Sawyer's flange, and so the fingers, point straight down.
    assert sample.pitch_rad == pytest.approx(-np.pi / 2, abs=0.02)
    truth = rig.tracker.read()
    assert truth.slip_mm == 0.0 and not truth.dropped
    rig_p, _, _ = open_at_pick_up()
    assert rig_p.imu is not None
    sample = rig_p.imu.read()
    assert sample.pitch_rad == pytest.approx(0.0, abs=0.02) and sample.yaw_rad == pytest.approx(0.0, abs=0.02)


def test_the_top_camera_sees_the_object_on_the_table() -> None:
    rig = open_rig(_spec())
    assert rig.camera is not None
    image = rig.camera.capture()
    h, w = image.depth_m.shape
    centre = float(np.median(image.depth_m[h // 2 - 3:h // 2 + 3, w // 2 - 3:w // 2 + 3]))
    beside = float(np.median(image.depth_m[h // 2 - 3:h // 2 + 3, 3 * w // 4:3 * w // 4 + 6]))
    # The can's top (259 mm tall) is nearer the camera than the table around it.
    assert centre == pytest.approx(CAMERA_HEIGHT_M - 0.259, abs=0.02)
    assert beside == pytest.approx(CAMERA_HEIGHT_M, abs=0.02)
