"""Instructions per tick outside MuJoCo of a short trial, counted by valgrind's callgrind.

    python bench/count_trial_instructions.py [--checkout DIR ...] [--task tasks/can_850g.yaml]
        [--fingertip biotac_sp|wts_ft] [--end-after lift]

For each checkout (default: this one; each run with its own ``.venv/bin/python``
when it has one), callgrind counts two processes of the same script:

- *setup*: load the task and open the simulated rig (build the world), then stop;
- *run*: the same, then one unrecorded run of the task, ended after ``--end-after``.

``run − setup`` is the run's cost; the inclusive cost of ``mj_step`` in each
(also ``run − setup``) is the physics; the rest, divided by the run's ticks, is
the non-physics cost of a tick (tree, runner, rig, sensor models, the per-tick
record). Counts do not depend on the machine's load, unlike times. With two or
more checkouts the last line gives each one's rest per tick against the first's.

OpenBLAS runs with one thread: its idle worker threads spin and would be counted.
``--end-after ''`` counts the whole task (about six times as long: ten minutes or more).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve()
REPO = HERE.parent.parent
_MJ_STEP = "mj_step"


@dataclass(frozen=True)
class Count:
    total: int
    mj_step: int
    ticks: int


def _child(mode: str, task: str, fingertip: str | None, end_after: str) -> None:
    """The counted process: run from the checkout being measured (its modules on sys.path)."""
    sys.path.insert(0, os.getcwd())
    from app.runner import RunOptions, rig_spec, run_task
    from app.task_loader import load_task
    from drivers.registry import open_rig

    loaded = load_task(task, {"task.fingertip": fingertip} if fingertip else None)
    rig = open_rig(rig_spec(loaded))
    try:
        if mode == "run":
            result = run_task(loaded, rig=rig, options=RunOptions(end_after_phase=end_after or None))
            slip = result.max_slip_mm if result.max_slip_mm is not None else float("nan")
            print(f"ticks={result.ticks} outcome={result.outcome.value} slip={slip:.4f}")
    finally:
        rig.close()


def _python_of(checkout: Path) -> str:
    venv = checkout / ".venv" / "bin" / "python"
    return str(venv) if venv.exists() else sys.executable


def _inclusive(out_file: Path, function: str) -> int:
    """The inclusive instruction count of ``function`` (all its calls) in a callgrind output."""
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out_file)],
                          check=True, capture_output=True, text=True).stdout
    pattern = re.compile(r"^\s*([\d,]+)\s.*[\s:]" + re.escape(function) + r"(\s|$|\[)")
    counts = [int(m.group(1).replace(",", "")) for line in text.splitlines() if (m := pattern.match(line))]
    return max(counts, default=0)


def _total(out_file: Path) -> int:
    for line in out_file.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise RuntimeError(f"{out_file}: no 'summary:' line (callgrind did not finish?)")


def _count_one(checkout: Path, mode: str, args: argparse.Namespace, work: Path) -> tuple[Count, str]:
    out = work / f"{checkout.name}.{mode}.callgrind"
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", _python_of(checkout), str(HERE),
           "--child", mode, "--task", args.task, "--end-after", args.end_after]
    if args.fingertip:
        cmd += ["--fingertip", args.fingertip]
    # A fixed hash seed: set and dict orders, and so a few hundred thousand instructions, vary with it.
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONHASHSEED="0")
    proc = subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{checkout} ({mode}): valgrind exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    line = next((x for x in proc.stdout.splitlines() if x.startswith("ticks=")), "")
    ticks = int(line.split()[0].split("=")[1]) if line else 0
    return Count(_total(out), _inclusive(out, _MJ_STEP), ticks), line


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkout", action="append", type=Path,
                        help="a checkout to measure (repeatable; default: this one)")
    parser.add_argument("--task", default="tasks/can_850g.yaml", help="relative to each checkout")
    parser.add_argument("--fingertip", default=None)
    parser.add_argument("--end-after", default="lift", help="end the run after this phase ('': the whole task)")
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep callgrind's output files in this directory (for callgrind_annotate)")
    parser.add_argument("--child", choices=("setup", "run"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(args.child, args.task, args.fingertip, args.end_after)
        return 0
    checkouts = [c.resolve() for c in (args.checkout or [REPO])]
    for checkout in checkouts:
        if not (checkout / args.task).exists():
            parser.error(f"--checkout {checkout}: no task file {args.task} there")
    per_tick: list[float] = []
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="count_trial_") as tmp:
        work = args.keep if args.keep is not None else Path(tmp)
        for checkout in checkouts:
            setup, _ = _count_one(checkout, "setup", args, work)
            run, outcome = _count_one(checkout, "run", args, work)
            if run.ticks == 0:
                raise RuntimeError(f"{checkout}: the run printed no tick count")
            total, physics = run.total - setup.total, run.mj_step - setup.mj_step
            rest = total - physics
            per_tick.append(rest / run.ticks)
            print(f"{checkout}: {outcome}")
            print(f"  the run {total / 1e6:,.1f} M, inside mj_step {physics / 1e6:,.1f} M, "
                  f"the rest {rest / 1e6:,.1f} M = {rest / run.ticks / 1e3:,.0f} k per tick")
    if len(per_tick) > 1:
        ratios = ", ".join(f"{c.name} {p / per_tick[0]:.3f}" for c, p in zip(checkouts[1:], per_tick[1:], strict=True))
        print(f"rest per tick against {checkouts[0].name}: {ratios}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
