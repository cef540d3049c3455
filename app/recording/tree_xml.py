"""The behaviour tree as viewers outside py_trees read it: BehaviorTree.CPP v4 XML and
nav2 ``BehaviorTreeLog`` status changes.

The XML (``<root BTCPP_format="4">``) names every node with its py_trees name and a ``_uid``
(1, 2, … in pre-order, the order ``recorder._preorder`` lists them); composites are written as
BT.CPP's built-in nodes (a py_trees ``Selector`` is BT.CPP's ``Fallback``), everything else as
a node of its own class, declared in ``<TreeNodesModel>`` (as an ``Action``, ``Condition`` or
``Decorator``). Foxglove's behaviour-tree panel and Groot2 draw it; the status log names
nodes by the same uid and name. py_trees ``INVALID`` is BT.CPP's ``IDLE``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

import py_trees
from py_trees.common import Status

BT_STATUS = {Status.INVALID: "IDLE", Status.RUNNING: "RUNNING", Status.SUCCESS: "SUCCESS",
             Status.FAILURE: "FAILURE"}
"""py_trees status -> the status names of BehaviorTree.CPP and nav2's log."""

_COMPOSITES = {py_trees.composites.Sequence: "Sequence", py_trees.composites.Selector: "Fallback",
               py_trees.composites.Parallel: "Parallel"}


def _tag(node: py_trees.behaviour.Behaviour) -> tuple[str, str | None]:
    """(XML tag, TreeNodesModel kind or None for a BT.CPP built-in)."""
    for cls, tag in _COMPOSITES.items():
        if isinstance(node, cls):
            return tag, None
    if isinstance(node, py_trees.decorators.Decorator):
        return type(node).__name__, "Decorator"
    if isinstance(node, py_trees.composites.Composite):
        return type(node).__name__, "Control"
    # A leaf that only checks (py_trees convention: no device is commanded) is a Condition.
    kind = "Condition" if type(node).__name__.endswith(("Requested", "Condition", "Check")) else "Action"
    return type(node).__name__, kind


def tree_xml(root: py_trees.behaviour.Behaviour, nodes: Sequence[py_trees.behaviour.Behaviour],
             tree_id: str) -> str:
    """BT.CPP v4 XML of the tree; ``nodes`` is the pre-order list whose index + 1 is each ``_uid``."""
    uid = {id(n): i + 1 for i, n in enumerate(nodes)}
    doc = ET.Element("root", {"BTCPP_format": "4", "main_tree_to_execute": tree_id})
    tree = ET.SubElement(doc, "BehaviorTree", {"ID": tree_id})
    models: dict[str, str] = {}

    def add(parent: ET.Element, node: py_trees.behaviour.Behaviour) -> None:
        tag, kind = _tag(node)
        attrs = {"name": node.name, "_uid": str(uid[id(node)])}
        if isinstance(node, py_trees.composites.Parallel):
            # BT.CPP's thresholds: how many children must succeed (-1: all); ours comes from the policy.
            policy = node.policy
            selected = getattr(policy, "children", None)
            attrs["success_count"] = "-1" if isinstance(policy, py_trees.common.ParallelPolicy.SuccessOnAll) else (
                str(len(selected)) if selected else "1")
            attrs["failure_count"] = "1"
        element = ET.SubElement(parent, tag, attrs)
        if kind is not None:
            models.setdefault(tag, kind)
        for child in node.children:
            add(element, child)

    add(tree, root)
    model = ET.SubElement(doc, "TreeNodesModel")
    for tag, kind in sorted(models.items()):
        ET.SubElement(model, kind, {"ID": tag})
    ET.indent(doc)
    return ET.tostring(doc, encoding="unicode") + "\n"
