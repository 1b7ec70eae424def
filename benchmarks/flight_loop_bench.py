"""Our flight loop against raw JSBSim, per aircraft, measured in turn in one run.

raw: the same aircraft model (`cmpio_uav` by default) built and trimmed as the flight does
(flightsim/jsbsim_model.py `JsbsimAircraft.init_in_flight`), then `FGFDMExec.run()` at the same
120 Hz for the same simulated time: no autopilot, no state reads, no wind. ours: `simulate()` of
one UAV flying the 30 km zig-zag mission of benchmarks/flight_bench.py (JSBSim at 120 Hz, the
autopilot, navigator, wind and checks at 20 Hz, the trace built at the end). Both are timed in
CPU seconds of this process (`time.process_time`, so other work on a shared machine counts less than
in wall time) and reported as simulated seconds per CPU second; A and B alternate, and the ratio
ours / raw is taken pair by pair. The issue's target: at least 0.6.

    python benchmarks/flight_loop_bench.py [--aircraft cmpio_uav] [--repeat 3] [--profile]

`--profile` adds a cProfile of one of our flights (the 15 costliest functions by own time).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from flightsim.jsbsim_model import PHYSICS_HZ, JsbsimAircraft  # noqa: E402
from flightsim.route import route_from_mission  # noqa: E402
from flightsim.simulate import UavSetup, simulate  # noqa: E402
from flightsim.wind import WindField  # noqa: E402
from planner.world.atmosphere import eas2tas_at  # noqa: E402
from tests.flightsim.helpers import flat_scenario, make_mission  # noqa: E402

POINTS = [(0, 0, 300), (6000, 0, 300), (6000, 6000, 400), (12000, 6000, 400), (12000, 12000, 300), (18000, 12000, 300)]


def _setup(aircraft: str):
    s = flat_scenario()
    route = route_from_mission(make_mission(s.origin, POINTS, [50.0] * 5, 100.0), s.origin, 50.0)
    return s, route, UavSetup("A", 1, aircraft, s.profiles[0], route, 1)


def ours(aircraft: str) -> tuple[float, float]:
    """(simulated s, CPU s) of one flight through simulate()."""
    s, _, setup = _setup(aircraft)
    wind = WindField.from_scenario(s)
    c0 = time.process_time()
    (tr,) = simulate([setup], s, wind, 1200.0)
    return float(tr.t_s[-1] - tr.t_s[0]), time.process_time() - c0


def raw(aircraft: str, sim_s: float) -> tuple[float, float]:
    """(simulated s, CPU s) of the same model trimmed at the same start, then run() alone."""
    _, route, _ = _setup(aircraft)
    lat, lon, alt = route.start_lla
    c0 = time.process_time()
    ac = JsbsimAircraft(aircraft, seed=1)
    ac.init_in_flight(lat, lon, alt, route.initial_heading_rad, route.initial_eas_mps * eas2tas_at(alt, 0.0))
    run = ac.fdm.run
    for _ in range(round(sim_s * PHYSICS_HZ)):
        run()
    return sim_s, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", default="cmpio_uav")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    ours(args.aircraft)  # warm-up: imports, model files in the page cache
    rows = []
    for _ in range(args.repeat):
        sim_o, cpu_o = ours(args.aircraft)
        sim_r, cpu_r = raw(args.aircraft, sim_o)
        rows.append((sim_o / cpu_o, sim_r / cpu_r))
    load = os.getloadavg()
    print(f"flight loop vs raw JSBSim, {args.aircraft}, {rows and round(sim_o)} simulated s per flight")
    print(f"load average: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"{'pair':>4} {'ours sim-s/cpu-s':>17} {'raw sim-s/cpu-s':>16} {'ratio':>6}")
    for k, (o, r) in enumerate(rows):
        print(f"{k:>4} {o:>17.0f} {r:>16.0f} {o / r:>6.2f}")
    print(f"median ratio ours / raw: {statistics.median(o / r for o, r in rows):.2f} (target >= 0.6)")
    if args.profile:
        import cProfile
        import pstats

        prof = cProfile.Profile()
        prof.enable()
        ours(args.aircraft)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
