"""Top-view shape class of the object on the table, for ``pre_grasp: auto``.

From docs/devices.md (Cameras): segment the object, take its largest
contour, and count corners with ``cv2.approxPolyDP``: 3 → prism, 4 →
cuboid; a circular outline (4πA/P² ≥ ``CIRCULAR_MIN``) is a sphere when the
depth inside it is domed, a cylinder when it is flat (or dished, like an open
cup).

Nothing here knows about the simulator: the input is any ``CameraImage``.

- **With depth** (RealSense z16 already scaled to metres, 0 = no return): the
  table is a plane fitted robustly to the 3-D points of the image border
  (so a slightly tilted camera is fine), or the plane at z-depth
  ``table_depth_m`` when given; the object is every pixel more than
  ``HEIGHT_MIN_M`` (or five times the table's depth noise) above it.
- **Colour only** (a webcam: depth all zero): the object is every pixel whose
  colour differs from the table's, a smooth colour field fitted to the image
  border; a round outline is then told sphere vs cylinder by shading (a
  sphere darkens towards its rim), and ``dome_mm`` is NaN.

Corners and circularity are measured on the contour's convex hull: the study
objects are convex from above, and the hull drops the pixel staircase that
would otherwise inflate the perimeter of small outlines. At 320×240 from
0.8 m an 80 mm object is only ~25 px across, so two guards back the corner
rule: nearby vertices merge into one corner (``CORNER_MERGE``), and a 3/4
corner count that its outline plainly contradicts (area against the
enclosing triangle and rectangle), or any other count that is not round, is
decided by the ideal outline the blob fills best.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from drivers.base import CameraImage

CIRCULAR_MIN = 0.8
"""4πA/P² at or above which an outline is round (a square is π/4 ≈ 0.785)."""

ROUND_MIN_CORNERS = 6
"""A round outline approximates to at least this many corners (a circle gives 7..9
at ``APPROX_EPSILON``); five corners are more likely a clipped polygon."""

APPROX_EPSILON = 0.02
"""approxPolyDP tolerance as a fraction of the hull's perimeter."""

HEIGHT_MIN_M = 0.006
"""Least height above the table (m) of an object pixel, before the noise floor."""

DOME_MIN_M = 0.004
DOME_MIN_FRACTION = 0.12
"""A top is domed when its centre stands above its rim by more than
max(DOME_MIN_M, DOME_MIN_FRACTION × the outline's equivalent radius)."""

SHADE_RIM_MAX = 0.85
"""Colour only: a round object whose rim is darker than this fraction of its centre is a sphere."""

CORNER_MERGE = 0.06
"""Polygon vertices closer than this fraction of the perimeter are one corner: at a
few pixels per edge, segmentation clips a sharp corner into two nearby vertices."""

RIM_SECTORS = 8
"""Angular sectors the rim band is split into for the dome measure."""

LAB_WEIGHTS = np.array([0.5, 1.0, 1.0])
"""Weights of CIELAB L, a, b in the colour distance from the table."""

COLOUR_MIN = 10.0
"""Least weighted CIELAB distance from the table of an object pixel (colour only)."""

MIN_AREA_PX = 30
BORDER_FRACTION = 0.05
"""Width of the image border band the table is estimated from, as a fraction of the shorter side."""


@dataclass(frozen=True)
class ShapeResult:
    """The class of the object seen from above, and the measurements behind it.

    ``corners`` is the vertex count of the approximated outline, ``circularity``
    4πA/P² of the outline's convex hull (1 for a circle), ``dome_mm`` how far
    the centre of the top stands above its rim (mm; NaN without depth),
    ``contour`` the object's outline (N×2 int px, x then y), ``height_mm`` the
    highest point above the table (NaN without depth), ``reason`` the rule that
    decided, in words.
    """

    shape_class: str
    corners: int
    circularity: float
    dome_mm: float
    contour: np.ndarray = field(compare=False, repr=False)
    reason: str
    height_mm: float = math.nan
    centre_px: tuple[float, float] = (math.nan, math.nan)


