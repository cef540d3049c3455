"""Camera backends with a fake cv2 capture and a fake pyrealsense2 module injected."""

from __future__ import annotations

import math
import sys
from types import SimpleNamespace
from typing import Any

import cv2
import numpy as np
import pydantic
import pytest

from drivers.errors import DeviceFault, DeviceNotFound
from drivers.hardware.cameras import OpenCvCamera, RealSenseCamera, open_camera
from drivers.hardware.config import CameraHardware


def _camera(section: dict[str, Any]) -> CameraHardware:
    """The section as the loader hands it over: validated."""
    return CameraHardware.model_validate(section)


class FakeCapture:
    def __init__(self, frames: list[Any], opened: bool = True) -> None:
        self.frames = list(frames)
        self.opened = opened
        self.released = False
        self.settings: dict[int, float] = {}

    def isOpened(self) -> bool:  # noqa: N802 - cv2's name
        return self.opened

    def read(self) -> tuple[bool, Any]:
        if not self.frames:
            return False, None
        return True, self.frames.pop(0)

    def set(self, prop: int, value: float) -> bool:
        self.settings[prop] = value
        return True

    def release(self) -> None:
        self.released = True


def test_opencv_colour_only_with_estimated_intrinsics() -> None:
    frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    cap = FakeCapture([frame])
    cam = open_camera(_camera({"kind": "opencv", "device": 2}), capture_factory=lambda d: cap)
    assert isinstance(cam, OpenCvCamera)
    img = cam.capture()
    assert np.array_equal(img.color_bgr, frame)
    assert img.depth_m.shape == (480, 640) and img.depth_m.dtype == np.float32
    assert not img.depth_m.any()  # no depth sensor: all "no return"
    fx, fy, cx, cy = img.intrinsics
    assert fx == fy == pytest.approx(320 / math.tan(math.radians(30)))
    assert (cx, cy) == (319.5, 239.5)
    with pytest.raises(DeviceFault, match="camera 2"):
        cam.capture()  # the fake has no more frames: the camera went away
    cam.close()
    assert cap.released


def test_opencv_grey_frames_become_bgr_and_intrinsics_come_from_config() -> None:
    grey = np.full((4, 6), 77, dtype=np.uint8)
    cap = FakeCapture([grey])
    section = {
        "kind": "opencv",
        "device": "/dev/video0",
        "intrinsics": [500, 501, 3, 2],
        "width": 6,
        "height": 4,
    }
    cam = open_camera(_camera(section), capture_factory=lambda d: cap)
    img = cam.capture()
    assert img.color_bgr.shape == (4, 6, 3) and np.all(img.color_bgr == 77)
    assert img.intrinsics == (500.0, 501.0, 3.0, 2.0)
    assert cap.settings == {cv2.CAP_PROP_FRAME_WIDTH: 6, cv2.CAP_PROP_FRAME_HEIGHT: 4}


def test_opencv_missing_device_is_not_found() -> None:
    with pytest.raises(DeviceNotFound, match="could not be opened"):
        open_camera(_camera({"kind": "opencv", "device": 5}), capture_factory=lambda d: FakeCapture([], opened=False))


@pytest.mark.parametrize(
    ("section", "match"),
    [
        ({"kind": "webcam"}, "kind"),
        ({"type": "opencv"}, "kind"),
        ({"kind": "realsense", "device": 1.5}, "device"),
        ({"kind": "opencv", "devcie": 0}, "devcie"),
        ({"kind": "realsense", "serial": "123"}, "serial"),
        ({"kind": "opencv", "intrinsics": [1, 2]}, "intrinsics"),
        ({"kind": "opencv", "intrinsics": "500"}, "intrinsics"),
        ({"kind": "opencv", "hfov_deg": "wide"}, "hfov_deg"),
        ({"kind": "realsense", "fps": 0}, "fps"),
        ({"kind": "opencv", "timeout_ms": 100}, "timeout_ms: not a setting of a opencv camera"),
    ],
)
def test_bad_sections_are_refused_at_load(section: dict[str, Any], match: str) -> None:
    with pytest.raises(pydantic.ValidationError, match=match):
        CameraHardware.model_validate(section)


# -- a fake pyrealsense2 --------------------------------------------------------------------------
class _Frame:
    def __init__(self, data: np.ndarray, intrinsics: Any = None) -> None:
        self.data = data
        self.profile = SimpleNamespace(as_video_stream_profile=lambda: SimpleNamespace(intrinsics=intrinsics))

    def get_data(self) -> np.ndarray:
        return self.data

    def __bool__(self) -> bool:
        return True


