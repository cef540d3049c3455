"""Arm leaves: a joint move to a named pose, and the shake."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from py_trees.common import Status

from drivers.base import Arm, JointTrajectory, MotionState
from trees.leaves.device_action import DeviceAction


class _ArmMotion(DeviceAction):
    arm: Arm

    def on_poll(self) -> Status:
        state = self.arm.motion_state()
        if state is MotionState.DONE:
            return Status.SUCCESS
        if state is MotionState.FAILED:
            self.state.fail(f"{self.name}: {self.arm.fault() or 'arm motion failed'}")
            return Status.FAILURE
        return Status.RUNNING

    def on_cancel(self) -> None:
        self.arm.stop()


class MoveArm(_ArmMotion):
    """Joint move to a pose (rad) at ``speed_fraction`` of the joints' max speeds.

    ``pose`` is called when the move starts: with ``pre_grasp: auto`` the
    pick-up pose depends on what the camera saw.
    """

    def __init__(
        self, name: str, *, arm: Arm, pose: Callable[[], np.ndarray], speed_fraction: float, **kw: Any
    ) -> None:
        super().__init__(name, **kw)
        self.arm, self.pose, self.speed_fraction = arm, pose, speed_fraction

    def on_start(self) -> None:
        self.arm.move_to(np.asarray(self.pose(), dtype=np.float64), self.speed_fraction)


class FollowTrajectory(_ArmMotion):
    """Stream a joint trajectory planned from where the arm is when it starts (the shake)."""

    def __init__(
        self, name: str, *, arm: Arm, plan: Callable[[np.ndarray], JointTrajectory], **kw: Any
    ) -> None:
        super().__init__(name, **kw)
        self.arm, self.plan = arm, plan

    def on_start(self) -> None:
        self.arm.follow(self.plan(self.arm.joint_positions()))
