"""One WTS-FT pad, as the product builds it, pressed by a test body: both sensor models read it (issue 12).

The world: the product's fingertip (``drivers.sim.world._fingertip_xml``: the skin body on its
spring slide, the pad box of ``WtsTip.skin_geom``) on a fixed finger, the physics options of
``sim.physics`` (``world._option_xml``), the skin × object contact pair with the product's
solref/solimp and friction (``build_world``'s rule), gravity off so the pressing force is known.
A test body on a damped vertical slide is pushed onto the pad's face with a constant force.

Two sensors read the settled contact:

- the product's cell model, ``drivers.sim.wts.WtsModel`` on ``drivers.sim.skin.SkinReader``'s
  contacts (counts, 0..4095);
- MuJoCo's ``tactile`` sensor on a non-colliding 4 × 8 ``plate`` mesh lying on the pad's face, its
  vertices on the cell centres of ``drivers.sim.wts.pad_geometry`` (depth of each vertex inside the
  touching geom, m). ``TactileWorld.depth`` returns them in the device's row-major order (x across
  fastest, row 0 at the finger's base), matched vertex by vertex to the cell centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

from app.task_loader import load_task
from drivers.base import WTS_COLS, WTS_ROWS
from drivers.fingertips.wts_ft import WTS_FT
from drivers.sim import world as sim_world
from drivers.sim import wts
from drivers.sim.config import SimSpec, SimWts
from drivers.sim.skin import SkinReader
from trees.task_model import FingertipProfile

REPO = Path(__file__).resolve().parent.parent
FINGER = "index"
PLATE_THICKNESS_M = 1e-4
"""z scale of the builtin plate (it lies at z = −scale): thin, so the vertices sit on the face."""
START_GAP_M = 2e-4
SETTLE_S, MAX_SETTLE_S = 0.3, 3.0
STILL_M_S = 1e-5
PROBE_DAMPING_NS_M = 20.0
"""The test body's slide damping: settles the skin's spring faster, changes no static force."""


@dataclass(frozen=True)
class Product:
    """What the product's task files say about the WTS-FT and the objects (never re-typed here)."""

    sim: SimSpec
    rule: FingertipProfile
    friction: dict[str, float]
    """skin (rubber) × material Coulomb friction, materials.friction."""
    can_radius_m: float
    box_half_m: float
    """Half the cube box's size (the flat wooden face, the box's edge)."""

    @property
    def pad(self) -> SimWts:
        return self.sim.fingertips.wts_ft

    @property
    def zeta_counts(self) -> float:
        return self.rule.zeta * self.rule.full_scale_counts


@cache
def product() -> Product:
    can = load_task(REPO / "tasks" / "can_850g.yaml", {"task.fingertip": WTS_FT.name}).document
    box = load_task(REPO / "tasks" / "cube_box.yaml", {"task.fingertip": WTS_FT.name}).document
    skin = box.sim.fingertips.wts_ft.skin
    friction = {m: box.materials.friction[skin][m].mu for m in box.materials.friction[skin]}
    return Product(box.sim, box.fingertip, friction, can.object.shape.diameter_mm / 2000.0,
                   min(box.object.shape.size_mm) / 2000.0)


@dataclass(frozen=True)
class Probe:
    """A test body: its MuJoCo primitive, where its lowest point meets the face, and its tilt."""

    label: str
    kind: str  # "sphere", "cylinder" (axis across the pad), "box"
    material: str
    at_xy_m: tuple[float, float]
    """Skin-frame (x along the finger, y across) point of the face the body first touches."""
    tilt_deg: float = 0.0
    """Rotation about the pad's y axis; for a box the face rises towards the finger's base."""
    mass_kg: float = 0.2


def cell_centre(row: int, col: int) -> tuple[float, float]:
    centres, _, _ = wts.pad_geometry(product().pad)
    x, y = centres[row * WTS_COLS + col]
    return float(x), float(y)


