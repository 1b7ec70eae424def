"""Test helpers: synthetic plan.json folders (the planner's schema) over the bundled scenarios."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink import: MAVLink 2 messages

from planner.files.plan_file import PLAN_VERSION
from planner.world.dem import scenario_folder_files
from planner.world.scenario import Origin, Profile, Scenario, Terrain, load_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
PAPER_TOML = REPO / "scenarios" / "plateau_3uav_paper.toml"


def paper() -> Scenario:
    return load_scenario(PAPER_TOML)


def dogleg_paths(scenario: Scenario, n_wp: int = 5) -> dict[str, list[list[float]]]:
    """For each UAV: start, a bent line of interior points (pushed sideways off the straight line,
    climbing linearly, under the ceiling), target. Not terrain-clear: missions only check the ceiling
    (and the terrain under the holds and end loiters). The first leg runs along the start-target line,
    as a planner's does, so that the holds behind the starts stay clear of each other and the hills."""
    out = {}
    for i, u in enumerate(scenario.uavs):
        s, t = np.array(u.start_m), np.array(u.target_m)
        d = t[:2] - s[:2]
        side = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        pts = []
        for k in range(n_wp):
            f = k / (n_wp - 1)
            p = s + f * (t - s)
            g = max(0.0, (k - 1) / (n_wp - 2))  # 0 at the first interior point: the first leg is straight
            bump = np.sin(np.pi * g) * (1500.0 if i % 2 == 0 else -1200.0) * (1 + 0.3 * np.sin(5 * f))
            p[:2] += side * bump
            p[2] = min(p[2], u.profile.ceiling_m - 1.0)
            pts.append([round(float(c), 3) for c in p])
        pts[0], pts[-1] = list(map(float, u.start_m)), list(map(float, u.target_m))
        out[u.name] = pts
    return out


def polyline_length_m(pts: list[list[float]]) -> float:
    return float(np.linalg.norm(np.diff(np.array(pts), axis=0), axis=1).sum())


def write_plan_dir(
    folder: Path,
    scenario_toml: Path,
    paths: dict[str, list[list[float]]],
    mode: str = "cooperative",
    arrival_time_s: float | None = None,
    feasible: bool = True,
    speeds: dict[str, float] | None = None,
    scenario: Scenario | None = None,
) -> Path:
    """Write folder/plan.json (the planner's schema) and folder/scenario.toml; returns folder.
    Cooperative default T: the longest polyline at cruise speed (in a forecast wind: the mean of the
    cruise-speed times in that wind, as the planner chooses it); speed_mps = L / T per UAV."""
    scenario = scenario or load_scenario(scenario_toml)
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in scenario_folder_files(Path(scenario_toml), scenario.terrain.dem):  # as `cmpio plan` does
        (folder / name).write_bytes(data)
    prof = {u.name: u.profile for u in scenario.uavs}
    if mode == "cooperative" and arrival_time_s is None and scenario.wind.is_calm:
        arrival_time_s = max(polyline_length_m(p) / prof[n].cruise_mps for n, p in paths.items())
    elif mode == "cooperative" and arrival_time_s is None:  # in the forecast wind: the planner's choice of T
        from planner.wind_timing import path_time_s

        arrival_time_s = float(
            np.mean(
                [
                    path_time_s(np.array(p), prof[n].cruise_mps, scenario.wind, scenario.origin.base_altitude_msl_m)
                    for n, p in paths.items()
                ]
            )
        )
    uavs = []
    for name, pts in paths.items():
        length = polyline_length_m(pts)
        speed = (length / arrival_time_s) if mode == "cooperative" else prof[name].cruise_mps
        if mode == "cooperative" and not scenario.wind.is_calm:
            from planner.wind_timing import tas_for_time_mps

            speed = float(
                tas_for_time_mps(
                    np.array(pts),
                    arrival_time_s,
                    prof[name].min_mps,
                    prof[name].max_mps,
                    scenario.wind,
                    scenario.origin.base_altitude_msl_m,
                )
            )
        if speeds and name in speeds:
            speed = speeds[name]
        uavs.append(
            {
                "name": name,
                "profile": prof[name].name,
                "waypoints_m": pts,
                "length_m": length,
                "cost": {"distance_m": length, "altitude_m": 0.0, "threat": 0.0},
                "fitness": 1.0,
                "feasible": feasible,
                "violations": {},
                "speed_mps": speed,
                "window_s": [length / prof[name].max_mps, length / prof[name].min_mps],
                "best_objective_per_iteration": [1.0],
                "coordination_per_iteration": [1.0],
            }
        )
    plan = {
        "format": "cmpio-plan",
        "version": PLAN_VERSION,
        "scenario": scenario.name,
        "algorithm": "cm-pio",
        "seed": 1,
        "mode": mode,
        "feasible": feasible,
        "reasons": [] if feasible else ["separation UAV1/UAV2"],
        "evaluations": 100,
        "arrival_time_s": arrival_time_s if mode == "cooperative" else None,
        "separation": [],
        "uavs": uavs,
    }
    (folder / "plan.json").write_text(json.dumps(plan, indent=2))
    return folder


