"""The simulated AR10: Maestro pulse ramps driving stiff, force-limited joint servos.

Chain of a real joint: the Maestro moves its output pulse toward the target
at most ``speed`` units per 10 ms, changing that rate by at most
``acceleration`` units per 10 ms per 80 ms (Pololu's definitions), and the
linear servo drives the joint toward the angle the pulse encodes: a stiff
position servo (``servo_stiffness_nm_per_rad``) whose torque saturates at
the motor's stall torque (``torque_limit_nm``). The lead screw resists being
back-driven: a ratchet brake (``drivers.sim.world``, actuator ``*_lock``)
follows the joint while it closes and, unless the Maestro commands the
joint open, resists any push that would open it, up to
``holding_torque_nm`` (``servo_backdrive_fraction`` of the stall torque, from
the servo's data sheet). Holding the measured position therefore keeps
whatever squeeze is already in a soft fingertip, and a finger pushed by
the object stays where its screw is until the push beats the servo's stall
and the screw's back-drive together.

Pulse ↔ angle: 7950 (open) is 0 rad and 4200 the joint's full range, linear.
Feedback: each linear servo's potentiometer sits on its output rod, on the
motor's side of the finger's structural compliance, so it reads where the
rod is, not where the finger is: the joint's angle plus the structure's
deflection, ``clip(set point − joint, ±stall / stiffness)`` (a stalled rod
stops where the structure's force reaches the stall). Latching that reading
keeps the rod where it stopped, and with it the squeeze it was driving
with. The reading is ``raw = (u − intercept) / slope`` (10-bit, with
noise), and ``positions()`` maps raw back with the published calibration
form ``u = intercept + slope · raw`` — so readings carry the same ≈ 6-unit
quantisation as the real hand's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drivers.base import MAESTRO_MAX, MAESTRO_MIN, Hand, hand_limits
from drivers.errors import DriverError

MAESTRO_UPDATE_S = 0.01
"""Period at which the Maestro moves its pulse toward the target."""

_SPAN = MAESTRO_MAX - MAESTRO_MIN
_NO_RATES = [0.0] * 6
"""The pulses' rates at rest (rad/s); shared, never changed."""


