"""``graspapp serve`` publishes a frame from its driver's reader as the driver queues it (no poll period),
and still publishes the queue of a driver that does not tell of its frames.

In-process, on loopback: ``app.serving.serve`` in a thread with fake fingertip drivers in place of
the serial ones, and the workstation's real ``transport: zenoh`` drivers receiving.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from app.serving import serve
from drivers.base import FINGERS, Fingertip, FingertipFrame
from drivers.clock import WallClock
from drivers.hardware.config import HardwareSpec
from tests.fake_fingertip import HearingFingertip
from tests.loopback import free_port
from tests.waiting import wait_for

pytest.importorskip("zenoh")


class _Queueing(Fingertip):
    """Only queues its frames for ``poll`` (like a plug-in driver written before listeners)."""

    kind = "wts_ft"

    def __init__(self, finger: str) -> None:
        self.finger = finger
        self.queue: list[FingertipFrame] = []
        self.lock = threading.Lock()

    def poll(self) -> list[FingertipFrame]:
        with self.lock:
            out, self.queue = self.queue, []
        return out

    def last_receive_time(self) -> float | None:
        return None


@pytest.fixture
def served(monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[dict[str, Fingertip], str, Any]]:
    drivers: dict[str, Fingertip] = {"thumb": HearingFingertip("thumb"), "index": _Queueing("index"),
                                     "ring": HearingFingertip("ring")}
    monkeypatch.setattr("drivers.hardware.rig.open_wts_fingertips", lambda section, clock: drivers)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    spec = HardwareSpec.model_validate({"wts_ft": {
        "ports": {f: f"/dev/fake-{f}" for f in FINGERS}, "transport": "zenoh", "endpoints": [endpoint]}})
    stop, ready = threading.Event(), threading.Event()
    failed: list[BaseException] = []
    serving: list[Any] = []

    def on_ready(what: Any) -> None:
        serving.append(what)
        ready.set()

    def run() -> None:
        try:
            serve(spec, "test-host", stop, on_ready=on_ready)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            failed.append(exc)
            ready.set()

    server = threading.Thread(target=run, daemon=True)
    server.start()
    try:
        wait_for(ready.is_set, what="the server ready")
        assert not failed, failed
        yield drivers, endpoint, serving[0]
    finally:
        stop.set()
        server.join(10.0)
    assert not server.is_alive()
    assert all(tip._listener is None for tip in drivers.values())  # noqa: SLF001 - let go on exit


def _frame(finger: str, level: int) -> FingertipFrame:
    return FingertipFrame(finger, "wts_ft", np.full(32, level, dtype=np.uint16), 0.5, 1.0)


def test_a_heard_frame_is_published_by_the_reader_and_a_queued_one_by_the_loop(served: Any) -> None:
    from drivers.zenoh.fingertip import open_zenoh_fingertips

    drivers, endpoint, _ = served
    tips = open_zenoh_fingertips("wts_ft", [endpoint], WallClock())
    got: dict[str, list[FingertipFrame]] = {f: [] for f in FINGERS}
    try:
        def heard_after_sending(finger: str, send: Callable[[], None]) -> Callable[[], bool]:
            # Zenoh drops a sample put before the subscriber's declaration has reached the serving
            # session (no history), so a single frame can be lost at start-up; a device streams, so the
            # frame is sent again every 0.2 s until one arrives.
            last = [-math.inf]

            def heard() -> bool:
                if time.monotonic() - last[0] >= 0.2:
                    send()
                    last[0] = time.monotonic()
                got[finger] += tips[finger].poll()
                return bool(got[finger])
            return heard

        def queue_index() -> None:
            with drivers["index"].lock:
                drivers["index"].queue.append(_frame("index", 777))

        wait_for(heard_after_sending("thumb", lambda: drivers["thumb"].receive(_frame("thumb", 1234))),
                 what="the thumb's frame, published by its listener")
        wait_for(heard_after_sending("index", queue_index), what="the index's frame, published by the serving loop")
        assert {int(f.values[0]) for f in got["thumb"]} == {1234}
        assert {int(f.values[0]) for f in got["index"]} == {777}
        assert got["ring"] == [] and tips["ring"].poll() == []
    finally:
        for tip in tips.values():
            tip.close()


class _BrokenPublisher:
    def put(self, payload: bytes, attachment: bytes) -> None:
        raise RuntimeError("the network is gone")


def test_a_publication_that_fails_withdraws_the_fingertip_naming_why(served: Any,
                                                                     caplog: pytest.LogCaptureFixture) -> None:
    from drivers.zenoh.fingertip import open_zenoh_fingertips

    drivers, endpoint, serving = served
    tips = open_zenoh_fingertips("wts_ft", [endpoint], WallClock())
    try:
        (thumb,) = [t for t in serving.fingertips if t.finger == "thumb"]
        thumb.publisher = _BrokenPublisher()
        drivers["thumb"].receive(_frame("thumb", 1))
        wait_for(lambda: tips["thumb"].fault() is not None, what="the thumb withdrawn")
        assert "served by test" in tips["thumb"].fault() and "liveliness token is gone" in tips["thumb"].fault()
        assert thumb.fault == "publishing its frames failed (RuntimeError: the network is gone)"
        assert "fingertip thumb (wts_ft): publishing its frames failed" in caplog.text
        assert tips["ring"].fault() is None  # the others are still served
    finally:
        for tip in tips.values():
            tip.close()
