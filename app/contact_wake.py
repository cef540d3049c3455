"""Contact-event ticks: wake a paced rig the moment a fingertip frame changes a finger's contact state.

On hardware the tree ticks on a fixed period (10 ms at the default 100 Hz), so a frame that crosses
the contact threshold would wait up to a whole tick before the tree saw it. The watch here runs the
task's own contact rule (``trees.builder.detector_for``: ζ, ψ and the fingertip type's channels and
filter) on every frame as its driver queues it, on the driver's thread, and calls ``Rig.wake_fn``
when a finger's contact state changes; the pacer then ticks at once (``drivers.hardware.rig.TickPacer``).
The tree still decides contact with its own detector: the watch only moves the tick earlier, and
nothing in trees/ knows about it. A rig without ``wake_fn`` (simulation, stubs, ``tick:
{wake_on_contact: false}``) is left as it is.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator

from drivers.base import FINGERS, FingertipFrame, Rig
from trees.builder import detector_for
from trees.numerics.detector import ContactDetector
from trees.task_model import Document

_FINGER_INDEX = {f: k for k, f in enumerate(FINGERS)}


class ContactWake:
    """Feeds frames, one at a time, to its own detector and calls ``wake`` when a finger's contact changes.

    A finger wakes at most once per ``period_s`` (by its frames' receive times): a reading that
    flickers around the threshold must not turn the tick rate, and so the closing speed, into the
    frame rate. A change inside that window is seen by the tree on its next scheduled tick. The
    fingers wake independently (so that each contact is seen at once): three touching within one
    period bring up to three ticks into it.
    Frames of several fingertips may arrive on several threads at once: one lock keeps the detector.
    """

    def __init__(self, detector: ContactDetector, wake: Callable[[], None], period_s: float) -> None:
        self._detector = detector
        self._wake = wake
        self._period_s = period_s
        self._lock = threading.Lock()
        self._contact = [False] * len(FINGERS)
        self._woke_at = [-math.inf] * len(FINGERS)
        self.wakes = 0
        """Times ``wake`` was called."""

    def on_frame(self, frame: FingertipFrame) -> None:
        k = _FINGER_INDEX.get(frame.finger)
        if k is None:
            return
        with self._lock:
            contact = bool(self._detector.update({frame.finger: (frame,)})[k])
            if contact == self._contact[k]:
                return
            self._contact[k] = contact
            if frame.receive_time_s - self._woke_at[k] < self._period_s:
                return
            self._woke_at[k] = frame.receive_time_s
            self.wakes += 1
        self._wake()


@contextlib.contextmanager
def contact_wake(rig: Rig, detector: ContactDetector, period_s: float) -> Iterator[ContactWake | None]:
    """While the block runs, ``rig``'s fingertips wake its pacer on contact changes (None: nothing to wake)."""
    if rig.wake_fn is None:
        yield None
        return
    watch = ContactWake(detector, rig.wake_fn, period_s)
    tips = list(rig.fingertips.values())
    for tip in tips:
        tip.listen(watch.on_frame)
    try:
        yield watch
    finally:
        for tip in tips:
            tip.listen(None)


def task_contact_wake(rig: Rig, document: Document, period_s: float) -> contextlib.AbstractContextManager:
    """``contact_wake`` with the task's contact rule; builds no detector for a rig that cannot be woken."""
    if rig.wake_fn is None:
        return contextlib.nullcontext()
    return contact_wake(rig, detector_for(document), period_s)