def cases() -> list[Probe]:
    """The comparison's test bodies (bench/compare_wts_tactile.py prints the table)."""
    pad = product().pad
    centres, _, area = wts.pad_geometry(pad)
    mid = (float(area[0]), 0.0)
    rim_y = pad.size_mm[1] / 2000.0 - (pad.size_mm[1] / 2000.0 - area[3]) / 2.0  # halfway across the rim
    tip_x = pad.size_mm[0] / 1000.0 - wts.INSET_X_M
    row3 = cell_centre(3, 1)
    return [
        Probe("sphere r10, matrix centre", "sphere", "wood", mid),
        Probe("sphere r10, on cell (2,1)", "sphere", "wood", cell_centre(2, 1)),
        Probe("sphere r10, on cell (6,0)", "sphere", "wood", cell_centre(6, 0)),
        Probe("sphere r10, on the rim", "sphere", "wood", (cell_centre(4, 3)[0], rim_y)),
        Probe("can lying across, centre", "cylinder", "foil_plastic", mid),
        Probe("flat wooden face, square", "box", "wood", mid),
        Probe("flat wooden face, 5 deg", "box", "wood", (tip_x, 0.0), 5.0),
        Probe("flat wooden face, 16 deg", "box", "wood", (tip_x, 0.0), 16.0),
        Probe("box edge across, on row 3", "box", "wood", (row3[0], 0.0), 45.0),
        Probe("box edge across, between rows", "box", "wood", mid, 45.0),
    ]


SPHERE_R_M = 0.010


def _probe_geom(p: Probe, prod: Product) -> tuple[str, np.ndarray, np.ndarray]:
    """(geom XML in the probe body's frame, body start position, body quaternion), skin frame."""
    _, face_z, _ = wts.pad_geometry(prod.pad)
    x, y = p.at_xy_m
    t = math.radians(p.tilt_deg)
    about_y = np.array([math.cos(t / 2), 0.0, math.sin(t / 2), 0.0])
    if p.kind == "sphere":
        return (f'<geom name="probe" type="sphere" size="{SPHERE_R_M}"/>',
                np.array([x, y, face_z + SPHERE_R_M + START_GAP_M]), np.array([1.0, 0.0, 0.0, 0.0]))
    if p.kind == "cylinder":
        r = prod.can_radius_m
        # MuJoCo's cylinder axis is its z: turned about x it lies across the pad (skin y).
        return (f'<geom name="probe" type="cylinder" size="{r} {3 * prod.pad.size_mm[1] / 2000.0}" '
                f'quat="{math.cos(math.pi / 4)} {math.sin(math.pi / 4)} 0 0"/>',
                np.array([x, y, face_z + r + START_GAP_M]), np.array([1.0, 0.0, 0.0, 0.0]))
    h = prod.box_half_m
    if p.tilt_deg == 45.0:  # an edge down, along skin y
        return (f'<geom name="probe" type="box" size="{h} {h} {h}"/>',
                np.array([x, y, face_z + h * math.sqrt(2.0) + START_GAP_M]), about_y)
    # A flat face: the face's plane passes START_GAP above the touching point (x, y, face_z),
    # the box's face centred over the pad's centre along the face.
    _, _, area = wts.pad_geometry(prod.pad)
    down = np.array([-math.sin(t), 0.0, -math.cos(t)])  # the face's outward normal
    along = np.array([math.cos(t), 0.0, -math.sin(t)])  # the face's x axis
    touch = np.array([x, y, face_z + START_GAP_M])
    face_centre = touch + along * ((area[0] - x) / math.cos(t))
    return (f'<geom name="probe" type="box" size="{h} {h} {h}"/>', face_centre - down * h, about_y)


def _vec(v: np.ndarray) -> str:
    return " ".join(f"{float(c):.9g}" for c in v)


