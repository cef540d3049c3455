"""The sim arm's shortcuts for the world's stepping loop give what the general calls give:
``position_at(t)`` is ``state_at(t)[0]`` (within tests/tolerance.py's tolerance) in every motion state, and ``follow``'s
all-rows-at-once check rejects the first bad row with ``_checked``'s error."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.base import JointTrajectory
from drivers.errors import DriverError
from drivers.sim.arm import SimArm
from tests.tolerance import assert_close

_LIMITS = np.tile([-3.0, 3.0], (7, 1))


def _arm() -> tuple[SimArm, list[float]]:
    now = [0.0]
    return SimArm(np.linspace(-0.5, 0.5, 7), _LIMITS, np.full(7, 1.5), lambda: now[0]), now


def _same_at(arm: SimArm, times: np.ndarray) -> int:
    for t in times.tolist():
        assert_close(arm.position_at(t), arm.state_at(t)[0])
        if arm.holding():
            assert_close(arm.held_pose(), arm.position_at(t))
    return len(times)


def test_position_at_equals_state_at_in_every_motion_state() -> None:
    arm, now = _arm()
    assert arm.holding()  # idle: _same_at checks held_pose too
    checked = _same_at(arm, np.linspace(-1.0, 2.0, 31))  # idle
    arm.move_to(np.linspace(0.4, -0.3, 7), 0.5)  # a min-jerk move, before, during and after it
    checked += _same_at(arm, np.linspace(-0.5, 3.0, 351))
    now[0] = 1.0
    arm.stop()  # stopped part way: done, holding where it was
    assert arm.holding()
    checked += _same_at(arm, np.linspace(0.5, 2.0, 31))
    rows = np.linspace(-0.2, 0.2, 7) + 0.05 * np.sin(np.linspace(0, 6, 120))[:, None]
    arm.follow(JointTrajectory(rows, 0.01))  # a trajectory, between its samples and past its end
    checked += _same_at(arm, 1.0 + np.linspace(-0.1, 1.5, 577))
    assert checked > 900
    p = arm.position_at(1.0 + 0.0137)
    assert not np.array_equal(p, arm.position_at(1.0 + 0.02))  # it does move


def test_follow_rejects_the_first_bad_row_with_the_pose_check_error() -> None:
    arm, _ = _arm()
    rows = np.zeros((50, 7))
    rows[30, 4] = 3.5
    rows[40, 2] = -3.2
    with pytest.raises(DriverError, match=r"right_j4 = 3\.5000"):
        arm.follow(JointTrajectory(rows, 0.01))
    rows[30, 4] = np.nan
    with pytest.raises(DriverError, match="7 finite joint angles"):
        arm.follow(JointTrajectory(rows, 0.01))
    rows[30, 4] = 0.0
    with pytest.raises(DriverError, match="right_j2"):
        arm.follow(JointTrajectory(rows, 0.01))
    rows[40, 2] = 0.0
    arm.follow(JointTrajectory(rows, 0.01))  # all within the limits
