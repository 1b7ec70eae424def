"""What the JSBSim engine's ground station needs to keep a UAV's schedule (`cmpio fly --keep-schedule`).

The same inputs the ground station gives its keeper (flightsim/groundstation/fleet_plan.py): the
schedule's waypoints in the local frame (the route start S first, the target last) with their
`eta_s`, the legs' EAS items, T = `arrival_time_s`, and the vehicle's airspeed range from its .parm.
The waypoints' positions come from the mission file as the autopilot reads it (flightsim/route.py),
matched to the schedule by seq. `KeeperSetup.new()` gives a fresh `ScheduleKeeper` for each flight
(it holds state).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightsim.errors import FlightError
from flightsim.groundstation.keeper import ScheduleKeeper
from flightsim.route import Route
from flightsim.vehicle_params import VehicleParams
from planner.world.scenario import Profile


@dataclass(frozen=True)
class KeeperSetup:
    seqs: tuple[int, ...]  # NAV_WAYPOINT seq of S, the waypoints and the target
    waypoints_xy_m: tuple[tuple[float, float], ...]
    eta_s: tuple[float, ...]
    leg_eas_mps: tuple[float, ...]
    arrival_s: float
    eas_range_mps: tuple[float, float]
    reached_before_m: tuple[float, ...] = ()  # per waypoint: switch distance (target: acceptance radius)

    def new(self) -> ScheduleKeeper:
        return ScheduleKeeper(
            np.array(self.waypoints_xy_m),
            np.array(self.eta_s),
            np.array(self.leg_eas_mps),
            self.arrival_s,
            self.eas_range_mps,
            reached_before_m=np.array(self.reached_before_m) if self.reached_before_m else None,
        )

    def leg(self, wp_seq: int) -> int | None:
        """The keeper's leg (index of the waypoint being flown to) while the autopilot flies to NAV item
        `wp_seq`; None before S is passed (the run-in belongs to the release) and after the target."""
        if wp_seq in self.seqs[1:]:
            return self.seqs.index(wp_seq)
        return None


def keeper_setup(name: str, schedule: dict, route: Route, params: VehicleParams, profile: Profile) -> KeeperSetup:
    by_seq = {w.seq: w for w in route.waypoints}
    try:
        seqs = tuple(int(w["seq"]) for w in schedule["waypoints"])
        eta = tuple(float(w["eta_s"]) for w in schedule["waypoints"])
        legs = tuple(float(leg["speed_eas_mps"]) for leg in schedule["legs"])
        arrival = float(schedule["arrival_time_s"])
    except (KeyError, TypeError, ValueError) as err:
        raise FlightError(
            f"{name}.schedule.json: {err!r} is missing or malformed (schedule keeping needs "
            f"waypoints, legs and arrival_time_s)"
        ) from None
    missing = [s for s in seqs if s not in by_seq]
    if missing or len(legs) != len(seqs) - 1 or len(seqs) < 2:
        raise FlightError(
            f"{name}.schedule.json: its waypoints {list(seqs)} and {len(legs)} legs do not match "
            f"the mission's NAV_WAYPOINTs {sorted(by_seq)} (run `cmpio mission` again)"
        )
    # Without AIRSPEED_MIN/MAX in the .parm the profile's speed range bounds the trim.
    lo = params.airspeed_min_eas_mps if params.airspeed_min_eas_mps is not None else profile.min_mps
    hi = params.airspeed_max_eas_mps if params.airspeed_max_eas_mps is not None else profile.max_mps
    xy = tuple((float(by_seq[s].xyz_m[0]), float(by_seq[s].xyz_m[1])) for s in seqs)
    return KeeperSetup(seqs, xy, eta, legs, arrival, (float(lo), float(hi)), reached_before_m(schedule))


def reached_before_m(schedule: dict) -> tuple[float, ...]:
    """Per schedule waypoint, how far before it the schedule counts it reached: its switch distance,
    the target its acceptance radius (S: 0, its time is the route start)."""
    wps = schedule["waypoints"]
    out = [float(w.get("switch_distance_m", 0.0)) for w in wps]
    out[0] = 0.0
    out[-1] = float(schedule.get("target_acceptance_radius_m", out[-1]))
    return tuple(out)
