"""A small scripted grasp on the sim rig, doing what the tree's grasp leaves do.

Per 10 ms tick: advance the rig, poll the fingertips, detect contact with the
task's detector, step the proportional closing rule (Kp1 while closing,
Kp2 afterwards) and command the hand. The arm starts at ``pick_up`` with the
hand pre-shaped, so a test spends its simulated seconds on the grasp itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.runner import rig_spec
from app.task_loader import load_task
from drivers.base import FINGERS, GroundTruth, JointTrajectory, MotionState, Rig
from drivers.sim.rig import SimWorld, open_world
from trees.builder import detector_for
from trees.numerics.controller import control_step, initial_command

REPO = Path(__file__).resolve().parent.parent
TICK_S = 0.01


@dataclass
class GraspRun:
    rig: Rig
    world: SimWorld
    closed: bool
    truth: GroundTruth
    lifted_m: float
    """How far the object rose above where it stood (m)."""
    contacts: np.ndarray


def open_at_pick_up(task: str = "can_850g", overrides: dict[str, Any] | None = None
                    ) -> tuple[Rig, SimWorld, Any]:
    loaded = load_task(REPO / "tasks" / f"{task}.yaml", overrides)
    doc = loaded.document
    pre = np.asarray(doc.pre_grasps[doc.task.pre_grasp if doc.task.pre_grasp != "auto" else "large_diameter"]
                     .pre_shape, float)
    rig, world = open_world(rig_spec(loaded), arm_start="pick_up", hand_start=pre)
    return rig, world, doc


def scripted_grasp(task: str = "can_850g", overrides: dict[str, Any] | None = None, *, close_s: float = 5.0,
                   lift: bool = True, shake_s: float = 3.0) -> GraspRun:
    rig, world, doc = open_at_pick_up(task, overrides)
    grasp = doc.pre_grasps["large_diameter"]
    s_min, s_max = np.asarray(grasp.s_min, float), np.asarray(grasp.s_max, float)
    detector = detector_for(doc)
    cmd = initial_command(np.asarray(grasp.pre_shape, float))
    contact = np.zeros(3, dtype=bool)

    def tick(kp: float) -> None:
        nonlocal cmd, contact
        rig.advance(TICK_S)
        contact = detector.update({f: rig.fingertips[f].poll() for f in FINGERS})
        cmd = control_step(cmd, rig.hand.positions(), contact, np.full(6, kp), s_min, s_max)
        rig.hand.set_targets(cmd.targets)

    t = 0.0
    while t < close_s and not cmd.complete:
        tick(doc.task.gains.kp1)
        t += TICK_S
    closed = bool(cmd.complete and not cmd.min_detector.any())
    assert rig.tracker is not None
    rig.tracker.mark_grasp_closed()
    z0 = world.object_pos()[2]
    if lift:
        rig.arm.move_to(np.asarray(doc.robot.poses["lift"], float), doc.robot.arm.speed_fraction)
        while rig.arm.motion_state() is MotionState.MOVING:
            tick(doc.task.gains.kp2)
        if shake_s > 0:
            start = rig.arm.joint_positions()
            n = int(shake_s / TICK_S) + 1
            rows = np.tile(start, (n, 1))
            # One yaw oscillation of ±3° that starts and ends at rest, peak ≈ 0.13 rad/s at 3 s
            # (the study's shake speed), about the base joint like the study's horizontal shake.
            phase = 2 * np.pi * np.arange(n) * TICK_S / shake_s
            rows[:, 0] += np.deg2rad(3.0) * np.sin(phase) * np.sin(phase / 2) ** 2
            rig.arm.follow(JointTrajectory(rows, TICK_S))
            while rig.arm.motion_state() is MotionState.MOVING:
                tick(doc.task.gains.kp2)
        for _ in range(20):
            tick(doc.task.gains.kp2)
    truth = rig.tracker.read()
    return GraspRun(rig, world, closed, truth, float(world.object_pos()[2] - z0), contact)
