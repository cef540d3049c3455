"""Run one task: open the rig, tick the tree on the rig's clock, judge the outcome.

Outcomes: ``held`` (carried to drop-off, slip within the task's criterion),
``slipped`` (carried, but slipped further), ``dropped`` (the object was lost,
by the simulation's ground truth or the grasp guard), ``aborted`` (a
safe-stop on a fault: a stale sensor, a device error, a timeout, a signal).

Faults reach the safe-stop branch of the tree, never past it:

- a leaf's device raising is caught by the leaf (``trees.leaves.base``);
- an observer raising (``on_start``, ``on_tick``) is disabled — it is not
  called again — and the run goes on to the safe stop, the reason naming the
  observer and the exception. Stopping rather than carrying on: an observer
  that raised is in an unknown state, and a run whose recording or live view
  broke half way is not one to keep moving the robot for. ``on_finish``
  raising is logged (the run is over by then) and the next observer is told;
- observers see the run through ``GraspState`` and its tick record, which the
  runner starts anew before each tick (``TickRecord.begin``); they touch no
  device, so they cannot change a run;
- the time limit requests the safe stop too;
- ``stop`` (``trees.stop.StopRequest``), set by the command line's signal
  handler, ends the task in the safe stop on the next tick;
- ``KeyboardInterrupt`` (Python's default Ctrl-C, or a second signal under
  ``graspapp run``) stops at once: the tree is halted (running motions
  cancelled) and the arm stopped, without waiting for the safe-stop branch.
"""

from __future__ import annotations

import enum
import logging
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import py_trees
from py_trees.common import Status

from app.contact_wake import task_contact_wake
from app.task_loader import LoadedTask
from drivers.base import GroundTruth, Rig
from drivers.errors import describe
from drivers.registry import RigSpec, open_rig
from trees.builder import CompiledTask, build_tree
from trees.state import GraspState
from trees.stop import StopRequest

log = logging.getLogger(__name__)

BASE_TIME_LIMIT_S = 300.0
"""The time limit of a run beyond its waits and shakes: every move and grasp has its own timeout well inside it."""

_HALT_AFTER_TICKS = 10
"""Ticks the tree gets to reach its safe stop after the time limit before it is halted outright."""


class Outcome(enum.StrEnum):
    HELD = "held"
    SLIPPED = "slipped"
    DROPPED = "dropped"
    ABORTED = "aborted"

    @property
    def exit_code(self) -> int:
        return {Outcome.HELD: 0, Outcome.SLIPPED: 1, Outcome.DROPPED: 1, Outcome.ABORTED: 3}[self]


@dataclass
class RunResult:
    task: str
    backend: str
    fingertip: str
    object: str
    mass_g: float
    seed: int
    outcome: Outcome
    reason: str | None
    max_slip_mm: float | None
    sim_time_s: float
    wall_time_s: float
    ticks: int
    pre_grasp: str | None
    shape_class: str | None
    phases: list[dict[str, Any]] = field(default_factory=list)
    contact_events: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["outcome"] = self.outcome.value
        return out


class RunObserver(Protocol):
    """Watches a run (recording, live view, progress). Must be cheap per tick."""

    def on_start(self, loaded: LoadedTask, rig: Rig, compiled: CompiledTask) -> None: ...

    def on_tick(self, now_s: float, state: GraspState) -> None: ...

    def on_finish(self, result: RunResult) -> None: ...


@dataclass(frozen=True)
class RunOptions:
    realtime: bool = False
    """Pace simulated time to the wall clock (hardware is always paced)."""
    max_time_s: float | None = None
    """Give up (aborted) after this much rig time; None: ``BASE_TIME_LIMIT_S`` plus what the task's steps
    ask for (their waits, their shakes at their longest), so a long hold is not cut short."""
    slip_every_ticks: int = 5
    """How often the ground truth is read for slip (it costs a little)."""
    end_after_phase: str | None = None
    """End the run when this phase is over and the next one begins, judged on what happened so far
    (the perturbation test stops after ``shake``: it needs grasp, lift and shake only)."""


