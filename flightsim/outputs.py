"""Files written into the plan folder after a flight: `flight.json`, `<name>.trajectory.csv`, `<name>.tlog`.

The trajectory CSV has exactly the columns of `TRAJECTORY_COLUMNS` (the Rerun replay reads them), at
10 Hz: time, local position, geodetic position, attitude (deg), airspeed, ground speed, the wind the
aircraft flew in, the mission item being flown to (MISSION_CURRENT), and the height above the terrain.
All files of one flight are written together atomically, through the folder's one writer (planner/files/folder.py).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from flightsim.checks import FlightResult
from flightsim.simulate import Trace
from flightsim.tlog import tlog_bytes
from planner.files.folder import PlanFolder, as_folder

TRAJECTORY_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "lat_deg",
    "lon_deg",
    "alt_msl_m",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "airspeed_mps",
    "groundspeed_mps",
    "wind_east_mps",
    "wind_north_mps",
    "wind_up_mps",
    "wp_seq",
    "height_above_terrain_m",
)
TRAJECTORY_HZ = 10.0


def trajectory_csv(trace: Trace) -> bytes:
    t = trace.t_s
    if t.size > 1:
        dt = float(np.median(np.diff(t)))
        every = max(1, round(1.0 / (TRAJECTORY_HZ * dt)))
    else:
        every = 1
    lines = [",".join(TRAJECTORY_COLUMNS)]
    # The sampled rows as Python floats first, in whole-array operations: indexing numpy arrays row by row
    # was most of the writing. The values and their formatting are the same (a numpy float formats as
    # the Python float it equals).
    rows = slice(0, t.size, every)
    deg = np.degrees(trace.att_rad[rows])
    hat = trace.xyz_m[rows, 2] - trace.terrain_m[rows]
    cols = np.column_stack(
        [
            t[rows],
            trace.xyz_m[rows],
            trace.lla[rows],
            deg[:, 0],
            deg[:, 1],
            deg[:, 2] % 360.0,
            trace.tas_mps[rows],
            trace.gs_mps[rows],
            trace.wind_mps[rows],
        ]
    ).tolist()
    for (tk, x, y, z, lat, lon, alt, roll, pitch, yaw, tas, gs, we, wn, wu), seq, h in zip(
        cols, trace.wp_seq[rows].astype(int).tolist(), hat.tolist(), strict=True
    ):
        lines.append(
            f"{tk:.2f},{x:.3f},{y:.3f},{z:.3f},{lat:.8f},{lon:.8f},{alt:.3f},"
            f"{roll:.3f},{pitch:.3f},{yaw:.3f},{tas:.3f},{gs:.3f},"
            f"{we:.3f},{wn:.3f},{wu:.3f},{seq},{h:.3f}"
        )
    return ("\n".join(lines) + "\n").encode("utf-8")


def _r(x: float | None, nd: int = 3) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def flight_dict(
    result: FlightResult,
    scenario_name: str,
    aircraft: dict[str, str],
    wind_scale: float,
    seed: int,
    monte_carlo: dict | None = None,
    plan_sha256: str | None = None,
) -> dict:
    """The content of flight.json (docs/reference/files.md gives the meaning of every key). `plan_sha256`:
    the plan.json the flown missions were made from (mission.reader.plan_digest), so a reader can tell a
    flight of an earlier plan from one of the plan in the folder."""
    out = {
        "format": "cmpio-flight",
        "version": 1,
        "scenario": scenario_name,
        "plan_sha256": plan_sha256,
        "passed": result.passed,
        "arrival_spread_s": _r(result.arrival_spread_s),
        "min_separation_m": _r(result.min_separation_m),
        "reference_time_s": _r(result.reference_time_s),
        "reference_time_source": result.reference_source,
        "phase_switch_s": _r(result.phase_switch_s),
        "wind_scale": wind_scale,
        "seed": seed,
        "failures": list(result.failures),
        "uavs": [
            {
                "name": u.name,
                "aircraft": aircraft[u.name],
                "arrival_time_s": _r(u.arrival_time_s),
                "planned_arrival_s": _r(u.planned_arrival_s),
                "arrival_error_s": _r(u.arrival_error_s),
                "reached_target": u.reached_target,
                "min_clearance_m": _r(u.min_clearance_m),
                "time_in_wind_zones_s": [_r(v) for v in u.time_in_wind_zones_s],
                "cross_track_error_m": u.xtrack.as_dict(),
                "altitude_error_m": u.altitude.as_dict(),
                "airspeed_error_mps": u.airspeed.as_dict(),
                "failure": u.failure,
            }
            for u in result.uavs
        ],
        "pairs": [
            {"a": p.a, "b": p.b, "min_early_m": _r(p.min_early_m), "min_late_m": _r(p.min_late_m)} for p in result.pairs
        ],
    }
    if monte_carlo is not None:
        out["monte_carlo"] = monte_carlo
    return out


def with_flight_json(plan_dir: Path, flight: dict, files: list[tuple[Path, bytes]]) -> list[tuple[Path, bytes]]:
    """`files` and then flight.json, which names each of them with its SHA-256 (`outputs`). flight.json
    comes last, so it is renamed into place after every file it names: a command killed among the
    renames leaves the old flight.json, whose hashes then do not match the new files, and the readers
    (flightsim/plan_folder.py) leave the mix out with a warning instead of showing two flights as one."""
    outputs = {Path(p).name: hashlib.sha256(data).hexdigest() for p, data in files}
    body = {**flight, "outputs": outputs}
    return [*files, (plan_dir / "flight.json", (json.dumps(body, indent=2, allow_nan=False) + "\n").encode("utf-8"))]


def trace_files(
    plan_dir: Path, traces: list[Trace], home_alt_amsl_m: dict[str, float], n_items: dict[str, int]
) -> list[tuple[Path, bytes]]:
    """Per trace, in order: `<name>.trajectory.csv` and `<name>.tlog`, as (path, bytes), not written yet."""
    files: list[tuple[Path, bytes]] = []
    boot = min([0.0] + [float(tr.t_s[0]) for tr in traces if tr.t_s.size])  # one boot instant for all
    for tr in traces:
        files.append((plan_dir / f"{tr.name}.trajectory.csv", trajectory_csv(tr)))
        files.append(
            (plan_dir / f"{tr.name}.tlog", tlog_bytes(tr, home_alt_amsl_m[tr.name], n_items[tr.name], boot_at_s=boot))
        )
    return files


def write_outputs(
    plan_dir: Path | PlanFolder,
    traces: list[Trace],
    flight: dict,
    home_alt_amsl_m: dict[str, float],
    n_items: dict[str, int],
    extra: list[tuple[Path, bytes]] | None = None,
    made: list[tuple[Path, bytes]] | None = None,
) -> list[Path]:
    """flight.json, the trajectories and tlogs, and `extra` files, all in one atomic batch. `made`: the
    traces' files already made by `trace_files` for this folder (the Monte Carlo makes them while its
    other runs fly), else they are made here."""
    folder = as_folder(plan_dir)
    plan_dir = folder.path
    if made is None:
        made = trace_files(plan_dir, traces, home_alt_amsl_m, n_items)
    return folder.write(with_flight_json(plan_dir, flight, [*(extra or []), *made]))
