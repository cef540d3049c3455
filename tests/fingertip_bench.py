"""A fingertip test bench: one simulated fingertip pressed onto a plate.

The fingertip (the same skin body, slide and geometry as on the hand, see
``drivers.sim.world``) hangs from a probe on a vertical slide, palmar side
down, or turned on its side (``side=True``) so that its edge meets the
surface. The probe follows a commanded height; the surface is a rigid plate
that can slide along x at a commanded speed (to force a slip). Frames come
from the same sensor models as on the rig (tests/test_sim_fingertips.py presses
the sim fingertip models with it). (The touch-sensitivity sponge is the
experiment's own scene, ``app.experiments.sponge``.)
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from drivers.fingertips.registry import fingertip_type
from drivers.sim.config import SimSpec
from drivers.sim.skin import SkinContacts, SkinReader
from drivers.sim.world import DISTAL_LEN, _fingertip_xml, _option_xml

PLATE_TOP_M = 0.0
PROBE_Z_M = 0.05


class FingertipBench:
    """One fingertip over a surface. Heights in m, forces in N, time in s."""

    def __init__(self, sim: SimSpec, kind: str, *, seed: int = 0, side: bool = False,
                 friction: float = 1.0,
                 plate_half_m: tuple[float, float] = (0.06, 0.06), plate_offset_m: tuple[float, float] = (0.0, 0.0)
                 ) -> None:
        self.kind = kind
        self.tip = tip = fingertip_type(kind).sim_model()
        cfg = tip.config(sim.fingertips)
        # Palmar side (+z of the finger frame) down; on its side: the +y edge down.
        quat = "0.7071068 0.7071068 0 0" if side else "0 1 0 0"
        # Centre the skin over the origin of the surface.
        centre_x = tip.skin_centre_x(cfg)
        surface = ('<body name="surface" pos="0 0 0"><joint name="surface" type="slide" axis="1 0 0" '
                   'damping="0" armature="10"/>'
                   f'<geom name="surface" type="box" size="{plate_half_m[0]} {plate_half_m[1]} 0.01" '
                   f'pos="{plate_offset_m[0]} {plate_offset_m[1]} {PLATE_TOP_M - 0.01}" '
                   f'friction="{friction} 0.005 0.0001" contype="1" conaffinity="7" condim="4"/></body>')
        xml = (
            '<mujoco model="fingertip_bench"><compiler angle="radian" autolimits="true"/>'
            f'{_option_xml(sim.physics)}<worldbody>{surface}'
            '<body name="probe" pos="0 0 0.05"><joint name="probe" type="slide" axis="0 0 1" armature="5"/>'
            '<inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>'
            f'<body name="finger" quat="{quat}" pos="{-DISTAL_LEN - centre_x} 0 0">'
            f'{_fingertip_xml("index", kind, sim.fingertips)}</body></body>'
            '</worldbody></mujoco>')
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._probe = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "probe")])
        self._probe_dof = int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "probe")])
        sj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "surface")
        self._surface, self._surface_dof = int(m.jnt_qposadr[sj]), int(m.jnt_dofadr[sj])
        self.skin_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "index_skin")
        self.skin_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "index_tip")
        self._skin = SkinReader(m, [self.skin_geom], [self.skin_body])
        rng = np.random.default_rng(seed)
        self.sensor: Any = tip.model(cfg, rng)
        self.frame_s = tip.frame_s
        self.height = 0.05
        self.surface_speed = 0.0
        self._next_frame = self.frame_s
        self.frames: list[tuple[float, np.ndarray]] = []
        mujoco.mj_forward(m, self.data)
        self._lowest = self._lowest_point()
        self.set_height(self._lowest + 0.01)

    def _lowest_point(self) -> float:
        """Offset (m) from the probe origin down to the skin's lowest point, at probe height 0."""
        d, m = self.data, self.model
        g = self.skin_geom
        # The skin's extent along world z: the geom's bounding box, rotated.
        rot = d.geom_xmat[g].reshape(3, 3)
        half = m.geom_size[g]
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            extent = float(np.abs(rot[2, :]) @ half)
        else:  # ellipsoid
            extent = float(np.sqrt(((rot[2, :] * half) ** 2).sum()))
        return float(PROBE_Z_M + d.qpos[self._probe] - (d.geom_xpos[g][2] - extent))

    def set_height(self, gap_m: float) -> None:
        """Put the skin's lowest point ``gap_m`` above the (unloaded) surface, at rest."""
        self.height = gap_m - PROBE_Z_M + self._lowest
        self.data.qpos[self._probe] = self.height
        self.data.qvel[self._probe_dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def run(self, duration_s: float, descend_m_s: float = 0.0) -> None:
        """Step for ``duration_s``, moving the probe down at ``descend_m_s`` and the plate
        along x at ``surface_speed``, recording frames at the device rate."""
        dt = self.model.opt.timestep
        for _ in range(int(round(duration_s / dt))):
            self.height -= descend_m_s * dt
            self.data.qpos[self._probe] = self.height
            self.data.qvel[self._probe_dof] = -descend_m_s
            self.data.qvel[self._surface_dof] = self.surface_speed
            mujoco.mj_step(self.model, self.data)
            if self.data.time >= self._next_frame - 1e-9:
                self.frames.append((self._next_frame, self.frame()))
                self._next_frame += self.frame_s

    def contacts(self, with_slip: bool = True) -> SkinContacts:
        return self._skin.read(self.data, with_slip)[0]

    def frame(self) -> np.ndarray:
        return self.tip.frame(self.sensor, self.contacts(with_slip=self.tip.with_slip))

    @property
    def normal_force_n(self) -> float:
        return float(self.contacts(with_slip=False).force_n.sum())
