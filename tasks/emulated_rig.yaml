# yaml-language-server: $schema=schema/task.schema.json
# The whole task on the hardware backend with no devices: the real drivers talk to emulators that
# speak the devices' own protocols (three WTS-FT fingertips and the AR10's Maestro on
# pseudo-terminals; the Sawyer and the hand's IMU behind a rosbridge emulator). Two terminals:
#   graspapp emulate all --object-at 6000     (the fingers meet an object at Maestro 6000)
#   graspapp run tasks/emulated_rig.yaml
# Needs the [emulate] extra (pip install -e '.[emulate]'). The emulated arm has no physics and
# no object: the run checks the drivers, the tree and the safety guards, not a grasp's strength.
include:
  - library/objects.yaml
  - library/pre_grasps.yaml
  - library/fingertips.yaml
  - library/robot.yaml
  - library/materials.yaml    # with sim.yaml: `--backend sim` runs the same task in simulation
  - library/sim.yaml
  - library/protocols.yaml
  - hardware/emulated.yaml
task:
  name: emulated_rig
  object: can
  mass_g: 300
  fingertip: wts_ft
  pre_grasp: large_diameter   # named: the emulated rig has no camera
  protocol: study_shake
  gains: {kp1: 10, kp2: 5}
  shake:                      # one quick oscillation each way (the study's is in can_850g.yaml)
    speed_start_rad_s: 0.3
    speed_peak_rad_s: 0.5
    amplitude_deg: 3
    oscillations:
      - {axis: horizontal, joint: right_j0, count: 1}
      - {axis: vertical, joint: right_j5, count: 1}
  success: {max_slip_mm: 10}
  backend: hardware
fingertips:
  # The emulators run in another process on this computer: frames can come in bursts when it is
  # busy, so the staleness limit is looser than a real rig's 50 ms. A stopped emulator is stale
  # for good either way.
  wts_ft: {stale_after_s: 0.5}
