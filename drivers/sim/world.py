"""Build the simulated world in code: table, Sawyer chain, AR10-like hand, fingertips, object.

Arm: a *kinematic* chain. The seven Sawyer joints exist in MuJoCo (so the
hand has a real velocity and friction sees a moving palm), but their motion
is prescribed: ``drivers.sim.arm`` writes joint angles and velocities at
every control event, and the links carry a huge armature and gravity
compensation so that nothing the hand touches can push them off the planned
path between events. This is cheap (no arm control loop at 500 Hz, no
tuning), deterministic, and what a position-controlled industrial arm looks
like from the hand; arm links have no collision geometry (only the hand
touches the world), as the arm never comes near the table in the task.

Hand frame H (body ``hand``, fixed to the Sawyer flange): x along the
fingers (= flange z), z out of the palm (the palm normal), y across the
fingers (index at +y, ring at −y). Index and ring stand at the palm's far
edge, the thumb at its near edge leaning back, all three flexing toward +z,
so that an object held in front of the palm is caged between the fingers and
the thumb. In every finger's local frame, x runs along the finger, z is the
palmar (touching) side and the joints flex about −y.

Fingertip skins: each fingertip is a body on a short spring-loaded slide
along its palmar normal, so the skin compliance is an explicit physical
stiffness (N/mm, with a hard stop where the skin meets the core) instead of
a constraint softness that MuJoCo would scale with the bodies' masses.
Contacts between the skin and the object are explicit pairs carrying the
skin × material friction of ``materials.yaml`` (and the softer contact of a
deformable object); every other contact pair takes its friction from geom
priority.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from drivers.base import ARM_JOINTS, FINGERS, HAND_JOINTS
from drivers.errors import DriverError
from drivers.fingertips.registry import fingertip_type
from drivers.model import MaterialsSpec, Shape
from drivers.registry import RigSpec
from drivers.sim import sawyer
from drivers.sim.config import SimFingertips, SimHand, SimPhysics
from drivers.sim.memory import return_large_blocks_to_os
from drivers.sim.shapes import add_shape
from drivers.sim.surfaces import FLOOR_BELOW_TABLE_M, HAND_SURFACE, TABLE_SURFACE

# Collision bitmasks: hand links (2) touch object and table, never each other;
# skins (4) touch the table dynamically and the object only through explicit pairs.
_WORLD = {"contype": 1, "conaffinity": 7}
_HAND = {"contype": 2, "conaffinity": 0}
_SKIN = {"contype": 4, "conaffinity": 0}

PALM_HALF = (0.05, 0.035, 0.01)
PALM_CENTRE_X = 0.08
PROXIMAL_LEN, DISTAL_LEN = 0.045, 0.028
PROXIMAL_R, DISTAL_R = 0.009, 0.008
THUMB_LEAN_RAD = np.deg2rad(40.0)


def _finger_bases() -> dict[str, tuple[tuple[float, float, float], np.ndarray]]:
    s, c = np.sin(THUMB_LEAN_RAD), np.cos(THUMB_LEAN_RAD)
    thumb = np.column_stack([(-s, 0.0, c), (0.0, -1.0, 0.0), (c, 0.0, s)])
    return {
        "thumb": ((0.035, 0.0, 0.008), thumb),
        "index": ((0.130, 0.018, 0.0), np.eye(3)),
        "ring": ((0.130, -0.018, 0.0), np.eye(3)),
    }


FINGER_BASES = _finger_bases()
GRASP_CENTRE_H = np.array([0.095, 0.0, 0.038])
"""Where the open hand wants an object's axis, in H (m): 38 mm in front of the palm. The
pick-up pose is a power grasp's: the palm meets the side of an 80 mm large-diameter object
(the can, the tea cup) 2 mm before its axis reaches this point, so the palm presses on the
object (nudging it on the table within the seeded placement offset) and the closing fingers
pull it against the palm — instead of pinching it between the fingertips in front of the palm,
where only the fingertips' torsional friction stops it turning out of the hand in the shake."""
HAND_IN_FLANGE = np.column_stack([(0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0)])
"""H axes in the flange frame: fingers along the flange z, palm normal along flange x."""
HAND_OFFSET_FLANGE = np.array([0.0, 0.0, 0.0])
IMU_POS_H = np.array([0.08, 0.0, -0.022])


