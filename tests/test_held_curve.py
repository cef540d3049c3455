"""The logistic fit of held fraction against mass (app/experiments/held_curve.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.experiments.curve import default_grid
from app.experiments.held_curve import WIDTH_PER_SCALE, CurvePoint, fit_logistic, heavier_holds_more


def _expected_counts(m50: float, scale: float, masses: list[float], reps: int) -> list[CurvePoint]:
    """Counts equal to the curve's expectation (the MLE of many repetitions lands on the curve)."""
    return [CurvePoint(m, round(reps / (1 + math.exp((m - m50) / scale))), reps) for m in masses]


def test_fit_recovers_the_curve_it_was_drawn_from() -> None:
    masses = [200.0 + 50.0 * k for k in range(12)]
    points = _expected_counts(450.0, 40.0, masses, 1000)
    fit = fit_logistic(points)
    assert not fit.separable
    assert fit.m50_g == pytest.approx(450.0, abs=3.0)
    assert fit.width_g == pytest.approx(40.0 * WIDTH_PER_SCALE, rel=0.05)


def test_fit_of_random_draws_is_near_the_truth() -> None:
    rng = np.random.default_rng(3)
    masses = [100.0 * k for k in range(1, 11)]
    p = [1 / (1 + math.exp((m - 600.0) / 60.0)) for m in masses]
    points = [CurvePoint(m, int(rng.binomial(200, q)), 200) for m, q in zip(masses, p, strict=True)]
    fit = fit_logistic(points)
    assert fit.m50_g == pytest.approx(600.0, abs=25.0)
    assert fit.width_g == pytest.approx(60.0 * WIDTH_PER_SCALE, rel=0.35)


def test_separable_counts_give_the_gap_as_the_width_bound() -> None:
    points = [CurvePoint(300, 10, 10), CurvePoint(400, 10, 10), CurvePoint(500, 0, 10), CurvePoint(600, 0, 10)]
    fit = fit_logistic(points)
    assert fit.separable
    assert fit.m50_g == pytest.approx(450.0)
    assert fit.width_g == pytest.approx(100.0)
    assert "≤ 100" in fit.describe()


@pytest.mark.parametrize("held", [[10, 10, 9], [2, 1, 0]])
def test_no_fifty_percent_point_inside_the_masses(held: list[int]) -> None:
    fit = fit_logistic([CurvePoint(m, h, 10) for m, h in zip((100, 200, 300), held, strict=True)])
    assert fit.m50_g is None and fit.width_g is None


def test_heavier_mass_holding_more_beyond_the_noise_is_reported() -> None:
    points = [CurvePoint(300, 10, 10), CurvePoint(400, 1, 10), CurvePoint(500, 9, 10), CurvePoint(600, 0, 10)]
    found = heavier_holds_more(points, 350.0)
    assert found == ["500 g held 9/10, more than 400 g (1/10)"]
    # Within the noise of 10 seeds: 4/10 after 3/10 is not a violation.
    assert heavier_holds_more([CurvePoint(400, 3, 10), CurvePoint(500, 4, 10)], 350.0) == []


def test_default_grid_runs_from_the_empty_object_to_the_top() -> None:
    grid = default_grid(45.0, 1054.0, 6)
    assert grid[0] == 45.0 and grid[-1] == 1054.0  # never above the full object
    assert len(grid) == 6 and grid == sorted(grid)
