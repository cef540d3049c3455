# yaml-language-server: $schema=../schema/task.schema.json
# The robot: Sawyer arm (rad) and AR10 hand (Maestro units).
robot:
  arm:
    joints: [right_j0, right_j1, right_j2, right_j3, right_j4, right_j5, right_j6]
    # Intera limits and maximum joint speeds (docs/devices.md).
    limits_rad:
      right_j0: [-3.0503, 3.0503]
      right_j1: [-3.8095, 2.2736]
      right_j2: [-3.0426, 3.0426]
      right_j3: [-3.0439, 3.0439]
      right_j4: [-2.9761, 2.9761]
      right_j5: [-2.9761, 2.9761]
      right_j6: [-4.7124, 4.7124]
    max_speed_rad_s: [1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545]
    speed_fraction: 0.3
    move_timeout_s: 30
  poses:
    home: [0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161]
    # pick_up / lift / drop_off / retreat / precision_*: computed by drivers.sim.poses (FK + IK of the
    # side grasp at the simulated table's grasp region); tests/test_sim_rig.py
    # checks they still match. On the real robot, re-teach them for your table.
    pick_up: [0.1815, -0.044, -0.0083, 1.3536, 0.1874, -1.3125, 3.2762]
    lift: [0.2147, -0.3892, -0.0575, 1.6104, 0.2054, -1.2171, 3.2983]
    drop_off: [0.4932, 0.0206, 0.1804, 1.1389, 0.5019, -1.2919, 2.9625]
    retreat: [0.3917, -0.0544, 0.0862, 1.3568, 0.4046, -1.3563, 3.132]   # the open hand backed off the object
    # The precision pre-grasps' (fingertips only): the object 30 mm further off the palm and 5 mm
    # further along the fingers than at pick_up, so the pads, not the links, meet it first.
    precision_pick_up: [0.1491, -0.052, -0.0342, 1.3874, 0.1515, -1.333, 3.3147]
    precision_lift: [0.1844, -0.3985, -0.0858, 1.6383, 0.1598, -1.2306, 3.3423]
  hand:
    open: [7950, 7950, 7950, 7950, 7950, 7950]
    speed: 20
    acceleration: 10
    move_timeout_s: 10
  control:
    tick_hz: 100
