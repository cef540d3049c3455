"""The simulated AR10: Maestro-paced servos that stall at their force limit."""

from __future__ import annotations

import numpy as np
import pytest
from sim_scripted import REPO, open_at_pick_up

from app.runner import rig_spec
from app.task_loader import load_task
from drivers.errors import DriverError
from drivers.sim.rig import open_world

CAN = REPO / "tasks" / "can_850g.yaml"


def _free_hand():
    """A rig at home: the hand is far from the object, nothing blocks its fingers."""
    return open_world(rig_spec(load_task(CAN)))


def test_a_joint_travels_at_the_maestro_speed_and_settles_on_target() -> None:
    rig, w = _free_hand()
    speed = 20  # 0.25 µs / 10 ms units: 2000 quarter-µs per second
    rig.hand.set_speed(speed, 0)
    start = rig.hand.positions()
    targets = start.copy()
    targets[2] = 5950.0  # index proximal: 2000 units of travel
    rig.hand.set_targets(targets)
    trace = []
    for _ in range(150):
        rig.advance(0.01)
        trace.append(rig.hand.positions()[2])
    trace = np.array(trace)
    travel = start[2] - 5950.0
    t_half = (np.argmax(trace <= start[2] - travel / 2) + 1) * 0.01
    assert t_half == pytest.approx(travel / 2 / (speed * 100), abs=0.05)
    assert abs(trace[-1] - 5950.0) < 15  # within the feedback's quantisation and noise
    assert not rig.hand.is_moving()
    # The other joints were not commanded and stayed.
    assert np.allclose(rig.hand.positions()[[0, 1, 3, 4, 5]], start[[0, 1, 3, 4, 5]], atol=15)
    assert np.array_equal(rig.hand.targets(), np.clip(np.round(targets), 4200, 7950))


def test_acceleration_limits_the_start_and_unlimited_speed_jumps() -> None:
    rig, _ = _free_hand()
    rig.hand.set_speed(20, 10)
    targets = rig.hand.targets()
    targets[4] = 5950.0
    rig.hand.set_targets(targets)
    rig.advance(0.1)
    slow_start = 7950.0 - rig.hand.positions()[4]
    rig2, _ = _free_hand()
    rig2.hand.set_speed(0, 0)
    rig2.hand.set_targets(targets)
    rig2.advance(0.1)
    fast = 7950.0 - rig2.hand.positions()[4]
    assert slow_start < 100  # ramping up at 10 × 1250 units/s²: ≈ 70 units in 0.1 s
    assert fast > 3 * slow_start
    assert rig.hand.is_moving()


def test_targets_are_clamped_and_bad_commands_refused() -> None:
    rig, _ = _free_hand()
    rig.hand.set_targets(np.array([0, 9000, 6000, 6000, 6000, 6000], float))
    assert rig.hand.targets()[0] == 4200 and rig.hand.targets()[1] == 7950
    with pytest.raises(DriverError):
        rig.hand.set_targets(np.zeros(5))
    with pytest.raises(DriverError):
        rig.hand.set_targets(np.array([6000, np.nan, 6000, 6000, 6000, 6000]))
    rig.hand.set_targets(np.array([6000.4, 6000.6, 6000.5, 6001.5, 6000, 6000]))  # whole units, halves to even
    assert rig.hand.targets().tolist() == [6000, 6001, 6000, 6002, 6000, 6000]
    with pytest.raises(DriverError):
        rig.hand.set_speed(-1, 0)
    rig.hand.set_limits(np.full(6, 5000.0), np.full(6, 7000.0))
    rig.hand.set_targets(np.array([4300, 7900, 6000, 6000, 6000, 6000], float))
    assert rig.hand.targets()[0] == 5000 and rig.hand.targets()[1] == 7000
    rig.hand.set_limits(np.full(6, 5500.0), np.full(6, 6500.0))  # the same command again, new limits
    rig.hand.set_targets(np.array([4300, 7900, 6000, 6000, 6000, 6000], float))
    assert rig.hand.targets()[0] == 5500 and rig.hand.targets()[1] == 6500


