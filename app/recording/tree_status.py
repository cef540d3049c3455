"""``TreeStatusEncoder``: ``/graspapp/tree`` messages from node entries encoded once.

A tree status lists every node (name, type, parent, status, feedback); between two messages
most nodes keep their status and feedback. Every field of a node entry is a string or an int32,
so an entry starts at an offset of 0 mod 4 and its bytes do not depend on where it lies: each
distinct entry is encoded once by the checking encoder (as the only node of a message) and the
message is its head, the node count and the entries, padded to 4 between them, as the checking
encoder writes it (tests/test_recording_tree_status.py compares the bytes).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

_MAX_ENTRIES = 4096
"""Entries kept (feedback texts that change all the time would otherwise grow the cache)."""


class TreeStatusEncoder:
    """``encode(msg)`` equals ``encoder(msg)`` (the checking encoder) for a ``graspapp_msgs/TreeStatus``
    message whose nodes have the five fields; a node is looked up by their values (and the
    parent's type), so an entry is checked when it is first seen."""

    def __init__(self, encoder: Callable[[dict[str, Any]], bytes]) -> None:
        self._encode = encoder
        self._entries: dict[tuple, tuple[bytes, int]] = {}  # node's fields -> (bytes padded to 4, padding)

    def encode(self, msg: dict[str, Any]) -> bytes:
        nodes = msg["nodes"]
        head = self._encode({**msg, "nodes": []})  # validated; ends with the node count (0)
        if not nodes:
            return head
        entries, cache = [], self._entries
        for node in nodes:
            key = (node["name"], node["type"], node["parent"], type(node["parent"]), node["status"], node["feedback"])
            entry = cache.get(key)
            if entry is None:
                if len(cache) >= _MAX_ENTRIES:
                    cache.clear()
                data = self._encode({**msg, "nodes": [node]})[len(head):]
                pad = -len(data) % 4
                entry = cache[key] = (data + bytes(pad), pad)
            entries.append(entry[0])
        data = b"".join([head[:-4], struct.pack("<I", len(nodes)), *entries])
        return data[:len(data) - entry[1]]  # no padding after the last entry
