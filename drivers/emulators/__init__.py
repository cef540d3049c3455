"""Device emulators that speak the real protocols, for tests and for trying the
hardware backend without hardware (``graspapp emulate``).

- WTS-FT and Maestro: byte-exact, on pseudo-terminals: each opens a pty pair
  in raw mode and serves the master side from one daemon thread; a driver opens
  ``.device_path`` exactly as it would open ``/dev/ttyACM0``;
- the Sawyer (and the hand's IMU): a rosbridge v2 WebSocket server on loopback.

The BioTac's Cheetah adapter is a vendor library called in-process, not a port: its tests
stand in for it with an object of the same API (``cheetah.CheetahApi``).
"""
