"""SimWorld.hand_touches_object over Python lists against the numpy form it replaces.

The same boolean lookups over the same contact pairs (logic, no arithmetic), so the answers
must be equal on every random choice of which geoms count as hand and as object.
"""

from __future__ import annotations

import numpy as np
from sim_scripted import REPO

from app.runner import rig_spec
from app.task_loader import load_task
from drivers.sim.rig import open_world


def _reference(geom_pairs: np.ndarray, hand: np.ndarray, obj: np.ndarray) -> bool:
    """The former numpy expression."""
    a, b = hand[geom_pairs[:, 0]], hand[geom_pairs[:, 1]]
    oa, ob = obj[geom_pairs[:, 0]], obj[geom_pairs[:, 1]]
    return bool(np.any((a & ob) | (b & oa)))


def test_hand_touches_object_matches_the_numpy_form_on_random_lookups() -> None:
    rig, w = open_world(rig_spec(load_task(REPO / "tasks" / "can_850g.yaml")))
    try:
        d = w.data
        assert d.ncon > 0  # the object stands on the table after the settle
        pairs = np.asarray(d.contact.geom[: d.ncon]).reshape(d.ncon, 2)
        assert w.hand_touches_object() is _reference(pairs, w._hand_geom, w._object_geom) is False
        rng = np.random.default_rng(2)
        answers = set()
        for _ in range(300):
            hand = rng.uniform(size=w.model.ngeom) < 0.3
            obj = rng.uniform(size=w.model.ngeom) < 0.3
            w._hand_geom_list, w._object_geom_list = hand.tolist(), obj.tolist()
            got = w.hand_touches_object()
            assert got is _reference(pairs, hand, obj)
            answers.add(got)
        assert answers == {True, False}  # both outcomes were exercised
    finally:
        rig.close()
