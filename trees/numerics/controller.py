"""The adaptive grasp: a proportional closing rule per joint.

    P_out = Kp · e(t) + p0

Per joint i of finger k, with the closing direction towards ``s_min``
(smaller Maestro values flex the finger):

- no contact: ``S_out = P_out`` clamped to ``[s_min, s_max]``; reaching
  ``s_min`` without contact sets that finger's min-detector;
- contact: ``S_out = S_a``, the actual position, latched when contact began
  so that feedback noise does not walk the held target about.

The grasp is complete when every finger is in contact or at its limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.base import FINGER_OF_JOINT

_FINGER = np.asarray(FINGER_OF_JOINT)
"""The finger of each of the six joints."""


def min_detector_step(actual: np.ndarray, kp: np.ndarray, min_position: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One closing step as the original code took it.

    If ``actual − Kp ≥ min_position`` then ``actual − Kp``, else
    ``min_position`` with the min-detector set. Returns (new, detector).
    """
    stepped = actual - kp
    hit = stepped < min_position
    return np.where(hit, min_position, stepped), hit


@dataclass(frozen=True, slots=True)
class GraspCommand:
    """Controller state after one step (all Maestro units)."""

    targets: np.ndarray
    """The six joint targets to send."""
    hold: np.ndarray
    """Latched actual position per joint while its finger is in contact, NaN otherwise."""
    min_detector: np.ndarray
    """Per finger: reached ``s_min`` without contact."""

    @property
    def complete(self) -> bool:
        """Every finger holds the object or has closed to its limit."""
        holding = ~np.isnan(self.hold).reshape(3, 2)
        return bool((holding.all(axis=1) | self.min_detector).all())


def control_step(
    previous: GraspCommand,
    actual: np.ndarray,
    contact: np.ndarray,
    kp: np.ndarray,
    s_min: np.ndarray,
    s_max: np.ndarray,
) -> GraspCommand:
    """One step of the per-joint rule for all six joints (see module docstring)."""
    touching = np.asarray(contact, dtype=bool)
    if np.logical_and.reduce(touching) and not np.logical_or.reduce(np.isnan(previous.hold)):
        # A steady hold (most of a trial's ticks, under the grasp guard): every finger in contact and
        # every joint latched, so each keeps its hold and no finger is at its limit, what the rule
        # below gives (a choice between operands, no arithmetic) for a fraction of its numpy calls.
        # (np.logical_*.reduce are .all() / .any() without the methods' Python wrappers.)
        return GraspCommand(targets=previous.hold.copy(), hold=previous.hold.copy(),
                            min_detector=np.zeros(3, dtype=bool))
    in_contact = touching[_FINGER]
    # Not holding yet: latch the actual position, clipped to the limits (a NaN stays NaN).
    latch = np.minimum(np.maximum(np.asarray(actual, dtype=np.float64), s_min), s_max)
    hold = np.where(in_contact, np.where(np.isnan(previous.hold), latch, previous.hold), np.nan)
    closing, hit = min_detector_step(previous.targets, kp, s_min)
    targets = np.where(in_contact, hold, np.minimum(closing, s_max))
    # A finger is at its limit when each of its joints stepped below s_min out of contact; one
    # that has touched again is no longer at its limit.
    at_limit = (hit & ~in_contact).reshape(3, 2).all(axis=1)
    return GraspCommand(targets=targets, hold=hold, min_detector=~touching & (previous.min_detector | at_limit))


def initial_command(targets: np.ndarray) -> GraspCommand:
    """Controller state before closing: the pre-shape targets, nothing held."""
    targets = np.asarray(targets, dtype=np.float64)
    return GraspCommand(targets=targets.copy(), hold=np.full(6, np.nan), min_detector=np.zeros(3, dtype=bool))
