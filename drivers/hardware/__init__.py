"""Hardware backends: serial devices (WTS-FT fingertips, the AR10 hand on a Pololu
Maestro) and the rig factory that opens every configured device for a run.

Protocol modules (``*_protocol.py``) are pure byte handling; driver modules add
the serial port and threads. Nothing here imports from ``app`` or ``trees``.
"""
