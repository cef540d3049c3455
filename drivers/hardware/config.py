"""The ``hardware:`` section of a task file, typed: where each device is, and its settings.

Every section is optional here so that a partial file (only the hand, say)
can be checked with ``graspapp devices check``; the hardware rig says which
sections a run needs. Each default is set here once (the drivers' own
constructors default to the same constants), and the rig reads these typed
objects as they are, never the raw file.
"""

from __future__ import annotations

from typing import Annotated, Literal, Self

from pydantic import AfterValidator, Field, model_validator

from drivers.model import Strict

WTS_RATE_HZ = 200.0
"""Frames per second asked of each WTS-FT (the device allows up to about 400)."""
WTS_MAX_RATE_HZ = 400.0
"""The WTS-FT's top frame rate (unconfirmed): the emulator streams at it when asked for a 0 ms delay."""
WTS_MODE: Literal["stream", "poll"] = "stream"

AR10_SPEED = 20
"""Maestro speed, 0.25 µs / 10 ms (the published default)."""
AR10_ACCELERATION = 10
AR10_ERROR_POLL_S = 0.2
"""Seconds between *get errors* polls: keeps a Maestro serial timeout from firing
and notices promptly when the Maestro has sent the servos home."""

BIOTAC_SELECTS = {"thumb": 0x01, "index": 0x02, "ring": 0x04}
BIOTAC_BITRATE_KHZ = 4400

SAWYER_ROSBRIDGE_PORT = 9090
"""rosbridge_server's default port: `graspapp emulate all` serves its Sawyer there (tasks/hardware/emulated.yaml)."""
SAWYER_COMMAND_RATE_HZ = 100.0
"""Intera's own move loop re-sends joint commands at 100 Hz."""

Port = Annotated[str, Field(min_length=1, description="a serial device path or pyserial URL")]


class FingerPorts(Strict):
    thumb: Port
    index: Port
    ring: Port


ZENOH_ENDPOINT = r"^(tcp|udp|tls|quic)/(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):[0-9]{1,5}$"
ZENOH_PORT = 7447
"""Zenoh's usual port (``tcp/<host>:7447``)."""
ZENOH_CONNECT_TIMEOUT_S = 10.0
"""Seconds the workstation waits, as the run starts, for ``graspapp serve`` to announce a served device."""


Transport = Annotated[Literal["local", "zenoh"], Field(description=(
    "local: the device's port is on this computer; zenoh: `graspapp serve` on the computer it is plugged "
    "into serves it at endpoints"))]


def _port_in_range(endpoint: str) -> str:
    """An endpoint whose port can be listened on (the pattern allows any five digits)."""
    port = int(endpoint.rsplit(":", 1)[1])
    if not 1 <= port <= 65535:
        raise ValueError(f"{endpoint}: the port {port} is outside 1..65535")
    return endpoint


Endpoints = Annotated[list[Annotated[str, Field(pattern=ZENOH_ENDPOINT), AfterValidator(_port_in_range)]], Field(
    default_factory=list, description=f"Zenoh locators where the serving computer listens, e.g. "
    f"tcp/192.168.1.20:{ZENOH_PORT} (transport: zenoh only)")]


ConnectTimeout = Annotated[float | None, Field(gt=0, le=300, description=(
    f"seconds to wait at the start for `graspapp serve` to announce the device (transport: zenoh only); "
    f"(0, 300], default {ZENOH_CONNECT_TIMEOUT_S:g}"))]


def check_transport(transport: str, endpoints: list[str], connect_timeout_s: float | None = None) -> None:
    """A device served over Zenoh names its endpoints; a local one names none. Where a device's frames
    come from: its own port on this computer (``local``), or a ``graspapp serve`` on the computer it is
    plugged into, reached at ``endpoints`` (that computer listens there; the workstation connects)."""
    if transport == "zenoh" and not endpoints:
        raise ValueError(f"transport: zenoh needs endpoints: [tcp/<serving host>:{ZENOH_PORT}]")
    if transport == "local" and endpoints:
        raise ValueError("endpoints are for transport: zenoh (this device is local)")
    if transport == "local" and connect_timeout_s is not None:
        raise ValueError("connect_timeout_s is for transport: zenoh (this device is local)")


