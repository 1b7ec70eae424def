"""Trim and climb performance of a JSBSim aircraft at the plateau's altitudes.

For each altitude and true airspeed: the level-flight trim throttle and pitch, and the steepest
steady climb (flight-path angle gamma, found by bisection on trims at full throttle or below), with
its climb rate V sin(gamma). Also the steepest steady glide at idle (the dive limit the throttle can
hold speed in) and the bank of a level coordinated turn at full throttle.

Then closed loop, with cmpio's autopilot on a flat plateau at 4000 m MSL: a 6 km level leg at each
speed at 4.3 and 5.0 km MSL, and a 6 km leg climbing (and one descending) at the given angle at each
speed from 4.3 km (4.9 km for the descent): mean and worst airspeed and altitude error and the largest
throttle, from 20 s after the release.

    python benchmarks/aircraft_check.py [--aircraft cmpio_uav] [--climb-deg 7] [--dive-deg 6]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flightsim.jsbsim_model import JsbsimAircraft
from flightsim.route import route_from_mission
from flightsim.simulate import UavSetup, simulate
from flightsim.wind import WindField
from tests.flightsim.helpers import flat_scenario, make_mission

LAT_DEG, LON_DEG = 34.0, 92.0


def trim(ac: JsbsimAircraft, alt_m: float, tas_mps: float, gamma_rad: float):
    return ac.init_in_flight(LAT_DEG, LON_DEG, alt_m, 0.0, tas_mps, gamma_rad)


def steepest(ac: JsbsimAircraft, alt_m: float, tas_mps: float, sign: float) -> float:
    """Largest |gamma| (rad, climb for sign +1, descent for -1) whose trim keeps the throttle in [0, 1]."""
    lo, hi = 0.0, math.radians(40.0)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        r = trim(ac, alt_m, tas_mps, sign * mid)
        good = r.ok and 0.0 <= r.throttle <= 0.999 and (sign > 0 or r.throttle >= 0.001)
        lo, hi = (mid, hi) if good else (lo, mid)
    return lo


def closed_loop(aircraft: str, z0_m: float, z1_m: float, tas: float, climb_deg: float, dive_deg: float):
    s = flat_scenario()
    prof = dataclasses.replace(s.profiles[0], max_climb_deg=climb_deg, max_dive_deg=dive_deg, aircraft=aircraft)
    pts = [(0.0, 0.0, z0_m), (6000.0, 0.0, z1_m), (9000.0, 0.0, z1_m)]
    route = route_from_mission(make_mission(s.origin, pts, [tas, tas], 30.0), s.origin, tas)
    (tr,) = simulate([UavSetup("A", 1, aircraft, prof, route, 1)], s, WindField.from_scenario(s), 400.0)
    on = (tr.t_s > 20.0) & (tr.xyz_m[:, 0] < 5800.0)
    se, ae = tr.speed_err_mps[on], tr.alt_err_m[on]
    return (
        float(np.mean(np.abs(se))),
        float(np.max(np.abs(se))),
        float(np.mean(np.abs(ae))),
        float(np.max(np.abs(ae))),
        float(np.max(tr.throttle[on])),
        tr.failure,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", default="cmpio_uav")
    ap.add_argument("--climb-deg", type=float, default=7.0)
    ap.add_argument("--dive-deg", type=float, default=6.0)
    args = ap.parse_args()
    ac = JsbsimAircraft(args.aircraft)
    print(f"aircraft {args.aircraft}")
    print(
        f"{'alt MSL m':>9} {'TAS m/s':>7} {'trim':>4} {'throttle':>8} {'pitch deg':>9} "
        f"{'max climb deg':>13} {'climb m/s':>9} {'max glide deg':>13}"
    )
    for alt_m in (4300.0, 5000.0):
        for tas in (40.0, 50.0, 60.0):
            r = trim(ac, alt_m, tas, 0.0)
            climb = steepest(ac, alt_m, tas, +1.0)
            glide = steepest(ac, alt_m, tas, -1.0)
            print(
                f"{alt_m:9.0f} {tas:7.1f} {'ok' if r.ok else 'FAIL':>4} {r.throttle:8.3f} "
                f"{math.degrees(r.pitch_rad):9.2f} {math.degrees(climb):13.1f} "
                f"{tas * math.sin(climb):9.1f} {math.degrees(glide):13.1f}"
            )

    print(f"\nclosed loop (autopilot), 6 km legs; climb {args.climb_deg:g} deg, descent {args.dive_deg:g} deg")
    print(
        f"{'case':<22} {'TAS m/s':>7} {'|dV| mean':>9} {'|dV| max':>8} {'|dh| mean':>9} {'|dh| max':>8} "
        f"{'max thr':>7}  result"
    )
    climb_m = 6000.0 * math.tan(math.radians(args.climb_deg))
    dive_m = 6000.0 * math.tan(math.radians(args.dive_deg))
    cases = [
        ("level 4.3 km", 300.0, 300.0),
        ("level 5.0 km", 1000.0, 1000.0),
        ("climb from 4.3 km", 300.0, 300.0 + climb_m),
        ("descent from 4.9 km", 900.0, 900.0 - dive_m),
    ]
    for label, z0, z1 in cases:
        for tas in (40.0, 50.0, 60.0):
            sm, sx, am, ax, thr, fail = closed_loop(args.aircraft, z0, z1, tas, args.climb_deg, args.dive_deg)
            print(f"{label:<22} {tas:7.1f} {sm:9.2f} {sx:8.2f} {am:9.1f} {ax:8.1f} {thr:7.2f}  {fail or 'ok'}")


if __name__ == "__main__":
    main()
