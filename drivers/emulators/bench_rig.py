"""Every serial device of the hand at once: three WTS-FT fingertips and the Maestro,
optionally with an object the fingers close on (scripted contact).

``graspapp emulate all`` runs this; ``tasks/hardware/emulated.yaml`` points
at its links.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drivers.base import AR10_JOINT_IDS, FINGER_OF_JOINT, FINGERS
from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.emulators.wts_emulator import Pattern, WtsEmulator, press_patch
from drivers.hardware.ar10_calibration import Ar10Calibration, JointFit, write_calibration

DEFAULT_DIR = Path("/tmp/graspapp-emu")
COUNTS_PER_UNIT = 8.0
"""Scripted contact: cell counts per Maestro unit the servo is driven past the object
(a 30 % activation, 1229 counts, is about 150 units past the surface)."""


def object_pattern(maestro: MaestroEmulator, joint: int, contact_at: float) -> Pattern:
    """Pressure on a fingertip whose proximal joint ``joint`` meets an object at
    ``contact_at`` (Maestro units): zero before, then rising with how far the
    servo pulse is driven past the contact point. The finger and object are
    compliant and the actuator strong: the joint (and its feedback) still
    follows the pulse, so holding the measured position holds the squeeze."""

    def pattern(_t: float) -> np.ndarray:
        pulse = maestro.servo_positions()[joint + 10]
        return press_patch(min(4095.0, max(0.0, (contact_at - pulse) * COUNTS_PER_UNIT)))

    return pattern


@dataclass
class EmulatedHand:
    """The running emulators; ``close()`` stops them all."""

    maestro: MaestroEmulator
    fingertips: dict[str, WtsEmulator] = field(default_factory=dict)
    calibration_file: Path | None = None

    def close(self) -> None:
        for em in [*self.fingertips.values(), self.maestro]:
            with contextlib.suppress(Exception):
                em.close()


def start_emulated_hand(
    directory: Path = DEFAULT_DIR,
    *,
    pattern: Pattern | None = None,
    object_at: float | None = None,
    streaming_rate_hz: float | None = None,
    seed: int = 0,
) -> EmulatedHand:
    """Start the Maestro and three fingertips, linked as ``directory/maestro`` and
    ``directory/wts_<finger>``, and write the hand's exact calibration to
    ``directory/ar10_calibration.txt``. With ``object_at`` every finger's joints
    press an object there and its fingertip feels the squeeze; otherwise each fingertip
    shows ``pattern``. (``MaestroEmulator.set_contact`` models the other
    extreme, a rigid object that stalls the joint.)"""
    directory = Path(directory)
    maestro = MaestroEmulator(seed=seed, link=directory / "maestro")
    hand = EmulatedHand(maestro)
    try:
        for i, finger in enumerate(FINGERS):
            tip_pattern = pattern
            if object_at is not None:
                proximal = next(j for j, f in zip(AR10_JOINT_IDS, FINGER_OF_JOINT, strict=True) if f == i)
                tip_pattern = object_pattern(maestro, proximal, object_at)
            hand.fingertips[finger] = WtsEmulator(
                pattern=tip_pattern, streaming_rate_hz=streaming_rate_hz, tag=finger,
                serial_number=20001 + i, seed=seed + i, link=directory / f"wts_{finger}",
            )
        hand.calibration_file = directory / "ar10_calibration.txt"
        write_calibration(
            hand.calibration_file, Ar10Calibration({j: JointFit(*maestro.calibration[j]) for j in range(10)})
        )
    except BaseException:
        hand.close()
        raise
    return hand
