"""The route stage's effect: CM-PIO against route-seeded CM-PIO and route + CMA-ES, cooperative, paired by seed.

For every bundled scenario and seeds 1..N, plans with `cm-pio`, `route+cm-pio` (same seed, same flock
size and iterations, the scenario's own) and `route+cma` (planner/cmaes.py) and prints per scenario and
algorithm the median and worst summed path length, the number of feasible sets, the median objective
evaluations and in-process planning time, and the paired Wilcoxon signed-rank p-value of the summed
lengths against cm-pio (scipy; two-sided).

    python benchmarks/route_bench.py [--seeds 10] [--scenarios plateau_3uav narrow_passage ...]
        [--out benchmarks/results/route]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from planner.plan import plan_scenario  # noqa: E402
from planner.scenario import load_scenario  # noqa: E402

ALGORITHMS = ("cm-pio", "route+cm-pio", "route+cma")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scenarios", nargs="*", default=sorted(p.stem for p in (REPO / "scenarios").glob("*.toml")))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    lines = [
        f"# Route stage: cm-pio vs route+cm-pio and route+cma, cooperative, seeds 1..{a.seeds}",
        "",
        f"`python benchmarks/route_bench.py --seeds {a.seeds}` on {platform.node()} ({platform.processor() or '?'}), "
        "in-process planning time.",
        "",
        "| scenario | algorithm | summed km median | worst | feasible | evaluations | time s median "
        "| Wilcoxon p vs cm-pio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for name in a.scenarios:
        scenario = load_scenario(REPO / "scenarios" / f"{name}.toml")
        lengths: dict[str, list[float]] = {}
        rows = []
        for alg in ALGORITHMS:
            km, feasible, wall, evals = [], 0, [], []
            for seed in range(1, a.seeds + 1):
                t0 = time.perf_counter()
                r = plan_scenario(scenario, alg, seed, cooperative=True)
                wall.append(time.perf_counter() - t0)
                km.append(sum(u.length_m for u in r.uavs) / 1000.0)
                evals.append(r.evaluations)
                feasible += r.feasible
            lengths[alg] = km
            rows.append((alg, km, feasible, wall, evals))
        for alg, km, feasible, wall, evals in rows:
            diff = np.subtract(km, lengths[ALGORITHMS[0]])
            p = "" if alg == ALGORITHMS[0] else f"{wilcoxon(diff).pvalue:.2g}" if np.any(diff != 0) else "1"
            line = (
                f"| {name} | {alg} | {np.median(km):.2f} | {max(km):.2f} | {feasible}/{a.seeds} | "
                f"{int(np.median(evals))} | {np.median(wall):.2f} | {p} |"
            )
            lines.append(line)
            print(line, flush=True)
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "route.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
