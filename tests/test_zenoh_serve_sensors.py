"""The camera and the IMU served over Zenoh from another process, on loopback.

The serving process (``graspapp serve``) opens an OpenCV camera reading a sequence of image files
(a camera whose frames are known) and the hand's IMU over a rosbridge emulator run here, whose
orientation is a known yaw and pitch. The workstation's side opens them through the hardware
rig's openers, as a task would.
"""

from __future__ import annotations

import math
import os
import queue
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.recording import messages as m
from drivers.clock import WallClock
from drivers.emulators.rosbridge_server import RosbridgeEmulator, quaternion_from_yaw_pitch
from drivers.errors import DriverError
from drivers.hardware.config import CameraHardware, HardwareSpec
from drivers.hardware.rig import open_camera, open_imu, open_local_camera
from drivers.hardware.ros_imu import yaw_pitch_from_quaternion
from drivers.zenoh.camera import CAPTURE_SELECTOR, ZenohCamera
from drivers.zenoh.imu import IMU_TOPIC, ZenohImu
from drivers.zenoh.keys import parse_token, topic_key, unpack_attachment
from drivers.zenoh.session import on_own_link, peer_config
from drivers.zenoh.wire import CAMERA_INFO_TYPE as CAMERA_INFO
from drivers.zenoh.wire import SCHEMAS
from tests.loopback import free_port
from tests.test_zenoh_keys import IMU_RIHS01
from tests.test_zenoh_serve import HOST, START_DEADLINE_S, Child, listen
from tests.waiting import wait_for

zenoh = pytest.importorskip("zenoh")
cv2 = pytest.importorskip("cv2")
pytest.importorskip("roslibpy")

YAW, PITCH = 0.4, -0.25
NODE_HOST = HOST.replace("-", "_")
FRAMES = 4
HFOV_DEG = 70.0


@dataclass
class ServedSensors:
    spec: HardwareSpec
    server: Child
    ros: RosbridgeEmulator
    frames: list[np.ndarray]
    config: Path


@pytest.fixture
def sensors(tmp_path: Path) -> Iterator[ServedSensors]:
    rng = np.random.default_rng(15)
    frames = [rng.integers(0, 256, size=(60, 80, 3), dtype=np.uint8) for _ in range(FRAMES)]
    for i, frame in enumerate(frames):
        assert cv2.imwrite(str(tmp_path / f"frame_{i:03d}.png"), frame)
    ros = RosbridgeEmulator(imu_orientation=lambda t: quaternion_from_yaw_pitch(YAW, PITCH)).start()
    port, server = free_port(), None
    config = tmp_path / "sensors.yaml"
    config.write_text(f"""\
hardware:
  sawyer: {{rosbridge_host: 127.0.0.1, rosbridge_port: {ros.port}}}
  imu: {{topic: /imu, transport: zenoh, endpoints: [tcp/127.0.0.1:{port}]}}
  camera:
    kind: opencv
    device: "{tmp_path}/frame_%03d.png"
    hfov_deg: {HFOV_DEG}
    transport: zenoh
    endpoints: [tcp/127.0.0.1:{port}]
""")
    import yaml

    spec = HardwareSpec.model_validate(yaml.safe_load(config.read_text())["hardware"])
    try:
        server = Child("serve", str(config), "--host-name", HOST)
        server.wait_for_line("serving imu")
        yield ServedSensors(spec, server, ros, frames, config)
    finally:
        if server is not None:
            server.stop()
        ros.stop()


