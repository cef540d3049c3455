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

import numpy as np

from drivers.base import (
    BIOTAC_ELECTRODE_SLOTS,
    BIOTAC_FRAME_RATE_HZ,
    BIOTAC_PAC_SLOTS,
    BIOTAC_PDC_SLOT,
    BIOTAC_TAC_SLOT,
    BIOTAC_TDC_SLOT,
)
from drivers.fingertips.biotac_sp import ELECTRODE_LAYOUT
from drivers.sim.config import SimBiotac
from drivers.sim.skin import SkinContacts

SKIN_CENTRE = np.array([0.011, 0.0, 0.003])
SKIN_SEMI_AXES = np.array([0.013, 0.010, 0.0125])
FRAME_S = 1.0 / BIOTAC_FRAME_RATE_HZ


def electrode_positions() -> np.ndarray:
    """(24, 3) electrode positions (m) on the palmar half of the skin ellipsoid (``ELECTRODE_LAYOUT``)."""
    a, b, c = SKIN_SEMI_AXES
    return np.array([SKIN_CENTRE + np.array([u * a, v * b, c * np.sqrt(max(1.0 - u * u - v * v, 0.0))])
                     for u, v in ELECTRODE_LAYOUT])


ELECTRODES = electrode_positions()


_ELECTRODE_SLOTS = np.array(BIOTAC_ELECTRODE_SLOTS)
_PAC_SLOTS = np.array(BIOTAC_PAC_SLOTS)
_N_PAC = len(BIOTAC_PAC_SLOTS)
_PAC_DECAY = np.exp(-np.arange(_N_PAC) / 6.0)
"""The pressure transient's shape through a frame (decays in ≈ 3 ms at 2.2 kHz)."""


class BiotacModel:
    """The signal model of one BioTac SP (see the module docstring)."""

    def __init__(self, cfg: SimBiotac, rng: np.random.Generator) -> None:
        self._rng = rng
        lo, hi = cfg.electrode_rest_counts
        self._rest = rng.uniform(lo, hi, 24)
        self._span = self._rest - float(cfg.electrode_floor_counts)
        self._sigma2 = 2.0 * (cfg.electrode_spread_mm / 1000.0) ** 2
        self._sat = float(cfg.electrode_saturation_n)
        # One draw per frame: electrodes, PDC, the PAC vibration's unit carrier, PAC noise, TDC/TAC.
        self._noise_scale = np.concatenate([
            np.full(24, float(cfg.electrode_noise_counts)), [float(cfg.pdc_noise_counts)],
            np.ones(_N_PAC), np.full(_N_PAC, float(cfg.pac_noise_counts)),
            np.full(2, float(cfg.thermal_noise_counts))])
        self._n_noise = self._noise_scale.size
        self._pdc = (float(cfg.pdc_rest_counts), float(cfg.pdc_counts_per_n), float(cfg.pdc_knee_n),
                     float(cfg.pdc_counts_per_n_above_knee))
        self._pac = (float(cfg.pac_rest_counts), float(cfg.pac_counts_per_n_s),
                     float(cfg.pac_slip_counts_per_m_s))
        self._thermal = (float(cfg.ambient_temp_c), float(cfg.skin_start_temp_c),
                         float(cfg.contact_heat_rate_per_s), float(cfg.core_heat_rate_per_s),
                         float(cfg.tdc_rest_counts), float(cfg.tdc_counts_per_k),
                         float(cfg.tac_rest_counts), float(cfg.tac_counts_per_k_s))
        self._temp = float(cfg.skin_start_temp_c)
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

        slip = float(np.max(contacts.slip_m_s[forces > 0.02], initial=0.0)) if forces.size else 0.0
        pdc, pac, vibration, tdc, tac = self.step_scalars(force, slip, dt_s, max(dt_s, 1e-6))
        out[BIOTAC_PDC_SLOT] = pdc + noise[24]
        out[_PAC_SLOTS] = (self._pac[0] + pac * _PAC_DECAY + noise[25:25 + _N_PAC] * vibration
                           + noise[25 + _N_PAC:25 + 2 * _N_PAC])
        out[BIOTAC_TDC_SLOT] = tdc + noise[-2]
        out[BIOTAC_TAC_SLOT] = tac + noise[-1]
        # Round and clip to 12 bits in place (np.clip's wrapper costs more than the work here).
        np.round(out, out=out)
        np.maximum(out, 0.0, out=out)
        np.minimum(out, 4095.0, out=out)
        return out.astype(np.uint16)

    def step_scalars(self, force: float, slip: float, dt_s: float,
                     guard: float) -> tuple[float, float, float, float, float]:
        """One frame of the scalar signals before noise, advancing the force and thermal state:
        PDC, pac_gain · force rate, slip_gain · slip speed, TDC, TAC (``guard`` = max(dt_s, 1e-6))."""
        p_rest, gain, knee, gain_above = self._pdc
        _, pac_gain, slip_gain = self._pac
        ambient, core, contact_rate, core_rate, tdc_rest, tdc_gain, tac_rest, tac_gain = self._thermal
        pdc = p_rest + gain * min(force, knee) + gain_above * max(force - knee, 0.0)
        pac = pac_gain * ((force - self._prev_force) / guard)
        self._prev_force = force
        touching = min(force, 1.0)  # fraction of the skin's contact patch in use, saturating at 1 N
        dtemp = (contact_rate * touching * (ambient - self._temp) + core_rate * (core - self._temp)) * dt_s
        self._temp += dtemp
        tdc = tdc_rest + tdc_gain * (self._temp - core)
        return pdc, pac, slip_gain * slip, tdc, tac_rest - tac_gain * dtemp / guard
