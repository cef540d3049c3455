"""The camera served by ``graspapp serve`` on another computer, as a local ``Camera`` to the tree.

A capture is a request and its reply, as on a local camera: ``capture`` is a Zenoh query on
``CAPTURE_SELECTOR`` (``0/camera/**``), and the server takes one frame and answers it with three
replies, each under its topic's rmw_zenoh key, with the sample attachment:

- ``/camera/color/image_raw``: ``sensor_msgs/Image``, ``bgr8``, as the recordings write it;
- ``/camera/depth/image_raw``: ``sensor_msgs/Image``, ``32FC1`` (metres, 0 = no return), aligned;
- ``/camera/color/camera_info``: ``sensor_msgs/CameraInfo``, the intrinsics in ``k``.

A query has a timeout (``CAPTURE_TIMEOUT_S``), so a server gone mid-capture is a DriverError
naming the camera and, from the server's liveliness token, its host; never a hang.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from drivers.base import Camera, CameraImage
from drivers.errors import DriverError
from drivers.hardware.config import ZENOH_CONNECT_TIMEOUT_S
from drivers.zenoh.keys import DOMAIN_ID
from drivers.zenoh.session import RemoteDevice, ZenohLink, on_own_link, zenoh_module
from drivers.zenoh.wire import CAMERA_INFO_TYPE, IMAGE_TYPE, decoder, stamp

COLOR_TOPIC = "/camera/color/image_raw"
DEPTH_TOPIC = "/camera/depth/image_raw"
INFO_TOPIC = "/camera/color/camera_info"
CAPTURE_SELECTOR = f"{DOMAIN_ID}/camera/**"
"""Where captures are asked for: it matches the three topics' keys the replies come on."""
CAPTURE_TIMEOUT_S = 8.0
"""Longer than a RealSense's default wait for a frame (5 s), shorter than the tree's detect timeout (10 s)."""
_COLOR, _DEPTH = ("bgr8", np.dtype(np.uint8), 3), ("32FC1", np.dtype("<f4"), 1)


def image_messages(image: CameraImage, time_ns: int) -> dict[str, tuple[str, dict[str, Any]]]:
    """Topic → (ROS type, message as nested dicts) of one capture, stamped ``time_ns`` (Unix)."""
    header = {"stamp": stamp(time_ns), "frame_id": "camera"}
    out: dict[str, tuple[str, dict[str, Any]]] = {}
    for topic, pixels, encoding in ((COLOR_TOPIC, np.ascontiguousarray(image.color_bgr, dtype=np.uint8), _COLOR[0]),
                                    (DEPTH_TOPIC, np.ascontiguousarray(image.depth_m, dtype="<f4"), _DEPTH[0])):
        h, w = pixels.shape[:2]
        out[topic] = (IMAGE_TYPE, {"header": header, "height": h, "width": w, "encoding": encoding,
                                   "is_bigendian": 0, "step": pixels.strides[0], "data": pixels.tobytes()})
    fx, fy, cx, cy = (float(v) for v in image.intrinsics)
    h, w = image.color_bgr.shape[:2]
    out[INFO_TOPIC] = (CAMERA_INFO_TYPE, {
        "header": header, "height": h, "width": w, "distortion_model": "plumb_bob", "d": [0.0] * 5,
        "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0], "binning_x": 0, "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}})
    return out


def _pixels(msg: Any, topic: str, encoding: str, dtype: np.dtype, channels: int) -> np.ndarray:
    """An Image's pixels as an array (HxW or HxWx3), checked against what the topic carries."""
    if msg.encoding != encoding or msg.is_bigendian:
        raise DriverError(f"camera: {topic} is {msg.encoding!r} (big-endian {bool(msg.is_bigendian)}), "
                          f"expected little-endian {encoding!r}")
    row = msg.width * channels * dtype.itemsize
    data = bytes(msg.data)
    if msg.step < row or len(data) != msg.step * msg.height:
        raise DriverError(f"camera: {topic} has {len(data)} bytes for {msg.height} rows of step {msg.step} "
                          f"({msg.width} px of {encoding})")
    rows = np.frombuffer(data, dtype=np.uint8).reshape(msg.height, msg.step)[:, :row]
    shape = (msg.height, msg.width, channels) if channels > 1 else (msg.height, msg.width)
    return np.ascontiguousarray(rows).view(dtype).reshape(shape)


class ZenohCamera(RemoteDevice, Camera):
    capture_blocks = True  # a round trip to the server, and its wait for the device

    def __init__(self, link: ZenohLink, connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S,
                 capture_timeout_s: float = CAPTURE_TIMEOUT_S) -> None:
        self._timeout_s = capture_timeout_s
        self._decode_image, self._decode_info = decoder(IMAGE_TYPE), decoder(CAMERA_INFO_TYPE)
        self._open(link, "camera", COLOR_TOPIC, IMAGE_TYPE, connect_timeout_s, "the camera is plugged into")

    def _where(self) -> str:
        hosts = self.hosts
        endpoints = self._link.endpoints if self._link is not None else []
        return f"served by {', '.join(hosts)}" if hosts else f"at {', '.join(endpoints)}"

    def capture(self) -> CameraImage:
        if self._link is None:
            raise DriverError("camera: closed")
        if self.gone:
            raise DriverError(f"camera: {self.gone}")
        where = self._where()
        zenoh = zenoh_module()
        t0 = time.monotonic()
        replies = self._link.session.get(CAPTURE_SELECTOR, timeout=self._timeout_s,
                                         consolidation=zenoh.ConsolidationMode.NONE)
        payloads: dict[str, bytes] = {}
        for reply in replies:
            if reply.ok is None:
                error = bytes(reply.err.payload.to_bytes()).decode(errors="replace")
                if error != "Timeout":
                    raise DriverError(f"camera ({where}): the server could not capture: {error}")
                continue
            topic = "/" + "/".join(str(reply.ok.key_expr).split("/")[1:-2])
            payloads[topic] = bytes(reply.ok.payload.to_bytes())
        missing = [t for t in (COLOR_TOPIC, DEPTH_TOPIC, INFO_TOPIC) if t not in payloads]
        if missing:
            raise DriverError(f"camera ({where}): no {', '.join(missing)} within {self._timeout_s:g} s "
                              f"(waited {time.monotonic() - t0:.1f} s)" + (f"; {self.gone}" if self.gone else ""))
        return self._image(payloads)

    def _image(self, payloads: dict[str, bytes]) -> CameraImage:
        try:
            color_msg, depth_msg = self._decode_image(payloads[COLOR_TOPIC]), self._decode_image(payloads[DEPTH_TOPIC])
            info = self._decode_info(payloads[INFO_TOPIC])
        except Exception as exc:  # noqa: BLE001 - a reply that does not decode is the server's fault, named
            raise DriverError(f"camera ({self._where()}): a reply does not decode as {IMAGE_TYPE} / "
                              f"{CAMERA_INFO_TYPE}: {exc}") from exc
        color = _pixels(color_msg, COLOR_TOPIC, *_COLOR)
        depth = _pixels(depth_msg, DEPTH_TOPIC, *_DEPTH)
        if depth.shape != color.shape[:2]:
            raise DriverError(f"camera: depth {depth.shape} is not aligned to colour {color.shape[:2]}")
        k = info.k
        return CameraImage(color_bgr=color, depth_m=depth, intrinsics=(k[0], k[4], k[2], k[5]))


def open_zenoh_camera(endpoints: list[str], connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S) -> ZenohCamera:
    """The camera served at ``endpoints``, on a session of its own."""
    return on_own_link(endpoints, lambda link: ZenohCamera(link, connect_timeout_s))
