"""The lift-balance probe's box geometry: which face a contact is on, how far below the top and from an edge."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.probe_lift_balance import FACES, BoxShape

# The study's cube box: 80 mm footprint and height, each side leaning in by 4° (objects.yaml).
BOX = BoxShape(0.040, 0.040, 0.080, math.radians(4.0))


def _on_side(z: float, y: float) -> np.ndarray:
    """A point on the +x face at height z, y across it."""
    return np.array([BOX.half_width_at(z, 0), y, z])


def test_a_point_on_a_tapered_side_is_on_that_side_with_its_height_and_edge_distance() -> None:
    face, below_top, to_edge = BOX.locate(_on_side(0.030, 0.010))
    assert FACES[face] == "+x"
    assert below_top == pytest.approx(0.050)
    # The +x face's vertical edges at this height are at y = ±(40 mm − 30 mm · tan 4°).
    assert to_edge == pytest.approx(0.040 - 0.030 * math.tan(math.radians(4.0)) - 0.010)


def test_the_side_leans_in_so_its_outward_normal_points_up() -> None:
    normals, _ = BOX.planes()
    assert normals[FACES.index("+x"), 2] == pytest.approx(math.sin(math.radians(4.0)))
    assert np.linalg.norm(normals, axis=1) == pytest.approx(np.ones(6))


@pytest.mark.parametrize(("point", "face"), [
    (np.array([0.0, 0.0, 0.080]), "top"),
    (np.array([0.005, -0.003, 0.0]), "bottom"),
    (np.array([0.0, -0.039, 0.010]), "-y"),
    (np.array([-0.038, 0.0, 0.020]), "-x"),
])
def test_each_face_is_found(point: np.ndarray, face: str) -> None:
    assert FACES[BOX.locate(point)[0]] == face
