"""Planner quality and speed: PIO, CM-PIO, its two ablations, PSO and DE against the shortest feasible path.

    python benchmarks/compare_bench.py --out benchmarks/results/compare [--seeds 30] [--workers 2]
        [--scheduler tcp://host:8786]

The runs go through the executor seam (executors/): a local pool of --workers processes, or the Dask
cluster at --scheduler (or $CMPIO_SCHEDULER); every run is a function of its scenario, algorithm and
seed, so the rows are the same on either.

Independent planning only (every UAV on its own): PSO and DE have no counterpart of the cooperative
leader rule (Step 4), so cooperation would not compare like with like. Cooperative planning is
measured by benchmarks/planner_bench.py (PIO, CM-PIO) and benchmarks/scaling_bench.py.

Same problem for every algorithm: the same fitness and constraints (`PathProblem.evaluate(...)
.objective`), encoding and search box (`Encoding`), the same Step-3 initial flock (for a seed, every
algorithm starts from the same 50 positions per UAV, drawn first from `seed_generator(seed)`), and the
same number of fitness evaluations per UAV: the budget is CM-PIO's count with the scenario's Table 4
parameters (50 + 100 * (2 * 50 + 1) + 50 * (50 + 1) + 1 = 12 702 per UAV). Algorithms:

- `cm-pio`: as specified; defines the budget.
- `pio`: PIO with Nc1max raised until it uses the budget (Nc2max, M, R unchanged); `pio-table4` is PIO as
  specified (Table 4: 100 + 50 iterations, about 42 % of the budget; its convergence columns past its
  own budget repeat its final value).
- `cm-pio-mc`, `cm-pio-lm`: the ablations, Nc1max raised to the budget in the same way.
- `pso`: benchmarks/baselines/pso.py, 50 particles, budget // 50 - 1 iterations.
- `de`: benchmarks/baselines/de.py (scipy), 50 vectors, budget // 50 - 1 generations.
- `route+cma`: the product's default planner (planner/route.py, then planner/cmaes.py), on its own budget
  (about 1 000 evaluations per UAV, 1/12 of CM-PIO's): its start is the route, not the Step-3 flock.
- `cma`: CMA-ES alone, from the Step-3 flock's first position (same first draws), wider initial step.

Per run and scenario: the summed objective over UAVs (equal to the eq 16 fitness when every path is
feasible; an infeasible path adds the penalty), the length ratio sum(L) / sum(L_shortest) and per UAV
L / L_shortest, wall time of the optimizer (problems built beforehand) and evaluations per second.
Paired test: Wilcoxon signed-rank (two-sided) of CM-PIO, and of route+cma, against each other algorithm on
the summed objective, paired by seed (same initial flock), Holm-corrected over the comparisons of one
scenario and reference.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
ALGORITHMS = ("cm-pio", "pio", "pio-table4", "cm-pio-mc", "cm-pio-lm", "pso", "de", "route+cma", "cma")
# Algorithms that run on their own, smaller budget (planner/cmaes.py's generations), not CM-PIO's.
OWN_BUDGET = ("route+cma", "cma")
# Each algorithm here is tested against every other one of the scenario (Wilcoxon, Holm).
REFERENCES = ("cm-pio", "route+cma")
FRACTIONS = (0.25, 0.5, 0.75, 1.0)
CURVE = np.linspace(0.02, 1.0, 50)
_CACHE: dict[str, tuple] = {}


# ----------------------------------------------------------------------------- budgets


def pio_family_schedule(algorithm: str, params) -> np.ndarray:
    """Cumulative evaluations per flock after each entry of `best_objective_per_iteration`, as
    `planner.optimizer.minimize` counts them (initial flock + 1 elite rescore; then per iteration the
    flock, its Cauchy mutants in map-and-compass for cm-pio and cm-pio-mc, and 1 elite rescore)."""
    from planner.pio import landmark_keep

    M = params.population
    per_mc = (2 * M if algorithm in ("cm-pio", "cm-pio-mc") else M) + 1
    out, n, flock = [], M + 1, M
    for _ in range(params.map_compass_iterations):
        n += per_mc
        out.append(n)
    for _ in range(params.landmark_iterations):
        if algorithm in ("cm-pio", "cm-pio-lm"):
            n += M + 1
        else:
            flock = landmark_keep(flock, params.min_landmark_flock)
            n += flock + 1
        out.append(n)
    return np.array(out)


def total_evaluations(algorithm: str, params) -> int:
    return int(pio_family_schedule(algorithm, params)[-1]) + 1  # + the final rescore


def matched_params(algorithm: str, params, budget: int):
    """The scenario's parameters with Nc1max raised as far as the budget allows."""
    p = params
    while (
        total_evaluations(algorithm, dataclasses.replace(p, map_compass_iterations=p.map_compass_iterations + 1))
        <= budget
    ):
        p = dataclasses.replace(p, map_compass_iterations=p.map_compass_iterations + 1)
    return p


