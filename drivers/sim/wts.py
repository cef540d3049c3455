"""Simulated Weiss WTS-FT: a 4 × 8 pressure-cell matrix on the pad's flat face.

Geometry (skin body frame, m): the pad is a box ``size_mm`` = (length along
the finger, width, thickness) whose flat sensing face looks along +z; the
cells (pitch ``cell_pitch_mm``) are centred on that face, ``WTS_COLS`` across
the finger (device x) and ``WTS_ROWS`` along it (device y, row 0 at the
finger's base), row-major with x fastest as the device sends them.

Only the face feels: a contact whose normal is more than ``face_angle_deg``
off the face normal (the pad's edges and sides) produces nothing — the real
sensor has no edge sensitivity. A facing contact beyond the face's outline or
sunk below it (the pad's edge pressed into a soft wall) loads the face where
the touching surface overlaps it, or nowhere if it does not reach the face
(``WtsModel.face_points``). A flat surface pressed on the face reaches MuJoCo as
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
from collections.abc import Sequence

import numpy as np

from drivers.base import WTS_COLS, WTS_ROWS
from drivers.sim.config import SimWts
from drivers.sim.skin import FlatContacts, SkinContacts

FRAME_S = 1.0 / 400.0
_LINE_SAMPLES = 12
_LINE_S = np.linspace(0.0, 1.0, _LINE_SAMPLES)[:, None]
INSET_X_M, INSET_Z_M = 0.004, 0.002
"""The pad box starts this far behind the skin body origin along x and below it along z."""


def pad_geometry(cfg: SimWts) -> tuple[np.ndarray, float, np.ndarray]:
    """(32, 2) cell centres (x, y m), the face height z (m), and the face's half extents (m)."""
    length, width, thick = (v / 1000.0 for v in cfg.size_mm)
    pitch = cfg.cell_pitch_mm / 1000.0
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

    def __init__(self, cfg: SimWts, rng: np.random.Generator) -> None:
        self._rng = rng
        self._cells, self._face_z, area = pad_geometry(cfg)
        self._centre_x = area[0]
        # Cell centres along the finger (one per row) and across it (one per column), ascending.
        self._row_x = self._cells[::WTS_COLS, 0].tolist()
        self._col_y = self._cells[:WTS_COLS, 1].tolist()
        length, width, _ = (v / 1000.0 for v in cfg.size_mm)
        self._face_half = np.array([length / 2.0, width / 2.0])
        self._cos_max = float(np.cos(np.deg2rad(cfg.face_angle_deg)))
        self._sigma2 = 2.0 * (cfg.cell_spread_mm / 1000.0) ** 2
        self._gain = float(cfg.cell_counts_per_kpa)
        self._threshold = float(cfg.cell_threshold_kpa)
        self._noise = float(cfg.cell_noise_counts)
        self._cell_x = self._cells[:, 0].copy()
        self._cell_y = self._cells[:, 1].copy()
        self._norm = np.pi * self._sigma2

    def face_points(self, pos: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Which contacts press the flat face, and where on it (n, 2) each one's load sits.

        A contact on the face loads the face where it is. A facing contact just off it (past the
        face's outline, or sunk below it into a soft wall: the plastic cup, the bottle) loads the
        face where the object's surface overlaps it: the surface is taken as the plane through the
        contact point with the contact's normal, which crosses the face at the outline with depth
        ``δ`` and reaches ``δ / sin θ`` inward (θ the normal's tilt off the face normal). Under an
        elastic cover the pressure there falls linearly from the outline to 0 (Winkler), so the
        load sits at a third of that strip from the outline. A contact whose plane does not reach
        the face (a side or a rounded corner) gives nothing: the real sensor has no edge
        sensitivity.
        """
        if pos.shape[0] == 0:
            return np.zeros(0, dtype=bool), np.zeros((0, 2))
        hx, hy = self._face_half
        cx, face_z = self._centre_x, self._face_z
        facing = normal[:, 2] >= self._cos_max
        inside = (np.abs(pos[:, 0] - cx) <= hx + 0.5e-3) & (np.abs(pos[:, 1]) <= hy + 0.5e-3)
        on_face = facing & inside & (pos[:, 2] >= face_z - 2e-3)
        pts = pos[:, :2]
        edge = facing & ~on_face
        if not edge.any():
            return on_face, pts
        pts = pts.copy()
        e = np.flatnonzero(edge)
        p, n = pos[e], normal[e]
        outline = np.column_stack([np.clip(p[:, 0], cx - hx, cx + hx), np.clip(p[:, 1], -hy, hy)])
        depth = (outline[:, 0] - p[:, 0]) * n[:, 0] + (outline[:, 1] - p[:, 1]) * n[:, 1] + (face_z - p[:, 2]) * n[:, 2]
        tilt = np.hypot(n[:, 0], n[:, 1])
        reach = np.minimum(depth / np.maximum(tilt, 1e-9), 2.0 * max(hx, hy))
        inward = -n[:, :2] / np.maximum(tilt, 1e-9)[:, None]
        load = outline + inward * (reach / 3.0)[:, None]
        pts[e, 0] = np.clip(load[:, 0], cx - hx, cx + hx)
        pts[e, 1] = np.clip(load[:, 1], -hy, hy)
        on_face[e] = depth > 0.0
        return on_face, pts

    def _pressures(self, pts: np.ndarray, f: np.ndarray, other: np.ndarray) -> np.ndarray:
        pressure = np.zeros(len(self._cells))
        loads = self._group_loads(pts, f, other, pressure)  # point loads: positions (k, 2), forces (k,)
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
        mask, pts = self.face_points(contacts.pos, contacts.normal)
        if not mask.any():
            return np.zeros(len(self._cells), dtype=np.uint16)  # only edges touched: nothing to feel
        p = self._pressures(pts[mask], contacts.force_n[mask], contacts.other[mask])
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

    def _group_loads(self, pts: np.ndarray, f: np.ndarray, other: np.ndarray,
                     pressure: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Group one frame's face contacts by touching geom: patches (≥ 3 contacts) go straight into
        ``pressure`` (one frame's row, Pa) over the cells they span; lines (2) and points (1) are
        returned as point loads, positions (k, 2) and forces (k,), for the Gaussian spread."""
        loads: list[tuple[np.ndarray, np.ndarray]] = []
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
        return loads


def frames_from(models: Sequence[WtsModel], contacts: FlatContacts) -> list[np.ndarray]:
    """``models[j].frame`` on each frame a ``SkinLog`` collected of skin j, for the three fingers at
    once: one (n_frames, 32) uint16 array per finger, bit-identical to the per-frame calls (same
    arithmetic per frame, each finger's noise drawn from its own generator in frame order, as many
    draws). The models share one pad: the rig builds all three from ``sim.fingertips.wts_ft``.

    What costs here is numpy's per-call overhead on tiny arrays, so the element-wise work (face
    mask, the Gaussian kernel, thresholds, noise, rounding) runs once over all frames of all
    fingers; per frame stay only the grouping of contacts (``_group_loads``). The kernels of
    frames with the same number of point loads are stacked (n, 32, m) and multiplied in one
    ``matmul``, which gives the same sums as ``frame``'s (32, m) @ (m,) product. In the sim rig
    the batch saves 15–22 % of a can_850g WTS-FT trial's CPU time against one ``frame`` per
    finger and frame, 24–33 % with the log (bench/bench_twins.py, docs/speed.md).
    """
    sizes_k = [contacts.n_frames] * len(models)
    row, pos, normal, force, other = contacts.row, contacts.pos, contacts.normal, contacts.force_n, contacts.other
    head = models[0]
    ncell = len(head._cells)
    k = sum(sizes_k)
    mask, face_pts = head.face_points(pos, normal)  # element-wise over everything
    if not mask.any():
        return [np.zeros((n, ncell), dtype=np.uint16) for n in sizes_k]
    pressure = np.zeros((k, ncell))
    by_size: dict[int, tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]] = {}
    # Face contacts per frame (the masked contacts stay grouped by frame, in order).
    frame_of = row[mask]
    pts, fm, om = face_pts[mask], force[mask], other[mask]
    counts = np.bincount(frame_of, minlength=k)
    felt = np.flatnonzero(counts)
    starts = np.zeros(k + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    s0 = starts[felt]
    n_felt = counts[felt]
    # The usual cases, for all frames at once: one touching geom with two face contacts (a line,
    # sampled like _group_loads does) or a single contact (a point load).
    two = n_felt == 2
    if two.any():
        a_i = s0[two]
        same = om[a_i] == om[a_i + 1]
        a_i = a_i[same]
        if a_i.size:
            a, b = pts[a_i], pts[a_i + 1]
            line = a[:, None, :] + _LINE_S[None, :, :] * (b - a)[:, None, :]
            each = (fm[a_i] + fm[a_i + 1]) / _LINE_SAMPLES
            by_size[_LINE_SAMPLES] = ([felt[two][same]], [line], [np.repeat(each[:, None], _LINE_SAMPLES, axis=1)])
        two[np.flatnonzero(two)[~same]] = False  # two geoms: the general path below
    one = n_felt == 1
    if one.any():
        by_size.setdefault(1, ([], [], []))
        rows, wheres, forces = by_size[1]
        rows.append(felt[one])
        wheres.append(pts[s0[one]][:, None, :])
        forces.append(fm[s0[one]][:, None])
    # Everything else (patches, several geoms, several points) frame by frame, as _pressures does.
    for i, lo, n in zip(felt[~(one | two)].tolist(), s0[~(one | two)].tolist(), n_felt[~(one | two)].tolist(),
                        strict=True):
        loads = head._group_loads(pts[lo:lo + n], fm[lo:lo + n], om[lo:lo + n], pressure[i])
        if loads:
            where = loads[0][0] if len(loads) == 1 else np.concatenate([p for p, _ in loads])
            fl = loads[0][1] if len(loads) == 1 else np.concatenate([q for _, q in loads])
            rows, wheres, forces = by_size.setdefault(len(fl), ([], [], []))
            rows.append(np.array([i]))
            wheres.append(where[None])
            forces.append(fl[None])
    cx, cy = head._cell_x[None, :, None], head._cell_y[None, :, None]
    for rows, wheres, forces in by_size.values():
        w = wheres[0] if len(wheres) == 1 else np.concatenate(wheres)  # (n, m, 2)
        dx = cx - w[:, None, :, 0]
        dy = cy - w[:, None, :, 1]
        # _pressures' arithmetic: ((cell − load)²).sum over x, y = dx² + dy², then exp(−d²/2σ²).
        kernel = np.exp(-(dx * dx + dy * dy) / head._sigma2)  # (n, 32, m), C-contiguous blocks
        f = forces[0] if len(forces) == 1 else np.concatenate(forces)
        spread = np.matmul(kernel, f[:, :, None])[:, :, 0]
        spread /= head._norm
        pressure[rows[0] if len(rows) == 1 else np.concatenate(rows)] += spread
    # Threshold, noise and 12-bit rounding of every frame with face contacts, all fingers at once
    # (they share one pad, see the docstring); each finger's noise comes from its own
    # generator, in row-major order over its frames: frame by frame, cell by cell, as ``frame``
    # would draw it.
    p = pressure[felt] / 1000.0
    counts = head._gain * np.maximum(p - head._threshold, 0.0)
    lit = counts > 0
    lit_rows = np.count_nonzero(lit, axis=1)
    starts = np.cumsum([0, *sizes_k])
    cut = np.searchsorted(felt, starts)
    cum = np.concatenate([[0], np.cumsum(lit_rows)])
    n_lit = (cum[cut[1:]] - cum[cut[:-1]]).tolist()
    draws = [m._rng.standard_normal(n) for m, n in zip(models, n_lit, strict=True) if n]
    if draws:
        counts[lit] += (draws[0] if len(draws) == 1 else np.concatenate(draws)) * head._noise
    np.round(counts, out=counts)
    np.maximum(counts, 0.0, out=counts)
    np.minimum(counts, 4095.0, out=counts)
    res = np.zeros((k, ncell), dtype=np.uint16)
    res[felt] = counts.astype(np.uint16)
    if len(sizes_k) == 1:
        return [res]
    bounds = starts.tolist()
    return [res[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
