"""The rounded root a plain bisection finds on a non-increasing function, with far fewer evaluations.

The reference is the bisection `solve_common_airspeed` has always run, `plain_bisection_root` below
(the answer written to the mission files depends on it, to the last decimal): halve [lo, hi] to adjacent
floats, f(mid) > target moving lo, and round the midpoint. It needs ~53 evaluations from a 20 m/s
bracket down to adjacent floats. `bisection_root` returns the same number after three or so beyond
the two ends (grid_24uav: 121 for 24 UAVs instead of 1281):

1. Illinois (regula falsi that halves the stale end's value) shrinks a bracket [a, b] with
   f(a) > target >= f(b) around the crossing. f ≈ L/x (a time over a speed) is close to linear in 1/x,
   so the secant is taken in 1/x and lands within micrometres per second in two or three steps.
2. f does not increase, so the bisection's decision at any mid <= a - margin is `lo = mid` and at any
   mid >= b + margin is `hi = mid`: `margin` only has to exceed the floating-point noise of f (which can
   break monotonicity by an ulp or so). The bisection is replayed with those decisions inferred and f
   evaluated only at mids inside [a - margin, b + margin] (each of which narrows a or b).
3. Every point the replay could end on lies within [a - 2·margin, b + 2·margin] (each above-decided mid
   is below b + margin, each below-decided mid above a - margin, and the last two are adjacent floats),
   and round() is monotone; so once both ends of that interval round alike, so does the answer, and
   both stages stop there. Likewise the replay stops once round(lo) == round(hi).

Preconditions of the equality: f non-increasing beyond `margin`, 0 < lo < hi < 2**100·lo (so the
reference always reaches adjacent floats within its 200 steps); elsewhere the plain bisection runs, and
it also runs when the values stage 1 sees rise with x (a function that is not monotone after all).
"""

from __future__ import annotations

import math
from collections.abc import Callable

_MAX_BRACKET_STEPS = 60  # a cap on the Illinois steps; the replay finishes whatever bracket is left


def plain_bisection_root(f: Callable[[float], float], target: float, lo: float, hi: float, decimals: int) -> float:
    """The reference: bisection to adjacent floats, f(mid) > target moves lo; rounded to `decimals`."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if f(mid) > target:
            lo = mid
        else:
            hi = mid
    return round(0.5 * (lo + hi), decimals)


def bisection_root(
    f: Callable[[float], float],
    target: float,
    lo: float,
    hi: float,
    f_lo: float,
    f_hi: float,
    decimals: int,
    margin: float,
) -> float:
    """`plain_bisection_root(f, target, lo, hi, decimals)` for a non-increasing f, from a handful of
    evaluations (module docstring). f_lo, f_hi: f at lo and hi (already known to the caller)."""
    if not (0.0 < lo < hi < lo * 2.0**100) or not margin > 0.0:
        return plain_bisection_root(f, target, lo, hi, decimals)
    known: dict[float, float] = {}

    def value(x: float) -> float:
        if x not in known:
            known[x] = f(x)
        return known[x]

    def decided(a: float, b: float) -> bool:
        return round(a - 2.0 * margin, decimals) == round(b + 2.0 * margin, decimals)

    # 1. Illinois on [a, b]; a is "above" (f > target) or the initial lo, b is "below" or the initial hi.
    a, b = lo, hi
    fa, fb = f_lo - target, f_hi - target
    stale = 0  # +1: a moved last time, -1: b moved last time
    for _ in range(_MAX_BRACKET_STEPS):
        if b - a <= margin or decided(a, b):
            break
        # f ≈ c / x (a time over a speed): the secant through both ends in 1/x lands close to the root.
        u = 1.0 / b - fb * (1.0 / b - 1.0 / a) / (fb - fa) if math.isfinite(fa) and fb != fa else math.nan
        x = 1.0 / u if u > 0.0 else math.nan
        # At least `margin` inside: a secant that lands on an end (whose value is ~0) then brackets the root.
        x = 0.5 * (a + b) if math.isnan(x) or b - a <= 2.0 * margin else min(max(x, a + margin), b - margin)
        fx = value(x) - target
        if fx > 0.0:
            a, fa = x, fx
            if stale == 1:
                fb *= 0.5
            stale = 1
        else:
            b, fb = x, fx
            if stale == -1:
                fa *= 0.5
            stale = -1
    if not _monotone(known, lo, hi, f_lo, f_hi, margin):
        return plain_bisection_root(f, target, lo, hi, decimals)
    if decided(a, b):
        return round(b, decimals)
    # 2. Replay the reference bisection, evaluating only near the crossing.
    for _ in range(200):
        if round(lo, decimals) == round(hi, decimals):
            return round(lo, decimals)
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if mid in known:
            above = known[mid] > target
        elif mid <= a - margin:
            above = True
        elif mid >= b + margin:
            above = False
        else:
            above = value(mid) > target
            if a < mid < b:  # only consistent points narrow the bracket
                if above:
                    a = mid
                else:
                    b = mid
        if above:
            lo = mid
        else:
            hi = mid
    return round(0.5 * (lo + hi), decimals)


def _monotone(known: dict[float, float], lo: float, hi: float, f_lo: float, f_hi: float, margin: float) -> bool:
    """Whether the values seen so far fall with x (points closer than `margin` are not compared). A
    bracketing method cannot see a wrong side, but it can see a value rise: then the inference of stage
    2 is not safe, and the plain bisection runs instead."""
    points = sorted({**known, lo: f_lo, hi: f_hi}.items())
    lowest_left, i = math.inf, 0  # the least value at least `margin` to the left of the point at hand
    for x, fx in points:
        while x - points[i][0] > margin:
            lowest_left = min(lowest_left, points[i][1])
            i += 1
        if fx > lowest_left:
            return False
    return True
