"""The simulated Sawyer arm: joint-space motions prescribed to the kinematic chain.

``move_to`` plans a synchronised minimum-jerk move: every joint starts and
ends together and the duration is the shortest for which no joint exceeds
``speed_fraction`` × its maximum speed (min-jerk peaks at 1.875 × the mean
speed). ``follow`` streams a sampled trajectory, linearly interpolated.
The world asks ``state_at(t)`` for the joint angles and velocities at each
control event and writes them into the chain (see ``drivers.sim.world``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from drivers.base import Arm, JointTrajectory, MotionState
from drivers.errors import DriverError

_MIN_JERK_PEAK = 1.875


class SimArm(Arm):
    """Seven joints (rad) following plans on the simulation clock."""

    def __init__(self, start: np.ndarray, limits: np.ndarray, max_speed: np.ndarray, time: Callable[[], float]) -> None:
        self._limits = np.asarray(limits, dtype=float)
        self._vmax = np.asarray(max_speed, dtype=float)
        self._time = time
        self._q = np.asarray(start, dtype=float).copy()
        self._state = MotionState.IDLE
        self._t0 = 0.0
        self._duration = 0.0
        self._from = self._q.copy()
        self._to = self._q.copy()
        self._delta = self._to - self._from
        self._traj: JointTrajectory | None = None

    # --- Arm interface --------------------------------------------------
    def move_to(self, positions: np.ndarray, speed_fraction: float) -> None:
        goal = self._checked(positions)
        if not 0.0 < speed_fraction <= 1.0:
            raise DriverError(f"sim arm: speed_fraction must be in (0, 1], got {speed_fraction}")
        now = self._time()
        start = self.state_at(now)[0]
        per_joint = np.abs(goal - start) / (speed_fraction * self._vmax)
        self._from, self._to = start, goal
        self._delta = goal - start  # the move's span, kept: position_at needs it at every step
        self._duration = float(_MIN_JERK_PEAK * per_joint.max())
        self._t0 = now
        self._traj = None
        self._state = MotionState.MOVING

    def follow(self, trajectory: JointTrajectory) -> None:
        rows = np.asarray(trajectory.positions, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != 7 or len(rows) < 1 or trajectory.dt_s <= 0:
            raise DriverError("sim arm: a trajectory needs (n, 7) positions and dt_s > 0")
        # Every row within the limits (checked at once; the first bad row raises _checked's error).
        lo, hi = self._limits[:, 0], self._limits[:, 1]
        bad = ~np.isfinite(rows).all(axis=1) | ((rows < lo) | (rows > hi)).any(axis=1)
        if bad.any():
            self._checked(rows[int(np.flatnonzero(bad)[0])])
        now = self._time()
        self._traj = JointTrajectory(rows.copy(), float(trajectory.dt_s))
        self._t0 = now
        self._duration = self._traj.duration_s
        self._state = MotionState.MOVING

    def motion_state(self) -> MotionState:
        if self._state is MotionState.MOVING and self._time() >= self._t0 + self._duration:
            self._q = self.state_at(self._time())[0]
            self._state = MotionState.DONE
        return self._state

    def joint_positions(self) -> np.ndarray:
        return self.position_at(self._time())  # state_at's angles, without its velocities

    def stop(self) -> None:
        now = self._time()
        self._q = self.state_at(now)[0]
        self._from = self._to = self._q.copy()
        self._delta = self._to - self._from
        self._traj = None
        self._duration = 0.0
        self._t0 = now
        if self._state is MotionState.MOVING:
            self._state = MotionState.DONE

    # --- simulation side ------------------------------------------------
    def position_at(self, t: float) -> np.ndarray:
        """``state_at(t)[0]`` without the velocities (the world writes the arm at every event)."""
        if self._traj is not None:
            rows, dt = self._traj.positions, self._traj.dt_s
            s = (t - self._t0) / dt
            if s >= len(rows) - 1:
                return rows[-1].copy()
            i = int(max(s, 0.0))
            f = max(s, 0.0) - i
            return rows[i] + f * (rows[i + 1] - rows[i])
        if self._state is not MotionState.MOVING or self._duration <= 0.0:
            return self._to.copy() if self._state is not MotionState.IDLE else self._q.copy()
        tau = min(max((t - self._t0) / self._duration, 0.0), 1.0)
        shape = tau**3 * (10 - 15 * tau + 6 * tau**2)
        return self._from + shape * self._delta

    def holding(self) -> bool:
        """Whether the arm holds one pose whatever the time (no trajectory, no move under way):
        then ``position_at`` returns the same joint angles for every ``t``."""
        return self._traj is None and (self._state is not MotionState.MOVING or self._duration <= 0.0)

    def held_pose(self) -> np.ndarray:
        """The pose of an arm that is ``holding()``: ``position_at``'s value at every ``t``, not a copy
        (the world writes it into the chain at every physics event; it must not be changed)."""
        return self._to if self._state is not MotionState.IDLE else self._q

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned joint angles (rad) and velocities (rad/s) at time ``t``."""
        if self._traj is not None:
            rows, dt = self._traj.positions, self._traj.dt_s
            s = (t - self._t0) / dt
            if s >= len(rows) - 1:
                return rows[-1].copy(), np.zeros(7)
            i = int(max(s, 0.0))
            f = max(s, 0.0) - i
            return rows[i] + f * (rows[i + 1] - rows[i]), (rows[i + 1] - rows[i]) / dt
        if self._state is not MotionState.MOVING or self._duration <= 0.0:
            return self._to.copy() if self._state is not MotionState.IDLE else self._q.copy(), np.zeros(7)
        tau = min(max((t - self._t0) / self._duration, 0.0), 1.0)
        shape = tau**3 * (10 - 15 * tau + 6 * tau**2)
        rate = 30 * tau**2 * (1 - tau) ** 2 / self._duration
        delta = self._to - self._from
        return self._from + shape * delta, rate * delta

    def _checked(self, positions: np.ndarray) -> np.ndarray:
        q = np.asarray(positions, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise DriverError(f"sim arm: a pose is 7 finite joint angles, got {q!r}")
        bad = np.flatnonzero((q < self._limits[:, 0]) | (q > self._limits[:, 1]))
        if bad.size:
            j = int(bad[0])
            raise DriverError(f"sim arm: right_j{j} = {q[j]:.4f} rad is outside its limits "
                              f"{self._limits[j].tolist()}")
        return q.copy()
