"""Benchmarks of the core: tree tick cost and contact-detection throughput.

    python bench/bench_tree.py

Prints ratios measured in this run (no absolute targets: machines differ):
- the compiled can_850g tree's tick cost (during the shake, all guards
  active) against a bare py_trees tree with the same node count; goal ≤ 1.25×;
- contact detection in fingertip frames/s against the need of three BioTacs
  (3 × 4.4 kHz); goal ≥ 10×.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import py_trees
from py_trees.common import ParallelPolicy

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.task_loader import load_task  # noqa: E402
from drivers.base import FINGERS, FingertipFrame  # noqa: E402
from drivers.fingertips.registry import fingertip_type, study_fingertips  # noqa: E402
from drivers.stub import StubWorld, open_stub_rig  # noqa: E402
from trees.builder import build_tree, detector_for  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def count_nodes(root: py_trees.behaviour.Behaviour) -> int:
    return sum(1 for _ in root.iterate())


def compiled_tick_cost(ticks: int) -> tuple[float, int]:
    """Seconds per tick of the compiled tree while shaking (rig stepping excluded)."""
    loaded = load_task(REPO / "tasks" / "can_850g.yaml")
    world = StubWorld()
    rig = open_stub_rig(world)
    compiled = build_tree(loaded.document, rig)
    root, state = compiled.root, compiled.state
    while state.phase != "shake":
        rig.advance(0.01)
        root.tick_once()
    spent = 0.0
    for _ in range(ticks):
        rig.advance(0.01)
        t0 = time.perf_counter()
        root.tick_once()
        spent += time.perf_counter() - t0
    assert state.phase == "shake", "the shake ended during the measurement"
    return spent / ticks, count_nodes(root)


def bare_tick_cost(n_nodes: int, ticks: int) -> float:
    """Seconds per tick of a bare tree of ``n_nodes``: a parallel of running leaves."""
    leaves = [py_trees.behaviours.Running(name=f"leaf {i}") for i in range(n_nodes - 1)]
    root = py_trees.composites.Parallel(name="root", policy=ParallelPolicy.SuccessOnAll(), children=leaves)
    t0 = time.perf_counter()
    for _ in range(ticks):
        root.tick_once()
    return (time.perf_counter() - t0) / ticks


def detection_throughput(kind: str, batch: int, seconds: float = 1.0) -> float:
    """Fingertip frames per second through the tree's ContactDetector."""
    loaded = load_task(REPO / "tasks" / "can_850g.yaml", overrides={"task.fingertip": kind})
    detector = detector_for(loaded.document)
    n = len(fingertip_type(kind).frame_words)
    rng = np.random.default_rng(0)
    values = rng.integers(2000, 3000, (batch, n)).astype(np.uint16)
    frames = {f: [FingertipFrame(f, kind, values[i], 0.0, 0.0) for i in range(batch)] for f in FINGERS}
    done, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        detector.update(frames)
        done += batch * len(FINGERS)
    return done / (time.perf_counter() - t0)


def main() -> None:
    ticks = 2000
    compiled, nodes = compiled_tick_cost(ticks)
    bare = bare_tick_cost(nodes, ticks)
    print(f"tree tick: compiled {compiled * 1e6:.1f} us, bare py_trees ({nodes} nodes) {bare * 1e6:.1f} us, "
          f"ratio {compiled / bare:.2f}x (goal <= 1.25x)")
    need = 3 * 4400.0
    for kind in study_fingertips():
        for batch in (1, 44):
            rate = detection_throughput(kind, batch)
            print(f"contact detection {kind:9s} batch {batch:2d}: {rate:,.0f} frames/s = "
                  f"{rate / need:.1f}x the need of three BioTacs (3 x 4.4 kHz; goal >= 10x)")


if __name__ == "__main__":
    main()
