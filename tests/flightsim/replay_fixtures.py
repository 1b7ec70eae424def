"""Synthetic plan folders for the replay and figure tests (and the replay benchmark).

`make_plan_folder(dir)` writes what the other steps would: `scenario.toml` (the paper scenario),
`plan.json`, `convergence.json`, one `<name>.trajectory.csv` per UAV at 10 Hz and `flight.json`. The
numbers are made up but consistent: each UAV flies its planned polyline at a constant speed chosen
so that all arrive together after `duration_s`, and every CSV column is derived from that motion.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flightsim.outputs import TRAJECTORY_COLUMNS
from planner.files.plan_file import PLAN_FORMAT, PLAN_VERSION
from planner.world.scenario import Scenario, load_scenario
from planner.world.terrain import terrain_height_m

REPO = Path(__file__).resolve().parents[2]
PAPER_SCENARIO = REPO / "scenarios" / "plateau_3uav_paper.toml"
COLUMNS = TRAJECTORY_COLUMNS  # the synthetic CSVs are written in the flight step's format
EARTH_RADIUS_M = 6_371_000.0
RATE_HZ = 10.0
# Lateral bow of each synthetic path (m, to the left of the start-target line), so the paths differ.
BOWS_M = (1500.0, 600.0, -900.0)


def synthetic_waypoints(scenario: Scenario, index: int, n_wp: int = 11) -> np.ndarray:
    """(n_wp, 3) waypoints from start to target: a bowed line, at least 200 m above the terrain."""
    u = scenario.uavs[index]
    start = np.asarray(u.start_m)
    target = np.asarray(u.target_m)
    s = np.linspace(0.0, 1.0, n_wp)
    xy = start[:2] + s[:, None] * (target[:2] - start[:2])
    along = (target[:2] - start[:2]) / np.linalg.norm(target[:2] - start[:2])
    left = np.array([-along[1], along[0]])
    xy = xy + (BOWS_M[index % len(BOWS_M)] * np.sin(np.pi * s))[:, None] * left
    z = start[2] + s * (target[2] - start[2])
    ground = terrain_height_m(scenario.terrain, xy[:, 0], xy[:, 1])
    inner = slice(1, -1)
    z[inner] = np.minimum(np.maximum(z[inner], ground[inner] + 200.0), u.profile.ceiling_m)
    return np.column_stack([xy, z])


def _polyline_positions(wps: np.ndarray, distance_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 3) at arc lengths `distance_m` (n,) along `wps`, and the index of the next waypoint."""
    seg = np.linalg.norm(np.diff(wps, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    xyz = np.column_stack([np.interp(distance_m, cum, wps[:, k]) for k in range(3)])
    next_wp = np.clip(np.searchsorted(cum, distance_m, side="right"), 1, len(wps) - 1)
    return xyz, next_wp


def synthetic_trajectory(scenario: Scenario, wps: np.ndarray, duration_s: float) -> dict[str, np.ndarray]:
    """Every trajectory column, (n,) each, for a constant-speed flight along `wps` lasting `duration_s`."""
    length = float(np.linalg.norm(np.diff(wps, axis=0), axis=1).sum())
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / RATE_HZ)
    speed = length / duration_s
    xyz, next_wp = _polyline_positions(wps, np.minimum(t * speed, length))
    vel = np.gradient(xyz, t, axis=0)
    heading_rad = np.arctan2(vel[:, 0], vel[:, 1])  # from north, clockwise
    turn_rate = np.gradient(np.unwrap(heading_rad), t)
    roll_deg = np.degrees(np.arctan(speed * turn_rate / 9.81))
    pitch_deg = np.degrees(np.arctan2(vel[:, 2], np.hypot(vel[:, 0], vel[:, 1])))
    o = scenario.origin
    lat = o.lat_deg + np.degrees(xyz[:, 1] / EARTH_RADIUS_M)
    lon = o.lon_deg + np.degrees(xyz[:, 0] / (EARTH_RADIUS_M * math.cos(math.radians(o.lat_deg))))
    wind = np.zeros((len(t), 3))
    for w in scenario.wind_zones:
        inside = np.linalg.norm(xyz - w.centre_m, axis=1) <= w.radius_m
        wind[inside] += (w.wind_east_mps, w.wind_north_mps, w.wind_up_mps)
    ground = terrain_height_m(scenario.terrain, xyz[:, 0], xyz[:, 1])
    # A small airspeed ripple so the airspeed plot is not a flat line.
    airspeed = speed + 0.8 * np.sin(t / 40.0)
    return {
        "t_s": t,
        "x_m": xyz[:, 0],
        "y_m": xyz[:, 1],
        "z_m": xyz[:, 2],
        "lat_deg": lat,
        "lon_deg": lon,
        "alt_msl_m": xyz[:, 2] + o.base_altitude_msl_m,
        "roll_deg": roll_deg,
        "pitch_deg": pitch_deg,
        "yaw_deg": np.degrees(heading_rad) % 360.0,
        "airspeed_mps": airspeed,
        "groundspeed_mps": np.linalg.norm(vel[:, :2], axis=1),
        "wind_east_mps": wind[:, 0],
        "wind_north_mps": wind[:, 1],
        "wind_up_mps": wind[:, 2],
        "wp_seq": next_wp.astype(float),
        "height_above_terrain_m": xyz[:, 2] - ground,
    }


def write_trajectory_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    table = np.column_stack([cols[c] for c in COLUMNS])
    fmt = ["%.1f"] + ["%.3f"] * 3 + ["%.7f"] * 2 + ["%.3f"] * 9 + ["%d", "%.3f"]
    np.savetxt(path, table, delimiter=",", header=",".join(COLUMNS), comments="", fmt=fmt)


def _convergence(n: int, start: float, end: float, rate: float) -> list[float]:
    k = np.arange(n)
    return [round(float(v), 6) for v in end + (start - end) * np.exp(-rate * k)]


def make_plan_folder(
    folder: Path,
    *,
    duration_s: float = 600.0,
    flight: bool = True,
    convergence: bool = True,
    early_separation_m: float | None = None,
) -> Path:
    """Write a synthetic plan folder into `folder` (created if needed) and return it.

    `flight=False` leaves out the trajectories and flight.json (a plan-only folder);
    `early_separation_m` overrides D in the copied scenario (a large D forces separation events)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = PAPER_SCENARIO.read_text()
    if early_separation_m is not None:
        text = text.replace("early_separation_m = 500.0", f"early_separation_m = {early_separation_m!r}")
    (folder / "scenario.toml").write_text(text)
    scenario = load_scenario(folder / "scenario.toml")
    n_iter = scenario.algorithm.map_compass_iterations + scenario.algorithm.landmark_iterations

    uavs, trajectories = [], {}
    for i, u in enumerate(scenario.uavs):
        wps = synthetic_waypoints(scenario, i)
        length = float(np.linalg.norm(np.diff(wps, axis=0), axis=1).sum())
        uavs.append(
            {
                "name": u.name,
                "waypoints_m": np.round(wps, 3).tolist(),
                "length_m": round(length, 3),
                "fitness": round(length / 1000.0, 6),
                "feasible": True,
                "speed_mps": round(length / duration_s, 4),
                "window_s": [duration_s - 20.0, duration_s + 20.0],
                "best_objective_per_iteration": _convergence(n_iter, 60.0 + 5 * i, length / 1000.0, 0.05),
                "coordination_per_iteration": _convergence(n_iter, 0.9 - 0.1 * i, 0.02, 0.04),
            }
        )
        if flight:
            trajectories[u.name] = synthetic_trajectory(scenario, wps, duration_s)

    separation = []
    for a in range(len(uavs)):
        for b in range(a + 1, len(uavs)):
            separation.append({"a": uavs[a]["name"], "b": uavs[b]["name"], "min_early_m": 900.0, "min_late_m": 180.0})
    plan = {
        "format": PLAN_FORMAT,
        "version": PLAN_VERSION,
        "scenario": scenario.name,
        "algorithm": "cm-pio",
        "seed": 7,
        "mode": "cooperative",
        "feasible": True,
        "arrival_time_s": duration_s,
        "separation": separation,
        "uavs": uavs,
    }
    (folder / "plan.json").write_text(json.dumps(plan, indent=2))

    if convergence:
        conv = {
            "uavs": {
                u["name"]: {
                    "pio": _convergence(n_iter, 70.0, u["fitness"] * 1.08, 0.03),
                    "cm-pio": _convergence(n_iter, 70.0, u["fitness"], 0.06),
                }
                for u in uavs
            }
        }
        (folder / "convergence.json").write_text(json.dumps(conv))

    if flight:
        for name, cols in trajectories.items():
            write_trajectory_csv(folder / f"{name}.trajectory.csv", cols)
        report = {
            "arrival_spread_s": 0.0,
            "passed": True,
            "failures": [],
            "uavs": [
                {
                    "name": name,
                    "arrival_time_s": float(cols["t_s"][-1]),
                    "reached_target": True,
                    "min_clearance_m": float(cols["height_above_terrain_m"].min()),
                    "time_in_wind_zones_s": 0.0,
                }
                for name, cols in trajectories.items()
            ],
            "pairs": separation,
        }
        (folder / "flight.json").write_text(json.dumps(report, indent=2))
    return folder


# Named fixtures, so that a test module can import them (`from ... import plan_folder_fixture`) without
# its test arguments shadowing the imported names.
@pytest.fixture(scope="session", name="plan_folder")
def plan_folder_fixture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete synthetic folder: plan, convergence, trajectories and flight report (10-minute flight)."""
    return make_plan_folder(tmp_path_factory.mktemp("plan_full"))


@pytest.fixture(scope="session", name="plan_only_folder")
def plan_only_folder_fixture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with scenario.toml and plan.json only, as left by `cmpio plan`."""
    return make_plan_folder(tmp_path_factory.mktemp("plan_only"), flight=False, convergence=False)
