"""Check the simulated world against the study's published results (docs/calibration.md).

    python bench/calibrate_sim.py [touch] [perturb] [--masses 300,500,850] [--seeds 1]

- ``touch``: the product's touch protocol (``graspapp experiment touch``: the
  sponge of ``app/experiments/sponge.py`` pushed onto one fingertip, the
  task's own contact detector watching the frames) at ``TOUCH_SPEEDS_MM_S``;
  prints the sponge's deformation when contact registers (study: BioTac SP
  5 mm, WTS-FT 30 mm).
- ``perturb``: full task runs through graspapp's runner for the can and the
  tea cup at the given masses, both fingertips; prints each outcome (study:
  heaviest held — can 850 g BioTac / 300 g WTS, tea cup 500 g / 400 g).

Nothing here changes a parameter: it measures. Physical parameters live in
tasks/library/sim.yaml and materials.yaml.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.experiments.touch import TouchConfig, run_touch  # noqa: E402
from app.experiments.touch import summarise as touch_summary  # noqa: E402
from app.runner import run_task  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.base import FingertipKind  # noqa: E402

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


def perturb(task: str, kind: FingertipKind, mass_g: float, seed: int) -> tuple[str, float | None]:
    loaded = load_task(REPO / "tasks" / f"{task}.yaml",
                       {"task.fingertip": kind.value, "task.mass_g": mass_g, "task.seed": seed})
    result = run_task(loaded)
    return result.outcome.value, result.max_slip_mm


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", nargs="*", default=["touch", "perturb"], help="touch and/or perturb")
    parser.add_argument("--masses", default="300,400,500,850")
    parser.add_argument("--seeds", default="1")
    parser.add_argument("--tasks", default="can_850g,tea_cup")
    args = parser.parse_args()
    if not set(args.what) <= {"touch", "perturb"}:
        parser.error(f"unknown check(s) {args.what}; choose touch and/or perturb")
    seeds = [int(s) for s in args.seeds.split(",")]
    if "touch" in args.what:
        touch(seeds)
    if "perturb" in args.what:
        masses = [float(m) for m in args.masses.split(",")]
        print("perturbation (outcome, max slip mm) per mass")
        for task in args.tasks.split(","):
            for kind in FingertipKind:
                cells = []
                for mass in masses:
                    outs = [perturb(task, kind, mass, s) for s in seeds]
                    held = sum(o == "held" for o, _ in outs)
                    slips = [s for _, s in outs if s is not None]
                    worst = f"{max(slips):.0f}" if slips else "-"
                    cells.append(f"{mass:.0f} g: {held}/{len(outs)} held (slip ≤ {worst})")
                print(f"  {task:9s} {kind.value:10s} " + "; ".join(cells))
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=2)
    sys.exit(main())
