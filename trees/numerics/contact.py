"""Contact detection: from per-sensor activations to the contact vector C.

    Θj = 1 if θj ≥ ζ else 0          C[k] = 1 if Σj Θj ≥ ψ else 0

Activations θ are fractions of the fingertip type's full scale, so ζ means
the same for every type (the study used about 30 %).
"""

from __future__ import annotations

import numpy as np


def activated(activation: np.ndarray, zeta: float) -> np.ndarray:
    """Θ: which sensors are at or above the threshold ζ (same shape, bool)."""
    return np.asarray(activation) >= zeta


def contact_from_activation(activation: np.ndarray, zeta: float, psi: int) -> np.ndarray:
    """C over the last axis: True where at least ψ sensors are activated.

    ``activation`` is (..., n_sensors); the result drops the last axis, so a
    (3, n) array gives the 3-vector C and an (m, 3, n) batch gives (m, 3).
    """
    # A sum of the booleans counts them (np.count_nonzero with an axis costs several times more);
    # np.add.reduce is what ndarray.sum calls, without the method's Python wrapper.
    return np.add.reduce(activated(activation, zeta), axis=-1) >= psi