def hand_tool() -> tuple[np.ndarray, np.ndarray]:
    """The grasp centre as a tool frame of the flange, for ``sawyer.forward``/``inverse``."""
    return HAND_OFFSET_FLANGE + HAND_IN_FLANGE @ GRASP_CENTRE_H, HAND_IN_FLANGE


@dataclass
class WorldHandles:
    """Ids into the compiled model that the drivers need."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    hand_qpos: np.ndarray
    hand_dof: np.ndarray
    hand_actuators: np.ndarray
    lock_actuators: np.ndarray
    skin_qpos: np.ndarray
    skin_bodies: np.ndarray
    skin_geoms: np.ndarray
    finger_geoms: dict[str, list[int]]
    imu_site: int
    grasp_site: int
    object_body: int
    object_geoms: list[int]
    table_geom: int
    object_height_m: float


def _vec(v: Any) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _quat(rot: np.ndarray) -> str:
    return _vec(sawyer.matrix_quat(rot))


def _attrs(d: Mapping[str, Any]) -> str:
    return " ".join(f'{k}="{v}"' for k, v in d.items())


def _arm_xml(limits: np.ndarray) -> tuple[str, str]:
    """Nested bodies of the seven Sawyer links, returned as (open tags, close tags)."""
    opened = ['<body name="right_arm_base_link" gravcomp="1">',
              '<geom type="cylinder" size="0.08 0.06" pos="0 0 0.06" contype="0" conaffinity="0" '
              'group="1" rgba=".6 .1 .1 1"/>']
    closing = ["</body>"]
    for i, (xyz, rpy) in enumerate(sawyer.JOINT_ORIGINS):
        lo, hi = limits[i]
        opened.append(
            f'<body name="right_l{i}" pos="{_vec(xyz)}" quat="{_quat(sawyer.rpy_matrix(rpy))}" gravcomp="1">'
            f'<inertial pos="0 0 0" mass="0.05" diaginertia="1e-4 1e-4 1e-4"/>'
            f'<joint name="right_j{i}" type="hinge" axis="0 0 1" range="{lo} {hi}" armature="1000" '
            f'limited="true"/>'
            f'<geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.045" contype="0" conaffinity="0" '
            f'group="1" rgba=".7 .1 .1 1"/>')
        closing.append("</body>")
    xyz, rpy = sawyer.FLANGE_ORIGIN
    opened.append(f'<body name="right_hand" pos="{_vec(xyz)}" quat="{_quat(sawyer.rpy_matrix(rpy))}" '
                  f'gravcomp="1">')
    closing.append("</body>")
    return "".join(opened), "".join(reversed(closing))


def _fingertip_xml(finger: str, kind: str, tips: SimFingertips) -> str:
    """The skin body on its slide at the end of the distal link (local finger frame)."""
    tip = fingertip_type(kind).sim_model()
    cfg = tip.config(tips)
    geom = tip.skin_geom(finger, cfg)
    k = cfg.skin_stiffness_n_per_mm * 1000.0
    travel = cfg.skin_travel_mm / 1000.0
    mass = cfg.mass_g / 1000.0
    return (
        f'<body name="{finger}_tip" pos="{DISTAL_LEN} 0 0">'
        f'<inertial pos="0.01 0 0" mass="{mass}" diaginertia="{mass * 2e-4} {mass * 2e-4} {mass * 2e-4}"/>'
        f'<joint name="{finger}_skin" type="slide" axis="0 0 1" range="{-travel} 0" limited="true" '
        f'solreflimit="0.004 1" '
        f'stiffness="{k}" springref="0" damping="{cfg.skin_damping_ns_per_m}" armature="0.005"/>'
        f'{geom}'
        f'<site name="{finger}_skin_frame" pos="0 0 0" size="0.002"/>'
        f'</body>')


def _finger_xml(finger: str, kind: str, hand: SimHand, tips: SimFingertips) -> str:
    pos, rot = FINGER_BASES[finger]
    link_mass = hand.link_mass_g / 1000.0
    arm = hand.armature_kgm2
    damp = 0.002  # the joints' own friction; the servo's damping is in its actuator
    ranges = (hand.proximal_range_rad, hand.distal_range_rad)
    inertia = f'<inertial pos="0.02 0 0" mass="{link_mass}" diaginertia="5e-6 5e-6 5e-6"/>'
    return (
        f'<body name="{finger}_proximal" pos="{_vec(pos)}" quat="{_quat(rot)}">{inertia}'
        f'<joint name="{finger}_proximal" type="hinge" axis="0 -1 0" range="-0.05 {ranges[0] + 0.05}" '
        f'limited="true" armature="{arm}" damping="{damp}"/>'
        f'<geom name="{finger}_proximal_link" type="capsule" fromto="0 0 0 {PROXIMAL_LEN} 0 0" '
        f'size="{PROXIMAL_R}" rgba=".85 .85 .85 1" {_attrs(_HAND)}/>'
        f'<body name="{finger}_distal" pos="{PROXIMAL_LEN} 0 0">{inertia}'
        f'<joint name="{finger}_distal" type="hinge" axis="0 -1 0" range="-0.05 {ranges[1] + 0.05}" '
        f'limited="true" armature="{arm}" damping="{damp}"/>'
        f'<geom name="{finger}_distal_link" type="capsule" fromto="0 0 0 {DISTAL_LEN} 0 0" '
        f'size="{DISTAL_R}" rgba=".85 .85 .85 1" {_attrs(_HAND)}/>'
        f'{_fingertip_xml(finger, kind, tips)}'
        f'</body></body>')


def _hand_xml(kind: str, hand: SimHand, tips: SimFingertips) -> str:
    fingers = "".join(_finger_xml(f, kind, hand, tips) for f in FINGERS)
    return (
        f'<body name="hand" pos="{_vec(HAND_OFFSET_FLANGE)}" quat="{_quat(HAND_IN_FLANGE)}" gravcomp="1">'
        f'<inertial pos="0.07 0 -0.01" mass="0.9" diaginertia="2e-3 2e-3 2e-3"/>'
        f'<geom name="palm" type="box" size="{_vec(PALM_HALF)}" pos="{PALM_CENTRE_X} 0 {-PALM_HALF[2]}" '
        f'rgba=".85 .85 .85 1" {_attrs(_HAND)}/>'
        f'<geom name="wrist" type="cylinder" size="0.035 0.015" pos="0.015 0 -0.02" quat="0.7071 0 0.7071 0" '
        f'rgba=".3 .3 .3 1" contype="0" conaffinity="0" group="1"/>'
        f'<site name="imu" pos="{_vec(IMU_POS_H)}" size="0.004"/>'
        f'<site name="grasp_centre" pos="{_vec(GRASP_CENTRE_H)}" size="0.004"/>'
        f'{fingers}</body>')


def _actuators_xml(hand: SimHand) -> str:
    """Per joint: the servo drive (stall-limited) and the lead screw's ratchet brake."""
    kp = hand.servo_stiffness_nm_per_rad
    kv = hand.servo_damping_nms_per_rad
    stall, hold = hand.torque_limit_nm, hand.holding_torque_nm
    out = []
    for name in HAND_JOINTS:
        k = 0 if name.endswith("proximal") else 1
        # timeconst: the servo's own controller smooths the 10 ms steps of the Maestro pulse.
        out.append(f'<position name="{name}" joint="{name}" kp="{kp}" kv="{kv}" timeconst="0.01" '
                   f'forcelimited="true" forcerange="{-stall[k]} {stall[k]}" ctrllimited="false"/>')
    for name in HAND_JOINTS:
        k = 0 if name.endswith("proximal") else 1
        # Pushes towards closing only (the screw resists being opened, never pulls).
        out.append(f'<position name="{name}_lock" joint="{name}" kp="{kp}" forcelimited="true" '
                   f'forcerange="0 {hold[k]}" ctrllimited="false"/>')
    return "<actuator>" + "".join(out) + "</actuator>"


