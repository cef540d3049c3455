"""The ``hardware:`` section: the shipped files validate, defaults, bad values named by key and line."""

from __future__ import annotations

from pathlib import Path

import pydantic
import pytest
import yaml

from app.task_loader import load_task
from app.yaml_marks import TaskFileError
from drivers.hardware import config as hw
from drivers.hardware.config import HardwareSpec

ROOT = Path(__file__).resolve().parents[1]
HARDWARE = ROOT / "tasks" / "hardware"


def _section(name: str) -> dict:
    return yaml.safe_load((HARDWARE / name).read_text())["hardware"]


def test_lab_file_names_every_device() -> None:
    spec = HardwareSpec.model_validate(_section("lab.yaml"))
    assert spec.wts_ft is not None and spec.wts_ft.ports.ring.startswith("/dev/")
    assert spec.ar10 is not None and spec.ar10.speed == 20 and spec.ar10.acceleration == 10
    assert spec.biotac is not None and (spec.biotac.selects.thumb, spec.biotac.selects.index,
                                        spec.biotac.selects.ring) == (0x01, 0x02, 0x04)
    assert spec.sawyer is not None and spec.sawyer.rosbridge_port == 9090
    assert spec.imu is not None and spec.camera is not None and spec.camera.kind == "realsense"


def test_emulated_file_points_at_the_emulator_links() -> None:
    spec = HardwareSpec.model_validate(_section("emulated.yaml"))
    assert spec.wts_ft is not None and spec.wts_ft.ports.thumb == "/tmp/graspapp-emu/wts_thumb"
    assert spec.ar10 is not None and spec.ar10.port == "/tmp/graspapp-emu/maestro"
    # The Sawyer and the IMU: `graspapp emulate all`'s rosbridge emulator, at its default port.
    from drivers.hardware.config import SAWYER_ROSBRIDGE_PORT

    assert spec.sawyer is not None and (spec.sawyer.rosbridge_host, spec.sawyer.rosbridge_port) == ("127.0.0.1",
                                                                                                    SAWYER_ROSBRIDGE_PORT)
    assert spec.imu is not None and spec.imu.topic == "/imu" and spec.biotac is None


def test_defaults_are_the_drivers_defaults() -> None:
    spec = HardwareSpec.model_validate({
        "wts_ft": {"ports": {"thumb": "a", "index": "b", "ring": "c"}},
        "ar10": {"port": "/dev/ttyACM0", "calibration_file": "ar10.txt"},
        "sawyer": {"rosbridge_host": "robot"},
        "biotac": {"cheetah_library": "cheetah.so"},
    })
    assert spec.wts_ft.rate_hz == hw.WTS_RATE_HZ and spec.wts_ft.mode == hw.WTS_MODE
    assert spec.ar10.error_poll_s == hw.AR10_ERROR_POLL_S
    assert spec.sawyer.command_rate_hz == hw.SAWYER_COMMAND_RATE_HZ
    assert spec.sawyer.stale_after_s == hw.SAWYER_STALE_AFTER_S
    assert spec.biotac.selects.model_dump() == hw.BIOTAC_SELECTS
    assert spec.biotac.bitrate_khz == hw.BIOTAC_BITRATE_KHZ


