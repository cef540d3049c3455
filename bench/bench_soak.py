"""Soak test: many grasp-lift-shake trials in one process, and what they leave behind.

    python bench/bench_soak.py                  # 1000 trials (long: run it under nohup)
    python bench/bench_soak.py --trials 60      # a quick look
    python bench/bench_soak.py --json           # the report as JSON on stdout (progress stays on stderr)

Each trial is the perturbation test's (``perturbation.run_trial``: grasp, lift,
shake, then stop), one after the other in this process, cycling through the five
study objects at their task file's mass, five trials with the BioTac SP, then
five with the WTS-FT, each with its own seed. After ``--warmup`` trials (imports,
first allocations) it takes the start measurement; at the end it prints:

- resident memory (RSS) at the start and the end, the growth in % and per trial
  (goal: under 5 % over 1000 trials, so that a long sweep in one worker stays
  the size of its first trials);
- open file descriptors and threads (the OS's and Python's) at the start and the end;
- the trials that hung (no result within ``--deadline-s`` of wall time) or raised,
  and the outcomes.

Progress goes to stderr every ``--every`` trials with an ETA. Ctrl-C stops and
still prints the report for the trials that finished. Linux only (reads /proc).
"""

from __future__ import annotations

import argparse
import collections
import faulthandler
import gc
import json
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.experiments.perturbation import STUDY_OBJECTS, run_trial, task_file_for  # noqa: E402
from app.experiments.trials import Trial, TrialExecutor, TrialInterrupted, trial_seed  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.fingertips.registry import study_fingertips  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
FINGERTIPS = study_fingertips()
GOAL_GROWTH_PCT = 5.0


@dataclass
class Resources:
    """What the process holds at one moment."""

    rss_mb: float
    fds: int
    os_threads: int
    py_threads: int
    gc_objects: int

    @classmethod
    def now(cls) -> Resources:
        gc.collect()  # what is garbage is not held: count only what survives a collection
        status = {}
        with open("/proc/self/status") as f:
            for line in f:
                key, _, value = line.partition(":")
                status[key] = value.split()
        return cls(rss_mb=int(status["VmRSS"][0]) / 1024, fds=len(os.listdir("/proc/self/fd")),
                   os_threads=int(status["Threads"][0]), py_threads=threading.active_count(),
                   gc_objects=len(gc.get_objects()))


@dataclass
class Soak:
    trials: int
    warmup: int
    done: int = 0
    start: Resources | None = None
    end: Resources | None = None
    wall_s: float = 0.0
    outcomes: collections.Counter[str] = field(default_factory=collections.Counter)
    hung: list[dict[str, Any]] = field(default_factory=list)
    raised: list[dict[str, Any]] = field(default_factory=list)
    interrupted: bool = False

    def growth(self) -> tuple[float, float, float] | None:
        """(growth in MB, in %, MB per trial) from the start measurement to the end."""
        if self.start is None or self.end is None or self.done <= self.warmup:
            return None
        mb = self.end.rss_mb - self.start.rss_mb
        return mb, 100 * mb / self.start.rss_mb, mb / (self.done - self.warmup)

    def to_json(self) -> dict[str, Any]:
        g = self.growth()
        return {
            "trials": self.trials, "done": self.done, "warmup": self.warmup, "wall_s": round(self.wall_s, 1),
            "interrupted": self.interrupted,
            "start": None if self.start is None else asdict(self.start),
            "end": None if self.end is None else asdict(self.end),
            "rss_growth_mb": None if g is None else round(g[0], 2),
            "rss_growth_pct": None if g is None else round(g[1], 2),
            "rss_growth_mb_per_trial": None if g is None else round(g[2], 4),
            "goal_growth_pct": GOAL_GROWTH_PCT,
            "outcomes": dict(self.outcomes), "hung": self.hung, "raised": self.raised,
        }

    def report(self) -> str:
        lines = [f"soak: {self.done}/{self.trials} grasp-lift-shake trials in one process, "
                 f"{self.wall_s / 60:.1f} min{' (stopped by Ctrl-C)' if self.interrupted else ''}"]
        if self.start is None or self.end is None:
            return "\n".join([*lines, f"  too few trials for a measurement (warm-up is {self.warmup})"])
        s, e = self.start, self.end
        lines.append(f"  RSS: {s.rss_mb:.1f} MB after {self.warmup} warm-up trials, {e.rss_mb:.1f} MB "
                     f"after {self.done}")
        g = self.growth()
        if g is not None:
            verdict = "within" if g[1] < GOAL_GROWTH_PCT else "OVER"
            lines.append(f"  growth: {g[0]:+.1f} MB = {g[1]:+.2f} % ({verdict} the {GOAL_GROWTH_PCT:g} % goal), "
                         f"{1024 * g[2]:+.1f} kB per trial")
        lines.append(f"  open file descriptors: {s.fds} -> {e.fds}; threads (OS): {s.os_threads} -> "
                     f"{e.os_threads}; Python threads: {s.py_threads} -> {e.py_threads}; "
                     f"gc-tracked objects: {s.gc_objects} -> {e.gc_objects}")
        lines.append("  outcomes: " + (", ".join(f"{k} {v}" for k, v in sorted(self.outcomes.items())) or "none"))
        lines.append(f"  hung (over the wall deadline): {len(self.hung)}"
                     + "".join(f"\n    trial {h['trial']}: {h['object']} / {h['fingertip']}" for h in self.hung))
        lines.append(f"  raised: {len(self.raised)}"
                     + "".join(f"\n    trial {r['trial']}: {r['object']} / {r['fingertip']}: {r['error']}"
                               for r in self.raised))
        return "\n".join(lines)


