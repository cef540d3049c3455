"""The served hand's command stream: a sample that does not decode is named in the log and dropped."""

from __future__ import annotations

import logging
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("zenoh")

from app.serving import ServedHand  # noqa: E402
from drivers.zenoh.hand import joint_state  # noqa: E402
from drivers.zenoh.wire import JOINT_STATE_TYPE, encoder  # noqa: E402


class _Session:
    """What ServedHand declares on a Zenoh session, without a network."""

    def declare_subscriber(self, key: str, callback: Any) -> object:
        return object()

    def declare_queryable(self, key: str, callback: Any) -> object:
        return object()

    def liveliness(self) -> Any:
        return SimpleNamespace(declare_token=lambda key: object())


class _Hand:
    def __init__(self) -> None:
        self.targets: list[list[float]] = []

    def set_targets(self, targets: np.ndarray) -> None:
        if len(targets) != 6:
            raise ValueError(f"6 targets needed, got {len(targets)}")
        self.targets.append(list(targets))


def _sample(payload: bytes) -> Any:
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: payload), key_expr="0/graspapp/hand/command")


@pytest.mark.parametrize("payload", [b"", b"\x00\x01\x00\x00garbage", b"\xff" * 3])
def test_a_command_that_does_not_decode_is_logged_and_dropped(payload: bytes,
                                                             caplog: pytest.LogCaptureFixture) -> None:
    hand = _Hand()
    served = ServedHand(hand, _Session(), "rig", "0" * 32, 1)  # type: ignore[arg-type]
    with caplog.at_level(logging.ERROR, logger="app.serving"):
        served._on_command(_sample(payload))
    assert hand.targets == [] and served.last_command is None
    assert "does not decode as" in caplog.text and JOINT_STATE_TYPE in caplog.text
    good = encoder(JOINT_STATE_TYPE)(joint_state([6000.0] * 6))
    served._on_command(_sample(good))  # the stream goes on
    assert hand.targets == [[6000.0] * 6] and served.last_command is not None
