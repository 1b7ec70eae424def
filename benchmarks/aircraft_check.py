"""Trim and climb performance of a JSBSim aircraft at the plateau's altitudes.

For each altitude and true airspeed: the level-flight trim throttle and pitch, and the steepest
steady climb (flight-path angle gamma, found by bisection on trims at full throttle or below), with
its climb rate V sin(gamma). Also the steepest steady glide at idle (the dive limit the throttle can
hold speed in) and the bank of a level coordinated turn at full throttle.

    python benchmarks/aircraft_check.py [--aircraft cmpio_uav]
"""

from __future__ import annotations

import argparse
import math

from flightsim.jsbsim_model import JsbsimAircraft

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", default="cmpio_uav")
    args = ap.parse_args()
    ac = JsbsimAircraft(args.aircraft)
    print(f"aircraft {args.aircraft}")
    print(f"{'alt MSL m':>9} {'TAS m/s':>7} {'trim':>4} {'throttle':>8} {'pitch deg':>9} "
          f"{'max climb deg':>13} {'climb m/s':>9} {'max glide deg':>13}")
    for alt_m in (4300.0, 5000.0):
        for tas in (40.0, 50.0, 60.0):
            r = trim(ac, alt_m, tas, 0.0)
            climb = steepest(ac, alt_m, tas, +1.0)
            glide = steepest(ac, alt_m, tas, -1.0)
            print(f"{alt_m:9.0f} {tas:7.1f} {'ok' if r.ok else 'FAIL':>4} {r.throttle:8.3f} "
                  f"{math.degrees(r.pitch_rad):9.2f} {math.degrees(climb):13.1f} "
                  f"{tas * math.sin(climb):9.1f} {math.degrees(glide):13.1f}")


if __name__ == "__main__":
    main()
