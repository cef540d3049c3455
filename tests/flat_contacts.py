"""Per-frame skin contacts packed the way ``SkinLog.take`` hands them over, for ``wts.frames_from``,
and back (``batches``).

The batched WTS-FT frames are checked against the per-frame model on synthetic contacts
(tests/test_sim_batched_frames.py), and bench/bench_twins.py feeds per-frame reads (no
``SkinLog``) to the batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drivers.sim.skin import EMPTY, FlatContacts, SkinContacts


def flat_contacts(batches: Sequence[Sequence[SkinContacts]]) -> FlatContacts:
    """``batches[skin][frame]`` (every skin the same number of frames) as one ``FlatContacts``."""
    n_frames = len(batches[0])
    assert all(len(b) == n_frames for b in batches), "every skin has one entry per frame"
    touched = [(s * n_frames + f, c) for s, batch in enumerate(batches) for f, c in enumerate(batch)
               if c.force_n.size]
    rows = np.repeat([r for r, _ in touched], [c.force_n.size for _, c in touched]).astype(np.int64)

    def joined(name: str, empty: np.ndarray) -> np.ndarray:
        return np.concatenate([getattr(c, name) for _, c in touched]) if touched else empty

    return FlatContacts(n_frames, len(batches), rows, joined("pos", np.zeros((0, 3))),
                        joined("normal", np.zeros((0, 3))), joined("force_n", np.zeros(0)),
                        joined("slip_m_s", np.zeros(0)), joined("other", np.zeros(0, dtype=int)))


def batches(contacts: FlatContacts) -> list[list[SkinContacts]]:
    """Per skin, one ``SkinContacts`` per frame (views of the flat arrays): ``flat_contacts`` undone."""
    out = [[EMPTY] * contacts.n_frames for _ in range(contacts.n_skins)]
    if contacts.row.size == 0:
        return out
    counts = np.bincount(contacts.row, minlength=contacts.n_frames * contacts.n_skins).tolist()
    lo = 0
    for r, n in enumerate(counts):
        if n:
            hi = lo + n
            out[r // contacts.n_frames][r % contacts.n_frames] = SkinContacts(
                contacts.pos[lo:hi], contacts.normal[lo:hi], contacts.force_n[lo:hi], contacts.slip_m_s[lo:hi],
                contacts.other[lo:hi])
            lo = hi
    return out
