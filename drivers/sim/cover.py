"""The WTS-FT's compliant cover as an elastic (Winkler) layer of small elements.

A silicone cover of thickness t and modulus E pressed by a surface carries, at each point of the
face, a pressure that follows the local compression: p = (E / t) · δ (a Winkler foundation: the
cover's columns act as independent springs, which holds when the contact patch is wider than the
cover is thick). Here the face is tiled by ``cover_grid`` = [along, across] elements, each a thin
box in its own body on a slide along the face normal, with the stiffness of its column of cover,
k = E · A / t, and a hard stop after ``cover_travel_fraction`` · t. A face pressed at an angle then
compresses the elements under its low side and not the others: several contacts over a patch, a
pressure that grows with the compression, and a moment against turning, as a real cover gives.

The elements' inertia along the normal (an armature) is chosen for the integrator, not from the
cover's mass (about 1 g in all, which would ring at tens of kHz): each element's spring rings at
``ELEMENT_OMEGA_RAD_S``, inside what a 2 ms explicit spring step keeps stable, and is damped at
``ELEMENT_DAMPING_RATIO``. Both are well above the grasp's dynamics (the 10 ms control tick), so
the cover behaves quasi-statically, as the real one does.
"""

from __future__ import annotations

import numpy as np

from drivers.sim import wts
from drivers.sim.config import SimWts

ELEMENT_OMEGA_RAD_S = 700.0
"""Each element's natural frequency: ω · dt = 1.4 at the 2 ms step (the explicit spring's limit is 2)."""
ELEMENT_DAMPING_RATIO = 0.5
"""Silicone is lossy; at 0.5 an element settles within two or three physics steps."""
COVER_MASS_KG_PER_M3 = 1100.0
"""Silicone rubber's density (1.1-1.2 g/cm³)."""
ELEMENT_GAP_M = 0.1e-3
"""Between neighbouring elements' boxes: a box-on-face contact sits at the box's corners, and without
the gap a corner shared by two elements would be read as the neighbour's (``WtsModel.element_of``)."""


def element_layout(cfg: SimWts) -> tuple[np.ndarray, np.ndarray]:
    """((n, 2) element centres x, y in the skin body's frame, m; (3,) an element's half sizes, m),
    row-major along the pad, then across."""
    along, across = cfg.cover_grid
    length, width, _ = (v / 1000.0 for v in cfg.size_mm)
    dx, dy = length / along, width / across
    xs = -wts.INSET_X_M + dx * (np.arange(along) + 0.5)
    ys = -width / 2.0 + dy * (np.arange(across) + 0.5)
    xx, yy = np.meshgrid(xs, ys, indexing="ij")
    half = np.array([dx / 2.0, dy / 2.0, cfg.cover_thickness_mm / 2000.0])
    return np.column_stack([xx.ravel(), yy.ravel()]), half


def element_stiffness_n_per_m(cfg: SimWts) -> float:
    """One element's column of cover: E · A / t (N/m)."""
    _, half = element_layout(cfg)
    area = 4.0 * half[0] * half[1]
    return cfg.cover_modulus_mpa * 1e6 * area / (cfg.cover_thickness_mm / 1000.0)


def element_names(finger: str, cfg: SimWts) -> list[str]:
    """The elements' geom (and body, and joint) names, in ``element_layout``'s order."""
    if not cfg.has_cover:
        return []
    along, across = cfg.cover_grid
    return [f"{finger}_cover_{i}_{j}" for i in range(along) for j in range(across)]


def elements_xml(finger: str, cfg: SimWts, collision_attrs: str) -> str:
    """The elements' bodies, children of the skin body: each box's top is the pad's sensing face at
    rest (the face's height of ``wts.pad_geometry``)."""
    centres, half = element_layout(cfg)
    k = element_stiffness_n_per_m(cfg)
    armature = k / ELEMENT_OMEGA_RAD_S ** 2
    damping = 2.0 * ELEMENT_DAMPING_RATIO * k / ELEMENT_OMEGA_RAD_S
    travel = cfg.cover_travel_fraction * cfg.cover_thickness_mm / 1000.0
    mass = COVER_MASS_KG_PER_M3 * 8.0 * float(np.prod(half))
    inertia = mass * 1e-6
    z = cfg.size_mm[2] / 1000.0 - wts.INSET_Z_M - half[2]
    gap = ELEMENT_GAP_M / 2.0
    out = []
    for name, (x, y) in zip(element_names(finger, cfg), centres, strict=True):
        out.append(
            f'<body name="{name}" pos="{x:.6g} {y:.6g} {z:.6g}">'
            f'<inertial pos="0 0 0" mass="{mass:.6g}" diaginertia="{inertia:.3g} {inertia:.3g} {inertia:.3g}"/>'
            f'<joint name="{name}" type="slide" axis="0 0 1" range="{-travel:.6g} 0" limited="true" '
            f'solreflimit="0.004 1" stiffness="{k:.6g}" springref="0" damping="{damping:.6g}" '
            f'armature="{armature:.6g}"/>'
            f'<geom name="{name}" type="box" size="{half[0] - gap:.6g} {half[1] - gap:.6g} {half[2]:.6g}" '
            f'rgba=".2 .2 .2 1" {collision_attrs} condim="4"/>'
            '</body>')
    return "".join(out)
