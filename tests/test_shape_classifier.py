"""Top-view shape classes: simulated study objects, and plain drawn images."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest
import yaml

from drivers.base import CameraImage
from drivers.model import Shape, ShapeClass, shape_from
from drivers.sim.camera import SimTopCamera
from drivers.sim.shapes import add_shape
from trees.numerics.shape_classifier import ShapeResult, classify_shape, count_corners

OBJECTS = yaml.safe_load((Path(__file__).parents[1] / "tasks/library/objects.yaml").read_text())["objects"]

CASES: dict[str, tuple[Shape, str]] = {
    **{name: (shape_from(entry["shape"]), entry["shape_class"]) for name, entry in OBJECTS.items()},
    "ball": (shape_from({"kind": "sphere", "diameter_mm": 70}), "sphere"),
    "wedge": (shape_from({"kind": "prism", "side_mm": 80, "height_mm": 60}), "prism"),
}

TABLE_RGBA = [0.55, 0.5, 0.45, 1.0]
OBJECT_RGBA = [0.85, 0.25, 0.2, 1.0]


def _capture(shape: Shape, rng: np.random.Generator, *, seed: int, **camera_args) -> CameraImage:
    """One object at a random yaw and offset on a table, seen from 0.8 m above."""
    yaw = rng.uniform(0.0, 2.0 * math.pi)
    offset = rng.uniform(-0.04, 0.04, size=2)
    spec = mujoco.MjSpec()
    table = spec.worldbody.add_geom(name="table")
    table.type = mujoco.mjtGeom.mjGEOM_PLANE
    table.size = [1.0, 1.0, 0.01]
    table.rgba = TABLE_RGBA
    body = spec.worldbody.add_body(
        name="object", pos=[offset[0], offset[1], 0.0], quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    )
    add_shape(spec, body, shape, "object", rgba=OBJECT_RGBA)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    args = {"position_m": (0.0, 0.0, 0.8), "look_at_m": (0.0, 0.0, 0.0), "seed": seed} | camera_args
    return SimTopCamera(model, data, **args).capture()


@pytest.mark.parametrize("name", sorted(CASES))
def test_study_objects_classified_from_depth(name: str) -> None:
    shape, expected = CASES[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    for seed in range(3):
        image = _capture(shape, rng, seed=seed, depth_noise_m=0.0015)
        result = classify_shape(image)
        assert result.shape_class == expected, f"{name} seed {seed}: {result.reason}"
        # The measured height is the object's own (noise adds a little at the top).
        assert result.height_mm == pytest.approx(_height_mm(shape), abs=5.0)


@pytest.mark.parametrize("name", sorted(CASES))
def test_study_objects_classified_from_quantised_depth_with_holes(name: str) -> None:
    """RealSense-like: 1 mm z16 steps, tilted view, 4 % of pixels without return."""
    shape, expected = CASES[name]
    rng = np.random.default_rng(7 + sum(map(ord, name)))
    image = _capture(shape, rng, seed=11, position_m=(0.05, -0.04, 0.78), depth_noise_m=0.002)
    z16 = np.round(image.depth_m / 0.001).astype(np.uint16)
    z16[rng.random(z16.shape) < 0.04] = 0
    depth = z16.astype(np.float32) * 0.001  # depth scale as read from the device
    result = classify_shape(CameraImage(image.color_bgr, depth, image.intrinsics))
    assert result.shape_class == expected, result.reason


@pytest.mark.parametrize("name", sorted(CASES))
def test_study_objects_classified_from_colour_only(name: str) -> None:
    shape, expected = CASES[name]
    rng = np.random.default_rng(3 + sum(map(ord, name)))
    image = _capture(shape, rng, seed=0)
    result = classify_shape(CameraImage(image.color_bgr, np.zeros_like(image.depth_m), image.intrinsics))
    assert result.shape_class == expected, result.reason
    assert math.isnan(result.dome_mm)


def test_given_table_depth_matches_estimated() -> None:
    shape, _ = CASES["ball"]
    image = _capture(shape, np.random.default_rng(0), seed=0)
    estimated = classify_shape(image)
    given = classify_shape(image, table_depth_m=0.8)
    assert given.shape_class == estimated.shape_class == "sphere"
    assert given.dome_mm == pytest.approx(estimated.dome_mm, abs=0.5)
    # A wrong table depth shifts every height by the same amount.
    assert classify_shape(image, table_depth_m=0.81).height_mm == pytest.approx(given.height_mm + 10, abs=1.0)


def _height_mm(shape: Shape) -> float:
    if shape.kind == "sphere":
        return shape.diameter_mm
    if shape.kind in ("box", "tapered_box"):
        return shape.size_mm[2]
    return shape.height_mm


# --- plain images, no MuJoCo -------------------------------------------------

W, H = 320, 240
INTRINSICS = (300.0, 300.0, (W - 1) / 2, (H - 1) / 2)


def _table_colour(rng: np.random.Generator) -> np.ndarray:
    image = np.empty((H, W, 3), np.uint8)
    image[:] = (90, 130, 150)  # BGR, a light wooden table
    noise = rng.normal(0.0, 4.0, size=image.shape)
    return np.clip(image + noise, 0, 255).astype(np.uint8)


def _polygon(kind: str, centre: tuple[int, int], size: int, angle: float) -> np.ndarray:
    corners = 3 if kind == "triangle" else 4
    phase = angle + (0 if corners == 3 else math.pi / 4)
    radius = size / math.sqrt(3) if corners == 3 else size / math.sqrt(2)
    return np.array(
        [
            (
                centre[0] + radius * math.cos(phase + 2 * math.pi * k / corners),
                centre[1] + radius * math.sin(phase + 2 * math.pi * k / corners),
            )
            for k in range(corners)
        ],
        np.int32,
    )


def _colour_image(kind: str, rng: np.random.Generator) -> CameraImage:
    image = _table_colour(rng)
    centre = (int(rng.integers(120, 200)), int(rng.integers(90, 150)))
    angle = rng.uniform(0, 2 * math.pi)
    if kind == "disk":
        cv2.circle(image, centre, 34, (40, 40, 200), thickness=-1, lineType=cv2.LINE_AA)
    elif kind == "ball":
        # A lit ball: bright centre, darker towards the rim.
        for radius in range(34, 0, -1):
            shade = 0.35 + 0.65 * math.sqrt(1 - (radius / 35) ** 2)
            cv2.circle(image, centre, radius, (int(40 * shade), int(40 * shade), int(220 * shade)), -1)
    else:
        cv2.fillPoly(image, [_polygon(kind, centre, 70, angle)], (200, 90, 40), lineType=cv2.LINE_AA)
    return CameraImage(image, np.zeros((H, W), np.float32), INTRINSICS)


@pytest.mark.parametrize(
    ("kind", "expected"),
    [("disk", "cylinder"), ("ball", "sphere"), ("square", "cuboid"), ("triangle", "prism")],
)
def test_drawn_colour_images(kind: str, expected: str) -> None:
    rng = np.random.default_rng(len(kind))
    for _ in range(3):
        result = classify_shape(_colour_image(kind, rng))
        assert result.shape_class == expected, result.reason


def _depth_image(top: str, rng: np.random.Generator, *, tilt_deg: float = 3.0, holes: float = 0.03) -> CameraImage:
    """Exact depth of a tilted table plane with one round object standing on it.

    ``top`` is "dome" (a ball), "flat" (a can) or "dish" (an open cup: the rim
    higher than the middle).
    """
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    fx, fy, cx, cy = INTRINSICS
    x, y = (u - cx) / fx, (v - cy) / fy
    tilt = math.radians(tilt_deg)
    normal = np.array([math.sin(tilt), 0.0, -math.cos(tilt)])  # plane n·p + 0.8 = 0
    table = 0.8 / -(normal[0] * x + normal[1] * y + normal[2])
    # The object: radius 40 mm, centred on the optical axis near the table.
    radius_px = 0.04 / 0.75 * fx
    r = np.hypot(u - cx, v - cy) / radius_px
    inside = r < 1.0
    if top == "dome":
        height = 0.04 + 0.04 * np.sqrt(np.clip(1 - r**2, 0, 1))
    elif top == "flat":
        height = np.full_like(r, 0.09)
    else:
        height = 0.09 - 0.03 * np.clip(1 - r**2, 0, 1)
    depth = np.where(inside, table - height, table)
    depth = depth + rng.normal(0.0, 0.0015, size=depth.shape)
    depth[rng.random(depth.shape) < holes] = 0.0
    colour = _table_colour(rng)
    return CameraImage(colour, depth.astype(np.float32), INTRINSICS)


@pytest.mark.parametrize(("top", "expected"), [("dome", "sphere"), ("flat", "cylinder"), ("dish", "cylinder")])
def test_drawn_depth_images_tilted_table(top: str, expected: str) -> None:
    rng = np.random.default_rng(5)
    result = classify_shape(_depth_image(top, rng))
    assert result.shape_class == expected, result.reason
    if top == "dome":
        assert result.dome_mm > 10.0
    else:
        assert result.dome_mm < 1.0


def test_result_fields_describe_the_outline() -> None:
    result = classify_shape(_colour_image("square", np.random.default_rng(1)))
    assert isinstance(result, ShapeResult)
    assert result.shape_class in tuple(ShapeClass)
    assert result.corners == 4
    assert 0.7 < result.circularity < 0.9  # a square is π/4 ≈ 0.785 ideally
    assert result.contour.ndim == 2 and result.contour.shape[1] == 2
    assert result.contour.dtype == np.int32
    area = cv2.contourArea(result.contour.reshape(-1, 1, 2))
    assert area == pytest.approx(70 * 70, rel=0.1)


def test_empty_table_raises() -> None:
    rng = np.random.default_rng(2)
    empty_colour = CameraImage(_table_colour(rng), np.zeros((H, W), np.float32), INTRINSICS)
    with pytest.raises(ValueError, match="no object found on the table"):
        classify_shape(empty_colour)
    flat = np.full((H, W), 0.8, np.float32) + rng.normal(0, 0.001, (H, W)).astype(np.float32)
    with pytest.raises(ValueError, match="no object found on the table"):
        classify_shape(CameraImage(_table_colour(rng), flat, INTRINSICS))


def test_border_without_depth_asks_for_table_depth() -> None:
    image = _depth_image("flat", np.random.default_rng(3), tilt_deg=0.0, holes=0.0)
    depth = image.depth_m.copy()
    depth[:20, :] = depth[-20:, :] = 0.0
    depth[:, :20] = depth[:, -20:] = 0.0
    with pytest.raises(ValueError, match="table_depth_m"):
        classify_shape(CameraImage(image.color_bgr, depth, INTRINSICS))
    result = classify_shape(CameraImage(image.color_bgr, depth, INTRINSICS), table_depth_m=0.8)
    assert result.shape_class == "cylinder"


def test_bad_table_depth_raises() -> None:
    image = _depth_image("flat", np.random.default_rng(4))
    with pytest.raises(ValueError, match="table_depth_m"):
        classify_shape(image, table_depth_m=-1.0)


def test_clipped_square_falls_back_to_best_fit() -> None:
    rng = np.random.default_rng(9)
    image = _table_colour(rng)
    # A 70 px square with one corner cut off by a fifth of its side: five corners.
    outline = np.array([(125, 85), (195, 85), (195, 141), (181, 155), (125, 155)], np.int32)
    cv2.fillPoly(image, [outline], (200, 90, 40))
    result = classify_shape(CameraImage(image, np.zeros((H, W), np.float32), INTRINSICS))
    assert result.corners == 5
    assert result.shape_class == "cuboid", result.reason
    assert "no corner rule matched" in result.reason


def test_count_corners_merges_vertices_on_short_edges() -> None:
    triangle = np.array([(0, 0), (100, 0), (50, 86)])
    clipped = np.array([(0, 0), (100, 0), (52, 83), (48, 83)])  # the top corner cut by 4 px
    perimeter = 300.0
    assert count_corners(triangle, perimeter) == 3
    assert count_corners(clipped, perimeter) == 3
    octagon = np.array([(math.cos(a) * 50, math.sin(a) * 50) for a in np.arange(8) * math.pi / 4])
    assert count_corners(octagon, 2 * math.pi * 50) == 8
