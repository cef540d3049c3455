"""``TreeStatusEncoder`` writes the checking encoder's bytes for tree statuses whose nodes change
(names, feedback and phases of every length mod 4, non-ASCII text, no nodes), and refuses what
the checking encoder refuses."""

from __future__ import annotations

import numpy as np
import pytest

from app.recording import messages as m
from app.recording.cdr import MessageValidationError, compile_encoder
from app.recording.tree_status import TreeStatusEncoder

STATUSES = ["INVALID", "RUNNING", "SUCCESS", "FAILURE"]


def _message(rng: np.random.Generator, n: int, tick: int) -> dict:
    def text(most: int) -> str:
        return "".join(rng.choice(list("abcxyzé°_ 0123"), int(rng.integers(0, most))))

    nodes = [{"name": f"node{k}" + "x" * (k % 5), "type": ["Sequence", "Fallback", "MoveHand"][k % 3],
              "parent": k - 1, "status": STATUSES[int(rng.integers(0, 4))],
              "feedback": text(9) if rng.random() < 0.3 else ""} for k in range(n)]
    return {"header": {"stamp": {"sec": tick // 100, "nanosec": tick * 7}, "frame_id": "tree"[:1 + tick % 4]},
            "tick": tick, "phase": text(7), "fault": text(3), "nodes": nodes}


def test_the_same_bytes_as_the_checking_encoder() -> None:
    encode = compile_encoder(m.TREE_STATUS, m.SCHEMAS[m.TREE_STATUS])
    fast = TreeStatusEncoder(encode)
    rng = np.random.default_rng(11)
    for tick in range(300):
        msg = _message(rng, int(rng.integers(0, 40)), tick)
        assert fast.encode(msg) == encode(msg), tick


def test_a_node_the_checking_encoder_refuses_is_refused() -> None:
    encode = compile_encoder(m.TREE_STATUS, m.SCHEMAS[m.TREE_STATUS])
    fast = TreeStatusEncoder(encode)
    msg = _message(np.random.default_rng(2), 5, 1)
    fast.encode(msg)
    msg["nodes"][3]["status"] = 3
    with pytest.raises(MessageValidationError, match="status"):
        fast.encode(msg)
