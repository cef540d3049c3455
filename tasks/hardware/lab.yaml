# yaml-language-server: $schema=../schema/task.schema.json
# Where the lab's devices are connected. A task runs on the robot with
#   include: [..., hardware/lab.yaml]   and   task.backend: hardware
# Prefer /dev/serial/by-id/... paths: they name the device, not the order it was
# plugged in. `graspapp devices list` shows what is connected and
# `graspapp devices check tasks/hardware/lab.yaml` tries every device below.
hardware:
  wts_ft:                       # used when task.fingertip is wts_ft
    ports:
      thumb: /dev/serial/by-id/usb-Weiss_Robotics_WTS-FT_thumb-if00
      index: /dev/serial/by-id/usb-Weiss_Robotics_WTS-FT_index-if00
      ring: /dev/serial/by-id/usb-Weiss_Robotics_WTS-FT_ring-if00
    rate_hz: 200                # frames/s per fingertip, at most 400
    mode: stream                # stream (device-timed) or poll (single-frame requests)
  ar10:
    # The Maestro's *command* port (the first of its two CDC ports, dual-port mode).
    port: /dev/serial/by-id/usb-Pololu_Corporation_Pololu_Mini_Maestro_24-Channel_USB_Servo_Controller-if00
    calibration_file: calibration/ar10.txt   # from `graspapp calibrate ar10`; relative to the working directory
    speed: 20                   # 0.25 us / 10 ms, 0 = unlimited (published default)
    acceleration: 10            # 0..255, 0 = unlimited (published default)
    error_poll_s: 0.2           # seconds between error-bit polls (also a keep-alive)
  biotac:                       # used when task.fingertip is biotac_sp
    cheetah_library: /opt/cheetah/cheetah.so
    selects: {thumb: 0x01, index: 0x02, ring: 0x04}
    bitrate_khz: 4400
  sawyer:
    rosbridge_host: 192.168.1.10   # the ROS machine running rosbridge_server
    rosbridge_port: 9090
    command_rate_hz: 100        # joint commands are re-sent at this rate (Intera's own loop: 100 Hz)
    stale_after_s: 0.5          # no joint state for this long: the arm is at fault, the task stops safely
  imu:
    topic: /hand_imu/data
    # stale_after_s: 0.5        # no sample for this long: at fault (default 0.5 s; 1.0 s when served over Zenoh)
  camera:
    kind: realsense             # or opencv with device: 0 (index) or a /dev/video path
    device: 0                   # RealSense: serial number, 0 = the first one found
  tick:
    # Tick at once when a fingertip frame changes a finger's contact state (the task's zeta and psi),
    # instead of waiting out the 10 ms period; the schedule restarts there, so the tick rate, and
    # the closing speed of Kp per tick, stay the same. false: a fixed schedule. See docs/distributed.md.
    wake_on_contact: true
