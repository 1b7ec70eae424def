"""Planner benchmark: 30 seeds of PIO and CM-PIO on every bundled scenario, independent and
cooperative. Prints Markdown tables (feasibility, fitness, length, wall time, Table 6 side by side,
cooperative windows and T). Not a test: it measures.

    python benchmarks/planner_bench.py [--seeds 30] [--scenarios scenarios/*.toml] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from planner.plan import plan_scenario
from planner.world.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAPER_TABLE6 = {"UAV1": (30.765, 30.765), "UAV2": (28.564, 28.793), "UAV3": (24.614, 26.004)}


def one(args):
    path, algorithm, seed, cooperative = args
    s = load_scenario(path)
    t0 = time.perf_counter()
    r = plan_scenario(s, algorithm, seed, cooperative)
    wall = time.perf_counter() - t0
    d = r.to_dict()
    return {
        "scenario": s.name,
        "algorithm": algorithm,
        "seed": seed,
        "cooperative": cooperative,
        "wall_s": wall,
        "feasible": d["feasible"],
        "T": d["arrival_time_s"],
        "reasons": d["reasons"],
        "evaluations": d["evaluations"],
        "separation": d["separation"],
        "uavs": [
            {k: u[k] for k in ("name", "length_m", "fitness", "feasible", "window_s", "speed_mps")} for u in d["uavs"]
        ],
    }


def q(values, p):
    return float(np.percentile(values, p))


def report(rows: list[dict], scenarios: list[str]) -> str:
    out = []
    for name in scenarios:
        out.append(f"\n### {name}\n")
        sub = [r for r in rows if r["scenario"] == name]
        n_seeds = len({r["seed"] for r in sub})
        out.append(
            f"{n_seeds} seeds per row. Fitness is eq 16 (metres-weighted); length in km; wall time of one "
            "whole plan (all UAVs) on one core.\n"
        )
        out.append(
            "| mode | algorithm | set feasible | UAV | UAV feasible | fitness median | best | worst | "
            "length median km | best | worst | wall median s |"
        )
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for coop in (False, True):
            for alg in ("pio", "cm-pio"):
                rs = [r for r in sub if r["algorithm"] == alg and r["cooperative"] == coop]
                if not rs:
                    continue
                mode = "cooperative" if coop else "independent"
                set_ok = sum(r["feasible"] for r in rs)
                wall = np.median([r["wall_s"] for r in rs])
                for i, u in enumerate(rs[0]["uavs"]):
                    fit = [r["uavs"][i]["fitness"] for r in rs]
                    ln = [r["uavs"][i]["length_m"] / 1000 for r in rs]
                    ok = sum(r["uavs"][i]["feasible"] for r in rs)
                    out.append(
                        f"| {mode} | {alg} | {set_ok}/{len(rs)} | {u['name']} | {ok}/{len(rs)} | "
                        f"{np.median(fit):.1f} | {min(fit):.1f} | {max(fit):.1f} | {np.median(ln):.3f} | "
                        f"{min(ln):.3f} | {max(ln):.3f} | {wall:.2f} |"
                    )
        coop = [r for r in sub if r["cooperative"] and r["algorithm"] == "cm-pio"]
        ind = [r for r in sub if not r["cooperative"] and r["algorithm"] == "cm-pio"]
        if coop and ind:
            out.append(
                "\nCM-PIO, median over seeds: lengths without and with cooperation, arrival windows, T"
                + (" (paper's Table 6 beside)" if name == "plateau_3uav_paper" else "")
                + "\n"
            )
            hdr = "| UAV | without km | with km | window s (median) | speed m/s |"
            sep = "|---|---|---|---|---|"
            if name == "plateau_3uav_paper":
                hdr += " paper without km | paper with km |"
                sep += "---|---|"
            out.append(hdr)
            out.append(sep)
            for i, u in enumerate(coop[0]["uavs"]):
                w = np.median([r["uavs"][i]["window_s"] for r in coop], axis=0)
                line = (
                    f"| {u['name']} | {np.median([r['uavs'][i]['length_m'] for r in ind]) / 1000:.3f} | "
                    f"{np.median([r['uavs'][i]['length_m'] for r in coop]) / 1000:.3f} | "
                    f"{w[0]:.1f}-{w[1]:.1f} | {np.median([r['uavs'][i]['speed_mps'] for r in coop]):.2f} |"
                )
                if name == "plateau_3uav_paper" and u["name"] in PAPER_TABLE6:
                    line += f" {PAPER_TABLE6[u['name']][0]:.3f} | {PAPER_TABLE6[u['name']][1]:.3f} |"
                out.append(line)
            ts = [r["T"] for r in coop if r["T"] is not None]
            sep_e = [min(p["min_early_m"] for p in r["separation"]) for r in coop if r["separation"]]
            sep_l = [min(p["min_late_m"] for p in r["separation"]) for r in coop if r["separation"]]
            out.append(
                f"\nCommon arrival time T: median {np.median(ts):.1f} s (range {min(ts):.1f}-{max(ts):.1f}). "
                f"Closest pair before 80 %: median {np.median(sep_e):.0f} m, worst {min(sep_e):.0f} m; "
                f"after: median {np.median(sep_l):.0f} m, worst {min(sep_l):.0f} m. "
                f"Wall time median {np.median([r['wall_s'] for r in coop]):.2f} s, "
                f"max {max(r['wall_s'] for r in coop):.2f} s."
            )
            bad = [r for r in coop if not r["feasible"]]
            for r in bad:
                out.append(f"- seed {r['seed']} infeasible: {'; '.join(r['reasons'][:3])}")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--scenarios", nargs="*", default=sorted(str(p) for p in (ROOT / "scenarios").glob("*.toml")))
    ap.add_argument("--algorithms", nargs="*", default=["pio", "cm-pio"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="also write rows.json and tables.md here")
    a = ap.parse_args()
    jobs = [
        (p, alg, seed, coop)
        for p in a.scenarios
        for coop in (False, True)
        for alg in a.algorithms
        for seed in range(a.seeds)
    ]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(one, jobs, chunksize=4))
    names = list(dict.fromkeys(load_scenario(p).name for p in a.scenarios))
    text = report(rows, names)
    print(text)
    print(f"\n(benchmark wall time {time.perf_counter() - t0:.0f} s with {a.workers} worker processes)")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "rows.json").write_text(json.dumps(rows, indent=1))
        (a.out / "tables.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
