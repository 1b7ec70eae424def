"""bisection_root gives the plain bisection's rounded answer, from far fewer evaluations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.rounded_root import bisection_root, plain_bisection_root

MARGIN = 1e-8


def reference(f, target: float, lo: float, hi: float, decimals: int) -> float:
    """The bisection solve_common_airspeed ran before mission.rounded_root, written out."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if f(mid) > target:
            lo = mid
        else:
            hi = mid
    return round(0.5 * (lo + hi), decimals)


def counted(f):
    calls = []

    def g(x: float) -> float:
        calls.append(x)
        return f(x)

    return g, calls


def _functions(rng: np.random.Generator):
    """Non-increasing functions of the kinds the arrival time is: c/x plus a gentle trend, with
    floating-point-sized noise, with flat steps, and a pure step function."""
    c = rng.uniform(2e3, 2e5)
    k = rng.uniform(-2.0, 2.0)
    yield "smooth", lambda x: c / x + k * 0.01 * x
    yield "noisy", lambda x: c / x * (1.0 + 1e-14 * math.sin(1e9 * x))
    step = rng.uniform(1e-3, 0.3)
    yield "flat steps", lambda x: c / (step * math.floor(x / step) + step)
    yield "integer steps", lambda x: float(math.floor(c / x))


@pytest.mark.parametrize("seed", range(40))
def test_same_answer_as_the_plain_bisection(seed) -> None:
    rng = np.random.default_rng(seed)
    lo = float(rng.uniform(5.0, 45.0))
    hi = lo + float(rng.uniform(0.5, 40.0))
    for name, f in _functions(rng):
        f_lo, f_hi = f(lo), f(hi)
        targets = [*rng.uniform(f_hi, f_lo, 6), f_lo, f_hi, f((lo + hi) / 2)]
        for decimals in (2, 6):
            for target in targets:
                got = bisection_root(f, target, lo, hi, f_lo, f_hi, decimals, MARGIN)
                want = reference(f, target, lo, hi, decimals)
                assert got == want, (name, target, decimals)
                assert plain_bisection_root(f, target, lo, hi, decimals) == want


def test_a_handful_of_evaluations_for_a_time_over_a_speed() -> None:
    rng = np.random.default_rng(7)
    n_calls = []
    for _ in range(200):
        c = float(rng.uniform(2e4, 2e5))
        f = lambda x, c=c: c / x + 3.0 * math.sin(x / 7.0)  # noqa: E731 (a smooth, falling arrival)
        target = float(rng.uniform(f(60.0), f(40.0)))
        g, calls = counted(f)
        assert bisection_root(g, target, 40.0, 60.0, f(40.0), f(60.0), 6, MARGIN) == reference(f, target, 40.0, 60.0, 6)
        n_calls.append(len(calls))
    assert np.median(n_calls) <= 6 and max(n_calls) <= 20  # the plain bisection: ~50 each


def test_a_function_that_rises_falls_back_to_the_plain_bisection() -> None:
    # Rises between 50 and 52: the plain bisection's answer depends on where its mids land.
    def f(x: float) -> float:
        return 1000.0 / x + (30.0 * (x - 50.0) if 50.0 < x < 52.0 else 0.0)

    for target in np.linspace(f(60.0), f(40.0), 101):
        assert bisection_root(f, target, 40.0, 60.0, f(40.0), f(60.0), 6, MARGIN) == reference(f, target, 40.0, 60.0, 6)


def test_infinite_values_below_the_root_are_handled() -> None:
    # An arrival that is infinite below 45 (the wind does not let the aircraft fly slower).
    def f(x: float) -> float:
        return math.inf if x < 45.0 else 30000.0 / x

    for target in np.linspace(f(60.0), f(45.0), 37):
        assert bisection_root(f, target, 40.0, 60.0, f(40.0), f(60.0), 6, MARGIN) == reference(f, target, 40.0, 60.0, 6)