@pytest.mark.parametrize(
    ("data", "where"),
    [
        ({"wts_ft": {"ports": {"thumb": "a", "index": "b", "ring": "c"}, "rate_hz": 1000}}, "rate_hz"),
        ({"wts_ft": {"ports": {"thumb": "a", "index": "b", "ring": "c"}, "mode": "burst"}}, "mode"),
        ({"wts_ft": {"ports": {"thumb": "a", "index": "b"}}}, "ring"),
        ({"ar10": {"port": "p", "calibration_file": "c", "sped": 20}}, "sped"),
        ({"ar10": {"port": "p", "calibration_file": "c", "acceleration": 300}}, "acceleration"),
        ({"biotac": {"cheetah_library": "x", "selects": {"thumb": 3}}}, "thumb"),
        ({"biotac": {"cheetah_library": "x", "selects": {"thumb": 1, "index": 1}}}, "own chip select"),
        ({"sawyer": {"rosbridge_host": "h", "rosbridge_port": 70000}}, "rosbridge_port"),
        ({"sawyer": {"rosbridge_host": "h", "stale_after_s": 0}}, "stale_after_s"),
        ({"sawyer": {"rosbridge_host": "h", "stale_after_s": True}}, "a number is needed here, not true"),
        ({"ar10": {"port": "p", "calibration_file": "c", "speed": False}}, "a number is needed here, not false"),
        ({"imu": {"topic": "/imu", "stale_after_s": 11}}, "stale_after_s"),
        ({"ar10": {"port": "p", "calibration_file": "c", "connect_timeout_s": 5}},
         "connect_timeout_s is for transport: zenoh"),
        ({"camera": {"kind": "opencv", "transport": "zenoh", "endpoints": ["tcp/h:7447"], "connect_timeout_s": 0}},
         "connect_timeout_s"),
        ({"imu": {"topic": "/imu", "transport": "zenoh", "endpoints": ["tcp/h:7447"], "connect_timeout_s": 301}},
         "connect_timeout_s"),
        ({"imu": {"topic": "/imu", "transport": "zenoh", "endpoints": ["tcp/h:99999"]}}, "port 99999 is outside"),
        ({"imu": {"topic": "/imu", "transport": "zenoh", "endpoints": ["tcp/h:0"]}}, "port 0 is outside"),
        ({"camera": {"kind": "kinect"}}, "kind"),
        ({"camera": {"kind": "opencv", "intrinsics": [600, 600, 320]}}, "intrinsics"),
        ({"camera": {"kind": "realsense", "fps": 0}}, "fps"),
        ({"camera": {"kind": "opencv", "fps": 30}}, "fps: not a setting of a opencv camera"),
        ({"camera": {"kind": "realsense", "hfov_deg": 70}}, "hfov_deg: not a setting of a realsense camera"),
        ({"gripper": {}}, "gripper"),
    ],
)
def test_bad_values_are_rejected_naming_the_key(data: dict, where: str) -> None:
    with pytest.raises(pydantic.ValidationError, match=where):
        HardwareSpec.model_validate(data)


def _task(tmp_path: Path, hardware_yaml: str) -> Path:
    (tmp_path / "hw.yaml").write_text(hardware_yaml)
    lib = ROOT / "tasks" / "library"
    task = tmp_path / "task.yaml"
    includes = [str(lib / f) for f in ("objects.yaml", "pre_grasps.yaml", "fingertips.yaml", "robot.yaml")]
    includes.append("hw.yaml")
    body = yaml.safe_load((ROOT / "tasks" / "can_850g.yaml").read_text())
    body["include"] = includes
    task.write_text(yaml.safe_dump(body))
    return task


def test_a_task_includes_the_lab_hardware(tmp_path: Path) -> None:
    loaded = load_task(_task(tmp_path, (HARDWARE / "lab.yaml").read_text()))
    assert loaded.document.hardware is not None
    assert loaded.document.hardware.ar10.calibration_file == "calibration/ar10.txt"
    assert loaded.resolved["hardware"]["sawyer"]["rosbridge_host"] == "192.168.1.10"


def test_a_task_without_hardware_still_loads() -> None:
    assert load_task(ROOT / "tasks" / "can_850g.yaml").document.hardware is None


def test_a_misspelt_hardware_key_names_file_line_and_allowed_keys(tmp_path: Path) -> None:
    text = "hardware:\n  ar10:\n    port: /dev/ttyACM0\n    calibration_file: c.txt\n    speeed: 20\n"
    with pytest.raises(TaskFileError) as info:
        load_task(_task(tmp_path, text))
    message = str(info.value)
    assert f"{tmp_path / 'hw.yaml'}:5" in message
    assert "hardware.ar10.speeed" in message
    assert "allowed: port, calibration_file, speed" in message


