"""The BioTac's low-pass filter (eq. 1) and activation (eq. 2); which frame words count for
contact, each fingertip type says (``drivers.fingertips``).

    A(t) = P · A(t−1) + (1 − P) · r(t)        (eq. 1)
    Ā(t) = | A(t) − r(t) |                     (eq. 2)

Taken literally a steady contact fades as A catches up with r. With the
``adapt_out_of_contact`` reference, A follows r only while the finger is out
of contact, so A stays the no-contact baseline and a steady press keeps its
activation for as long as it lasts.
"""

from __future__ import annotations

import numpy as np


def lowpass(reference: np.ndarray, raw: np.ndarray, p: float) -> np.ndarray:
    """Run eq. 1 over a batch of samples.

    ``reference`` is A(t−1), shape (n,); ``raw`` is r over m samples, (m, n).
    Returns A for each sample, (m, n). Vectorised over samples: A_k =
    p^k A_0 + (1 − p) Σ_j p^(k−j) r_j, in blocks so the weights stay small.
    """
    raw = np.asarray(raw, dtype=np.float64)
    a0 = np.asarray(reference, dtype=np.float64)
    if len(raw) == 1:  # the common case, one frame per tick: skip the block weights
        return p * a0 + (1.0 - p) * raw
    out = np.empty_like(raw)
    block = 32
    k = np.arange(1, block + 1)
    lag = k[:, None] - k[None, :]
    weights_full = np.where(lag >= 0, (1.0 - p) * p ** np.clip(lag, 0, None), 0.0)
    decay_full = p**k
    for start in range(0, len(raw), block):
        chunk = raw[start : start + block]
        m = len(chunk)
        out[start : start + m] = decay_full[:m, None] * a0 + weights_full[:m, :m] @ chunk
        a0 = out[start + m - 1]
    return out
