"""Fingertips served over Zenoh from other processes, on loopback.

One process runs every emulator (``graspapp emulate all``: three WTS-FT fingertips and the
Maestro, the fingertips feeling the hand squeeze an object), another serves the fingertips
(``graspapp serve``), and the test runs the task on ``backend: hardware`` with
``transport: zenoh``: the Maestro on its pty, the Sawyer behind a rosbridge emulator. Killing
the server with SIGKILL mid-run must end the task in the safe stop naming the device and host.
"""

from __future__ import annotations

import contextlib
import os
import queue
import re
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from app.recording import messages as m
from app.runner import Outcome, rig_spec, run_task
from app.task_loader import load_task
from drivers.base import FINGERS
from drivers.emulators.rosbridge_server import RosbridgeEmulator
from drivers.hardware.rig import open_rig
from drivers.replay.format import fingertip_topic
from drivers.zenoh.hand import ZenohHand, open_zenoh_hand
from drivers.zenoh.keys import parse_token, publishers_of, topic_key, type_hash, unpack_attachment
from drivers.zenoh.session import peer_config
from tests.child_process import Child
from tests.loopback import free_port
from tests.test_hardware_end_to_end import NEUTRAL, OBJECT_AT, _run, _task
from tests.waiting import holds_for, wait_for

zenoh = pytest.importorskip("zenoh")
pytest.importorskip("roslibpy")

HOST = "rig-pi"
SERVED_STALE_AFTER_S = 3.0
"""The served rig's staleness limit (s): a frame crosses three processes (emulator, server, tree)
on a machine that may be starved, so it is looser than the one-process rig's; a killed server is
found by its liveliness token, not by this limit."""
START_DEADLINE_S = 60.0
"""Generous: two Python processes importing MuJoCo, numpy and zenoh on a busy 2-core machine."""


@dataclass
class ServedRig:
    emu: Path
    port: int
    server: Child
    ros: RosbridgeEmulator
    hand: bool = False
    config: Path | None = None


@pytest.fixture
def served(tmp_path: Path) -> Iterator[ServedRig]:
    """The fingertips served; the hand's Maestro opened here, on its pty."""
    with _serving(tmp_path, hand=False) as rig:
        yield rig


@pytest.fixture
def served_hand(tmp_path: Path) -> Iterator[ServedRig]:
    """The fingertips and the hand served."""
    with _serving(tmp_path, hand=True) as rig:
        yield rig


@contextlib.contextmanager
def _serving(tmp_path: Path, hand: bool) -> Iterator[ServedRig]:
    if sys.platform != "linux":
        pytest.skip("the emulators use Linux pseudo-terminals")
    emu, port = tmp_path / "emu", free_port()
    # Its own rosbridge emulator below, so no Sawyer from `emulate all`: that one would take port
    # 9090, which a second such test on another worker (or a real rosbridge) may already hold.
    emulators = Child("emulate", "all", "--dir", str(emu), "--object-at", str(OBJECT_AT), "--no-sawyer")
    server = None
    ros = RosbridgeEmulator(initial_positions=NEUTRAL).start()
    try:
        emulators.wait_for_line("calibration:")
        config = tmp_path / "served.yaml"
        config.write_text(f"""\
hardware:
  wts_ft:
    transport: zenoh
    endpoints: [tcp/127.0.0.1:{port}]
    ports: {{thumb: {emu}/wts_thumb, index: {emu}/wts_index, ring: {emu}/wts_ring}}
    rate_hz: 200
""" + (f"""\
  ar10: {{port: {emu}/maestro, calibration_file: {emu}/ar10_calibration.txt, speed: 0, acceleration: 0,
         transport: zenoh, endpoints: [tcp/127.0.0.1:{port}]}}
""" if hand else ""))
        server = Child("serve", str(config), "--host-name", HOST)
        server.wait_for_line("serving hand" if hand else "serving fingertip ring")
        yield ServedRig(emu, port, server, ros, hand, config)
    finally:
        ros.stop()
        for child in (server, emulators):
            if child is not None:
                child.stop()


def _zenoh_task(tmp_path: Path, rig: ServedRig) -> Path:
    path = _task(tmp_path, rig.emu, rig.ros.port, stale_after_s=SERVED_STALE_AFTER_S)
    text = path.read_text()
    served = text.replace("    rate_hz: 200\n",
                          f"    rate_hz: 200\n    transport: zenoh\n    endpoints: [tcp/127.0.0.1:{rig.port}]\n")
    assert served != text
    if rig.hand:
        text, served = served, served.replace(
            "acceleration: 0}\n", f"acceleration: 0, transport: zenoh, endpoints: [tcp/127.0.0.1:{rig.port}]}}\n")
        assert served != text
    path.write_text(served)
    return path


