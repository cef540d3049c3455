# yaml-language-server: $schema=../schema/task.schema.json
# The emulated rig of emulated.yaml, with the fingertips and the hand served over Zenoh on this
# computer (loopback) - a distributed rig without devices, in three terminals:
#   graspapp emulate all --object-at 6000                   (the emulators)
#   graspapp serve tasks/hardware/emulated_served.yaml      (serves them on tcp/127.0.0.1:7447)
#   graspapp devices check tasks/hardware/emulated_served.yaml   (or a run whose task includes this file,
#                                                           with a sawyer: section as in lab.yaml)
# On two computers, write the serving computer's address in endpoints, on both.
# The IMU is served too: the serving computer reads it over the sawyer: section's rosbridge (the
# emulated Sawyer of `graspapp emulate all`); the workstation drives the arm over the same
# rosbridge itself. The emulated rig has no camera; on a real rig `camera:` takes the same
# transport: zenoh and endpoints.
hardware:
  wts_ft:
    transport: zenoh
    endpoints: [tcp/127.0.0.1:7447]
    ports:
      thumb: /tmp/graspapp-emu/wts_thumb
      index: /tmp/graspapp-emu/wts_index
      ring: /tmp/graspapp-emu/wts_ring
    rate_hz: 200
    mode: stream
    # connect_timeout_s: 10       # how long a run waits for graspapp serve to announce them (default 10 s)
  ar10:
    transport: zenoh
    endpoints: [tcp/127.0.0.1:7447]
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
    transport: zenoh
    endpoints: [tcp/127.0.0.1:7447]
