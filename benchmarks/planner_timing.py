"""Planning wall time on one core, serially (no other work on the machine): median over seeds.

python benchmarks/planner_timing.py [--seeds 10]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from planner.plan import plan_scenario
from planner.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    a = ap.parse_args()
    print("| scenario | UAVs | mode | algorithm | evaluations | wall median s | wall max s | evaluations/s |")
    print("|---|---|---|---|---|---|---|---|")
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        s = load_scenario(path)
        one = s.__class__(**{**s.__dict__, "uavs": s.uavs[:1]})
        cases = [(one, "1 of them", False), (s, "all", False), (s, "all", True)]
        for sc, label, coop in cases:
            for alg in ("pio", "cm-pio"):
                walls, evals = [], 0
                for seed in range(a.seeds):
                    t0 = time.perf_counter()
                    r = plan_scenario(sc, alg, seed, coop)
                    walls.append(time.perf_counter() - t0)
                    evals = r.evaluations
                mode = "cooperative" if coop else "independent"
                print(
                    f"| {s.name} | {len(sc.uavs)} ({label}) | {mode} | {alg} | {evals} | {np.median(walls):.2f} | "
                    f"{max(walls):.2f} | {evals / np.median(walls):,.0f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
