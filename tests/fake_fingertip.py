"""A fingertip driver that tells its listener of each frame a test hands it, and queues none for ``poll``:
a frame reaches a listener (``Fingertip.listen``) or nowhere."""

from __future__ import annotations

from drivers.base import Fingertip, FingertipFrame


class HearingFingertip(Fingertip):
    kind = "wts_ft"
    hears_frames = True

    def __init__(self, finger: str) -> None:
        self.finger = finger

    def poll(self) -> list[FingertipFrame]:
        return []

    def last_receive_time(self) -> float | None:
        return None

    def receive(self, frame: FingertipFrame) -> None:
        """What a driver's reader thread does with a frame it has just queued."""
        self._heard(frame)