def _option_xml(physics: SimPhysics) -> str:
    return (f'<option timestep="{physics.timestep_s}" integrator="{physics.integrator}" '
            f'cone="{physics.cone}" noslip_iterations="{physics.noslip_iterations}" '
            f'iterations="{physics.solver_iterations}" impratio="1"/>')


def _height_m(shape: Shape) -> float:
    """An object shape's height, m."""
    if shape.kind in ("box", "tapered_box"):
        return shape.size_mm[2] / 1000.0
    if shape.kind == "sphere":
        return shape.diameter_mm / 1000.0
    return shape.height_mm / 1000.0


def friction_of(materials: MaterialsSpec, surface: str, material: str) -> float:
    try:
        return materials.friction[surface][material].mu
    except KeyError:
        raise DriverError(f"materials.friction has no value for {surface!r} against {material!r}") from None


def build_world(config: RigSpec,
                object_pose: tuple[np.ndarray, float]) -> tuple[mujoco.MjModel, WorldHandles, mujoco.MjSpec]:
    """Compile the world for ``config`` with the object at ``object_pose`` =
    (xy position m in the arm base frame, yaw rad) on the table."""
    return_large_blocks_to_os()  # each trial's world is freed whole: its memory must go back (issue 11)
    sim, materials, kind = config.sim, config.materials, config.fingertip
    if sim is None or materials is None:
        raise DriverError(f"sim backend: the task has no `{'sim' if sim is None else 'materials'}` section "
                          "(include library/sim.yaml and library/materials.yaml)")
    physics, world, hand, tips = sim.physics, sim.world, sim.hand, sim.fingertips
    arm = config.robot.arm
    limits = np.array([arm.limits_rad.of(j) for j in ARM_JOINTS], dtype=float)
    obj = config.object
    table_z = world.table_top_z_m
    gx, gy = world.grasp_region_xy_m
    arm_open, arm_close = _arm_xml(limits)
    xml = (
        '<mujoco model="graspapp_sim">'
        '<compiler angle="radian" autolimits="true"/>'
        f'{_option_xml(physics)}'
        '<visual><global offwidth="640" offheight="480"/></visual>'
        '<worldbody>'
        '<light pos="0.6 0 2" dir="0 0 -1" directional="true"/>'
        f'<geom name="table" type="box" size="0.7 0.8 0.02" pos="{gx} {gy} {table_z - 0.02}" '
        f'rgba=".55 .45 .35 1" {_attrs(_WORLD)}/>'
        # The floor catches whatever falls off the table.
        f'<geom name="floor" type="plane" size="3 3 0.1" pos="0 0 {table_z - FLOOR_BELOW_TABLE_M}" '
        f'rgba=".3 .3 .3 1" {_attrs(_WORLD)}/>'
        f'{arm_open}{_hand_xml(kind, hand, tips)}{arm_close}'
        f'<body name="object" pos="{object_pose[0][0]} {object_pose[0][1]} {table_z}" '
        f'quat="{np.cos(object_pose[1] / 2)} 0 0 {np.sin(object_pose[1] / 2)}">'
        '<freejoint name="object"/></body>'
        '</worldbody>'
        f'{_actuators_xml(hand)}'
        '</mujoco>')
    spec = mujoco.MjSpec.from_string(xml)
    solref, solimp = physics.contact_solref, physics.contact_solimp
    spec.option.o_solref = solref
    material = obj.material
    body = spec.body("object")
    obj_mu = friction_of(materials, TABLE_SURFACE, material)
    geoms = add_shape(spec, body, obj.shape, "object", rgba=[0.2, 0.4, 0.8, 1.0],
                            friction=[obj_mu, 0.005, 0.0001], contype=_WORLD["contype"],
                            conaffinity=_WORLD["conaffinity"], condim=4, solref=solref, solimp=solimp)
    object_names = [g.name for g in geoms]
    # Two geoms of equal priority take the larger friction, and MuJoCo's default is 1.0:
    # without this the table would grip every object at 1.0, not the library's value.
    spec.geom("table").friction = [obj_mu, 0.005, 0.0001]
    hand_mu = friction_of(materials, HAND_SURFACE, material)
    for name in ("palm", *(f"{f}_{p}_link" for f in FINGERS for p in ("proximal", "distal"))):
        g = spec.geom(name)
        g.friction = [hand_mu, 0.002, 0.0001]
        g.priority = 1
        g.solref, g.solimp = solref, solimp
    skin_cfg = fingertip_type(kind).sim_model().config(tips)
    skin_mu = friction_of(materials, skin_cfg.skin, material)
    torsion = skin_mu * skin_cfg.patch_radius_mm / 1000.0
    pair_solref = physics.deformable_solref if obj.deformable else solref
    pair_solimp = physics.deformable_solimp if obj.deformable else solimp
    table_mu = friction_of(materials, TABLE_SURFACE, material)
    for finger in FINGERS:
        skin = spec.geom(f"{finger}_skin")
        skin.friction = [table_mu, torsion, 0.0001]
        skin.solref, skin.solimp = solref, solimp
        for oname in object_names:
            pair = spec.add_pair()
            pair.geomname1, pair.geomname2 = f"{finger}_skin", oname
            pair.condim = 4
            pair.friction = [skin_mu, skin_mu, torsion, 0.0001, 0.0001]
            pair.solref, pair.solimp = pair_solref, pair_solimp
    model = _compile_with_mass(spec, config.mass_g / 1000.0)
    return model, _handles(model, object_names, _height_m(obj.shape)), spec