def test_a_task_runs_end_to_end_on_fingertips_served_from_another_process(tmp_path: Path, served) -> None:
    result, rig = _run(_zenoh_task(tmp_path, served), hand=None)
    assert result.outcome is Outcome.HELD, result.reason
    assert type(rig.fingertips["thumb"]).__name__ == "ZenohFingertip"
    assert [p["name"] for p in result.phases] == ["idle", "pick_up", "grasp", "lift", "shake", "drop_off",
                                                  "release", "home"]
    # The fingertips felt the hand's squeeze in the other process: every finger made contact.
    assert {e["finger"] for e in result.contact_events if e["made"]} == set(FINGERS)


def test_a_task_runs_end_to_end_with_fingertips_and_hand_served(tmp_path: Path, served_hand) -> None:
    loaded = load_task(_zenoh_task(tmp_path, served_hand))
    rig = open_rig(rig_spec(loaded))
    try:
        assert isinstance(rig.hand, ZenohHand)
        result = run_task(loaded, rig=rig)
    finally:
        rig.close()
    assert result.outcome is Outcome.HELD, result.reason
    assert {e["finger"] for e in result.contact_events if e["made"]} == set(FINGERS)


def test_when_the_command_stream_stops_the_served_hand_is_held_not_sent_home(served_hand) -> None:
    endpoint = [f"tcp/127.0.0.1:{served_hand.port}"]
    hand = open_zenoh_hand(endpoint)
    try:
        start = hand.positions()
        assert np.all(start > 7800)  # the emulated hand starts open
        hand.set_speed(3, 0)  # slow: 3 units per 10 ms, the close would take 10 s (it returns once applied)
        hand.set_targets(np.full(6, 5000.0))
        wait_for(lambda: np.all(hand.positions() < 7700), what="the hand closing")
    finally:
        hand.close()  # the command stream stops here, mid-motion
    observer = open_zenoh_hand(endpoint)
    try:
        wait_for(lambda: not observer.is_moving(), what="the served hand stopping")
        held = observer.positions()
        assert np.all(held > 5300) and np.all(held < 7600), held  # neither at the target nor home
        assert holds_for(lambda: np.allclose(observer.positions(), held, atol=40), window_s=0.5)
    finally:
        observer.close()