class Servable(Strict):
    """A device that ``graspapp serve`` can serve from the computer it is plugged into. Each such
    section declares ``transport: Transport = "local"``, ``endpoints: Endpoints`` and
    ``connect_timeout_s: ConnectTimeout = None`` after its own keys (so that a misspelt key's list of
    allowed keys starts with the device's own)."""

    @model_validator(mode="after")
    def _transport(self) -> Self:
        check_transport(getattr(self, "transport"), getattr(self, "endpoints"),  # noqa: B009 - declared by each
                        getattr(self, "connect_timeout_s"))  # noqa: B009
        return self

    @property
    def zenoh_connect_timeout_s(self) -> float:
        """How long to wait for the device's server: ``connect_timeout_s``, or the default."""
        given = getattr(self, "connect_timeout_s")  # noqa: B009 - declared by each
        return ZENOH_CONNECT_TIMEOUT_S if given is None else given


class WtsFtHardware(Servable):
    ports: FingerPorts
    rate_hz: Annotated[float, Field(gt=0, le=WTS_MAX_RATE_HZ, description=(
        f"frames per second; positive, at most the WTS-FT's {WTS_MAX_RATE_HZ:g}"))] = WTS_RATE_HZ
    mode: Literal["stream", "poll"] = WTS_MODE
    transport: Transport = "local"
    endpoints: Endpoints
    connect_timeout_s: ConnectTimeout = None


class Ar10Hardware(Servable):
    port: Port
    calibration_file: Annotated[str, Field(min_length=1, description="relative to the working directory")]
    speed: Annotated[int, Field(ge=0, le=16383, description="0.25 µs / 10 ms, 0 = unlimited")] = AR10_SPEED
    acceleration: Annotated[int, Field(ge=0, le=255, description="Maestro acceleration 0..255, 0 = unlimited")] = (
        AR10_ACCELERATION
    )
    error_poll_s: Annotated[float, Field(gt=0, le=5, description=(
        "seconds between error-bit polls; positive, at most 5 (a fault must be seen quickly)"))] = AR10_ERROR_POLL_S
    transport: Transport = "local"
    endpoints: Endpoints
    connect_timeout_s: ConnectTimeout = None


Select = Literal[0x01, 0x02, 0x04]


class BiotacSelects(Strict):
    thumb: Select = BIOTAC_SELECTS["thumb"]  # type: ignore[assignment]
    index: Select = BIOTAC_SELECTS["index"]  # type: ignore[assignment]
    ring: Select = BIOTAC_SELECTS["ring"]  # type: ignore[assignment]

    @model_validator(mode="after")
    def _distinct(self) -> BiotacSelects:
        values = [self.thumb, self.index, self.ring]
        if len(set(values)) != len(values):
            raise ValueError(f"each finger needs its own chip select (got {values})")
        return self


class BiotacHardware(Servable):
    cheetah_library: Annotated[str, Field(min_length=1, description="path to Total Phase's cheetah.so")]
    selects: BiotacSelects = BiotacSelects()
    bitrate_khz: Annotated[int, Field(ge=1, le=8000, description="SPI kHz, 1..8000 (the Cheetah's range)")] = (
        BIOTAC_BITRATE_KHZ
    )
    transport: Transport = "local"
    endpoints: Endpoints
    connect_timeout_s: ConnectTimeout = None


SAWYER_STALE_AFTER_S = 0.5
"""Seconds without a joint state before the Sawyer is at fault (Intera publishes them at 100 Hz)."""
StaleAfter = Annotated[float, Field(gt=0, le=10, description=(
    "seconds without a new message before the device is at fault (the task stops safely); (0, 10]"))]


