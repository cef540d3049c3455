"""One pull of the slip test in the simulated world (the worker's job).

The task's tree runs pick-up, grasp and lift as usual, then the wait that
holds the object still (``slip.pull_overrides``). When that wait begins the
object is pulled down (world −z, along the bottle's axis) by an external
force on its body (``data.xfrc_applied``), and the tree keeps ticking: the
grasp guard acts as in any held step (a finger that loses contact closes
again at Kp2). Each level of the staircase is reached by a linear ramp of
``ramp_s`` and held ``hold_s``, and the slip is read at its end from the
world's ground truth, taking the object's pose in the hand when the pull
began as zero. The pull ends at the first level where the object is dropped
or pulled ``PULLED_OUT_MM`` out of the grasp.
"""

from __future__ import annotations

import time

import numpy as np

from app.experiments.trials import Trial, TrialRecord
from app.runner import rig_spec
from app.task_loader import load_task
from trees.builder import build_tree
from trees.steps_model import StepKind

PULLED_OUT_MM = 40.0
"""Slip beyond this (mm) means the object has been pulled out of the grasp."""
LIFT_TIMEOUT_S = 60.0


def run_trial(trial: Trial) -> TrialRecord:
    from drivers.sim.rig import open_world  # the sim backend, imported in the worker that needs it

    wall0 = time.perf_counter()
    overrides = {**dict(trial.overrides), "task.fingertip": trial.fingertip, "task.seed": trial.seed}
    loaded = load_task(trial.task_path, overrides=overrides)
    spec = rig_spec(loaded)
    rig, world = open_world(spec)
    forces = [float(f) for f in trial.param("forces_n")]
    hold_s, ramp_s = float(trial.param("hold_s", 0.5)), float(trial.param("ramp_s", 0.25))

    def record(outcome: str, reason: str | None, levels: list[float], slips: list[float | None],
               dropped_at: float | None) -> TrialRecord:
        reached = [s for s in slips if s is not None]
        return TrialRecord("slip", loaded.document.task.object, trial.fingertip, trial.level, trial.rep, trial.seed,
                           outcome, max_slip_mm=max(reached) if reached else None, reason=reason,
                           sim_time_s=rig.clock.now(), wall_time_s=time.perf_counter() - wall0,
                           extra={"forces_n": levels, "slip_mm": slips, "dropped_at_n": dropped_at})

    try:
        compiled = build_tree(loaded.document, rig, tick_s=spec.tick_s)
        root, state = compiled.root, compiled.state
        pull = compiled.plan.pull_step()
        if pull is None:
            return record("aborted", "the task holds nothing after its lift: the pull needs a lifted object", [], [],
                          None)
        if pull.kind is not StepKind.WAIT:
            return record("aborted", f"the task's step after its lift is {pull.kind.value!r}: the pull needs the "
                          "object held still (a wait)", [], [], None)
        while state.phase != pull.phase:
            if state.fault is not None or rig.clock.now() > LIFT_TIMEOUT_S:
                return record("aborted", state.fault or "the lift did not finish", [], [], None)
            rig.advance(spec.tick_s)
            root.tick_once()
        assert rig.tracker is not None
        truth = rig.tracker.read()
        if truth.dropped:
            return record("aborted", "the object was lost before the pull", [], [], None)
        rig.tracker.mark_grasp_closed()  # slip is measured from the pose at the start of the pull
        body = world.h.object_body
        levels: list[float] = []
        slips: list[float | None] = []
        previous = 0.0
        for force in forces:
            ramp_ticks = max(1, int(round(ramp_s / spec.tick_s)))
            hold_ticks = max(1, int(round(hold_s / spec.tick_s)))
            for i in range(ramp_ticks + hold_ticks):
                frac = min(1.0, (i + 1) / ramp_ticks)
                world.data.xfrc_applied[body] = np.array([0.0, 0.0, -(previous + frac * (force - previous)),
                                                          0.0, 0.0, 0.0])
                rig.advance(spec.tick_s)
                root.tick_once()
            if state.phase != pull.phase and state.fault is None:
                return record("aborted", f"the task's {pull.phase} ended before the pull did (make it longer)",
                              levels, slips, None)
            truth = rig.tracker.read()
            levels.append(force)
            if truth.dropped or truth.slip_mm > PULLED_OUT_MM:
                slips.append(None)
                return record("ok", None, levels, slips, force)
            slips.append(truth.slip_mm)
            previous = force
        return record("ok", None, levels, slips, None)
    finally:
        rig.close()
