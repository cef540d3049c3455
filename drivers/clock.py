"""Clocks: the tree ticks on simulated time in simulation and wall time on hardware."""

from __future__ import annotations

import time
from abc import ABC, abstractmethod


class Clock(ABC):
    """A monotonic time source in seconds."""

    @abstractmethod
    def now(self) -> float:
        """Seconds since an arbitrary, fixed origin."""


class WallClock(Clock):
    """Monotonic wall time, for hardware."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0


class ManualClock(Clock):
    """Time that moves only when told to: simulation and stub backends own one."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now(self) -> float:
        return self._t

    def advance(self, dt_s: float) -> None:
        if dt_s < 0:
            raise ValueError(f"time cannot run backwards (dt={dt_s} s)")
        self._t += dt_s

    def set(self, t_s: float) -> None:
        self._t = float(t_s)
