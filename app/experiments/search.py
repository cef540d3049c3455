"""The perturbation test's search for the heaviest mass held, on a grid of masses.

The study raised the mass by 10 g from the empty object until it failed: the
answer is the last mass before the first failure. Testing every step costs
one verdict (10 trials) per 10 g; this search finds the same answer with far
fewer verdicts *when failing is monotonic in mass* (every mass above a
failing one fails too):

1. **coarse**: from the empty object upwards in ``coarse_steps`` grid steps
   until a mass fails (or the maximum is reached);
2. **bisect** between the last coarse pass and the first coarse fail, down
   to one grid step;
3. **check** the monotonicity bisection relied on: ``check_above`` masses
   just above the boundary must fail and ``check_below`` untested masses just
   below it must pass.

If a check is violated the failure is not monotonic there: every mass of the
bracket is then tested (the linear protocol, locally) and the result is
flagged ``monotonic: False`` with the masses that broke the order. Between
coarse passes below the bracket the search still assumes monotonicity; the
result says which masses were tested so a reader can see what was assumed.

The search is a pure function of the verdicts fed to it: its requests do not
depend on timing, so running its trials on any number of workers gives the
same result.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field

# A grid index k means the mass empty_g + k * step_g.
_Plan = Generator[int, bool, None]


def fails(not_held: int, reps: int) -> bool:
    """The study's rule: a mass fails when the object is not held (dropped or
    slipped) in at least half the repetitions (5 of 10)."""
    if reps <= 0:
        raise ValueError("reps must be positive")
    return 2 * not_held >= reps


def decided(not_held_by_rep: dict[int, bool], reps: int) -> tuple[int, int, bool] | None:
    """The verdict from the shortest run of repetitions 0, 1, 2, … that settles it.

    Returns (repetitions used, not held among them, failed) once the fail
    rule's answer for all ``reps`` can no longer change — 5 not held of 10
    fail it, 6 held of 10 pass it — else None. Counting only a prefix in
    repetition order makes the verdict, and which trials it rests on,
    independent of the order in which parallel trials finish.
    """
    not_held = held = 0
    for rep in range(reps):
        if rep not in not_held_by_rep:
            return None
        if not_held_by_rep[rep]:
            not_held += 1
        else:
            held += 1
        if fails(not_held, reps):
            return rep + 1, not_held, True
        if not fails(reps - held, reps):
            return rep + 1, not_held, False
    return reps, not_held, fails(not_held, reps)


@dataclass
class SearchResult:
    """What the search found, in grams. ``held_g`` is the last mass before the
    first failing one (None when even the empty object failed);
    ``first_fail_g`` None when nothing up to ``max_g`` failed."""

    held_g: float | None
    first_fail_g: float | None
    best_held_g: float | None
    """The heaviest mass that passed anywhere (differs from held_g only when not monotonic)."""
    reached_max: bool
    monotonic: bool
    violations: list[float] = field(default_factory=list)
    """Masses that broke the order (a pass above a fail)."""
    tested: dict[float, bool] = field(default_factory=dict)
    """Every mass tested → failed?"""
    complete: bool = True
    """False when the search was stopped before its end (a partial result)."""

    def describe(self, ceiling: str = "the maximum tried") -> str:
        if not self.complete:
            state = "partial (stopped early)"
        elif self.held_g is None:
            state = "even the empty object failed"
        elif self.reached_max:
            state = f"held up to {ceiling} ({self.held_g:g} g)"
        else:
            state = f"held {self.held_g:g} g, failed at {self.first_fail_g:g} g"
        if not self.monotonic:
            state += f"; NOT monotonic (a pass above a fail at {', '.join(f'{v:g}' for v in self.violations)} g)"
        return state


class MassSearch:
    """Coarse-to-fine (or, with ``linear=True``, 10-g-by-10-g) search on the
    mass grid ``empty_g, empty_g + step_g, …, ≤ max_g``.

    Use: ``while (m := s.request()) is not None: s.feed(m, failed)``.
    """

    def __init__(self, empty_g: float, step_g: float, max_g: float, *, coarse_steps: int = 8,
                 check_above: int = 2, check_below: int = 1, linear: bool = False) -> None:
        if step_g <= 0:
            raise ValueError("step_g must be positive")
        if max_g < empty_g:
            raise ValueError(f"max_g {max_g:g} g is below the empty object's {empty_g:g} g")
        if coarse_steps < 1:
            raise ValueError("coarse_steps must be at least 1")
        self.empty_g, self.step_g = float(empty_g), float(step_g)
        self.max_k = int((max_g - empty_g) / step_g + 1e-9)
        self.coarse_steps, self.check_above, self.check_below = coarse_steps, check_above, check_below
        self.linear = linear
        self.tested: dict[int, bool] = {}
        self._plan = self._linear() if linear else self._coarse_to_fine()
        self._pending: int | None = next(self._plan, None)

    def mass(self, k: int) -> float:
        return round(self.empty_g + k * self.step_g, 6)

    def request(self) -> float | None:
        """The next mass to test (g), or None when the search is done."""
        return None if self._pending is None else self.mass(self._pending)

    def feed(self, mass_g: float, failed: bool) -> None:
        """The verdict for the mass last requested."""
        if self._pending is None or abs(mass_g - self.mass(self._pending)) > 1e-6:
            raise ValueError(f"{mass_g:g} g was not the mass requested")
        self.tested[self._pending] = failed
        try:
            self._pending = self._plan.send(failed)
        except StopIteration:
            self._pending = None

    @property
    def done(self) -> bool:
        return self._pending is None

    def estimate_remaining(self) -> int:
        """A rough number of verdicts still to come (for a progress ETA)."""
        if self._pending is None:
            return 0
        if self.linear:
            return 1
        span = max(2, self.coarse_steps)
        return 1 + max(1, span.bit_length()) + self.check_above + self.check_below

    # --- plans: generators yielding grid indices, receiving verdicts ---------

    def _test(self, k: int) -> Generator[int, bool, bool]:
        if k in self.tested:
            return self.tested[k]
        failed = yield k
        return failed

    def _linear(self) -> _Plan:
        for k in range(self.max_k + 1):
            if (yield from self._test(k)):
                return

    def _coarse_to_fine(self) -> _Plan:
        lo: int | None = None  # highest coarse pass
        hi: int | None = None  # first coarse fail
        k = 0
        while True:
            if (yield from self._test(k)):
                hi = k
                break
            lo = k
            if k == self.max_k:
                return
            k = min(k + self.coarse_steps, self.max_k)
        if lo is None:
            return  # the empty object already fails
        a, b = lo, hi
        while b - a > 1:
            mid = (a + b) // 2
            if (yield from self._test(mid)):
                b = mid
            else:
                a = mid
        for j in range(1, self.check_above + 1):
            if b + j <= self.max_k:
                yield from self._test(b + j)
        for j in range(1, self.check_below + 1):
            if a - j >= 0:
                yield from self._test(a - j)
        if self._violations():
            top = min(self.max_k, max(hi + self.check_above, b + self.check_above))
            for k in range(lo, top + 1):
                yield from self._test(k)

    def _violations(self) -> list[int]:
        """Grid indices that passed although a lighter mass failed."""
        failing = [k for k, f in self.tested.items() if f]
        if not failing:
            return []
        first = min(failing)
        return sorted(k for k, f in self.tested.items() if not f and k > first)

    def result(self) -> SearchResult:
        tested = dict(sorted(self.tested.items()))
        failing = [k for k, f in tested.items() if f]
        passing = [k for k, f in tested.items() if not f]
        first_fail = min(failing) if failing else None
        below = [k for k in passing if first_fail is None or k < first_fail]
        held = max(below) if below else None
        violations = self._violations()
        return SearchResult(
            held_g=None if held is None else self.mass(held),
            first_fail_g=None if first_fail is None else self.mass(first_fail),
            best_held_g=self.mass(max(passing)) if passing else None,
            reached_max=first_fail is None and bool(passing),
            monotonic=not violations,
            violations=[self.mass(k) for k in violations],
            tested={self.mass(k): f for k, f in tested.items()},
            complete=self.done,
        )
