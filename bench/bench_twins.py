"""What each fast twin saves of a full simulated trial.

    python bench/bench_twins.py [--rounds 3] [--only NAME ...]

A fast twin is a second, faster copy of a slow path (Python floats instead of a numpy
expression, a batched or direct frame path instead of the per-frame one). For each twin
still in the code, this runs the whole can_850g trial (BioTac SP; the WTS-FT twins on
``--fingertip wts_ft``) with the code as it is and with the twin's slow form swapped in,
interleaved round by round with a baseline trial in the same process, and prints the
median CPU time of each and what the twin saves: "saves X % of a trial" (and the same
between the fastest runs, which contention cannot make faster). CPU time of
this process (``time.process_time``), not wall time: the machine is shared and the
other jobs' load moves wall time more than these changes do.

The slow forms swapped in are the code paths the twins shadow (the per-frame sensor
models and ``SkinReader.read``): the trial's outcome and slip must not change, and the
bench says so if they do. docs/speed.md keeps the table, with the twins that were
measured here (commit ce9a192) and deleted for saving less than 5 %: the hand's feedback
and target clamping, the brakes' ratchet and the touch lookup in Python floats and lists,
the grasp controller in Python floats; and the BioTac's batch of several frames
(``biotac.frames_of``: 8 % of a trial without BiotacDirect, run by no shipped task).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from app.runner import run_task  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.sim import rig as sim_rig  # noqa: E402
from drivers.sim import wts as sim_wts  # noqa: E402
from drivers.sim.skin import SkinContacts  # noqa: E402
from tests.flat_contacts import flat_contacts  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
TASK = REPO / "tasks" / "can_850g.yaml"


@contextmanager
def _patched(owner: Any, name: str, value: Any) -> Iterator[None]:
    old = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, old)


TWINS: dict[str, tuple[str, Callable[[], Any]]] = {}
"""name → (fingertip of the trial, the context that swaps the slow form in)."""


def twin(name: str, fingertip: str) -> Callable[[Callable[[], Any]], Callable[[], Any]]:
    def register(swap: Callable[[], Any]) -> Callable[[], Any]:
        TWINS[name] = (fingertip, swap)
        return swap
    return register


@twin("biotac_direct", "biotac_sp")
def _biotac_general() -> Any:
    """BiotacDirect off: SkinReader.read and one BiotacModel.frame per finger at every BioTac frame."""
    return _patched(sim_rig, "BiotacDirect", lambda *a, **kw: None)


@contextmanager
def _wts_read(per_frame: bool) -> Iterator[None]:
    """The WTS-FT's skins read per frame with SkinReader.read (no SkinLog); with ``per_frame``
    also one WtsModel.frame per finger and frame instead of the batch."""
    pending: list[list[SkinContacts]] = []  # (one trial, one world at a time)
    batched = sim_wts.frames_from  # the batch itself, fed per-frame reads instead of the log's
    models: list[Any] = []

    def read_skins(self: sim_rig.SimWorld) -> None:
        self._pending_t.append(self._next_frame)
        pending.append(self._skins.read(self.data))
        models[:] = self._models

    def frames_from(*_: Any) -> list[np.ndarray]:
        batches = [[skins[k] for skins in pending] for k in range(len(models))]
        pending.clear()
        if not per_frame:
            return batched(models, flat_contacts(batches))
        return [np.array([m.frame(c) for c in b], dtype=np.uint16).reshape(len(b), 32)
                for m, b in zip(models, batches, strict=True)]

    with _patched(sim_rig.SimWorld, "_read_skins", read_skins), _patched(sim_wts, "frames_from", frames_from):
        yield


TWINS["wts_skin_log"] = ("wts_ft", lambda: _wts_read(False))
TWINS["wts_batched_frames"] = ("wts_ft", lambda: _wts_read(True))


def _trial(fingertip: str) -> tuple[float, str]:
    loaded = load_task(TASK, {"task.fingertip": fingertip})
    t0 = time.process_time()
    result = run_task(loaded)
    cpu = time.process_time() - t0
    slip = result.max_slip_mm
    return cpu, f"{result.outcome.value}, max slip {'-' if slip is None else f'{slip:.1f}'} mm"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="trials of each kind (median taken)")
    parser.add_argument("--only", nargs="*", choices=sorted(TWINS), default=None)
    args = parser.parse_args()
    names = args.only or sorted(TWINS)
    tips = sorted({TWINS[n][0] for n in names})
    base: dict[str, list[float]] = {t: [] for t in tips}
    slow: dict[str, list[float]] = {n: [] for n in names}
    results: dict[str, str] = {}
    changed: list[str] = []
    for r in range(args.rounds):
        for tip in tips:
            cpu, res = _trial(tip)
            base[tip].append(cpu)
            results.setdefault(tip, res)
        for n in names:
            tip, swap = TWINS[n]
            with swap():
                cpu, res = _trial(tip)
            slow[n].append(cpu)
            if res != results[tip]:
                changed.append(f"{n}: {res} (baseline {results[tip]})")
        print(f"round {r + 1}/{args.rounds} done", file=sys.stderr)
    for tip in tips:
        print(f"baseline {tip}: {results[tip]}; median CPU {statistics.median(base[tip]):.2f} s "
              f"(runs {', '.join(f'{v:.2f}' for v in base[tip])})")
    print(f"{'twin':<22} {'trial':<10} {'with twin':>10} {'slow form':>10}  saving")
    for n in names:
        tip = TWINS[n][0]
        b, s = statistics.median(base[tip]), statistics.median(slow[n])
        # Contention only adds time: the fastest runs' ratio is the check on the medians'.
        low = 100 * (min(slow[n]) - min(base[tip])) / min(slow[n])
        print(f"{n:<22} {tip:<10} {b:>9.2f}s {s:>9.2f}s  saves {100 * (s - b) / s:.1f} % of a trial "
              f"({low:.1f} % between the fastest runs; slow runs {', '.join(f'{v:.2f}' for v in slow[n])})")
    for c in changed:
        print(f"RESULT CHANGED with the slow form: {c}")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
