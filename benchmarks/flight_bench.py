"""Flight-simulation cost: real-time factor per aircraft, and wall time of whole validations.

1. Real-time factor: one UAV flying a 30 km zig-zag mission (about 10 min) through `simulate()`,
   JSBSim at 120 Hz, autopilot at 20 Hz, per aircraft model.
2. Validation wall time (`fly_plan_dir`: load, fly, check, write flight.json, CSV and tlog files) of
   the plateau scenario with 3 UAVs, and of the same plateau (flattened, so no flight ends early on
   a hill) with 3, 6 and 12 UAVs on synthetic dog-leg missions written by mission.export.
   If the planner can plan `plateau_3uav_paper`, its plan is flown too.

    python benchmarks/flight_bench.py
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from flightsim.fly import fly_plan_dir  # noqa: E402
from flightsim.route import route_from_mission  # noqa: E402
from flightsim.simulate import UavSetup, simulate  # noqa: E402
from flightsim.wind import WindField  # noqa: E402
from planner.world.scenario import load_scenario  # noqa: E402
from tests.flightsim.helpers import flat_scenario, flat_toml, make_mission, write_plan  # noqa: E402

PAPER = REPO / "scenarios" / "plateau_3uav_paper.toml"


def realtime_factor(aircraft: str) -> tuple[float, float]:
    s = flat_scenario()
    pts = [(0, 0, 300), (6000, 0, 300), (6000, 6000, 400), (12000, 6000, 400), (12000, 12000, 300), (18000, 12000, 300)]
    route = route_from_mission(make_mission(s.origin, pts, [50.0] * 5, 100.0), s.origin, 50.0)
    setup = UavSetup("A", 1, aircraft, s.profiles[0], route, 1)
    t0 = time.perf_counter()
    (tr,) = simulate([setup], s, WindField.from_scenario(s), 1200.0)
    wall = time.perf_counter() - t0
    return float(tr.t_s[-1]), wall


def timed_validation(d: Path) -> tuple[float, float, int, bool]:
    t0 = time.perf_counter()
    rep = fly_plan_dir(d, progress=False)
    wall = time.perf_counter() - t0
    flight = json.loads((d / "flight.json").read_text())
    sim_s = max((u["arrival_time_s"] or 0.0) for u in flight["uavs"])
    return wall, sim_s, len(flight["uavs"]), rep.passed


def main() -> None:
    print("real-time factor per aircraft (one UAV, simulate() only)")
    print(f"{'aircraft':<10} {'sim s':>7} {'wall s':>7} {'x real time':>11}")
    for ac in ("cmpio_uav", "c172p"):
        sim_s, wall = realtime_factor(ac)
        print(f"{ac:<10} {sim_s:7.1f} {wall:7.2f} {sim_s / wall:11.0f}")

    root = Path(tempfile.mkdtemp(prefix="cmpio_flight_bench_"))
    try:
        print("\nvalidation wall time (fly_plan_dir: fly, check, write outputs)")
        print(f"{'plan':<38} {'UAVs':>4} {'sim s':>7} {'wall s':>7} {'UAV-s per wall s':>16} {'passed':>6}")
        rows = []
        try:
            from mission.export import export_missions as _export
            from planner.plan import plan_scenario

            d = root / "plateau_planned"
            d.mkdir()
            shutil.copyfile(PAPER, d / "scenario.toml")
            res = plan_scenario(load_scenario(d / "scenario.toml"), seed=0)
            (d / "plan.json").write_text(json.dumps(res.to_dict(), indent=2))
            _export(d, allow_infeasible=True)
            rows.append(("plateau_3uav_paper, planner (seed 0)", d))
        except Exception as err:  # the planner is optional here
            print(f"(planner not usable: {err})")
        rows.append(("plateau_3uav_paper, dog-leg missions", write_plan(root, "paper3", PAPER.read_text())))
        for n in (3, 6, 12):
            rows.append(("flat plateau, dog-leg missions", write_plan(root, f"flat{n}", flat_toml(n))))
        for label, d in rows:
            wall, sim_s, n, passed = timed_validation(d)
            print(f"{label:<38} {n:>4} {sim_s:7.1f} {wall:7.2f} {n * sim_s / wall:16.0f} {passed!s:>6}")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