class _FrameSet:
    def __init__(self, depth: _Frame | None, color: _Frame | None) -> None:
        self.depth, self.color = depth, color

    def get_depth_frame(self) -> _Frame | None:
        return self.depth

    def get_color_frame(self) -> _Frame | None:
        return self.color


class FakeRs:
    """Just enough of pyrealsense2: a pipeline whose frames only become aligned through rs.align."""

    stream = SimpleNamespace(depth="depth", color="color")
    format = SimpleNamespace(z16="z16", bgr8="bgr8")

    def __init__(self, scale: float = 0.001, start_error: bool = False, frame_error: bool = False) -> None:
        self.scale = scale
        self.enabled: list[tuple] = []
        self.devices: list[str] = []
        self.aligned_to: list[str] = []
        self.stopped = False
        rng = np.random.default_rng(1)
        self.unaligned_counts = rng.integers(0, 4000, (480, 640), dtype=np.uint16)
        self.aligned_counts = rng.integers(0, 4000, (480, 640), dtype=np.uint16)
        self.color = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
        self.intrinsics = SimpleNamespace(fx=615.0, fy=616.0, ppx=321.0, ppy=242.0)
        fake = self

        class config:  # noqa: N801 - pyrealsense2's names
            def enable_stream(self, *args: Any) -> None:
                fake.enabled.append(args)

            def enable_device(self, serial: str) -> None:
                fake.devices.append(serial)

        class pipeline:  # noqa: N801
            def start(self, cfg: Any) -> Any:
                if start_error:
                    raise RuntimeError("No device connected")
                sensor = SimpleNamespace(get_depth_scale=lambda: fake.scale)
                return SimpleNamespace(get_device=lambda: SimpleNamespace(first_depth_sensor=lambda: sensor))

            def wait_for_frames(self, timeout_ms: int = 5000) -> _FrameSet:
                if frame_error:
                    raise RuntimeError("Frame didn't arrive within 5000")
                return _FrameSet(_Frame(fake.unaligned_counts), _Frame(fake.color, fake.intrinsics))

            def stop(self) -> None:
                fake.stopped = True

        class align:  # noqa: N801
            def __init__(self, to: str) -> None:
                fake.aligned_to.append(to)

            def process(self, frames: _FrameSet) -> _FrameSet:
                return _FrameSet(_Frame(fake.aligned_counts), frames.color)

        self.config, self.pipeline, self.align = config, pipeline, align


@pytest.mark.parametrize("scale", [0.001, 0.0001])
def test_realsense_streams_aligned_depth_in_metres(scale: float) -> None:
    rs = FakeRs(scale=scale)
    cam = open_camera(_camera({"kind": "realsense", "device": 123456}), rs_module=rs)  # type: ignore[arg-type]
    assert isinstance(cam, RealSenseCamera)
    assert rs.enabled == [("depth", 640, 480, "z16", 30), ("color", 640, 480, "bgr8", 30)]
    assert rs.devices == ["123456"]
    assert rs.aligned_to == ["color"]
    img = cam.capture()
    assert img.depth_m.dtype == np.float32
    assert np.allclose(img.depth_m, rs.aligned_counts * scale)  # aligned, scaled by the device's own scale
    assert np.array_equal(img.color_bgr, rs.color)
    assert img.intrinsics == (615.0, 616.0, 321.0, 242.0)
    cam.close()
    assert rs.stopped


def test_realsense_device_zero_means_first_found() -> None:
    rs = FakeRs()
    open_camera(_camera({"kind": "realsense", "device": 0}), rs_module=rs).close()  # type: ignore[arg-type]
    assert rs.devices == []


def test_realsense_failures() -> None:
    with pytest.raises(DeviceNotFound, match="could not start"):
        open_camera(_camera({"kind": "realsense"}), rs_module=FakeRs(start_error=True))  # type: ignore[arg-type]
    cam = open_camera(_camera({"kind": "realsense"}), rs_module=FakeRs(frame_error=True))  # type: ignore[arg-type]
    with pytest.raises(DeviceFault, match="no frames"):
        cam.capture()


def test_missing_pyrealsense2_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    with pytest.raises(DeviceNotFound, match=r"pip install graspapp\[realsense\]"):
        open_camera(_camera({"kind": "realsense"}))


def test_real_opencv_on_a_missing_device_is_not_found(tmp_path) -> None:
    missing = str(tmp_path / "video9")
    with pytest.raises(DeviceNotFound, match="video9"):
        open_camera(_camera({"kind": "opencv", "device": missing}))
