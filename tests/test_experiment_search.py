"""The perturbation search and the fail rule, on synthetic verdicts (no physics)."""

from __future__ import annotations

import pytest

from app.experiments.search import MassSearch, fails


def drive(search: MassSearch, failed_at) -> list[float]:
    """Feed verdicts from ``failed_at(mass) -> bool``; returns the masses requested, in order."""
    asked = []
    while (mass := search.request()) is not None:
        asked.append(mass)
        search.feed(mass, failed_at(mass))
    return asked


@pytest.mark.parametrize(("not_held", "reps", "failed"), [
    (4, 10, False), (5, 10, True), (6, 10, True), (0, 10, False), (10, 10, True),
    (1, 3, False), (2, 3, True), (0, 1, False), (1, 1, True), (1, 2, True),
])
def test_fail_rule_is_at_least_half(not_held: int, reps: int, failed: bool) -> None:
    assert fails(not_held, reps) is failed


def test_fail_rule_rejects_no_reps() -> None:
    with pytest.raises(ValueError):
        fails(0, 0)


@pytest.mark.parametrize("threshold", [12.0, 22.0, 95.0, 187.0, 352.0, 401.0, 900.0])
def test_monotonic_search_finds_the_linear_answer_with_fewer_verdicts(threshold: float) -> None:
    def failed_at(m: float) -> bool:
        return m >= threshold

    fine = MassSearch(12, 10, 1000, coarse_steps=8)
    asked = drive(fine, failed_at)
    linear = MassSearch(12, 10, 1000, linear=True)
    asked_linear = drive(linear, failed_at)
    got, want = fine.result(), linear.result()
    assert got.held_g == want.held_g
    assert got.first_fail_g == want.first_fail_g
    assert got.monotonic and got.complete
    assert len(asked) == len(set(asked)), "a mass was tested twice"
    if threshold > 200:
        assert len(asked) < len(asked_linear)


def test_empty_object_failing_holds_nothing() -> None:
    search = MassSearch(45, 10, 500)
    assert drive(search, lambda m: True) == [45.0]
    res = search.result()
    assert res.held_g is None and res.first_fail_g == 45.0 and not res.reached_max


def test_holding_everything_reaches_the_maximum() -> None:
    search = MassSearch(45, 10, 500, coarse_steps=16)
    asked = drive(search, lambda m: False)
    res = search.result()
    assert res.reached_max and res.first_fail_g is None
    assert res.held_g == 495.0 and asked[-1] == 495.0


def test_a_pass_above_the_boundary_is_reported_not_monotonic() -> None:
    # fails at 300..330, holds again at 340..: a check above the boundary catches it
    def failed_at(m: float) -> bool:
        return 300 <= m <= 330 or m >= 700

    search = MassSearch(0, 10, 1000, coarse_steps=8, check_above=5)
    asked = drive(search, failed_at)
    res = search.result()
    assert not res.monotonic
    assert res.violations and min(res.violations) > res.first_fail_g
    assert res.held_g == 290.0 and res.first_fail_g == 300.0
    assert res.best_held_g is not None and res.best_held_g > res.held_g
    # the bracket was then scanned step by step
    assert all(m in asked for m in (240.0, 250.0, 260.0, 270.0, 280.0, 290.0, 300.0))
    assert "NOT monotonic" in res.describe()


def test_a_fail_below_the_boundary_is_caught_by_the_check_below() -> None:
    # a single failing mass just below where the bisection lands
    def failed_at(m: float) -> bool:
        return m == 250 or m >= 270

    search = MassSearch(0, 10, 1000, coarse_steps=8, check_below=2)
    drive(search, failed_at)
    res = search.result()
    assert not res.monotonic
    assert res.first_fail_g == 250.0 and res.held_g == 240.0


def test_monotonic_result_has_no_violations_and_states_the_boundary() -> None:
    search = MassSearch(260, 10, 1000)
    drive(search, lambda m: m >= 500)
    res = search.result()
    assert res.monotonic and res.violations == []
    assert res.describe() == "held 490 g, failed at 500 g"


def test_feeding_a_mass_that_was_not_requested_is_an_error() -> None:
    search = MassSearch(0, 10, 100)
    with pytest.raises(ValueError):
        search.feed(50.0, True)


def test_a_stopped_search_is_partial() -> None:
    search = MassSearch(0, 10, 1000)
    search.feed(search.request(), False)
    res = search.result()
    assert not res.complete and "partial" in res.describe()


def test_verdict_settles_at_five_not_held_or_six_held() -> None:
    from app.experiments.search import decided

    assert decided({0: True, 1: True, 2: True, 3: True, 4: True}, 10) == (5, 5, True)
    assert decided({i: False for i in range(6)}, 10) == (6, 0, False)
    assert decided({i: False for i in range(5)}, 10) is None  # 5 held: the other 5 could still fail it
    # 4 not held then 6 held: passes only at the tenth
    outcomes = {i: i < 4 for i in range(10)}
    assert decided(outcomes, 10) == (10, 4, False)
    assert decided({i: i < 4 for i in range(9)}, 10) is None


def test_verdict_counts_only_the_prefix_in_rep_order() -> None:
    from app.experiments.search import decided

    # rep 1 missing: nothing after it counts yet, however many have finished
    assert decided({0: True, 2: True, 3: True, 4: True, 5: True, 6: True}, 10) is None
    # the same outcomes, arriving in any order, give the same verdict from the same reps
    full = {0: False, 1: True, 2: True, 3: False, 4: True, 5: True, 6: True, 7: False, 8: False, 9: False}
    assert decided(full, 10) == (7, 5, True)
    assert decided(dict(reversed(list(full.items()))), 10) == (7, 5, True)
