"""The SynTouch BioTac SP: 54-word frames at ≈ 81.5 frames/s, eq. 1's low-pass filter."""

from __future__ import annotations

import numpy as np

from drivers.base import (
    BIOTAC_ELECTRODE_SLOTS,
    BIOTAC_FRAME_CHANNELS,
    BIOTAC_FRAME_RATE_HZ,
    BIOTAC_PAC_SLOTS,
    BIOTAC_PDC_SLOT,
    BIOTAC_TAC_SLOT,
    BIOTAC_TDC_SLOT,
)
from drivers.fingertips.registry import Channel, FingertipType, HeatMap, StudyFigures, register

# Where the electrodes sit, for the heat map and the simulated BioTac (drivers/sim/biotac.py). No
# public electrode coordinates exist, so graspapp follows the published description - two mirrored
# sides of ten plus four on the centre line: E1-E10 on one side (+), an inner row (0.45 of the
# half-width) of five, E1..E5 from the tip back, and an outer row (0.8) of five, E6..E10; E11-E20
# their mirror images on the other side (E11 mirrors E1 ...); E21-E24 on the centre line, tip to base.
_ALONG = (0.62, 0.32, 0.02, -0.28, -0.58)  # fractions of the half-length, tip to base
ELECTRODE_LAYOUT: tuple[tuple[float, float], ...] = (
    *((u, side * v) for side in (1.0, -1.0) for v in (0.45, 0.8) for u in _ALONG),
    *((u, 0.0) for u in (0.7, 0.3, -0.1, -0.5)),
)
"""E1..E24 as (along the finger, tip +; across it) in fractions of the skin's half-length and half-width."""

_HALF_LENGTH_MM, _HALF_WIDTH_MM = 13.0, 10.0  # the skin ellipsoid's semi-axes along and across the finger
ELECTRODE_XY_MM: np.ndarray = np.array([(v * _HALF_WIDTH_MM, u * _HALF_LENGTH_MM) for u, v in ELECTRODE_LAYOUT])
"""(24, 2): the layout flattened to a view of the pad, x across it, y along it (tip up), mm from its centre."""

ELECTRODES = tuple(f"E{i}" for i in range(1, 25))


_PAC_NUMBER = iter(range(1, len(BIOTAC_PAC_SLOTS) + 1))
FRAME_WORDS = tuple(f"PAC{next(_PAC_NUMBER)}" if ch == "PAC" else ch for ch in BIOTAC_FRAME_CHANNELS)
"""The frame's channel names with the 27 PAC samples numbered."""


def _stub_frame(touching: bool) -> np.ndarray:
    """Contact lowers eight electrodes and raises PDC."""
    values = np.full(len(BIOTAC_FRAME_CHANNELS), 2048, dtype=np.uint16)
    values[list(BIOTAC_ELECTRODE_SLOTS)] = 2800
    if touching:
        values[list(BIOTAC_ELECTRODE_SLOTS[:8])] = 2000
        values[BIOTAC_PDC_SLOT] = 2600
    return values


BIOTAC_SP = register(FingertipType(
    name="biotac_sp",
    label="BioTac SP",
    frame_words=FRAME_WORDS,
    layout=",".join(BIOTAC_FRAME_CHANNELS),
    frame_rate_hz=BIOTAC_FRAME_RATE_HZ,
    channels={
        "electrodes": Channel(BIOTAC_ELECTRODE_SLOTS, ELECTRODES),
        "pdc": Channel((BIOTAC_PDC_SLOT,), ("PDC",)),
        # One PAC value per frame, the last of its 27 samples: eq. 2 then measures
        # how far the vibration has taken it from its own low-passed level.
        "pac": Channel((BIOTAC_PAC_SLOTS[-1],), ("PAC",)),
        "tac": Channel((BIOTAC_TAC_SLOT,), ("TAC",)),
        "tdc": Channel((BIOTAC_TDC_SLOT,), ("TDC",)),
    },
    filtered=True,
    heatmap=HeatMap(ELECTRODES, points_mm=ELECTRODE_XY_MM,
                    outline_mm=(0.0, 0.0, 2 * _HALF_WIDTH_MM + 2.0, 2 * _HALF_LENGTH_MM + 2.0)),
    stub_frame=_stub_frame,
    sim="drivers.sim.tips:BIOTAC",
    hardware_section="biotac",
    hardware="drivers.hardware.rig:open_biotacs",
    study=StudyFigures(colour="#c0392b", touch_mm=5.0, max_mass_g={"can": 850.0, "tea_cup": 500.0},
                       slip_shape="slips later, grows slowly"),
))
