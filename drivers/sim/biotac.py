"""Simulated SynTouch BioTac SP: 24 electrodes, PDC, PAC, TDC and TAC from the skin's contacts.

Geometry (skin body frame, m: x along the finger, y across, z the palmar
normal): the skin is an ellipsoid of 26 × 20 × 25 mm centred at
``SKIN_CENTRE``. No public 3-D electrode coordinates exist for the SP, so
the layout follows its published description — two mirrored sides of ten
plus four on the centre line — placed on the palmar half of the ellipsoid:

- E1–E10 on the +y side: an inner row (y = 0.45·b) of five, E1..E5 from the
  tip back, and an outer row (y = 0.8·b) of five, E6..E10;
- E11–E20 the mirror images on the −y side (E11 mirrors E1 …);
- E21–E24 on the centre line (y = 0), tip to base.

Signals per frame (all 12-bit counts, seeded Gaussian noise on each):

- electrode *i* falls with the local force ``L_i = Σ F_c · exp(−d_ic² / 2σ²)``
  (contact forces F_c at distances d_ic): ``E_i = rest_i − (rest_i − floor) ·
  (1 − exp(−L_i / saturation))`` — impedance rises as the skin squeezes the
  fluid thin over that electrode; per-electrode resting values are seeded
  in ``electrode_rest_counts``;
- PDC rises linearly with the total normal force up to ``pdc_knee_n``
  (the skin reaching the core), much flatter above;
- PAC (27 samples a frame, 2.2 kHz): the high-passed pressure — a transient
  proportional to the force rate, decaying through the frame — plus
  vibration whose amplitude grows with the slip speed of the touched
  surface over the skin;
- TDC follows the skin temperature (heated core, cooled by touched objects),
  TAC its rate of change (heat flux).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from drivers.base import (
    BIOTAC_ELECTRODE_SLOTS,
    BIOTAC_FRAME_RATE_HZ,
    BIOTAC_PAC_SLOTS,
    BIOTAC_PDC_SLOT,
    BIOTAC_TAC_SLOT,
    BIOTAC_TDC_SLOT,
)
from drivers.sim.skin import SkinContacts

SKIN_CENTRE = np.array([0.011, 0.0, 0.003])
SKIN_SEMI_AXES = np.array([0.013, 0.010, 0.0125])
FRAME_S = 1.0 / BIOTAC_FRAME_RATE_HZ


def electrode_positions() -> np.ndarray:
    """(24, 3) electrode positions (m) on the palmar half of the skin ellipsoid."""
    a, b, c = SKIN_SEMI_AXES
    along = np.array([0.62, 0.32, 0.02, -0.28, -0.58])  # × a, tip (+x) to base
    rows: list[tuple[float, float]] = []
    for side in (1.0, -1.0):
        rows += [(u, side * 0.45) for u in along]
        rows += [(u, side * 0.8) for u in along]
    rows += [(u, 0.0) for u in (0.7, 0.3, -0.1, -0.5)]
    out = []
    for u, v in rows:
        x, y = u * a, v * b
        z = c * np.sqrt(max(1.0 - u * u - v * v, 0.0))
        out.append(SKIN_CENTRE + np.array([x, y, z]))
    return np.array(out)


ELECTRODES = electrode_positions()


_ELECTRODE_SLOTS = np.array(BIOTAC_ELECTRODE_SLOTS)
_PAC_SLOTS = np.array(BIOTAC_PAC_SLOTS)
_N_PAC = len(BIOTAC_PAC_SLOTS)
_PAC_DECAY = np.exp(-np.arange(_N_PAC) / 6.0)
"""The pressure transient's shape through a frame (decays in ≈ 3 ms at 2.2 kHz)."""


