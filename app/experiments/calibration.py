"""``graspapp calibrate sim``: fit declared physical parameters to a table of target results (Optuna).

Each Optuna trial is one parameter set; it is measured on every target by the
protocols' own trials with fixed seeds (``calibration_measure``), so its
objective is a deterministic function of the parameters. The simulation trials
of several parameter sets share one pool of worker processes
(``TrialExecutor``): a new parameter set is asked for whenever a worker would
otherwise be idle, and told its objective when its last trial is in.

The study lives in ``--study-dir`` (an Optuna journal file, ``study.journal``),
with the parameter space and the targets it was started with. ``--resume``
continues it (the trial numbers go on); without it an existing study is an
error. Ctrl-C stops at once: the parameter sets being measured are marked
failed (their trials are lost, nothing else) and the study can be resumed.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.cli_io import InputError
from app.experiments.calibration_files import CalibrationSpec
from app.experiments.calibration_measure import TRIAL_FN, TargetResult, jobs_for, measure, objective, unstable
from app.experiments.executor import LOCAL, ExecutorSpec
from app.experiments.trials import TrialExecutor, TrialInterrupted, TrialRecord
from app.signals import set_on_signals

STUDY_FILE = "study.journal"
STUDY_NAME = "graspapp-calibrate-sim"
SAMPLERS = ("tpe", "cmaes")


@dataclass(frozen=True)
class StudyConfig:
    study_dir: Path
    trials: int = 20
    """Parameter sets the study should hold when this run ends, completed or failed as unstable
    (``counted``; a resumed run counts the earlier runs' sets)."""
    workers: int = 1
    sampler: str = "tpe"
    seed: int = 0
    resume: bool = False
    executor: ExecutorSpec = LOCAL
    """Where the trials run: local processes (default) or a Ray cluster."""


@dataclass
class StudyRun:
    """What a run did: the study (all its sessions) and this session's part."""

    study: Any
    completed_now: int
    wall_time_s: float
    interrupted: bool


@dataclass
class _Pending:
    trial: Any
    started: float
    jobs: set[int]
    records: dict[int, list[TrialRecord]] = field(default_factory=dict)


def open_study(spec: CalibrationSpec, config: StudyConfig) -> Any:
    """The study in ``config.study_dir``: a new one, or (``resume``) the one there, checked to be the
    same calibration. InputError names the folder when that is not possible."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)  # progress is ours, one line per parameter set
    make_sampler(config.sampler, config.seed)  # a sampler that cannot run fails before a study is created
    journal = config.study_dir / STUDY_FILE
    exists = journal.is_file() and journal.stat().st_size > 0
    if exists and not config.resume:
        raise InputError(f"--study-dir {config.study_dir}: holds a study already; give --resume to continue it, "
                         "or another --study-dir")
    if config.resume and not exists:
        raise InputError(f"--study-dir {config.study_dir}: no study to resume (no {STUDY_FILE})")
    try:
        config.study_dir.mkdir(parents=True, exist_ok=True)
        # The journal is replayed here already: a file that is not Optuna's journal fails in this call.
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal)))
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage) if exists else None
    except OSError as exc:
        raise InputError(f"--study-dir {config.study_dir}: {exc.strerror or exc}") from None
    except (KeyError, TypeError, ValueError, AssertionError) as exc:
        # Another program's journal, a damaged one, or not a journal at all (binary bytes: a
        # UnicodeDecodeError; an operation Optuna does not know: its replay asserts).
        raise InputError(f"--study-dir {config.study_dir}: {STUDY_FILE} holds no graspapp calibration study "
                         f"({type(exc).__name__}: {exc}); give another --study-dir") from None
    if study is not None:
        previous = study.user_attrs.get("calibration")
        if previous != spec.identity():
            raise InputError(f"--study-dir {config.study_dir}: its study fitted other parameters or targets "
                             f"than {spec.parameters_file} and {spec.targets_file}; resume it with the files it "
                             "was started with, or start a new --study-dir")
        _fail_stale(study, storage)
    else:
        study = optuna.create_study(study_name=STUDY_NAME, storage=storage, direction="minimize")
        study.set_user_attr("calibration", spec.identity())
    # The sampler is not stored: a resumed run seeds it past the trials already run, so its random
    # start-up points are new ones, not a replay of the first session's.
    study.sampler = make_sampler(config.sampler, config.seed + len(study.trials))
    return study


def make_sampler(name: str, seed: int) -> Any:
    import optuna

    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    if name == "cmaes":
        try:
            import cmaes  # noqa: F401 - Optuna's CMA-ES sampler needs it, and says so only at the first trial
        except ImportError:
            raise InputError("--sampler cmaes needs the 'cmaes' package: pip install cmaes") from None
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    raise InputError(f"--sampler {name!r}: choose one of {', '.join(SAMPLERS)}")


def _fail_stale(study: Any, storage: Any) -> None:
    """A run killed outright (no Ctrl-C) leaves its parameter sets RUNNING: mark them failed."""
    from optuna.trial import TrialState

    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)


def completed(study: Any) -> list[Any]:
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def run_study(spec: CalibrationSpec, config: StudyConfig, study: Any,
              on_done: Callable[[Any, Any, int, int, float], None] | None = None) -> StudyRun:
    """Run parameter sets until the study holds ``config.trials`` completed ones (or Ctrl-C).
    ``on_done(frozen_trial, best_trial, done_now, to_do, elapsed_s)`` is called after each."""
    from optuna.trial import TrialState

    before = len(counted(study))
    to_do = max(config.trials - before, 0)
    asked = done = 0
    next_job = 0
    pending: dict[int, _Pending] = {}
    owner: dict[int, tuple[int, int]] = {}  # job id → (Optuna trial number, target index)
    t0 = time.perf_counter()
    interrupted = False
    # Ctrl-C between trials (asking, telling: writing the journal) only sets a flag, looked at below, so the
    # study file is never cut mid-record; inside a trial the executor's own handling applies.
    stop = threading.Event()
    with set_on_signals(stop), TrialExecutor(TRIAL_FN, config.workers, config.executor) as pool:

        def fill() -> None:
            nonlocal asked, next_job
            # One parameter set at a time keeps the sampler's information fresh; another starts only
            # when the workers would otherwise wait.
            while asked < to_do and pool.outstanding < config.workers:
                trial = study.ask()
                overrides = {p.key: trial.suggest_float(p.key, p.low, p.high, log=p.log) for p in spec.parameters}
                item = _Pending(trial, time.perf_counter(), set())
                for target in spec.targets:
                    jobs = jobs_for(target, overrides, next_job)
                    next_job += len(jobs)
                    for job in jobs:
                        owner[job.rep] = (trial.number, target.index)
                        item.jobs.add(job.rep)
                    pool.submit(jobs)
                pending[trial.number] = item
                asked += 1

        try:
            fill()
            while pool.outstanding:
                if stop.is_set():
                    raise TrialInterrupted()
                record = pool.next_done()
                number, target_index = owner.pop(record.rep)
                item = pending[number]
                item.jobs.discard(record.rep)
                item.records.setdefault(target_index, []).append(record)
                if record.extra.get("mujoco_warnings"):
                    # The set has measured nothing: its queued trials are dropped (an unstable scene
                    # runs to its timeouts, slowly), only those already running are waited for.
                    dropped = _drop_queued(pool, owner, number)
                    item.jobs -= dropped
                if not item.jobs:
                    del pending[number]
                    frozen = _tell(study, spec, item)
                    done += 1
                    if on_done is not None:
                        best = min(completed(study), key=lambda t: (t.value, t.number), default=None)
                        on_done(frozen, best, done, to_do, time.perf_counter() - t0)
                if stop.is_set():
                    raise TrialInterrupted()
                fill()
            interrupted = stop.is_set() and done < to_do  # Ctrl-C as the last parameter set was told
        except TrialInterrupted:
            interrupted = True
        finally:
            for item in pending.values():  # half-measured parameter sets: failed, so a resume asks anew
                study.tell(item.trial, state=TrialState.FAIL)
            wall = time.perf_counter() - t0
            study.set_user_attr("wall_time_s", float(study.user_attrs.get("wall_time_s", 0.0)) + wall)
    logging.getLogger(__name__).debug("study: %d parameter sets in %.1f s", done, wall)
    return StudyRun(study, done, wall, interrupted)


def _drop_queued(pool: TrialExecutor, owner: dict[int, tuple[int, int]], number: int) -> set[int]:
    """Cancel the queued (not started) trials of parameter set ``number``; their job ids."""
    dropped: set[int] = set()

    def ours(trial: Any) -> bool:
        if owner.get(trial.rep, (None, None))[0] == number:
            dropped.add(trial.rep)
            return True
        return False

    pool.cancel(ours)
    for job in dropped:
        del owner[job]
    return dropped


def _tell(study: Any, spec: CalibrationSpec, item: _Pending) -> Any:
    """Tell the study what ``item``'s parameter set measured: its objective, or FAIL (kept, with the
    reason in ``failed``) when a scene went unstable under it and so measured nothing."""
    from optuna.trial import TrialState

    item.trial.set_user_attr("wall_time_s", time.perf_counter() - item.started)
    item.trial.set_user_attr("trials_run", sum(len(records) for records in item.records.values()))
    reason = unstable([r for records in item.records.values() for r in records])
    if reason is not None:
        item.trial.set_user_attr("failed", f"MuJoCo went unstable: {reason}")
        return study.tell(item.trial, state=TrialState.FAIL)
    results = [measure(t, item.records[t.index]) for t in spec.targets]
    item.trial.set_user_attr("targets", [r.as_dict() for r in results])
    return study.tell(item.trial, objective(results))


def counted(study: Any) -> list[Any]:
    """The parameter sets ``--trials`` counts: completed, or failed because a scene went unstable
    (a set cut short by Ctrl-C is not counted: a resume asks for another)."""
    from optuna.trial import TrialState

    return [t for t in study.get_trials(deepcopy=False)
            if t.state == TrialState.COMPLETE or (t.state == TrialState.FAIL and "failed" in t.user_attrs)]


def best_results(study: Any) -> tuple[Any, list[TargetResult]] | None:
    """The best completed parameter set and what it measured, or None before the first one."""
    trials = completed(study)
    if not trials:
        return None
    best = min(trials, key=lambda t: (t.value, t.number))
    return best, [TargetResult.from_dict(d) for d in best.user_attrs["targets"]]