def rig_spec(loaded: LoadedTask) -> RigSpec:
    doc = loaded.document
    return RigSpec(
        backend=doc.task.backend.value,
        fingertip=doc.task.fingertip,
        seed=doc.task.seed,
        tick_s=1.0 / doc.robot.control.tick_hz,
        robot=doc.robot,
        object=doc.object,
        mass_g=doc.task.mass_g,
        materials=doc.materials,
        sim=doc.sim,
        hardware=doc.hardware,
    )


def run_task(
    loaded: LoadedTask,
    *,
    rig: Rig | None = None,
    observers: Sequence[RunObserver] = (),
    options: RunOptions = RunOptions(),
    stop: StopRequest | None = None,
) -> RunResult:
    """Run ``loaded`` to its end on ``rig`` (opened from the task's backend if not given).

    Raises DriverError when the rig cannot be opened; every later problem —
    a device, an observer, ``stop`` being requested — ends the run in a
    safe-stop instead (see the module docstring).
    """
    spec = rig_spec(loaded)
    own_rig = rig is None
    rig = rig if rig is not None else open_rig(spec)
    try:
        with task_contact_wake(rig, loaded.document, spec.tick_s):
            return _run(loaded, rig, spec.tick_s, observers, options, stop if stop is not None else StopRequest())
    finally:
        if own_rig:
            rig.close()


class _Observers:
    """The run's observers behind a net: one that raises is disabled, reported and stops the run."""

    def __init__(self, observers: Sequence[RunObserver], state: GraspState, stop: StopRequest) -> None:
        self.active = tuple(observers)  # rebound, never changed in place: a loop over it stays valid
        self.state, self.stop = state, stop

    def _failed(self, observer: RunObserver, hook: str, exc: Exception) -> None:
        self.active = tuple(o for o in self.active if o is not observer)
        problem = f"observer {type(observer).__name__} ({hook}): {describe(exc)}; it is disabled"
        log.error("%s", problem)
        log.debug("%s", problem, exc_info=exc)
        if self.stop.requested or self.state.fault is not None:
            self.state.note(problem)  # not the reason the run stops, still reported
        self.stop.request(problem)

    def call(self, hook: str, *args: Any) -> None:
        """Every active observer's ``hook`` (``on_start``, ``on_tick``) with ``args``."""
        for observer in self.active:
            try:
                getattr(observer, hook)(*args)
            except Exception as exc:  # noqa: BLE001 - see _Observers
                self._failed(observer, hook, exc)

    def finish(self, result: RunResult) -> None:
        for observer in self.active:
            try:
                observer.on_finish(result)
            except Exception as exc:  # noqa: BLE001 - the run is over: report, tell the others
                log.error("observer %s (on_finish): %s", type(observer).__name__, describe(exc))


