"""Sawyer arm driver: the real roslibpy client against the rosbridge emulator."""

from __future__ import annotations

import socket
import sys
from collections.abc import Iterator

import numpy as np
import pytest

pytest.importorskip("roslibpy")

from drivers.base import ARM_JOINTS, SAWYER_MAX_SPEED_RAD_S, JointTrajectory, MotionState  # noqa: E402
from drivers.clock import WallClock  # noqa: E402
from drivers.emulators.rosbridge_server import SAWYER_NEUTRAL, RosbridgeEmulator  # noqa: E402
from drivers.errors import DeviceNotFound  # noqa: E402
from drivers.hardware.sawyer import GOAL_TOLERANCE_RAD, SawyerArm  # noqa: E402
from drivers.model import ArmLimits, ArmSpec  # noqa: E402
from tests.waiting import holds_for, settled, wait_for  # noqa: E402

LIMITS = {
    "right_j0": (-3.0503, 3.0503),
    "right_j1": (-3.8095, 2.2736),
    "right_j2": (-3.0426, 3.0426),
    "right_j3": (-3.0439, 3.0439),
    "right_j4": (-2.9761, 2.9761),
    "right_j5": (-2.9761, 2.9761),
    "right_j6": (-4.7124, 4.7124),
}
ARM = ArmSpec(joints=list(LIMITS), limits_rad=ArmLimits(**LIMITS), max_speed_rad_s=SAWYER_MAX_SPEED_RAD_S,
              speed_fraction=0.5, move_timeout_s=30.0)
NEUTRAL = np.array(SAWYER_NEUTRAL)


def make_arm(emu: RosbridgeEmulator, **kw) -> SawyerArm:
    return SawyerArm("127.0.0.1", emu.port, WallClock(), 100.0, ARM, **kw)


@pytest.fixture
def emu() -> Iterator[RosbridgeEmulator]:
    with RosbridgeEmulator() as e:
        yield e


@pytest.fixture
def arm(emu: RosbridgeEmulator) -> Iterator[SawyerArm]:
    a = make_arm(emu)
    yield a
    a.close()


def commands(emu: RosbridgeEmulator) -> list[np.ndarray]:
    return [np.array(m["position"]) for _, m in list(emu.joint_commands)]


