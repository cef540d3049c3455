"""The sponge scene of the touch test: one fingertip, a sponge pushed onto it.

Scene (MuJoCo, no gravity: the fingertip faces up, the push is what counts):

- the fingertip exactly as the simulated world builds it
  (``drivers.sim.world``: skin body on its spring-loaded slide, the skin
  geometry of the fingertip type), on a fixed stand-in for the distal link;
- the sponge: a backing plate (a mocap body driven down onto the fingertip at
  a constant speed, tilted a little, seeded) carrying a bed of independent
  spring-loaded pins, each a small sphere on a slide with a hard stop at the
  sponge's thickness. A bed of springs (a Winkler foundation) is how a soft
  foam behaves locally: it conforms to the fingertip and spreads the load
  over the face. A single rigid plate would not: flat on flat, MuJoCo's box
  contacts sit at the pad's corners, where the WTS-FT has no cells, and a
  4 N push would go unfelt — an artefact, not the sensor's edge blindness.

The sponge: a soft polyurethane kitchen sponge, 40 mm thick, Young's modulus
``SPONGE_MODULUS_KPA`` = 10 kPa (open-cell foams span roughly 5-100 kPa):
each pin carries its share of the face, k_pin = E · pitch² / thickness; over
a fingertip-sized 20 × 20 mm patch that is E·A/t = 0.1 N/mm. The study does
not give its sponge's stiffness; the deformation at detection scales as 1/E,
so the measured/published ratio depends on this choice as much as on the
fingertips (``--modulus-kpa`` to try others). The deformation reported is
the sponge's deepest indentation: the largest pin compression (mm).

The skin's contacts are read with the world's own ``drivers.sim.skin``, the
frames come from the world's sensor models (``drivers.sim.biotac``,
``drivers.sim.wts``) at each device's frame rate and reach the detector after
the world's ``host_latency_s``, and contact is decided by the tree's
``ContactDetector`` built from the task's fingertip profile. The deformation
is read when the detecting frame arrives (what an observer would read off the
sponge when the system reports contact).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from app.experiments.trials import Trial, TrialRecord
from drivers.base import FINGERS, FingertipFrame
from drivers.errors import DriverError
from drivers.fingertips.registry import fingertip_type
from drivers.sim.config import SimSpec

SPONGE_MODULUS_KPA = 10.0
SPONGE_THICKNESS_MM = 40.0
SPONGE_SIZE_MM = (48.0, 33.0)
"""Sponge face (along the finger, across), larger than either fingertip."""
PIN_PITCH_MM = 3.0
PIN_RADIUS_MM = 1.5
PIN_MASS_KG = 2e-4
PIN_DAMPING_RATIO = 0.5
REFERENCE_PATCH_MM2 = 20.0 * 20.0
TILT_DEG = 5.0
"""Seeded tilt of the sponge about each horizontal axis, ± (deg)."""
START_GAP_MM = 2.0
FINGER = "index"


def patch_stiffness_n_mm(modulus_kpa: float) -> float:
    """E·A/t over a 20 × 20 mm fingertip-sized patch (N/mm)."""
    return modulus_kpa * 1e3 * REFERENCE_PATCH_MM2 * 1e-6 / (SPONGE_THICKNESS_MM * 1e-3) / 1000.0


@dataclass(frozen=True)
class Sensor:
    """A fingertip's frames: ``frame(contacts)`` gives one frame's values, due every ``period_s``,
    reaching the contact detector ``latency_s`` later (the host path the simulated world models)."""

    period_s: float
    frame: Callable[[Any], np.ndarray]
    latency_s: float = 0.0


@dataclass(frozen=True)
class PushResult:
    detected: bool
    deformation_mm: float | None
    """Sponge indentation (mm) at the first frame that registered contact."""
    force_n: float | None
    """Sponge force on the fingertip (N) at that frame."""
    time_s: float
    max_deformation_mm: float


class SpongeScene:
    """The compiled scene and the handles a push needs."""

    def __init__(self, sim: SimSpec, kind: str, *, modulus_kpa: float,
                 tilt_rad: tuple[float, float]) -> None:
        from drivers.sim import world as sim_world

        physics, tips = sim.physics, sim.fingertips
        # The world's own fingertip body (geometry, skin spring); a hook would need its private builder.
        tip_xml = sim_world._fingertip_xml(FINGER, kind, tips)
        thick, pitch, radius = SPONGE_THICKNESS_MM / 1e3, PIN_PITCH_MM / 1e3, PIN_RADIUS_MM / 1e3
        self.pin_stiffness = modulus_kpa * 1e3 * pitch * pitch / thick  # N/m
        damping = PIN_DAMPING_RATIO * 2.0 * np.sqrt(self.pin_stiffness * PIN_MASS_KG)
        nx, ny = (int(round(size / PIN_PITCH_MM)) for size in SPONGE_SIZE_MM)
        xs = (np.arange(nx) - (nx - 1) / 2.0) * pitch
        ys = (np.arange(ny) - (ny - 1) / 2.0) * pitch
        pins, pairs = [], []
        solref, solimp = sim_world._vec(physics.contact_solref), sim_world._vec(physics.contact_solimp)
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                name = f"pin_{i}_{j}"
                pins.append(
                    f'<body name="{name}" pos="{x:.6g} {y:.6g} {-thick - radius:.6g}">'
                    f'<joint name="{name}" type="slide" axis="0 0 1" range="0 {thick}" '
                    f'stiffness="{self.pin_stiffness:.6g}" damping="{damping:.6g}"/>'
                    f'<geom name="{name}" type="sphere" size="{radius}" mass="{PIN_MASS_KG}" contype="0" '
                    'conaffinity="0" rgba=".95 .85 .2 1"/></body>')
                pairs.append(f'<pair geom1="{FINGER}_skin" geom2="{name}" condim="1" solref="{solref}" '
                             f'solimp="{solimp}"/>')
        xml = (
            '<mujoco model="sponge_test"><compiler angle="radian" autolimits="true"/>'
            f'<option timestep="{physics.timestep_s}" integrator="{physics.integrator}" '
            f'cone="{physics.cone}" iterations="{physics.solver_iterations}" gravity="0 0 0"/>'
            '<worldbody>'
            f'<body name="{FINGER}_distal" pos="0 0 0">{tip_xml}</body>'
            '<body name="plate" mocap="true" pos="0 0 1">'
            f'<geom type="box" size="{nx * pitch / 2} {ny * pitch / 2} 0.002" contype="0" conaffinity="0" '
            f'rgba=".4 .4 .4 .3"/>{"".join(pins)}</body>'
            f'</worldbody><contact>{"".join(pairs)}</contact></mujoco>')
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.skin_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{FINGER}_skin")
        self.skin_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{FINGER}_tip")
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"pin_{i}_{j}")
                  for i in range(nx) for j in range(ny)]
        self.pin_qpos = m.jnt_qposadr[joints].copy()
        self.mocap = int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "plate")])
        mujoco.mj_forward(m, self.data)
        # Centre the sponge over the skin's top (its palmar side is the tip body's +z).
        top = self.data.geom_xpos[self.skin_geom].copy()
        top[2] += m.geom_size[self.skin_geom][2]
        rot = _tilt_matrix(*tilt_rad)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.reshape(9))
        face = rot @ np.array([0.0, 0.0, -thick - 2 * radius])  # plate origin → the pins' lowest points
        self._plate0 = top - face + np.array([0.0, 0.0, START_GAP_MM / 1e3])
        self.data.mocap_pos[self.mocap] = self._plate0
        self.data.mocap_quat[self.mocap] = quat
        mujoco.mj_forward(m, self.data)

    @property
    def deformation_mm(self) -> float:
        """The sponge's deepest indentation: the largest pin compression (mm)."""
        return float(self.data.qpos[self.pin_qpos].max()) * 1e3

    @property
    def force_n(self) -> float:
        """The sponge's total spring force (N)."""
        return float(self.data.qpos[self.pin_qpos].sum()) * self.pin_stiffness

    def push(self, speed_mm_s: float, sensor: Sensor, detect: Callable[[FingertipFrame], bool],
             kind: str) -> PushResult:
        """Drive the plate down at ``speed_mm_s`` until ``detect`` accepts a frame or the sponge is
        fully compressed."""
        from drivers.sim.skin import SkinReader

        m, d = self.model, self.data
        skin = SkinReader(m, [self.skin_geom], [self.skin_body])
        dt = m.opt.timestep
        travel_m = (START_GAP_MM + SPONGE_THICKNESS_MM + 10.0) / 1e3
        steps = int(travel_m / (speed_mm_s / 1e3) / dt) + 1
        peak = 0.0
        next_frame = sensor.period_s
        in_transit: deque[FingertipFrame] = deque()
        for i in range(steps):
            t = (i + 1) * dt
            d.mocap_pos[self.mocap] = self._plate0 - np.array([0.0, 0.0, speed_mm_s / 1e3 * t])
            mujoco.mj_step(m, d)
            if t + 1e-9 >= next_frame:
                next_frame += sensor.period_s
                contacts = skin.read(d)[0]
                in_transit.append(FingertipFrame(FINGER, kind, sensor.frame(contacts), t, t + sensor.latency_s))
            depth = self.deformation_mm
            peak = max(peak, depth)
            # The detector sees a frame when it arrives; the sponge has gone on being pressed meanwhile.
            while in_transit and in_transit[0].receive_time_s <= t + 1e-9:
                if detect(in_transit.popleft()):
                    return PushResult(True, depth, self.force_n, t, peak)
            if depth >= SPONGE_THICKNESS_MM - 0.05:
                break  # fully compressed: what the plate pushes now is not a sponge's press
        return PushResult(False, None, None, steps * dt, peak)


