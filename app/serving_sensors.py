"""The camera and the IMU served by ``graspapp serve`` (``app.serving`` opens them and the sessions).

- The camera answers capture queries (``drivers.zenoh.camera``): each query takes one frame
  from the local driver, on a thread of its own (a capture may wait seconds for the device,
  and must not hold up the Zenoh threads that carry the hand's commands), and replies with the
  colour and depth images and the intrinsics. A capture that fails is answered with its error.
  Each capture is also published on its three topics, each with its publisher's liveliness
  token, so a ROS 2 node on rmw_zenoh sees the frames the tree took.
- The IMU is read where it is (over the Sawyer's rosbridge, ``drivers.hardware.ros_imu``) and
  every new sample is published on ``/imu`` as a ``sensor_msgs/Imu``, roll 0, as the recordings
  write it. When the local driver reports a fault (rosbridge lost, no sample for 0.5 s) its
  token goes, so the workstation's tree stops naming the IMU and this host. A stream that was
  only late comes back: once its samples are fresh again the token is declared again, so the
  next run finds the IMU without a restart of ``graspapp serve`` (a run that saw the token go
  has stopped; a lost rosbridge connection stays a fault).

Payloads are encoded with the recordings' encoder (``app.recording.cdr``), each with
rmw_zenoh's attachment, and each device holds a liveliness token while it is served.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Iterator
from typing import Any

from app.recording import messages as m
from app.recording.cdr import compile_encoder
from app.recording.recorder import orientation_from_yaw_pitch
from drivers.base import Camera, Imu, ImuSample
from drivers.zenoh.camera import CAPTURE_SELECTOR, COLOR_TOPIC, DEPTH_TOPIC, INFO_TOPIC, image_messages
from drivers.zenoh.imu import IMU_TOPIC
from drivers.zenoh.keys import pack_attachment, publisher_token, topic_key
from drivers.zenoh.session import undeclare
from drivers.zenoh.wire import CAMERA_INFO_TYPE, SCHEMAS, stamp

log = logging.getLogger(__name__)

CAPTURE_TOPICS = {COLOR_TOPIC: m.IMAGE, DEPTH_TOPIC: m.IMAGE, INFO_TOPIC: CAMERA_INFO_TYPE}
"""The topics a served capture is published on, and their ROS 2 types (colour first: its token is the camera's)."""


class _Stamped:
    """Sequence numbers and the source GID of one served device's attachments."""

    def __init__(self) -> None:
        self._gid = os.urandom(16)
        self._sequence = 0
        self._lock = threading.Lock()

    def attachment(self, time_ns: int) -> bytes:
        with self._lock:
            self._sequence += 1
            return pack_attachment(self._sequence, time_ns, self._gid)


class ServedCamera:
    def __init__(self, driver: Camera, session: Any, host: str, zid: str, entities: Iterator[int]) -> None:
        self.driver = driver
        self.key = CAPTURE_SELECTOR
        self.last_error: str | None = None
        self._encoders = {m.IMAGE: compile_encoder(m.IMAGE, m.SCHEMAS[m.IMAGE]),
                          CAMERA_INFO_TYPE: compile_encoder(CAMERA_INFO_TYPE, SCHEMAS[CAMERA_INFO_TYPE])}
        self._stamped = _Stamped()
        self._queryable = session.declare_queryable(CAPTURE_SELECTOR)
        self._publishers = {topic: session.declare_publisher(topic_key(topic, ros_type))
                            for topic, ros_type in CAPTURE_TOPICS.items()}
        liveliness = session.liveliness()
        # The colour image's token is the camera's freshness (drivers.zenoh.camera waits for it).
        self.token, *self._topic_tokens = (
            liveliness.declare_token(publisher_token(zid, 0, next(entities), host, topic, ros_type))
            for topic, ros_type in CAPTURE_TOPICS.items())
        self._thread = threading.Thread(target=self._answer, name="served camera", daemon=True)
        self._thread.start()

    def _answer(self) -> None:
        for query in self._queryable:  # ends when the queryable is undeclared
            with query:  # the query is over (its final reply sent) when this block ends
                self._reply(query)

    def _reply(self, query: Any) -> None:
        try:
            image = self.driver.capture()
        except Exception as exc:  # noqa: BLE001 - the workstation gets the reason as the reply's error
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.error("camera: capture failed: %s", self.last_error)
            query.reply_err(self.last_error.encode())
            return
        time_ns = time.time_ns()
        for topic, (ros_type, msg) in image_messages(image, time_ns).items():
            payload, attachment = bytes(self._encoders[ros_type](msg)), self._stamped.attachment(time_ns)
            query.reply(topic_key(topic, ros_type), payload, attachment=attachment)
            try:
                self._publishers[topic].put(payload, attachment=attachment)
            except Exception as exc:  # noqa: BLE001 - the tree has its reply; an onlooker's copy is not worth a fault
                log.warning("camera: publishing %s failed: %s", topic, exc)

    def close(self) -> None:
        undeclare(self.token, *self._topic_tokens, self._queryable, *self._publishers.values())
        self.token = None
        if self._thread is not threading.current_thread():
            self._thread.join(2.0)


class ServedImu:
    def __init__(self, driver: Imu, session: Any, host: str, zid: str, entity: int) -> None:
        self.driver = driver
        self.key = topic_key(IMU_TOPIC, m.IMU)
        self.fault: str | None = None
        self._encode = compile_encoder(m.IMU, m.SCHEMAS[m.IMU])
        self._stamped = _Stamped()
        self._last: ImuSample | None = None
        self.publisher = session.declare_publisher(self.key, express=True)
        self._token_key = publisher_token(zid, 0, entity, host, IMU_TOPIC, m.IMU)
        self._liveliness = session.liveliness()
        self.token: Any = self._liveliness.declare_token(self._token_key)
        self._closed = False

    def publish(self, origin_ns: int) -> None:
        """The driver's latest sample, if it is new. The token goes on the driver's fault, and
        comes back when the fault clears (a stale stream fresh again)."""
        if self._closed:
            return
        fault = self.driver.fault()
        if fault:
            if self.token is not None:
                log.error("imu: %s - no longer served (served again if fresh samples come)", fault)
                self.fault = fault
                undeclare(self.token)
                self.token = None
            return
        if self.token is None:
            log.warning("imu: fresh samples again after: %s - served again", self.fault)
            self.fault = None
            self.token = self._liveliness.declare_token(self._token_key)
        sample = self.driver.read()
        if sample is self._last:  # the driver keeps its latest sample: the same object until a new one
            return
        self._last = sample
        time_ns = origin_ns + round(sample.time_s * 1e9)
        payload = self._encode(m.imu_message({"stamp": stamp(time_ns), "frame_id": "imu"},
                                             orientation_from_yaw_pitch(sample.yaw_rad, sample.pitch_rad)))
        self.publisher.put(bytes(payload), attachment=self._stamped.attachment(time_ns))

    def close(self) -> None:
        self._closed = True
        undeclare(self.token, self.publisher)
        self.token = None
