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
from trees.numerics.filters import biotac_slots, lowpass


class ContactDetector:
    """Turns fingertip frames into activations (fraction of full scale) and C.

    BioTac: eq. 1 runs on each counted sensor; with ``adapt_out_of_contact``
    the reference of a finger in contact is frozen, so Ā = |A − r| keeps a
    steady press detected. WTS-FT: the cell counts themselves, no filter.
    """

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
        self.adapt_out_of_contact = adapt_out_of_contact
        if self.kind is FingertipKind.BIOTAC_SP:
            if filter_p is None:
                raise ValueError("the BioTac SP needs its filter constant P")
            self.p = float(filter_p)
            self._slots: np.ndarray | None = biotac_slots(list(channels))
        else:
            self._slots = None
        n = len(self._slots) if self._slots is not None else 32
        self.reference = np.zeros((len(FINGERS), n))
        """Eq. 1's A per finger and sensor (raw counts); unused for the WTS-FT."""
        self._started = np.zeros(len(FINGERS), dtype=bool)
        self.contact = np.zeros(len(FINGERS), dtype=bool)
        self._activation = np.zeros((len(FINGERS), n))

    @property
    def activation(self) -> dict[str, np.ndarray]:
        """Per finger, each counted sensor's activation as a fraction of full scale."""
        return {f: self._activation[k] for k, f in enumerate(FINGERS)}

    def update(self, frames: Mapping[str, Sequence[FingertipFrame]]) -> np.ndarray:
        """Feed the frames that arrived since the last call; returns C (3, bool).

        A finger with no new frame keeps its previous activation and contact.
        """
        batches = [frames.get(f) or () for f in FINGERS]
        if all(len(b) == 1 for b in batches):
            raw = np.stack([b[0].values for b in batches])  # the common case: one frame each
            self._update_rows(raw if self._slots is None else raw[:, self._slots])
        else:
            for k, batch in enumerate(batches):
                if batch:
                    # The WTS-FT needs only the newest frame: no need to stack the others.
                    rows = batch[-1:] if self._slots is None else batch
                    self._update_finger(k, np.stack([f.values for f in rows]))
        return self.contact.copy()

    def _update_rows(self, raw: np.ndarray) -> None:
        """One new sample for every finger (raw: (3, n) counted sensors)."""
        raw = raw.astype(np.float64)
        if self._slots is None:
            counts = raw
        else:
            fresh = ~self._started
            self.reference[fresh] = raw[fresh]
            self._started[:] = True
            adapting = ~self.contact if self.adapt_out_of_contact else np.ones(3, dtype=bool)
            filtered = self.p * self.reference + (1.0 - self.p) * raw
            self.reference = np.where(adapting[:, None], filtered, self.reference)
            counts = np.abs(self.reference - raw)
        self._activation = counts / self.full_scale
        self.contact = contact_from_activation(self._activation, self.zeta, self.psi)

    def _update_finger(self, k: int, raw: np.ndarray) -> None:
        """Several (or one) new samples for finger k (raw: (m, 54 or 32))."""
        if self._slots is None:
            counts = raw[-1].astype(np.float64)  # the newest frame only (no filter state)
        else:
            raw = raw[:, self._slots].astype(np.float64)
            if not self._started[k]:
                self.reference[k] = raw[0]
                self._started[k] = True
            if self.contact[k] and self.adapt_out_of_contact:
                counts = np.abs(self.reference[k] - raw[-1])
            else:
                self.reference[k] = lowpass(self.reference[k], raw, self.p)[-1]
                counts = np.abs(self.reference[k] - raw[-1])
        self._activation[k] = counts / self.full_scale
        self.contact[k] = bool(contact_from_activation(self._activation[k], self.zeta, self.psi))
