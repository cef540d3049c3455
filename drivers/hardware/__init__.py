"""Hardware backends, one module per device, and the rig factory (``rig.py``)
that opens every configured device for a run.

- WTS-FT fingertips and the AR10 hand's Pololu Maestro: USB serial (pyserial);
- BioTac SP fingertips: SPI through a Total Phase Cheetah (its C library via ctypes);
- the Sawyer arm and the hand's IMU: ROS topics through rosbridge (roslibpy);
- cameras: OpenCV ``VideoCapture`` or an Intel RealSense (pyrealsense2).

Protocol modules (``*_protocol.py``) are pure byte handling, tested alone;
driver modules add the port, the threads and the timing. Nothing here imports
from ``app`` or ``trees``.
"""
