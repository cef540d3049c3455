"""``graspapp runs [DIR]``: list recorded runs with their outcome."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("runs", help="list recorded runs and their outcomes",
                       description="List the run folders under DIR (default runs/), newest last, with task, "
                       "fingertip, mass, seed, backend, outcome, slip and duration. A folder without result.json "
                       "is a run that crashed or was killed; its recording reads back up to its last chunk.")
    p.add_argument("dir", metavar="DIR", nargs="?", default="runs", help="folder holding run folders (default runs)")
    p.set_defaults(func=run)


_STYLE = {"held": "green", "slipped": "yellow", "dropped": "red", "aborted": "bold red", "incomplete": "magenta"}


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from app.recording.reader import list_runs

    root = Path(args.dir)
    if not root.is_dir():
        print(f"graspapp runs: {root}: no such folder", file=sys.stderr)
        return 2
    rows = list_runs(root)
    table = Table(title=f"runs in {root}", title_justify="left")
    for name, justify in [("run", "left"), ("task", "left"), ("fingertip", "left"), ("mass g", "right"),
                          ("seed", "right"), ("backend", "left"), ("outcome", "left"), ("slip mm", "right"),
                          ("sim s", "right"), ("MB", "right")]:
        table.add_column(name, justify=justify)  # type: ignore[arg-type]
    for row in rows:
        outcome = row["outcome"]
        table.add_row(row["run"], row["task"], row["fingertip"], row["mass_g"], row["seed"], row["backend"],
                      f"[{_STYLE.get(outcome, '')}]{outcome}[/]", row["slip_mm"], row["sim_s"], row["mb"])
    Console(width=160).print(table)
    if not rows:
        print(f"no run folders in {root}", file=sys.stderr)
    return 0
