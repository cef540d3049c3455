"""``graspapp validate FILE…``: check task files, reporting every error at once."""

from __future__ import annotations

import argparse
import sys

from app.task_loader import load_task
from app.yaml_marks import TaskFileError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check task files",
                       description="Validate task files (with their includes); print every error "
                       "as file:line:col: key: message. Exit 2 if any file is invalid.")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    failed = 0
    for name in args.files:
        try:
            loaded = load_task(name)
        except TaskFileError as exc:
            failed += 1
            for problem in exc.problems:
                print(problem, file=sys.stderr)
            continue
        t = loaded.document.task
        print(f"{name}: ok ({t.object}, {t.mass_g:g} g, {t.fingertip}, pre-grasp {t.pre_grasp}, "
              f"backend {t.backend.value})")
    return 2 if failed else 0
