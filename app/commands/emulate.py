"""``graspapp emulate wts|maestro|all``: run device emulators on pseudo-terminals."""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from app.cli_io import InputError
from app.signals import set_on_signals
from drivers.emulators.bench_rig import DEFAULT_DIR, start_emulated_hand
from drivers.emulators.maestro_emulator import MaestroEmulator
from drivers.emulators.pty_device import PtyDevice
from drivers.emulators.wts_emulator import PATTERN_NAMES, WtsEmulator, named_pattern
from drivers.hardware.config import SAWYER_ROSBRIDGE_PORT


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "emulate", help="run device emulators: a WTS-FT or the Maestro on a pseudo-terminal, or a whole rig",
        description="Start a byte-exact device emulator on a pty and print its device path; a driver (or "
        "`graspapp devices check`) opens that path as it would the real port. Runs until Ctrl-C. "
        "`all` starts three fingertips and the hand's Maestro at the paths of tasks/hardware/emulated.yaml, "
        "and the Sawyer with the hand's IMU behind a rosbridge emulator on 127.0.0.1:9090, so that "
        "`graspapp run tasks/emulated_rig.yaml` runs the whole task on the hardware backend without devices.",
    )
    p.add_argument("device", choices=["wts", "maestro", "all"], help="which device to emulate")
    p.add_argument("--rate-hz", type=float,
                   help="WTS: start already streaming at this rate, as a device left running by a previous "
                   "session (the driver must stop it first)")
    p.add_argument("--pattern", default="idle", metavar="NAME",
                   help=f"WTS cell pattern: {', '.join(PATTERN_NAMES)} (default idle)")
    p.add_argument("--finger", default="thumb", choices=["thumb", "index", "ring"],
                   help="WTS: the finger, used in the device tag and the default link name")
    p.add_argument("--link", type=Path, help="also make this symlink to the pty (default under --dir)")
    p.add_argument("--dir", type=Path, default=DEFAULT_DIR, help=f"where links go (default {DEFAULT_DIR})")
    p.add_argument("--object-at", type=float, metavar="UNITS",
                   help="all: an object the fingers meet at this Maestro position (e.g. 6000); the "
                   "fingertips feel it as the hand squeezes")
    p.add_argument("--dead-feedback", type=int, action="append", default=[], metavar="JOINT",
                   help="maestro: this AR10 joint's potentiometer reads a constant (repeatable)")
    p.add_argument("--rosbridge-port", type=int, default=SAWYER_ROSBRIDGE_PORT, metavar="PORT",
                   help=f"all: the emulated Sawyer's rosbridge port on 127.0.0.1 (default {SAWYER_ROSBRIDGE_PORT}, "
                   "as tasks/hardware/emulated.yaml; 0: any free port, printed)")
    p.add_argument("--no-sawyer", action="store_true", help="all: the fingertips and the hand only")
    p.add_argument("--seed", type=int, default=0, help="seed of the emulated noise and calibration")
    p.add_argument("--duration-s", type=float, help="stop after this many seconds instead of at Ctrl-C")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        pattern = named_pattern(args.pattern)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if args.rate_hz is not None and not 0 < args.rate_hz <= 400:
        raise InputError(f"--rate-hz {args.rate_hz} is outside (0, 400]")
    if not 0 <= args.rosbridge_port <= 65535:
        raise InputError(f"--rosbridge-port {args.rosbridge_port} is outside 0..65535")
    devices: list[PtyDevice] = []
    stops: list[Callable[[], None]] = []
    try:
        if args.device == "all":
            hand = start_emulated_hand(args.dir, pattern=pattern, object_at=args.object_at,
                                       streaming_rate_hz=args.rate_hz, seed=args.seed)
            devices = [*hand.fingertips.values(), hand.maestro]
            for finger, em in hand.fingertips.items():
                print(f"WTS-FT {finger}: {em.device_path} -> {em.path}")
            print(f"Maestro: {hand.maestro.device_path} -> {hand.maestro.path}")
            print(f"calibration: {hand.calibration_file}")
            if not args.no_sawyer:
                failure = _start_sawyer(args.rosbridge_port, stops)
                if failure:
                    raise InputError(failure)
        elif args.device == "wts":
            em = WtsEmulator(pattern=pattern, streaming_rate_hz=args.rate_hz, tag=args.finger, seed=args.seed,
                             link=args.link or args.dir / f"wts_{args.finger}")
            devices = [em]
            print(f"WTS-FT {args.finger}: {em.device_path} -> {em.path}")
        else:
            maestro = MaestroEmulator(dead_feedback=args.dead_feedback, seed=args.seed,
                                      link=args.link or args.dir / "maestro")
            devices = [maestro]
            print(f"Maestro: {maestro.device_path} -> {maestro.path}")
        sys.stdout.flush()
        # Ctrl-C and `kill` end the wait, and the ptys and links are closed below (as `graspapp serve`).
        ended = threading.Event()
        with set_on_signals(ended):
            print("running; Ctrl-C stops", file=sys.stderr)
            ended.wait(args.duration_s)
    except KeyboardInterrupt:  # Ctrl-C while the emulators were still starting
        pass
    except BrokenPipeError:
        raise  # stdout's reader left: the CLI's own handling, not a path's fault
    except OSError as exc:  # a device link or the calibration file could not be written
        where = exc.filename if exc.filename is not None else (args.link or args.dir)
        raise InputError(f"cannot write {where} (--dir / --link): {exc.strerror or exc}") from None
    finally:
        for stop in stops:
            stop()
        for device in devices:
            device.close()
    return 0


def _start_sawyer(port: int, stops: list[Callable[[], None]]) -> str | None:
    """Start the Sawyer's rosbridge emulator (its IMU following the arm) and print where it listens;
    the reason it could not, or None."""
    try:
        from drivers.emulators.rosbridge_server import RosbridgeEmulator
    except ImportError as exc:
        return (f"the Sawyer's rosbridge emulator needs the websockets package ({exc}): "
                "pip install -e '.[emulate]', or run with --no-sawyer")
    try:
        ros = RosbridgeEmulator(imu_follows_arm=True, max_lifetime_s=None, port=port).start()
    except OSError as exc:
        return (f"the Sawyer's rosbridge port 127.0.0.1:{port}: {exc.strerror or exc} "
                "(another emulator running? try --rosbridge-port 0)")
    stops.append(ros.stop)
    print(f"Sawyer + IMU (rosbridge): ws://127.0.0.1:{ros.port} (/robot/joint_states, joint commands, {ros.imu_topic})")
    return None
