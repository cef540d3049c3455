"""The simulated BioTac SPs' frames straight from MuJoCo's arrays: one call per frame time.

``BiotacDirect.frames(data)`` reads the three skins' contacts and computes one
54-word frame per finger in one function, without building ``SkinContacts``
or calling each model's ``frame``. It runs at every BioTac frame (≈ 81.5 a
second of simulated time), so it keeps the number of numpy calls low: it saves
17–19 % of a can_850g trial's CPU time against ``SkinReader.read`` and one
``BiotacModel.frame`` per finger (bench/bench_twins.py, docs/speed.md).

The values are those of ``SkinReader.read(data, with_slip=True)`` followed by
``BiotacModel.frame(contacts, dt_s)`` for each finger (tests/test_sim_biotac_direct.py
compares them within a stated tolerance): the same arithmetic on the same operands
in the same order —

- the contacts of each skin in MuJoCo's order, rotated into the skin's frame
  by the same ``(pos − xpos) @ rot`` product on the same slice;
- each touched skin's electrode kernel ``exp(−d²/2σ²)`` as the same (24, m)
  array and its product with the forces as the same (24, m) @ (m,) ``matmul``;
- the squeeze ``rest − span·(1 − exp(−L/sat)) + noise`` for all fingers in
  one (3, 24) pass, an untouched finger's local force being 0 (then the
  expression is ``rest − 0 + noise``, exactly ``rest + noise``);
- the noise one draw of 79 per finger from its own generator, the scalar
  signals (PDC, the PAC transient, the thermal state) in Python floats.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from drivers.base import BIOTAC_PDC_SLOT, BIOTAC_TAC_SLOT, BIOTAC_TDC_SLOT
from drivers.sim.biotac import _ELECTRODE_SLOTS, _N_PAC, _PAC_DECAY, _PAC_SLOTS, ELECTRODES, BiotacModel
from drivers.sim.skin import SkinReader

# The frame's electrode and PAC words as slices (cheaper to write than index arrays).
_E_WORDS, _PAC_WORDS = slice(0, 48, 2), slice(1, 54, 2)
assert np.array_equal(np.arange(54)[_E_WORDS], _ELECTRODE_SLOTS)
assert np.array_equal(np.arange(54)[_PAC_WORDS], _PAC_SLOTS)
_NOISE_OF_WORD = np.empty(54, dtype=np.intp)
"""Which of a frame's 79 noise draws (electrodes, PDC, the PAC carrier, PAC, TDC, TAC) each word adds."""
_NOISE_OF_WORD[_E_WORDS] = np.arange(24)
_NOISE_OF_WORD[BIOTAC_PDC_SLOT] = 24
_NOISE_OF_WORD[_PAC_WORDS] = 25 + _N_PAC + np.arange(_N_PAC)
_NOISE_OF_WORD[BIOTAC_TDC_SLOT], _NOISE_OF_WORD[BIOTAC_TAC_SLOT] = 25 + 2 * _N_PAC, 26 + 2 * _N_PAC

_E3 = ELECTRODES[:, None, :]
"""The electrodes (24, 1, 3), against each contact's position."""
_SUM = np.add.reduce
"""What ``ndarray.sum`` calls (the same reduction), without the method's Python wrapper."""