def _compile_with_mass(spec: mujoco.MjSpec, mass_kg: float) -> mujoco.MjModel:
    """Compile, then give the object the task's total mass with its geometry's inertia shape."""
    model = spec.compile()
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    scale = mass_kg / float(model.body_mass[bid])
    body = spec.body("object")
    body.explicitinertial = True
    body.mass = mass_kg
    body.ipos = model.body_ipos[bid].copy()
    body.iquat = model.body_iquat[bid].copy()
    body.inertia = model.body_inertia[bid] * scale
    return spec.compile()


def _handles(model: mujoco.MjModel, object_names: list[str], height: float) -> WorldHandles:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def gid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    def bid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def sid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)

    arm = [jid(f"right_j{i}") for i in range(7)]
    hand = [jid(n) for n in HAND_JOINTS]
    skins = [jid(f"{f}_skin") for f in FINGERS]
    return WorldHandles(
        arm_qpos=model.jnt_qposadr[arm].copy(), arm_dof=model.jnt_dofadr[arm].copy(),
        hand_qpos=model.jnt_qposadr[hand].copy(), hand_dof=model.jnt_dofadr[hand].copy(),
        hand_actuators=np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
                                 for n in HAND_JOINTS]),
        lock_actuators=np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_lock")
                                 for n in HAND_JOINTS]),
        skin_qpos=model.jnt_qposadr[skins].copy(),
        skin_bodies=np.array([bid(f"{f}_tip") for f in FINGERS]),
        skin_geoms=np.array([gid(f"{f}_skin") for f in FINGERS]),
        finger_geoms={f: [gid(f"{f}_proximal_link"), gid(f"{f}_distal_link"), gid(f"{f}_skin")]
                      for f in FINGERS},
        imu_site=sid("imu"), grasp_site=sid("grasp_centre"),
        object_body=bid("object"), object_geoms=[gid(n) for n in object_names],
        table_geom=gid("table"), object_height_m=height,
    )