def test_devices_check_reaches_the_served_devices(served_hand, capsys) -> None:
    from app.cli import main

    assert main(["devices", "check", str(served_hand.config)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4, lines
    assert all(line.startswith("ok") for line in lines), lines
    assert sum(f"served by {HOST.replace('-', '_')}" in line for line in lines) == 3
    assert "ar10" in lines[-1] and "positions thumb_proximal=" in lines[-1]


def test_serve_without_a_served_device_is_bad_input(capsys) -> None:
    from app.cli import main

    emulated = Path(__file__).resolve().parents[1] / "tasks" / "hardware" / "emulated.yaml"
    assert main(["serve", str(emulated)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing to serve" in err[0] and "emulated.yaml" in err[0]


def listen(endpoint: str, key: str, count: int,
           publishers: set[str]) -> tuple[list[tuple[str, bytes, bytes, int]], list[str]]:
    """The first ``count`` samples on ``key`` at ``endpoint`` (key, payload, attachment, arrival ns on the
    Unix clock), and the liveliness tokens seen meanwhile, as a ROS 2 node on the same network would,
    once they include the node's token and a publisher token for each of the ``publishers`` topics."""
    samples: queue.Queue = queue.Queue()
    tokens: list[str] = []
    with zenoh.open(peer_config(connect=[endpoint])) as session:
        sub = session.declare_subscriber(key, lambda s: samples.put(
            (str(s.key_expr), bytes(s.payload.to_bytes()), bytes(s.attachment.to_bytes()), time.time_ns())))
        lv = session.liveliness().declare_subscriber("@ros2_lv/**", lambda s: tokens.append(str(s.key_expr)),
                                                     history=True)
        got = [samples.get(timeout=START_DEADLINE_S) for _ in range(count)]
        # The tokens come on their own path (the liveliness history), so the samples having arrived
        # says nothing about them: wait for the ones asked for.
        def announced() -> bool:
            parsed = [parse_token(k) for k in list(tokens)]
            return any(t.kind == "NN" for t in parsed) and publishers <= {t.topic for t in parsed if t.kind == "MP"}

        wait_for(announced, START_DEADLINE_S, f"the node's token and publisher tokens for {sorted(publishers)}")
        sub.undeclare()
        lv.undeclare()
    return got, list(tokens)


class _KillServerDuringShake:
    def __init__(self, server: Child) -> None:
        self.server, self.killed_at = server, None

    def on_start(self, *args) -> None:  # noqa: ANN002 - RunObserver
        pass

    def on_tick(self, now_s: float, state) -> None:  # noqa: ANN001
        if state.phase == "shake" and self.killed_at is None:
            os.kill(self.server.proc.pid, signal.SIGKILL)
            self.killed_at = now_s

    def on_finish(self, result) -> None:  # noqa: ANN001
        pass


def test_kill_9_of_the_server_ends_in_the_safe_stop_naming_device_and_host(tmp_path: Path, served) -> None:
    killer = _KillServerDuringShake(served.server)
    result, _ = _run(_zenoh_task(tmp_path, served), hand=None, during=killer)
    assert killer.killed_at is not None, f"the run ended before the shake: {result.outcome} {result.reason}"
    assert result.outcome is Outcome.ABORTED
    assert result.phases[-1]["name"] == "safe_stop"
    # Every fingertip's token goes at once; the guard names the first it sees gone.
    assert re.match(rf"fingertip (thumb|index|ring) \(wts_ft\): served by {HOST.replace('-', '_')}: its liveliness "
                    "token is gone", result.reason), result.reason
    # Within the freshness limit: the token's loss is seen well before the stream would count as stale.
    assert result.phases[-1]["start_s"] - killer.killed_at < SERVED_STALE_AFTER_S


IMU_HOST = "rig-imu"


def test_kill_9_of_the_imu_server_mid_task_ends_in_the_safe_stop_naming_the_imu(tmp_path: Path, served) -> None:
    """The IMU served by a second computer (reading it over the Sawyer's rosbridge): the task runs
    with it, and when that server is killed in the shake the device check stops the robot safely."""
    port = free_port()
    config = tmp_path / "imu_served.yaml"
    config.write_text(f"""\
hardware:
  sawyer: {{rosbridge_host: 127.0.0.1, rosbridge_port: {served.ros.port}}}
  imu: {{topic: /imu, transport: zenoh, endpoints: [tcp/127.0.0.1:{port}]}}
""")
    imu_server = Child("serve", str(config), "--host-name", IMU_HOST)
    try:
        imu_server.wait_for_line("serving imu")
        task = _zenoh_task(tmp_path, served)
        text = task.read_text()
        task.write_text(text.replace("  imu: {topic: /imu}\n",
                                     f"  imu: {{topic: /imu, transport: zenoh, endpoints: [tcp/127.0.0.1:{port}]}}\n"))
        assert task.read_text() != text
        killer = _KillServerDuringShake(imu_server)
        result, rig = _run(task, hand=None, during=killer)
    finally:
        imu_server.stop()
    assert type(rig.imu).__name__ == "ZenohImu"
    assert killer.killed_at is not None, f"the run ended before the shake: {result.outcome} {result.reason}"
    assert result.outcome is Outcome.ABORTED
    assert result.phases[-1]["name"] == "safe_stop"
    assert re.match(rf"imu: .*served by {IMU_HOST.replace('-', '_')}", result.reason), result.reason
    assert result.phases[-1]["start_s"] - killer.killed_at < SERVED_STALE_AFTER_S


def test_keys_payloads_and_tokens_decode_with_the_ros2_types(served) -> None:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=m.FINGERTIP_FRAME, encoding="ros2msg", data=m.SCHEMAS[m.FINGERTIP_FRAME].encode())
    decode = DecoderFactory().decoder_for("cdr", schema)
    key = topic_key(fingertip_topic("index"), m.FINGERTIP_FRAME)
    assert key == ("0/graspapp/fingertip/index/raw/graspapp_msgs::msg::dds_::FingertipFrame_/"
                   + type_hash(m.FINGERTIP_FRAME))
    got, tokens = listen(f"tcp/127.0.0.1:{served.port}", key, 5, {fingertip_topic(f) for f in FINGERS})
    sequences = []
    for sample_key, payload, attachment, arrived_ns in got:
        assert sample_key == key
        assert payload[:4] == b"\x00\x01\x00\x00"  # CDR little-endian encapsulation
        msg = decode(payload)
        assert (msg.finger, msg.sensor_type, msg.header.frame_id) == ("index", "wts_ft", "index")
        assert len(msg.values) == 32 and all(0 <= v <= 4095 for v in msg.values)
        sequence, stamp_ns, gid = unpack_attachment(attachment)
        sequences.append(sequence)
        assert len(gid) == 16
        assert 0 <= arrived_ns - stamp_ns < 5e9  # a source time on the Unix clock, shortly before arrival
        assert stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
    parsed = [parse_token(k) for k in tokens]
    publishers = {t.topic for t in parsed if t.kind == "MP"}
    assert publishers == {fingertip_topic(f) for f in FINGERS}
    assert {t.host for t in parsed} == {HOST.replace("-", "_")}
    assert any(t.kind == "NN" for t in parsed)
    index_token = next(k for k in tokens if "%graspapp%fingertip%index%raw" in k)
    assert zenoh.KeyExpr(publishers_of(fingertip_topic("index"), m.FINGERTIP_FRAME)).intersects(
        zenoh.KeyExpr(index_token))
    # SIGTERM stops the server cleanly (sessions closed, devices released): exit 0, not a kill.
    served.server.stop()
    assert served.server.proc.returncode == 0, (served.server.proc.returncode, served.server.output())
