"""Grasps in the simulated world: physical outcomes of a scripted close, lift and shake."""

from __future__ import annotations

import numpy as np
import pytest
from sim_scripted import scripted_grasp


@pytest.mark.parametrize("fingertip", ["biotac_sp", "wts_ft"])
def test_an_empty_can_is_held_through_close_lift_and_shake(fingertip: str) -> None:
    run = scripted_grasp("can_850g", {"task.mass_g": 45, "task.fingertip": fingertip})
    assert run.closed  # every finger stopped on contact, none at its limit
    assert run.contacts.all()
    assert run.lifted_m > 0.14  # rose with the hand (lift is 0.15 m)
    assert not run.truth.dropped
    assert run.truth.slip_mm < 10.0


def test_a_five_kilo_can_is_not_held() -> None:
    run = scripted_grasp("can_850g", {"task.mass_g": 5000, "task.fingertip": "biotac_sp"})
    # Seated on the palm, the heavy can slides down through the grip (the lead screws' brakes
    # give way) rather than falling straight out: it is left well behind a held can (≥ 0.14 m).
    assert run.lifted_m < 0.12
    assert run.truth.dropped or run.truth.slip_mm > 25.0


def test_the_same_seed_gives_the_same_grasp() -> None:
    a = scripted_grasp("can_850g", {"task.mass_g": 45, "task.seed": 7}, shake_s=0.0)
    b = scripted_grasp("can_850g", {"task.mass_g": 45, "task.seed": 7}, shake_s=0.0)
    assert np.array_equal(a.world.object_pos(), b.world.object_pos())
    assert a.truth.slip_mm == b.truth.slip_mm
    assert np.array_equal(a.rig.hand.targets(), b.rig.hand.targets())
