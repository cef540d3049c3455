"""The ``sim`` backend: a MuJoCo world behind the same device interfaces as the robot.

``open_rig`` builds the world for the task (``drivers.sim.world``), places
the object at the grasp region with a seeded offset, and returns a ``Rig``
whose ``advance(dt)`` steps physics by ``dt`` of simulated time. While time
passes the fingertips' frames are produced at their device rates (BioTac SP
≈ 81.5 frames/s with 27 PAC samples each, WTS-FT 400 frames/s) and queued
for ``poll()``: each frame's skin contacts are read at the physics step its
time rounds to. The WTS-FT's frames of all three fingers are computed together
at the end of ``advance`` (nobody can poll in between; the batched models give
the same values as frame by frame, see tests/test_sim_batched_frames.py); the
BioTac's (at most one per tick) right away, all three fingers in one call
straight from MuJoCo's arrays (``drivers.sim.biotac_direct``, the same values
as each model's ``frame``, see tests/test_sim_biotac_direct.py), queued at the end.
The hand's Maestro ramps update every 10 ms; the arm's planned motion is
written into the kinematic chain at every event. All
randomness (placement, sensor and feedback noise) comes from generators
spawned from the task seed, so the same seed gives the same run.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import mujoco
import numpy as np

from drivers.base import (
    ARM_JOINTS,
    FINGERS,
    GroundTruth,
    Imu,
    ImuSample,
    ObjectTracker,
    Rig,
)
from drivers.clock import ManualClock
from drivers.errors import DriverError
from drivers.fingertips.registry import fingertip_type
from drivers.registry import RigSpec
from drivers.sim import wts
from drivers.sim.arm import SimArm
from drivers.sim.biotac_direct import BiotacDirect
from drivers.sim.config import SimSpec
from drivers.sim.config import SimWorld as SimWorldSpec
from drivers.sim.hand import MAESTRO_UPDATE_S, SimHand
from drivers.sim.skin import FrameQueue, SkinLog, SkinReader
from drivers.sim.world import build_world

log = logging.getLogger(__name__)

CAMERA_HEIGHT_M = 0.45
"""Height of the simulated top camera above the table (a D435 on a stand; low enough that the
arm at home stays out of its view)."""
SETTLE_S = 0.2
"""Physics run before t = 0 so the object rests on the table, and the fingertips stream,
when the task starts."""


class SimWorld:
    """The stepped MuJoCo world and the drivers that read and drive it.

    ``sim`` is ``config.sim``, passed once its presence is checked (``open_world``).
    """

    def __init__(self, config: RigSpec, sim: SimSpec, arm_start: str = "home",
                 hand_start: np.ndarray | None = None) -> None:
        self.config = config
        self.kind = kind = config.fingertip
        streams = np.random.SeedSequence(config.seed).spawn(8)
        self._rng = [np.random.default_rng(s) for s in streams]
        self.cfg = sim
        self.model, self.h, self.spec = build_world(config, self._placement(sim.world, self._rng[0]))
        self.data = mujoco.MjData(self.model)
        # The state arrays as views, fetched once: each ``data.qpos`` builds a new numpy wrapper
        # (about 1 k instructions), and the stepping reads and writes them several times a tick.
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._skins = SkinReader(self.model, self.h.skin_geoms, self.h.skin_bodies)
        self._log = SkinLog(self._skins)
        self.dt = float(self.model.opt.timestep)
        robot = config.robot
        arm = robot.arm
        limits = np.array([arm.limits_rad.of(j) for j in ARM_JOINTS], dtype=float)
        home = np.asarray(robot.poses[arm_start], dtype=float)
        # The world starts SETTLE_S before the task's t = 0: the object settles on the
        # table and the fingertips are already streaming when the tree starts.
        self.time_s = -SETTLE_S
        self.arm = SimArm(home, limits, np.asarray(arm.max_speed_rad_s, float), lambda: self.time_s)
        hand_cfg = sim.hand
        ranges = np.tile([hand_cfg.proximal_range_rad, hand_cfg.distal_range_rad], 3)
        # How far the servo's set point may lead the joint before the rod stalls: stall / stiffness.
        # (Python floats: the lead-screw model runs at every Maestro update on six numbers.)
        self._rod_slack: list[float] = np.tile(np.asarray(hand_cfg.torque_limit_nm, float)
                                               / hand_cfg.servo_stiffness_nm_per_rad, 3).tolist()
        self.hand = SimHand(ranges, hand_cfg.feedback_slope, hand_cfg.feedback_intercept,
                            hand_cfg.feedback_noise_raw, self._rng[1],
                            np.asarray(robot.hand.open if hand_start is None else hand_start),
                            robot.hand.speed, robot.hand.acceleration, rod_slack_rad=self._rod_slack)
        tips = sim.fingertips
        self.tip = tip = fingertip_type(kind).sim_model()
        tip_cfg = tip.config(tips)
        self.fingertips = {f: FrameQueue(f, kind, tip_cfg.host_latency_s, lambda: self.time_s)
                           for f in FINGERS}
        self._models: list[Any] = [tip.model(tip_cfg, self._rng[2 + i]) for i in range(3)]
        self.frame_s = tip.frame_s
        self._kv_over_kp = hand_cfg.servo_damping_nms_per_rad / hand_cfg.servo_stiffness_nm_per_rad
        self._next_frame = -SETTLE_S + self.frame_s
        self._with_slip = tip.with_slip
        # The arm's joints as slices when they are contiguous (cheaper to write at every step).
        self._arm_qpos, self._arm_dof = _as_slice(self.h.arm_qpos), _as_slice(self.h.arm_dof)
        self._hand_act, self._lock_act = _as_slice(self.h.hand_actuators), _as_slice(self.h.lock_actuators)
        self._hand_qpos, self._hand_dof = _as_slice(self.h.hand_qpos), _as_slice(self.h.hand_dof)
        self._pending_t: list[float] = []
        self._pending_values: list[np.ndarray] = []
        # The BioTac's frames straight from MuJoCo's arrays (elliptic cones: the slip speeds come from
        # the friction rows); otherwise through SkinReader and each model's frame.
        self._direct = (BiotacDirect(self._models, self._skins, self.frame_s)
                        if self._with_slip and self._skins._elliptic else None)
        self._hand_geom, self._object_geom, self._table_geom = self._geom_lookups()
        self._next_pulse = -SETTLE_S
        self._closed = False
        self._start_state()

    @staticmethod
    def _placement(w: SimWorldSpec, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        radius = w.placement_offset_mm / 1000.0 * np.sqrt(rng.uniform())
        angle = rng.uniform(0, 2 * np.pi)
        xy = np.asarray(w.grasp_region_xy_m, float) + radius * np.array([np.cos(angle), np.sin(angle)])
        yaw = np.deg2rad(rng.uniform(-w.placement_yaw_deg, w.placement_yaw_deg))
        return xy, float(yaw)

    def _start_state(self) -> None:
        d, h = self.data, self.h
        q, _ = self.arm.state_at(0.0)
        d.qpos[h.arm_qpos] = q
        angles = self.hand.units_to_angle(self.hand.pulse)
        d.qpos[h.hand_qpos] = angles
        d.ctrl[h.hand_actuators] = angles
        self._lock: list[float] = angles.tolist()
        self._servos_at_rest = False
        """The servos' controls were written with the pulses at rest (update_pulse's same set points)."""
        d.ctrl[h.lock_actuators] = angles
        d.time = -SETTLE_S
        mujoco.mj_forward(self.model, d)
        self.advance(SETTLE_S)

    # --- stepping -------------------------------------------------------
    def _write_arm(self, t: float, span: float) -> None:
        """Put the arm where its plan has it at ``t``, moving so it reaches the plan at ``t + span``."""
        arm = self.arm
        if arm.holding():
            # A held pose: position_at(t + span) is the same pose, so (q1 − q0) / span is exactly +0.0.
            self._qpos[self._arm_qpos] = arm.held_pose()
            self._qvel[self._arm_dof] = 0.0
            return
        q0 = arm.position_at(t)
        self._qpos[self._arm_qpos] = q0
        q1 = arm.position_at(t + span)
        self._qvel[self._arm_dof] = (q1 - q0) / span

    def _observe_hand(self) -> None:
        self.hand.observe(self._qpos[self._hand_qpos], self._qvel[self._hand_dof])  # observe copies them

    def advance(self, dt_s: float) -> None:
        """Run physics for ``dt_s`` of simulated time, producing every frame that falls due."""
        if self._closed:
            raise DriverError("sim: the rig is closed")
        if dt_s < 0:
            raise DriverError(f"sim: cannot advance by {dt_s} s")
        end = self.time_s + dt_s
        while True:
            # min(frame, pulse) as the builtin picks (the first unless the second is smaller), without the call.
            event = self._next_pulse if self._next_pulse < self._next_frame else self._next_frame
            if event > end + 1e-12:
                break
            if self._next_pulse <= self._next_frame:
                self._step_until(event)
                self._maestro_update()
                self._next_pulse += MAESTRO_UPDATE_S
                continue
            self._step_until(event)
            self._read_skins()
            self._next_frame += self.frame_s
        self._step_until(end)
        self._emit_frames()
        self._observe_hand()

    def _maestro_update(self) -> None:
        """One Maestro update: the pulses move, the lead screws' brakes ratchet, and each servo is
        driven to its pulse's angle with its rod's rate fed forward through the damping.

        Per joint on Python floats (six numbers: numpy's per-call cost was most of the work), the
        same IEEE operations as the element-wise array forms."""
        angle, rate = self.hand.update_pulse()
        joints = self._qpos[self._hand_qpos].tolist()
        self._update_lock(angle, joints)
        at_rest = self.hand.at_rest
        if at_rest and self._servos_at_rest:
            return  # the pulses stood still since the last update: the servos' controls are written
        k = self._kv_over_kp
        rod_rate = self._rod_rate(angle, rate, joints)
        self._ctrl[self._hand_act] = [a + k * r for a, r in zip(angle, rod_rate, strict=True)]
        # At rest the rates are 0.0, so the control is the set point itself (a + k · 0.0 = a).
        self._servos_at_rest = at_rest

    def _rod_rate(self, pulse_angle: list[float], pulse_rate: list[float], joints: list[float]) -> list[float]:
        """How fast each servo's rod moves (rad/s): with the pulse, except while the pulse runs back
        towards a rod it is ahead of by more than the stall's deflection (the rod stalled there).

        The servo's damping acts on the rod's motion relative to the joint, so the rate of a rod
        that follows its pulse is fed forward (a finger closing freely is not dragged back by the
        damping; one blocked by the object pushes at its stall either way). A stalled rod stands
        still until the pulse is back on it: a pulse that ran on past the object and returns to
        the latched reading (the host latency, then the Maestro's acceleration limit) must not pull
        the finger open while it is still ahead of it.
        """
        # A rod returns towards its joint when |lead| > slack and lead · rate < 0 (lead = pulse − joint).
        return [0.0 if (abs(lead := p - q) > slack and lead * r < 0.0) else r
                for p, r, q, slack in zip(pulse_angle, pulse_rate, joints, self._rod_slack, strict=True)]

    def _update_lock(self, pulse_angle: list[float], joints: list[float]) -> None:
        """Ratchet the lead screws' brakes: follow a closing joint, release when told to open (the
        pulse's angle where it opens by more than 1 mrad below the lock)."""
        # Per joint: the pulse where p < lock − 1e-3, else np.maximum(lock, joint) as numpy gives it:
        # the joint unless the lock is larger (so max(0.0, −0.0) is −0.0), a NaN on either side kept.
        lock = [p if p < held - 1e-3 else (held if held > q or held != held else q)
                for p, held, q in zip(pulse_angle, self._lock, joints, strict=True)]
        if lock != self._lock:  # (a hold mostly leaves it: the controls are written already)
            self._lock = lock
            self._ctrl[self._lock_act] = lock

    def _step_until(self, t: float) -> None:
        """Step whole physics steps until the step time reaches ``t`` (to within half a step)."""
        now = self.data.time
        n = math.floor((t - now) / self.dt + 0.5)
        if n > 0:
            self._write_arm(now, n * self.dt)
            mujoco.mj_step(self.model, self.data, nstep=n)
        if t > self.time_s:  # max(time_s, t), without the builtin's call
            self.time_s = t

    def _read_skins(self) -> None:
        """Keep the skins' contacts at this frame time (WTS-FT: the frames are computed at the end of
        ``advance``, nobody can poll before, all frames of all fingers in one batch), or the frames
        themselves (BioTac SP: at most one frame per control tick)."""
        self._pending_t.append(self._next_frame)
        if self._direct is not None:
            # At most one frame per control tick: computed right away, in one pass from MuJoCo's arrays
            # (each finger's model only ever sees its own frames in order, so the values are the same).
            self._pending_values.append(self._direct.frames(self.data))
        elif self._with_slip:
            # (Pyramidal cones, in no shipped task: the per-frame model, see docs/speed.md.)
            skins = self._skins.read(self.data, with_slip=True)
            frames = [self.tip.frame(m, c) for m, c in zip(self._models, skins, strict=True)]
            self._pending_values.append(np.array(frames))
        else:
            self._log.capture(self.data)

    def _emit_frames(self) -> None:
        """Turn the contacts kept since the last call into frames and queue them."""
        if not self._pending_t:
            return
        times = self._pending_t
        self._pending_t = []
        if self._with_slip:
            pending_values, self._pending_values = self._pending_values, []
            for v, t in zip(pending_values, times, strict=True):
                for k, finger in enumerate(FINGERS):
                    self.fingertips[finger].push(v[k], t)
            return
        values = wts.frames_from(self._models, self._log.take())
        for finger, v in zip(FINGERS, values, strict=True):
            self.fingertips[finger].push_many(v, times)

    def close(self) -> None:
        self._closed = True

    # --- ground truth ---------------------------------------------------
    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        return d.site_xpos[self.h.grasp_site].copy(), d.site_xmat[self.h.grasp_site].reshape(3, 3).copy()

    def object_pos(self) -> np.ndarray:
        return self.data.xpos[self.h.object_body].copy()

    def _geom_lookups(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boolean lookups over the model's geoms: the hand's (fingers and palm), the object's, the table's."""
        palm = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "palm")
        hand, obj, table = (np.zeros(self.model.ngeom, dtype=bool) for _ in range(3))
        hand[[g for gs in self.h.finger_geoms.values() for g in gs] + ([palm] if palm >= 0 else [])] = True
        obj[list(self.h.object_geoms)] = True
        table[[self.h.table_geom] if self.h.table_geom >= 0 else []] = True
        return hand, obj, table

    def _in_contact(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether any contact is between a geom of lookup ``a`` and one of lookup ``b``."""
        d = self.data
        if d.ncon == 0:
            return False
        geom = np.asarray(d.contact.geom[: d.ncon]).reshape(d.ncon, 2)
        return bool(np.any((a[geom[:, 0]] & b[geom[:, 1]]) | (a[geom[:, 1]] & b[geom[:, 0]])))

    def hand_touches_object(self) -> bool:
        """Whether any contact is between the hand (fingers, palm) and the object."""
        return self._in_contact(self._hand_geom, self._object_geom)

    def object_on_table(self) -> bool:
        return self._in_contact(self._object_geom, self._table_geom)


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as the equivalent slice if it is a run of consecutive integers."""
    idx = np.asarray(index, dtype=int)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


class SimImu(Imu):
    """Yaw and pitch of the back of the hand: the finger axis's heading and elevation."""

    def __init__(self, world: SimWorld, noise_rad: float, rng: np.random.Generator) -> None:
        self._world = world
        self._noise = noise_rad
        self._rng = rng

    def read(self) -> ImuSample:
        # The finger axis is the rotation's first column: elements 0, 3, 6 of the row-major 3 × 3.
        x, y, z = self._world.data.site_xmat[self._world.h.imu_site].tolist()[::3]
        # math.atan2 is the C library's atan2, which numpy's float64 arctan2 calls too (except on
        # AVX-512 machines, where numpy has its own, within an ulp), without numpy's per-call cost.
        # np.hypot stays: math.hypot is Python's own algorithm and can differ in the last bit.
        yaw = math.atan2(y, x)
        pitch = math.atan2(z, float(np.hypot(x, y)))
        n_yaw, n_pitch = self._rng.normal(0.0, self._noise, 2).tolist()
        return ImuSample(self._world.time_s, yaw + n_yaw, pitch + n_pitch)


class SimTracker(ObjectTracker):
    """Slip of the object in the hand frame, and whether it left the hand."""

    def __init__(self, world: SimWorld) -> None:
        self._world = world
        self._zero: np.ndarray | None = None

    def _object_in_hand(self) -> np.ndarray:
        pos, rot = self._world.hand_pose()
        return rot.T @ (self._world.object_pos() - pos)

    def mark_grasp_closed(self) -> None:
        self._zero = self._object_in_hand()

    def read(self) -> GroundTruth:
        w = self._world
        if self._zero is None:
            return GroundTruth(0.0, False)
        rel = self._object_in_hand()
        slip = float(np.linalg.norm(rel - self._zero) * 1000.0)
        touching = w.hand_touches_object()
        table_z = w.cfg.world.table_top_z_m
        obj = w.object_pos()  # read once: nothing moves while the ground truth is read
        low = obj[2] < table_z - w.cfg.world.drop_below_table_m
        away = np.linalg.norm(obj - w.hand_pose()[0]) > 0.06 + w.h.object_height_m / 2
        dropped = bool(low or (not touching and (away or w.object_on_table())))
        return GroundTruth(slip, dropped)


def _camera(world: SimWorld, seed: int) -> Any:
    """The top camera, 80 cm above the table's grasp region looking straight down."""
    from drivers.sim.camera import SimTopCamera

    w = world.cfg.world
    x, y = w.grasp_region_xy_m
    z = w.table_top_z_m
    # Group 0 only: the table, the object and the hand; the arm's links are visual-only (group 1).
    return SimTopCamera(world.model, world.data, position_m=(x, y, z + CAMERA_HEIGHT_M), look_at_m=(x, y, z),
                        seed=seed, geom_groups=[0])


def open_world(spec: RigSpec, arm_start: str = "home",
               hand_start: np.ndarray | None = None) -> tuple[Rig, SimWorld]:
    """The rig and the world behind it (tests and benches look at the world). The arm
    starts at the pose named ``arm_start``, the hand at ``hand_start`` (default: open)."""
    if spec.sim is None:
        raise DriverError("sim backend: the task has no `sim` section (include library/sim.yaml)")
    world = SimWorld(spec, spec.sim, arm_start, hand_start)
    clock = ManualClock()

    def advance(dt_s: float) -> None:
        world.advance(dt_s)
        clock.set(world.time_s)

    rig = Rig(
        backend="sim",
        clock=clock,
        fingertips=dict(world.fingertips),
        hand=world.hand,
        arm=world.arm,
        camera=_camera(world, spec.seed),
        imu=SimImu(world, noise_rad=np.deg2rad(world.cfg.world.imu_noise_deg), rng=world._rng[6]),
        tracker=SimTracker(world),
        scene=world,
        advance_fn=advance,
        close_fn=world.close,
    )
    return rig, world


def open_rig(spec: RigSpec) -> Rig:
    """Build the simulated rig for ``spec`` (registered as backend ``sim``)."""
    return open_world(spec)[0]