def test_the_staleness_limits_reach_the_drivers(monkeypatch: pytest.MonkeyPatch) -> None:
    """A slow ROS network can be given more time: the hardware file's limits, not the drivers' own."""
    import types

    from drivers.clock import WallClock
    from drivers.hardware import rig

    made: dict[str, dict] = {}

    def fake(name: str) -> types.SimpleNamespace:
        return types.SimpleNamespace(**{name: lambda *args, **kwargs: made.setdefault(name, kwargs)})

    monkeypatch.setattr(rig, "import_driver", lambda module, what: fake("SawyerArm"))
    monkeypatch.setattr(rig.importlib, "import_module", lambda module: fake("RosImu"))
    spec = HardwareSpec.model_validate({"sawyer": {"rosbridge_host": "robot", "stale_after_s": 2.0},
                                        "imu": {"topic": "/imu", "stale_after_s": 1.5}})
    rig.open_sawyer(spec.sawyer, None, WallClock())
    rig.open_local_imu(spec.imu, spec.sawyer, WallClock())
    assert made["SawyerArm"]["stale_after_s"] == 2.0
    assert made["RosImu"]["stale_after_s"] == 1.5
    made.clear()
    rig.open_local_imu(HardwareSpec.model_validate({"imu": {"topic": "/imu"}}).imu, spec.sawyer, WallClock())
    assert "stale_after_s" not in made["RosImu"]  # unset: the driver's own default


def test_the_zenoh_connect_timeout_reaches_every_served_device(monkeypatch: pytest.MonkeyPatch) -> None:
    """A slow network can be given longer to find `graspapp serve`: each section's own setting, or 10 s."""
    import types

    from drivers.clock import WallClock
    from drivers.hardware import rig

    given: dict[str, float] = {}

    def opener(name: str, at: int):  # noqa: ANN202 - records the timeout, the positional argument at ``at``
        return lambda *args: given.setdefault(name, args[at])

    served = types.SimpleNamespace(open_zenoh_camera=opener("camera", 1), open_zenoh_imu=opener("imu", 3),
                                   open_zenoh_fingertips=opener("fingertips", 3), open_zenoh_hand=opener("hand", 1))
    monkeypatch.setattr(rig, "import_driver", lambda module, what: served)
    zenoh = {"transport": "zenoh", "endpoints": ["tcp/192.168.1.20:7447"]}
    spec = HardwareSpec.model_validate({
        "wts_ft": {"ports": {"thumb": "a", "index": "b", "ring": "c"}, **zenoh, "connect_timeout_s": 30},
        "ar10": {"port": "p", "calibration_file": "c", **zenoh, "connect_timeout_s": 2.5},
        "camera": {"kind": "opencv", **zenoh, "connect_timeout_s": 60},
        "imu": {"topic": "/imu", **zenoh},
    })
    rig.open_camera(spec.camera)
    rig.open_imu(spec.imu, None, WallClock())
    rig.open_fingertips("wts_ft", spec.wts_ft, dict, WallClock())
    rig.open_hand(spec.ar10)
    assert given == {"camera": 60, "imu": hw.ZENOH_CONNECT_TIMEOUT_S, "fingertips": 30, "hand": 2.5}


def test_a_served_fingertip_nobody_serves_fails_after_the_hardware_files_timeout() -> None:
    pytest.importorskip("zenoh")
    import socket

    from drivers.clock import WallClock
    from drivers.errors import DriverError
    from drivers.hardware import rig

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    section = HardwareSpec.model_validate({"wts_ft": {
        "ports": {"thumb": "a", "index": "b", "ring": "c"}, "transport": "zenoh",
        "endpoints": [f"tcp/127.0.0.1:{port}"], "connect_timeout_s": 0.3}}).wts_ft
    with pytest.raises(DriverError, match=r"fingertip thumb: no graspapp serve announces .* within 0\.3 s"):
        rig.open_fingertips("wts_ft", section, dict, WallClock())