def world_xml(p: Probe, with_tactile: bool = True, flip_plate: bool = False, taxels_per_cell: int = 1) -> str:
    """The MJCF of one case: the product's fingertip on a fixed finger, the probe, the plate
    (``flip_plate``: turned over, its −z away from the object, the same vertices; ``taxels_per_cell``
    k: k × k vertices tile each cell instead of one on its centre)."""
    prod = product()
    pad = prod.pad
    pitch = pad.cell_pitch_mm / 1000.0
    _, face_z, area = wts.pad_geometry(pad)
    tip = sim_world._fingertip_xml(FINGER, WTS_FT.name, prod.sim.fingertips)
    # The plate's vertices sit at the centres of its n × m cells spanning ±scale: 4 across (its x,
    # turned onto skin y), 8 along (its y, onto skin x). It lies at z = −scale_z in its own frame.
    # Turned over (half a turn about the skin's x + y diagonal) it lies at z = +scale_z instead.
    quat, z = ((0.0, math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0), face_z - PLATE_THICKNESS_M) if flip_plate \
        else ((math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)), face_z + PLATE_THICKNESS_M)
    plate = (f'<geom name="plate" type="mesh" mesh="plate" pos="{area[0]} 0 {z}" quat="{_vec(np.array(quat))}" '
             f'contype="0" conaffinity="0" mass="0" group="3"/>')
    anchor = f'<site name="{FINGER}_skin_frame"'
    assert anchor in tip, "the product's fingertip XML changed: the plate has nowhere to go"
    tip = tip.replace(anchor, plate + anchor, 1)
    geom, pos, quat = _probe_geom(p, prod)
    sensor = ('<sensor><tactile name="cells" geom="plate" mesh="plate"/></sensor>' if with_tactile else "")
    return (
        '<mujoco model="wts_tactile"><compiler angle="radian" autolimits="true"/>'
        f'{sim_world._option_xml(prod.sim.physics)}'
        f'<asset><mesh name="plate" builtin="plate" params="{WTS_COLS * taxels_per_cell} {WTS_ROWS * taxels_per_cell}" '
        f'scale="{WTS_COLS * pitch / 2} {WTS_ROWS * pitch / 2} {PLATE_THICKNESS_M}"/></asset>'
        # The finger's distal end at the origin: the skin body's frame is the world's.
        f'<worldbody><body name="finger" pos="{-sim_world.DISTAL_LEN} 0 0">{tip}</body>'
        f'<body name="probe_body" pos="{_vec(pos)}" quat="{_vec(quat)}">'
        f'<joint name="press" type="slide" axis="{_vec(_body_z(quat))}" damping="{PROBE_DAMPING_NS_M}"/>'
        f'<inertial pos="0 0 0" mass="{p.mass_kg}" diaginertia="1e-4 1e-4 1e-4"/>{geom}</body>'
        f'</worldbody>{sensor}</mujoco>')


