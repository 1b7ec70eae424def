"""From the telemetry the ground station received to the flight checks: one trace per vehicle on the
route clock (t = UTC − t0), then `flightsim.checks.check_flight`, the same checks as a JSBSim flight.

Telemetry is irregular (a lossy link drops fixes, a router may reorder them): every vehicle's samples
are put on one 10 Hz grid of route time by linear interpolation, never across a gap longer than
`MAX_GAP_S` (there the trace has no samples and nothing is judged). Each vehicle is judged over the
time it was heard, so a vehicle lost mid-route does not cut the survivors' traces.
"""

from __future__ import annotations

import math
import re

import numpy as np

from flightsim.checks import FlightResult, check_flight
from flightsim.groundstation.fleet_plan import FleetPlan, UavPlan, last_leg
from flightsim.simulate import Trace
from flightsim.wind import WindField
from planner.world.geodesy import geodetic_to_local
from planner.world.terrain import terrain_height_m

TRACE_HZ = 10.0
MAX_GAP_S = 5.0
_WP_TEXT = re.compile(r"(Reached|Passed) waypoint #(\d+)")


def traces(fleet: FleetPlan, samples: dict[str, dict], t0_utc_s: float, failures: dict[str, str | None]) -> list:
    """One Trace per UAV with telemetry (`samples`: name -> FleetVehicle.samples())."""
    scenario = fleet.scenario
    wind = WindField.from_scenario(scenario, 0.0)
    spans = [(d["utc_s"][0], d["utc_s"][-1]) for d in samples.values() if d["utc_s"].size]
    if not spans:
        return []
    lo = min(s[0] for s in spans) - t0_utc_s
    hi = max(s[1] for s in spans) - t0_utc_s
    grid = np.round(np.arange(math.ceil(lo * TRACE_HZ), math.floor(hi * TRACE_HZ) + 1) / TRACE_HZ, 3)
    out = []
    for u in fleet.uavs:
        d = samples.get(u.name)
        if d is None or d["utc_s"].size < 2:
            continue
        out.append(_trace(fleet, u, d, t0_utc_s, grid, wind, failures.get(u.name)))
    return out


def fleet_traces(fleet: FleetPlan, fr) -> list:
    """The traces of a flown fleet (`fr`: a FleetResult with a route start t0), as `traces` makes them.
    A vehicle is judged from its arming on: parked on its launch site before, it is not in the air (the
    plan counts a climb-out only against the UAVs launched before it; grid_8uav's sites are 600 m apart,
    and a climb-out passed a parked neighbour at 338 m)."""
    samples = {v.name: v.samples(since_utc_s=v.armed_at) for v in fr.vehicles}
    failures = {v.name: v.failure or ("held on its hold: release missed" if v.held else None) for v in fr.vehicles}
    return traces(fleet, samples, fr.t0_utc_s, failures)


