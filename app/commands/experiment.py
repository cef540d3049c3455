"""``graspapp experiment perturbation|curve|touch|slip``: the study's evaluation protocols.

Each writes ``trials.csv``, ``summary.md``, ``summary.json`` and PNG figures
into ``--out`` (default ``results/<experiment>-<UTC time>/``). Ctrl-C (or SIGTERM
while trials run) stops the run and still writes what was measured, marked
partial (exit 130).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from app.cli_io import EXIT_INTERRUPTED, InputError, make_output_dir
from app.experiments import report
from app.experiments.executor import add_executor_options, executor_of
from app.task_loader import shipped_file
from drivers.fingertips.registry import fingertip_names, study_fingertips


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="run one of the study's evaluation protocols",
                       description="Run an evaluation protocol of the study (perturbation, touch sensitivity, "
                       "slip resistance) and write a trials CSV, a summary table, figures and summary.json.")
    protocols = p.add_subparsers(dest="protocol", metavar="PROTOCOL", required=True)

    pert = protocols.add_parser(
        "perturbation", help="heaviest mass held while shaken, per object and fingertip",
        description="For each object and fingertip, find the heaviest mass lifted and held without slipping "
        "while shaken. Each mass is tried --reps times with seeded placement; it fails when the object is "
        "not held in at least half of them. Simulation: coarse-to-fine search with a monotonicity check; "
        "hardware: 10 g steps, the operator adds the weight when prompted.")
    _study_task_options(pert)
    pert.add_argument("--reps", type=int, default=10, help="repetitions per mass (default 10)")
    pert.add_argument("--step-g", type=float, default=10.0, help="mass resolution in g (default 10)")
    pert.add_argument("--max-g", type=float, default=1500.0,
                      help="heaviest mass tried, g (default 1500); never more than the object filled to "
                           "capacity (its `filling` in objects.yaml)")
    pert.add_argument("--coarse-steps", type=int, default=16,
                      help="resolution steps per coarse step of the search (default 16)")
    pert.add_argument("--linear", action="store_true", help="test every step from empty (the study's way, slow)")
    pert.add_argument("--shake-scale", type=float, default=1.0,
                      help="multiply the shake's amplitude and speeds (default 1)")
    pert.add_argument("--oscillations", type=int, help="oscillations per axis instead of the task's")
    pert.add_argument("--all-reps", action="store_true",
                      help="run every repetition even once a mass's verdict is settled (same verdicts, slower)")
    pert.add_argument("--known-pre-grasp", action="store_true",
                      help="with pre_grasp: auto, use the object's known shape class instead of the camera")
    pert.add_argument("--full-task", action="store_true",
                      help="run the whole task (carry, release, home), not just grasp, lift and shake")
    _common(pert)
    pert.set_defaults(func=perturbation)

    curve = protocols.add_parser(
        "curve", help="held fraction against mass, with a logistic fit, per object and fingertip",
        description="For each object and fingertip, grasp, lift and shake every mass of a grid with every seed, "
        "and fit a logistic to the held counts: its 50 %% point (the limit) and its 90-10 %% width (how sharp the "
        "limit is). Grasps that never registered are counted apart from slips and drops.")
    _study_task_options(curve)
    curve.add_argument("--masses-g", type=float, nargs="+", metavar="G",
                       help="the masses to try for every object (default: --points masses from empty to full)")
    curve.add_argument("--points", type=int, default=6, help="masses in the default grid (default 6)")
    curve.add_argument("--max-g", type=float, default=1500.0,
                       help="top of the default grid when the object has no capacity, and its cap (default 1500)")
    curve.add_argument("--reps", type=int, default=10, help="seeds per mass (default 10)")
    _common(curve)
    curve.set_defaults(func=curve_cmd)

    touch = protocols.add_parser(
        "touch", help="sponge deformation at which a fingertip first detects contact",
        description="Push a compliant sponge against one fingertip until the contact detector (the tree's own) "
        "registers contact; report the sponge's deformation at first detection (mm), mean and spread.")
    touch.add_argument("--task", help="task file whose fingertip profiles are used (default tasks/tea_cup.yaml, "
                       "this folder's or graspapp's own)")
    touch.add_argument("--reps", type=int, default=10, help="pushes per fingertip (default 10)")
    touch.add_argument("--speed-mm-s", type=float, nargs="+", default=[20.0],
                       help="push speed(s), mm/s (default 20: a push by hand)")
    touch.add_argument("--modulus-kpa", type=float, default=None,
                       help="sponge Young's modulus, kPa (default 10: a soft kitchen sponge)")
    _common(touch)
    touch.set_defaults(func=touch_cmd)

    slip = protocols.add_parser(
        "slip", help="slip distance against pull force, water bottle",
        description="Grasp the water bottle, then pull it out of the grasp with a rising force applied to the "
        "object; record slip distance against force and fit a 2nd-degree polynomial per fingertip.")
    slip.add_argument("--task", help=(
        "task file (default tasks/water_bottle.yaml, this folder's or graspapp's own); a task with no steps "
        "of its own runs the slip_pull protocol, one with its own steps must hold the object with a wait "
        "right after its lift"))
    slip.add_argument("--forces", type=float, nargs="+", metavar="N",
                      help="force staircase in N (default 0 0.5 1 ... 10)")
    slip.add_argument("--reps", type=int, default=5, help="pulls per fingertip (default 5)")
    slip.add_argument("--hold-s", type=float, default=0.5, help="time at each force level, s (default 0.5)")
    _common(slip)
    slip.set_defaults(func=slip_cmd)


def _study_task_options(p: argparse.ArgumentParser) -> None:
    """TASK files or --objects: the objects a protocol runs on (``_study_tasks``)."""
    p.add_argument("tasks", nargs="*", metavar="TASK",
                   help="task files (default: tasks/<object>.yaml, this folder's or graspapp's own)")
    p.add_argument("--objects", nargs="+", metavar="OBJECT",
                   help="study objects (default: plastic_cup tea_cup can water_bottle cube_box)")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fingertips", nargs="+", choices=fingertip_names(), default=list(study_fingertips()),
                   help="fingertip types (default both)")
    add_executor_options(p)
    p.add_argument("--seed", type=int, default=0, help="base seed of every trial's seed (default 0)")
    p.add_argument("--out", type=Path, help="output directory (default results/<experiment>-<UTC time>/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _finish(out_dir: Path, markdown: str, partial: bool) -> int:
    print(markdown)
    if partial:
        print(f"interrupted: partial results written to {out_dir}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"results written to {out_dir}", file=sys.stderr)
    return 0


def _run_and_write(experiment: str, run: Any, config: Any, write: Any, args: argparse.Namespace,
                   **settings: Any) -> int:
    """Run a protocol, write its files into --out and print its summary (exit 2 on a bad configuration)."""
    # Made before the trials run: a sweep of hours must not end on a folder it cannot write.
    out_dir = make_output_dir(args.out or report.default_out_dir(experiment), "--out")
    try:
        result = run(config, progress=not args.quiet)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    write(out_dir, result, _settings(args, **settings))
    return _finish(out_dir, (out_dir / "summary.md").read_text(), result.partial)


def _settings(args: argparse.Namespace, **extra: Any) -> dict[str, Any]:
    skip = {"func", "protocol", "command", "verbose", "quiet", "out"}
    out = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k not in skip}
    return {**out, **extra}


def perturbation(args: argparse.Namespace) -> int:
    from app.experiments.perturbation import PerturbationConfig, run_perturbation
    from app.experiments.perturbation import write_outputs as write

    executor = executor_of(args)
    if args.workers < 1 or args.reps < 1 or args.step_g <= 0:
        raise InputError("--workers and --reps must be at least 1 and --step-g positive")
    tasks = _study_tasks(args)
    config = PerturbationConfig(
        tasks=tasks, fingertips=args.fingertips, reps=args.reps, step_g=args.step_g, max_g=args.max_g,
        coarse_steps=args.coarse_steps, linear=args.linear, base_seed=args.seed, workers=args.workers,
        executor=executor, shake_scale=args.shake_scale, oscillations=args.oscillations, all_reps=args.all_reps,
        full_task=args.full_task, known_pre_grasp=args.known_pre_grasp)
    return _run_and_write("perturbation", run_perturbation, config, write, args, tasks=[str(t) for t in tasks])


def _study_tasks(args: argparse.Namespace) -> list[Path]:
    """The task files named by TASK or --objects (default every study object); InputError naming what is wrong."""
    from app.experiments.perturbation import STUDY_OBJECTS, task_file_for

    if args.tasks and args.objects:
        raise InputError("give TASK files or --objects, not both")
    unknown = [o for o in args.objects or () if o not in STUDY_OBJECTS]
    if unknown:
        raise InputError(f"unknown object(s) {', '.join(unknown)}; study objects: {', '.join(STUDY_OBJECTS)}")
    tasks = [Path(t) for t in args.tasks] or [task_file_for(o) for o in (args.objects or STUDY_OBJECTS)]
    missing = [str(t) for t in tasks if not t.is_file()]
    if missing:
        raise InputError(f"task file not found: {', '.join(missing)}")
    return tasks


def curve_cmd(args: argparse.Namespace) -> int:
    from app.experiments.curve import CurveConfig, run_curve
    from app.experiments.curve import write_outputs as write

    executor = executor_of(args)
    if args.workers < 1 or args.reps < 1 or args.points < 2:
        raise InputError("--workers and --reps must be at least 1 and --points at least 2")
    if args.masses_g and any(not (0 < m < 1e5) for m in args.masses_g):
        raise InputError("--masses-g must be positive masses in g")
    tasks = _study_tasks(args)
    config = CurveConfig(tasks=tasks, fingertips=args.fingertips, masses_g=args.masses_g, points=args.points,
                         max_g=args.max_g, reps=args.reps, base_seed=args.seed, workers=args.workers,
                         executor=executor)
    return _run_and_write("curve", run_curve, config, write, args, tasks=[str(t) for t in tasks])


def touch_cmd(args: argparse.Namespace) -> int:
    from app.experiments.touch import TouchConfig, run_touch
    from app.experiments.touch import write_outputs as write

    executor = executor_of(args)
    if args.workers < 1 or args.reps < 1 or any(v <= 0 for v in args.speed_mm_s):
        raise InputError("--workers and --reps must be at least 1 and --speed-mm-s positive")
    args.task = str(args.task or shipped_file("tasks/tea_cup.yaml"))
    config = TouchConfig(task=Path(args.task), fingertips=args.fingertips, reps=args.reps, base_seed=args.seed,
                         workers=args.workers, executor=executor, speeds_mm_s=tuple(args.speed_mm_s),
                         modulus_kpa=args.modulus_kpa)
    return _run_and_write("touch", run_touch, config, write, args)


def slip_cmd(args: argparse.Namespace) -> int:
    from app.experiments.slip import DEFAULT_FORCES_N, SlipConfig, run_slip
    from app.experiments.slip import write_outputs as write

    executor = executor_of(args)
    forces = args.forces or list(DEFAULT_FORCES_N)
    if args.workers < 1 or args.reps < 1 or args.hold_s <= 0:
        raise InputError("--workers and --reps must be at least 1 and --hold-s positive")
    if any(f < 0 for f in forces) or sorted(forces) != list(forces):
        raise InputError("--forces must be non-negative and rising")
    args.task = str(args.task or shipped_file("tasks/water_bottle.yaml"))
    config = SlipConfig(task=Path(args.task), fingertips=args.fingertips, forces_n=tuple(forces), reps=args.reps,
                        base_seed=args.seed, workers=args.workers, executor=executor, hold_s=args.hold_s)
    return _run_and_write("slip", run_slip, config, write, args, forces=forces)
