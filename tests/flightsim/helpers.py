"""Small builders for flight tests: missions from local points, without the planner."""

from __future__ import annotations

import dataclasses

import numpy as np

from mission.items import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Mission,
    MissionItem,
)
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import local_to_geodetic
from planner.world.scenario import Origin, Scenario, load_scenario

PAPER = "scenarios/plateau_3uav_paper.toml"


def make_mission(
    origin: Origin,
    points_m: list[tuple[float, float, float]],
    speeds_mps: list[float],
    radius_m: float = 30.0,
    loiter_radius_m: float = 200.0,
    home_ground_m: float = 0.0,
) -> Mission:
    """A plain mission (no hold): home, takeoff at points[0], then per leg a DO_CHANGE_SPEED and the
    NAV_WAYPOINT, then a loiter at the last point. Frame 3 altitudes. `speeds_mps` are the TAS wanted
    per leg; the items say EAS (as ArduPlane reads them) at the leg's mean altitude (ISA)."""
    lla = local_to_geodetic(origin, np.array(points_m, dtype=float))
    home_amsl = origin.base_altitude_msl_m + home_ground_m
    items = [MissionItem(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, 0, 0, 0, 0, lla[0, 0], lla[0, 1], home_amsl, 1)]

    def add(frame, cmd, p1, p2, p3, lat, lon, alt):
        items.append(MissionItem(len(items), 0, frame, cmd, p1, p2, p3, 0.0, lat, lon, alt, 1))

    add(FRAME_GLOBAL_RELATIVE_ALT, NAV_TAKEOFF, 15.0, 0, 0, lla[0, 0], lla[0, 1], lla[0, 2] - home_amsl)
    for k in range(1, len(points_m)):
        mean_alt = 0.5 * (lla[k - 1, 2] + lla[k, 2])
        add(FRAME_MISSION, DO_CHANGE_SPEED, 0, speeds_mps[k - 1] / float(eas2tas(mean_alt)), -1, 0.0, 0.0, 0.0)
        add(FRAME_GLOBAL_RELATIVE_ALT, NAV_WAYPOINT, 0, radius_m, 0, lla[k, 0], lla[k, 1], lla[k, 2] - home_amsl)
    add(
        FRAME_GLOBAL_RELATIVE_ALT,
        NAV_LOITER_UNLIM,
        0,
        0,
        loiter_radius_m,
        lla[-1, 0],
        lla[-1, 1],
        lla[-1, 2] - home_amsl,
    )
    return Mission(items=tuple(items), home_alt_amsl_m=home_amsl)


def flat_scenario(**flight) -> Scenario:
    """The paper scenario with its terrain flattened to z = 0 and without wind zones."""
    s = load_scenario(PAPER)
    t = dataclasses.replace(s.terrain, a=0.0, b=0.0, c=0.0, d=0.0, e=0.0, f=0.0, g=0.0, peaks=())
    fl = dataclasses.replace(s.flight, **flight)
    return dataclasses.replace(s, terrain=t, wind_zones=(), flight=fl)


def flat_toml(n_uav: int, spacing_m: float = 1500.0) -> str:
    """The paper scenario's text, made flat (no datum relief, no peaks, no wind zones), with n UAVs
    started spacing_m apart along the west edge and flying east."""
    import re
    from pathlib import Path

    keep, header = [], ""
    for line in (Path(__file__).resolve().parents[2] / PAPER).read_text().splitlines():
        if line.startswith("["):
            header = line.strip()
        if header not in ("[[terrain.peaks]]", "[[wind_zones]]", "[[uavs]]"):
            keep.append(line)
    text = re.sub(r"^datum_scale_m = .*$", "datum_scale_m = 0.0", "\n".join(keep) + "\n", flags=re.M)
    uavs = []
    for i in range(n_uav):
        y0 = spacing_m * i
        uavs.append(
            f'[[uavs]]\nname = "UAV{i + 1}"\nprofile = "paper"\nstart_m = [0.0, {y0}, 300.0]\n'
            f"target_m = [19000.0, {min(19800.0, y0 + 1000.0)}, 600.0]\n"
        )
    return text.replace("[cost]", "\n".join(uavs) + "\n[cost]")


def write_plan(root, name: str, toml_text: str):
    """A plan folder from a scenario text: dog-leg paths (tests/mission/plans.py) exported as missions."""
    from mission.export import export_missions
    from tests.mission.plans import dogleg_paths, write_plan_dir

    src = root / f"{name}.toml"
    src.write_text(toml_text)
    d = write_plan_dir(root / name, src, dogleg_paths(load_scenario(src)))
    export_missions(d, allow_infeasible=True)
    return d


def sitl_unavailable() -> str:
    """Why the ArduPlane SITL tests cannot run here ("" when they can): the binary (CMPIO_ARDUPLANE),
    `unshare` and `ip`, and the right to make a network namespace."""
    import os
    import shutil
    import subprocess
    from pathlib import Path

    from flightsim.ardupilot.engine import ENV_BINARY

    exe = os.environ.get(ENV_BINARY)
    if not exe or not Path(exe).is_file():
        return f"no ArduPlane SITL binary ({ENV_BINARY} is not set to a file)"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare or ip is missing"
    flag = "-n" if os.geteuid() == 0 else "-rn"
    if subprocess.run(["unshare", flag, "true"], capture_output=True).returncode != 0:
        return "cannot create a network namespace here"
    return ""
