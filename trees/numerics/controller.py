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

import math
from dataclasses import dataclass

import numpy as np

from drivers.base import FINGER_OF_JOINT

_JOINTS = tuple(enumerate(FINGER_OF_JOINT))
"""(joint, its finger) for the six joints."""
_NAN = float("nan")
assert FINGER_OF_JOINT == (0, 0, 1, 1, 2, 2), "GraspCommand.complete reads finger k's joints at 2k, 2k + 1"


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
        h, at_limit = self.hold.tolist(), self.min_detector.tolist()
        # Finger k's joints are 2k and 2k + 1 (FINGER_OF_JOINT); h != h is a NaN: that joint holds nothing.
        return ((h[0] == h[0] and h[1] == h[1]) or at_limit[0]) and (
            (h[2] == h[2] and h[3] == h[3]) or at_limit[1]) and ((h[4] == h[4] and h[5] == h[5]) or at_limit[2])


def control_step(
    previous: GraspCommand,
    actual: np.ndarray,
    contact: np.ndarray,
    kp: np.ndarray,
    s_min: np.ndarray,
    s_max: np.ndarray,
) -> GraspCommand:
    """One step of the per-joint rule for all six joints (see module docstring).

    Per joint on Python floats: it runs at every tick of a grasp on six numbers (about half the
    numpy form's time; about its instructions, fewer on a steady hold). Element by element it is
    the array rule
    ``hold = where(contact, where(isnan(hold), clip(actual, s_min, s_max), hold), nan)``,
    ``targets = where(contact, hold, min(where(targets − Kp < s_min, s_min, targets − Kp), s_max))``
    (a NaN actual stays NaN, as in np.clip)."""
    c = np.asarray(contact, dtype=bool).tolist()
    prev_hold = previous.hold.tolist()
    if c[0] and c[1] and c[2] and not any(map(math.isnan, prev_hold)):
        # A steady hold (most of a trial's ticks, under the grasp guard): every finger in contact and
        # every joint latched, so each keeps its hold and no finger is at its limit, what the loop
        # below gives (a choice between operands, no arithmetic) for a third of its instructions.
        return GraspCommand(targets=previous.hold.copy(), hold=previous.hold.copy(),
                            min_detector=np.zeros(3, dtype=bool))
    a = np.asarray(actual, dtype=np.float64).tolist()
    kp_, lo_, hi_ = kp.tolist(), s_min.tolist(), s_max.tolist()  # float arrays (GraspLimits, the leaf's Kp)
    prev_targets = previous.targets.tolist()
    targets, hold = [0.0] * 6, [_NAN] * 6
    free_hit = [True, True, True]  # per finger: every joint of it stepped below s_min out of contact
    for i, k in _JOINTS:
        lo, hi = lo_[i], hi_[i]
        if c[k]:
            h = prev_hold[i]
            if h != h:  # not holding yet: latch the actual position, clipped to the limits
                h = a[i]
                if h < lo:
                    h = lo
                if hi < h:
                    h = hi
            hold[i] = targets[i] = h
            free_hit[k] = False
            continue
        stepped = prev_targets[i] - kp_[i]
        hit = stepped < lo
        closing = lo if hit else stepped
        targets[i] = hi if hi < closing else closing
        if not hit:
            free_hit[k] = False
    # A finger is at its limit when each of its joints stepped below s_min out of contact; one
    # that has touched again is no longer at its limit.
    prev_md = previous.min_detector.tolist()
    min_detector = [not c[k] and (prev_md[k] or free_hit[k]) for k in range(3)]
    return GraspCommand(targets=np.array(targets), hold=np.array(hold), min_detector=np.array(min_detector))


def initial_command(targets: np.ndarray) -> GraspCommand:
    """Controller state before closing: the pre-shape targets, nothing held."""
    targets = np.asarray(targets, dtype=np.float64)
    return GraspCommand(targets=targets.copy(), hold=np.full(6, np.nan), min_detector=np.zeros(3, dtype=bool))
