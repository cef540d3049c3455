"""``Leaf.tick`` (the leaves' lean tick) must behave as py_trees' ``Behaviour.tick``: the same
initialise / update / terminate calls, statuses and yields, alone and inside composites,
including an invalid status from ``update`` and a halt from outside."""

from __future__ import annotations

from typing import Any

import py_trees
import pytest
from py_trees.common import ParallelPolicy, Status

from trees.leaves.base import Leaf

_SCRIPT: list[Any] = [Status.RUNNING, Status.RUNNING, Status.SUCCESS, Status.RUNNING, Status.FAILURE, "bogus",
                      None, Status.RUNNING, Status.INVALID, Status.SUCCESS, Status.RUNNING]


def _scripted(base: type, name: str, script: list[Any], log: list[tuple]) -> py_trees.behaviour.Behaviour:
    class Scripted(base):  # type: ignore[misc, valid-type]
        def __init__(self) -> None:
            super().__init__(name=name)
            self.i = 0

        def initialise(self) -> None:
            log.append((name, "initialise", self.status))

        def update(self) -> Any:
            status = script[self.i % len(script)]
            self.i += 1
            log.append((name, "update", status))
            return status

        def terminate(self, new_status: Status) -> None:
            log.append((name, "terminate", self.status, new_status))

    return Scripted()


def _run(base: type, shape: str) -> list[tuple]:
    log: list[tuple] = []
    a = _scripted(base, "a", _SCRIPT, log)
    b = _scripted(base, "b", _SCRIPT[3:] + _SCRIPT[:3], log)
    c = _scripted(base, "c", list(reversed(_SCRIPT)), log)
    if shape == "leaf":
        root = a
    elif shape == "sequence":
        root = py_trees.composites.Sequence("s", memory=True, children=[a, b, c])
    elif shape == "parallel":
        root = py_trees.composites.Parallel("p", policy=ParallelPolicy.SuccessOnSelected([c], synchronise=False),
                                            children=[a, b, c])
    else:
        root = py_trees.composites.Selector("sel", memory=True, children=[
            py_trees.composites.Parallel("p", policy=ParallelPolicy.SuccessOnAll(synchronise=True),
                                         children=[a, b]), c])
    for tick in range(25):
        yielded = [n.name for n in root.tick()]
        log.append(("tick", tick, yielded, [(n.name, n.status) for n in root.iterate()]))
        if tick == 12:
            root.stop(Status.INVALID)  # a halt from outside (the runner's safe-stop path)
            log.append(("halted", [(n.name, n.status) for n in root.iterate()]))
    return log


@pytest.mark.parametrize("shape", ["leaf", "sequence", "parallel", "selector"])
def test_leaf_ticks_as_a_py_trees_behaviour(shape: str) -> None:
    want = _run(py_trees.behaviour.Behaviour, shape)
    got = _run(Leaf, shape)
    assert got == want
    assert any(e[1] == "terminate" for e in want) and any(e[1] == "initialise" for e in want)
    assert any(e[0] == "tick" and e[2] for e in want)
