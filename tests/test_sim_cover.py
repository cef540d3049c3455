"""The WTS-FT's compliant cover (drivers/sim/cover.py): its elements in the compiled world, and what it
changes when a pad meets a flat face at an angle (issue 12: the pads meet the cube box's faces
9-21 degrees pitched and about 4 degrees rolled)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from sim_scripted import REPO, open_at_pick_up

from app.task_loader import load_task
from drivers.base import FINGERS
from drivers.sim import cover
from drivers.sim.config import SimSpec
from tests.fingertip_bench import FingertipBench

ZETA = 0.30 * 4095  # tasks/library/fingertips.yaml: a WTS-FT cell over 30 % of full scale
PSI = 3


@pytest.fixture(scope="module")
def doc() -> SimSpec:
    sim = load_task(REPO / "tasks" / "cube_box.yaml").document.sim
    assert sim is not None
    return sim


def _rigid(doc: SimSpec) -> SimSpec:
    """The same world with the rigid pad alone (no cover elements)."""
    wts = doc.fingertips.wts_ft.model_copy(update={"cover_grid": [0, 0]})
    return doc.model_copy(update={"fingertips": doc.fingertips.model_copy(update={"wts_ft": wts})})


def test_the_compiled_world_has_one_sprung_element_per_cover_cell_on_every_finger() -> None:
    _, w, doc = open_at_pick_up("cube_box", {"task.fingertip": "wts_ft"})
    m, cfg = w.model, doc.sim.fingertips.wts_ft
    along, across = cfg.cover_grid
    k = cfg.cover_modulus_mpa * 1e6 * (cfg.size_mm[0] / along) * (cfg.size_mm[1] / across) * 1e-6 \
        / (cfg.cover_thickness_mm / 1000.0)
    assert cover.element_stiffness_n_per_m(cfg) == pytest.approx(k, rel=1e-9)
    pairs = {(int(a), int(b)) for a, b in zip(m.pair_geom1, m.pair_geom2, strict=True)}
    for f, geoms in zip(FINGERS, w.h.skin_geoms, strict=True):
        assert len(geoms) == 1 + along * across
        assert m.geom(geoms[0]).name == f"{f}_skin"
        tip = m.body(f"{f}_tip").id
        for g in geoms[1:]:
            body = int(m.geom_bodyid[g])
            assert int(m.body_parentid[body]) == tip  # the element rides on the pad
            joint = int(m.body_jntadr[body])
            assert m.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE
            assert np.allclose(m.jnt_axis[joint], [0.0, 0.0, 1.0])  # along the face normal
            assert m.jnt_stiffness[joint] == pytest.approx(k, rel=1e-5)
            assert m.jnt_range[joint][0] == pytest.approx(-cfg.cover_travel_fraction * cfg.cover_thickness_mm / 1e3)
        assert all((g, o) in pairs for g in geoms for o in w.h.object_geoms)
        assert set(geoms) <= set(w.h.finger_geoms[f])
    # The elements' tops are the face: the pad's outline is the rigid pad's.
    top = max(m.body_pos[m.geom_bodyid[g]][2] + m.geom_pos[g][2] + m.geom_size[g][2] for g in w.h.skin_geoms[0][1:])
    assert top == pytest.approx(cfg.size_mm[2] / 1000.0 - 0.002, abs=1e-9)


def test_the_biotac_keeps_one_skin_geom_per_finger() -> None:
    _, w, _ = open_at_pick_up("cube_box", {"task.fingertip": "biotac_sp"})
    assert [len(g) for g in w.h.skin_geoms] == [1, 1, 1]
    assert not any("_cover_" in w.model.geom(i).name for i in range(w.model.ngeom))


def _tilted_press(sim: SimSpec) -> tuple[int, float, int]:
    """A pad pitched 10° and rolled 4° lowered 1 mm past its first touch on a flat plate:
    (contacts, normal force N, cells at or over ζ in the last frame)."""
    bench = FingertipBench(sim, "wts_ft", pitch_deg=10.0, roll_deg=4.0)
    bench.run(0.1)
    bench.set_height(-1.0e-3)
    bench.run(0.3)
    contacts = bench.contacts(with_slip=False)
    return len(contacts.force_n), float(contacts.force_n.sum()), int((bench.frames[-1][1] >= ZETA).sum())


def test_a_pad_pressed_tilted_on_a_flat_face_touches_with_a_patch_and_registers(doc: SimSpec) -> None:
    n, force, cells = _tilted_press(doc)
    assert force > 1.0
    assert n >= 4  # several elements under the low corner, not one point
    assert cells >= PSI
    # The rigid pad at the same pose and depth touches with its corner alone: one cell.
    n_rigid, force_rigid, cells_rigid = _tilted_press(_rigid(doc))
    assert force_rigid > 1.0
    assert n_rigid <= 2 and cells_rigid < PSI
