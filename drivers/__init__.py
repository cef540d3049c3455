"""Device interfaces and their backends (hardware, sim, stub, replay).

Nothing in this package imports from ``trees`` or ``app``: data flows from the
task down to the devices, never back up.
"""
