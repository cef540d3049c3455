"""One tick of a whole tree by plain calls instead of py_trees' nested generators.

``tick(root)`` has the effect of ``root.tick_once()``: the same calls to each
behaviour's ``initialise``, ``update``, ``terminate`` and ``stop``, in the
same order, and the same ``status`` and ``current_child`` everywhere after.

Why: py_trees 2.x ticks a tree through nested generators — every node a
leaf yields is passed up through each composite above it, and each composite
formats a debug message per tick whether or not debug logging is on. The
tree ticks at 100 Hz with a supervised parallel, the task sequence, the
phase sequences and the guard's parallel above the running leaves, so that
relaying cost a few per cent of a simulated trial.

Why the effect is the same: in ``Sequence``, ``Selector`` and ``Parallel``
the work after each ``yield node`` happens only when ``node`` is the child
itself, and every behaviour in py_trees yields itself exactly once, as the
last thing its tick does (after setting its status); the nodes yielded
before it are only relayed. So ticking a child to its end and then looking
at its status is the composite's own logic. The functions below follow
py_trees 2.6's ``Sequence.tick``, ``Selector.tick`` and ``Parallel.tick``
statement by statement without the relaying and the debug messages, and
``Leaf.tick`` for the leaves; any other kind of behaviour (a decorator, a
py_trees leaf) is ticked by its own generator. With py_trees' logging at
DEBUG the whole tree is ticked the py_trees way, so its messages appear.
tests/test_tree_fast_tick.py ticks random trees both ways and compares every
call and status.
"""

from __future__ import annotations

import itertools
from typing import Any

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import ParallelPolicy, Status
from py_trees.composites import Parallel, Selector, Sequence

from trees.leaves.base import _STATUSES, Leaf

_RUNNING, _SUCCESS, _FAILURE, _INVALID = Status.RUNNING, Status.SUCCESS, Status.FAILURE, Status.INVALID


def tick(root: Behaviour) -> None:
    """``root.tick_once()`` (see the module docstring)."""
    if py_trees.logging.level is py_trees.logging.Level.DEBUG:
        root.tick_once()
        return
    _tick(root)


def _tick(node: Behaviour) -> None:
    kind = type(node)
    handler = _HANDLERS.get(kind)
    if handler is None:
        handler = _handler_for(kind)
        _HANDLERS[kind] = handler
    handler(node)


def _handler_for(kind: type) -> Any:
    # Exact py_trees classes only for the composites: a subclass may override tick.
    if kind is Sequence:
        return _sequence
    if kind is Selector:
        return _selector
    if kind is Parallel:
        return _parallel
    if issubclass(kind, Leaf) and kind.tick is Leaf.tick:
        return _leaf
    return _generator


def _generator(node: Behaviour) -> None:
    for _ in node.tick():
        pass


def _leaf(node: Leaf) -> None:
    """``Leaf.tick``."""
    if node.status != _RUNNING:
        node.initialise()
    new_status = node.update()
    if new_status not in _STATUSES:
        node.logger.error(f"A behaviour returned an invalid status, setting to INVALID [{new_status}][{node.name}]")
        new_status = _INVALID
    if new_status != _RUNNING:
        node.stop(new_status)
    node.status = new_status


def _sequence(node: Sequence) -> None:
    """py_trees 2.6 ``Sequence.tick``."""
    children = node.children
    index = 0
    if node.status != _RUNNING:
        node.current_child = children[0] if children else None
        for child in children:
            if child.status != _INVALID:
                child.stop(_INVALID)
        node.initialise()
    elif node.memory and node.current_child is not None:
        index = children.index(node.current_child)
    else:
        node.current_child = children[0] if children else None
    if not children:
        node.current_child = None
        node.stop(_SUCCESS)
        return
    for child in itertools.islice(children, index, None):
        _tick(child)
        if child.status != _SUCCESS:
            if not node.memory:
                for later in itertools.islice(children, index + 1, None):
                    if later.status != _INVALID:
                        later.stop(_INVALID)
            if child.status != _RUNNING:
                node.stop(child.status)
            else:
                node.status = child.status
            return
        try:
            node.current_child = children[index + 1]
            index += 1
        except IndexError:
            pass
    node.stop(_SUCCESS)


def _selector(node: Selector) -> None:
    """py_trees 2.6 ``Selector.tick``."""
    children = node.children
    if node.status != _RUNNING:
        node.current_child = children[0] if children else None
        node.initialise()
    if not children:
        node.current_child = None
        node.stop(_FAILURE)
        return
    if node.memory:
        assert node.current_child is not None
        index = children.index(node.current_child)
        for child in itertools.islice(children, None, index):
            if child.status != _INVALID:
                child.stop(_INVALID)
    else:
        index = 0
    previous = node.current_child
    for child in itertools.islice(children, index, None):
        _tick(child)
        if child.status == _RUNNING or child.status == _SUCCESS:
            node.current_child = child
            if previous is None or previous != node.current_child:
                passed = False
                for other in children:
                    if passed and other.status != _INVALID:
                        other.stop(_INVALID)
                    passed = True if other == node.current_child else passed
            if child.status == _SUCCESS:
                node.stop(child.status)
            else:
                node.status = child.status
            return
    node.stop(_FAILURE)
    try:
        node.current_child = children[-1]
    except IndexError:
        node.current_child = None


def _parallel(node: Parallel) -> None:
    """py_trees 2.6 ``Parallel.tick``."""
    node.validate_policy_configuration()
    children = node.children
    if node.status != _RUNNING:
        for child in children:
            if child.status != _INVALID:
                child.stop(_INVALID)
        node.current_child = None
        node.initialise()
    if not children:
        node.current_child = None
        node.stop(_SUCCESS)
        return
    policy = node.policy
    for child in children:
        if policy.synchronise and child.status == _SUCCESS:
            continue
        _tick(child)
    new_status = _RUNNING
    node.current_child = children[-1]
    failed = next((child for child in children if child.status == _FAILURE), None)
    if failed is not None:
        node.current_child = failed
        new_status = _FAILURE
    elif isinstance(policy, ParallelPolicy.SuccessOnAll):
        if all(c.status == _SUCCESS for c in children):
            new_status = _SUCCESS
            node.current_child = children[-1]
    elif isinstance(policy, ParallelPolicy.SuccessOnOne):
        for child in reversed(children):
            if child.status == _SUCCESS:
                new_status = _SUCCESS
                node.current_child = child
                break
    elif isinstance(policy, ParallelPolicy.SuccessOnSelected):
        if all(c.status == _SUCCESS for c in policy.children):
            new_status = _SUCCESS
            node.current_child = policy.children[-1]
    else:
        raise RuntimeError(f"this parallel has been configured with an unrecognised policy [{type(policy)}]")
    if new_status != _RUNNING:
        node.stop(new_status)
    node.status = new_status


_HANDLERS: dict[type, Any] = {}
