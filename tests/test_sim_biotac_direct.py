"""The BioTac frames computed straight from MuJoCo's arrays (``BiotacDirect``, what the sim rig uses)
must equal the general path: ``SkinReader.read(with_slip=True)`` then each model's
``BiotacModel.frame``, run on twins of the models holding the same generator state; equal as counts
within tests/tolerance.py's stated tolerance.

Checked at every frame of a short scripted grasp of the can (real contacts), and on synthetic
contact sets that reach every branch: no contacts, contacts on no skin, inactive contacts, skins
named as either geom, several contacts on one skin (the general path), one contact per skin (the
fast path), contacts out of skin order, negative constraint forces, forces either side of the
0.02 N slip threshold.
"""

from __future__ import annotations

import copy
from types import SimpleNamespace
from typing import Any

import mujoco
import numpy as np
from sim_scripted import REPO, scripted_grasp

from app.task_loader import load_task
from drivers.sim import biotac
from drivers.sim.biotac_direct import BiotacDirect
from drivers.sim.skin import SkinReader
from tests.tolerance import assert_close, assert_counts_close


def _expected(reader: SkinReader, twins: list[biotac.BiotacModel], data: Any) -> np.ndarray:
    skins = reader.read(data, with_slip=True)
    return np.stack([m.frame(c, biotac.FRAME_S) for m, c in zip(twins, skins, strict=True)])


def test_direct_frames_equal_the_general_path_on_a_scripted_grasp(monkeypatch) -> None:
    from drivers.sim import rig as sim_rig

    seen = {"frames": 0, "touched": 0, "multi": 0}
    twins: dict[int, tuple[SkinReader, list[biotac.BiotacModel]]] = {}
    init = sim_rig.SimWorld.__init__

    def init_and_twin(self: Any, *a: Any, **kw: Any) -> None:
        init(self, *a, **kw)
        assert self._direct is not None  # the rig takes the direct path for the BioTac
        twins[id(self._direct)] = (self._skins, copy.deepcopy(self._models))

    frames = BiotacDirect.frames

    def checked(self: BiotacDirect, data: Any) -> np.ndarray:
        got = frames(self, data)
        if id(self) in twins:  # (not during the world's settling inside its constructor)
            reader, models = twins[id(self)]
            assert_counts_close(got, _expected(reader, models, data))
            assert got.dtype == np.uint16 and got.shape == (3, 54)
            skins = reader.read(data)
            seen["frames"] += 1
            seen["touched"] += sum(s.force_n.size > 0 for s in skins)
        return got

    monkeypatch.setattr(sim_rig.SimWorld, "__init__", init_and_twin)
    monkeypatch.setattr(BiotacDirect, "frames", checked)
    run = scripted_grasp(overrides={"task.fingertip": "biotac_sp"}, close_s=2.5, lift=False)
    assert seen["frames"] >= 2.0 / biotac.FRAME_S
    assert seen["touched"] > 100
    # The models' states moved in step with the twins'.
    reader, models = twins[id(run.world._direct)]
    for m, twin in zip(run.world._models, models, strict=True):
        assert_close(m._temp, twin._temp)
        assert_close(m._prev_force, twin._prev_force)
        assert m._rng.standard_normal() == twin._rng.standard_normal()


class _FakeModel:
    """What ``SkinReader`` needs of an ``MjModel``."""

    def __init__(self, ngeom: int) -> None:
        self.ngeom = ngeom
        self.opt = SimpleNamespace(cone=mujoco.mjtCone.mjCONE_ELLIPTIC)


def _random_data(rng: np.random.Generator, skin_geoms: list[int], bodies: list[int], ngeom: int) -> Any:
    """A duck-typed MjData with ``ncon`` random contacts, some on the skins."""
    ncon = int(rng.choice([0, 1, 2, 3, 4, 6, 9, 12]))
    geom = rng.integers(0, ngeom, (ncon, 2))
    for i in range(ncon):  # mostly skin contacts, the skin either side, several on one skin sometimes
        if rng.uniform() < 0.7:
            geom[i, int(rng.integers(0, 2))] = rng.choice(skin_geoms[: int(rng.integers(1, 4))])
    nefc = 3 * ncon + 3
    addr = np.where(rng.uniform(size=ncon) < 0.9, 3 * np.arange(ncon), -1)
    nbody = max(bodies) + 1
    q, _ = np.linalg.qr(rng.normal(size=(nbody, 3, 3)))
    return SimpleNamespace(
        ncon=ncon,
        contact=SimpleNamespace(geom=geom, efc_address=addr, pos=rng.normal(0.0, 0.015, (ncon, 3)),
                                frame=rng.normal(size=(ncon, 9))),
        efc_force=rng.choice([-0.5, 0.0, 0.01, 0.02, 0.03, 1.0, 4.0], nefc) * rng.uniform(0.5, 1.5, nefc),
        efc_vel=rng.normal(0.0, 0.02, nefc),
        xpos=rng.normal(0.0, 0.005, (nbody, 3)), xmat=q.reshape(nbody, 9),
    )


def test_direct_frames_equal_the_general_path_on_random_contacts() -> None:
    sim = load_task(REPO / "tasks" / "can_850g.yaml").document.sim
    assert sim is not None
    cfg = sim.fingertips.biotac_sp
    skin_geoms, bodies, ngeom = [5, 9, 2], [4, 1, 6], 14
    reader = SkinReader(_FakeModel(ngeom), skin_geoms, bodies)  # type: ignore[arg-type]
    models = [biotac.BiotacModel(cfg, np.random.default_rng(40 + i)) for i in range(3)]
    twins = copy.deepcopy(models)
    direct = BiotacDirect(models, reader, biotac.FRAME_S)
    rng = np.random.default_rng(8)
    branches = {"empty": 0, "single": 0, "multi": 0}
    for _ in range(400):
        data = _random_data(rng, skin_geoms, bodies, ngeom)
        sizes = [c.force_n.size for c in reader.read(data)]
        branches["empty" if not any(sizes) else "multi" if max(sizes) > 1 else "single"] += 1
        assert_counts_close(direct.frames(data), _expected(reader, twins, data))
    assert min(branches.values()) > 30, branches
    for m, twin in zip(models, twins, strict=True):
        assert m._rng.standard_normal() == twin._rng.standard_normal()