class BiotacModel:
    """The signal model of one BioTac SP (see the module docstring)."""

    def __init__(self, cfg: Mapping[str, Any], rng: np.random.Generator) -> None:
        self._rng = rng
        lo, hi = cfg["electrode_rest_counts"]
        self._rest = rng.uniform(lo, hi, 24)
        self._span = self._rest - float(cfg["electrode_floor_counts"])
        self._sigma2 = 2.0 * (cfg["electrode_spread_mm"] / 1000.0) ** 2
        self._sat = float(cfg["electrode_saturation_n"])
        # One draw per frame: electrodes, PDC, the PAC vibration's unit carrier, PAC noise, TDC/TAC.
        self._noise_scale = np.concatenate([
            np.full(24, float(cfg["electrode_noise_counts"])), [float(cfg["pdc_noise_counts"])],
            np.ones(_N_PAC), np.full(_N_PAC, float(cfg["pac_noise_counts"])),
            np.full(2, float(cfg["thermal_noise_counts"]))])
        self._n_noise = self._noise_scale.size
        self._pdc = (float(cfg["pdc_rest_counts"]), float(cfg["pdc_counts_per_n"]), float(cfg["pdc_knee_n"]),
                     float(cfg["pdc_counts_per_n_above_knee"]))
        self._pac = (float(cfg["pac_rest_counts"]), float(cfg["pac_counts_per_n_s"]),
                     float(cfg["pac_slip_counts_per_m_s"]))
        self._thermal = (float(cfg["ambient_temp_c"]), float(cfg["skin_start_temp_c"]),
                         float(cfg["contact_heat_rate_per_s"]), float(cfg["core_heat_rate_per_s"]),
                         float(cfg["tdc_rest_counts"]), float(cfg["tdc_counts_per_k"]),
                         float(cfg["tac_rest_counts"]), float(cfg["tac_counts_per_k_s"]))
        self._temp = float(cfg["skin_start_temp_c"])
        self._prev_force = 0.0

    def frame(self, contacts: SkinContacts, dt_s: float) -> np.ndarray:
        """The 54 words of one frame, given the contacts now and the time since the last frame."""
        noise = self._rng.standard_normal(self._n_noise) * self._noise_scale
        out = np.empty(54)
        forces = contacts.force_n
        force = float(forces.sum())
        if forces.size:
            d2 = ((ELECTRODES[:, None, :] - contacts.pos[None, :, :]) ** 2).sum(axis=2)
            local = np.exp(-d2 / self._sigma2) @ forces
            out[_ELECTRODE_SLOTS] = self._rest - self._span * (1.0 - np.exp(-local / self._sat)) + noise[:24]
        else:
            out[_ELECTRODE_SLOTS] = self._rest + noise[:24]

        rest, gain, knee, gain_above = self._pdc
        out[BIOTAC_PDC_SLOT] = (rest + gain * min(force, knee) + gain_above * max(force - knee, 0.0)
                                + noise[24])

        rate = (force - self._prev_force) / max(dt_s, 1e-6)
        self._prev_force = force
        slip = float(np.max(contacts.slip_m_s[forces > 0.02], initial=0.0)) if forces.size else 0.0
        pac_rest, pac_gain, slip_gain = self._pac
        vibration = noise[25:25 + _N_PAC] * (slip_gain * slip)
        out[_PAC_SLOTS] = pac_rest + pac_gain * rate * _PAC_DECAY + vibration + noise[25 + _N_PAC:25 + 2 * _N_PAC]

        ambient, core, contact_rate, core_rate, tdc_rest, tdc_gain, tac_rest, tac_gain = self._thermal
        touching = min(force, 1.0)  # fraction of the skin's contact patch in use, saturating at 1 N
        dtemp = (contact_rate * touching * (ambient - self._temp) + core_rate * (core - self._temp)) * dt_s
        self._temp += dtemp
        out[BIOTAC_TDC_SLOT] = tdc_rest + tdc_gain * (self._temp - core) + noise[-2]
        out[BIOTAC_TAC_SLOT] = tac_rest - tac_gain * dtemp / max(dt_s, 1e-6) + noise[-1]
        # Round and clip to 12 bits in place (np.clip's wrapper costs more than the work here).
        np.round(out, out=out)
        np.maximum(out, 0.0, out=out)
        np.minimum(out, 4095.0, out=out)
        return out.astype(np.uint16)

    def frames(self, batch: Sequence[SkinContacts], dt_s: float) -> np.ndarray:
        """``frame`` for several consecutive frames ``dt_s`` apart: (k, 54) uint16 (see ``frames_of``)."""
        return frames_of([self], [batch], dt_s)[0]


