"""Scripted, deterministic drivers for tree-tick unit tests.

A ``StubWorld`` holds a one-dimensional stand-in for physics: each finger
meets the object's surface at a Maestro position (closing lowers the
value), and cannot close past it while the object is there. A script of
events, keyed by tick, moves surfaces (the object slipped), removes the
object (dropped), or stops a fingertip's stream (a vanished sensor).

Stubs never stand in for the simulation or the hardware in ``graspapp run``:
they are not in the backend registry; tests build them directly.
"""

from drivers.stub.world import StubEvent, StubWorld, open_stub_rig

__all__ = ["StubEvent", "StubWorld", "open_stub_rig"]