# ----------------------------------------------------------------------------- worker


def _setup(path: str, texts: dict[str, str] | None = None):
    """The scenario's problems, from the text the parent read (`texts`: a worker of a cluster need not
    see the parent's files), else from the file."""
    if path not in _CACHE:
        from planner.flocks import IndependentFlocks
        from planner.plan import build_problems
        from planner.world.scenario import load_scenario, scenario_from_dict

        if texts is not None and path in texts:
            import tomllib

            s = scenario_from_dict(tomllib.loads(texts[path]), path)
        else:
            s = load_scenario(path)
        problems, encodings = build_problems(s)
        _CACHE[path] = (s, problems, encodings, IndependentFlocks(problems, encodings))
    return _CACHE[path]


def best_at(schedule: np.ndarray, hist: np.ndarray, budget: int, fractions) -> np.ndarray:
    """Best objective per flock using at most fraction * budget evaluations: hist (F, n), schedule (n,)."""
    out = []
    for f in fractions:
        k = int(np.searchsorted(schedule, f * budget + 1e-9, side="right")) - 1
        out.append(hist[:, max(k, 0)])
    return np.stack(out, axis=1)  # (F, n_fractions)


def shortest_job(args, texts: dict[str, str] | None = None):
    from benchmarks.baselines.shortest import shortest_path

    path, uav = args
    s, problems, encodings, _ = _setup(path, texts)
    e = encodings[uav]
    t0 = time.perf_counter()
    r = shortest_path(problems[uav], e.start_m, e.target_m)
    wall = time.perf_counter() - t0
    v = problems[uav].evaluate(r.waypoints_m).violations
    return {
        "scenario": s.name,
        "uav": uav,
        "name": s.uavs[uav].name,
        "length_m": r.length_m,
        "straight_m": float(np.linalg.norm(e.target_m - e.start_m)),
        "status": r.status,
        "turn_ok": r.turn_ok,
        "vertices": len(r.waypoints_m),
        "expansions": r.expansions,
        "wall_s": wall,
        "min_leg_short_m": float(v["min_leg_m"]),
        "waypoints_m": r.waypoints_m.tolist(),
    }