def classify_shape(image: CameraImage, *, table_depth_m: float | None = None) -> ShapeResult:
    """Classify the largest object on the table in ``image``; ValueError if there is none."""
    color = np.asarray(image.color_bgr)
    depth = np.asarray(image.depth_m, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"shape classifier: depth must be HxW, got shape {depth.shape}")
    valid = np.isfinite(depth) & (depth > 0.0)
    if np.count_nonzero(valid) >= 0.01 * depth.size:
        height = _height_above_table(depth, valid, image.intrinsics, table_depth_m)
        mask = _mask_from_height(height)
        source = "depth"
    else:
        if color.ndim != 3 or color.shape[2] != 3:
            raise ValueError("no object found on the table: no depth and no BGR colour image to segment")
        height = None
        mask = _mask_from_colour(color)
        source = "colour"

    contour = _largest_contour(mask, source)
    hull = cv2.convexHull(contour)
    hull_perimeter = cv2.arcLength(hull, True)
    hull_area = cv2.contourArea(hull)
    circularity = 4.0 * math.pi * hull_area / hull_perimeter**2 if hull_perimeter > 0 else 0.0
    corners = count_corners(cv2.approxPolyDP(hull, APPROX_EPSILON * hull_perimeter, True), hull_perimeter)
    moments = cv2.moments(contour)
    centre = (moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]) if moments["m00"] else (math.nan,) * 2

    object_mask = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(object_mask, [contour], -1, 1, thickness=cv2.FILLED)
    if height is not None:
        dome_m, radius_m, top_m = _dome(height, object_mask, depth, image.intrinsics, hull_area)
    else:
        dome_m = radius_m = top_m = math.nan

    common = {
        "corners": corners,
        "circularity": circularity,
        "dome_mm": dome_m * 1e3,
        "contour": contour.reshape(-1, 2).astype(np.int32),
        "height_mm": top_m * 1e3,
        "centre_px": centre,
    }
    measured = f"{corners} corners, circularity {circularity:.2f}"
    if corners in (3, 4):
        # At a few pixels per edge a clipped corner can add or hide a vertex:
        # the corner count decides unless the outline plainly fills the other
        # polygon better (a triangle fills ~0.5 of its enclosing rectangle, a
        # rectangle ~0.5 of its enclosing triangle).
        fits = _outline_fits(hull, hull_area)
        triangle_fit, rectangle_fit = fits["triangle"], fits["rectangle"]
        filled = f"fills {triangle_fit:.2f} of its enclosing triangle, {rectangle_fit:.2f} of its rectangle"
        if corners == 3 and rectangle_fit <= triangle_fit:
            return ShapeResult("prism", reason=f"{measured}: 3 corners → prism ({source})", **common)
        if corners == 4 and triangle_fit <= rectangle_fit:
            return ShapeResult("cuboid", reason=f"{measured}: 4 corners → cuboid ({source})", **common)
        shape_class = "prism" if triangle_fit > rectangle_fit else "cuboid"
        return ShapeResult(shape_class, reason=f"{measured}, but {filled} → {shape_class} ({source})", **common)
    if corners >= ROUND_MIN_CORNERS and circularity >= CIRCULAR_MIN:
        return _round(color, object_mask, dome_m, radius_m, f"{measured}: round", common)
    # Five corners, or many but not round: a clipped polygon or a lumpy
    # outline. The ideal outline the blob fills best decides.
    fits = _outline_fits(hull, hull_area)
    best = max(fits, key=fits.__getitem__)
    detail = ", ".join(f"{name} {value:.2f}" for name, value in fits.items())
    what = f"{measured}: no corner rule matched; fills its enclosing {detail}"
    if best == "circle":
        return _round(color, object_mask, dome_m, radius_m, f"{what} → round", common)
    shape_class = "prism" if best == "triangle" else "cuboid"
    return ShapeResult(shape_class, reason=f"{what} → {shape_class} ({source})", **common)


def count_corners(polygon: np.ndarray, perimeter_px: float) -> int:
    """Corners of a closed polygon (approxPolyDP output), merging runs of vertices
    joined by edges shorter than ``CORNER_MERGE`` × ``perimeter_px``."""
    points = polygon.reshape(-1, 2).astype(np.float64)
    if len(points) < 3:
        return len(points)
    edges = np.linalg.norm(np.roll(points, -1, axis=0) - points, axis=1)
    long_edges = int(np.count_nonzero(edges >= CORNER_MERGE * perimeter_px))
    # Each long edge ends at one corner; a polygon of only short edges is one blob of vertices.
    return long_edges if long_edges else len(points)


def _outline_fits(hull: np.ndarray, area_px: float) -> dict[str, float]:
    """Area of the outline over that of its smallest enclosing triangle, rectangle
    and circle (1 = the outline is that shape)."""
    points = hull.reshape(-1, 1, 2).astype(np.float32)
    triangle_area, _ = cv2.minEnclosingTriangle(points)
    (_, _), (width, height), _ = cv2.minAreaRect(points)
    (_, _), radius = cv2.minEnclosingCircle(points)
    return {
        "triangle": area_px / triangle_area if triangle_area > 0 else 0.0,
        "rectangle": area_px / (width * height) if width * height > 0 else 0.0,
        "circle": area_px / (math.pi * radius * radius) if radius > 0 else 0.0,
    }


