"""``graspapp calibrate ar10``: fit the AR10's potentiometer feedback to Maestro units."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drivers.base import AR10_JOINT_IDS, HAND_JOINTS
from drivers.hardware import config as hardware_config
from drivers.hardware.ar10_calibration import (
    Ar10Calibration,
    CalibrationError,
    read_calibration,
    run_calibration,
    write_calibration,
)
from drivers.hardware.maestro_link import MaestroLink

EXIT_FAULT = 3
JOINT_NAMES = dict(zip(AR10_JOINT_IDS, HAND_JOINTS, strict=True))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="calibrate the AR10 hand's joint feedback",
                       description="Run the published AR10 calibration: move the joints through targets "
                       "4500, 5000 ... 7500, read the raw feedback when they stop, fit "
                       "target = intercept + slope * raw per joint and write 'joint intercept slope' lines. "
                       "THE HAND MOVES THROUGH ITS WHOLE RANGE: remove any object first. A joint whose fit "
                       "makes no sense (dead potentiometer, reversed wiring) is reported and nothing is "
                       "written (exit 3).")
    which = p.add_subparsers(dest="device", metavar="DEVICE", required=True)
    ar10 = which.add_parser("ar10", help="the AR10 hand on its Maestro",
                            description="Calibrate the six used AR10 joints (or --joints; other joints already "
                            "in --out are kept). THE HAND MOVES THROUGH ITS WHOLE RANGE: remove any object "
                            "first.")
    ar10.add_argument("--port", required=True, help="the Maestro's command port (e.g. /dev/ttyACM0)")
    ar10.add_argument("--out", type=Path, default=Path("calibration/ar10.txt"),
                      help="calibration file to write (default calibration/ar10.txt)")
    ar10.add_argument("--joints", type=int, nargs="+", default=list(AR10_JOINT_IDS), metavar="J",
                      help="AR10 joint ids 0..9 (default: the six used joints)")
    ar10.add_argument("--speed", type=int, default=hardware_config.AR10_SPEED,
                      help="Maestro speed while calibrating (0.25 us / 10 ms, 0 = unlimited)")
    ar10.add_argument("--acceleration", type=int, default=hardware_config.AR10_ACCELERATION,
                      help="Maestro acceleration while calibrating (0..255, 0 = unlimited)")
    ar10.add_argument("--settle-s", type=float, default=0.5,
                      help="seconds to wait after the pulses stop, for the actuators to catch up")
    ar10.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    bad = [j for j in args.joints if not 0 <= j <= 9]
    if bad:
        print(f"graspapp calibrate: joint ids {bad} are outside 0..9", file=sys.stderr)
        return 2
    print("calibrating: the hand moves through its whole range", file=sys.stderr)
    link = MaestroLink(args.port)
    try:
        result = run_calibration(link, joints=args.joints, speed=args.speed,
                                 acceleration=args.acceleration, settle_s=args.settle_s)
    finally:
        link.close()
    print(f"{'joint':>5} {'name':16} {'intercept':>10} {'slope':>8} {'residual':>8} {'raw range':>10}")
    for j in args.joints:
        fit = result.fits[j]
        raw = result.raw[j]
        print(f"{j:>5} {JOINT_NAMES.get(j, '-'):16} {fit.intercept:10.1f} {fit.slope:8.3f} "
              f"{fit.residual:8.1f} {min(raw):>4}..{max(raw):<4}")
    if result.problems:
        for j, problem in sorted(result.problems.items()):
            print(f"graspapp calibrate: joint {j} ({JOINT_NAMES.get(j, '-')}) on {args.port}: {problem}",
                  file=sys.stderr)
        print(f"graspapp calibrate: {args.out} not written; fix the joint(s) and calibrate again",
              file=sys.stderr)
        return EXIT_FAULT
    calibration = result.calibration()
    if args.out.exists():
        # Recalibrating some joints keeps the others' lines.
        try:
            previous = read_calibration(args.out, required=())
        except CalibrationError as exc:
            print(f"graspapp calibrate: replacing unreadable {args.out} ({exc})", file=sys.stderr)
        else:
            calibration = Ar10Calibration({**previous.joints, **calibration.joints})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_calibration(args.out, calibration)
    print(f"wrote {args.out}")
    return 0
