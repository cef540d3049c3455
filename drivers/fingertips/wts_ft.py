"""The Weiss WTS-FT: an 8 x 4 cell matrix at 400 frames/s; the activation is the cells' counts."""

from __future__ import annotations

import numpy as np

from drivers.base import WTS_CELLS, WTS_COLS, WTS_ROWS
from drivers.fingertips.registry import Channel, FingertipType, HeatMap, StudyFigures, register

CELL_WORDS = tuple(f"r{r}c{c}" for r in range(WTS_ROWS) for c in range(WTS_COLS))
"""A frame's 32 cells, row-major, x fastest."""


def _stub_frame(touching: bool) -> np.ndarray:
    """Contact raises a block of cells."""
    values = np.zeros(WTS_CELLS, dtype=np.uint16)
    if touching:
        values[12:20] = 2500
    return values


CELLS = tuple(f"cell{i}" for i in range(WTS_CELLS))

WTS_FT = register(FingertipType(
    name="wts_ft",
    label="WTS-FT",
    frame_words=CELL_WORDS,
    layout=f"{WTS_ROWS} rows x {WTS_COLS} columns, row-major",
    frame_rate_hz=400.0,
    channels={"cells": Channel(tuple(range(WTS_CELLS)), CELLS)},
    filtered=False,
    heatmap=HeatMap(CELLS, grid=(WTS_ROWS, WTS_COLS), raw_words=CELL_WORDS),
    stub_frame=_stub_frame,
    sim="drivers.sim.tips:WTS",
    hardware_section="wts_ft",
    hardware="drivers.hardware.rig:open_wts_fingertips",
    study=StudyFigures(colour="#2471a3", touch_mm=30.0, max_mass_g={"can": 300.0, "tea_cup": 400.0},
                       slip_shape="slips at a lower force, grows faster"),
))
