"""Where a precision pre-grasp's pads meet the object: the scan behind ``PRECISION_STANDOFF_H``.

    python bench/probe_precision_pose.py [--task tasks/cube_box.yaml] [--fingertip wts_ft]
                                         [--pre-grasp precision_disk]

Kinematics only, no dynamics: the hand stands at the power grasp's ``pick_up`` pose with the
pre-grasp's pre-shape, and the object is placed at offsets (dx along the fingers, dz off the
palm, in the hand frame H) from that pose's grasp centre. The fingers then follow the free
closing path the tree drives (every joint ``kp`` Maestro units a tick towards ``s_min``), and for
each finger the first of its geoms to touch the object is found with ``mj_geomDistance``.

Each cell of the printed table is one placement:

- ``P`` / ``p`` / ``d``: the thumb's, index's and ring's first touch is its pad (skin), its
  proximal link or its distal link; ``-``: that finger closed to its limit without touching;
- when all three pads touch first: the pads' angles to the object's faces at that touch (°), the
  thumb's/index's/ring's;
- ``*``: the palm or a finger already touches the object at the pre-shape.

docs/calibration.md (issue 12, sixth step) reads the table for the cube box.

With ``--at-standoff`` it looks instead at the placements the task really gets: the object at
``precision_pick_up``'s standoff, moved by the world's seeded placement (± ``placement_offset_mm``
along dx and dz, ± ``placement_yaw_deg``), and prints per finger the geom that touches first, the
tick of that touch, and for a pad its signed pitch (about the pad's y: negative when the pad's tip
end leads) and roll (about its x) to the face it meets, or ``edge`` where the pad's long edge meets
one of the box's vertical edges (issue 12, seventh step). ``--pre-shape``
and ``--s-min`` try another closing path. ``--opposition-scan`` tries every pre-shape on a grid
(the thumb's two joints, the index's and ring's together, 7900 down to 5400 in steps of 500), with
the box at the standoff, and prints those where all three pads touch a face first, ordered by the angle
between the opposing pads (the thumb's pitch plus the index's or the ring's, whichever is larger);
``--distal-fixed`` holds the distal joints at their pre-shape (only the proximal joints close).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.runner import rig_spec  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.base import FINGERS  # noqa: E402
from drivers.sim.poses import PRECISION_STANDOFF_H  # noqa: E402
from drivers.sim.rig import SimWorld, open_world  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
EDGE_PITCH_DEG = 0.05
"""A pad's first touch with no pitch at all is its long edge on one of the box's vertical edges (the
contact normal is then square to both edges): not a face meeting a face."""
FIRST = ("p", "d", "P")  # proximal link, distal link, pad: in the order of WorldHandles.finger_geoms


class Scene:
    """The hand at ``pick_up`` with the object on a free joint that the scan moves."""

    def __init__(self, world: SimWorld) -> None:
        self.w, self.m, self.d = world, world.model, world.data
        self.centre, self.rot = world.hand_pose()
        joint = self.m.body_jntadr[world.h.object_body]
        self.object_qpos = int(self.m.jnt_qposadr[joint])
        self.palm = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_GEOM, "palm")
        self._fromto = np.zeros(6)
        self.d.qpos[world.h.skin_qpos] = 0.0

    def place(self, dx_m: float, dz_m: float, yaw_rad: float = 0.0) -> None:
        at = self.centre + self.rot @ np.array([dx_m, 0.0, dz_m])
        q = self.object_qpos
        self.d.qpos[q:q + 2] = at[:2]
        self.d.qpos[q + 3:q + 7] = (np.cos(yaw_rad / 2.0), 0.0, 0.0, np.sin(yaw_rad / 2.0))

    def shape_hand(self, units: np.ndarray) -> None:
        self.d.qpos[self.w.h.hand_qpos] = self.w.hand.units_to_angle(units)
        mujoco.mj_kinematics(self.m, self.d)

    def gap(self, geom: int) -> tuple[float, np.ndarray]:
        """Signed distance (m) from ``geom`` to the object and the unit normal between them."""
        best, normal = np.inf, np.zeros(3)
        for target in self.w.h.object_geoms:
            dist = mujoco.mj_geomDistance(self.m, self.d, geom, target, 0.05, self._fromto)
            if dist < best:
                direction = self._fromto[3:] - self._fromto[:3]
                best, normal = dist, direction / (np.linalg.norm(direction) + 1e-12)
        return best, normal


def first_touches(scene: Scene, pre_shape: np.ndarray, s_min: np.ndarray, kp: float
                  ) -> dict[str, tuple[str, float]] | None:
    """Per finger: which geom touches first along the closing path, and (for a pad) its angle.
    None when something already touches at the pre-shape."""
    if touching_at(scene, pre_shape):
        return None
    return {finger: (kind, float(np.degrees(np.arccos(min(1.0, abs(float(local[2])))))) if kind == "P" else np.nan)
            for finger, (kind, _, local) in closing_touches(scene, pre_shape, s_min, kp).items()}


def touching_at(scene: Scene, pre_shape: np.ndarray) -> bool:
    """Whether the palm or a finger already touches the object with the hand at ``pre_shape``."""
    scene.shape_hand(pre_shape)
    geoms = [scene.palm, *(g for f in FINGERS for g in scene.w.h.finger_geoms[f])]
    return any(scene.gap(g)[0] < 0 for g in geoms)


def pitch_roll_deg(local_normal: np.ndarray) -> tuple[float, float]:
    """A pad's signed angles to the face it meets, from the contact normal in the pad's frame: pitch
    about the pad's y (negative: the tip end leads), roll about its x."""
    z = abs(float(local_normal[2]))
    return (float(np.degrees(np.arctan2(local_normal[0], z))), float(np.degrees(np.arctan2(local_normal[1], z))))


