"""Θ and C from activations."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from trees.numerics.contact import activated, contact_from_activation


def test_threshold_is_inclusive() -> None:
    assert activated(np.array([0.29, 0.3, 0.31]), 0.3).tolist() == [False, True, True]


def test_contact_needs_psi_activated_sensors() -> None:
    act = np.zeros((3, 28))
    act[0, :5] = 0.5   # thumb: 5 sensors above ζ
    act[1, :4] = 0.9   # index: only 4
    act[2, :28] = 0.29  # ring: all just below
    assert contact_from_activation(act, zeta=0.3, psi=5).tolist() == [True, False, False]


@given(arrays(np.float64, (4, 3, 32), elements=st.floats(0, 1)), st.floats(0.01, 1), st.integers(1, 32))
def test_batch_equals_per_frame(act, zeta, psi) -> None:
    batch = contact_from_activation(act, zeta, psi)
    assert batch.shape == (4, 3)
    for m in range(4):
        assert (batch[m] == contact_from_activation(act[m], zeta, psi)).all()
