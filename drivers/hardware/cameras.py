"""Cameras looking down at the table: a RealSense D435 (colour + aligned depth) or a plain USB camera.

``open_camera(section)`` picks the backend from the section's ``kind`` (the
``hardware.camera`` section: ``kind``, ``device``, plus optional tuning keys):

- ``realsense``: ``pyrealsense2`` (optional extra ``realsense``), z16 depth
  and bgr8 colour (640×480 @ 30 by default), depth aligned to colour with
  ``rs.align``; depth in metres using the scale read from the device, never
  a constant; intrinsics of the colour stream.
- ``opencv``: ``cv2.VideoCapture(device)``, colour only. A plain camera has
  no depth, so ``depth_m`` is all zeros, which ``CameraImage`` defines as
  "no return": shape classification falls back to the contour alone.
  Intrinsics come from the section, or are estimated from ``hfov_deg``.

Unknown keys are refused with the list of allowed ones.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

import numpy as np

from drivers.base import Camera, CameraImage
from drivers.errors import DeviceFault, DeviceNotFound, DriverError

LOG = logging.getLogger(__name__)

OPENCV_KEYS = {"kind", "device", "width", "height", "intrinsics", "hfov_deg"}
REALSENSE_KEYS = {"kind", "device", "width", "height", "fps", "timeout_ms"}
"""``device`` is the OpenCV index or path, or the RealSense serial number (0 or absent: the first found)."""


def _check_keys(section: Mapping[str, Any], allowed: set[str], kind: str) -> None:
    unknown = sorted(set(section) - allowed)
    if unknown:
        raise DriverError(
            f"camera section ({kind}): unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}"
        )


def _positive_int(section: Mapping[str, Any], key: str, default: int) -> int:
    value = section.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
        raise DriverError(f"camera section: {key} must be a positive integer, got {value!r}")
    return value


class OpenCvCamera(Camera):
    """A USB camera through OpenCV; colour only (depth all zeros = no return)."""

    capture_blocks = True  # it waits for the device: the tree captures on a thread

    def __init__(
        self,
        capture: Any,
        device: int | str,
        intrinsics: tuple[float, float, float, float] | None = None,
        hfov_deg: float = 60.0,
    ) -> None:
        self._cap = capture
        self._device = device
        self._intrinsics = intrinsics
        self._hfov_deg = hfov_deg
        self._noted_depth = False

    def capture(self) -> CameraImage:
        ok, frame = self._cap.read()
        if not ok or frame is None:
            raise DeviceFault(f"camera {self._device!r}: no frame (unplugged, or in use by another program?)")
        frame = np.asarray(frame)
        if frame.ndim == 2:
            frame = np.repeat(frame[:, :, None], 3, axis=2)
        elif frame.ndim == 3 and frame.shape[2] == 4:
            frame = frame[:, :, :3]
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise DeviceFault(f"camera {self._device!r}: unexpected frame shape {frame.shape}")
        color = np.ascontiguousarray(frame, dtype=np.uint8)
        h, w = color.shape[:2]
        if not self._noted_depth:
            LOG.info("camera %r has no depth sensor: depth is all zeros (no return)", self._device)
            self._noted_depth = True
        intrinsics = self._intrinsics
        if intrinsics is None:
            # Pinhole estimate from the horizontal field of view; square pixels, centred axis.
            f = 0.5 * w / math.tan(math.radians(self._hfov_deg) / 2)
            intrinsics = (f, f, (w - 1) / 2, (h - 1) / 2)
        return CameraImage(color_bgr=color, depth_m=np.zeros((h, w), dtype=np.float32), intrinsics=intrinsics)

    def close(self) -> None:
        self._cap.release()


class RealSenseCamera(Camera):
    """An Intel RealSense through pyrealsense2: bgr8 colour with z16 depth aligned to it, in metres."""

    capture_blocks = True  # it waits for the device: the tree captures on a thread

    def __init__(
        self,
        rs: ModuleType,
        *,
        serial: str | None = None,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        timeout_ms: int = 5000,
    ) -> None:
        self._rs = rs
        self._timeout_ms = timeout_ms
        self._name = f"RealSense {serial}" if serial else "RealSense (first found)"
        self._pipeline = rs.pipeline()
        config = rs.config()
        if serial:
            config.enable_device(str(serial))
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        config.enable_stream(rs.stream.color, width, height, rs.format.bgr8, fps)
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:
            raise DeviceNotFound(
                f"{self._name}: could not start {width}x{height}@{fps} depth+colour streams ({exc})"
            ) from exc
        try:
            self.depth_scale_m = float(profile.get_device().first_depth_sensor().get_depth_scale())
        except RuntimeError as exc:
            self._pipeline.stop()
            raise DeviceNotFound(f"{self._name}: no depth sensor ({exc})") from exc
        if not self.depth_scale_m > 0:
            self._pipeline.stop()
            raise DeviceFault(f"{self._name}: the device reports a depth scale of {self.depth_scale_m}")
        self._align = rs.align(rs.stream.color)

    def capture(self) -> CameraImage:
        try:
            frames = self._pipeline.wait_for_frames(self._timeout_ms)
            aligned = self._align.process(frames)
        except RuntimeError as exc:
            raise DeviceFault(f"{self._name}: no frames within {self._timeout_ms} ms ({exc})") from exc
        depth_frame = aligned.get_depth_frame()
        color_frame = aligned.get_color_frame()
        if not depth_frame or not color_frame:
            raise DeviceFault(f"{self._name}: frame set without both depth and colour")
        depth_counts = np.asanyarray(depth_frame.get_data())
        color = np.array(np.asanyarray(color_frame.get_data()), dtype=np.uint8)  # copy: librealsense reuses it
        depth = depth_counts.astype(np.float32) * np.float32(self.depth_scale_m)
        intr = color_frame.profile.as_video_stream_profile().intrinsics
        return CameraImage(
            color_bgr=color,
            depth_m=depth,
            intrinsics=(float(intr.fx), float(intr.fy), float(intr.ppx), float(intr.ppy)),
        )

    def close(self) -> None:
        try:
            self._pipeline.stop()
        except RuntimeError:  # already stopped or device gone
            LOG.debug("RealSense pipeline stop failed", exc_info=True)


def _import_realsense() -> ModuleType:
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise DeviceNotFound(
            f"pyrealsense2 is not installed ({exc}); for a RealSense camera: pip install graspapp[realsense]"
        ) from exc
    return rs


def open_camera(
    section: Mapping[str, Any],
    *,
    capture_factory: Callable[[int | str], Any] | None = None,
    rs_module: ModuleType | None = None,
) -> Camera:
    """Open the camera a hardware config section describes (``kind: realsense | opencv``).

    ``capture_factory`` replaces ``cv2.VideoCapture`` and ``rs_module`` the
    ``pyrealsense2`` module (tests inject fakes). Raises DriverError for a bad
    section, DeviceNotFound when the camera or its package is missing.
    """
    kind = section.get("kind")
    if kind == "opencv":
        _check_keys(section, OPENCV_KEYS, kind)
        device = section.get("device", 0)
        if not isinstance(device, int | str) or isinstance(device, bool):
            raise DriverError(f"camera section (opencv): device must be an index or a path, got {device!r}")
        intrinsics = section.get("intrinsics")
        if intrinsics is not None:
            numbers = isinstance(intrinsics, list | tuple) and all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in intrinsics
            )
            if not numbers or len(intrinsics) != 4 or not (intrinsics[0] > 0 and intrinsics[1] > 0):
                raise DriverError(f"camera section (opencv): intrinsics must be [fx, fy, cx, cy] px, got {intrinsics}")
            intrinsics = tuple(float(v) for v in intrinsics)
        hfov = section.get("hfov_deg", 60.0)
        if not isinstance(hfov, int | float) or isinstance(hfov, bool) or not 1.0 < hfov < 179.0:
            raise DriverError(f"camera section (opencv): hfov_deg must be in (1, 179), got {hfov}")
        if capture_factory is None:
            import cv2

            capture_factory = cv2.VideoCapture
        cap = capture_factory(device)
        if not cap.isOpened():
            cap.release()
            raise DeviceNotFound(f"camera {device!r} could not be opened by OpenCV (not plugged in, or busy?)")
        if "width" in section or "height" in section:
            import cv2

            cap.set(cv2.CAP_PROP_FRAME_WIDTH, _positive_int(section, "width", 640))
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, _positive_int(section, "height", 480))
        return OpenCvCamera(cap, device, intrinsics, hfov)  # type: ignore[arg-type]
    if kind == "realsense":
        _check_keys(section, REALSENSE_KEYS, kind)
        serial = section.get("device")
        if serial in (None, 0, "", "0"):
            serial = None  # the first RealSense found
        elif isinstance(serial, bool) or not isinstance(serial, int | str):
            raise DriverError(f"camera section (realsense): device must be a serial number, got {serial!r}")
        rs = rs_module if rs_module is not None else _import_realsense()
        return RealSenseCamera(
            rs,
            serial=None if serial is None else str(serial),
            width=_positive_int(section, "width", 640),
            height=_positive_int(section, "height", 480),
            fps=_positive_int(section, "fps", 30),
            timeout_ms=_positive_int(section, "timeout_ms", 5000),
        )
    raise DriverError(f"camera section: kind must be 'realsense' or 'opencv', got {kind!r}")
