"""The shake profile as a joint-space trajectory.

Each oscillation moves one arm joint as ``A·sin(φ)``; the phase advances at
``dφ/dt = v/A`` so that the joint's peak speed is ``v``. ``v`` ramps from
the start speed to the peak over the first quarter oscillation, holds, and
ramps back down over the last quarter. Oscillations follow one another
(horizontal, then vertical, as listed), each passing through zero, so the
trajectory is continuous and ends where it began.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.base import ARM_JOINTS, JointTrajectory


@dataclass(frozen=True, slots=True)
class OscillationPlan:
    joint: str
    count: int


def shake_trajectory(
    start: np.ndarray,
    oscillations: list[OscillationPlan],
    amplitude_rad: float,
    speed_start_rad_s: float,
    speed_peak_rad_s: float,
    dt_s: float,
) -> JointTrajectory:
    """Sample the shake every ``dt_s`` from the arm pose ``start`` (rad, 7)."""
    total_phase = 2 * np.pi * sum(o.count for o in oscillations)
    ramp_phase = np.pi / 2
    phases: list[float] = [0.0]
    phi = 0.0
    while phi < total_phase:
        edge = min(phi, total_phase - phi) / ramp_phase
        speed = speed_start_rad_s + (speed_peak_rad_s - speed_start_rad_s) * min(1.0, edge)
        phi = min(total_phase, phi + speed / amplitude_rad * dt_s)
        phases.append(phi)
    phase = np.asarray(phases)
    rows = np.tile(np.asarray(start, dtype=np.float64), (len(phase), 1))
    begin = 0.0
    for osc in oscillations:
        end = begin + 2 * np.pi * osc.count
        mask = (phase >= begin) & (phase <= end)
        rows[mask, ARM_JOINTS.index(osc.joint)] += amplitude_rad * np.sin(phase[mask] - begin)
        begin = end
    return JointTrajectory(positions=rows, dt_s=dt_s)
