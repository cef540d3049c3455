"""The per-joint P rule, the min-detector step, and completion."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from trees.numerics.controller import control_step, initial_command, min_detector_step

S_MIN = np.full(6, 4300.0)
S_MAX = np.full(6, 7950.0)
KP = np.full(6, 50.0)


def test_min_detector_step_as_the_original() -> None:
    new, hit = min_detector_step(np.array([5000.0, 4320.0]), np.array([50.0, 50.0]), np.array([4300.0, 4300.0]))
    assert new.tolist() == [4950.0, 4300.0] and hit.tolist() == [False, True]


def test_no_contact_closes_by_kp() -> None:
    cmd = control_step(initial_command(np.full(6, 7000.0)), np.full(6, 7000.0), np.zeros(3, bool), KP, S_MIN, S_MAX)
    assert cmd.targets.tolist() == [6950.0] * 6 and not cmd.complete


def test_contact_latches_the_actual_position_and_holds_it() -> None:
    cmd = initial_command(np.full(6, 6000.0))
    actual = np.array([6100.0, 6120, 6000, 6000, 6000, 6000])
    contact = np.array([True, False, False])
    cmd = control_step(cmd, actual, contact, KP, S_MIN, S_MAX)
    assert cmd.targets[:2].tolist() == [6100.0, 6120.0]
    cmd = control_step(cmd, actual + 37, contact, KP, S_MIN, S_MAX)  # feedback noise: hold stays put
    assert cmd.targets[:2].tolist() == [6100.0, 6120.0]
    assert cmd.targets[2:].tolist() == [5900.0] * 4


def test_finger_at_limit_sets_its_min_detector_and_grasp_completes() -> None:
    cmd = initial_command(np.array([6000.0, 6000, 4350, 4350, 6000, 6000]))
    contact = np.array([True, False, True])
    cmd = control_step(cmd, np.full(6, 6000.0), contact, KP, S_MIN, S_MAX)
    assert cmd.min_detector.tolist() == [False, False, False]  # index reached 4300 exactly
    cmd = control_step(cmd, np.full(6, 6000.0), contact, KP, S_MIN, S_MAX)
    assert cmd.min_detector.tolist() == [False, True, False]
    assert cmd.complete


def test_regained_contact_clears_the_min_detector() -> None:
    cmd = initial_command(np.full(6, 4300.0))
    cmd = control_step(cmd, np.full(6, 4300.0), np.zeros(3, bool), KP, S_MIN, S_MAX)
    assert cmd.min_detector.all()
    cmd = control_step(cmd, np.full(6, 4300.0), np.array([True, False, False]), KP, S_MIN, S_MAX)
    assert cmd.min_detector.tolist() == [False, True, True]


@given(
    arrays(np.float64, 6, elements=st.floats(4200, 7950)),
    st.lists(arrays(np.float64, 6, elements=st.floats(3000, 9000)), min_size=1, max_size=30),
    st.lists(st.tuples(st.booleans(), st.booleans(), st.booleans()), min_size=30, max_size=30),
    arrays(np.float64, 6, elements=st.floats(1, 500)),
    st.integers(4200, 6000),
    st.integers(6000, 7950),
)
def test_targets_never_leave_the_limits(start, actuals, contacts, kp, lo, hi) -> None:
    s_min, s_max = np.full(6, float(lo)), np.full(6, float(hi))
    cmd = initial_command(np.clip(start, lo, hi))
    for actual, contact in zip(actuals, contacts, strict=False):
        cmd = control_step(cmd, actual, np.array(contact), kp, s_min, s_max)
        assert np.all(cmd.targets >= s_min) and np.all(cmd.targets <= s_max)


def test_a_steady_hold_keeps_every_latched_joint_whatever_the_feedback() -> None:
    """All three fingers in contact and every joint latched (the grasp guard's usual tick): the
    targets are the holds, which the feedback's noise does not move, and no finger is at its limit."""
    start = np.array([6000.0, 6010, 5990, 6020, 4340, 4345])
    cmd = control_step(initial_command(start), start + 5, np.zeros(3, bool), KP, S_MIN, S_MAX)
    assert cmd.min_detector.tolist() == [False, False, True]  # the ring stepped below s_min
    contact = np.ones(3, bool)
    latched = control_step(cmd, start + 11, contact, KP, S_MIN, S_MAX)
    assert latched.hold.tolist() == (start + 11).tolist() and latched.min_detector.tolist() == [False] * 3
    for noise in (-37.0, 0.0, 52.0):
        held = control_step(latched, start + noise, contact, KP, S_MIN, S_MAX)
        assert held.targets.tolist() == held.hold.tolist() == latched.hold.tolist()
        assert held.min_detector.tolist() == [False] * 3
        assert held.targets is not latched.hold  # a new array: changing one command leaves the other
        latched = held
    assert control_step(latched, start, np.array([True, False, True]), KP, S_MIN, S_MAX).targets[2:4].tolist() == (
        (start[2:4] + 11 - KP[2:4]).tolist())  # the index lost contact: it closes again from its hold