def _trace(fleet: FleetPlan, u: UavPlan, data: dict, t0: float, grid: np.ndarray, wind: WindField, failure) -> Trace:
    scenario = fleet.scenario
    t = data["utc_s"] - t0
    keep = np.concatenate([[True], np.diff(t) > 0])
    t = t[keep]
    # grid instants inside the telemetry, not across a gap
    idx = np.searchsorted(t, grid)
    inside = (idx > 0) & (idx < t.size)
    ok_gap = np.zeros(grid.size, dtype=bool)
    ok_gap[inside] = (t[idx[inside]] - t[idx[inside] - 1]) <= MAX_GAP_S
    exact = np.isin(np.round(grid * 1000), np.round(t * 1000))
    on = ok_gap | exact

    def on_grid(a: np.ndarray) -> np.ndarray:
        a = a[keep]
        if a.ndim == 1:
            return np.interp(grid, t, a, left=np.nan, right=np.nan)
        return np.stack([np.interp(grid, t, a[:, j], left=np.nan, right=np.nan) for j in range(a.shape[1])], 1)

    lla = on_grid(data["lla"])
    att = on_grid(data["att_rad"])
    vals = [on_grid(data[k]) for k in ("airspeed_mps", "groundspeed_mps", "throttle")]
    v_ned = on_grid(data["v_ned_mps"])
    # Only instants with every value known (attitude and airspeed come in their own messages)
    ok = on & np.isfinite(lla).all(axis=1) & np.isfinite(att).all(axis=1) & np.isfinite(v_ned).all(axis=1)
    for a in vals:
        ok &= np.isfinite(a)
    gi = grid[ok]
    xyz = geodetic_to_local(scenario.origin, lla[ok]) if ok.any() else np.zeros((0, 3))
    seq = np.round(np.interp(gi, t, data["wp_seq"][keep].astype(float))).astype(int)
    prev, target = last_leg(scenario, u.mission)
    arrival = arrival_s(xyz, gi, prev, target, u.target_radius_m)
    past = seq > 1
    return Trace(
        name=u.name,
        sysid=u.sysid,
        t_s=gi,
        lla=lla[ok],
        xyz_m=xyz,
        att_rad=att[ok],
        tas_mps=vals[0][ok],
        gs_mps=vals[1][ok],
        vz_mps=-v_ned[ok][:, 2],
        throttle=vals[2][ok],
        wind_mps=np.zeros((gi.size, 3)),
        wp_seq=seq,
        terrain_m=terrain_height_m(scenario.terrain, xyz[:, 0], xyz[:, 1]),
        v_ne_mps=v_ned[ok][:, :2],
        rates_radps=np.zeros((gi.size, 3)),
        inside=wind.inside(xyz),
        xtrack_m=np.full(gi.size, np.nan),
        alt_err_m=np.full(gi.size, np.nan),
        speed_err_mps=np.full(gi.size, np.nan),
        arrival_time_s=arrival,
        closest_target_m=float(np.min(np.hypot(xyz[:, 0] - target[0], xyz[:, 1] - target[1])))
        if xyz.size
        else math.inf,
        failure=failure,
        airborne_from_s=float(gi[int(np.argmax(past))]) if past.any() else math.inf,
    )


def arrival_s(xyz: np.ndarray, t: np.ndarray, prev: np.ndarray, target: np.ndarray, radius: float) -> float | None:
    """First time after the route start that the aircraft is within the target's acceptance radius
    of it along the last leg (the remaining along-track distance), as the schedule predicts it."""
    if t.size < 2:
        return None
    d = target[:2] - prev[:2]
    unit = d / np.hypot(*d)
    rel = target[:2] - xyz[:, :2]
    along = rel @ unit
    lateral = np.abs(rel[:, 0] * unit[1] - rel[:, 1] * unit[0])
    near = (lateral < 500.0) & (np.hypot(rel[:, 0], rel[:, 1]) < 2000.0)
    hit = np.zeros(t.size, dtype=bool)
    hit[1:] = (t[1:] >= 0) & (along[1:] <= radius) & (along[:-1] > radius) & near[1:]
    if not hit.any():
        return None
    k = int(np.argmax(hit))
    a0, a1 = along[k - 1] - radius, along[k] - radius
    return float(t[k - 1] + a0 / (a0 - a1) * (t[k] - t[k - 1]))


def judge(fleet: FleetPlan, trs: list[Trace]) -> FlightResult:
    planned = {u.name: u.arrival_s for u in fleet.uavs}
    return check_flight(trs, fleet.scenario, fleet.planned_arrival_s, planned)


def survivors_spread_s(result: FlightResult) -> float | None:
    """The spread of the vehicles that arrived (the fleet's spread is None when one did not)."""
    arr = [u.arrival_time_s for u in result.uavs if u.arrival_time_s is not None]
    return max(arr) - min(arr) if len(arr) >= 2 else None


def waypoint_times(u: UavPlan, events: list, t0: float) -> list[tuple[int, float, float | None]]:
    """Per planned waypoint: the schedule's time and when ArduPlane reported it reached (route time).
    ArduPlane's MISSION_ITEM_REACHED names the DO item that follows a waypoint (the two complete in the
    same instant), so the waypoint comes from its own text: "Reached/Passed waypoint #N dist D"."""
    reached: dict[int, float] = {}
    for t, text in events:
        m = _WP_TEXT.search(text)
        if m and t is not None:
            reached.setdefault(int(m.group(2)), t - t0)
    return [
        (int(w["seq"]), float(w["eta_s"]), None if int(w["seq"]) not in reached else round(reached[int(w["seq"])], 3))
        for w in u.schedule["waypoints"]
    ]


def what_happened(v: dict) -> str:
    """A vehicle's outcome in a report line, from execution.json's `vehicles` entry."""
    what = "held (release missed)" if v.get("held") else v.get("phase", "")
    if v.get("link_lost_events"):
        what += f", link lost {v['link_lost_events']}x"
    return what
