"""The route stage's effect: CM-PIO against route-seeded CM-PIO and route + CMA-ES, cooperative, paired by seed.

For every bundled scenario and seeds 0..N-1, plans with `cm-pio`, `route+cm-pio` (same seed, same flock
size and iterations, the scenario's own), `route+cma` (planner/cmaes.py with the stacked strategies of
planner/batched_cmaes.py, the default planner) and `route+pycma` (the same with the `cma` package's
strategies) and prints per scenario and algorithm:

- the median and worst summed path length, and both as a ratio to the sum of the UAVs' shortest feasible
  paths (Theta*, benchmarks/baselines/shortest.py, each UAV alone: a lower bound for a cooperative set up
  to Theta*'s own 0.3 %);
- the feasible sets, the median objective evaluations and in-process planning time;
- the paired Wilcoxon signed-rank test (scipy, two-sided) of route+cma against each other algorithm on
  the summed fitness (eq 16; a set the judge calls infeasible scores its fitness + epsilon, the paper's
  penalty constant, so that it ranks behind every feasible set), Holm-corrected over the comparisons
  of one scenario.

    python benchmarks/route_bench.py [--seeds 30] [--workers 2] [--scenarios plateau_3uav ...]
        [--out benchmarks/results/route]

PSO and DE have no cooperative form (benchmarks/compare_bench.py compares them, and route+cma, on
independent planning).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from compare_bench import holm  # noqa: E402  (benchmarks/, this script's folder, is on the path)

from planner.plan import build_problems, plan_scenario  # noqa: E402
from planner.world.scenario import load_scenario  # noqa: E402

ALGORITHMS = ("route+cma", "route+pycma", "cm-pio", "route+cm-pio")
REFERENCE = ALGORITHMS[0]


def plan_job(job: tuple[str, str, int]) -> dict:
    name, alg, seed = job
    scenario = load_scenario(REPO / "scenarios" / f"{name}.toml")
    t0 = time.perf_counter()
    r = plan_scenario(scenario, alg, seed, cooperative=True)
    wall = time.perf_counter() - t0
    fitness = sum(u.fitness for u in r.uavs) + (0.0 if r.feasible else scenario.cost.threat_epsilon)
    return {
        "km": sum(u.length_m for u in r.uavs) / 1000.0,
        "fitness": fitness,
        "feasible": r.feasible,
        "evaluations": r.evaluations,
        "wall_s": wall,
    }


def shortest_job(job: tuple[str, int]) -> float:
    """The shortest feasible path of one UAV alone, km."""
    from benchmarks.baselines.shortest import shortest_path

    name, uav = job
    problems, encodings = build_problems(load_scenario(REPO / "scenarios" / f"{name}.toml"))
    e = encodings[uav]
    return shortest_path(problems[uav], e.start_m, e.target_m).length_m / 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenarios", nargs="*", default=sorted(p.stem for p in (REPO / "scenarios").glob("*.toml")))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    t_start = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as pool:
        sp_jobs = [
            (n, i) for n in a.scenarios for i in range(len(load_scenario(REPO / "scenarios" / f"{n}.toml").uavs))
        ]
        jobs = [(n, alg, seed) for n in a.scenarios for alg in ALGORITHMS for seed in range(a.seeds)]
        shortest_runs = pool.map(shortest_job, sp_jobs)
        plan_runs = pool.map(plan_job, jobs)
        shortest: dict[str, float] = {}
        for (n, _), km in zip(sp_jobs, shortest_runs, strict=True):
            shortest[n] = shortest.get(n, 0.0) + km
        runs = dict(zip(jobs, plan_runs, strict=True))
    lines = [
        "# Route stage and CMA-ES: route+cma vs route+pycma, cm-pio and route+cm-pio, cooperative, "
        f"seeds 0..{a.seeds - 1}",
        "",
        f"`python benchmarks/route_bench.py --seeds {a.seeds} --workers {a.workers}` on {platform.node()} "
        f"({a.workers} worker processes; benchmark wall time {time.perf_counter() - t_start:.0f} s); time is the "
        "in-process planning time of one run. Ratio: summed length / sum of the UAVs' Theta* shortest feasible "
        "paths. Wilcoxon (two-sided, paired by seed) of route+cma against the row on the summed fitness (an "
        "infeasible set + epsilon), Holm over the other rows of a scenario; difference = row - route+cma "
        "(> 0: route+cma better).",
        "",
        "| scenario | algorithm | summed km median | worst | ratio median | worst | feasible | evaluations "
        "| time s median | route+cma better in | median fitness difference | p (Holm) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    checks = []
    for name in a.scenarios:
        res = {alg: [runs[(name, alg, s)] for s in range(a.seeds)] for alg in ALGORITHMS}
        ref_fit = np.array([r["fitness"] for r in res[REFERENCE]])
        tests = {}
        for alg in ALGORITHMS[1:]:
            d = np.array([r["fitness"] for r in res[alg]]) - ref_fit
            p = float(wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
            tests[alg] = (int((d > 0).sum()), float(np.median(d)), p)
        adj = dict(zip(tests, holm([t[2] for t in tests.values()]), strict=True))
        for alg, rs in res.items():
            km = np.array([r["km"] for r in rs])
            ratio = km / shortest[name]
            feasible = sum(r["feasible"] for r in rs)
            stat = f"{tests[alg][0]}/{a.seeds} | {tests[alg][1]:.1f} | {adj[alg]:.2g}" if alg in tests else " | | "
            lines.append(
                f"| {name} | {alg} | {np.median(km):.2f} | {km.max():.2f} | {np.median(ratio):.4f} | "
                f"{ratio.max():.4f} | {feasible}/{a.seeds} | {int(np.median([r['evaluations'] for r in rs]))} | "
                f"{np.median([r['wall_s'] for r in rs]):.2f} | {stat} |"
            )
            print(lines[-1], flush=True)
            if alg == REFERENCE:
                ok = np.median(ratio) <= 1.02 and ratio.max() <= 1.05 and feasible == a.seeds
                checks.append(
                    f"- {name}: route+cma ratio median {np.median(ratio):.4f} (target 1.01, limit 1.02), worst "
                    f"{ratio.max():.4f} (limit 1.05), feasible {feasible}/{a.seeds}: {'met' if ok else 'NOT met'}"
                )
        for alg, (wins, md, _) in tests.items():
            verdict = ("better" if md > 0 else "worse") if adj[alg] < 0.05 else "not significantly different"
            checks.append(f"- {name}: route+cma vs {alg}: {verdict} (Holm p = {adj[alg]:.2g}, better in {wins})")
    lines += ["", "## Done-when checks", "", *checks]
    print("\n".join(lines[lines.index("## Done-when checks") - 1 :]))
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "route.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
