"""Speed of the simulated world: a full can_850g trial against bare physics stepping.

    python bench/bench_sim.py [--task tasks/can_850g.yaml] [--fingertip biotac_sp|wts_ft] [--cpu]

Runs the whole task through graspapp's runner (tree, rig, sensors) on the
``sim`` backend and prints, all measured in this run:

- simulated seconds per wall second of the trial (goal ≥ 20× real time);
- the trial's wall time per simulated second against a bare ``mj_step``
  loop on the same model, stepped from the state the trial had when the
  shake began (object in hand, same contacts, and the controls it had then)
  for as many simulated seconds (goal ≤ 2×); how much of the trial was
  spent inside MuJoCo, and the rig's own cost (``advance``: physics, sensor
  models, drivers) against the MuJoCo time inside it — the part of the
  overhead this backend owns.

Until the speed branch the bare loop ran with the trial's *final* controls
(hand open after the release), so the object fell out and each step cost
about half of a step with the object held (≈ 22 against ≈ 48 µs): the old
trial/bare ratios (5.1× BioTac, 11× WTS) were measured against that cheaper
baseline.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.runner import rig_spec, run_task  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.fingertips.registry import fingertip_names  # noqa: E402
from drivers.sim import rig as sim_rig  # noqa: E402
from drivers.sim.rig import open_world  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class _Snapshot:
    """Keeps the physics state from the first tick of the shake."""

    def __init__(self, world: sim_rig.SimWorld) -> None:
        self.world = world
        self.state: np.ndarray | None = None
        self.ctrl: np.ndarray | None = None

    def on_start(self, *_: object) -> None:
        pass

    def on_tick(self, now_s: float, state: object) -> None:
        if self.state is None and getattr(state, "phase", None) == "shake":
            m, d = self.world.model, self.world.data
            self.state = np.zeros(mujoco.mj_stateSize(m, _STATE))
            mujoco.mj_getState(m, d, self.state, _STATE)
            # The controls too (not part of the integration state): with the trial's final
            # controls the hand opens and drops the object, and the bare loop gets cheaper.
            self.ctrl = d.ctrl.copy()

    def on_finish(self, _: object) -> None:
        pass


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default=str(REPO / "tasks" / "can_850g.yaml"))
    parser.add_argument("--fingertip", choices=fingertip_names(), default=None)
    parser.add_argument("--cpu", action="store_true",
                        help="time the process's CPU time instead of wall time (steadier on shared cores)")
    args = parser.parse_args()
    clock = time.process_time if args.cpu else time.perf_counter
    overrides = {"task.fingertip": args.fingertip} if args.fingertip else None
    loaded = load_task(args.task, overrides)
    rig, world = open_world(rig_spec(loaded))

    # Count the time spent inside MuJoCo during the trial.
    inner = {"s": 0.0}
    step = mujoco.mj_step

    def timed_step(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        t0 = clock()
        step(m, d, nstep=nstep)
        inner["s"] += clock() - t0

    sim_rig.mujoco.mj_step = timed_step  # type: ignore[assignment]
    # And the time spent in the rig (physics, sensors, hand, arm), without the tree.
    advance = rig.advance_fn
    in_rig = {"s": 0.0}

    def timed_advance(dt: float) -> None:
        t0 = clock()
        assert advance is not None
        advance(dt)
        in_rig["s"] += clock() - t0

    rig.advance_fn = timed_advance
    snapshot = _Snapshot(world)
    try:
        t0 = clock()
        result = run_task(loaded, rig=rig, observers=[snapshot])
        wall = clock() - t0
    finally:
        sim_rig.mujoco.mj_step = step  # type: ignore[assignment]
    sim_s = result.sim_time_s
    print(f"trial: {loaded.document.task.name} ({world.kind}), outcome {result.outcome.value}, "
          f"max slip {result.max_slip_mm if result.max_slip_mm is not None else float('nan'):.1f} mm")
    timed = "CPU" if args.cpu else "wall"
    print(f"  {sim_s:.1f} s simulated in {wall:.2f} s {timed}: {sim_s / wall:.1f}x real time (goal >= 20x)")
    print(f"  inside mj_step: {inner['s']:.2f} s ({100 * inner['s'] / wall:.0f} % of the trial); "
          f"in the rig (physics + sensor models + drivers): {in_rig['s']:.2f} s, "
          f"{in_rig['s'] / inner['s']:.2f}x its mj_step time; the rest is the tree and runner")

    if snapshot.state is None:
        print("  (the trial never reached the shake: no bare-stepping baseline)")
        return 0
    m, d = world.model, mujoco.MjData(world.model)
    mujoco.mj_setState(m, d, snapshot.state, _STATE)
    d.ctrl[:] = snapshot.ctrl
    n = int(round(sim_s / m.opt.timestep))
    t0 = clock()
    for _ in range(n):
        step(m, d)
    bare = clock() - t0
    print(f"bare mj_step loop, same model, {n} steps from the shake's first state: {bare:.2f} s")
    print(f"  trial / bare: {wall / bare:.2f}x (goal <= 2x); (trial - bare) / tick: "
          f"{(wall - bare) / result.ticks * 1e6:.0f} us over {result.ticks} ticks (the non-physics cost of a tick)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