def test_feedback_reads_on_the_potentiometer_grid() -> None:
    rig, w = _free_hand()
    cfg = w.cfg.hand
    raw = (rig.hand.positions() - cfg.feedback_intercept) / cfg.feedback_slope
    assert np.allclose(raw, np.round(raw), atol=1e-6)


def test_a_rod_past_either_end_of_the_potentiometer_reads_its_end_count() -> None:
    """The 10-bit reading clips to counts 0 and 1023 (drivers/sim/hand.py, Feedback); inside, each
    reading is the calibration form of the nearest whole count."""
    from drivers.sim.hand import SimHand

    slope, intercept = -6.3, 8250.0
    hand = SimHand(np.full(6, 1.6), slope, intercept, 0.0, np.random.default_rng(0), np.full(6, 6000.0), 0, 0)
    # Joint angles (rad): far closed (past count 1023), far open (below count 0), and four inside.
    angles = np.array([3.0, -0.3, 0.0, 0.4, 0.8123, 1.2])
    hand.observe(angles, np.zeros(6))
    reading = hand.positions()
    assert reading[0] == pytest.approx(intercept + slope * 1023) and reading[1] == pytest.approx(intercept)
    units = hand.angle_to_units(angles)[2:]
    counts = (reading[2:] - intercept) / slope
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert np.all(np.abs(reading[2:] - units) <= abs(slope) / 2 + 1e-9)  # the nearest count
    hand.observe(np.full(6, np.nan), np.zeros(6))  # a diverged joint has no reading
    assert np.isnan(hand.positions()).all()


def test_fingers_stall_at_the_force_limit_against_the_object_and_keep_their_squeeze() -> None:
    rig, w, _ = open_at_pick_up("can_850g", {"task.mass_g": 45})
    limits = w.cfg.hand.torque_limit_nm
    rig.hand.set_targets(np.full(6, 4300.0))
    for _ in range(300):
        rig.advance(0.01)
    pos = rig.hand.positions()
    torque = w.data.actuator_force[w.h.hand_actuators]
    # Blocked by the can well before the commanded 4300, pushing at the stall torque.
    assert np.all(pos[[0, 2, 4]] > 4300 + 300)
    assert np.isclose(abs(torque[2]), limits[0], rtol=0.02) or np.isclose(abs(torque[3]), limits[1], rtol=0.02)
    squeeze = -w.data.qpos[w.h.skin_qpos].copy()
    assert np.all(squeeze > 0.3e-3)
    # Holding the measured position: the lead screw keeps the squeeze in the skins.
    rig.hand.set_targets(pos)
    for _ in range(250):
        rig.advance(0.01)
    held = -w.data.qpos[w.h.skin_qpos]
    assert np.all(held > 0.2e-3)
    assert not rig.hand.is_moving()


def test_the_potentiometer_reads_the_rod_not_the_joint_behind_the_compliance() -> None:
    """A free joint reads its set point; a stalled one reads where its rod stopped: the joint plus
    the structure's deflection at the stall, never more (drivers/sim/hand.py, Feedback)."""
    from drivers.sim.hand import SimHand

    slack = [0.005, 0.003] * 3  # rad: stall / structural stiffness
    hand = SimHand(np.full(6, 1.6), -6.3, 8250.0, 0.0, np.random.default_rng(0), np.full(6, 6000.0), 0, 0,
                   rod_slack_rad=slack)
    set_point = hand.units_to_angle(hand.pulse)
    hand.observe(set_point, np.zeros(6))
    free = hand.positions()
    hand.observe(set_point - 0.05, np.zeros(6))  # blocked 50 mrad short of its set point
    stalled = hand.positions()
    rod_units = hand.angle_to_units(set_point - 0.05 + np.array(slack))
    one_step = 6.3  # a potentiometer count in Maestro units
    assert np.all(np.abs(free - 6000.0) <= one_step / 2 + 1e-9)
    assert np.all(np.abs(stalled - rod_units) <= one_step / 2 + 1e-9)
    assert np.all(stalled > hand.angle_to_units(set_point - 0.05 + 2 * np.array(slack)))  # not past the stall


