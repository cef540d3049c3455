"""Simulated Weiss WTS-FT: a 4 × 8 pressure-cell matrix on the pad's flat face.

Geometry (skin body frame, m): the pad is a box ``size_mm`` = (length along
the finger, width, thickness) whose flat sensing face looks along +z; the
cells (pitch ``cell_pitch_mm``) are centred on that face, ``WTS_COLS`` across
the finger (device x) and ``WTS_ROWS`` along it (device y, row 0 at the
finger's base), row-major with x fastest as the device sends them.

Only contacts on the face count: a contact whose point lies outside the
cell area, or whose normal is more than ``face_angle_deg`` off the face
normal (the pad's edges and sides), produces nothing — the real sensor has
no edge sensitivity. A flat surface pressed on the face reaches MuJoCo as
the corners of the touching patch, a cylinder lying across it as the two
ends of the touching line: three or more face contacts from one geom spread
their force uniformly over the rectangle they span, two spread it evenly
along the segment between them, and each point load is spread as a
Gaussian pressure (σ = ``cell_spread_mm``, the rubber cover spreading it).
A cell reads ``counts_per_kPa · (p − threshold)`` above its threshold, 0
below, plus seeded noise, clipped to 12 bits.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections.abc import Mapping
from typing import Any

import numpy as np

from drivers.base import WTS_COLS, WTS_ROWS
from drivers.sim.skin import SkinContacts

FRAME_S = 1.0 / 400.0
_LINE_SAMPLES = 12
_LINE_S = np.linspace(0.0, 1.0, _LINE_SAMPLES)[:, None]
INSET_X_M, INSET_Z_M = 0.004, 0.002
"""The pad box starts this far behind the skin body origin along x and below it along z."""


def pad_geometry(cfg: Mapping[str, Any]) -> tuple[np.ndarray, float, np.ndarray]:
    """(32, 2) cell centres (x, y m), the face height z (m), and the face's half extents (m)."""
    length, width, thick = (v / 1000.0 for v in cfg["size_mm"])
    pitch = cfg["cell_pitch_mm"] / 1000.0
    centre_x = length / 2.0 - INSET_X_M
    face_z = thick - INSET_Z_M
    rows = (np.arange(WTS_ROWS) - (WTS_ROWS - 1) / 2.0) * pitch + centre_x
    cols = (np.arange(WTS_COLS) - (WTS_COLS - 1) / 2.0) * pitch
    yy, xx = np.meshgrid(rows, cols, indexing="ij")  # row-major, device x (across) fastest
    centres = np.column_stack([yy.ravel(), xx.ravel()])
    half = np.array([WTS_ROWS * pitch / 2.0, WTS_COLS * pitch / 2.0])
    return centres, face_z, np.array([centre_x, 0.0, *half])


