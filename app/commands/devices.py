"""``graspapp devices list|check``: what is plugged in, and whether the configured devices answer."""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pydantic
import serial
from serial.tools import list_ports

from app.cli_io import EXIT_BAD_INPUT, EXIT_FAULT
from app.task_loader import load_task, pydantic_problems
from app.yaml_marks import Problem, TaskFileError, load_marked
from drivers.base import FINGERS, HAND_JOINTS, Fingertip, FingertipFrame
from drivers.clock import WallClock
from drivers.errors import DriverError
from drivers.fingertips.biotac_sp import BIOTAC_SP
from drivers.fingertips.wts_ft import WTS_FT
from drivers.hardware import rig
from drivers.hardware import wts_protocol as wp
from drivers.hardware.ar10_calibration import read_calibration
from drivers.hardware.config import (
    Ar10Hardware,
    BiotacHardware,
    CameraHardware,
    HardwareSpec,
    ImuHardware,
    SawyerHardware,
    WtsFtHardware,
)
from drivers.model import ArmSpec

POLOLU_VID = 0x1FFB
PROBE_TIMEOUT_S = 0.3
FRAME_WAIT_S = 1.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("devices", help="list serial devices, or check the configured ones",
                       description="`list`: the serial ports present, with USB VID:PID and a guess at "
                       "what each is. `check CONFIG`: open every device in CONFIG's hardware: section, "
                       "query it and print one status line per device (exit 3 if any is not right).")
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    lst = actions.add_parser("list", help="list serial ports and guess what they are",
                             description="List serial ports. A Pololu VID (0x1FFB) is a Maestro; other USB "
                             "serial ports are asked the WTS-FT sensor-type command (0x38) unless --no-probe.")
    lst.add_argument("--no-probe", action="store_true", help="do not send the WTS-FT query to any port")
    lst.set_defaults(func=run_list)
    chk = actions.add_parser("check", help="open and query each configured device",
                             description="Open each device of CONFIG's hardware: section (a task file or "
                             "a file like tasks/hardware/lab.yaml), query it and report what is wrong and "
                             "what to do. Nothing moves.")
    chk.add_argument("config", type=Path, metavar="CONFIG", help="a YAML file with a hardware: section")
    chk.set_defaults(func=run_check)


# --- list ----------------------------------------------------------------------


def probe_wts(port: str) -> str | None:
    """The sensor type a WTS-FT on ``port`` reports, or None if it does not answer as one."""
    try:
        link = serial.serial_for_url(port, baudrate=115200, timeout=0.05)
    except (serial.SerialException, OSError, ValueError):
        return None
    try:
        link.write(wp.encode_packet(wp.CMD_SENSOR_TYPE))
        parser = wp.WtsParser()
        deadline = time.monotonic() + PROBE_TIMEOUT_S
        while time.monotonic() < deadline:
            for packet in parser.feed(link.read(link.in_waiting or 1)):
                answered = packet.packet_id == wp.CMD_SENSOR_TYPE and len(packet.payload) >= 2
                if answered and wp.reply_status(packet) == wp.STATUS_SUCCESS:
                    return wp.decode_ascii(packet.payload[2:])
        return None
    except (serial.SerialException, OSError):
        return None
    finally:
        link.close()


def guess(port: Any, probe: Callable[[str], str | None] | None) -> str:
    """What a port from ``serial.tools.list_ports`` probably is."""
    if port.vid == POLOLU_VID:
        # In dual-port mode the first interface is the command port, the second the TTL port.
        which = "command port" if (port.location or "").endswith(".0") or "if00" in port.device else "port"
        return f"Pololu Maestro ({which})"
    if probe is not None and port.vid is not None:
        sensor = probe(port.device)
        if sensor is not None:
            return f"WTS-FT ({sensor})"
    return "unknown"


def run_list(args: argparse.Namespace) -> int:
    ports = sorted(list_ports.comports(), key=lambda p: p.device)
    if not ports:
        print("no serial ports found (is the device plugged in, and is this user in the 'dialout' group?)")
        return 0
    probe = None if args.no_probe else probe_wts
    for port in ports:
        ids = f"{port.vid:04X}:{port.pid:04X}" if port.vid is not None else "----:----"
        print(f"{port.device:24} {ids}  {guess(port, probe):28} {port.description or ''}")
    return 0


# --- check ---------------------------------------------------------------------


@dataclass
class Status:
    """One line of ``devices check``."""

    device: str
    ok: bool
    message: str

    def __str__(self) -> str:
        return f"{'ok  ' if self.ok else 'FAIL'} {self.device:14} {self.message}"


