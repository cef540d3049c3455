"""Benchmark of the perturbation sweep: wall time and trials/s with 1 and 2 workers.

    python bench/bench_perturbation.py            # the full sweep (heavy: run it rarely)
    python bench/bench_perturbation.py --quick    # 2 objects, 2 reps, 1 oscillation per axis

Throughput counts the trials the results rest on (a mass's repetitions after
its verdict settled are not counted). Ctrl-C stops the sweep and still
prints the throughput so far and runs the baseline.

The full sweep is the study's: 5 objects × 2 fingertips, 10 reps, 10 g
resolution (coarse-to-fine search), each object grasped with the pre-grasp
of its known shape class (``--camera-pre-grasp`` to let vision choose). It runs once with 2 workers and once
with 1 (or, with ``--baseline-trials N``, the 1-worker baseline runs only
the first N trials of the same sweep, to save time); it prints both
throughputs, their ratio, and checks the two runs agree trial by trial.
Goal: the whole sweep within 20 minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.experiments.perturbation import (  # noqa: E402
    STUDY_OBJECTS,
    PerturbationConfig,
    run_perturbation,
    run_trial,
    task_file_for,
)
from app.experiments.trials import TrialExecutor  # noqa: E402
from drivers.fingertips.registry import study_fingertips  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
GOAL_S = 20 * 60


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - t0


def machine_parallelism(n: int = 10_000_000) -> float:
    """How many cores this run really gets: the throughput of a pure-Python loop in 2 processes
    against 1 (≈ 2 on an idle 2-core machine, ≈ 1 when other work holds a core)."""
    import multiprocessing

    one = _spin(n)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [1000, 1000])  # start-up outside the measurement
        t0 = time.perf_counter()
        pool.map(_spin, [n, n])
        two = time.perf_counter() - t0
    return 2 * one / two


def sweep(config: PerturbationConfig, workers: int):
    t0 = time.perf_counter()
    result = run_perturbation(PerturbationConfig(**{**config.__dict__, "workers": workers}), progress=True)
    return result, time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a small sweep (seconds to a few minutes)")
    parser.add_argument("--baseline-trials", type=int, default=None,
                        help="run the 1-worker baseline on only this many of the sweep's trials")
    parser.add_argument("--out", type=Path, help="also write the 2-worker sweep's results here (CSV, table, figure)")
    parser.add_argument("--camera-pre-grasp", action="store_true",
                        help="let the camera choose the pre-grasp (default: the object's known shape class)")
    args = parser.parse_args()
    if args.quick:
        objects, reps, oscillations, step, coarse = ("tea_cup", "can"), 2, 1, 40.0, 8
    else:
        objects, reps, oscillations, step, coarse = STUDY_OBJECTS, 10, None, 10.0, 16
    config = PerturbationConfig(
        tasks=[REPO / task_file_for(o) for o in objects], fingertips=study_fingertips(), reps=reps,
        step_g=step, coarse_steps=coarse, oscillations=oscillations, max_g=1500.0,
        known_pre_grasp=not args.camera_pre_grasp)

    cores = machine_parallelism()
    print(f"machine: 2 processes get {cores:.2f}x the throughput of 1 (the best 2 workers can do here)")
    two, wall2 = sweep(config, 2)
    n2 = len(two.records)
    print(f"2 workers: {n2} trials in {wall2:.1f} s = {n2 / wall2:.2f} trials/s")
    if args.out:
        from app.experiments.perturbation import write_outputs

        write_outputs(args.out, two, {"bench": "full" if not args.quick else "quick", "reps": reps, "step_g": step,
                                      "coarse_steps": coarse, "workers": 2, "wall_s": round(wall2, 1),
                                      "known_pre_grasp": not args.camera_pre_grasp})
        print(f"results written to {args.out}")
    if args.baseline_trials:
        # The same trials, serially: re-run the first N records' trials in this process.
        from app.experiments.perturbation import _prepare, _trials_for

        combos, overrides_of, _ = _prepare(config)
        by_combo = {(c.object, c.fingertip): c for c in combos}
        # an even sample of the sweep (its trials differ: drops end early, holds shake to the end)
        ordered = sorted(two.records, key=lambda r: r.key)
        stride = max(1, len(ordered) // args.baseline_trials)
        wanted = ordered[::stride][: args.baseline_trials]
        trials = []
        for r in wanted:
            combo = by_combo[(r.object, r.fingertip)]
            trials += [t for t in _trials_for(config, combo, r.level, overrides_of[combo.task_path])
                       if t.rep == r.rep]
        t0 = time.perf_counter()
        with TrialExecutor(run_trial, 1) as pool:
            pool.submit(trials)
            ones = [pool.next_done() for _ in trials]
        wall1 = time.perf_counter() - t0
        n1 = len(ones)
        same = all(a.outcome == b.outcome and a.max_slip_mm == b.max_slip_mm for a, b in zip(ones, wanted,
                                                                                               strict=True))
    else:
        one, wall1 = sweep(config, 1)
        n1 = len(one.records)
        key = lambda r: (r.key, r.seed, r.outcome, r.max_slip_mm)  # noqa: E731
        same = sorted(map(key, one.records)) == sorted(map(key, two.records))
    print(f"1 worker:  {n1} trials in {wall1:.1f} s = {n1 / wall1:.2f} trials/s")
    speedup = (n2 / wall2) / (n1 / wall1)
    print(f"ratio 2 workers / 1 worker: {speedup:.2f}x trials/s ({speedup / cores:.2f} of the machine's "
          f"{cores:.2f}x); results identical: {'yes' if same else 'NO'}")
    if two.partial:
        print(f"the sweep was stopped (Ctrl-C) after {wall2 / 60:.1f} min: throughput only, no sweep time")
    elif not args.quick:
        verdict = "within" if wall2 <= GOAL_S else "OVER"
        print(f"full sweep with 2 workers: {wall2 / 60:.1f} min ({verdict} the 20 min goal, "
              f"{wall2 / GOAL_S:.2f}x of it)")
    for combo, found in two.results():
        print(f"  {combo.object:<13} {combo.fingertip:<10} {found.describe()}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
