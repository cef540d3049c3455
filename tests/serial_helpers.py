"""Helpers shared by the serial-device tests (emulators on ptys)."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_until(condition: Callable[[], object], timeout_s: float = 3.0) -> bool:
    """Poll ``condition`` until it is truthy or ``timeout_s`` passes: a bound on a
    wait, not a timing claim."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return bool(condition())