def frames_of(models: Sequence[BiotacModel], batches: Sequence[Sequence[SkinContacts]],
              dt_s: float) -> list[np.ndarray]:
    """``models[j].frame(c, dt_s)`` on each ``c`` of ``batches[j]`` in order, for several fingers at
    once: one (k_j, 54) uint16 array per finger, bit-identical to the per-frame calls.

    Each finger's noise is one draw of (k_j, 79) from its own generator (the same numbers as
    k_j draws of 79); the scalar signals (PDC, the PAC transient, the thermal state) are
    advanced frame by frame in Python floats with ``frame``'s arithmetic; the array work
    (electrodes, PAC, rounding) runs once over all frames, electrode kernels of frames with
    the same number of contacts stacked (n, 24, m) into one ``matmul`` (the same sums as
    ``frame``'s (24, m) @ (m,)).
    """
    sizes = [len(b) for b in batches]
    total = sum(sizes)
    if total == 0:
        return [np.zeros((0, 54), dtype=np.uint16) for _ in sizes]
    flat = [c for b in batches for c in b]
    owner = [j for j, n in enumerate(sizes) for _ in range(n)]
    noise = np.concatenate([m._rng.standard_normal((n, m._n_noise)) * m._noise_scale
                            for m, n in zip(models, sizes, strict=True) if n])
    out = np.empty((total, 54))
    rest = np.stack([models[j]._rest for j in owner])
    span = np.stack([models[j]._span for j in owner])
    # Electrodes: the local force of every frame with contacts, grouped by contact count.
    local = np.zeros((total, 24))
    touched = np.zeros(total, dtype=bool)
    by_size: dict[int, list[int]] = {}
    for i, c in enumerate(flat):
        if c.force_n.size:
            by_size.setdefault(c.force_n.size, []).append(i)
    sigma2 = np.array([models[j]._sigma2 for j in owner])
    sat = np.array([models[j]._sat for j in owner])
    for rows in by_size.values():
        pos = np.stack([flat[i].pos for i in rows])  # (n, m, 3)
        f = np.stack([flat[i].force_n for i in rows])  # (n, m)
        dx = ELECTRODES[None, :, None, 0] - pos[:, None, :, 0]
        dy = ELECTRODES[None, :, None, 1] - pos[:, None, :, 1]
        dz = ELECTRODES[None, :, None, 2] - pos[:, None, :, 2]
        # frame's ((e − p)²).sum over x, y, z = (dx² + dy²) + dz², then exp(−d²/2σ²).
        kernel = np.exp(-(dx * dx + dy * dy + dz * dz) / sigma2[rows][:, None, None])
        local[rows] = np.matmul(kernel, f[:, :, None])[:, :, 0]
        touched[rows] = True
    squeezed = rest - span * (1.0 - np.exp(-local / sat[:, None])) + noise[:, :24]
    out[:, _ELECTRODE_SLOTS] = np.where(touched[:, None], squeezed, rest + noise[:, :24])

    # The scalar signals, frame by frame (each finger's state runs through its frames in order).
    pdc = np.empty(total)
    pac_scale = np.empty(total)  # pac_gain · rate
    vib_scale = np.empty(total)  # slip_gain · slip
    pac_rest = np.empty(total)
    tdc = np.empty(total)
    tac = np.empty(total)
    guard = max(dt_s, 1e-6)
    for i, c in enumerate(flat):
        model = models[owner[i]]
        forces = c.force_n
        force = float(forces.sum())
        p_rest, gain, knee, gain_above = model._pdc
        pdc[i] = p_rest + gain * min(force, knee) + gain_above * max(force - knee, 0.0)
        rate = (force - model._prev_force) / guard
        model._prev_force = force
        slip = float(np.max(c.slip_m_s[forces > 0.02], initial=0.0)) if forces.size else 0.0
        pac_rest[i], pac_gain, slip_gain = model._pac
        pac_scale[i] = pac_gain * rate
        vib_scale[i] = slip_gain * slip
        ambient, core, contact_rate, core_rate, tdc_rest, tdc_gain, tac_rest, tac_gain = model._thermal
        touching = min(force, 1.0)
        dtemp = (contact_rate * touching * (ambient - model._temp) + core_rate * (core - model._temp)) * dt_s
        model._temp += dtemp
        tdc[i] = tdc_rest + tdc_gain * (model._temp - core)
        tac[i] = tac_rest - tac_gain * dtemp / guard
    out[:, BIOTAC_PDC_SLOT] = pdc + noise[:, 24]
    vibration = noise[:, 25:25 + _N_PAC] * vib_scale[:, None]
    out[:, _PAC_SLOTS] = (pac_rest[:, None] + pac_scale[:, None] * _PAC_DECAY + vibration
                          + noise[:, 25 + _N_PAC:25 + 2 * _N_PAC])
    out[:, BIOTAC_TDC_SLOT] = tdc + noise[:, -2]
    out[:, BIOTAC_TAC_SLOT] = tac + noise[:, -1]
    np.round(out, out=out)
    np.maximum(out, 0.0, out=out)
    np.minimum(out, 4095.0, out=out)
    counts = out.astype(np.uint16)
    bounds = np.cumsum([0, *sizes]).tolist()
    return [counts[bounds[j]:bounds[j + 1]] for j in range(len(sizes))]