def _tilt_matrix(ax: float, ay: float) -> np.ndarray:
    cx, sx, cy, sy = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return ry @ rx


def run_trial(trial: Trial) -> TrialRecord:
    """One push of the sponge onto one fingertip at ``trial.level`` mm/s (the worker's job)."""
    from app.task_loader import load_task
    from trees.builder import detector_for

    overrides = {**dict(trial.overrides), "task.fingertip": trial.fingertip, "task.seed": trial.seed}
    loaded = load_task(trial.task_path, overrides=overrides)
    kind = trial.fingertip
    rng = np.random.default_rng(trial.seed)
    tilt = tuple(np.deg2rad(rng.uniform(-TILT_DEG, TILT_DEG, 2)))
    modulus = float(trial.param("modulus_kpa", SPONGE_MODULUS_KPA))
    sim = loaded.document.sim
    if sim is None:
        raise DriverError(f"{trial.task_path}: the touch test runs in simulation; include library/sim.yaml")
    scene = SpongeScene(sim, kind, modulus_kpa=modulus, tilt_rad=tilt)
    detector = detector_for(loaded.document)
    k = FINGERS.index(FINGER)

    def detect(frame: FingertipFrame) -> bool:
        return bool(detector.update({FINGER: [frame]})[k])

    sensor = sim_sensor(sim, kind, rng)
    result = scene.push(trial.level, sensor, detect, kind)
    return TrialRecord(
        experiment="touch", object="sponge", fingertip=trial.fingertip, level=trial.level, rep=trial.rep,
        seed=trial.seed, outcome="detected" if result.detected else "missed", sim_time_s=result.time_s,
        extra={"deformation_mm": result.deformation_mm, "force_n": result.force_n, "modulus_kpa": modulus,
               "patch_stiffness_n_mm": patch_stiffness_n_mm(modulus),
               "tilt_x_deg": float(np.rad2deg(tilt[0])), "tilt_y_deg": float(np.rad2deg(tilt[1])),
               "max_deformation_mm": result.max_deformation_mm})


def sim_sensor(sim: SimSpec, kind: str, rng: np.random.Generator) -> Sensor:
    """The simulated world's own sensor model for ``kind`` at the device's frame rate
    (BioTac SP ≈ 81.5 frames/s, WTS-FT 400 frames/s)."""
    tip = fingertip_type(kind).sim_model()
    cfg = tip.config(sim.fingertips)
    model = tip.model(cfg, rng)
    return Sensor(tip.frame_s, lambda contacts: tip.frame(model, contacts), cfg.host_latency_s)