def load_hardware(path: Path) -> HardwareSpec:
    """The validated hardware section of ``path`` (a hardware file, or a whole task
    file whose includes are resolved); raises TaskFileError."""
    marked = load_marked(path)
    data = marked.data if isinstance(marked.data, dict) else {}
    if "task" in data:
        loaded = load_task(path)
        if loaded.document.hardware is None:
            raise TaskFileError([Problem(marked.marks[()], "hardware",
                                         "the task has no hardware: section (include tasks/hardware/lab.yaml)")])
        return loaded.document.hardware
    if not isinstance(data.get("hardware"), dict):
        raise TaskFileError([Problem(marked.marks[()], "hardware", "this file has no hardware: section")])
    try:
        return _HardwareFile.model_validate(data).hardware
    except pydantic.ValidationError as exc:  # reported like a task file's errors, bounds' reasons too
        raise TaskFileError(pydantic_problems(exc, marked, _HardwareFile)) from None


class _HardwareFile(pydantic.BaseModel):
    """What ``load_hardware`` validates of a hardware file: its ``hardware:`` section."""

    hardware: HardwareSpec


def _attempt(device: str, action: Callable[[], str]) -> Status:
    try:
        return Status(device, True, action())
    except (DriverError, OSError, ValueError) as exc:
        return Status(device, False, str(exc))


def first_frames(tip: Fingertip, silent: str) -> list[FingertipFrame]:
    """The first frames a fingertip delivers within FRAME_WAIT_S; DriverError with its fault, or
    ``silent`` when none came."""
    deadline = time.monotonic() + FRAME_WAIT_S
    frames: list[FingertipFrame] = []
    while not frames and time.monotonic() < deadline and tip.fault() is None:
        time.sleep(0.02)
        frames = tip.poll()
    if tip.fault() is not None:
        raise DriverError(tip.fault())
    if not frames:
        raise DriverError(silent)
    return frames


def check_wts(finger: str, section: WtsFtHardware) -> Status:
    def action() -> str:
        tip = rig.open_wts_fingertip(section, finger, WallClock())
        try:
            frames = first_frames(tip, f"{tip.port}: answered the handshake but sent no frames in "
                                       f"{FRAME_WAIT_S} s; try mode: poll")
            info = tip.info
            return (f"{tip.port}: {info.sensor_type}, tag {info.tag!r}, serial {info.system.serial}, "
                    f"frames arriving ({tip.mode} at {tip.rate_hz:g} Hz), max cell {int(frames[-1].values.max())}")
        finally:
            tip.close()

    return _attempt(f"wts_ft.{finger}", action)


def check_ar10(section: Ar10Hardware) -> Status:
    def action() -> str:
        hand = rig.open_ar10(section, calibrated=False)
        try:
            raw = hand.raw_feedback()
            fault = hand.fault()
            if fault is not None:
                raise DriverError(fault)
            message = f"{hand.port}: Maestro answers, feedback raw " + ", ".join(
                f"{n}={r}" for n, r in zip(HAND_JOINTS, raw, strict=True))
        finally:
            hand.close()
        cal = section.calibration_file
        read_calibration(cal)
        return f"{message}; calibration {cal} ok"

    return _attempt("ar10", action)


def check_served_fingertips(kind: str, endpoints: list[str], connect_timeout_s: float) -> list[Status]:
    """Fingertips served over Zenoh (``transport: zenoh``): announced, and frames arriving."""
    from drivers.zenoh.fingertip import open_zenoh_fingertips

    try:
        tips = open_zenoh_fingertips(kind, endpoints, WallClock(), connect_timeout_s)
    except DriverError as exc:
        return [Status(f"{kind}.{f}", False, str(exc)) for f in FINGERS]

    def action(finger: str) -> str:
        tip = tips[finger]
        frames = first_frames(tip, f"served at {', '.join(endpoints)} but no frames arrived in {FRAME_WAIT_S} s")
        return (f"served by {', '.join(tip.hosts)} at {', '.join(endpoints)}: frames arriving, "
                f"max count {int(frames[-1].values.max())}")

    try:
        return [_attempt(f"{kind}.{f}", lambda f=f: action(f)) for f in FINGERS]
    finally:
        for tip in tips.values():
            tip.close()


def check_served_hand(endpoints: list[str], connect_timeout_s: float) -> Status:
    """The hand served over Zenoh: announced, and its positions read through the server."""
    from drivers.zenoh.hand import open_zenoh_hand

    def action() -> str:
        hand = open_zenoh_hand(endpoints, connect_timeout_s)
        try:
            positions = hand.positions()
            return f"served at {', '.join(endpoints)}: positions " + ", ".join(
                f"{n}={p:.0f}" for n, p in zip(HAND_JOINTS, positions, strict=True))
        finally:
            hand.close()

    return _attempt("ar10", action)


