"""Study-object geometry as numbers, without MuJoCo: a shape's volume.

``drivers.sim.shapes`` builds the MuJoCo geometry from the same typed entries
(``drivers.model``, validated at load); loading a task checks an object's
filling against its volume here without importing the physics engine.
"""

from __future__ import annotations

import math

from drivers.errors import DriverError
from drivers.model import Shape

_MM = 1e-3


class ShapeError(DriverError, ValueError):
    """A shape cannot be built: an unknown geom attribute, or one MuJoCo refuses."""


def shape_volume_m3(shape: Shape) -> float:
    """Volume of the ideal solid (m³); the generated meshes are within ~0.3 % of it."""
    kind, v = shape.kind, shape
    if kind == "cylinder":
        r, h = v.diameter_mm * _MM / 2, v.height_mm * _MM
        return math.pi * r * r * h
    if kind == "frustum":
        rb, rt = v.bottom_diameter_mm * _MM / 2, v.top_diameter_mm * _MM / 2
        return math.pi * v.height_mm * _MM / 3.0 * (rb * rb + rb * rt + rt * rt)
    if kind == "elliptic_cylinder":
        return math.pi * v.width_mm * v.depth_mm / 4.0 * v.height_mm * _MM**3
    if kind == "box":
        x, y, z = v.size_mm
        return x * y * z * _MM**3
    if kind == "tapered_box":
        # A prismatoid: V = h/6 (A_bottom + 4 A_middle + A_top) is exact.
        x, y, z = (s * _MM for s in v.size_mm)
        inset = z * math.tan(math.radians(v.taper_deg))
        bottom, middle, top = x * y, (x - inset) * (y - inset), (x - 2 * inset) * (y - 2 * inset)
        return z / 6.0 * (bottom + 4 * middle + top)
    if kind == "sphere":
        r = v.diameter_mm * _MM / 2
        return 4.0 / 3.0 * math.pi * r**3
    s = v.side_mm * _MM
    return math.sqrt(3.0) / 4.0 * s * s * v.height_mm * _MM
