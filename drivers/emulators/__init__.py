"""Device emulators that speak the real protocols, for tests and for trying the
hardware backend without hardware (``graspapp emulate``).

- WTS-FT and Maestro: byte-exact, on pseudo-terminals: each opens a pty pair
  in raw mode and serves the master side from one daemon thread; a driver opens
  ``.device_path`` exactly as it would open ``/dev/ttyACM0``;
- the Sawyer (and the hand's IMU): a rosbridge v2 WebSocket server on loopback;
- the BioTac's Cheetah adapter: ``drivers.hardware.cheetah_mock``, an in-process
  stand-in for the vendor library's API.
"""