def test_a_served_capture_equals_the_same_source_read_here(sensors: ServedSensors) -> None:
    assert sensors.spec.camera is not None
    camera = open_camera(sensors.spec.camera)
    local = open_local_camera(CameraHardware.model_validate(
        sensors.spec.camera.model_dump(exclude={"transport", "endpoints"})))
    published: queue.Queue = queue.Queue()
    try:
        assert isinstance(camera, ZenohCamera) and camera.hosts == [NODE_HOST]
        # A ROS 2 node on the same network, subscribed to the camera's topics. Zenoh drops a sample put
        # before the subscriber's declaration has reached the server, and a capture is published once:
        # one subscriber takes the IMU's stream too (served from the same session), and an IMU sample
        # heard says that this very declaration is in, before the first capture.
        imu_heard = threading.Event()

        def on_sample(sample: Any) -> None:
            key = str(sample.key_expr)
            if zenoh.KeyExpr(CAPTURE_SELECTOR).intersects(zenoh.KeyExpr(key)):
                published.put((key, bytes(sample.payload.to_bytes())))
            else:
                imu_heard.set()

        with zenoh.open(peer_config(connect=sensors.spec.camera.endpoints)) as onlooker:
            sub = onlooker.declare_subscriber("0/**", on_sample)
            assert imu_heard.wait(START_DEADLINE_S), "no IMU sample on the onlooker's subscriber"
            # As the tree takes it: a device action on a thread.
            served = [camera.start_capture().result(timeout=START_DEADLINE_S) for _ in range(2)]
            seen = [published.get(timeout=START_DEADLINE_S) for _ in range(6)]
            sub.undeclare()
        here = [local.capture() for _ in range(2)]
    finally:
        camera.close()
        local.close()
    # Each capture went out on its three topics too, decoding with the ROS 2 types.
    colour_key = topic_key("/camera/color/image_raw", m.IMAGE)
    assert sorted(key for key, _ in seen) == sorted([colour_key, topic_key("/camera/depth/image_raw", m.IMAGE),
                                                    topic_key("/camera/color/camera_info", CAMERA_INFO)] * 2)
    colours = [_decode(m.IMAGE, payload) for key, payload in seen if key == colour_key]
    for k, msg in enumerate(colours):
        assert (msg.height, msg.width, msg.encoding) == (60, 80, "bgr8")
        assert np.array_equal(np.frombuffer(bytes(msg.data), np.uint8).reshape(60, 80, 3), sensors.frames[k])
    for k, (a, b) in enumerate(zip(served, here, strict=True)):
        assert a.color_bgr.dtype == np.uint8 and a.color_bgr.shape == (60, 80, 3)
        assert np.array_equal(a.color_bgr, b.color_bgr), k  # the same file's bytes, through the network
        assert np.array_equal(a.color_bgr, sensors.frames[k])  # each capture a new frame, in order
        assert a.depth_m.dtype == np.float32 and np.array_equal(a.depth_m, b.depth_m)
        assert np.allclose(a.intrinsics, b.intrinsics, rtol=1e-12)
    fx = 0.5 * 80 / math.tan(math.radians(HFOV_DEG) / 2)
    assert np.allclose(served[0].intrinsics, (fx, fx, 39.5, 29.5))


def _decode(ros_type: str, payload: bytes) -> Any:
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = SCHEMAS[ros_type] if ros_type == CAMERA_INFO else m.SCHEMAS[ros_type]
    return DecoderFactory().decoder_for("cdr", Schema(id=1, name=ros_type, encoding="ros2msg",
                                                      data=schema.encode()))(payload)


