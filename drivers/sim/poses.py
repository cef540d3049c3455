"""Compute the task's arm poses from the world layout (FK + numeric IK).

``pick_up`` puts the open hand's grasp centre on the axis of an object
standing at the table's grasp region, ``grasp_height_m`` above the table,
fingers pointing away from the robot and the palm facing +y (the hand
comes from the robot's side of the object, so the joint-space move from
``home`` never sweeps through it); ``lift`` is the same hand 15 cm higher;
``precision_pick_up`` / ``precision_lift`` are the precision pre-grasps' (fingertips only, the
object held off the palm): they put the object's axis ``PRECISION_STANDOFF_H`` from the power
grasp's centre, so that the closing pads, not the links or the palm, meet an 80 mm object's
faces first (``bench/probe_precision_pose.py`` scans this; docs/calibration.md);
``drop_off`` sets the object down 25 cm to the left (+y) and 5 cm nearer, from 1 cm up;
``retreat`` backs the opened hand 10 cm away from it along the palm normal. The palm faces
+y and ``home`` lies at −y of the drop-off, so backing off and going home both move the
hand away from the object just set down (to the right, the move home crossed over it).
tests/test_sim_rig.py checks that tasks/library/robot.yaml holds these.
"""

from __future__ import annotations

import numpy as np

from drivers.base import ARM_JOINTS
from drivers.model import ArmSpec
from drivers.sim import sawyer, world
from drivers.sim.config import SimWorld

HAND_ROTATION = np.column_stack([(1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)])
"""Hand frame in the arm base frame for the side grasp: fingers +x, palm normal +y."""
LIFT_M = 0.15
DROP_OFFSET_M = np.array([-0.05, 0.25])
DROP_ABOVE_M = 0.01
RETREAT_M = 0.10
PRECISION_STANDOFF_H = np.array([0.005, 0.0, 0.030])
"""Where an object's axis sits, in the hand frame H, from the power grasp's centre in a precision
pre-grasp (m): 5 mm further along the fingers and 30 mm further off the palm. From the precision
disk's closing path around the 80 mm cube box (``bench/probe_precision_pose.py``): there, at dz
30 mm, the three pads touch before any link from dx -15 to +10 mm, and the worst pad's angle to
its face is smallest at +5 mm (14° BioTac SP, 16° WTS-FT); 10 mm nearer the palm, or 10 mm
further along the fingers, the index's link touches first."""


def grasp_targets(w: SimWorld) -> dict[str, np.ndarray]:
    """Grasp-centre positions (m, arm base frame) of each computed pose."""
    x, y = w.grasp_region_xy_m
    z = w.table_top_z_m + w.grasp_height_m
    # The hand moves the other way from the object's axis in H.
    precision = np.array([x, y, z]) - HAND_ROTATION @ PRECISION_STANDOFF_H
    return {
        "pick_up": np.array([x, y, z]),
        "lift": np.array([x, y, z + LIFT_M]),
        # 1 cm higher than it was picked up: an object that slid a little in the hand
        # is set down rather than pushed into the table.
        "drop_off": np.array([x + DROP_OFFSET_M[0], y + DROP_OFFSET_M[1], z + DROP_ABOVE_M]),
        # Straight back along the palm normal: the open fingers lie in the palm's plane, on the
        # hand's side of the object, so none is dragged across it.
        "retreat": np.array([x + DROP_OFFSET_M[0], y + DROP_OFFSET_M[1], z + DROP_ABOVE_M])
        - RETREAT_M * HAND_ROTATION[:, 2],
        "precision_pick_up": precision,
        "precision_lift": precision + np.array([0.0, 0.0, LIFT_M]),
    }


def compute_poses(w: SimWorld, arm: ArmSpec) -> dict[str, list[float]]:
    """Joint angles (rad) of each pose of ``grasp_targets``: each solved from the previous one so
    the moves between them stay short in joint space."""
    limits = np.array([arm.limits_rad.of(j) for j in ARM_JOINTS], dtype=float)
    # A seed with the forearm level and the elbow up: IK from it lands on the
    # branch whose move from home is collision-free (checked in tests).
    seed = np.array([0.17, -0.05, -0.03, 1.39, 0.17, -1.34, 3.29])
    tool = world.hand_tool()
    out: dict[str, list[float]] = {}
    for name, target in grasp_targets(w).items():
        if name == "precision_pick_up":  # a second chain, from the power grasp's pick-up
            seed = np.array(out["pick_up"])
        q = sawyer.inverse(target, HAND_ROTATION, seed, limits, tool)
        out[name] = [round(float(v), 4) for v in q]
        seed = q
    return out
