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

from collections.abc import Mapping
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


class BiotacModel:
    """The signal model of one BioTac SP (see the module docstring)."""

    def __init__(self, cfg: Mapping[str, Any], rng: np.random.Generator) -> None:
        self._cfg = cfg
        self._rng = rng
        lo, hi = cfg["electrode_rest_counts"]
        self._rest = rng.uniform(lo, hi, 24)
        self._sigma2 = 2.0 * (cfg["electrode_spread_mm"] / 1000.0) ** 2
        self._temp = float(cfg["skin_start_temp_c"])
        self._prev_force = 0.0
        self._prev_temp = self._temp

    def frame(self, contacts: SkinContacts, dt_s: float) -> np.ndarray:
        """The 54 words of one frame, given the contacts now and the time since the last frame."""
        cfg, rng = self._cfg, self._rng
        out = np.empty(54)
        force = contacts.total_n
        if contacts.force_n.size:
            d2 = ((ELECTRODES[:, None, :] - contacts.pos[None, :, :]) ** 2).sum(axis=2)
            local = (np.exp(-d2 / self._sigma2) * contacts.force_n[None, :]).sum(axis=1)
        else:
            local = np.zeros(24)
        span = self._rest - cfg["electrode_floor_counts"]
        electrodes = self._rest - span * (1.0 - np.exp(-local / cfg["electrode_saturation_n"]))
        out[list(BIOTAC_ELECTRODE_SLOTS)] = electrodes + rng.normal(0.0, cfg["electrode_noise_counts"], 24)

        knee = cfg["pdc_knee_n"]
        pdc = (cfg["pdc_rest_counts"] + cfg["pdc_counts_per_n"] * min(force, knee)
               + cfg["pdc_counts_per_n_above_knee"] * max(force - knee, 0.0))
        out[BIOTAC_PDC_SLOT] = pdc + rng.normal(0.0, cfg["pdc_noise_counts"])

        rate = (force - self._prev_force) / max(dt_s, 1e-6)
        self._prev_force = force
        slip = float(np.max(contacts.slip_m_s[contacts.force_n > 0.02], initial=0.0))
        n = len(BIOTAC_PAC_SLOTS)
        decay = np.exp(-np.arange(n) / 6.0)
        pac = (cfg["pac_rest_counts"] + cfg["pac_counts_per_n_s"] * rate * decay
               + rng.normal(0.0, 1.0, n) * (cfg["pac_slip_counts_per_m_s"] * slip)
               + rng.normal(0.0, cfg["pac_noise_counts"], n))
        out[list(BIOTAC_PAC_SLOTS)] = pac

        touching = min(force / 1.0, 1.0)
        ambient, core = cfg["ambient_temp_c"], cfg["skin_start_temp_c"]
        dtemp = (cfg["contact_heat_rate_per_s"] * touching * (ambient - self._temp)
                 + cfg["core_heat_rate_per_s"] * (core - self._temp)) * dt_s
        self._temp += dtemp
        heat_rate = dtemp / max(dt_s, 1e-6)
        out[BIOTAC_TDC_SLOT] = (cfg["tdc_rest_counts"] + cfg["tdc_counts_per_k"] * (self._temp - core)
                                + rng.normal(0.0, cfg["thermal_noise_counts"]))
        out[BIOTAC_TAC_SLOT] = (cfg["tac_rest_counts"] - cfg["tac_counts_per_k_s"] * heat_rate
                                + rng.normal(0.0, cfg["thermal_noise_counts"]))
        return np.clip(np.round(out), 0, 4095).astype(np.uint16)
