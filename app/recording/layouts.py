"""Where each fingertip sensor sits, for the spatial heat maps.

WTS-FT: the 4 × 8 cell matrix of ``drivers.base`` (``WTS_COLS`` wide,
``WTS_ROWS`` long, row-major, x fastest).

BioTac SP: no public electrode coordinates exist, so graspapp follows the
published description — two mirrored sides of ten plus four on the centre
line — with the same placement as the simulated BioTac (``drivers/sim/
biotac.py``), flattened to a view of the pad: tip at the top, base at the
bottom, x across the finger and y along it (mm, from the skin's centre):

- E1–E10 on one side (+x): an inner row (0.45 of the half-width) of five,
  E1..E5 from the tip back, and an outer row (0.8) of five, E6..E10;
- E11–E20 their mirror images on the other side (E11 mirrors E1 …);
- E21–E24 on the centre line, tip to base.
"""

from __future__ import annotations

import numpy as np

from drivers.base import WTS_COLS, WTS_ROWS

_HALF_LENGTH_MM, _HALF_WIDTH_MM = 13.0, 10.0  # the skin ellipsoid's semi-axes along and across the finger
_ALONG = (0.62, 0.32, 0.02, -0.28, -0.58)  # fractions of the half-length, tip to base
_CENTRE_ALONG = (0.7, 0.3, -0.1, -0.5)


def _electrodes() -> np.ndarray:
    rows = []
    for side in (1.0, -1.0):
        rows += [(side * 0.45, u) for u in _ALONG]
        rows += [(side * 0.8, u) for u in _ALONG]
    rows += [(0.0, u) for u in _CENTRE_ALONG]
    return np.array([(v * _HALF_WIDTH_MM, u * _HALF_LENGTH_MM) for v, u in rows], dtype=float)


BIOTAC_ELECTRODE_XY_MM: np.ndarray = _electrodes()
"""(24, 2): x across the pad, y along it (tip up), for E1..E24 in order (mm)."""

BIOTAC_OUTLINE_MM = (0.0, 0.0, 2 * _HALF_WIDTH_MM + 2.0, 2 * _HALF_LENGTH_MM + 2.0)
"""Centre x, centre y, width and height of the ellipse drawn as the fingertip (mm)."""


def wts_grid(values: np.ndarray) -> np.ndarray:
    """The 32 cell values as the (WTS_ROWS, WTS_COLS) matrix, row 0 first."""
    values = np.asarray(values)
    if values.shape != (WTS_ROWS * WTS_COLS,):
        raise ValueError(f"a WTS-FT frame has {WTS_ROWS * WTS_COLS} cells, got shape {values.shape}")
    return values.reshape(WTS_ROWS, WTS_COLS)