class SawyerHardware(Strict):
    rosbridge_host: Annotated[str, Field(min_length=1)]
    rosbridge_port: Annotated[int, Field(ge=1, le=65535, description="a TCP port, 1..65535")] = SAWYER_ROSBRIDGE_PORT
    command_rate_hz: Annotated[float, Field(gt=0, le=1000, description=(
        "joint commands per second; positive, at most 1000 (Intera's own loop runs at 100 Hz)"))] = (
        SAWYER_COMMAND_RATE_HZ
    )
    stale_after_s: StaleAfter = SAWYER_STALE_AFTER_S


class ImuHardware(Servable):
    """The hand's IMU, read over ``sawyer``'s rosbridge: by the workstation (``local``), or by
    ``graspapp serve`` on the serving computer, which then publishes it on ``/imu`` (``zenoh``)."""

    topic: Annotated[str, Field(min_length=1, description="ROS topic of the hand's IMU (on the rosbridge)")]
    transport: Transport = "local"
    endpoints: Endpoints
    connect_timeout_s: ConnectTimeout = None
    stale_after_s: StaleAfter | None = Field(None, description=(
        "seconds without a new sample before the IMU is at fault; default 0.5 over rosbridge, 1.0 served "
        "(a served sample crosses one more computer)"))


Pixels = Annotated[int, Field(ge=1, le=8192, description="pixels, 1..8192 (larger than any supported camera)")]


class CameraHardware(Servable):
    """A camera; unset optional keys take the camera driver's defaults (640x480 at 30 fps)."""

    kind: Literal["opencv", "realsense"]
    device: Annotated[int, Field(ge=0)] | str = Field(
        0, description="OpenCV index (0 or more) or path; RealSense serial number (0 = first)")
    width: Pixels | None = None
    height: Pixels | None = None
    fps: Annotated[int | None, Field(ge=1, le=1000, description="realsense only; frames per second, 1..1000")] = None
    timeout_ms: Annotated[int | None, Field(ge=1, le=60000, description=(
        "realsense only; ms to wait for a frame, 1..60000 (a minute without frames is a fault)"))] = None
    intrinsics: Annotated[
        tuple[Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)],
              Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)]] | None,
        Field(description="opencv only: fx, fy (> 0), cx, cy (>= 0) in px"),
    ] = None
    hfov_deg: Annotated[float | None, Field(gt=1, lt=179, description="opencv only, when no intrinsics")] = None
    transport: Transport = "local"
    endpoints: Endpoints
    connect_timeout_s: ConnectTimeout = None

    @model_validator(mode="after")
    def _keys_of_its_kind(self) -> CameraHardware:
        # A key of the other kind would be silently ignored by the driver: refuse it here, at its line.
        other = ("fps", "timeout_ms") if self.kind == "opencv" else ("intrinsics", "hfov_deg")
        given = [key for key in other if getattr(self, key) is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: not a setting of a {self.kind} camera")
        return self


class TickHardware(Strict):
    """How the tree's ticks are paced on the robot (``robot.control.tick_hz`` sets their rate)."""

    wake_on_contact: bool = Field(True, description=(
        "tick at once when a fingertip frame changes a finger's contact state (by the task's contact "
        "settings), instead of waiting out the tick period; the schedule restarts from that tick, so "
        "the tick rate and the closing speed stay the same. false: a fixed schedule"))


class HardwareSpec(Strict):
    """Where every device of the rig is connected, and how its ticks are paced."""

    wts_ft: WtsFtHardware | None = None
    ar10: Ar10Hardware | None = None
    biotac: BiotacHardware | None = None
    sawyer: SawyerHardware | None = None
    imu: ImuHardware | None = None
    camera: CameraHardware | None = None
    tick: TickHardware = TickHardware()