def _body_z(quat: np.ndarray) -> np.ndarray:
    """The world z axis in the probe body's frame (its slide presses straight down the face normal)."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])


class TactileWorld:
    """One case compiled: press it, read both models."""

    def __init__(self, p: Probe, with_tactile: bool = True, flip_plate: bool = False,
                 taxels_per_cell: int = 1) -> None:
        prod = product()
        self.probe = p
        self._k = taxels_per_cell
        spec = mujoco.MjSpec.from_string(world_xml(p, with_tactile, flip_plate, taxels_per_cell))
        spec.option.gravity = [0.0, 0.0, 0.0]
        physics = prod.sim.physics
        spec.option.o_solref = physics.contact_solref
        skin = spec.geom(f"{FINGER}_skin")
        skin.solref, skin.solimp = physics.contact_solref, physics.contact_solimp
        probe = spec.geom("probe")
        probe.solref, probe.solimp = physics.contact_solref, physics.contact_solimp
        probe.contype, probe.conaffinity = 0, 0  # touches the skin only through the pair, as objects do
        # The product's skin × object pair (build_world): condim 4, skin friction, torsion.
        mu = prod.friction[p.material]
        torsion = mu * prod.pad.patch_radius_mm / 1000.0
        pair = spec.add_pair()
        pair.geomname1, pair.geomname2 = f"{FINGER}_skin", "probe"
        pair.condim = 4
        pair.friction = [mu, mu, torsion, 0.0001, 0.0001]
        pair.solref, pair.solimp = physics.contact_solref, physics.contact_solimp
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._skin_body = m.body(f"{FINGER}_tip").id
        self._probe_body = m.body("probe_body").id
        self.reader = SkinReader(m, [m.geom(f"{FINGER}_skin").id], [self._skin_body])
        self.cells = wts.WtsModel(prod.pad, np.random.default_rng(1))
        self._order = self._vertex_order() if with_tactile else None

    def _vertex_order(self) -> np.ndarray:
        """For each device cell (row-major, x across fastest), the plate vertices inside it: (32, k²).
        With one vertex per cell it must sit on the cell's centre; with k × k they must tile the cell
        symmetrically (their mean on its centre)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mesh, geom = m.mesh("plate").id, m.geom("plate").id
        adr, n = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        vert = m.mesh_vert[adr:adr + n].astype(float)
        world = d.geom_xpos[geom] + vert @ d.geom_xmat[geom].reshape(3, 3).T
        rot = d.xmat[self._skin_body].reshape(3, 3)
        local = (world - d.xpos[self._skin_body]) @ rot
        centres, face_z, _ = wts.pad_geometry(product().pad)
        nearest = np.linalg.norm(centres[:, None, :] - local[None, :, :2], axis=2).argmin(axis=0)
        groups = [np.flatnonzero(nearest == c) for c in range(len(centres))]
        if any(len(g) != self._k ** 2 for g in groups) or np.abs(local[:, 2] - face_z).max() > 1e-6:
            raise AssertionError("the plate's vertices do not tile the cells evenly on the face")
        order = np.array(groups)
        worst = float(np.linalg.norm(local[order, :2].mean(axis=1) - centres, axis=1).max())
        if worst > 1e-6:
            raise AssertionError(f"the plate's vertices are not centred on the cells (worst {worst * 1000:.3f} mm)")
        return order

    @property
    def native_order_is_device_order(self) -> bool:
        return self._order is not None and bool((self._order[:, 0] == np.arange(len(self._order))).all())

    def press(self, force_n: float) -> float:
        """Push the probe onto the face with ``force_n`` until it is still; returns the settle time (s)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.xfrc_applied[self._probe_body, 2] = -force_n
        still_needed = int(0.05 / m.opt.timestep)
        still = 0
        while d.time < MAX_SETTLE_S:
            mujoco.mj_step(m, d)
            still = still + 1 if np.abs(d.qvel).max() < STILL_M_S else 0
            if d.time >= SETTLE_S and still >= still_needed:
                break
        else:
            raise AssertionError(f"{self.probe.label} at {force_n} N did not settle in {MAX_SETTLE_S} s")
        mujoco.mj_forward(m, d)
        return float(d.time)

    def wts_counts(self) -> np.ndarray:
        """The product's cell model on the current contacts: (32,) counts, device order."""
        return self.cells.frame(self.reader.read(self.data)[0]).astype(float)

    def depth(self) -> np.ndarray:
        """MuJoCo's tactile sensor: (32,) penetration depth (m) per cell, device order: at the cell's
        centre, or with k × k vertices per cell their mean (a cell reads its whole area)."""
        if self._order is None:
            raise ValueError("this world was built without the tactile sensor")
        s = self.model.sensor("cells")
        depths = self.data.sensordata[s.adr[0]:s.adr[0] + self._order.size]
        return depths[self._order].mean(axis=1)

    def contact_force_n(self) -> float:
        """Total normal force the skin feels (N): checks the press reached its force."""
        return float(self.reader.read(self.data)[0].force_n.sum())

    def skin_slide_m(self) -> float:
        """How far the skin's spring slide is pushed in (m, ≥ 0)."""
        j = self.model.joint(f"{FINGER}_skin")
        return float(-self.data.qpos[j.qposadr[0]])
