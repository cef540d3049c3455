"""Contact detection for the three fingertips of one type, frame by frame.

Stateful only where the spec is: the BioTac's eq. 1 reference per finger.
The same detector runs in the tree and in ``graspapp replay``, so a replay
with the recorded settings reproduces the recorded contact vector.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from drivers.base import FINGERS, FingertipFrame, FingertipKind
from trees.numerics.contact import contact_from_activation
from trees.numerics.filters import BiotacActivation, biotac_slots


class ContactDetector:
    """Turns fingertip frames into activations (fraction of full scale) and C."""

    def __init__(
        self,
        kind: FingertipKind,
        *,
        zeta: float,
        psi: int,
        channels: Sequence[str],
        full_scale_counts: float,
        filter_p: float | None = None,
        adapt_out_of_contact: bool = True,
    ) -> None:
        self.kind = FingertipKind(kind)
        self.zeta, self.psi, self.full_scale = zeta, psi, float(full_scale_counts)
        if self.kind is FingertipKind.BIOTAC_SP:
            if filter_p is None:
                raise ValueError("the BioTac SP needs its filter constant P")
            self._slots: np.ndarray | None = biotac_slots(list(channels))
            self._filters = {f: BiotacActivation(filter_p, adapt_out_of_contact) for f in FINGERS}
        else:
            self._slots = None
        n = len(self._slots) if self._slots is not None else 32
        self.contact = np.zeros(len(FINGERS), dtype=bool)
        self.activation = {f: np.zeros(n) for f in FINGERS}

    def update(self, frames: Mapping[str, Sequence[FingertipFrame]]) -> np.ndarray:
        """Feed the frames that arrived since the last call; returns C (3, bool).

        A finger with no new frame keeps its previous activation and contact.
        """
        for k, finger in enumerate(FINGERS):
            batch = frames.get(finger)
            if not batch:
                continue
            raw = np.stack([f.values for f in batch])
            if self._slots is not None:
                counts = self._filters[finger].update(raw[:, self._slots], bool(self.contact[k]))
            else:
                counts = raw[-1].astype(np.float64)
            self.activation[finger] = counts / self.full_scale
            self.contact[k] = bool(contact_from_activation(self.activation[finger], self.zeta, self.psi))
        return self.contact.copy()
