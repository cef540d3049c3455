"""The validated shape of a task file's ``hardware:`` section: where each device is.

Every section is optional here so that a partial file (only the hand, say)
can be checked with ``graspapp devices check``; the hardware rig says which
sections a run needs. Defaults come from the drivers, so the rig (which reads
plain data and cannot import this module) falls back to the same values.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from drivers.hardware import defaults as d

Port = Annotated[str, Field(min_length=1, description="a serial device path or pyserial URL")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FingerPorts(_Strict):
    thumb: Port
    index: Port
    ring: Port


class WtsFtHardware(_Strict):
    ports: FingerPorts
    rate_hz: Annotated[float, Field(gt=0, le=d.WTS_MAX_RATE_HZ, description="frames per second")] = (
        d.WTS_RATE_HZ
    )
    mode: Literal["stream", "poll"] = d.WTS_MODE


class Ar10Hardware(_Strict):
    port: Port
    calibration_file: Annotated[str, Field(min_length=1, description="relative to the working directory")]
    speed: Annotated[int, Field(ge=0, le=16383, description="0.25 µs / 10 ms, 0 = unlimited")] = (
        d.AR10_SPEED
    )
    acceleration: Annotated[int, Field(ge=0, le=255)] = d.AR10_ACCELERATION
    error_poll_s: Annotated[float, Field(gt=0, le=5, description="seconds between error-bit polls")] = (
        d.AR10_ERROR_POLL_S
    )


Select = Literal[0x01, 0x02, 0x04]


class BiotacSelects(_Strict):
    thumb: Select = d.BIOTAC_SELECTS["thumb"]  # type: ignore[assignment]
    index: Select = d.BIOTAC_SELECTS["index"]  # type: ignore[assignment]
    ring: Select = d.BIOTAC_SELECTS["ring"]  # type: ignore[assignment]

    @model_validator(mode="after")
    def _distinct(self) -> BiotacSelects:
        values = [self.thumb, self.index, self.ring]
        if len(set(values)) != len(values):
            raise ValueError(f"each finger needs its own chip select (got {values})")
        return self


class BiotacHardware(_Strict):
    cheetah_library: Annotated[str, Field(min_length=1, description="path to Total Phase's cheetah.so")]
    selects: BiotacSelects = BiotacSelects()
    bitrate_khz: Annotated[int, Field(ge=1, le=8000)] = d.BIOTAC_BITRATE_KHZ


class SawyerHardware(_Strict):
    rosbridge_host: Annotated[str, Field(min_length=1)]
    rosbridge_port: Annotated[int, Field(ge=1, le=65535)] = d.SAWYER_ROSBRIDGE_PORT
    command_rate_hz: Annotated[float, Field(gt=0, le=1000)] = d.SAWYER_COMMAND_RATE_HZ


class ImuHardware(_Strict):
    topic: Annotated[str, Field(min_length=1, description="ROS topic of the hand's IMU")]


PositiveInt = Annotated[int, Field(gt=0)]


class CameraHardware(_Strict):
    """A camera; unset optional keys take the camera driver's defaults (640x480 at 30 fps)."""

    kind: Literal["opencv", "realsense"]
    device: int | str = Field(0, description="OpenCV index or path; RealSense serial number (0 = first)")
    width: PositiveInt | None = None
    height: PositiveInt | None = None
    fps: Annotated[PositiveInt | None, Field(description="realsense only")] = None
    timeout_ms: Annotated[PositiveInt | None, Field(description="realsense only")] = None
    intrinsics: Annotated[
        list[float] | None, Field(min_length=4, max_length=4, description="opencv only: fx, fy, cx, cy (px)")
    ] = None
    hfov_deg: Annotated[float | None, Field(gt=1, lt=179, description="opencv only, when no intrinsics")] = None


class HardwareSpec(_Strict):
    """Where every device of the rig is connected."""

    wts_ft: WtsFtHardware | None = None
    ar10: Ar10Hardware | None = None
    biotac: BiotacHardware | None = None
    sawyer: SawyerHardware | None = None
    imu: ImuHardware | None = None
    camera: CameraHardware | None = None
