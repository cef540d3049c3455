"""Sawyer arm kinematics: joint frames, forward kinematics and a small numeric IK.

The joint origins are the public Sawyer description's (``right_j0``..``right_j6``
and the ``right_hand`` flange), as URDF ``xyz`` (m) and fixed-axis ``rpy``
(rad); every joint turns about its own z axis. The same numbers build the
MuJoCo chain in ``drivers.sim.world``, so a joint-space pose puts the flange
where it would be on the robot (to the accuracy of that description).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

JOINT_ORIGINS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 0.08), (0.0, 0.0, 0.0)),
    ((0.081, 0.05, 0.237), (-np.pi / 2, np.pi / 2, 0.0)),
    ((0.0, -0.14, 0.1425), (np.pi / 2, 0.0, 0.0)),
    ((0.0, -0.042, 0.26), (-np.pi / 2, 0.0, 0.0)),
    ((0.0, -0.125, -0.1265), (np.pi / 2, 0.0, 0.0)),
    ((0.0, 0.031, 0.275), (-np.pi / 2, 0.0, 0.0)),
    ((0.0, -0.11, 0.1053), (-np.pi / 2, -0.17453, np.pi)),
)
"""(xyz m, rpy rad) of each joint frame in its parent link."""

FLANGE_ORIGIN: tuple[tuple[float, float, float], tuple[float, float, float]] = (
    (0.0, 0.0, 0.0245), (0.0, 0.0, np.pi / 2))
"""The ``right_hand`` flange frame in link 6."""


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) · Ry(pitch) · Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def matrix_quat(rot: np.ndarray) -> np.ndarray:
    """Rotation matrix → unit quaternion (w, x, y, z), MuJoCo's order."""
    import mujoco  # local: keep this module importable for pure-kinematics use

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return quat


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def forward(q: Sequence[float], tool: tuple[np.ndarray, np.ndarray] | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the flange (or of ``tool`` = (offset m, rotation) given in the
    flange frame) in the arm base frame: (position m, 3×3 rotation)."""
    pos = np.zeros(3)
    rot = np.eye(3)
    for (xyz, rpy), angle in zip(JOINT_ORIGINS, q, strict=True):
        pos = pos + rot @ np.asarray(xyz)
        rot = rot @ rpy_matrix(rpy) @ _rot_z(angle)
    xyz, rpy = FLANGE_ORIGIN
    pos = pos + rot @ np.asarray(xyz)
    rot = rot @ rpy_matrix(rpy)
    if tool is not None:
        pos = pos + rot @ tool[0]
        rot = rot @ tool[1]
    return pos, rot


def _rotation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Axis-angle vector (rad) that turns ``current`` into ``target`` (world frame)."""
    delta = target @ current.T
    axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        return np.zeros(3)
    # atan2 keeps small angles exact, where arccos of the trace loses half the digits.
    angle = np.arctan2(norm / 2.0, (np.trace(delta) - 1.0) / 2.0)
    return axis / norm * angle


def inverse(target_pos: np.ndarray, target_rot: np.ndarray, seed: Sequence[float],
            limits: np.ndarray, tool: tuple[np.ndarray, np.ndarray] | None = None,
            iterations: int = 400, tolerance_m: float = 1e-5) -> np.ndarray:
    """Joint angles (rad) placing the tool at the target, by damped least squares
    from ``seed`` with a small pull towards the seed in the null space (so the
    elbow stays where the seed has it). Raises ValueError when it does not converge."""
    q = np.array(seed, dtype=float)
    seed_q = q.copy()
    eps = 1e-6
    for _ in range(iterations):
        pos, rot = forward(q, tool)
        err = np.concatenate([target_pos - pos, _rotation_error(rot, target_rot)])
        if np.linalg.norm(err[:3]) < tolerance_m and np.linalg.norm(err[3:]) < 1e-4:
            return q
        jac = np.zeros((6, 7))
        for j in range(7):
            dq = q.copy()
            dq[j] += eps
            p2, r2 = forward(dq, tool)
            jac[:3, j] = (p2 - pos) / eps
            jac[3:, j] = _rotation_error(rot, r2) / eps
        damping = 1e-4
        jj = jac @ jac.T + damping * np.eye(6)
        step = jac.T @ np.linalg.solve(jj, err)
        norm = np.linalg.norm(step)
        if norm > 0.2:  # keep steps small: the linearisation holds only near q
            step *= 0.2 / norm
        null = np.eye(7) - jac.T @ np.linalg.solve(jj, jac)
        # Pull towards the seed only while far from the target: the damped
        # projection leaks a little into the task space.
        pull = 0.05 if np.linalg.norm(err) > 1e-3 else 0.0
        q = np.clip(q + step + pull * null @ (seed_q - q), limits[:, 0], limits[:, 1])
    raise ValueError(f"IK did not converge for target {np.round(target_pos, 4).tolist()} "
                     f"(residual {np.linalg.norm(err[:3]):.2g} m, {np.linalg.norm(err[3:]):.2g} rad)")
