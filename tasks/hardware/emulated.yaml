# yaml-language-server: $schema=../schema/task.schema.json
# The devices of `graspapp emulate all`: three WTS-FT fingertips and the AR10's
# Maestro, each on a pseudo-terminal linked under /tmp/graspapp-emu/. Start the
# emulators in another terminal first:
#   graspapp emulate all            (prints the ptys; Ctrl-C stops them)
#   graspapp emulate all --object-at 6000   (an object the fingers squeeze at Maestro 6000)
# It also writes the emulated hand's exact feedback calibration to
# /tmp/graspapp-emu/ar10_calibration.txt (or run the real procedure:
#   graspapp calibrate ar10 --port /tmp/graspapp-emu/maestro --out /tmp/graspapp-emu/ar10_calibration.txt).
# The Sawyer and the hand's IMU are a rosbridge emulator on 127.0.0.1:9090 (not with
# --no-sawyer). There is no emulated BioTac or camera: `graspapp devices check
# tasks/hardware/emulated.yaml` checks the fingertips, the hand, the arm and the IMU, and
# `graspapp run tasks/emulated_rig.yaml` runs the whole task on them.
hardware:
  wts_ft:
    ports:
      thumb: /tmp/graspapp-emu/wts_thumb
      index: /tmp/graspapp-emu/wts_index
      ring: /tmp/graspapp-emu/wts_ring
    rate_hz: 200
    mode: stream
  ar10:
    port: /tmp/graspapp-emu/maestro
    calibration_file: /tmp/graspapp-emu/ar10_calibration.txt
    speed: 20
    acceleration: 10
    error_poll_s: 0.2
  sawyer:
    rosbridge_host: 127.0.0.1
    rosbridge_port: 9090
  imu:
    topic: /imu
