"""The held fraction against mass, and the logistic curve fitted to it.

A perturbation limit read off one search is a single draw: each mass draws
new placements, so a search can stop on an unlucky one. The curve is the
better description: at each of several masses, how many of ``reps`` seeds
held, and the logistic ``p(m) = 1 / (1 + exp((m − m50) / s))`` through
those counts, fitted by maximum likelihood (binomial counts).

- ``m50_g``: the mass held in half the repetitions (the study's limit is
  where the object "is dropped in at least 5 of 10 repetitions");
- ``width_g``: the mass over which the held fraction falls from 90 % to
  10 % (``2 ln 9 · s``): a sharp limit has a narrow width.

When the counts are separable (every lighter mass held, every heavier one
failed) the likelihood keeps growing as ``s`` shrinks: the fit then reports
the width as at most the gap between the two masses (``separable``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

WIDTH_PER_SCALE = 2.0 * math.log(9.0)
"""The 90 % → 10 % span of a logistic, in units of its scale."""


@dataclass(frozen=True)
class CurvePoint:
    mass_g: float
    held: int
    reps: int
    not_registered: int = 0
    """Runs in which the grasp never registered (every finger closed to its limit): not a slip."""

    @property
    def fraction(self) -> float:
        return self.held / self.reps if self.reps else float("nan")


@dataclass(frozen=True)
class LogisticFit:
    m50_g: float | None
    """None when no mass tried failed in half the repetitions, or none held in half (outside the range)."""
    width_g: float | None
    separable: bool
    """Every mass below m50 held in all repetitions and every one above failed in all: width ≤ the gap."""

    def describe(self) -> str:
        if self.m50_g is None:
            return "no 50 % point inside the masses tried"
        width = f"≤ {self.width_g:.0f}" if self.separable else f"{self.width_g:.0f}"
        return f"50 % at {self.m50_g:.0f} g, 90→10 % width {width} g"


def _log_likelihood(masses: np.ndarray, held: np.ndarray, reps: np.ndarray,
                    m50: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Binomial log-likelihood for every (m50, scale) pair (broadcast over their shapes)."""
    z = (masses - m50[..., None]) / scale[..., None]
    # log p = −log(1 + e^z), log(1 − p) = −log(1 + e^−z), both computed without overflow.
    log_p = -np.logaddexp(0.0, z)
    log_q = -np.logaddexp(0.0, -z)
    return (held * log_p + (reps - held) * log_q).sum(axis=-1)


def fit_logistic(points: Sequence[CurvePoint]) -> LogisticFit:
    """Maximum-likelihood logistic through the held counts (a dense grid, then a finer one)."""
    pts = [p for p in points if p.reps > 0]
    if len(pts) < 2:
        return LogisticFit(None, None, False)
    masses = np.array([p.mass_g for p in pts], dtype=float)
    held = np.array([p.held for p in pts], dtype=float)
    reps = np.array([p.reps for p in pts], dtype=float)
    frac = held / reps
    if frac.min() > 0.5 or frac.max() < 0.5:
        return LogisticFit(None, None, False)
    order = np.argsort(masses)
    m_sorted, f_sorted = masses[order], frac[order]
    separable = bool(np.any([np.all(f_sorted[:k] == 1.0) and np.all(f_sorted[k:] == 0.0)
                             for k in range(1, len(pts))]))
    if separable:
        k = int(np.argmin(f_sorted))  # the first mass that failed in every repetition
        lo, hi = m_sorted[k - 1], m_sorted[k]
        return LogisticFit(float((lo + hi) / 2.0), float(hi - lo), True)
    span = float(m_sorted[-1] - m_sorted[0])
    m50_grid = np.linspace(m_sorted[0] - 0.25 * span, m_sorted[-1] + 0.25 * span, 241)
    scale_grid = np.geomspace(span / 500.0, span * 2.0, 121)
    best_m50, best_scale = _grid_best(masses, held, reps, m50_grid, scale_grid)
    # A finer grid around the best point.
    dm = m50_grid[1] - m50_grid[0]
    ratio = scale_grid[1] / scale_grid[0]
    m50_fine = np.linspace(best_m50 - dm, best_m50 + dm, 81)
    scale_fine = np.geomspace(best_scale / ratio, best_scale * ratio, 81)
    best_m50, best_scale = _grid_best(masses, held, reps, m50_fine, scale_fine)
    return LogisticFit(float(best_m50), float(best_scale * WIDTH_PER_SCALE), False)


def _grid_best(masses: np.ndarray, held: np.ndarray, reps: np.ndarray,
               m50_grid: np.ndarray, scale_grid: np.ndarray) -> tuple[float, float]:
    m50, scale = np.meshgrid(m50_grid, scale_grid, indexing="ij")
    ll = _log_likelihood(masses, held, reps, m50, scale)
    i, j = np.unravel_index(int(np.argmax(ll)), ll.shape)
    return float(m50_grid[i]), float(scale_grid[j])


def heavier_holds_more(points: Sequence[CurvePoint], m50_g: float | None, z: float = 2.0) -> list[str]:
    """Masses above the 50 % point held more often than a lighter mass, beyond the seed noise.

    Noise: the binomial standard error of the two fractions combined, times ``z``. Returns one
    line per violation (empty when the curve falls as it should)."""
    if m50_g is None:
        return []
    above = sorted((p for p in points if p.reps and p.mass_g > m50_g), key=lambda p: p.mass_g)
    out = []
    for i, light in enumerate(above):
        for heavy in above[i + 1:]:
            noise = z * math.sqrt(_variance(light) + _variance(heavy))
            if heavy.fraction > light.fraction + max(noise, 1e-9):
                out.append(f"{heavy.mass_g:g} g held {heavy.held}/{heavy.reps}, "
                           f"more than {light.mass_g:g} g ({light.held}/{light.reps})")
    return out


def _variance(p: CurvePoint) -> float:
    # A fraction at 0 or 1 still has the uncertainty of one repetition's flip.
    f = min(max(p.fraction, 0.5 / p.reps), 1.0 - 0.5 / p.reps)
    return f * (1.0 - f) / p.reps
