"""The AR10 hand on a Pololu Mini Maestro 24 (USB serial, compact protocol)."""

from __future__ import annotations

import logging
import threading

import numpy as np

from drivers.base import AR10_JOINT_IDS, MAESTRO_MAX, MAESTRO_MIN, Hand, hand_limits, hand_targets
from drivers.errors import DeviceFault, DriverError
from drivers.hardware import maestro_protocol as mp
from drivers.hardware.ar10_calibration import SERVO_OFFSET, Ar10Calibration
from drivers.hardware.config import AR10_ACCELERATION, AR10_ERROR_POLL_S, AR10_SPEED
from drivers.hardware.maestro_link import MaestroLink

log = logging.getLogger(__name__)

CHANNELS: tuple[int, ...] = tuple(j + SERVO_OFFSET for j in AR10_JOINT_IDS)
"""Servo channel of each ``HAND_JOINTS`` entry."""
_ORDER = np.argsort(CHANNELS)
_SORTED_CHANNELS = [CHANNELS[i] for i in _ORDER]
_RUNS = mp.contiguous_runs(_SORTED_CHANNELS)


class Ar10Hand(Hand):
    """Six AR10 joints on the Maestro at ``port``.

    Targets are clamped to 4200..7950 and to the per-joint limits of
    ``set_limits``. ``positions`` needs ``calibration`` (raw feedback →
    Maestro units). A background thread polls the error bits every
    ``error_poll_s``; any bit set makes ``fault()`` report it.
    """

    def __init__(
        self,
        port: str,
        calibration: Ar10Calibration | None,
        speed: int = AR10_SPEED,
        acceleration: int = AR10_ACCELERATION,
        error_poll_s: float = AR10_ERROR_POLL_S,
    ) -> None:
        if calibration is not None and calibration.missing():
            raise DriverError(f"AR10 calibration lacks joints {calibration.missing()}")
        self.port = port
        self.calibration = calibration
        self._link = MaestroLink(port)
        self._what = self._link.what
        self._fault: str | None = None
        self._lo = np.full(6, float(MAESTRO_MIN))
        self._hi = np.full(6, float(MAESTRO_MAX))
        self._stop = threading.Event()
        try:
            stale = self._link.errors()  # reading clears bits left from before this session
            if stale:
                log.info("%s: cleared stale error bits %s", self._what, mp.error_names(stale))
            self._targets = np.array(self._link.positions(list(CHANNELS)), dtype=float)
            self.set_speed(speed, acceleration)
        except DriverError:
            self._link.close()
            raise
        self._poll_s = error_poll_s
        self._thread = threading.Thread(target=self._watch, name="ar10-errors", daemon=True)
        self._thread.start()

    # --- Hand --------------------------------------------------------------
    def set_limits(self, s_min: np.ndarray, s_max: np.ndarray) -> None:
        """Per-joint target limits (Maestro units), intersected with 4200..7950."""
        self._lo, self._hi = hand_limits(s_min, s_max)

    def clamp(self, targets: np.ndarray) -> np.ndarray:
        """``targets`` clipped to the limits and rounded to whole ¼ µs."""
        return np.rint(np.clip(hand_targets(targets), self._lo, self._hi))

    def set_targets(self, targets: np.ndarray) -> None:
        t = self.clamp(targets)
        ordered = [int(t[i]) for i in _ORDER]
        packet = b""
        for start, stop in _RUNS:
            if stop - start == 1:
                packet += mp.set_target(_SORTED_CHANNELS[start], ordered[start])
            else:
                packet += mp.set_multiple_targets(_SORTED_CHANNELS[start], ordered[start:stop])
        self._link.send(packet)
        self._targets = t

    def targets(self) -> np.ndarray:
        return self._targets.copy()

    def raw_feedback(self) -> list[int]:
        """Raw potentiometer counts (0..1023) of the six joints."""
        return self._link.positions(list(AR10_JOINT_IDS))

    def positions(self) -> np.ndarray:
        if self.calibration is None:
            raise DriverError(
                f"{self._what}: no calibration; run `graspapp calibrate ar10 --port {self.port}`"
            )
        return self.calibration.to_units(AR10_JOINT_IDS, self.raw_feedback())

    def set_speed(self, speed: int, acceleration: int) -> None:
        packet = b"".join(mp.set_speed(ch, speed) + mp.set_acceleration(ch, acceleration) for ch in CHANNELS)
        self._link.send(packet)

    def is_moving(self) -> bool:
        return self._link.moving()

    def fault(self) -> str | None:
        return self._fault

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._link.close()

    # --- error watch ---------------------------------------------------------
    def _watch(self) -> None:
        while not self._stop.wait(self._poll_s):
            try:
                bits = self._link.errors()
            except DeviceFault as exc:
                if not self._stop.is_set():
                    self._fault = str(exc)
                return
            except Exception as exc:  # noqa: BLE001 - a dead watcher must be reported, not silent
                log.exception("%s: error watch died", self._what)
                self._fault = f"{self._what}: error watch died ({type(exc).__name__}: {exc})"
                return
            if bits and self._fault is None:
                self._fault = (
                    f"{self._what}: error bits 0x{bits:04X} ({', '.join(mp.error_names(bits))}); "
                    "the Maestro may have sent servos home"
                )