class TrialHung(BaseException):
    """A trial ran past its wall-time deadline (a BaseException: no ``except Exception`` on the way swallows it)."""


def _on_alarm(signum: int, frame: object) -> None:
    raise TrialHung()


def schedule(n: int) -> list[Trial]:
    """The n trials: objects in turn at their task's mass, five with each fingertip in turn.
    Every task file is loaded here, so a bad one stops the soak before the first trial."""
    masses = {o: load_task(REPO / task_file_for(o)).document.task.mass_g for o in STUDY_OBJECTS}
    out = []
    for i in range(n):
        obj = STUDY_OBJECTS[i % len(STUDY_OBJECTS)]
        tip = FINGERTIPS[(i // len(STUDY_OBJECTS)) % len(FINGERTIPS)]
        out.append(Trial(experiment="soak", task_path=str(REPO / task_file_for(obj)), object=obj, fingertip=tip,
                         level=masses[obj], rep=i, seed=trial_seed(0, obj, tip, masses[obj], i)))
    return out


def _eta(elapsed_s: float, done: int, total: int) -> str:
    left = elapsed_s / done * (total - done)
    return f"{int(left // 3600)}h{int(left % 3600 // 60):02d}m" if left >= 3600 else f"{left / 60:.1f} min"


def soak(n: int, warmup: int, deadline_s: float, every: int) -> Soak:
    result = Soak(trials=n, warmup=warmup)
    trials = schedule(n)
    if warmup == 0:
        result.start = Resources.now()
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    t0 = time.perf_counter()
    try:
        with TrialExecutor(run_trial, workers=1) as pool:
            for i, trial in enumerate(trials):
                info = {"trial": i, "object": trial.object, "fingertip": trial.fingertip, "seed": trial.seed}
                # The alarm interrupts a trial stuck in Python code; one stuck inside C for far longer
                # gets every thread's traceback and the process ends (a hang, not a silent stall).
                signal.setitimer(signal.ITIMER_REAL, deadline_s)
                faulthandler.dump_traceback_later(3 * deadline_s, exit=True)
                try:
                    pool.submit([trial])
                    result.outcomes[pool.next_done().outcome] += 1
                except TrialHung:
                    result.hung.append(info)
                except TrialInterrupted:
                    result.interrupted = True
                    break
                except Exception as exc:  # noqa: BLE001 - a soak counts what raised and goes on
                    result.raised.append({**info, "error": f"{type(exc).__name__}: {exc}",
                                          "where": traceback.format_exc(limit=-3)})
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
                    faulthandler.cancel_dump_traceback_later()
                    pool.close()  # a trial cut short leaves nothing queued for the next one
                result.done = i + 1
                if result.done == warmup:
                    result.start = Resources.now()
                if result.done % every == 0 or result.done == n:
                    elapsed = time.perf_counter() - t0
                    now = Resources.now()
                    since = "" if result.start is None else \
                        f" ({100 * (now.rss_mb - result.start.rss_mb) / result.start.rss_mb:+.2f} %)"
                    print(f"soak: {result.done}/{n} trials, RSS {now.rss_mb:.1f} MB{since}, fds {now.fds}, "
                          f"threads {now.os_threads}, hung {len(result.hung)}, raised {len(result.raised)}, "
                          f"{elapsed / 60:.1f} min, ETA {_eta(elapsed, result.done, n)}", file=sys.stderr,
                          flush=True)
    except KeyboardInterrupt:  # Ctrl-C between two trials
        result.interrupted = True
    finally:
        signal.signal(signal.SIGALRM, previous)
        result.wall_s = time.perf_counter() - t0
    result.end = Resources.now()
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000, help="how many trials (default 1000)")
    parser.add_argument("--warmup", type=int, default=5, help="trials before the start measurement (default 5)")
    parser.add_argument("--deadline-s", type=float, default=300.0,
                        help="wall time after which a trial counts as hung (default 300 s)")
    parser.add_argument("--every", type=int, default=10, help="progress every this many trials (default 10)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args()
    for name in ("trials", "every"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    if not 0 <= args.warmup < args.trials:
        parser.error("--warmup must be at least 0 and less than --trials")
    if args.deadline_s <= 0:
        parser.error("--deadline-s must be positive")
    if not Path("/proc/self/status").exists():
        parser.error("this benchmark reads /proc (Linux only)")
    result = soak(args.trials, args.warmup, args.deadline_s, args.every)
    print(json.dumps(result.to_json(), indent=2) if args.json else result.report())
    return 1 if result.hung or result.raised else 0


if __name__ == "__main__":
    sys.exit(main())
