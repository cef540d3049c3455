"""The sim rig computes fingertip frames in batches; they must equal the one-frame-at-a-time models
(within the stated tolerances of tests/tolerance.py: the paths may round differently on another CPU).

The skin contacts the WTS-FT's rig collects per frame (``SkinLog``) are checked against
``SkinReader.read`` (the straightforward per-frame read) at each frame.

``wts.frames_from`` (batched, used by ``SimWorld.advance``) is checked
against ``frame`` (the per-frame reference) on a twin of each model holding the same RNG state:
on a short scripted grasp of the can (real skin contacts from MuJoCo) and on synthetic contacts
that reach every branch (patches, lines, points, several touching geoms, edges, empty skins).
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np
import pytest
from sim_scripted import REPO, scripted_grasp

from app.task_loader import load_task
from drivers.base import FINGERS
from drivers.sim import wts
from drivers.sim.config import SimWts
from drivers.sim.skin import EMPTY, FlatContacts, SkinContacts, SkinLog, SkinReader
from tests.flat_contacts import batches, flat_contacts
from tests.tolerance import assert_close, assert_counts_close

_FIELDS = ("pos", "normal", "force_n", "slip_m_s", "other")


def _compare(got: np.ndarray, twin: Any, batch: list[SkinContacts], dt: tuple[float, ...],
             seen: dict[str, int]) -> None:
    if twin is None:  # the world's settling inside its constructor, before the twins are made
        return
    want = np.array([twin.frame(c, *dt) for c in batch], dtype=np.uint16).reshape(got.shape)
    assert got.dtype == np.uint16
    assert_counts_close(got, want)
    seen["frames"] += len(batch)
    seen["touched"] += sum(c.force_n.size > 0 for c in batch)
    seen["lit"] += int(np.count_nonzero(got.any(axis=1)))


@pytest.mark.parametrize("kind", ["wts_ft", "biotac_sp"])
def test_batched_frames_equal_the_per_frame_models_on_a_scripted_grasp(kind: str, monkeypatch) -> None:
    """Every batch the rig computes during a short grasp is also run frame by frame on twins."""
    from drivers.sim import rig as sim_rig

    seen = {"frames": 0, "touched": 0, "lit": 0, "reads": 0, "read_touched": 0}
    twins: dict[int, Any] = {}  # id(model) → a copy holding the same state and generator
    init = sim_rig.SimWorld.__init__

    def init_and_twin(self: Any, *a: Any, **kw: Any) -> None:
        init(self, *a, **kw)
        # The BioTac's general path (SkinReader, then each model's frame); the rig's direct path is
        # checked against it in tests/test_sim_biotac_direct.py.
        self._direct = None
        twins.update({id(m): copy.deepcopy(m) for m in self._models})

    monkeypatch.setattr(sim_rig.SimWorld, "__init__", init_and_twin)
    wts_from = wts.frames_from

    def wts_frames_from(models: list[Any], contacts: FlatContacts) -> list[np.ndarray]:
        got = wts_from(models, contacts)
        for m, batch, g in zip(models, batches(contacts), got, strict=True):
            _compare(g, twins.get(id(m)), batch, (), seen)
        return got

    monkeypatch.setattr(wts, "frames_from", wts_frames_from)
    capture, take, read = SkinLog.capture, SkinLog.take, SkinReader.read
    expected: list[list[SkinContacts]] = []

    def checked_capture(self: SkinLog, data: mujoco.MjData, with_slip: bool = False) -> None:
        expected.append(read(self._r, data, with_slip))
        capture(self, data, with_slip)

    def checked_take(self: SkinLog) -> FlatContacts:
        got = take(self)
        per_skin = batches(got)
        assert got.n_frames == len(expected)
        for frame, want in enumerate(expected):
            for skin, r in enumerate(want):
                g = per_skin[skin][frame]
                for field in _FIELDS:
                    assert_close(getattr(g, field), getattr(r, field))
        seen["reads"] += len(expected)
        expected.clear()
        return got

    def checked_read(self: SkinReader, data: mujoco.MjData, with_slip: bool = False) -> list[SkinContacts]:
        got = read(self, data, with_slip)
        log = SkinLog(self)  # and a batch of one through the collecting path, with slip speeds
        capture(log, data, with_slip)
        logged = [b[0] for b in batches(take(log))]
        for g, lg in zip(got, logged, strict=True):
            for field in _FIELDS:
                assert_close(getattr(lg, field), getattr(g, field))
        seen["reads"] += 1
        seen["read_touched"] += sum(c.force_n.size > 0 for c in got)
        return got

    monkeypatch.setattr(SkinReader, "read", checked_read)
    monkeypatch.setattr(SkinLog, "capture", checked_capture)
    monkeypatch.setattr(SkinLog, "take", checked_take)
    run = scripted_grasp(overrides={"task.fingertip": kind}, close_s=2.5, lift=False)
    rate = 1.0 / run.world.frame_s
    if kind == "wts_ft":
        # Every frame went through the check, and many of them were real touches.
        assert seen["frames"] >= 3 * rate * 2.0
        assert seen["touched"] > 50
        assert seen["lit"] > 50
        assert seen["reads"] * 3 >= seen["frames"]  # (the reads include the settling before the twins)
    else:  # the BioTac's frames come one by one from its model: its skin reads were checked
        assert seen["reads"] >= rate * 2.0
        assert seen["read_touched"] > 50
    # And the queues hold what the batches produced: one frame per sample time, in order.
    run.rig.advance(0.05)
    for finger in FINGERS:
        times = [f.device_time_s for f in run.rig.fingertips[finger].poll()]
        assert len(times) >= int(0.05 * rate) - 1
        assert np.allclose(np.diff(times), run.world.frame_s)


def _contacts(rng: np.random.Generator, cfg: SimWts, n: int) -> SkinContacts:
    """Random contacts on and around a WTS pad: mostly on the face, some on edges, a few geoms."""
    centres, face_z, area = wts.pad_geometry(cfg)
    x = area[0] + rng.uniform(-1.3, 1.3, n) * area[2]
    y = rng.uniform(-1.3, 1.3, n) * area[3]
    z = face_z + rng.uniform(-3e-3, 1e-3, n)
    normal = np.column_stack([rng.normal(0, 0.3, n), rng.normal(0, 0.3, n), np.ones(n)])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    other = rng.choice([7, 9, 12], n, p=[0.6, 0.3, 0.1])
    return SkinContacts(np.column_stack([x, y, z]), normal, rng.uniform(0.0, 4.0, n), rng.uniform(0, 0.05, n),
                        other)


def test_batched_frames_equal_the_per_frame_models_on_random_contacts() -> None:
    sim = load_task(REPO / "tasks" / "can_850g.yaml").document.sim
    assert sim is not None
    tips = sim.fingertips
    rng = np.random.default_rng(11)
    three = [wts.WtsModel(tips.wts_ft, np.random.default_rng(20 + i)) for i in range(3)]
    three_ref = copy.deepcopy(three)
    lit = 0
    for _ in range(60):
        # Three fingers in one pass, each with its own generator (one finger often untouched).
        n_frames = int(rng.integers(1, 7))
        per_skin = [[EMPTY if rng.uniform() < 0.2 + 0.5 * (finger == 1)
                    else _contacts(rng, tips.wts_ft, int(rng.integers(1, 9))) for _ in range(n_frames)]
                   for finger in range(3)]
        got = wts.frames_from(three, flat_contacts(per_skin))
        for g, m_ref, batch in zip(got, three_ref, per_skin, strict=True):
            assert_counts_close(g, np.array([m_ref.frame(c) for c in batch], dtype=np.uint16).reshape(n_frames, 32))
            lit += int(np.count_nonzero(g))
    assert lit > 100
    # Same generator states afterwards: the same number of draws was made.
    for m, m_ref in zip(three, three_ref, strict=True):
        assert m._rng.standard_normal() == m_ref._rng.standard_normal()