def test_connect_enables_and_reads_joint_states(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    # The enable goes out before the constructor waits for the first joint state, but the emulator
    # publishes states from the moment the subscription is in: it may read the enable later.
    wait_for(lambda: emu.enable_messages, what="the enable at the emulator")
    assert emu.enable_messages == [{"data": True}]
    assert emu.enabled
    assert np.allclose(arm.joint_positions(), NEUTRAL)
    assert arm.motion_state() == MotionState.IDLE
    assert arm.fault() is None
    assert emu.errors == []


def test_move_streams_until_within_tolerance(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    goal = NEUTRAL + np.array([0.3, -0.2, 0.0, 0.25, 0.0, -0.3, 0.4])
    asked_at = emu.now()
    arm.move_to(goal, speed_fraction=0.5)
    assert arm.motion_state() == MotionState.MOVING
    wait_for(lambda: arm.motion_state() != MotionState.MOVING)
    assert arm.motion_state() == MotionState.DONE, arm.failure_reason
    assert np.all(np.abs(emu.positions() - goal) < GOAL_TOLERANCE_RAD)
    assert np.all(np.abs(arm.joint_positions() - goal) < GOAL_TOLERANCE_RAD)
    # The goal, sent once more as the motion ends, may still be on its way over the socket when DONE
    # is seen (it failed once in CI): wait for it to arrive, with a deadline.
    wait_for(lambda: len(emu.joint_commands) > 0 and np.allclose(commands(emu)[-1], goal),
             what="the goal as the last command")
    sent = commands(emu)
    # The emulated arm drops a target after 0.2 s, so getting there at all needs a stream;
    # the stream is a ramp: j0 never goes back and ends on the goal.
    assert len(sent) > 10
    j0 = [c[0] for c in sent]
    assert all(b >= a - 1e-12 for a, b in zip(j0, j0[1:], strict=False))
    assert all(m["mode"] == 1 and m["names"] == list(ARM_JOINTS) for _, m in emu.joint_commands)
    # The ramp runs at half speed: right_j0's 0.3 rad at 0.5 x 1.74 rad/s takes ≥ 0.34 s. Timed from
    # the request, so a lower bound that no delay can break: the emulator stamps a command when it
    # reads it, never before it was sent (from the first command's stamp it failed whenever that
    # command was read late and the goal on time).
    stamps = [t for t, m in emu.joint_commands]
    first_at_goal = next(i for i, c in enumerate(sent) if np.allclose(c, goal))
    assert stamps[first_at_goal] - asked_at >= 0.3
    assert emu.errors == []


def test_streaming_stops_once_done(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    arm.move_to(NEUTRAL + 0.05, speed_fraction=1.0)
    wait_for(lambda: arm.motion_state() == MotionState.DONE)
    # A command sent just before DONE may still be on its way over the socket; after that the count
    # must stay put (at 100 Hz, streaming on would add one every 10 ms and never settle).
    settled(lambda: len(emu.joint_commands), quiet_s=0.3)


def test_limits_are_enforced_before_sending(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    bad = NEUTRAL.copy()
    bad[1] = 2.5  # right_j1 high limit is 2.2736
    arm.move_to(bad, speed_fraction=0.5)
    assert arm.motion_state() == MotionState.FAILED
    assert "right_j1" in arm.failure_reason
    rows = np.repeat(NEUTRAL[None, :], 5, axis=0)
    rows[3, 6] = 5.0  # right_j6 limit 4.7124
    arm.follow(JointTrajectory(rows, 0.1))
    assert arm.motion_state() == MotionState.FAILED
    assert "right_j6" in arm.failure_reason and "row 3" in arm.failure_reason
    assert holds_for(lambda: emu.joint_commands == [], 0.1)


def test_garbage_targets_fail_without_raising(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    for target in (["a"] * 7, NEUTRAL[:6], [float("nan")] * 7):
        arm.move_to(target, speed_fraction=0.5)  # type: ignore[arg-type]
        assert arm.motion_state() == MotionState.FAILED and "7 finite" in arm.failure_reason
    arm.move_to(NEUTRAL, speed_fraction=1.5)
    assert "speed_fraction" in arm.failure_reason
    arm.follow(JointTrajectory(np.zeros((3, 6)), 0.1))
    assert arm.motion_state() == MotionState.FAILED
    assert emu.joint_commands == []


def test_too_fast_trajectory_is_refused(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    rows = np.repeat(NEUTRAL[None, :], 3, axis=0)
    rows[2, 0] += 0.5  # 5 rad/s on right_j0 at dt = 0.1 s; its max is 1.74
    arm.follow(JointTrajectory(rows, 0.1))
    assert arm.motion_state() == MotionState.FAILED
    assert "right_j0" in arm.failure_reason
    assert emu.joint_commands == []


def test_follow_streams_the_rows(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    t = np.arange(0, 0.8, 0.02)
    rows = np.repeat(NEUTRAL[None, :], len(t), axis=0)
    rows[:, 5] += 0.1 * np.sin(2 * np.pi * t / 0.8)
    arm.follow(JointTrajectory(rows, 0.02))
    wait_for(lambda: arm.motion_state() != MotionState.MOVING)
    assert arm.motion_state() == MotionState.DONE, arm.failure_reason
    # The driver is done once it has sent the last row; on a busy machine the emulator may not have
    # read it yet.
    wait_for(lambda: np.allclose(commands(emu)[-1], rows[-1]), what="the last row at the emulator")
    j5 = np.array([c[5] for c in commands(emu)]) - NEUTRAL[5]
    assert j5.max() == pytest.approx(0.1, abs=0.01)
    assert j5.min() == pytest.approx(-0.1, abs=0.01)


def test_stop_holds_where_the_arm_is(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    goal = NEUTRAL.copy()
    goal[0] += 1.5
    arm.move_to(goal, speed_fraction=0.2)
    wait_for(lambda: emu.positions()[0] > NEUTRAL[0] + 0.05)
    arm.stop()
    assert arm.motion_state() == MotionState.IDLE
    # Neither the arm nor the command stream moves on (the window outlasts the emulated command timeout).
    p1, _ = settled(lambda: (tuple(emu.positions()), len(emu.joint_commands)), quiet_s=0.3)
    assert p1[0] < goal[0] - 0.5
    assert emu.stop_messages == [] and emu.enabled  # a normal stop does not disable the robot


def test_emergency_stop_disables(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    arm.emergency_stop()
    # Waiting for `not emu.enabled` could pass before the emulator has even read the enable sent at
    # connect: wait for the stop itself.
    wait_for(lambda: emu.stop_messages, what="the stop at the emulator")
    assert emu.stop_messages == [{}]
    assert not emu.enabled and emu.enable_messages == [{"data": True}]


def test_move_that_never_arrives_fails(emu: RosbridgeEmulator) -> None:
    emu._max_speed = np.array(SAWYER_MAX_SPEED_RAD_S) * 0.05  # a much slower arm than configured
    arm = make_arm(emu, settle_timeout_s=0.3)
    try:
        arm.move_to(NEUTRAL + 0.3, speed_fraction=1.0)
        wait_for(lambda: arm.motion_state() != MotionState.MOVING)
        assert arm.motion_state() == MotionState.FAILED
        assert "right_j" in arm.failure_reason and "from its goal" in arm.failure_reason
    finally:
        arm.close()


def test_connection_loss_is_a_fault_and_fails_the_motion(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    goal = NEUTRAL.copy()
    goal[0] += 1.0
    arm.move_to(goal, speed_fraction=0.2)
    emu.drop_connections()
    wait_for(lambda: arm.fault() is not None)
    assert "rosbridge" in arm.fault()
    wait_for(lambda: arm.motion_state() == MotionState.FAILED)
    arm.move_to(NEUTRAL, speed_fraction=0.5)
    assert arm.motion_state() == MotionState.FAILED


def test_stale_joint_states_are_a_fault(emu: RosbridgeEmulator, arm: SawyerArm) -> None:
    emu.joint_states_frozen = True
    wait_for(lambda: arm.fault() is not None)
    assert "no joint states" in arm.fault()


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_no_rosbridge_is_device_not_found() -> None:
    port = _closed_port()
    with pytest.raises(DeviceNotFound, match=f"ws://127.0.0.1:{port}"):
        SawyerArm("127.0.0.1", port, WallClock(), 100.0, ARM, connect_timeout_s=1.0)


def test_missing_roslibpy_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "roslibpy", None)
    with pytest.raises(DeviceNotFound, match=r"pip install graspapp\[sawyer\]"):
        SawyerArm("127.0.0.1", 9090, WallClock(), 100.0, ARM)
