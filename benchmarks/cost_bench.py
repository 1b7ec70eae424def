"""Throughput of the vectorized path cost: paths per second of `PathProblem.evaluate` (fitness eq 16 and
every constraint, penalty included) on the paper scenario with 11 waypoints.

    python benchmarks/cost_bench.py [--repeats 7]

Paths are the planner's Step-3 random curves decoded to waypoints (decoding timed separately), one
UAV's problem, batch sizes from one flock (50) to many flocks at once. Best of `repeats` timings (the
machine is shared; the best is the least disturbed). The compiled kernel (planner/kernels.py, the
default) and the numpy reference side by side; the first compiled call's time (loading or compiling the
kernel) is printed apart. Target (the planner issue): >= 300 000 paths/s at 1000 paths per call.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from planner.plan import build_problems, seed_generator
from planner.world.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def best_time(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "plateau_3uav_paper.toml"))
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--batches", type=int, nargs="*", default=[50, 150, 1000, 10_000, 100_000])
    a = ap.parse_args()
    s = load_scenario(a.scenario)
    problems, encodings = build_problems(s)
    p, e = problems[0], encodings[0]
    rng = seed_generator(0)
    print(f"# Cost throughput: {s.name}, {e.n_wp} waypoints, UAV {s.uavs[0].name}, best of {a.repeats}\n")
    t0 = time.perf_counter()
    p.evaluate(e.decode(e.random_positions(rng, 4)), use_compiled=True)
    print(f"first compiled call (loads the cached kernel, or compiles it): {time.perf_counter() - t0:.2f} s\n")
    print("| paths per call | compiled ms | compiled paths/s | numpy paths/s | decode + compiled paths/s | feasible |")
    print("|---|---|---|---|---|---|")
    rates = {}
    for n in a.batches:
        X = e.random_positions(rng, n)
        wp = e.decode(X)
        t_eval = best_time(lambda wp=wp: p.evaluate(wp, use_compiled=True), a.repeats)
        t_np = best_time(lambda wp=wp: p.evaluate(wp, use_compiled=False), a.repeats)
        t_both = best_time(lambda X=X: p.evaluate(e.decode(X), use_compiled=True), a.repeats)
        feas = float(np.mean(p.evaluate(wp).feasible))
        rates[n] = n / t_eval
        print(f"| {n:,} | {t_eval * 1e3:.2f} | {n / t_eval:,.0f} | {n / t_np:,.0f} | {n / t_both:,.0f} | {feas:.2f} |")
    at_1000 = rates.get(1000)
    if at_1000 is not None:
        print(
            f"\nAt 1000 paths per call: {at_1000:,.0f} paths/s "
            f"(target 300,000: {'met' if at_1000 >= 3e5 else 'not met'})."
        )
    best_n = max(rates, key=rates.get)
    # Where the time goes, at the fastest batch size.
    n = best_n
    wp = e.decode(e.random_positions(rng, n))
    parts = {
        "violations (eq 1-5, terrain, wind)": lambda: p.violations(wp),
        "  of which terrain": lambda: p._terrain_violation(wp, np.linalg.norm(np.diff(wp, axis=-2)[..., :2], axis=-1)),
        "threat distance (eq 13)": lambda: p.threat_distance_m(wp),
        "evaluate (all, numpy)": lambda: p.evaluate(wp, use_compiled=False),
    }
    print(f"\nBreakdown of the numpy reference at {n:,} paths per call:\n")
    print("| part | ms | share of evaluate |")
    print("|---|---|---|")
    times = {k: best_time(f, a.repeats) for k, f in parts.items()}
    for k, t in times.items():
        print(f"| {k} | {t * 1e3:.2f} | {t / times['evaluate (all, numpy)']:.0%} |")


if __name__ == "__main__":
    main()