class WtsModel:
    """The signal model of one WTS-FT (see the module docstring)."""

    def __init__(self, cfg: Mapping[str, Any], rng: np.random.Generator) -> None:
        self._cfg = cfg
        self._rng = rng
        self._cells, self._face_z, area = pad_geometry(cfg)
        self._centre_x = area[0]
        # Cell centres along the finger (one per row) and across it (one per column), ascending.
        self._row_x = self._cells[::WTS_COLS, 0].tolist()
        self._col_y = self._cells[:WTS_COLS, 1].tolist()
        length, width, _ = (v / 1000.0 for v in cfg["size_mm"])
        self._face_half = np.array([length / 2.0, width / 2.0])
        self._cos_max = float(np.cos(np.deg2rad(cfg["face_angle_deg"])))
        self._sigma2 = 2.0 * (cfg["cell_spread_mm"] / 1000.0) ** 2
        self._gain = float(cfg["cell_counts_per_kpa"])
        self._threshold = float(cfg["cell_threshold_kpa"])
        self._noise = float(cfg["cell_noise_counts"])

    def face_mask(self, contacts: SkinContacts) -> np.ndarray:
        """Which contacts press the flat face (the rest touch edges or sides)."""
        if contacts.force_n.size == 0:
            return np.zeros(0, dtype=bool)
        p = contacts.pos
        on_face = ((np.abs(p[:, 0] - self._centre_x) <= self._face_half[0] + 0.5e-3)
                   & (np.abs(p[:, 1]) <= self._face_half[1] + 0.5e-3))
        on_face &= contacts.normal[:, 2] >= self._cos_max  # facing
        on_face &= p[:, 2] >= self._face_z - 2e-3  # near the face
        return on_face

    def pressures_kpa(self, contacts: SkinContacts) -> np.ndarray:
        """Pressure (kPa) on each of the 32 cells."""
        mask = self.face_mask(contacts)
        if not mask.any():
            return np.zeros(len(self._cells))
        return self._pressures(contacts.pos[mask, :2], contacts.force_n[mask], contacts.other[mask])

    def _pressures(self, pts: np.ndarray, f: np.ndarray, other: np.ndarray) -> np.ndarray:
        pressure = np.zeros(len(self._cells))
        loads: list[tuple[np.ndarray, np.ndarray]] = []  # point loads: positions (k, 2), forces (k,)
        groups = other.tolist()
        single = len(groups) == 1 or min(groups) == max(groups)
        for g in set(groups):
            # One touching geom (the usual case): every contact is in its group.
            gp, gf = (pts, f) if single else (pts[other == g], f[other == g])
            count = len(gf)
            if count >= 3:
                (lx, ly), (hx, hy) = gp.min(axis=0).tolist(), gp.max(axis=0).tolist()
                area = max(hx - lx, 1e-3) * max(hy - ly, 1e-3)
                # The cells inside the patch's rectangle (a block of the row-major grid).
                r0, r1 = bisect_left(self._row_x, lx - 1e-4), bisect_right(self._row_x, hx + 1e-4)
                c0, c1 = bisect_left(self._col_y, ly - 1e-4), bisect_right(self._col_y, hy + 1e-4)
                if r0 < r1 and c0 < c1:
                    pressure.reshape(WTS_ROWS, WTS_COLS)[r0:r1, c0:c1] += gf.sum() / area
            elif count == 2:
                a, b = gp
                loads.append((a + _LINE_S * (b - a), np.full(_LINE_SAMPLES, gf.sum() / _LINE_SAMPLES)))
            else:
                loads.append((gp, gf))
        if loads:
            where = loads[0][0] if len(loads) == 1 else np.concatenate([p for p, _ in loads])
            force = loads[0][1] if len(loads) == 1 else np.concatenate([q for _, q in loads])
            d2 = ((self._cells[:, None, :] - where[None, :, :]) ** 2).sum(axis=2)
            # Gaussian density (1/m², integrates to 1) times each load.
            pressure += np.exp(-d2 / self._sigma2) @ force / (np.pi * self._sigma2)
        return pressure / 1000.0

    def frame(self, contacts: SkinContacts) -> np.ndarray:
        if contacts.force_n.size == 0:
            return np.zeros(len(self._cells), dtype=np.uint16)  # below threshold everywhere: no noise
        mask = self.face_mask(contacts)
        if not mask.any():
            return np.zeros(len(self._cells), dtype=np.uint16)  # only edges touched: nothing to feel
        p = self._pressures(contacts.pos[mask, :2], contacts.force_n[mask], contacts.other[mask])
        counts = self._gain * np.maximum(p - self._threshold, 0.0)
        lit = counts > 0
        n_lit = int(np.count_nonzero(lit))
        if n_lit == 0:
            return np.zeros(len(self._cells), dtype=np.uint16)
        counts[lit] += self._rng.standard_normal(n_lit) * self._noise
        # Round and clip to 12 bits in place (np.clip's wrapper costs more than the work here).
        np.round(counts, out=counts)
        np.maximum(counts, 0.0, out=counts)
        np.minimum(counts, 4095.0, out=counts)
        return counts.astype(np.uint16)