def test_imu_samples_arrive_and_decode_with_the_ros2_type(sensors: ServedSensors) -> None:
    key = topic_key(IMU_TOPIC, m.IMU)
    assert key == "0/imu/sensor_msgs::msg::dds_::Imu_/" + IMU_RIHS01
    camera_topics = {"/camera/color/image_raw", "/camera/depth/image_raw", "/camera/color/camera_info"}
    got, tokens = listen(sensors.spec.imu.endpoints[0], key, 5, {IMU_TOPIC, *camera_topics})
    sequences = []
    for sample_key, payload, attachment, arrived_ns in got:
        assert sample_key == key
        msg = _decode(m.IMU, payload)
        q = msg.orientation
        assert np.allclose(yaw_pitch_from_quaternion(q.x, q.y, q.z, q.w), (YAW, PITCH), atol=1e-9)
        assert msg.header.frame_id == "imu" and msg.angular_velocity_covariance[0] == -1.0
        sequence, stamp_ns, _ = unpack_attachment(attachment)
        sequences.append(sequence)
        assert stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert 0 <= arrived_ns - stamp_ns < 5e9
    assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
    parsed = {parse_token(k).topic: parse_token(k) for k in tokens if parse_token(k).kind == "MP"}
    assert set(parsed) == {IMU_TOPIC, *camera_topics}
    assert {t.host for t in parsed.values()} == {NODE_HOST}
    # The workstation's driver: the same orientation, as yaw and pitch.
    imu = open_imu(sensors.spec.imu, None, WallClock())
    try:
        assert isinstance(imu, ZenohImu) and imu.hosts == [NODE_HOST]
        sample = imu.read()
        assert np.allclose((sample.yaw_rad, sample.pitch_rad), (YAW, PITCH), atol=1e-9)
        assert imu.fault() is None
    finally:
        imu.close()
    # SIGTERM stops the server cleanly (the camera's query thread ends, sessions close): exit 0.
    sensors.server.stop()
    assert sensors.server.proc.returncode == 0, (sensors.server.proc.returncode, sensors.server.output())


def test_kill_9_of_the_server_is_a_fault_naming_device_and_host(sensors: ServedSensors) -> None:
    from trees.leaves.sensing import DeviceHealth
    from trees.state import GraspState

    clock = WallClock()
    assert sensors.spec.imu is not None and sensors.spec.camera is not None
    # The drivers the rig's openers build, with the tests' start deadline instead of the product's 10 s
    # to find the server's token: on a loaded machine discovery alone has taken longer (the openers
    # themselves are exercised by the other tests here).
    imu = on_own_link(sensors.spec.imu.endpoints,
                      lambda link: ZenohImu(link, clock, connect_timeout_s=START_DEADLINE_S))
    camera = on_own_link(sensors.spec.camera.endpoints,
                         lambda link: ZenohCamera(link, connect_timeout_s=START_DEADLINE_S))
    state = GraspState()
    health = DeviceHealth("device health", hand=_Healthy(), arm=_Healthy(), state=state, imu=imu)
    try:
        camera.capture()
        # A fault is sticky in the tree's state: first see the IMU's stream fresh (the driver's 1 s
        # limit; the first sample, which the constructor waited for, may be old by now on a starved
        # machine), then run the device check once.
        wait_for(lambda: imu.fault() is None, what="the served IMU's stream fresh")
        assert health.update().name == "RUNNING" and state.fault is None
        os.kill(sensors.server.proc.pid, signal.SIGKILL)
        # The token's loss is the fault (its message says so); on a busy machine the 1 s staleness
        # limit may trip first, which is also a fault but not what this test is about.
        # Each driver has a session of its own, and each sees the token go in its own time.
        wait_for(lambda: imu.gone is not None and camera.gone is not None,
                 what="the IMU's and the camera's tokens gone after the kill")
        assert f"served by {NODE_HOST}: its liveliness token is gone" in imu.fault(), imu.fault()
        assert health.update().name == "FAILURE"
        assert state.fault.startswith(f"imu: served by {NODE_HOST}"), state.fault
        # Told by the token, not by the query's 8 s timeout (whose error says "no ... within").
        with pytest.raises(DriverError, match=rf"camera: served by {NODE_HOST}: its liveliness token is gone"):
            camera.capture()
    finally:
        imu.close()
        camera.close()


def test_an_imu_that_went_stale_is_served_again_when_fresh_samples_come(sensors: ServedSensors) -> None:
    """A late IMU stream is withdrawn (the workstation's run stops), then announced again once its
    samples are fresh: the next run finds it without a restart of the server."""
    assert sensors.spec.imu is not None
    imu = on_own_link(sensors.spec.imu.endpoints,
                      lambda link: ZenohImu(link, WallClock(), connect_timeout_s=START_DEADLINE_S))
    try:
        wait_for(lambda: imu.fault() is None, what="the served IMU's stream fresh")
        sensors.ros.imu_frozen = True  # the rosbridge stays connected; its IMU stops publishing
        wait_for(lambda: imu.gone is not None, START_DEADLINE_S, "the IMU's token gone while it is silent")
        assert f"served by {NODE_HOST}" in imu.fault()
        sensors.ros.imu_frozen = False
        wait_for(lambda: imu.gone is None and imu.fault() is None, START_DEADLINE_S,
                 "the IMU announced again, with fresh samples")
        sample = imu.read()
        assert np.allclose((sample.yaw_rad, sample.pitch_rad), (YAW, PITCH), atol=1e-9)
    finally:
        imu.close()
    sensors.server.stop()
    output = "\n".join(sensors.server.output())
    assert "no longer served" in output and "served again" in output, output
    assert sensors.server.proc.returncode == 0, output  # served again: nothing lost at the stop