def _height_above_table(
    depth: np.ndarray,
    valid: np.ndarray,
    intrinsics: tuple[float, float, float, float],
    table_depth_m: float | None,
) -> np.ndarray:
    """Height (m) of every pixel's 3-D point above the table plane; NaN where no depth."""
    fx, fy, cx, cy = intrinsics
    rows, cols = depth.shape
    v, u = np.mgrid[0:rows, 0:cols]
    points = np.stack([(u - cx) / fx * depth, (v - cy) / fy * depth, depth], axis=-1)
    if table_depth_m is not None:
        if not (math.isfinite(table_depth_m) and table_depth_m > 0):
            raise ValueError(f"shape classifier: table_depth_m must be a positive number of m, got {table_depth_m}")
        normal, offset = np.array([0.0, 0.0, -1.0]), float(table_depth_m)
    else:
        normal, offset = _fit_table_plane(points, valid)
    height = points @ normal + offset
    return np.where(valid, height, np.nan)


def _fit_table_plane(points: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, float]:
    """Plane n·p + d = 0 through the border's points, n pointing at the camera.

    Least squares, refitted on inliers, so an object touching the border or a
    few flying pixels do not tilt it.
    """
    sample = points[_border_mask(valid.shape) & valid]
    if len(sample) < 30:
        raise ValueError(
            f"no object found on the table: cannot estimate the table depth, only {len(sample)} border "
            "pixels have depth; pass table_depth_m"
        )
    keep = np.ones(len(sample), dtype=bool)
    normal, offset = np.array([0.0, 0.0, -1.0]), float(np.median(sample[:, 2]))
    for _ in range(4):
        centroid = sample[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(sample[keep] - centroid, full_matrices=False)
        normal = vt[2]
        if normal[2] > 0:  # the camera (origin) must be on the positive side
            normal = -normal
        offset = -float(normal @ centroid)
        residual = sample @ normal + offset
        spread = 1.4826 * float(np.median(np.abs(residual[keep])))
        new_keep = np.abs(residual) <= max(3.0 * spread, 0.003)
        if new_keep.sum() < 30 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return normal, offset


def _mask_from_height(height: np.ndarray) -> np.ndarray:
    """Object pixels (uint8 0/1): higher above the table than its depth noise allows."""
    finite = np.isfinite(height)
    near_table = finite & (np.abs(height) < 0.02)
    noise = 1.4826 * float(np.median(np.abs(height[near_table]))) if near_table.any() else 0.0
    threshold = max(HEIGHT_MIN_M, 5.0 * noise)
    mask = (finite & (height > threshold)).astype(np.uint8)
    return _clean(mask)


def _border_mask(shape: tuple[int, int]) -> np.ndarray:
    """The image border band the table is estimated from (bool HxW)."""
    rows, cols = shape
    band = max(3, int(round(BORDER_FRACTION * min(rows, cols))))
    border = np.zeros((rows, cols), dtype=bool)
    border[:band, :] = border[-band:, :] = True
    border[:, :band] = border[:, -band:] = True
    return border


def _mask_from_colour(color: np.ndarray) -> np.ndarray:
    """Object pixels where the colour stands out from the table's.

    The table's colour is a smooth (quadratic) function of the pixel position
    fitted to the border, in CIELAB: lighting falls off across a table and
    lenses vignette, so one median colour would carve a bright patch of table
    out as an "object". Lightness counts half as much as hue for the same
    reason.
    """
    lab = cv2.cvtColor(cv2.GaussianBlur(color, (3, 3), 0), cv2.COLOR_BGR2LAB).astype(np.float64)
    rows, cols = lab.shape[:2]
    v, u = np.mgrid[0:rows, 0:cols]
    x, y = (u - cols / 2) / cols, (v - rows / 2) / rows
    basis = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=-1)
    border = _border_mask((rows, cols))
    samples, targets = basis[border], lab[border]
    keep = np.ones(len(samples), dtype=bool)
    for _ in range(2):  # refit without border pixels the object (or clutter) covers
        coefs, *_ = np.linalg.lstsq(samples[keep], targets[keep], rcond=None)
        residual = np.linalg.norm((targets - samples @ coefs) * LAB_WEIGHTS, axis=1)
        keep = residual <= max(3.0 * float(np.median(residual)), 4.0)
    table = basis @ coefs
    distance = np.linalg.norm((lab - table) * LAB_WEIGHTS, axis=2)
    border_spread = float(np.percentile(distance[border][keep], 99))
    peak = max(float(distance.max()), 1e-6)
    scaled = np.clip(distance * (255.0 / peak), 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    threshold = max(otsu * peak / 255.0, 2.0 * border_spread, COLOUR_MIN)
    return _clean((distance > threshold).astype(np.uint8))


def _clean(mask: np.ndarray) -> np.ndarray:
    """Drop isolated speckles and fill pinholes without rounding corners much."""
    kernel = np.ones((3, 3), np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    return cv2.medianBlur(mask, 3)


def _largest_contour(mask: np.ndarray, source: str) -> np.ndarray:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise ValueError(f"no object found on the table: no pixel stands out from the table ({source} segmentation)")
    contour = max(contours, key=cv2.contourArea)
    area = cv2.contourArea(contour)
    if area < MIN_AREA_PX:
        raise ValueError(
            f"no object found on the table: the largest blob is {area:.0f} px, below {MIN_AREA_PX} px "
            f"({source} segmentation)"
        )
    return contour


def _core_and_rim(object_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The central part of the outline and a band just inside its rim (bool masks)."""
    inside = cv2.distanceTransform(object_mask, cv2.DIST_L2, 5)
    deepest = float(inside.max())
    core = inside >= 0.6 * deepest
    rim = (inside > 0.15 * deepest) & (inside <= 0.35 * deepest)
    return core, rim


def _dome(
    height: np.ndarray,
    object_mask: np.ndarray,
    depth: np.ndarray,
    intrinsics: tuple[float, float, float, float],
    area_px: float,
) -> tuple[float, float, float]:
    """(dome, equivalent radius, top height) in m.

    The rim is the band just inside the outline, split into ``RIM_SECTORS``
    angular sectors: each sector's median removes the depth noise, and the
    upper quartile of the sector medians ignores the side where a tall
    object's wall shows (it stands off the optical axis), which must not look
    like a dome.
    """
    core, rim = _core_and_rim(object_mask)
    inside = object_mask.astype(bool) & np.isfinite(height)
    top = float(np.percentile(height[inside], 98)) if inside.any() else math.nan
    object_depth = depth[inside & (depth > 0)]
    fx, fy = intrinsics[0], intrinsics[1]
    radius = 0.0
    if len(object_depth):
        radius = math.sqrt(area_px / math.pi) * float(np.median(object_depth)) / math.sqrt(fx * fy)
    core &= np.isfinite(height)
    rim &= np.isfinite(height)
    if not core.any() or not rim.any():
        return math.nan, radius, top
    rows, cols = np.nonzero(inside)
    centre_y, centre_x = rows.mean(), cols.mean()
    rim_rows, rim_cols = np.nonzero(rim)
    angle = np.arctan2(rim_rows - centre_y, rim_cols - centre_x) + math.pi  # 0..2π
    sector = (angle / (2 * math.pi) * RIM_SECTORS).astype(int)
    rim_heights = height[rim_rows, rim_cols]
    medians = [
        float(np.median(rim_heights[sector % RIM_SECTORS == k]))
        for k in range(RIM_SECTORS)
        if np.count_nonzero(sector % RIM_SECTORS == k) >= 3
    ]
    if not medians:
        return math.nan, radius, top
    return float(np.median(height[core]) - np.percentile(medians, 75)), radius, top


def _round(
    color: np.ndarray,
    object_mask: np.ndarray,
    dome_m: float,
    radius_m: float,
    measured: str,
    common: dict,
) -> ShapeResult:
    """Sphere or cylinder, from the depth profile, or from shading without depth."""
    if math.isfinite(dome_m):
        # Both sides of the difference are medians of many pixels, so the
        # per-pixel depth noise hardly moves it: the limit is geometric.
        limit = max(DOME_MIN_M, DOME_MIN_FRACTION * radius_m)
        what = f"{measured}; top centre {dome_m * 1e3:.1f} mm above its rim (domed above {limit * 1e3:.1f} mm)"
        if dome_m > limit:
            return ShapeResult("sphere", reason=f"{what} → sphere", **common)
        return ShapeResult("cylinder", reason=f"{what} → cylinder", **common)
    if color.ndim != 3:
        return ShapeResult("cylinder", reason=f"{measured}; no depth or colour profile → cylinder", **common)
    gray = cv2.cvtColor(color, cv2.COLOR_BGR2GRAY).astype(np.float64)
    core, rim = _core_and_rim(object_mask)
    core_v = float(np.median(gray[core])) if core.any() else 0.0
    rim_v = float(np.median(gray[rim])) if rim.any() else 0.0
    ratio = rim_v / core_v if core_v > 0 else 1.0
    what = f"{measured}; no depth, rim brightness {ratio:.2f} of centre (sphere below {SHADE_RIM_MAX})"
    if ratio < SHADE_RIM_MAX:
        return ShapeResult("sphere", reason=f"{what} → sphere", **common)
    return ShapeResult("cylinder", reason=f"{what} → cylinder", **common)
