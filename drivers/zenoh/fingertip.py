"""A fingertip served by ``graspapp serve`` on another computer, as a local driver to the tree.

Frames arrive on the finger's topic key (``keys.topic_key``) as the recordings' FingertipFrame
messages and queue for ``poll``; ``receive_time_s`` is when this computer had them, on the rig's
clock, so the tree's staleness check works as on a local port. The server holds one liveliness
token per served fingertip: when it goes (process killed, cable pulled, network down past the
lease) ``fault()`` names the device and the host, and the tree's fingertip guard trips into the
safe stop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from drivers.base import FINGERS, Fingertip, FingertipFrame, QueuedFingertip
from drivers.clock import Clock
from drivers.hardware.config import ZENOH_CONNECT_TIMEOUT_S
from drivers.replay.format import FINGERTIP_FRAME_TYPE, fingertip_topic
from drivers.zenoh.session import RemoteDevice, ZenohLink
from drivers.zenoh.wire import decode_fingertip_frame

MAX_QUEUED = 4096
"""Frames kept between polls (seconds of a 400 Hz stream); older ones are dropped, counted."""


class ZenohFingertip(RemoteDevice, QueuedFingertip):

    def __init__(self, finger: str, kind: str, link: ZenohLink, clock: Clock,
                 connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S) -> None:
        self.finger, self.kind = finger, kind
        self._clock = clock
        QueuedFingertip.__init__(self, MAX_QUEUED)
        self._problem: str | None = None
        self._open(link, f"fingertip {finger}", fingertip_topic(finger), FINGERTIP_FRAME_TYPE, connect_timeout_s,
                   "the fingertips are plugged into", self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        now = self._clock.now()
        try:
            kind, values, device_time_s = decode_fingertip_frame(sample.payload.to_bytes())
            frame = FingertipFrame(self.finger, kind, values, device_time_s, now)
        except Exception as exc:  # noqa: BLE001 - a bad sample is a device fault, reported by fault()
            self._problem = f"a sample on {sample.key_expr} does not decode as {FINGERTIP_FRAME_TYPE}: {exc}"
            return
        if frame.kind != self.kind:
            self._problem = f"the server sends {frame.kind} frames, the task expects {self.kind}"
            return
        self._queue(frame)

    def fault(self) -> str | None:
        return self.gone or self._problem

def open_zenoh_fingertips(kind: str, endpoints: Sequence[str], clock: Clock,
                          connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S) -> dict[str, Fingertip]:
    """The three fingertips of ``kind`` served at ``endpoints``, sharing one session."""
    link = ZenohLink(endpoints)
    out: dict[str, Fingertip] = {}
    link.hold()  # held while opening, so that a failed finger does not close the others' session
    try:
        for finger in FINGERS:
            out[finger] = ZenohFingertip(finger, kind, link, clock, connect_timeout_s)
    except BaseException:
        for tip in out.values():
            tip.close()
        raise
    finally:
        link.release()
    return out