class SimHand(Hand):
    """Six joints of the simulated AR10 (``HAND_JOINTS`` order, Maestro units)."""

    def __init__(self, ranges_rad: np.ndarray, feedback_slope: float, feedback_intercept: float,
                 feedback_noise_raw: float, rng: np.random.Generator, start: np.ndarray,
                 speed: int, acceleration: int, rod_slack_rad: Sequence[float] = (0.0,) * 6) -> None:
        self._rod_slack: list[float] = [float(x) for x in rod_slack_rad]
        self._ranges = np.asarray(ranges_rad, dtype=float)
        self._ranges_list: list[float] = self._ranges.tolist()
        self._slope, self._intercept = float(feedback_slope), float(feedback_intercept)
        self._noise = float(feedback_noise_raw)
        self._rng = rng
        self._lo, self._hi = np.full(6, float(MAESTRO_MIN)), np.full(6, float(MAESTRO_MAX))
        self._targets = np.clip(np.asarray(start, dtype=float), MAESTRO_MIN, MAESTRO_MAX)
        self._pulse = self._targets.copy()
        self._rate = np.zeros(6)
        self._last_command: list[float] | None = None
        """The values of the last accepted set_targets (a refused one is not kept; NaN never equals)."""
        self._at_rest = False
        """The pulses sit on their targets with no rate (set_targets clears it on a new target)."""
        self._speed, self._accel = 0, 0
        self.set_speed(speed, acceleration)
        # The servos' set points (the pulses' angles), kept as floats: the rig's lead-screw model and
        # observe use them at every update, on six numbers (numpy's per-call cost would dominate).
        self._set_points: list[float] = self.units_to_angle(self._pulse).tolist()
        # The joints' angles at the last observe and the set points then (the rods follow from them
        # when positions() asks: most ticks nobody does).
        self._observed: tuple[list[float], list[float]] = (list(self._set_points), self._set_points)
        self._joint_speeds = np.zeros(6)
        self._closed = False

    # --- Hand interface -------------------------------------------------
    def set_targets(self, targets: np.ndarray) -> None:
        t = np.asarray(targets, dtype=float)
        values = t.tolist()
        if values == self._last_command:
            return  # the same six values as last time, the same limits: the same targets (a hold)
        # (np.logical_and.reduce is .all() without the method's Python wrapper: this runs every tick.)
        if t.shape != (6,) or not np.logical_and.reduce(np.isfinite(t)):
            raise DriverError(f"sim hand: targets must be 6 finite Maestro values, got {t!r}")
        # Whole Maestro units within the limits (np.clip's definition, without its wrapper's cost).
        clamped = np.minimum(np.maximum(t.round(), self._lo), self._hi)
        if self._at_rest and np.logical_or.reduce(clamped != self._targets):
            self._at_rest = False  # a new target: update_pulse must look again
        self._targets = clamped
        self._last_command = values

    def targets(self) -> np.ndarray:
        return self._targets.copy()

    def set_limits(self, s_min: np.ndarray, s_max: np.ndarray) -> None:
        self._lo, self._hi = hand_limits(s_min, s_max)
        self._last_command = None  # new limits: the next command is clamped to them

    def positions(self) -> np.ndarray:
        # Each rod (Feedback, module docstring): the joint at the last observe plus clip(set point −
        # joint, ±slack), as min(max(lead, −slack), slack); its angle in units, back to a 10-bit
        # potentiometer count plus noise, rounded (half to even, as np.round) and clipped to 0..1023
        # (clipping to the whole counts first gives the same count), then in units again with the
        # calibration form. One loop over the six joints on Python floats: fewer instructions than
        # numpy's dozen calls on six numbers (docs/speed.md, "Back to 435aadf's count").
        noise = self._rng.normal(0.0, self._noise, 6).tolist()
        intercept, slope = self._intercept, self._slope
        joints, set_points = self._observed
        out = []
        rows = zip(joints, set_points, self._rod_slack, self._ranges_list, noise, strict=True)
        for q, sp, slack, span_rad, n in rows:
            lead = sp - q
            rod = q + (slack if slack < lead else (-slack if -slack > lead else lead))
            raw = (MAESTRO_MAX - rod / span_rad * _SPAN - intercept) / slope + n
            if raw != raw:  # NaN (a diverged joint): no reading, as numpy would give
                out.append(raw)
                continue
            out.append(intercept + slope * round(0.0 if raw < 0.0 else (1023.0 if raw > 1023.0 else raw)))
        return np.array(out)

    def set_speed(self, speed: int, acceleration: int) -> None:
        if not (0 <= int(speed) <= 16383 and 0 <= int(acceleration) <= 255):
            raise DriverError(f"sim hand: speed {speed} / acceleration {acceleration} out of range")
        self._speed, self._accel = int(speed), int(acceleration)

    def is_moving(self) -> bool:
        return bool(np.any(self._pulse != self._targets) or np.any(np.abs(self._joint_speeds) > 0.05))

    def close(self) -> None:
        self._closed = True

    # --- simulation side ------------------------------------------------
    def units_to_angle(self, units: np.ndarray) -> np.ndarray:
        return (MAESTRO_MAX - np.asarray(units, dtype=float)) / _SPAN * self._ranges

    def angle_to_units(self, angle: np.ndarray) -> np.ndarray:
        return MAESTRO_MAX - np.asarray(angle, dtype=float) / self._ranges * _SPAN

    def update_pulse(self) -> tuple[list[float], list[float]]:
        """One Maestro update (10 ms): move the pulses; return the servo set points
        (rad) and the rates they move at (rad/s), six floats each (lists the caller must not change)."""
        if self._at_rest:
            # Still at rest on the same targets (set_targets clears this when they change).
            return self._set_points, _NO_RATES
        if not np.count_nonzero(self._rate) and not np.count_nonzero(self._targets != self._pulse):
            # At rest on target (most of a hold): nothing moves; skip the ramp arithmetic from now on.
            self._at_rest = True
            return self._set_points, _NO_RATES
        err = self._targets - self._pulse
        if self._speed == 0:
            self._pulse = self._targets.copy()
            self._rate[:] = 0.0
        else:
            vmax = float(self._speed)  # units per 10 ms
            if self._accel == 0:
                rate = np.clip(err, -vmax, vmax)
            else:
                dv = self._accel / 8.0  # units per 10 ms, per 10 ms
                # The fastest rate that can still stop at the target, then the
                # acceleration limit on how far the rate may change this update.
                stop_rate = np.sign(err) * np.sqrt(2.0 * dv * np.abs(err))
                wanted = np.clip(stop_rate, -vmax, vmax)
                rate = np.clip(wanted, self._rate - dv, self._rate + dv)
                rate = np.where(np.abs(rate) > np.abs(err), err, rate)
            self._rate = rate
            self._pulse = self._pulse + rate
            done = np.abs(self._targets - self._pulse) < 0.5
            self._pulse[done] = self._targets[done]
            self._rate[done] = 0.0
        rate_rad_s = -self._rate / MAESTRO_UPDATE_S / _SPAN * self._ranges
        self._set_points = self.units_to_angle(self._pulse).tolist()
        return self._set_points, rate_rad_s.tolist()

    def observe(self, angles: np.ndarray, speeds: np.ndarray) -> None:
        """The joints' simulated angles (rad) and speeds (rad/s), for feedback."""
        self._observed = (angles.tolist(), self._set_points)  # (floats: a copy)
        self._joint_speeds = speeds.copy()

    @property
    def at_rest(self) -> bool:
        """Whether the pulses sit on their targets: update_pulse returns the same set points, rates 0."""
        return self._at_rest

    @property
    def pulse(self) -> np.ndarray:
        return self._pulse.copy()
