"""The shake trajectory: amplitude, speeds, order of axes, continuity."""

import numpy as np

from drivers.base import ARM_JOINTS
from trees.numerics.shake import OscillationPlan, shake_trajectory


def _shake(dt: float = 0.01):
    start = np.array([0.1, -0.5, 0, 1.3, 0, 0.6, 3.3])
    plans = [OscillationPlan("right_j0", 2), OscillationPlan("right_j5", 2)]
    return start, shake_trajectory(start, plans, np.radians(10), 0.10, 0.13, dt)


def test_amplitude_and_peak_speed() -> None:
    start, traj = _shake()
    offset = traj.positions - start
    j0, j5 = ARM_JOINTS.index("right_j0"), ARM_JOINTS.index("right_j5")
    assert np.isclose(np.abs(offset[:, j0]).max(), np.radians(10), atol=1e-4)
    speed = np.abs(np.diff(traj.positions, axis=0)) / traj.dt_s
    assert np.isclose(speed[:, j0].max(), 0.13, atol=2e-3)
    assert speed[:5, j0].max() < 0.105  # starts at 0.10 rad/s
    assert speed[-5:, j5].max() < 0.105  # and slows back down
    untouched = [i for i in range(7) if i not in (j0, j5)]
    assert np.all(offset[:, untouched] == 0)


def test_horizontal_then_vertical_and_back_to_start() -> None:
    start, traj = _shake()
    j0, j5 = ARM_JOINTS.index("right_j0"), ARM_JOINTS.index("right_j5")
    moving0 = np.nonzero(np.abs(traj.positions[:, j0] - start[j0]) > 1e-6)[0]
    moving5 = np.nonzero(np.abs(traj.positions[:, j5] - start[j5]) > 1e-6)[0]
    assert moving0.max() < moving5.min()
    np.testing.assert_allclose(traj.positions[-1], start, atol=1e-9)
    period = 2 * np.pi * np.radians(10)  # one sine oscillation at 1 rad/s peak speed
    assert 4 * period / 0.13 < traj.duration_s < 4 * period / 0.10
