"""What the product's WTS-FT cell model and MuJoCo's tactile sensor both must do on one pad
(bench/compare_wts_tactile.py compares them in full; docs/calibration.md has the table)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent


def _cases():  # bench/wts_tactile_cases.py is a script's module, not a package module
    spec = importlib.util.spec_from_file_location("wts_tactile_cases", REPO / "bench" / "wts_tactile_cases.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


cases = _cases()


def _case(label: str):
    return next(p for p in cases.cases() if p.label == label)


def _centroid_xy(values: np.ndarray) -> np.ndarray:
    """The value-weighted position (m, skin frame) of a 32-cell pattern in device order."""
    centres, _, _ = cases.wts.pad_geometry(cases.product().pad)
    assert values.sum() > 0, "the pattern reads nothing"
    return (centres * values[:, None]).sum(axis=0) / values.sum()


@pytest.mark.parametrize("label,cell", [("sphere r10, on cell (2,1)", (2, 1)), ("sphere r10, on cell (6,0)", (6, 0))])
def test_a_sphere_on_a_cell_centre_reads_within_one_pitch_of_that_cell(label: str, cell: tuple[int, int]) -> None:
    """Both models put the pattern's centroid within one pitch of the cell the sphere presses."""
    w = cases.TactileWorld(_case(label))
    w.press(5.0)
    assert w.contact_force_n() == pytest.approx(5.0, rel=0.02)
    pitch = cases.product().pad.cell_pitch_mm / 1000.0
    target = np.array(cases.cell_centre(*cell))
    for name, pattern in (("cell model", w.wts_counts()), ("tactile", w.depth())):
        off = float(np.linalg.norm(_centroid_xy(pattern) - target))
        assert off < pitch, f"{name}: centroid {off * 1000:.2f} mm from cell {cell}"


def test_the_square_flat_face_lights_at_least_psi_cells_in_both_models() -> None:
    """At 5 N a flat face over the whole pad lights ψ cells or more: the cell model at ζ, the
    tactile sensor with a depth at each (it has no threshold of its own)."""
    prod = cases.product()
    w = cases.TactileWorld(_case("flat wooden face, square"))
    w.press(5.0)
    assert int((w.wts_counts() >= prod.zeta_counts).sum()) >= prod.rule.psi
    assert int((w.depth() > 0).sum()) >= prod.rule.psi


def test_both_readings_grow_with_the_pressing_force() -> None:
    """The sphere on a cell: the cell model's total and the tactile sensor's depth rise from 1 to 5 to 10 N."""
    w = cases.TactileWorld(_case("sphere r10, on cell (2,1)"))
    totals, depths = [], []
    for force in (1.0, 5.0, 10.0):
        w.press(force)
        totals.append(float(w.wts_counts().sum()))
        depths.append(float(w.depth().max()))
    assert totals[0] < totals[1] < totals[2], totals
    assert 0 < depths[0] < depths[1] < depths[2], depths


def test_the_plate_vertices_sit_on_the_cell_centres_in_device_order() -> None:
    """Each device cell (row-major, x across fastest) reads the plate vertex on its centre: a
    sphere on cell (6,0) shows in that cell of the tactile reading and nowhere else."""
    w = cases.TactileWorld(_case("sphere r10, on cell (6,0)"))
    w.press(5.0)
    depth = w.depth()
    lit = np.flatnonzero(depth > 0).tolist()
    assert lit == [6 * cases.WTS_COLS + 0], lit
