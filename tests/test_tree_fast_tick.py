"""trees.fast_tick.tick against py_trees' own tick_once on random trees.

Two copies of each random tree (Sequences and Selectors with and without memory,
Parallels under every policy, scripted leaves, a plain py_trees behaviour) are
ticked side by side, one each way; after every tick the log of every
initialise / update / terminate call, every node's status and every
composite's current child must be the same.
"""

from __future__ import annotations

import random
from typing import Any

import py_trees
from py_trees.common import ParallelPolicy, Status

from trees import fast_tick
from trees.leaves.base import Leaf

_OUTCOMES = [Status.RUNNING, Status.RUNNING, Status.SUCCESS, Status.FAILURE]


class _Scripted(Leaf):
    """Returns the status its script gives for its n-th update; logs every hook."""

    def __init__(self, name: str, script: list[Status], log: list[Any]) -> None:
        super().__init__(name=name)
        self.script, self.log, self.n = script, log, 0

    def initialise(self) -> None:
        self.log.append(("init", self.name))

    def update(self) -> Status:
        status = self.script[self.n % len(self.script)]
        self.n += 1
        self.log.append(("update", self.name, status))
        return status

    def terminate(self, new_status: Status) -> None:
        self.log.append(("term", self.name, new_status))


class _Plain(py_trees.behaviour.Behaviour):
    """A behaviour that is not a Leaf: ticked through its own generator."""

    def __init__(self, name: str, script: list[Status], log: list[Any]) -> None:
        super().__init__(name=name)
        self.script, self.log, self.n = script, log, 0

    def update(self) -> Status:
        status = self.script[self.n % len(self.script)]
        self.n += 1
        self.log.append(("plain", self.name, status))
        return status

    def terminate(self, new_status: Status) -> None:
        self.log.append(("term", self.name, new_status))


def _spec(rng: random.Random, depth: int, counter: list[int]) -> Any:
    """A random tree description (built twice, identically)."""
    counter[0] += 1
    name = f"n{counter[0]}"
    if depth == 0 or rng.random() < 0.3:
        kind = "plain" if rng.random() < 0.1 else "leaf"
        return (kind, name, [rng.choice(_OUTCOMES) for _ in range(rng.randint(1, 6))])
    kind = rng.choice(["seq", "seq_mem", "sel", "sel_mem", "par_all", "par_all_sync", "par_one",
                       "par_sel", "par_sel_sync"])
    children = [_spec(rng, depth - 1, counter) for _ in range(rng.randint(1, 4))]
    selected = sorted(rng.sample(range(len(children)), rng.randint(1, len(children))))
    return (kind, name, children, selected)


def _build(spec: Any, log: list[Any]) -> py_trees.behaviour.Behaviour:
    kind, name = spec[0], spec[1]
    if kind == "leaf":
        return _Scripted(name, spec[2], log)
    if kind == "plain":
        return _Plain(name, spec[2], log)
    children = [_build(c, log) for c in spec[2]]
    if kind.startswith("seq"):
        return py_trees.composites.Sequence(name, memory=kind.endswith("mem"), children=children)
    if kind.startswith("sel"):
        return py_trees.composites.Selector(name, memory=kind.endswith("mem"), children=children)
    if kind.startswith("par_all"):
        policy: Any = ParallelPolicy.SuccessOnAll(synchronise=kind.endswith("sync"))
    elif kind == "par_one":
        policy = ParallelPolicy.SuccessOnOne()
    else:
        policy = ParallelPolicy.SuccessOnSelected([children[i] for i in spec[3]], synchronise=kind.endswith("sync"))
    return py_trees.composites.Parallel(name, policy=policy, children=children)


def _snapshot(root: py_trees.behaviour.Behaviour) -> list[Any]:
    out = []
    for node in root.iterate():
        child = getattr(node, "current_child", None)
        out.append((node.name, node.status, None if child is None else child.name))
    return out


def test_fast_tick_matches_py_trees_tick_once_on_random_trees() -> None:
    rng = random.Random(11)
    for _ in range(400):
        spec = _spec(rng, rng.randint(1, 4), [0])
        log_a: list[Any] = []
        log_b: list[Any] = []
        a, b = _build(spec, log_a), _build(spec, log_b)
        for t in range(40):
            a.tick_once()
            fast_tick.tick(b)
            assert log_b == log_a, (spec, t)
            assert _snapshot(b) == _snapshot(a), (spec, t)
            if rng.random() < 0.05:  # a halt from outside, as the runner's safe-stop does
                a.stop(Status.INVALID)
                b.stop(Status.INVALID)
                assert log_b == log_a


def test_fast_tick_falls_back_to_generators_at_debug_level() -> None:
    log_a: list[Any] = []
    log_b: list[Any] = []
    spec = ("seq_mem", "root", [("leaf", "x", [Status.SUCCESS]), ("leaf", "y", [Status.RUNNING])], [0])
    a, b = _build(spec, log_a), _build(spec, log_b)
    old = py_trees.logging.level
    py_trees.logging.level = py_trees.logging.Level.DEBUG
    try:
        a.tick_once()
        fast_tick.tick(b)
    finally:
        py_trees.logging.level = old
    assert log_b == log_a and _snapshot(b) == _snapshot(a)
    assert b.status is Status.RUNNING