def test_devices_check_reaches_the_served_camera_and_imu(sensors: ServedSensors, capsys) -> None:  # noqa: ANN001
    from app.cli import main

    assert main(["devices", "check", str(sensors.config)]) == 0
    lines = {line.split()[1]: line for line in capsys.readouterr().out.splitlines()}
    assert set(lines) == {"sawyer", "camera", "imu"}, lines
    assert all(line.startswith("ok") for line in lines.values()), lines
    assert lines["camera"].endswith(f"opencv image 80x60, served by {NODE_HOST}"), lines["camera"]
    assert f"yaw {YAW:.3f} rad, pitch {PITCH:.3f} rad, served by {NODE_HOST}" in lines["imu"], lines["imu"]


class _Healthy:
    """A hand or an arm with no fault (this test is about the IMU)."""

    def fault(self) -> None:
        return None

    def joint_positions(self) -> np.ndarray:
        return np.zeros(7)


def test_a_camera_nobody_serves_is_a_device_error_and_a_capture_never_hangs() -> None:
    from drivers.zenoh.session import ZenohLink

    endpoint = [f"tcp/127.0.0.1:{free_port()}"]
    link = ZenohLink(endpoint)
    link.hold()
    t0 = time.monotonic()
    try:
        with pytest.raises(DriverError, match=r"camera: no graspapp serve announces /camera/color/image_raw .*"
                                              "graspapp serve CONFIG"):
            ZenohCamera(link, connect_timeout_s=0.5)
        with pytest.raises(DriverError, match=r"imu: no graspapp serve announces /imu"):
            ZenohImu(link, WallClock(), connect_timeout_s=0.5)
    finally:
        link.release()
    assert time.monotonic() - t0 < 10.0
    assert CAPTURE_SELECTOR == "0/camera/**"


def test_a_capture_the_server_does_not_answer_ends_at_its_timeout_naming_the_host() -> None:
    """A server that holds the query (a camera that never delivers) gives a DriverError, not a hang."""
    from drivers.zenoh.keys import node_token, publisher_token
    from drivers.zenoh.session import ZenohLink

    endpoint = [f"tcp/127.0.0.1:{free_port()}"]
    held: list = []
    with zenoh.open(peer_config(listen=endpoint)) as server:
        zid = str(server.info.zid())
        queryable = server.declare_queryable(CAPTURE_SELECTOR, held.append)  # keeps every query, answers none
        tokens = [server.liveliness().declare_token(node_token(zid, 0, HOST)),
                  server.liveliness().declare_token(publisher_token(zid, 0, 1, HOST, "/camera/color/image_raw",
                                                                    m.IMAGE))]
        link = ZenohLink(endpoint)
        link.hold()
        try:
            camera = ZenohCamera(link, capture_timeout_s=0.5)
            t0 = time.monotonic()
            with pytest.raises(DriverError, match=rf"camera \(served by {NODE_HOST}\): no /camera/color/image_raw"):
                camera.capture()
            assert time.monotonic() - t0 < 5.0
            # The query reaches the queryable on Zenoh's threads: the client's timeout does not say
            # it has arrived yet (on a busy machine it may arrive after).
            wait_for(lambda: held, what="the query at the server")
            assert len(held) == 1
            camera.close()
        finally:
            link.release()
            held.clear()
            for entity in (*tokens, queryable):
                entity.undeclare()