def closing_touches(scene: Scene, pre_shape: np.ndarray, s_min: np.ndarray, kp: float
                    ) -> dict[str, tuple[str, int, np.ndarray]]:
    """Per finger: the first geom to touch along the closing path, the tick of that touch, and the
    unit normal towards the object in the touching geom's body frame."""
    units = pre_shape.copy()
    scene.shape_hand(units)
    first: dict[str, tuple[str, int, np.ndarray]] = {}
    tick = 0
    while len(first) < len(FINGERS) and np.any(units > s_min):
        units = np.maximum(units - kp, s_min)
        scene.shape_hand(units)
        tick += 1
        for finger in FINGERS:
            if finger in first:
                continue
            for kind, geom in zip(FIRST, scene.w.h.finger_geoms[finger], strict=True):
                dist, normal = scene.gap(geom)
                if dist < 0:
                    first[finger] = (kind, tick, scene.d.xmat[scene.m.geom_bodyid[geom]].reshape(3, 3).T @ normal)
                    break
    return first


def at_standoff(scene: Scene, loaded_world: object, pre: np.ndarray, s_min: np.ndarray, kp: float,
                standoff_m: np.ndarray) -> None:
    offset = loaded_world.placement_offset_mm
    yaw_max = loaded_world.placement_yaw_deg
    standoff = standoff_m * 1000.0
    print(f"at the standoff (dx {standoff[0]:+.0f}, dz {standoff[2]:+.0f} mm), moved by the seeded "
          f"placement: per finger, first touch (P pad, p proximal, d distal link), tick, pad pitch / roll (°)")
    for ddx in (-offset, 0.0, offset):
        for ddz in (-offset, 0.0, offset):
            for yaw in (-yaw_max, 0.0, yaw_max):
                scene.place((standoff[0] + ddx) / 1000.0, (standoff[2] + ddz) / 1000.0, np.radians(yaw))
                first = closing_touches(scene, pre, s_min, kp)
                cells = []
                for finger in FINGERS:
                    if finger not in first:
                        cells.append(f"{finger} -")
                        continue
                    kind, tick, local = first[finger]
                    pitch, roll = pitch_roll_deg(local)
                    angles = ""
                    if kind == "P":
                        angles = " edge" if abs(pitch) < EDGE_PITCH_DEG else f" {pitch:+5.1f}/{roll:+4.1f}"
                    cells.append(f"{finger} {kind} t{tick:<3d}{angles}")
                print(f"dx {ddx:+4.0f} dz {ddz:+4.0f} yaw {yaw:+3.0f}:  " + "   ".join(cells))


def opposition_scan(scene: Scene, kp: float, distal_fixed: bool, standoff: np.ndarray, show: int = 15) -> None:
    grid = np.arange(7900.0, 5399.0, -500.0)
    found = []
    for tp, td, ip, idd in itertools.product(grid, grid, grid, grid):
        pre = np.array([tp, td, ip, idd, ip, idd])
        s_min = np.array([4300.0, td, 4300.0, idd, 4300.0, idd]) if distal_fixed else np.full(6, 4300.0)
        scene.place(standoff[0], standoff[2])
        if touching_at(scene, pre):
            continue
        first = closing_touches(scene, pre, s_min, kp)
        if len(first) < len(FINGERS) or any(first[f][0] != "P" for f in FINGERS):
            continue
        pitch = {f: pitch_roll_deg(first[f][2])[0] for f in FINGERS}
        if any(abs(p) < EDGE_PITCH_DEG for p in pitch.values()):
            continue  # an edge meets an edge: no face to seat on
        opposition = max(abs(pitch["thumb"] + pitch["index"]), abs(pitch["thumb"] + pitch["ring"]))
        ticks = [first[f][1] for f in FINGERS]
        found.append((opposition, max(ticks) - min(ticks), pre, pitch))
    found.sort(key=lambda row: (row[0], row[1]))
    print(f"{len(found)} pre-shapes on the grid have all three pads touch a face first"
          f"{' (distal joints held at their pre-shape)' if distal_fixed else ''}; the {min(show, len(found))} "
          "with the smallest angle between the opposing pads:")
    for opposition, spread, pre, pitch in found[:show]:
        print(f"  {opposition:5.1f}°  pre-shape {pre.astype(int).tolist()}  pitch thumb {pitch['thumb']:+5.1f} "
              f"index {pitch['index']:+5.1f} ring {pitch['ring']:+5.1f}  touches {spread} ticks apart")


