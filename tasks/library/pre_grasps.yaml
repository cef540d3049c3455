# yaml-language-server: $schema=../schema/task.schema.json
# The four pre-grasps (adapted from a human grasp database of daily living).
# Hand vectors are the 6 used AR10 joints in Maestro units (quarter-µs,
# 4200..7950, larger = more open), in the order
#   [thumb_proximal, thumb_distal, index_proximal, index_distal, ring_proximal, ring_distal].
# s_min is the most closed a joint may be driven (the closing limit), s_max the most open.
# `approach_pose` / `lift_pose` name arm poses of robot.yaml: the power grasps press the object
# against the palm (pick_up), the precision grasps hold it between the fingertips (precision_pick_up).
pre_grasps:
  sphere_3_finger:
    shape_classes: [sphere]
    pre_shape: [6200, 7600, 7400, 7900, 7400, 7900]
    s_min: [4300, 4300, 4300, 4300, 4300, 4300]
    s_max: [7950, 7950, 7950, 7950, 7950, 7950]
    approach_pose: pick_up
    lift_pose: lift
  large_diameter:
    shape_classes: [cylinder]
    pre_shape: [7300, 7900, 7900, 7900, 7900, 7900]
    s_min: [4300, 4300, 4300, 4300, 4300, 4300]
    s_max: [7950, 7950, 7950, 7950, 7950, 7950]
    approach_pose: pick_up
    lift_pose: lift
  precision_disk:
    shape_classes: [cuboid]
    pre_shape: [6400, 7900, 7600, 7900, 7600, 7900]
    s_min: [4300, 4300, 4300, 4300, 4300, 4300]
    s_max: [7950, 7950, 7950, 7950, 7950, 7950]
    approach_pose: precision_pick_up
    lift_pose: precision_lift
  precision_sphere:
    shape_classes: [prism]
    pre_shape: [6600, 7900, 7700, 7900, 7700, 7900]
    s_min: [4300, 4300, 4300, 4300, 4300, 4300]
    s_max: [7950, 7950, 7950, 7950, 7950, 7950]
    approach_pose: precision_pick_up
    lift_pose: precision_lift
