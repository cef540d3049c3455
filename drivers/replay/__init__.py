"""The replay backend: fingertips that play back a recording's raw frames.

``open_replay(run.mcap)`` gives a ``ReplaySession`` whose ``fingertips``
implement ``drivers.base.Fingertip``; ``graspapp replay`` feeds them to the
contact detector with other thresholds to see where contacts would differ.
"""

from drivers.replay.fingertip import ReplayFingertip, ReplaySession, open_replay

__all__ = ["ReplayFingertip", "ReplaySession", "open_replay"]
