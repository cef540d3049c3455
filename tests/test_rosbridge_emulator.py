"""The rosbridge emulator itself, driven by a bare WebSocket client (no roslibpy)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from websockets.sync.client import connect

from drivers.base import ARM_JOINTS
from drivers.emulators.rosbridge_server import (
    ENABLE_TOPIC,
    JOINT_COMMAND_TOPIC,
    JOINT_STATES_TOPIC,
    SAWYER_NEUTRAL,
    RosbridgeEmulator,
)
from tests.waiting import DEADLINE_S, holds_for, settled, wait_for


def _send(ws, **message) -> None:
    ws.send(json.dumps(message))


def _command(ws, q, mode: int = 1) -> None:
    _send(
        ws,
        op="publish",
        topic=JOINT_COMMAND_TOPIC,
        msg={"mode": mode, "names": list(ARM_JOINTS), "position": q},
    )


@pytest.fixture
def emu():
    with RosbridgeEmulator() as e:
        yield e


def test_subscribe_gets_joint_states_with_names(emu: RosbridgeEmulator) -> None:
    with connect(f"ws://127.0.0.1:{emu.port}") as ws:
        _send(ws, op="subscribe", topic=JOINT_STATES_TOPIC, type="sensor_msgs/JointState", id="s1")
        msg = json.loads(ws.recv(timeout=DEADLINE_S))
        assert msg["op"] == "publish" and msg["topic"] == JOINT_STATES_TOPIC
        assert msg["msg"]["name"] == ["head_pan", *ARM_JOINTS]
        assert msg["msg"]["position"][1:] == pytest.approx(list(SAWYER_NEUTRAL))


def test_disabled_arm_ignores_commands_and_a_single_command_times_out(emu: RosbridgeEmulator) -> None:
    goal = list(np.array(SAWYER_NEUTRAL) + 1.0)
    with connect(f"ws://127.0.0.1:{emu.port}") as ws:
        _send(ws, op="advertise", topic=JOINT_COMMAND_TOPIC, type="intera_core_msgs/JointCommand", id="a1")
        _command(ws, goal)
        wait_for(lambda: len(emu.joint_commands) == 1)
        assert holds_for(lambda: np.allclose(emu.positions(), SAWYER_NEUTRAL), 0.1)  # not enabled
        _send(ws, op="advertise", topic=ENABLE_TOPIC, type="std_msgs/Bool", id="a2")
        _send(ws, op="publish", topic=ENABLE_TOPIC, msg={"data": True})
        wait_for(lambda: emu.enabled)
        _command(ws, goal)  # once only: the arm must give up after the command timeout
        wait_for(lambda: emu.positions()[0] > SAWYER_NEUTRAL[0], what="the arm moving")
        p1 = np.array(settled(lambda: tuple(emu.positions()), quiet_s=0.2))  # it stops by itself
        assert 0 < p1[0] - SAWYER_NEUTRAL[0] < 1.0
    assert emu.errors == []


def test_protocol_mistakes_are_recorded(emu: RosbridgeEmulator) -> None:
    with connect(f"ws://127.0.0.1:{emu.port}") as ws:
        _command(ws, list(SAWYER_NEUTRAL))  # published before advertising
        _send(ws, op="advertise", topic=JOINT_COMMAND_TOPIC, type="std_msgs/String", id="a1")
        _command(ws, list(SAWYER_NEUTRAL), mode=2)
        _send(ws, op="call_service", service="/x")
        ws.send("not json")
        wait_for(lambda: len(emu.errors) >= 5)
    text = " | ".join(emu.errors)
    assert "before advertise" in text and "expected intera_core_msgs/JointCommand" in text
    assert "mode-1" in text and "call_service" in text and "not a rosbridge message" in text


def test_the_imu_can_follow_the_arm_as_it_turns_the_hand() -> None:
    """`graspapp emulate all`'s IMU: zero at the start; turning right_j0 (about the base's vertical)
    turns the hand by as much in yaw, and pitch stays 0."""
    from drivers.hardware.ros_imu import yaw_pitch_from_quaternion

    def imu_yaw_pitch(ws, after_s: float = 0.0) -> tuple[float, float]:  # noqa: ANN001
        """From the first IMU sample stamped at or after ``after_s`` (emulator time)."""
        while True:
            msg = json.loads(ws.recv(timeout=DEADLINE_S))
            stamp = msg["msg"]["header"]["stamp"]
            if msg["topic"] == "/imu" and stamp["secs"] + stamp["nsecs"] * 1e-9 >= after_s:
                q = msg["msg"]["orientation"]
                return yaw_pitch_from_quaternion(q["x"], q["y"], q["z"], q["w"])

    with RosbridgeEmulator(imu_follows_arm=True) as emu, connect(f"ws://127.0.0.1:{emu.port}") as ws:
        _send(ws, op="subscribe", topic="/imu", type="sensor_msgs/Imu", id="s1")
        assert imu_yaw_pitch(ws) == pytest.approx((0.0, 0.0), abs=1e-9)
        _send(ws, op="advertise", topic=ENABLE_TOPIC, type="std_msgs/Bool", id="a1")
        _send(ws, op="advertise", topic=JOINT_COMMAND_TOPIC, type="intera_core_msgs/JointCommand", id="a2")
        _send(ws, op="publish", topic=ENABLE_TOPIC, msg={"data": True})
        wait_for(lambda: emu.enabled)
        goal = list(SAWYER_NEUTRAL)
        goal[0] += 0.2
        wait_for(lambda: (_command(ws, goal), emu.positions()[0] > SAWYER_NEUTRAL[0] + 0.19)[1], what="the turn")
        turned = np.array(settled(lambda: tuple(emu.positions()), quiet_s=0.3))
        yaw, pitch = imu_yaw_pitch(ws, after_s=emu.now())  # a sample taken after the arm settled
    assert yaw == pytest.approx(turned[0] - SAWYER_NEUTRAL[0], abs=1e-6)
    assert pitch == pytest.approx(0.0, abs=1e-6)


def test_a_late_step_moves_the_arm_only_while_the_command_was_fresh() -> None:
    """Simulation steps made late by a stall, around one command: the arm moves from the command's
    arrival to its 0.2 s timeout, not for the time before it came nor after it went stale."""
    emu = RosbridgeEmulator(command_timeout_s=0.2)  # not started: the steps are driven by hand
    emu.enabled = True
    goal = list(np.array(SAWYER_NEUTRAL) + 1.0)
    emu._on_publish(JOINT_COMMAND_TOPIC, {"mode": 1, "names": list(ARM_JOINTS), "position": goal})
    at = emu._target_time  # when the emulator took the command

    def moved() -> np.ndarray:
        return emu.positions() - np.array(SAWYER_NEUTRAL)

    emu._move(at - 0.7, at + 0.1)  # a step from before the command
    assert moved() == pytest.approx(emu._max_speed * 0.1)
    emu._move(at + 0.1, at + 0.5)  # a step past its timeout
    assert moved() == pytest.approx(emu._max_speed * 0.2)
    emu._move(at + 0.5, at + 1.0)  # long stale: the arm holds
    assert moved() == pytest.approx(emu._max_speed * 0.2)
