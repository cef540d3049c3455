"""The skin contacts the sensor models see, and the contact settings the skins really get."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sim_scripted import open_at_pick_up

from drivers.base import FINGERS
from drivers.sim.skin import SkinReader


@pytest.fixture(scope="module")
def squeezed():
    """The BioTac hand closed hard on a light can (every skin touching it)."""
    rig, w, doc = open_at_pick_up("can_850g", {"task.mass_g": 45})
    rig.hand.set_targets(np.full(6, 4300.0))
    for _ in range(150):
        rig.advance(0.01)
    return rig, w, doc


def test_the_skin_reader_matches_mujocos_own_contact_forces_and_frames(squeezed) -> None:
    _, w, _ = squeezed
    m, d = w.model, w.data
    got = SkinReader(m, w.h.skin_geoms, w.h.skin_bodies).read(d, with_slip=True)
    assert all(c.force_n.size > 0 for c in got)
    wrench = np.zeros(6)
    for k, finger in enumerate(FINGERS):
        skin, body = int(w.h.skin_geoms[k]), int(w.h.skin_bodies[k])
        rot, origin = d.xmat[body].reshape(3, 3), d.xpos[body]
        want = []
        for i in range(d.ncon):
            c = d.contact[i]
            if skin not in c.geom or c.efc_address < 0:
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            sign = 1.0 if c.geom[0] == skin else -1.0
            want.append((max(wrench[0], 0.0), rot.T @ (c.pos - origin), rot.T @ (sign * c.frame[:3])))
        assert len(want) == got[k].force_n.size, finger
        for (force, pos, normal), f, p, n in zip(want, got[k].force_n, got[k].pos, got[k].normal, strict=True):
            assert f == pytest.approx(force, rel=1e-9, abs=1e-12)
            assert np.allclose(p, pos, atol=1e-12) and np.allclose(n, normal, atol=1e-12)
        assert np.all(got[k].slip_m_s >= 0.0)
    # A reader built afresh gives the same contacts.
    again = SkinReader(m, w.h.skin_geoms, w.h.skin_bodies).read(d, with_slip=True)
    assert all(np.array_equal(a.force_n, b.force_n) for a, b in zip(got, again, strict=True))


def test_the_skin_pairs_get_the_configured_cone_noslip_friction_and_torsion(squeezed) -> None:
    _, w, doc = squeezed
    m = w.model
    physics = w.cfg.physics
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.noslip_iterations == physics.noslip_iterations > 0
    tip = w.cfg.fingertips.biotac_sp
    mu = doc.materials.friction[tip.skin][doc.objects["can"].material].mu
    torsion = mu * tip.patch_radius_mm / 1000.0
    pairs = {(int(a), int(b)) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True)}
    for k, skin in enumerate(w.h.skin_geoms):
        for obj in w.h.object_geoms:
            assert (int(skin), obj) in pairs
        rows = np.flatnonzero(m.pair_geom1 == skin)
        assert np.all(m.pair_dim[rows] == 4), FINGERS[k]
        assert np.allclose(m.pair_friction[rows, :3], [mu, mu, torsion])
    # And the live contacts between the skins and the can carry those values (not geom priority's).
    d = w.data
    live = [d.contact[i] for i in range(d.ncon) if int(d.contact[i].geom[0]) in set(w.h.skin_geoms.tolist())]
    assert live and all(c.dim == 4 and np.allclose(c.friction[:3], [mu, mu, torsion]) for c in live)