def run_check(args: argparse.Namespace) -> int:
    try:
        spec = load_hardware(args.config)
    except TaskFileError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT
    statuses: list[Status] = []
    clock = WallClock()
    if spec.wts_ft is not None and spec.wts_ft.transport == "zenoh":
        statuses += check_served_fingertips(WTS_FT.name, spec.wts_ft.endpoints,
                                            spec.wts_ft.zenoh_connect_timeout_s)
    elif spec.wts_ft is not None:
        statuses += [check_wts(f, spec.wts_ft) for f in FINGERS]
    if spec.ar10 is not None and spec.ar10.transport == "zenoh":
        statuses.append(check_served_hand(spec.ar10.endpoints, spec.ar10.zenoh_connect_timeout_s))
    elif spec.ar10 is not None:
        statuses.append(check_ar10(spec.ar10))
    if (biotac := spec.biotac) is not None and biotac.transport == "zenoh":
        statuses += check_served_fingertips(BIOTAC_SP.name, biotac.endpoints, biotac.zenoh_connect_timeout_s)
    elif biotac is not None:
        statuses.append(_attempt("biotac", lambda: _check_biotac(biotac, clock)))
    if (sawyer := spec.sawyer) is not None:
        statuses.append(_attempt("sawyer", lambda: _check_sawyer(sawyer, arm_section(args.config), clock)))
    if (camera := spec.camera) is not None:
        statuses.append(_attempt("camera", lambda: _check_camera(camera)))
    if (imu := spec.imu) is not None:
        statuses.append(_attempt("imu", lambda: _check_imu(imu, spec.sawyer, clock)))
    if not statuses:
        print(f"{args.config}: the hardware: section configures no device")
        return EXIT_BAD_INPUT
    for status in statuses:
        print(status)
    return 0 if all(s.ok for s in statuses) else EXIT_FAULT


def _check_biotac(section: BiotacHardware, clock: WallClock) -> str:
    tips = rig.open_biotacs(section, clock)
    try:
        time.sleep(0.2)
        counts = {f: len(t.poll()) for f, t in tips.items()}
        faults = [t.fault() for t in tips.values() if t.fault() is not None]
        if faults:
            raise DriverError("; ".join(str(f) for f in faults))
        return "frames in 0.2 s: " + ", ".join(f"{f} {n}" for f, n in counts.items())
    finally:
        for tip in tips.values():
            with contextlib.suppress(Exception):
                tip.close()


LIBRARY_ROBOT = Path(__file__).resolve().parents[2] / "tasks" / "library" / "robot.yaml"


def arm_section(config: Path) -> ArmSpec:
    """The ``robot.arm`` limits and speeds the Sawyer driver needs: the task's own if
    CONFIG is a task file, else the shipped library's."""
    data = load_marked(config).data
    if isinstance(data, dict) and "task" in data:
        return load_task(config).document.robot.arm
    try:
        return ArmSpec.model_validate(load_marked(LIBRARY_ROBOT).data["robot"]["arm"])
    except (KeyError, TypeError, TaskFileError, pydantic.ValidationError) as exc:
        raise DriverError(f"cannot read the Sawyer limits from {LIBRARY_ROBOT} ({exc}); "
                          "check a task file that includes library/robot.yaml instead") from exc


def _check_sawyer(section: SawyerHardware, arm_spec: ArmSpec, clock: WallClock) -> str:
    arm = rig.open_sawyer(section, arm_spec, clock)
    try:
        q = arm.joint_positions()
        if arm.fault() is not None:
            raise DriverError(str(arm.fault()))
        return "joints (rad) " + " ".join(f"{v:.3f}" for v in q)
    finally:
        arm.close()


def _check_camera(section: CameraHardware) -> str:
    camera = rig.open_camera(section)
    try:
        image = camera.capture()
        return f"{section.kind} image {image.color_bgr.shape[1]}x{image.color_bgr.shape[0]}" + _served_by(camera)
    finally:
        camera.close()


def _check_imu(section: ImuHardware, sawyer: SawyerHardware | None, clock: WallClock) -> str:
    imu = rig.open_imu(section, sawyer, clock)
    if imu is None:
        raise DriverError("the IMU driver is not in this build")
    try:
        sample = imu.read()
        return f"yaw {sample.yaw_rad:.3f} rad, pitch {sample.pitch_rad:.3f} rad" + _served_by(imu)
    finally:
        imu.close()


def _served_by(device: object) -> str:
    """``, served by HOST`` for a device served over Zenoh (its driver knows its hosts), else nothing."""
    hosts = getattr(device, "hosts", None)
    return f", served by {', '.join(hosts)}" if hosts else ""
