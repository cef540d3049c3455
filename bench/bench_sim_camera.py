"""How long one SimTopCamera capture takes at 320x240, against the bare ray cast.

Run: ``python bench/bench_sim_camera.py``. Baseline (same run): one
``mj_multiRay`` call for the same rays without any image assembly, so the
ratio shows the camera's own overhead; the absolute time is printed against
the 50 ms budget a capture should stay well under.
"""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np
import yaml

from drivers.model import shape_from
from drivers.sim.camera import SimTopCamera
from drivers.sim.shapes import add_shape

BUDGET_S = 0.050
REPEATS = 20


def _scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    objects = yaml.safe_load((Path(__file__).parents[1] / "tasks/library/objects.yaml").read_text())["objects"]
    spec = mujoco.MjSpec()
    table = spec.worldbody.add_geom(name="table")
    table.type = mujoco.mjtGeom.mjGEOM_PLANE
    table.size = [1.0, 1.0, 0.01]
    for i, (name, entry) in enumerate(objects.items()):
        body = spec.worldbody.add_body(name=name, pos=[-0.2 + 0.1 * i, 0.0, 0.0])
        add_shape(spec, body, shape_from(entry["shape"]), name, rgba=[0.8, 0.3, 0.2, 1.0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    model, data = _scene()
    camera = SimTopCamera(model, data, position_m=(0.0, 0.0, 0.8), look_at_m=(0.0, 0.0, 0.0))
    n = 320 * 240
    # The same field of view, as a plain grid of downward rays.
    spread = np.tan(np.radians(29.0))
    gx, gy = np.meshgrid(np.linspace(-spread * 4 / 3, spread * 4 / 3, 320), np.linspace(-spread, spread, 240))
    rays = np.column_stack([gx.ravel(), gy.ravel(), -np.ones(n)]).ravel()
    geomid, dist = np.empty(n, np.int32), np.empty(n)
    normal = np.empty(3 * n)
    pnt = np.array([0.0, 0.0, 0.8])

    def bare() -> None:
        mujoco.mj_multiRay(model, data, pnt, rays, None, True, -1, geomid, dist, normal, n, 10.0)

    baseline = _best(bare, REPEATS)
    capture = _best(camera.capture, REPEATS)
    print(f"bare mj_multiRay {n} rays: {baseline * 1e3:.1f} ms")
    print(f"SimTopCamera.capture 320x240: {capture * 1e3:.1f} ms  (ratio to bare: {capture / baseline:.2f})")
    print(f"budget {BUDGET_S * 1e3:.0f} ms: capture uses {capture / BUDGET_S:.0%} of it")


if __name__ == "__main__":
    main()