# A hand-made world for the golden file, independent of edits to the bundled scenario files.
GOLDEN_ORIGIN = Origin(lat_deg=34.0, lon_deg=92.0, base_altitude_msl_m=4000.0)


def golden_world() -> tuple[Terrain, Profile]:
    """Flat ground 50 m above the base altitude; a 40-60 m/s profile with 30 deg bank, ceiling 1200 m."""
    s = paper()
    flat = dataclasses.replace(s.terrain, datum_scale_m=0.0, datum_offset_m=50.0, z0_m=0.0, peaks=())
    prof = dataclasses.replace(s.uavs[0].profile, min_mps=40.0, max_mps=60.0, max_bank_deg=30.0, ceiling_m=1200.0)
    return flat, prof


def build_one(wps: np.ndarray, arrival_s: float, alt_frame: str = "relative", terrain=None, prof=None):
    """One UAV's mission over the golden world the way export_missions builds it (route speed for T, hold,
    stacked end loiter); returns (BuiltMission, hold Circle, end Circle)."""
    from mission.build import build_mission
    from mission.end_loiter import EndRequest, place_end_loiters
    from mission.hold import HoldRequest, first_leg_heading, loiter_radius_m, place_holds
    from mission.route_timing import eas_for_tas_mps, solve_route_speed

    g_terrain, g_prof = golden_world()
    terrain, prof = terrain or g_terrain, prof or g_prof
    base = GOLDEN_ORIGIN.base_altitude_msl_m
    wps = np.asarray(wps, dtype=float)
    sol, route = solve_route_speed(wps, arrival_s, prof.min_mps, prof.max_mps, prof.max_bank_deg, GOLDEN_ORIGIN, 0.0)
    assert sol.feasible
    r_h = loiter_radius_m(float(route.tas_mps[0]), prof.max_bank_deg, 1.25)
    (hold,), problems = place_holds([HoldRequest("UAV1", wps[0], first_leg_heading(wps), r_h, prof)], 1500.0,
                                    500.0, terrain)  # fmt: skip
    assert not problems
    last = (wps[-1] - wps[-2])[:2]
    r_e = loiter_radius_m(float(route.tas_mps[-1]), prof.max_bank_deg, 1.25)
    (end,), problems = place_end_loiters([EndRequest("UAV1", wps[-1], last / np.linalg.norm(last), r_e, prof)],
                                         "stacked", 150.0, 100.0, terrain)  # fmt: skip
    assert not problems
    hold_eas = float(eas_for_tas_mps(float(route.tas_mps[0]), np.array([base + wps[0, 2]]), 0.0, prof.min_mps,
                                     prof.max_mps)[0])  # fmt: skip
    built = build_mission(GOLDEN_ORIGIN, terrain, route, hold.circle, hold_eas, end, 0.0, alt_frame)
    return built, hold, end