def _cma_job(algorithm, problems, encodings, flocks, params, rng):
    """CMA-ES as `plan_scenario` runs it (planner.plan.optimize), independent: from the route (route+cma)
    or from the Step-3 flock's first position (cma). Returns the result and the evaluations per flock
    after each generation."""
    from planner.plan import optimize

    try:
        r = optimize(flocks, problems, encodings, algorithm, params, rng)
    finally:
        flocks.seed_positions = None  # the flocks are cached per worker and shared with the other algorithms
    per_generation = (r.evaluations // len(problems) - 2) // r.iterations  # lambda + 1 (elite rescore)
    return r, 1 + per_generation * np.arange(1, r.iterations + 1)


def run_job(args, texts: dict[str, str] | None = None):
    from benchmarks.baselines.de import minimize_de
    from benchmarks.baselines.pso import minimize_pso
    from planner.optimizer import minimize
    from planner.plan import seed_generator

    path, algorithm, seed = args
    s, problems, encodings, flocks = _setup(path, texts)
    budget = total_evaluations("cm-pio", s.algorithm)
    M = s.algorithm.population
    rng = seed_generator(seed)
    t0 = time.perf_counter()
    if algorithm in OWN_BUDGET:
        r, schedule = _cma_job(algorithm, problems, encodings, flocks, s.algorithm, rng)
    elif algorithm == "pso":
        r = minimize_pso(flocks, budget, rng)
        schedule = r.evaluations_per_iteration
    elif algorithm == "de":
        init = flocks.initial(rng, M)  # the same first draws as every other algorithm's Step 3
        r = minimize_de(problems, encodings, budget, rng, init=init)
        schedule = r.evaluations_per_iteration
    else:
        base = "pio" if algorithm == "pio-table4" else algorithm
        params = s.algorithm if algorithm in ("cm-pio", "pio-table4") else matched_params(base, s.algorithm, budget)
        r = minimize(flocks, base, params, rng)
        schedule = pio_family_schedule(base, params)
        assert r.evaluations == len(problems) * (schedule[-1] + 1), (algorithm, r.evaluations, schedule[-1])
    wall = time.perf_counter() - t0
    hist = r.best_objective_per_iteration
    uavs = []
    for p, e, x in zip(problems, encodings, r.X, strict=True):
        ev = p.evaluate(e.decode(x))
        uavs.append(
            {
                "objective": float(ev.objective),
                "fitness": float(ev.fitness),
                "length_m": float(ev.length_m),
                "feasible": bool(ev.feasible),
            }
        )
    return {
        "scenario": s.name,
        "algorithm": algorithm,
        "seed": seed,
        "wall_s": wall,
        "evaluations": int(r.evaluations),
        "evaluations_per_uav": int(r.evaluations // len(problems)),
        "budget_per_uav": budget,
        "uavs": uavs,
        "at_fractions": best_at(schedule, hist, budget, FRACTIONS).sum(0).tolist(),
        "curve": best_at(schedule, hist, budget, CURVE).sum(0).tolist(),
    }


# ----------------------------------------------------------------------------- report


def _shortest_task(texts: dict[str, str], args):
    return shortest_job(args, texts)


def _run_task(texts: dict[str, str], args):
    return run_job(args, texts)


def in_order(executor, fn, texts: dict[str, str], jobs: list) -> list:
    """fn(texts, job) for every job through the executor, in the order of `jobs`."""
    done = dict(executor.map_unordered(fn, texts, dict(enumerate(jobs))))
    return [done[k] for k in range(len(jobs))]


def holm(p: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (step-down, monotone)."""
    m = len(p)
    order = np.argsort(p)
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    return adj.tolist()


def fmt_med(values, scale=1.0, nd=1) -> str:
    v = np.asarray(values) * scale
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:.{nd}f} | {q3 - q1:.{nd}f} | {v.min():.{nd}f}"


def _paired_table(name: str, ref_alg: str, sub: dict, checks: list[str]) -> list[str]:
    """Wilcoxon signed-rank (two-sided) of `ref_alg` against every other algorithm on the summed
    objective, paired by seed, Holm-corrected over the rows."""
    from scipy.stats import wilcoxon

    ref = {r["seed"]: sum(u["objective"] for u in r["uavs"]) for r in sub[ref_alg]}
    tests = []
    for a, rs in sub.items():
        if a == ref_alg:
            continue
        other = {r["seed"]: sum(u["objective"] for u in r["uavs"]) for r in rs}
        seeds = sorted(set(ref) & set(other))
        d = np.array([other[k] - ref[k] for k in seeds])  # > 0: the reference is better
        if np.all(d == 0):
            w, p = float("nan"), 1.0
        else:
            res = wilcoxon([other[k] for k in seeds], [ref[k] for k in seeds])
            w, p = float(res.statistic), float(res.pvalue)
        tests.append((a, len(seeds), float(np.median(d)), int((d > 0).sum()), w, p))
    adj = holm([t[5] for t in tests])
    R = "CM-PIO" if ref_alg == "cm-pio" else ref_alg
    out = [
        f"\nPaired Wilcoxon signed-rank test (two-sided), {R} against each algorithm on the summed "
        f"objective, paired by seed; Holm-corrected over the rows. Difference = other - {R} "
        f"(> 0: {R} better).\n",
        f"| {R} vs | pairs | median difference | {R} better in | W | p | p (Holm) | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (a, n, md, wins, w, p), pa in zip(tests, adj, strict=True):
        verdict = (f"{R} better" if md > 0 else f"{R} worse") if pa < 0.05 else "no significant difference"
        out.append(f"| {a} | {n} | {md:.2f} | {wins}/{n} | {w:.0f} | {p:.2g} | {pa:.2g} | {verdict} |")
        if ref_alg == "route+cma" or (name.startswith("plateau") and a in ("pio", "pio-table4", "pso", "de")):
            checks.append(f"- {name}: {R} vs {a}: median difference {md:.2f}, Holm p = {pa:.2g} ({verdict})")
    return out


def report(rows: list[dict], shortest: list[dict], scenarios: list[str], algorithms: list[str]) -> str:
    out = []
    checks = []
    for name in scenarios:
        sp = sorted((x for x in shortest if x["scenario"] == name), key=lambda x: x["uav"])
        sp_len = np.array([x["length_m"] for x in sp])
        sub = {
            a: sorted((r for r in rows if r["scenario"] == name and r["algorithm"] == a), key=lambda r: r["seed"])
            for a in algorithms
        }
        sub = {a: v for a, v in sub.items() if v}
        n_seeds = max(len(v) for v in sub.values())
        budget = next(iter(sub.values()))[0]["budget_per_uav"]
        out.append(f"\n## {name}\n")
        out.append(
            f"{n_seeds} seeds per algorithm, independent planning, budget {budget} fitness evaluations per UAV "
            f"(CM-PIO's; {', '.join(OWN_BUDGET)} on their own, smaller budget). Objective summed over the "
            f"{len(sp)} UAVs (= eq 16 fitness when feasible); length "
            "ratio = sum of path lengths / sum of shortest feasible lengths. Median | IQR | best.\n"
        )
        out.append(
            "| algorithm | evals/UAV | set feasible | UAV feasible | objective median | IQR | best | "
            "length ratio median | IQR | best | wall median s | evals/s |"
        )
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for a, rs in sub.items():
            obj = [sum(u["objective"] for u in r["uavs"]) for r in rs]
            ratio = [sum(u["length_m"] for u in r["uavs"]) / sp_len.sum() for r in rs]
            set_ok = sum(all(u["feasible"] for u in r["uavs"]) for r in rs)
            uav_ok = sum(u["feasible"] for r in rs for u in r["uavs"])
            wall = np.median([r["wall_s"] for r in rs])
            eps = np.median([r["evaluations"] / r["wall_s"] for r in rs])
            out.append(
                f"| {a} | {rs[0]['evaluations_per_uav']} | {set_ok}/{len(rs)} | "
                f"{uav_ok}/{len(rs) * len(sp)} | {fmt_med(obj)} | {fmt_med(ratio, nd=4)} | "
                f"{wall:.2f} | {eps:,.0f} |"
            )

        out.append(
            "\nPer UAV: shortest feasible length (Theta*, km) and each algorithm's median length ratio "
            "L / L_shortest (feasible and infeasible runs alike).\n"
        )
        out.append("| UAV | shortest km | straight km | " + " | ".join(sub) + " |")
        out.append("|---|---|---|" + "---|" * len(sub))
        for i, x in enumerate(sp):
            meds = [np.median([r["uavs"][i]["length_m"] / x["length_m"] for r in rs]) for rs in sub.values()]
            out.append(
                f"| {x['name']} | {x['length_m'] / 1000:.3f} | {x['straight_m'] / 1000:.3f} | "
                + " | ".join(f"{m:.4f}" for m in meds)
                + " |"
            )

        out.append(
            "\nConvergence: median over seeds of the summed best objective after 25/50/75/100 % of the budget.\n"
        )
        out.append("| algorithm | 25 % | 50 % | 75 % | 100 % |")
        out.append("|---|---|---|---|---|")
        for a, rs in sub.items():
            at = np.median([r["at_fractions"] for r in rs], axis=0)
            out.append(f"| {a} | " + " | ".join(f"{v:.1f}" for v in at) + " |")

        for ref_alg in (r for r in REFERENCES if r in sub):
            out.extend(_paired_table(name, ref_alg, sub, checks))
        if name.startswith("plateau") and "cm-pio" in sub:
            worst = max(
                np.median([r["uavs"][i]["length_m"] / x["length_m"] for r in sub["cm-pio"]]) for i, x in enumerate(sp)
            )
            checks.append(
                f"- {name}: CM-PIO's worst per-UAV median length ratio {worst:.4f} "
                f"({(worst - 1) * 100:.2f} % above the shortest; target 2 %, limit 5 %)"
            )
        if "route+cma" in sub:
            ratios = [sum(u["length_m"] for u in r["uavs"]) / sp_len.sum() for r in sub["route+cma"]]
            checks.append(
                f"- {name}: route+cma summed length ratio median {np.median(ratios):.4f}, worst seed "
                f"{max(ratios):.4f} (target 1.01, limit median 1.02 and worst 1.05)"
            )

    out.append("\n## Shortest feasible paths (the yardstick)\n")
    out.append(
        "Theta* on a 200 m x 50 m lattice, string pulling and vertex relaxation "
        "(benchmarks/baselines/shortest.py). "
        "Enforced: terrain clearance, ceiling, wind spheres, bounds, climb/dive per leg (PathProblem's own "
        "check), turn limit between the legs built; not enforced: minimal leg length.\n"
    )
    out.append(
        "| scenario | UAV | length km | straight km | status | turns ok | vertices | legs below l_min (m short) "
        "| expansions | wall s |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|---|")
    for x in sorted(shortest, key=lambda x: (scenarios.index(x["scenario"]), x["uav"])):
        out.append(
            f"| {x['scenario']} | {x['name']} | {x['length_m'] / 1000:.3f} | {x['straight_m'] / 1000:.3f} | "
            f"{x['status']} | {x['turn_ok']} | {x['vertices']} | {x['min_leg_short_m']:.0f} | "
            f"{x['expansions']} | {x['wall_s']:.2f} |"
        )
    if checks:
        out.append("\n## Done-when checks\n")
        out.extend(checks)
    return "\n".join(out)


def plot(rows: list[dict], scenarios: list[str], algorithms: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncols = min(4, len(scenarios))
    nrows = -(-len(scenarios) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5 * ncols, 4 * nrows), squeeze=False)
    for ax in axes.flat[len(scenarios) :]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat[: len(scenarios)], scenarios, strict=True):
        for a in algorithms:
            rs = [r for r in rows if r["scenario"] == name and r["algorithm"] == a]
            if rs:
                ax.plot(
                    CURVE * 100,
                    np.median([r["curve"] for r in rs], axis=0),
                    label=a,
                    ls="--" if a in ("pso", "de") else "-",
                )
        ax.set_yscale("log")
        ax.set_title(name)
        ax.set_xlabel("% of the evaluation budget")
        ax.grid(True, which="both", alpha=0.3)
    for row in axes:
        row[0].set_ylabel("median summed best objective")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--scenarios", nargs="*", default=sorted(str(p) for p in (ROOT / "scenarios").glob("*.toml")))
    ap.add_argument("--algorithms", nargs="*", default=list(ALGORITHMS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--scheduler", default=None, help="Dask scheduler address (default: $CMPIO_SCHEDULER, else the local pool)"
    )
    ap.add_argument("--out", type=Path, required=True, help="folder for tables.md, rows.json and convergence.png")
    a = ap.parse_args()
    from planner.world.scenario import load_scenario

    names = [load_scenario(p).name for p in a.scenarios]
    sp_jobs = [(p, i) for p in a.scenarios for i in range(len(load_scenario(p).uavs))]
    jobs = [(p, alg, seed) for p in a.scenarios for alg in a.algorithms for seed in range(a.seeds)]
    t0 = time.perf_counter()
    from executors import open_executor

    with open_executor(a.scheduler, a.workers, say=print) as ex:
        texts = {p: Path(p).read_text(encoding="utf-8") for p in a.scenarios}
        shortest = in_order(ex, _shortest_task, texts, sp_jobs)
        rows = in_order(ex, _run_task, texts, jobs)
        where = ex.description
    text = report(rows, shortest, names, a.algorithms)
    cmd = "python benchmarks/compare_bench.py " + " ".join(
        [f"--seeds {a.seeds}", f"--workers {a.workers}", f"--out {a.out}"]
        + (["--algorithms " + " ".join(a.algorithms)] if a.algorithms != list(ALGORITHMS) else [])
    )
    head = (
        f"# Planner comparison\n\nCommand: `{cmd}`\n\n(benchmark wall time {time.perf_counter() - t0:.0f} s, "
        f"on {where}, {os.cpu_count()} cores here; wall times are per run on one core "
        "while the machine is shared.)\n"
    )
    print(head + text)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "rows.json").write_text(json.dumps({"rows": rows, "shortest": shortest}))
    (a.out / "tables.md").write_text(head + text + "\n\n![convergence](convergence.png)\n")
    plot(rows, names, a.algorithms, a.out / "convergence.png")


if __name__ == "__main__":
    main()