def test_a_latched_finger_keeps_pushing_while_its_pulse_runs_back_from_past_the_object() -> None:
    """The latch of the study's controller (S_out = S_a) on a finger closing at the Maestro's speed:
    the finger stops on the can, the pulse runs on past it (the host latency, then the acceleration
    limit's run-on) and comes back to the latched reading. While the pulse is further ahead of the
    joint than the stall's deflection, the rod is stalled and stands still, so the servo pushes
    closed at its stall whatever the pulse's rate: the pulse's opening rate must not pull the finger
    open (drivers/sim/rig.py, ``_rod_rate``; it used to pull at −stall all the way back)."""
    # A full can: the finger cannot push it aside while the pulse runs on, so the latch lands on it.
    rig, w, _ = open_at_pick_up("can_850g", {"task.mass_g": 850})
    stall = np.tile(w.cfg.hand.torque_limit_nm, 3)
    slack = stall / w.cfg.hand.servo_stiffness_nm_per_rad
    rig.hand.set_speed(20, 10)  # the robot's (tasks/library/robot.yaml)
    rig.hand.set_targets(np.full(6, 4300.0))
    index = [2, 3]
    for _ in range(400):  # until the index stalls on the can
        rig.advance(0.01)
        if np.all(w.data.actuator_force[w.h.hand_actuators[index]] > 0.99 * stall[index]):
            break
    else:
        pytest.fail("the index never stalled on the can")
    rig.advance(0.06)  # the pulse runs on while the contact reaches the host
    rig.hand.set_targets(rig.hand.positions())
    latched = rig.hand.targets()
    squeeze0 = -float(w.data.qpos[w.h.skin_qpos[1]])
    ahead_forces: list[list[float]] = [[], []]  # servo torque / stall while the pulse is ahead
    came_back = False
    for _ in range(100):
        rig.advance(0.01)
        lead = rig.hand.units_to_angle(rig.hand.pulse)[index] - w.data.qpos[w.h.hand_qpos[index]]
        force = w.data.actuator_force[w.h.hand_actuators[index]]
        for k in (0, 1):
            if lead[k] > slack[index[k]]:
                ahead_forces[k].append(float(force[k] / stall[index[k]]))
        came_back |= bool(np.all(rig.hand.pulse[index] == latched[index]))  # the ramp lands on the target itself
    assert came_back and all(len(f) >= 10 for f in ahead_forces)  # the pulse ran ahead and came back
    # Pushing closed all the way back. The joint's own motion adds its damping (kv · speed), which can
    # flip a tick or two when the object shifts, but the pulse's rate never pulls (the old bug: -1.0
    # of the stall at every tick on the way back).
    for forces in ahead_forces:
        assert float(np.median(forces)) > 0.5
        assert sum(f > 0.0 for f in forces) >= 0.8 * len(forces)
    assert -float(w.data.qpos[w.h.skin_qpos[1]]) > 0.8 * squeeze0  # the index skin keeps its squeeze


def test_a_held_finger_gives_way_only_past_its_stall_and_its_lead_screws_back_drive() -> None:
    """Pushed open, a finger holding its target resists with its servo (up to the stall torque) and
    its lead screw (up to the back-drive torque, a fraction of the stall from the servo's data
    sheet); a push beyond both opens it."""
    rig, w = _free_hand()
    hand = w.cfg.hand
    stall, hold = hand.torque_limit_nm[0], hand.holding_torque_nm[0]
    assert hold == pytest.approx(hand.servo_backdrive_fraction * stall, rel=1e-12)
    targets = rig.hand.targets()
    targets[2] = 6000.0  # the index's proximal joint, half closed: free to open
    rig.hand.set_targets(targets)
    for _ in range(200):
        rig.advance(0.01)
    dof, qpos = w.h.hand_dof[2], w.h.hand_qpos[2]
    start = float(w.data.qpos[qpos])
    deflection = (stall + hold) / hand.servo_stiffness_nm_per_rad
    w.data.qfrc_applied[dof] = -0.9 * (stall + hold)  # towards open
    for _ in range(100):
        rig.advance(0.01)
    assert start - float(w.data.qpos[qpos]) < 1.5 * deflection
    w.data.qfrc_applied[dof] = -1.3 * (stall + hold)
    for _ in range(100):
        rig.advance(0.01)
    assert start - float(w.data.qpos[qpos]) > 10 * deflection
