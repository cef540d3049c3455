"""Byte-exact device emulators on pseudo-terminals, for tests and for trying the
hardware backend without hardware (``graspapp emulate``).

Each emulator opens a pty pair, puts it in raw mode and serves the master side
from one daemon thread; a driver opens ``.device_path`` exactly as it would
open ``/dev/ttyACM0``.
"""
