"""The base of every leaf: py_trees' ``Behaviour`` with a leaner ``tick``.

py_trees 2.x formats a debug message and lists the ``Status`` enum on every
tick of every behaviour, whether or not debug logging is on; the tree ticks
at 100 Hz with several leaves running at once (supervision, the grasp
guard, the arm motion), so that cost adds up. ``Leaf.tick`` does exactly
what ``Behaviour.tick`` does — initialise when not RUNNING, update, reject a
non-``Status`` result as INVALID, stop on a final status, set the status,
yield itself — and formats the debug message only when py_trees' logging
level is DEBUG.
"""

from __future__ import annotations

from collections.abc import Iterator

import py_trees
from py_trees.common import Status

_STATUSES = frozenset(Status)


class Leaf(py_trees.behaviour.Behaviour):
    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """``Behaviour.tick``'s semantics (see the module docstring)."""
        if py_trees.logging.level is py_trees.logging.Level.DEBUG:
            self.logger.debug(f"{self.__class__.__name__}.tick()")
        if self.status != Status.RUNNING:
            self.initialise()
        # The old status stays in place until stop(): a leaf's terminate() may look at it.
        new_status = self.update()
        if new_status not in _STATUSES:
            self.logger.error(f"A behaviour returned an invalid status, setting to INVALID [{new_status}][{self.name}]")
            new_status = Status.INVALID
        if new_status != Status.RUNNING:
            self.stop(new_status)
        self.status = new_status
        yield self
