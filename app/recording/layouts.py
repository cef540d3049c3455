"""Where each fingertip sensor sits, for the spatial heat maps.

WTS-FT: the 4 × 8 cell matrix of ``drivers.base`` (``WTS_COLS`` wide,
``WTS_ROWS`` long, row-major, x fastest).

BioTac SP: graspapp's own 2-D layout of the 24 electrodes, a flattened view
of the fingertip seen from its pad, base at the bottom, tip at the top (mm):
two mirrored sides of ten (E1–E10 on the left, E11–E20 the mirror images on
the right) and four on the centre line (E21–E24). It is plausible, not
SynTouch's drawing; it only has to keep neighbours next to each other so a
press shows as a patch.
"""

from __future__ import annotations

import numpy as np

from drivers.base import WTS_COLS, WTS_ROWS

_LEFT_SIDE_MM: tuple[tuple[float, float], ...] = (
    (-7.0, 3.0), (-7.0, 7.0), (-7.0, 11.0), (-7.0, 15.0),   # E1..E4 the outer column, base to tip
    (-4.5, 5.0), (-4.5, 9.0), (-4.5, 13.0), (-4.5, 17.0),   # E5..E8 the inner column
    (-5.5, 20.0), (-2.5, 21.5),                              # E9, E10 round the tip
)
_CENTRE_MM: tuple[tuple[float, float], ...] = ((0.0, 6.0), (0.0, 10.0), (0.0, 14.0), (0.0, 18.0))

BIOTAC_ELECTRODE_XY_MM: np.ndarray = np.array(
    [*_LEFT_SIDE_MM, *((-x, y) for x, y in _LEFT_SIDE_MM), *_CENTRE_MM], dtype=float
)
"""(24, 2): x across the pad, y from base to tip, for E1..E24 in order."""

BIOTAC_OUTLINE_MM = (0.0, 12.0, 19.0, 26.0)
"""Centre x, centre y, width and height of the ellipse drawn as the fingertip (mm)."""


def wts_grid(values: np.ndarray) -> np.ndarray:
    """The 32 cell values as the (WTS_ROWS, WTS_COLS) matrix, row 0 first."""
    values = np.asarray(values)
    if values.shape != (WTS_ROWS * WTS_COLS,):
        raise ValueError(f"a WTS-FT frame has {WTS_ROWS * WTS_COLS} cells, got shape {values.shape}")
    return values.reshape(WTS_ROWS, WTS_COLS)