def cell(first: dict[str, tuple[str, float]] | None) -> str:
    if first is None:
        return "*"
    kinds = "".join(first[f][0] if f in first else "-" for f in FINGERS)
    if kinds == "PPP":
        return "/".join(f"{first[f][1]:.0f}" for f in FINGERS)
    return kinds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default=str(REPO / "tasks" / "cube_box.yaml"))
    parser.add_argument("--fingertip", default=None, help="override the task's fingertip")
    parser.add_argument("--pre-grasp", default="precision_disk")
    parser.add_argument("--dx-mm", type=float, nargs=3, default=(-20, 30, 5), metavar=("FROM", "TO", "STEP"))
    parser.add_argument("--dz-mm", type=float, nargs=3, default=(0, 50, 5), metavar=("FROM", "TO", "STEP"))
    parser.add_argument("--at-standoff", action="store_true",
                        help="the seeded placements around precision_pick_up's standoff, with signed pad angles")
    parser.add_argument("--pre-shape", type=float, nargs=6, default=None, help="another pre-shape (Maestro units)")
    parser.add_argument("--s-min", type=float, nargs=6, default=None, help="other closing limits (Maestro units)")
    parser.add_argument("--standoff-mm", type=float, nargs=2, default=None, metavar=("DX", "DZ"),
                        help="with --at-standoff / --opposition-scan: another standoff than precision_pick_up's")
    parser.add_argument("--opposition-scan", action="store_true",
                        help="pre-shapes on a grid, ordered by the angle between the opposing pads")
    parser.add_argument("--distal-fixed", action="store_true",
                        help="with --opposition-scan: only the proximal joints close")
    args = parser.parse_args(argv)
    overrides = {"task.fingertip": args.fingertip} if args.fingertip else {}
    loaded = load_task(args.task, overrides)
    doc = loaded.document
    grasp = doc.pre_grasps[args.pre_grasp]
    kp = float(doc.task.gains.kp1) if doc.task.gains is not None else 10.0
    rig, world = open_world(rig_spec(loaded), arm_start="pick_up")
    scene = Scene(world)
    pre = np.asarray(args.pre_shape if args.pre_shape else grasp.pre_shape, float)
    s_min = np.asarray(args.s_min if args.s_min else grasp.s_min, float)
    standoff = (np.array([args.standoff_mm[0], 0.0, args.standoff_mm[1]]) / 1000.0 if args.standoff_mm
                else PRECISION_STANDOFF_H)
    if args.opposition_scan:
        print(f"{doc.task.object}, {doc.task.fingertip}, Kp1 {kp:g}")
        opposition_scan(scene, kp, args.distal_fixed, standoff)
        rig.close()
        return 0
    if args.at_standoff:
        print(f"{doc.task.object}, {doc.task.fingertip}, {args.pre_grasp} (pre-shape {pre.tolist()}, "
              f"s_min {s_min.tolist()}, Kp1 {kp:g})")
        at_standoff(scene, doc.sim.world, pre, s_min, kp, standoff)
        rig.close()
        return 0
    dxs = np.arange(args.dx_mm[0], args.dx_mm[1] + 1e-9, args.dx_mm[2])
    dzs = np.arange(args.dz_mm[0], args.dz_mm[1] + 1e-9, args.dz_mm[2])
    print(f"{doc.task.object}, {doc.task.fingertip}, {args.pre_grasp} (pre-shape {grasp.pre_shape}, Kp1 {kp:g}): "
          "first touch per finger (thumb, index, ring), rows dz, columns dx (mm from pick_up's grasp centre)")
    print("dz \\ dx " + "".join(f"{dx:>10.0f}" for dx in dxs))
    for dz in dzs:
        row = []
        for dx in dxs:
            scene.place(dx / 1000.0, dz / 1000.0)
            row.append(f"{cell(first_touches(scene, pre, s_min, kp)):>10s}")
        print(f"{dz:>7.0f} " + "".join(row))
    standoff = PRECISION_STANDOFF_H * 1000.0
    print(f"precision_pick_up puts the object at dx {standoff[0]:+.0f} mm, dz {standoff[2]:+.0f} mm")
    rig.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
