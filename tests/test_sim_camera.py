"""The ray-cast top camera: z-depth, geometry of the projection, colour, seeded noise."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from drivers.base import CameraImage
from drivers.errors import DriverError
from drivers.model import Box, Sphere
from drivers.sim.camera import AMBIENT, SimTopCamera
from drivers.sim.shapes import add_shape

TABLE_RGBA = [0.6, 0.5, 0.4, 1.0]
BOX_RGBA = [0.2, 0.3, 0.9, 1.0]
BALL_RGBA = [0.9, 0.3, 0.2, 1.0]


def _scene(*, table_size: float = 1.0, shield: bool = False):
    """A table plane, a 80 mm box at the origin, a 70 mm ball at (0.15, 0.05)."""
    spec = mujoco.MjSpec()
    table = spec.worldbody.add_geom(name="table")
    table.type = mujoco.mjtGeom.mjGEOM_PLANE
    table.size = [table_size, table_size, 0.01]
    table.rgba = TABLE_RGBA
    box = spec.worldbody.add_body(name="box")
    add_shape(spec, box, Box(kind="box", size_mm=[80, 80, 80]), "box", rgba=BOX_RGBA)
    ball = spec.worldbody.add_body(name="ball", pos=[0.15, 0.05, 0.0])
    add_shape(spec, ball, Sphere(kind="sphere", diameter_mm=70), "ball", rgba=BALL_RGBA)
    if shield:
        # A plate between camera and table, standing in for the camera's own mount.
        plate = spec.worldbody.add_body(name="shield", pos=[0.0, 0.0, 0.5])
        # A shield larger than the schema allows an object (1 m): built unvalidated.
        shield = Box.model_construct(kind="box", size_mm=[2000.0, 2000.0, 5.0])
        add_shape(spec, plate, shield, "shield", rgba=[1, 1, 1, 1])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _camera(model, data, **kwargs) -> SimTopCamera:
    args = {"position_m": (0.0, 0.0, 0.8), "look_at_m": (0.0, 0.0, 0.0), "depth_noise_m": 0.0} | kwargs
    return SimTopCamera(model, data, **args)


def _project(image: CameraImage, rotation: np.ndarray, position: np.ndarray, point: np.ndarray):
    fx, fy, cx, cy = image.intrinsics
    x, y, z = rotation.T @ (point - position)
    return cx + fx * x / z, cy + fy * y / z, z


def test_image_shapes_types_and_intrinsics() -> None:
    model, data = _scene()
    image = _camera(model, data, width=160, height=120, fov_y_deg=60.0).capture()
    assert image.color_bgr.shape == (120, 160, 3) and image.color_bgr.dtype == np.uint8
    assert image.depth_m.shape == (120, 160) and image.depth_m.dtype == np.float32
    fx, fy, cx, cy = image.intrinsics
    assert fy == pytest.approx(60.0 / np.tan(np.radians(30.0)))
    assert fx == pytest.approx(fy)
    assert (cx, cy) == (79.5, 59.5)


def test_depth_is_z_depth_not_ray_length() -> None:
    model, data = _scene()
    image = _camera(model, data).capture()
    table = image.depth_m[:10, :10]  # corner: table only, rays far off-axis
    assert np.allclose(table, 0.8, atol=1e-5)
    # The box top (80 mm high) seen straight below the camera.
    assert image.depth_m[119:121, 159:161] == pytest.approx(0.72, abs=1e-5)


def test_objects_appear_where_the_pinhole_model_puts_them() -> None:
    model, data = _scene()
    camera = _camera(model, data)
    image = camera.capture()
    position = np.array([0.0, 0.0, 0.8])
    u, v, z = _project(image, camera.rotation, position, np.array([0.15, 0.05, 0.07]))
    # Ball top: world +x is image right, world +y is image up.
    assert u > 159.5 and v < 119.5
    nearest = np.unravel_index(np.argmin(np.where(image.depth_m[:, 200:] > 0, image.depth_m[:, 200:], 9)), (240, 120))
    assert abs(nearest[1] + 200 - u) <= 2 and abs(nearest[0] - v) <= 2
    assert image.depth_m[int(round(v)), int(round(u))] == pytest.approx(z, abs=1e-3)


def test_oblique_camera_projects_consistently() -> None:
    model, data = _scene()
    position = np.array([-0.4, -0.3, 0.6])
    camera = _camera(model, data, position_m=tuple(position), look_at_m=(0.0, 0.0, 0.08))
    image = camera.capture()
    # The box's top centre lies on the optical axis, at its z-depth.
    u, v, z = _project(image, camera.rotation, position, np.array([0.0, 0.0, 0.08]))
    assert (u, v) == pytest.approx((159.5, 119.5), abs=0.6)
    assert image.depth_m[119:121, 159:161].mean() == pytest.approx(z, abs=3e-3)
    # A table point's depth equals its optical-axis coordinate.
    u, v, z = _project(image, camera.rotation, position, np.array([-0.1, 0.2, 0.0]))
    assert image.depth_m[int(round(v)), int(round(u))] == pytest.approx(z, abs=5e-3)


def test_colour_is_geom_colour_with_headlight_shading() -> None:
    model, data = _scene()
    image = _camera(model, data).capture()
    # Box top faces the camera: full colour, BGR order.
    expected = np.rint(np.array(BOX_RGBA[2::-1]) * 255)
    assert image.color_bgr[120, 160] == pytest.approx(expected, abs=1)
    # The ball darkens from its centre towards its rim.
    camera = _camera(model, data)
    u, v, _ = _project(image, camera.rotation, np.array([0.0, 0.0, 0.8]), np.array([0.15, 0.05, 0.035]))
    row = image.color_bgr[int(round(v)), :, 2].astype(int)
    centre = row[int(round(u))]
    rim = row[int(round(u)) + 10]
    assert centre > rim > int(BALL_RGBA[0] * 255 * AMBIENT) - 1


def test_no_return_is_zero_depth_and_black() -> None:
    model, data = _scene(table_size=0.05)  # the table ends just past the box
    image = _camera(model, data).capture()
    assert image.depth_m[0, 0] == 0.0
    assert (image.color_bgr[0, 0] == 0).all()
    assert image.depth_m[120, 160] > 0.0


def test_exclude_body_lets_rays_through() -> None:
    model, data = _scene(shield=True)
    blocked = _camera(model, data).capture()
    assert blocked.depth_m[0, 0] == pytest.approx(0.8 - 0.5 - 0.005, abs=1e-5)
    shield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "shield")
    clear = _camera(model, data, exclude_body=shield).capture()
    assert clear.depth_m[0, 0] == pytest.approx(0.8, abs=1e-5)


def test_depth_noise_is_seeded_and_sized() -> None:
    model, data = _scene()
    a = _camera(model, data, seed=3, depth_noise_m=0.002).capture().depth_m
    b = _camera(model, data, seed=3, depth_noise_m=0.002).capture().depth_m
    c = _camera(model, data, seed=4, depth_noise_m=0.002).capture().depth_m
    clean = _camera(model, data).capture().depth_m
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    error = (a - clean)[clean > 0]
    assert np.std(error) == pytest.approx(0.002, rel=0.05)
    assert abs(np.mean(error)) < 1e-4


def test_capture_follows_the_simulation() -> None:
    model, data = _scene()
    camera = _camera(model, data)
    before = camera.capture().depth_m[120, 160]
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ball")
    model.body_pos[ball] = [0.0, 0.0, 0.1]  # lift the ball above the box
    mujoco.mj_forward(model, data)
    after = camera.capture().depth_m[120, 160]
    assert before == pytest.approx(0.72, abs=1e-5)
    assert after == pytest.approx(0.8 - 0.17, abs=1e-4)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"look_at_m": (0.0, 0.0, 0.8)}, "look_at_m"),
        ({"width": 0}, "size"),
        ({"fov_y_deg": 190.0}, "fov_y_deg"),
        ({"depth_noise_m": -1.0}, "depth_noise_m"),
        ({"exclude_body": 99}, "exclude_body"),
    ],
)
def test_bad_settings_raise(kwargs: dict, message: str) -> None:
    model, data = _scene()
    with pytest.raises(DriverError, match=message):
        _camera(model, data, **kwargs)


def test_geom_groups_select_what_the_camera_sees() -> None:
    model, data = _scene()
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
    model.geom_group[box] = 3  # e.g. a collision-only group
    seen = _camera(model, data).capture()
    hidden = _camera(model, data, geom_groups=[0, 1, 2]).capture()
    assert seen.depth_m[120, 160] == pytest.approx(0.72, abs=1e-5)
    assert hidden.depth_m[120, 160] == pytest.approx(0.8, abs=1e-5)
    with pytest.raises(DriverError, match="geom_groups"):
        _camera(model, data, geom_groups=[6])
