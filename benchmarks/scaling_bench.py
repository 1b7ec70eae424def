"""How cooperative planning time grows with the number of UAVs and of waypoints.

    python benchmarks/scaling_bench.py [--seeds 3] [--uavs 3 6 12 24] [--waypoints 11 21 41] [--algorithm cm-pio]

UAV scaling: scenarios generated in code from the paper world (plateau_3uav_paper: terrain, wind
zones, profile, Table 4 parameters): N UAVs start on the west edge (x = 0) at y = 1, 2, ..., N km
and fly to targets on the east edge (x = 20 km) at the same y, 1 km apart; the flight space grows
north to (N + 1) km when N > 19. Start heights: 300 m, or the floor + 20 m where the terrain is
higher; targets at 1000 m (or floor + 20 m). Waypoint scaling: the paper scenario with 11, 21 and 41
waypoints. Every run is cooperative (the co-evolution of Figure 3), with `--algorithm` (default: the
planner's default; `cm-pio` and `pio` use Table 4's population and iterations); wall time covers
`plan_scenario` (problem set-up, optimization and the judgement of the plan). Targets: 24 UAVs in
under a minute (CM-PIO), under 10 s (the default planner).
"""

from __future__ import annotations

import argparse
import copy
import time
import tomllib
from pathlib import Path

import numpy as np

from planner.optimizer import DEFAULT_PLANNER, PLANNERS
from planner.plan import plan_scenario
from planner.world.scenario import scenario_from_dict
from planner.world.terrain import terrain_height_m

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "plateau_3uav_paper.toml"


def west_east(n: int, spacing_m: float = 1000.0) -> dict:
    raw = tomllib.loads(PAPER.read_text())
    raw = copy.deepcopy(raw)
    raw["name"] = f"west_east_{n}uav"
    raw["space"]["y_max_m"] = max(raw["space"]["y_max_m"], (n + 1) * spacing_m)
    s0 = scenario_from_dict(copy.deepcopy(raw), PAPER)
    prof = s0.profiles[0]
    x_end = raw["space"]["x_max_m"]
    uavs = []
    for i in range(n):
        y = (i + 1) * spacing_m
        zs = []
        for x, z in ((0.0, 300.0), (x_end, 1000.0)):
            floor = float(terrain_height_m(s0.terrain, np.array([x]), np.array([y]))[0]) + prof.min_clearance_m
            zs.append(min(max(z, np.ceil(floor + 20.0)), prof.ceiling_m))
        uavs.append(
            {"name": f"U{i + 1:02d}", "profile": prof.name, "start_m": [0.0, y, zs[0]], "target_m": [x_end, y, zs[1]]}
        )
    raw["uavs"] = uavs
    return raw


def timed(scenario, seeds: int, algorithm: str) -> dict:
    walls, evals, feas = [], [], 0
    for seed in range(seeds):
        t0 = time.perf_counter()
        r = plan_scenario(scenario, algorithm, seed, cooperative=True)
        walls.append(time.perf_counter() - t0)
        evals.append(r.evaluations)
        feas += r.feasible
    w = float(np.median(walls))
    return {
        "wall_s": w,
        "max_s": max(walls),
        "evaluations": int(np.median(evals)),
        "eps": float(np.median(evals)) / w,
        "feasible": feas,
        "seeds": seeds,
    }


def slope(x, y) -> float:
    """Exponent b of y ~ x^b (least squares in log-log)."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--uavs", type=int, nargs="*", default=[3, 6, 12, 24])
    ap.add_argument("--waypoints", type=int, nargs="*", default=[11, 21, 41])
    ap.add_argument("--algorithm", choices=PLANNERS, default=DEFAULT_PLANNER)
    a = ap.parse_args()
    print(f"# Scaling of cooperative {a.algorithm} (median of {a.seeds} seeds, one process)\n")
    print("| UAVs | evaluations | wall median s | wall max s | evaluations/s | s per UAV | plans feasible |")
    print("|---|---|---|---|---|---|---|")
    res = []
    for n in a.uavs:
        r = timed(scenario_from_dict(west_east(n), f"west_east_{n}.toml"), a.seeds, a.algorithm)
        res.append(r)
        print(
            f"| {n} | {r['evaluations']:,} | {r['wall_s']:.2f} | {r['max_s']:.2f} | {r['eps']:,.0f} | "
            f"{r['wall_s'] / n:.2f} | {r['feasible']}/{r['seeds']} |",
            flush=True,
        )
    if len(res) > 1:
        print(
            f"\nWall time grows as N^{slope(a.uavs, [r['wall_s'] for r in res]):.2f} in the number of UAVs N "
            f"(log-log fit; evaluations grow as N^1, so the cost per evaluation grows as "
            f"N^{slope(a.uavs, [r['wall_s'] / r['evaluations'] for r in res]):.2f})."
        )

    print("\n| waypoints | evaluations | wall median s | wall max s | evaluations/s | plans feasible |")
    print("|---|---|---|---|---|---|")
    raw = tomllib.loads(PAPER.read_text())
    res = []
    for n_wp in a.waypoints:
        r_ = copy.deepcopy(raw)
        r_["algorithm"]["waypoints"] = n_wp
        r = timed(scenario_from_dict(r_, PAPER), a.seeds, a.algorithm)
        res.append(r)
        print(
            f"| {n_wp} | {r['evaluations']:,} | {r['wall_s']:.2f} | {r['max_s']:.2f} | {r['eps']:,.0f} | "
            f"{r['feasible']}/{r['seeds']} |",
            flush=True,
        )
    if len(res) > 1:
        print(
            f"\nWall time grows as n_wp^{slope(a.waypoints, [r['wall_s'] for r in res]):.2f} in the number of "
            "waypoints (same number of evaluations; the cost per path grows with its legs and the cooperative "
            "separation check with the legs of both paths)."
        )


if __name__ == "__main__":
    main()