def _run(
    loaded: LoadedTask, rig: Rig, tick_s: float, observers: Sequence[RunObserver], options: RunOptions,
    stop: StopRequest,
) -> RunResult:
    doc = loaded.document
    compiled = build_tree(doc, rig, tick_s=tick_s, stop=stop)
    root, state = compiled.root, compiled.state
    holding = compiled.plan.holding  # the phases with the object in the hand: slip and drops are judged there
    max_time_s = options.max_time_s if options.max_time_s is not None else (
        BASE_TIME_LIMIT_S + compiled.plan.planned_s())
    watchers = _Observers(observers, state, stop)
    watchers.call("on_start", loaded, rig, compiled)
    wall0, clock0 = time.perf_counter(), rig.clock.now()
    max_slip: float | None = None
    dropped = False
    interrupted = False
    ended_early = False
    in_end_phase = False
    ticks = 0
    limit_at: int | None = None
    try:
        while root.status in (Status.INVALID, Status.RUNNING):
            now = rig.clock.now()
            if now - clock0 > max_time_s:
                if limit_at is None:
                    limit_at = ticks
                    stop.request(f"time limit: the task did not finish in {max_time_s:g} s")
                elif ticks - limit_at > _HALT_AFTER_TICKS:
                    state.fail(f"time limit: the task did not finish in {max_time_s:g} s")
                    state.note("the safe stop did not finish either: the tree was halted")
                    _halt(root, rig)
                    break
            try:
                rig.advance(tick_s)
            except Exception as exc:  # noqa: BLE001 - the tree still ticks: its safe stop runs now
                stop.request(f"rig ({rig.backend}): moving time on raised {describe(exc)}")
            state.record.begin(ticks)
            root.tick_once()
            ticks += 1
            if rig.tracker is not None and state.phase in holding and ticks % options.slip_every_ticks == 0:
                truth = state.record.truth = _ground_truth(rig, stop)
                if truth is not None:
                    max_slip = truth.slip_mm if max_slip is None else max(max_slip, truth.slip_mm)
                    dropped = dropped or truth.dropped
            if watchers.active:  # (none on an unobserved run: not even the call)
                watchers.call("on_tick", rig.clock.now(), state)
            if options.end_after_phase is not None:
                if state.phase == options.end_after_phase:
                    in_end_phase = True
                elif in_end_phase and state.fault is None and not state.safe_stopped:
                    ended_early = True
                    _halt(root, rig)
                    break
            if options.realtime and not rig.paced:
                lag = (rig.clock.now() - clock0) - (time.perf_counter() - wall0)
                if lag > 0:
                    time.sleep(lag)
    except KeyboardInterrupt:
        interrupted = True
        state.fail(stop.reason or "interrupted (Ctrl-C)")
        state.note("stopped at once (a forced stop): the tree was halted and the arm stopped")
        _halt(root, rig)
    if rig.tracker is not None and state.phase in holding | {"safe_stop"}:
        truth = _ground_truth(rig, stop)
        dropped = dropped or (truth is not None and truth.dropped)
    state.close_phases(rig.clock.now())
    stopped = interrupted or (root.status is not Status.SUCCESS and not ended_early)
    outcome = _judge(state, stopped, dropped, max_slip, doc.task.success.max_slip_mm)
    result = RunResult(
        task=doc.task.name,
        backend=rig.backend,
        fingertip=doc.task.fingertip,
        object=doc.task.object,
        mass_g=doc.task.mass_g,
        seed=doc.task.seed,
        outcome=outcome,
        reason=_reason(state, outcome),
        max_slip_mm=max_slip,
        sim_time_s=rig.clock.now() - clock0,
        wall_time_s=time.perf_counter() - wall0,
        ticks=ticks,
        pre_grasp=state.pre_grasp,
        shape_class=state.shape_class,
        phases=[{"name": p.name, "start_s": p.start_s - clock0,
                 "end_s": None if p.end_s is None else p.end_s - clock0} for p in state.phases],
        contact_events=[{"time_s": e.time_s - clock0, "finger": e.finger, "made": e.made}
                        for e in state.contact_events],
    )
    watchers.finish(result)
    return result


def _reason(state: GraspState, outcome: Outcome) -> str | None:
    """The first fault; for a safe stop on a fault also what the safe stop did, and later problems."""
    if outcome is Outcome.HELD:
        return None
    if outcome is not Outcome.ABORTED:
        return state.fault  # a grasp that failed: its reason as it always was (experiments keep it)
    parts = [state.fault or "aborted"]
    if state.safe_stop is not None:
        parts.append(f"safe stop: {state.safe_stop}")
    if state.problems:
        parts.append("also: " + "; ".join(state.problems))
    return " - ".join(parts)


def _ground_truth(rig: Rig, stop: StopRequest) -> GroundTruth | None:
    """The simulation's ground truth, or None (and the safe stop requested) when reading it raised."""
    assert rig.tracker is not None
    try:
        return rig.tracker.read()
    except Exception as exc:  # noqa: BLE001 - a broken tracker is a fault like a device's
        stop.request(f"object tracker: {describe(exc)}")
        return None


def _halt(root: py_trees.behaviour.Behaviour, rig: Rig) -> None:
    """Stop everything now: halting the tree cancels running motions."""
    root.stop(Status.INVALID)
    try:
        rig.arm.stop()
    except Exception:  # noqa: BLE001 - stopping must not raise over the reason we stop
        log.exception("stopping the arm failed")


def _judge(state: GraspState, stopped: bool, dropped: bool, max_slip: float | None, limit_mm: float) -> Outcome:
    if dropped or state.object_lost:
        if state.fault is None:
            state.fail("the object fell out of the hand")
        return Outcome.DROPPED
    if stopped or state.safe_stopped:
        return Outcome.ABORTED
    if max_slip is not None and max_slip > limit_mm:
        state.fail(f"slipped {max_slip:.1f} mm (criterion {limit_mm:g} mm)")
        return Outcome.SLIPPED
    return Outcome.HELD
