"""Check the simulated world against the study's published results (docs/calibration.md).

    python bench/calibrate_sim.py [touch] [perturb] [--masses 300,500,850] [--seeds 1] [--workers 2] [--set KEY=VALUE]

- ``touch``: the product's touch protocol (``graspapp experiment touch``: the
  sponge of ``app/experiments/sponge.py`` pushed onto one fingertip, the
  task's own contact detector watching the frames) at ``TOUCH_SPEEDS_MM_S``;
  prints the sponge's deformation when contact registers (study: BioTac SP
  5 mm, WTS-FT 30 mm).
- ``perturb``: the perturbation test's trial (grasp, lift, the study's
  shake; graspapp's runner with ``end_after_phase="shake"``) for the can
  and the tea cup at the given masses and seeds, both fingertips; prints
  per mass how many seeds held and each run's max slip (study: heaviest
  held — can 850 g BioTac / 300 g WTS, tea cup 500 g / 400 g).

Nothing here changes a parameter file: it measures. To fit parameters to the
table instead of trying values by hand, use ``graspapp calibrate sim``
(docs/calibration.md, "graspapp calibrate sim"). ``--set`` tries a value
for one run (a task override such as ``sim.hand.servo_stiffness_nm_per_rad=65``
or ``materials.friction.rubber.foil_plastic.mu=0.45``); the physical
parameters live in tasks/library/sim.yaml and materials.yaml.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.experiments.touch import TouchConfig, run_touch  # noqa: E402
from app.experiments.touch import summarise as touch_summary  # noqa: E402
from app.runner import RunOptions, run_task  # noqa: E402
from app.task_loader import load_task, parse_override  # noqa: E402
from app.yaml_marks import TaskFileError  # noqa: E402
from drivers.fingertips.registry import study_fingertips  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
TOUCH_SPEEDS_MM_S = (10.0, 20.0)
"""Push speeds for the touch check: the BioTac's eq. 2 activation reads less on a slower push."""


def touch(seeds: list[int]) -> None:
    """The product's own touch protocol (``graspapp experiment touch``): one sponge, one answer."""
    result = run_touch(TouchConfig(reps=len(seeds), base_seed=seeds[0], speeds_mm_s=TOUCH_SPEEDS_MM_S),
                       progress=False)
    print(f"touch sensitivity: graspapp experiment touch, {len(seeds)} pushes per speed")
    for row in touch_summary(result)["results"]:
        mean = "none" if row["mean_mm"] is None else f"{row['mean_mm']:.1f}"
        print(f"  {row['fingertip']:10s} {row['speed_mm_s']:4g} mm/s: deformation at contact {mean} mm "
              f"({row['detected']}/{row['pushes']} detected; study {row['published_mm']:g} mm)")


def perturb(task: str, kind: str, mass_g: float, seed: int,
            overrides: dict[str, Any]) -> tuple[str, float | None]:
    """One perturbation trial: (outcome, max slip mm)."""
    loaded = load_task(REPO / "tasks" / f"{task}.yaml",
                       {"task.fingertip": kind, "task.mass_g": mass_g, "task.seed": seed, **overrides})
    result = run_task(loaded, options=RunOptions(end_after_phase="shake"))
    return result.outcome.value, result.max_slip_mm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", nargs="*", default=["touch", "perturb"], help="touch and/or perturb")
    parser.add_argument("--masses", default="300,400,500,850")
    parser.add_argument("--seeds", default="1")
    parser.add_argument("--tasks", default="can_850g,tea_cup")
    parser.add_argument("--workers", type=int, default=1, help="worker processes for the perturb trials")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a task override for every trial (repeatable)")
    args = parser.parse_args()
    if not set(args.what) <= {"touch", "perturb"}:
        parser.error(f"unknown check(s) {args.what}; choose touch and/or perturb")
    seeds = [int(s) for s in args.seeds.split(",")]
    if "touch" in args.what:
        touch(seeds)
    if "perturb" in args.what:
        masses = [float(m) for m in args.masses.split(",")]
        try:  # bad overrides are reported here, with the task loader's message, not from inside a worker
            overrides = dict(parse_override(text) for text in args.set)
            for task in args.tasks.split(","):
                load_task(REPO / "tasks" / f"{task}.yaml", overrides)
        except TaskFileError as exc:
            for problem in exc.problems:
                print(problem, file=sys.stderr)
            return 2
        keys = [(t, k, m, s) for t in args.tasks.split(",") for k in study_fingertips() for m in masses for s in seeds]
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            runs = pool.map(perturb, *zip(*keys, strict=True), [overrides] * len(keys))
            outcomes = dict(zip(keys, runs, strict=True))
        print(f"perturbation trials (held of {len(seeds)} seeds; max slip mm per seed, - when none)")
        for task in args.tasks.split(","):
            for kind in study_fingertips():
                cells = []
                for mass in masses:
                    outs = [outcomes[(task, kind, mass, s)] for s in seeds]
                    held = sum(o == "held" for o, _ in outs)
                    slips = "/".join("-" if s is None else f"{s:.0f}" for _, s in outs)
                    cells.append(f"{mass:.0f} g: {held}/{len(outs)} ({slips})")
                print(f"  {task:9s} {kind:10s} " + "; ".join(cells))
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=2)
    sys.exit(main())
