"""The ``graspapp`` command line. Each subcommand lives in ``app/commands/``.

Exit status: 0 success (or object held), 1 the grasp failed, 2 bad input,
3 a safe-stop on a device fault.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys

import app.commands
from app import __version__
from app.yaml_marks import TaskFileError
from drivers.errors import DriverError

EXIT_BAD_INPUT = 2
EXIT_FAULT = 3


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspapp",
        description="Tactile adaptive grasping experiments on an AR10 hand and Sawyer arm "
        "(simulated by default).",
    )
    parser.add_argument("--version", action="version", version=f"graspapp {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(app.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"app.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except TaskFileError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        n = len(exc.problems)
        print(f"{n} error{'s' if n != 1 else ''} in the task file", file=sys.stderr)
        return EXIT_BAD_INPUT
    except DriverError as exc:
        print(f"graspapp: device error: {exc}", file=sys.stderr)
        return EXIT_FAULT
    except KeyboardInterrupt:
        print("graspapp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
