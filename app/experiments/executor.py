"""Where trials run: this process, local worker processes, or a Ray cluster.

A trial is a pure function of its inputs (``Trial`` → ``TrialRecord``, the
function named ``"module:function"``), so it can run anywhere that can import
graspapp and read the task files. ``TrialExecutor`` (``trials.py``) decides
what runs next and how Ctrl-C stops; a backend here only starts one trial and
hands back a ``concurrent.futures.Future`` of its record, and stops everything
at once when asked.

- ``local``: ``concurrent.futures.ProcessPoolExecutor`` with spawned workers
  (MuJoCo and rich are not fork-safe; spawn behaves the same on every platform).
- ``ray``: tasks on a Ray cluster (``pip install -e '.[cluster]'``): a local
  one started for the run, or the running cluster at ``--address``. Every node
  needs graspapp installed and the task files at the same paths (one checkout
  on a shared file system, or the same checkout on each node).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from app.cli_io import InputError

if TYPE_CHECKING:
    from app.experiments.trials import Trial, TrialRecord

EXECUTORS = ("local", "ray")
RAY_MISSING = "--executor ray needs Ray: pip install -e '.[cluster]'"
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class ExecutorError(InputError):
    """An executor cannot be used as asked (Ray missing, a cluster that cannot be reached): bad input,
    reported on one line naming the option."""


@dataclass(frozen=True)
class ExecutorSpec:
    """Which executor runs the trials; ``address`` is a running Ray cluster's (``ray`` only)."""

    kind: Literal["local", "ray"] = "local"
    address: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ExecutorError(f"--executor {self.kind!r}: choose one of {', '.join(EXECUTORS)}")
        if self.address is not None and self.kind != "ray":
            raise ExecutorError("--address is a Ray cluster's: give it with --executor ray")

    def inline(self, workers: int) -> bool:
        """Whether trials run in this process: a local executor with one worker."""
        return self.kind == "local" and workers == 1


LOCAL = ExecutorSpec()


def resolve(fn: str | Callable[[Trial], TrialRecord]) -> Callable[[Trial], TrialRecord]:
    """A trial function given as ``"module:function"`` (picklable by name for workers)."""
    if callable(fn):
        return fn
    module, _, attr = fn.partition(":")
    return getattr(importlib.import_module(module), attr)


def call_trial(fn_name: str, trial: Trial) -> TrialRecord:
    """What a worker runs: the named trial function on one trial."""
    return resolve(fn_name)(trial)


def init_worker() -> None:
    """A worker ignores Ctrl-C (the parent stops the run) and keeps numeric libraries to one thread:
    the workers are the parallelism, and oversubscribed cores only slow every trial down."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in _ONE_THREAD:
        os.environ.setdefault(name, "1")


class Backend:
    """Starts trials elsewhere; ``stop`` ends them all at once (what has not finished is lost)."""

    def start(self, fn_name: str, trial: Trial) -> Future[TrialRecord]:
        raise NotImplementedError

    def stop(self) -> None:
        raise NotImplementedError


class LocalProcesses(Backend):
    def __init__(self, workers: int) -> None:
        import multiprocessing

        self._pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=init_worker)

    def start(self, fn_name: str, trial: Trial) -> Future[TrialRecord]:
        return self._pool.submit(call_trial, fn_name, trial)

    def stop(self) -> None:
        # Stopping means now: running trials are dropped, not waited for. Python 3.14 has
        # terminate_workers(); before it the pool's processes are only reachable through _processes.
        terminate = getattr(self._pool, "terminate_workers", None)
        if terminate is not None:
            terminate()
            return
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(5.0)


def _ray_call(fn_name: str, trial: Trial, cwd: str, path: list[str]) -> TrialRecord:
    """A Ray task: one trial, run from the directory and import path the command was started with
    (task paths in a trial are relative to it)."""
    for entry in reversed(path):
        if entry not in sys.path:
            sys.path.insert(0, entry)
    os.chdir(cwd)
    return call_trial(fn_name, trial)


def _ray() -> Any:
    try:
        return importlib.import_module("ray")
    except ImportError as exc:
        raise ExecutorError(RAY_MISSING) from exc


def start_ray(workers: int, address: str | None = None) -> None:
    """Join the Ray cluster at ``address``, or start a local one with ``workers`` CPUs (no dashboard)."""
    ray = _ray()
    env = {name: "1" for name in _ONE_THREAD}
    # ray.init installs its own SIGTERM handler in this process; graspapp's stays in charge (SIGTERM
    # stops an experiment like Ctrl-C, keeping what was measured), so the handlers are put back.
    handlers = ({sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
                if threading.current_thread() is threading.main_thread() else {})
    try:
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": env})
        else:
            ray.init(address=address, log_to_driver=False, runtime_env={"env_vars": env})
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ExecutorError(f"--address {address}: cannot join the Ray cluster: {exc}") from exc
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


class RayCluster(Backend):
    """Trials as Ray tasks, one CPU each; a local cluster with ``workers`` CPUs unless ``address`` is given."""

    def __init__(self, workers: int, address: str | None) -> None:
        self._ray = ray = _ray()
        self._started = not ray.is_initialized()
        if self._started:
            start_ray(workers, address)
        self._task = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
        self._refs: list[Any] = []
        self._cwd, self._path = os.getcwd(), [p for p in sys.path if p]

    def start(self, fn_name: str, trial: Trial) -> Future[TrialRecord]:
        ref = self._task.remote(fn_name, trial, self._cwd, self._path)
        self._refs.append(ref)
        return ref.future()

    def stop(self) -> None:
        for ref in self._refs:
            # A finished task cannot be cancelled: nothing to stop.
            with contextlib.suppress(Exception):
                self._ray.cancel(ref, force=True)
        self._refs.clear()
        if self._started:
            self._ray.shutdown()


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """``--workers N``, ``--executor local|ray`` and ``--address ADDR`` on a command that runs trials."""
    parser.add_argument("--workers", type=int, default=1, help="trials at a time (default 1)")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="where trials run: local processes (default) or a Ray cluster "
                        "(pip install -e '.[cluster]')")
    parser.add_argument("--address", metavar="ADDR",
                        help="with --executor ray: a running Ray cluster (host:port); default: start a local one")


def executor_of(args: argparse.Namespace) -> ExecutorSpec:
    """The executor the options ask for (ExecutorError, exit 2, for an --address without Ray)."""
    return ExecutorSpec(args.executor, args.address)


def open_backend(spec: ExecutorSpec, workers: int) -> Backend:
    """The backend of ``spec`` for ``workers`` trials at a time."""
    if spec.kind == "ray":
        return RayCluster(workers, spec.address)
    return LocalProcesses(workers)
