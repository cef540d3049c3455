"""``graspapp calibrate ar10``: fit the AR10's potentiometer feedback to Maestro units;
``graspapp calibrate sim``: fit the simulated world's physical parameters to target results
(the study: ``app.experiments.calibration``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from app.cli_io import EXIT_FAULT, EXIT_INTERRUPTED, InputError, check_output_dir, make_output_dir
from app.experiments.calibration import SAMPLERS
from app.experiments.executor import add_executor_options, executor_of
from app.task_loader import shipped_file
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

JOINT_NAMES = dict(zip(AR10_JOINT_IDS, HAND_JOINTS, strict=True))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="calibrate the AR10 hand's joint feedback, or the simulated world",
                       description="ar10: run the published AR10 calibration: move the joints through targets "
                       "4500, 5000 ... 7500, read the raw feedback when they stop, fit "
                       "target = intercept + slope * raw per joint and write 'joint intercept slope' lines. "
                       "THE HAND MOVES THROUGH ITS WHOLE RANGE: remove any object first. A joint whose fit "
                       "makes no sense (dead potentiometer, reversed wiring) is reported and nothing is "
                       "written (exit 3). sim: fit the simulated world's declared physical parameters to a "
                       "table of target results (Optuna).")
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
    _register_sim(which)


def _register_sim(which: argparse._SubParsersAction) -> None:
    sim = which.add_parser(
        "sim", help="fit the simulated world's physical parameters to target results (Optuna)",
        description="Fit the parameters declared in --params (key paths into the task document, each with its "
        "physical range) to the target results in --targets (touch sensitivity, mass limits), with Optuna. "
        "Each parameter set is measured on every target with the protocols' own trials and fixed seeds, "
        "in --workers processes. The study is kept in --study-dir: --resume continues it; Ctrl-C stops "
        "cleanly and the study can be resumed. Writes a report (fitted values, residuals, held-fraction "
        "curves, time) to --out. Never fits per-object factors.")
    sim.add_argument("--params", type=Path, help="parameters file (default tasks/calibration/parameters.yaml, "
                     "this folder's or graspapp's own)")
    sim.add_argument("--targets", type=Path, help="targets file (default tasks/calibration/study_targets.yaml: "
                     "the study's rows, this folder's or graspapp's own)")
    sim.add_argument("--trials", type=int, default=20,
                     help="parameter sets the study should hold completed at the end (default 20; "
                          "a resumed study counts the ones it has)")
    add_executor_options(sim)
    sim.add_argument("--sampler", choices=SAMPLERS, default="tpe", help="Optuna sampler (default tpe)")
    sim.add_argument("--seed", type=int, default=0,
                     help="seed of the sampler and of every trial's fixed seed (default 0)")
    sim.add_argument("--study-dir", type=Path,
                     help="where the study is kept (default <out>/study); an existing study needs --resume")
    sim.add_argument("--resume", action="store_true", help="continue the study in --study-dir")
    sim.add_argument("--out", type=Path, help="report folder (default results/calibrate-<UTC time>/)")
    sim.set_defaults(func=run_sim)


def run_sim(args: argparse.Namespace) -> int:
    from app.experiments import report
    from app.experiments.calibration import StudyConfig, open_study, run_study
    from app.experiments.calibration_files import load_calibration
    from app.experiments.calibration_report import write_report

    if args.trials < 1 or args.workers < 1:
        raise InputError("--trials and --workers must be at least 1")
    if args.resume and args.study_dir is None:
        raise InputError("--resume needs --study-dir (the folder of the study to continue)")
    out = check_output_dir(args.out or report.default_out_dir("calibrate"), "--out")
    study_dir = check_output_dir(args.study_dir or out / "study", "--study-dir")
    args.params = args.params or shipped_file("tasks/calibration/parameters.yaml")
    args.targets = args.targets or shipped_file("tasks/calibration/study_targets.yaml")
    spec = load_calibration(args.params, args.targets, args.seed)
    make_output_dir(out, "--out")  # before the trials: hours of them must not end on a folder it cannot write
    config = StudyConfig(study_dir, args.trials, args.workers, args.sampler, args.seed, args.resume,
                         executor_of(args))
    study = open_study(spec, config)
    progress = StudyProgress(sys.stderr, args.trials)
    print(f"calibrate sim: {len(spec.parameters)} parameters, {len(spec.targets)} targets, study {study_dir} "
          f"({progress.first(study)} parameter sets done), up to {args.trials} on {args.workers} worker(s)",
          file=sys.stderr)
    run = run_study(spec, config, study, on_done=progress.done)
    settings = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()
                if k not in {"func", "command", "device", "verbose"}} | {"study_dir": str(study_dir)}
    write_report(out, spec, study, partial=run.interrupted, session_wall_s=run.wall_time_s, settings=settings)
    if run.interrupted:
        print(f"interrupted: {run.completed_now} parameter sets completed this run; report in {out}; continue "
              f"with --resume --study-dir {study_dir}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"report written to {out}", file=sys.stderr)
    return 0


class StudyProgress:
    """One line per completed parameter set on stderr: i/N, its objective, the best so far, ETA."""

    def __init__(self, stream: Any, total: int) -> None:
        self.stream = stream
        self.total = total
        self.before = 0

    def first(self, study: Any) -> int:
        from app.experiments.calibration import counted

        self.before = len(counted(study))
        return self.before

    def done(self, trial: Any, best: Any, done_now: int, to_do: int, elapsed_s: float) -> None:
        from app.experiments.calibration_report import duration

        eta = elapsed_s / done_now * (to_do - done_now)
        result = (f"objective {trial.value:.3g}" if trial.value is not None
                  else f"failed ({trial.user_attrs.get('failed', 'no result')})")
        best_text = f"best {best.value:.3g} (#{best.number})" if best is not None else "no result yet"
        print(f"  trial {self.before + done_now}/{self.total} (#{trial.number}): {result}, {best_text}, "
              f"{duration(elapsed_s)}, ETA {duration(eta)}", file=self.stream, flush=True)


def run(args: argparse.Namespace) -> int:
    bad = [j for j in args.joints if not 0 <= j <= 9]
    if bad:
        raise InputError(f"joint ids {bad} are outside 0..9")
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
