"""Supervision leaves ticked first on every tick, in parallel with the task.

``SenseFingertips`` polls all fingertips, runs contact detection and checks
that each stream is fresh; ``DeviceHealth`` asks the hand and the arm for
faults. Either fails the supervised task (and so starts the safe-stop) with a
reason naming the device.
"""

from __future__ import annotations

from py_trees.common import Status

from drivers.base import FINGERS, Arm, Fingertip, Hand
from drivers.clock import Clock
from drivers.errors import DriverError
from trees.leaves.base import Leaf
from trees.numerics.detector import ContactDetector
from trees.state import ContactEvent, GraspState


class SenseFingertips(Leaf):
    def __init__(
        self,
        name: str,
        *,
        fingertips: dict[str, Fingertip],
        detector: ContactDetector,
        clock: Clock,
        state: GraspState,
        stale_after_s: float,
    ) -> None:
        super().__init__(name=name)
        self.fingertips, self.detector, self.clock, self.state = fingertips, detector, clock, state
        self.stale_after_s = stale_after_s
        self._since: float | None = None

    def initialise(self) -> None:
        self._since = self.clock.now()

    def update(self) -> Status:
        now = self.clock.now()
        for finger in FINGERS:
            tip = self.fingertips[finger]
            try:
                self.state.frames[finger] = tip.poll()
            except DriverError as exc:
                return self._fail(f"fingertip {finger}: {exc}")
            fault = tip.fault()
            if fault:
                return self._fail(f"fingertip {finger} ({tip.kind.value}): {fault}")
            last = tip.last_receive_time()
            reference = last if last is not None else self._since
            assert reference is not None
            if now - reference > self.stale_after_s:
                seen = "no frame yet" if last is None else f"no frame for {now - last:.3f} s"
                return self._fail(
                    f"fingertip {finger} ({tip.kind.value}) stream is stale: {seen} "
                    f"(limit {self.stale_after_s:g} s) - check its cable/port"
                )
        before = self.state.contact.tolist()
        contact = self.detector.update(self.state.frames)
        now_c = contact.tolist()
        if now_c != before:
            for k, (made, was) in enumerate(zip(now_c, before, strict=True)):
                if made != was:
                    self.state.contact_events.append(ContactEvent(now, FINGERS[k], made))
        self.state.contact = contact
        self.state.activation = self.detector.activation
        return Status.RUNNING

    def _fail(self, reason: str) -> Status:
        self.state.fail(reason)
        self.feedback_message = reason
        return Status.FAILURE

class DeviceHealth(Leaf):
    """Fails as soon as the hand or the arm reports a fault."""

    def __init__(self, name: str, *, hand: Hand, arm: Arm, state: GraspState) -> None:
        super().__init__(name=name)
        self.hand, self.arm, self.state = hand, arm, state

    def update(self) -> Status:
        for label, device in (("hand", self.hand), ("arm", self.arm)):
            fault = device.fault()
            if fault:
                self.state.fail(f"{label}: {fault}")
                self.feedback_message = fault
                return Status.FAILURE
        return Status.RUNNING
