"""The one generic leaf for a long-running device action (Nav2's BtActionNode shape).

Concrete leaves fill in small hooks: ``on_start`` (in ``initialise``),
``on_poll`` (each ``update``: RUNNING, SUCCESS or FAILURE) and ``on_cancel``
(when halted before finishing). The timeout is a parameter; on timeout the
leaf fails with a reason in the shared state, which the safe-stop reports.
"""

from __future__ import annotations

from py_trees.common import Status

from drivers.clock import Clock
from drivers.errors import DriverError
from trees.leaves.base import Leaf
from trees.state import GraspState


class DeviceAction(Leaf):
    def __init__(self, name: str, *, clock: Clock, state: GraspState, timeout_s: float | None) -> None:
        super().__init__(name=name)
        self.clock, self.state, self.timeout_s = clock, state, timeout_s
        self._started_at: float | None = None

    def on_start(self) -> None:
        """Start the device work. Must not block."""

    def on_poll(self) -> Status:
        """Check on the work; never block."""
        return Status.SUCCESS

    def on_cancel(self) -> None:
        """Stop the work when the leaf is halted while running."""

    def initialise(self) -> None:
        self._started_at = self.clock.now()
        try:
            self.on_start()
        except DriverError as exc:
            self.state.fail(f"{self.name}: {exc}")
            self._started_at = None

    def update(self) -> Status:
        if self._started_at is None:
            return Status.FAILURE
        if self.timeout_s is not None and self.clock.now() - self._started_at > self.timeout_s:
            self.state.fail(f"{self.name}: timed out after {self.timeout_s:g} s")
            self.feedback_message = "timed out"
            return Status.FAILURE
        try:
            return self.on_poll()
        except DriverError as exc:
            self.state.fail(f"{self.name}: {exc}")
            return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self._started_at is not None:
            try:
                self.on_cancel()
            except DriverError as exc:
                self.logger.warning(f"cancelling {self.name} failed: {exc}")
        self._started_at = None
