# yaml-language-server: $schema=../schema/task.schema.json
# Protocols: named step lists a task runs with `task.protocol: NAME`.
# A step is a name or a one-key mapping to its parameters; parameters left out come
# from the task (grasp: task.gains.kp1, hold_object: task.gains.kp2, shake: task.shake,
# lift: the pre-grasp's lift pose). With `pre_grasp: auto`, detect is placed before pick_up.
# The grasp guard, the sensing supervision and the safe stop are placed by the compiler.
protocols:
  # The study's (Machado & McGinnity): grasp, lift, shake, carry to the drop-off, release, home.
  study_shake:
    - idle
    - pick_up
    - grasp
    - hold_object:
        steps:
          - lift
          - shake
          - move: {pose: drop_off}
    - release
    - home
  # The slip test's (`graspapp experiment slip`): the object lifted, then held still while it is
  # pulled out of the grasp. The grasp guard acts through the pull (Kp2), as through every held
  # step: a finger that loses contact closes again. The wait outlasts the force staircase.
  slip_pull:
    - idle
    - pick_up
    - grasp
    - hold_object:
        steps:
          - lift
          - wait: {s: 120}
    - release
    - home
