"""Defaults of the ``hardware:`` section, in one place: the rig reads plain data and
falls back to these; ``app.hardware_model`` shows the same values in its schema."""

from __future__ import annotations

WTS_RATE_HZ = 200.0
"""Frames per second asked of each WTS-FT (the device allows up to about 400)."""
WTS_MAX_RATE_HZ = 400.0
WTS_MODE = "stream"

AR10_SPEED = 20
"""Maestro speed, 0.25 µs / 10 ms (the published default)."""
AR10_ACCELERATION = 10
AR10_ERROR_POLL_S = 0.2
"""Seconds between *get errors* polls: keeps a Maestro serial timeout from firing
and notices promptly when the Maestro has sent the servos home."""

BIOTAC_SELECTS = {"thumb": 0x01, "index": 0x02, "ring": 0x04}
BIOTAC_BITRATE_KHZ = 4400

SAWYER_ROSBRIDGE_PORT = 9090
SAWYER_COMMAND_RATE_HZ = 100.0
"""Intera's own move loop re-sends joint commands at 100 Hz."""