class BiotacDirect:
    """One frame for each of ``models`` (one per skin of ``reader``, in order) per call."""

    def __init__(self, models: Sequence[BiotacModel], reader: SkinReader, dt_s: float) -> None:
        if len(models) != reader._n:
            raise ValueError(f"biotac_direct: {len(models)} models for {reader._n} skins")
        scales = {m._noise_scale.tobytes() for m in models}
        if len(scales) != 1:
            raise ValueError("biotac_direct: the models' noise layouts differ")
        if not reader._elliptic:
            raise ValueError("biotac_direct: needs elliptic friction cones (the slip speeds come from efc_vel)")
        self._models = list(models)
        self._n = len(models)
        self._lut = reader._lut
        self._bodies = list(reader._bodies)
        self._rest = np.array([m._rest for m in models])
        self._span = np.array([m._span for m in models])
        self._sigma2 = [m._sigma2 for m in models]
        self._sat = np.array([m._sat for m in models])[:, None]
        self._pac_rest = np.array([m._pac[0] for m in models])[:, None]
        self._scale = models[0]._noise_scale
        self._noise = np.empty((self._n, models[0]._n_noise))
        self._dt = float(dt_s)
        self._guard = max(self._dt, 1e-6)
        self._zero_local = np.zeros((self._n, 24))
        self._lut_list = reader._lut.tolist()
        self._sigma2_arr = np.array(self._sigma2)
        # Every skin touched once (the usual state of a grasp): the index arrays made once.
        self._every = list(range(self._n))
        self._bodies_arr = np.array(self._bodies, dtype=np.intp)

    def frames(self, data: mujoco.MjData) -> np.ndarray:
        """(n_skins, 54) uint16: every finger's frame at this physics state (advances the models)."""
        n = self._n
        noise = self._noise
        for k, model in enumerate(self._models):
            model._rng.standard_normal(out=noise[k])
        noise *= self._scale
        forces = [0.0] * n
        slips = [0.0] * n
        local = self._touched(data, forces, slips)

        # Each word is its signal plus its noise, the noise added last (as frame does), all words at once.
        out = np.empty((n, 54))
        out[:, _E_WORDS] = self._rest - self._span * (1.0 - np.exp(-local / self._sat))
        pac = np.empty((2, n))  # pac_gain · rate, slip_gain · slip
        dt, guard = self._dt, self._guard
        for k, model in enumerate(self._models):
            (out[k, BIOTAC_PDC_SLOT], pac[0, k], pac[1, k], out[k, BIOTAC_TDC_SLOT],
             out[k, BIOTAC_TAC_SLOT]) = model.step_scalars(forces[k], slips[k], dt, guard)
        out[:, _PAC_WORDS] = self._pac_rest + pac[0][:, None] * _PAC_DECAY + noise[:, 25:25 + _N_PAC] * pac[1][:, None]
        out += noise[:, _NOISE_OF_WORD]
        out.round(out=out)
        np.maximum(out, 0.0, out=out)
        np.minimum(out, 4095.0, out=out)
        return out.astype(np.uint16)

    def _touched(self, data: mujoco.MjData, forces: list[float], slips: list[float]) -> np.ndarray:
        """Each skin's local electrode forces (n, 24; zeros where untouched); fills each skin's
        total normal force (N) and its fastest slip speed under contacts above 0.02 N (m/s)."""
        ncon = data.ncon
        if ncon == 0:
            return self._zero_local
        contact = data.contact
        lut = self._lut_list
        # The skin contacts (either side a skin, the contact active), by skin, MuJoCo's order within
        # a skin (a stable sort, as read's): a few contacts, so plain Python beats numpy calls.
        addr = contact.efc_address[:ncon].tolist()
        sel: list[tuple[int, int]] = []
        for i, (a, b) in enumerate(contact.geom[:ncon].tolist()):
            k = lut[a]
            if k < 0:
                k = lut[b]
                if k < 0:
                    continue
            if addr[i] >= 0:
                sel.append((k, i))
        if not sel:
            return self._zero_local
        if len(sel) > 1:
            sel.sort(key=_first)
        idx = [i for _, i in sel]
        fingers = [k for k, _ in sel]
        rows = np.array([addr[i] for i in idx])
        force = np.maximum(data.efc_force[rows], 0.0)
        # The contact's tangential constraint rows hold the sliding velocity (m/s) of one surface
        # over the other in the contact frame.
        vel = data.efc_vel
        slip = np.hypot(vel[rows + 1], vel[rows + 2])
        pos_w = contact.pos[idx]
        f_all, s_all = force.tolist(), slip.tolist()
        local = np.zeros((self._n, 24))
        if len(set(fingers)) == len(fingers):
            # One contact per touched skin (nearly always; ≈ 5 % of a trial against the loop below,
            # docs/speed.md): read's (1, 3) @ (3, 3) rotations stacked
            # into one matmul (each slice the same product), the kernels as one (24, K) array, and
            # each (24, 1) @ (1,) product with the force exactly the element-wise product.
            every = fingers == self._every
            bodies: Any = self._bodies_arr if every else [self._bodies[k] for k in fingers]
            pos = np.matmul((pos_w - data.xpos[bodies])[:, None, :], data.xmat[bodies].reshape(-1, 3, 3))[:, 0, :]
            d2 = _SUM((_E3 - pos[None, :, :]) ** 2, axis=2)  # .sum(axis=2) without the method's wrapper
            kernel = np.exp(-d2 / (self._sigma2_arr if every else self._sigma2_arr[fingers]))
            local[fingers] = (kernel * force).T
            for k, f, sl in zip(fingers, f_all, s_all, strict=True):
                forces[k] = f
                slips[k] = sl if f > 0.02 else 0.0
            return local
        xpos, xmat = data.xpos, data.xmat
        lo, total = 0, len(fingers)
        while lo < total:
            k = fingers[lo]
            hi = lo + 1
            while hi < total and fingers[hi] == k:
                hi += 1
            body = self._bodies[k]
            whole = lo == 0 and hi == total
            p_w, f, sl = (pos_w, force, slip) if whole else (pos_w[lo:hi], force[lo:hi], slip[lo:hi])
            # read's rotation into the skin frame and frame's kernel, on the same (m, 3) slice.
            pos = (p_w - xpos[body]) @ xmat[body].reshape(3, 3)
            d2 = _SUM((_E3 - pos[None, :, :]) ** 2, axis=2)  # .sum(axis=2) without the method's wrapper
            local[k] = np.exp(-d2 / self._sigma2[k]) @ f
            # numpy's sum of fewer than 8 values adds them in order, as Python's sum does.
            fl = f_all[lo:hi]
            forces[k] = sum(fl) if hi - lo < 8 else float(f.sum())
            slips[k] = max([v for v, fv in zip(s_all[lo:hi], fl, strict=True) if fv > 0.02], default=0.0)
            lo = hi
        return local


def _first(pair: tuple[int, int]) -> int:
    return pair[0]
