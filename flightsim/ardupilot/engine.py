"""`cmpio fly DIR --engine ardupilot`: every UAV flies its mission file in ArduPlane SITL, all at once.

    report = fly_sitl(Path("runs/plateau"), binary=find_binary(None))

Steps:
1. Read the plan folder: scenario, each UAV's mission file (`.waypoints` or `.plan`), its schedule
   (the `start` block: hold, gate, release item) and its `.parm`.
2. Write a job into `DIR/ardupilot/` and run `flightsim.ardupilot.worker` inside a private network
   namespace that has only loopback (`unshare -n`, or `unshare -rn` for a user without the right to
   make one): SITL binds its ports to all interfaces, so it must never see a real one.
3. Turn the vehicles' telemetry into traces on one clock (route time: t = 0 is the common route
   start t0 at which every UAV should reach its start point S; the hold and the takeoff before it
   have negative times) at 10 Hz, and compute the same checks and `flight.json` as the JSBSim engine.

The binary comes from `binary=` (the `--ardupilot` option) or the `CMPIO_ARDUPLANE` environment
variable; ArduPilot's default parameter files for the simulated airframe are looked up next to it
(`params/` beside the binary, or an ArduPilot source tree's `Tools/autotest/default_params/`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightsim.ardupilot.terrain_server import terrain_table
from flightsim.checks import FlightResult, check_flight
from flightsim.errors import FlightError
from flightsim.flight_inputs import load_flight_scenario, read_uav_mission
from flightsim.outputs import flight_dict, trajectory_csv, with_flight_json
from flightsim.simulate import Trace
from flightsim.wind import WindField
from mission.items import FRAME_GLOBAL_RELATIVE_ALT, NAV_COMMANDS, NAV_WAYPOINT, Mission, MissionError
from mission.reader import plan_digest, plan_digest_or_none, read_schedule
from planner.atomic import write_many_atomic
from planner.geodesy import geodetic_to_local
from planner.scenario import Scenario
from planner.terrain import terrain_height_m

ENV_BINARY = "CMPIO_ARDUPLANE"
_WP_TEXT = re.compile(r"(Reached|Passed) waypoint #(\d+)")
SITL_MODEL = "plane-jet"  # ArduPilot's built-in jet: the 40-80 m/s class of cmpio's profiles
TRACE_HZ = 10.0
LOITER_CHECK_S = 120.0
# ArduPilot's sphere (AP_Common Location: LOCATION_SCALING_FACTOR, 0.011131884502145034 m per 1e-7 deg),
# on which SITL moves its aircraft; a real aircraft flies the WGS84 distance between the same points.
SITL_EARTH_RADIUS_M = 6_378_100.0
WGS84_A_M, WGS84_E2 = 6_378_137.0, 6.69437999014e-3
RELEASE_SPEEDUP = 1  # a vehicle's clock rate from shortly before its release until it jumps (worker docstring)
MAX_RELEASE_LATENCY_S = 0.5  # simulated s from the release sent to the vehicle's jump beyond which a flight is void
SITL_START_TIME_UNIX = 1_767_225_600  # 2026-01-01T00:00:00Z: every vehicle boots at the same simulated UTC
# SITL-only parameters (not for a real vehicle, hence not in the UAV's .parm): telemetry at 10 Hz of
# simulated time; no terrain database unless the terrain is served (then on, filled by our ground
# station with the scenario's terrain, flightsim/ardupilot/terrain_server.py, which SITL's physics takes
# as its ground: SIM_TERRAIN, on by default); no automatic landing after RTL.
# Without terrain data SITL's simulated ground is flat at the home altitude: a mission item closer above
# home than this, or below it, is flown into that flat ground, which the real terrain (lower there: the
# planner cleared it) would not be. Measured: crossing_6uav's E08 (plan of 2026-12-22) had a waypoint
# 5.7 m below home; with TERRAIN_ENABLE 0 the aircraft touched down, rolled at 27 m/s EAS for 20 s at
# full throttle and arrived 3.2 s late. With --sitl-terrain the terrain server gives SITL the real
# ground; without it (the default) the report names such items.
SITL_GROUND_MARGIN_M = 20.0
SITL_PARAMS = {
    "MAV1_POSITION": 10,
    "MAV1_EXTRA1": 10,
    "MAV1_EXTRA2": 10,
    "MAV1_EXT_STAT": 2,
    "MAV1_EXTRA3": 2,
    "RTL_AUTOLAND": 0,
    "SIM_WIND_SPD": 0,
    "SIM_WIND_TURB": 0,
    # SITL gives its simulated pitot SIM_ARSPD_RATIO 1.99 against the vehicle's ARSPD_RATIO 2: a 0.25 %
    # miscalibrated airspeed sensor (measured: 0.33 % slow, 2 s late over 550 s). A real airframe is
    # calibrated (ARSPD_AUTOCAL); give the simulated sensor the vehicle's ratio.
    "SIM_ARSPD_RATIO": 2.0,
}
HOW_TO_GET = (
    "give the ArduPlane SITL binary with --ardupilot PATH or the CMPIO_ARDUPLANE environment variable "
    "(build it from ArduPilot: ./waf configure --board sitl && ./waf plane, then use build/sitl/bin/arduplane)"
)


def find_binary(path: str | os.PathLike | None) -> Path:
    """The arduplane binary from the option, else from CMPIO_ARDUPLANE; FlightError if neither works."""
    given = path if path is not None else os.environ.get(ENV_BINARY)
    if not given:
        raise FlightError(f"--engine ardupilot: no ArduPlane SITL binary; {HOW_TO_GET}")
    p = Path(given).expanduser()
    if not p.is_file() or not os.access(p, os.X_OK):
        src = "--ardupilot" if path is not None else ENV_BINARY
        raise FlightError(f"{src}: {p} is not an executable file; {HOW_TO_GET}")
    return p.resolve()


def default_params(binary: Path, model: str = SITL_MODEL) -> list[Path]:
    """ArduPilot's default parameter files for `model` (plane.parm, then <model>.parm)."""
    names = ["plane.parm", f"{model}.parm"] if model != "plane" else ["plane.parm"]
    for folder in (binary.parent / "params", binary.parent.parent.parent.parent / "Tools/autotest/default_params"):
        files = [folder / n for n in names]
        if all(f.is_file() for f in files):
            return files
    raise FlightError(
        f"{binary}: ArduPilot's default parameter files {', '.join(names)} were not found in "
        f"{binary.parent / 'params'} (copy them there from ArduPilot's "
        "Tools/autotest/default_params/)"
    )


@dataclass(frozen=True)
class SitlUav:
    name: str
    mission: Mission
    schedule: dict
    parm: Path


@dataclass(frozen=True)
class SitlReport:
    plan_dir: Path
    result: FlightResult
    written: tuple[Path, ...]
    t0_s: float | None
    waypoint_times: dict  # name -> [(seq, predicted_s, flown_s | None)]
    planned_s: dict  # name -> the schedule's arrival_time_s
    release_latency_s: dict  # name -> simulated s from the ground station's release to the vehicle's jump
    earth_shift_s: dict = dataclasses.field(default_factory=dict)  # name -> sitl_earth_shift_s
    ground_notes: tuple[str, ...] = ()  # items SITL's flat ground reaches (near_sitl_ground)

    @property
    def passed(self) -> bool:
        return self.result.passed

    def table(self) -> str:
        """Per UAV: arrival vs plan, clearance, wind-zone time; per pair: separation; per waypoint: the
        schedule's time beside ArduPlane's; then the failures."""
        res = self.result
        lines = [
            f"{'UAV':<10} {'planned s':>9} {'arrival s':>9} {'error s':>7} {'sphere s':>8} {'clear m':>8} {'wind s':>7}"
        ]
        for u in res.uavs:
            planned = self.planned_s.get(u.name)
            err = None if u.arrival_time_s is None or planned is None else u.arrival_time_s - planned
            lines.append(
                f"{u.name:<10} {_f(planned, 1):>9} {_f(u.arrival_time_s, 1):>9} {_f(err, 2):>7} "
                f"{_f(self.earth_shift_s.get(u.name), 2):>8} "
                f"{_f(u.min_clearance_m, 0):>8} {_f(sum(u.time_in_wind_zones_s), 1):>7}"
            )
        for p in res.pairs:
            lines.append(
                f"{p.a}-{p.b}: min separation {_f(p.min_early_m, 0)} m before "
                f"{res.phase_switch_s:.0f} s, {_f(p.min_late_m, 0)} m after (loiters included)"
            )
        lines.append(
            f"arrival spread {_f(res.arrival_spread_s, 2)} s; route start t0 = {_f(self.t0_s, 1)} s of simulated time"
        )
        lines.append(
            "sphere s: what SITL's spherical Earth adds to an arrival flown on the mission files alone (a "
            "real aircraft flies the WGS84 distance; schedule keeping trims it away); the checks use the "
            "flown times as they are"
        )
        lines.append("waypoint times (route clock, s): planned / ArduPlane / difference")
        for name, rows in self.waypoint_times.items():
            cells = [f"{seq}: {p:.1f}/{_f(f, 1)}/{_f(None if f is None else f - p, 2)}" for seq, p, f in rows]
            lines.append(f"  {name}: " + ", ".join(cells))
        lines.extend(f"note: {n}" for n in self.ground_notes)
        lines.extend(f"FAIL: {f}" for f in res.failures)
        lines.append("PASSED" if self.passed else "FAILED")
        return "\n".join(lines)


def _f(x: float | None, nd: int) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def _load(plan_dir: Path) -> tuple[Scenario, list[SitlUav]]:
    scenario = load_flight_scenario(plan_dir)
    uavs = []
    digest = ""  # plan.json's plan_digest, read once at the first schedule
    for uav in scenario.uavs:
        name = uav.name
        mission = read_uav_mission(plan_dir, name, scenario)
        for need in (f"{name}.schedule.json", f"{name}.parm"):
            if not (plan_dir / need).is_file():
                raise FlightError(f"{plan_dir / need}: missing; run `cmpio mission {plan_dir}` to write it")
        try:
            digest = digest or plan_digest(plan_dir)
            schedule = read_schedule(plan_dir / f"{name}.schedule.json", digest)
        except MissionError as err:
            raise FlightError(str(err)) from None
        if not isinstance(schedule.get("start"), dict):
            raise FlightError(
                f"{plan_dir / (name + '.schedule.json')}: start: missing; the mission has no "
                f"hold to start from (run `cmpio mission {plan_dir}` again)"
            )
        uavs.append(SitlUav(name, mission, schedule, plan_dir / f"{name}.parm"))
    return scenario, uavs


def near_sitl_ground(mission: Mission, margin_m: float = SITL_GROUND_MARGIN_M) -> list[tuple[int, float]]:
    """(seq, height above home m) of the mission's navigation items less than margin_m above home:
    where SITL's flat ground at the home altitude meets the flight, whatever the real terrain is."""
    out = []
    for seq, it in enumerate(mission.items[1:], start=1):
        if it.command not in NAV_COMMANDS or (it.lat_deg == 0.0 and it.lon_deg == 0.0):
            continue
        above = it.alt_m if it.frame == FRAME_GLOBAL_RELATIVE_ALT else it.alt_m - mission.home_alt_amsl_m
        if above < margin_m:
            out.append((seq, float(above)))
    return out


def ground_notes(uavs: list[SitlUav], served: dict[str, int] | None = None) -> tuple[str, ...]:
    """Notes for the UAVs whose missions come near or below home and that were served no terrain
    (served: name -> TERRAIN_DATA grids our ground station sent it; None: none known)."""
    notes = []
    for u in uavs:
        if served and served.get(u.name):
            continue  # SITL's ground there is the served terrain
        low = near_sitl_ground(u.mission)
        if low:
            items = ", ".join(f"item {seq} at {above:+.1f} m" for seq, above in low)
            notes.append(
                f"{u.name}: {items} above home; SITL's simulated ground is flat at the home altitude, so the "
                f"aircraft meets it there (the real terrain is lower: the plan clears it); "
                f"this flight's timing and altitude there are the simulator's, not ArduPlane's"
            )
    return tuple(notes)


def _item_local(scenario: Scenario, mission: Mission, seq: int) -> np.ndarray:
    """Local [x, y, z] of mission item `seq` (its lat/lon; z from its altitude frame)."""
    it = mission.items[seq]
    alt = it.alt_m + mission.home_alt_amsl_m if it.frame == FRAME_GLOBAL_RELATIVE_ALT else it.alt_m
    return geodetic_to_local(scenario.origin, np.array([[it.lat_deg, it.lon_deg, alt]]))[0]


def _first_heading_deg(scenario: Scenario, u: SitlUav) -> float:
    """The simulated runway points from the launch site (home, under S) towards the UAV's own hold
    centre, so the climb-out heads straight for its own hold; a real launch may point anywhere (the hold
    absorbs it). Along the first leg instead, climb-outs crossed a neighbour's hold (446 m at
    crossing_6uav)."""
    hx, hy = u.schedule["start"]["hold_centre_m"][:2]
    sx, sy = _item_local(scenario, u.mission, u.schedule["start"]["route_start_seq"])[:2]
    if math.hypot(hx - sx, hy - sy) < 1.0:
        gx, gy = u.schedule["start"]["gate_m"][:2]
        return math.degrees(math.atan2(sx - gx, sy - gy)) % 360.0
    return math.degrees(math.atan2(hx - sx, hy - sy)) % 360.0


def _last_leg(scenario: Scenario, u: SitlUav) -> tuple[np.ndarray, np.ndarray]:
    """Local positions of the waypoint before the target and of the target (the last two NAV_WAYPOINTs)."""
    seqs = [it.seq for it in u.mission.items[1:] if it.command == NAV_WAYPOINT]
    return _item_local(scenario, u.mission, seqs[-2]), _item_local(scenario, u.mission, seqs[-1])


def _job(
    scenario: Scenario,
    uavs: list[SitlUav],
    binary: Path,
    work: Path,
    speedup: int,
    loiter_check_s: float,
    keep_schedule: bool,
    serve_terrain: bool = False,
) -> dict:
    from mission.atmosphere import eas2tas

    o = scenario.origin
    dt_off = scenario.atmosphere.temperature_offset_k if hasattr(scenario, "atmosphere") else 0.0
    job_uavs, horizon = [], 0.0
    for i, u in enumerate(uavs):
        st, sch = u.schedule["start"], u.schedule
        hold_alt = o.base_altitude_msl_m + st["hold_centre_m"][2]
        k = eas2tas(hold_alt, dt_off)
        items = [list(dataclasses.astuple(it)) for it in u.mission.items]  # mission.items.MissionItem fields
        home = u.mission.items[0]
        target = _last_leg(scenario, u)[1]
        nominal = float(sch["legs"][0]["speed_tas_mps"])
        job_uavs.append(
            {
                "name": u.name,
                "instance": i,
                "sysid": i + 1,
                "home": [home.lat_deg, home.lon_deg, u.mission.home_alt_amsl_m, _first_heading_deg(scenario, u)],
                "parm": str(u.parm.resolve()),
                "items": items,
                "hold": {
                    "centre_xy_m": st["hold_centre_m"][:2],
                    "radius_m": st["hold_radius_m"],
                    "direction": 1 if st["hold_direction"] == "cw" else -1,
                    "gate_xy_m": st["gate_m"][:2],
                    "wind_mps": st.get("hold_wind_mps", [0.0, 0.0]),
                },
                "hold_seq": st["hold_seq"],
                "release_seq": st["release_seq"],
                "nominal_tas_mps": nominal,
                "min_tas_mps": _hold_floor_tas_mps(u, k, nominal, st),
                "max_tas_mps": st["hold_speed_range_eas_mps"][1] * k,
                "eas2tas_hold": k,
                "run_in_s": st["run_in_s"],
                "target_xy_m": [float(target[0]), float(target[1])],
                "target_radius_m": sch["target_acceptance_radius_m"],
                "keeper": _keeper_job(scenario, u) if keep_schedule else None,
            }
        )
        horizon = max(horizon, float(sch["arrival_time_s"]))
    return {
        "binary": str(binary),
        "defaults": [str(p) for p in default_params(binary)],
        "model": SITL_MODEL,
        "speedup": speedup,
        "release_speedup": RELEASE_SPEEDUP,
        "start_time_unix": SITL_START_TIME_UNIX,
        "origin": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "base_altitude_msl_m": o.base_altitude_msl_m},
        # the terrain database only where our ground station fills it (--sitl-terrain)
        "sitl_params": {**SITL_PARAMS, **_sitl_wind(scenario, uavs), "TERRAIN_ENABLE": int(serve_terrain)},
        "terrain_table": str(_write_terrain_table(scenario, work)) if serve_terrain else None,
        "loiter_check_s": loiter_check_s,
        # launches one after the other (~2 min each) + the hold + the route + the loiter check
        "max_time_s": 1200.0 + 150.0 * len(uavs) + 1.5 * horizon + loiter_check_s,
        "max_wall_s": 3000.0,
        "uavs": job_uavs,
    }


def _write_terrain_table(scenario: Scenario, work: Path) -> Path:
    """The scenario's terrain for the worker's terrain server (flightsim/ardupilot/terrain_server.py)."""
    path = work / "terrain.npz"
    terrain_table(scenario).save(path)
    return path


def _sitl_wind(scenario: Scenario, uavs: list[SitlUav]) -> dict[str, float]:
    """SITL's simulated wind = the forecast: SIM_WIND_SPD and SIM_WIND_DIR (where it blows from) of the
    forecast at the mean altitude of the routes (SITL's wind does not change with altitude above
    SIM_WIND_T_ALT = 60 m, so a layered forecast is flown as that one wind). The wind zones are not
    simulated in SITL (it has no wind field in space); the check still counts time inside them."""
    if scenario.wind.is_calm:
        return {}
    alts = [float(leg["mean_alt_amsl_m"]) for u in uavs for leg in u.schedule["legs"] if "mean_alt_amsl_m" in leg]
    alt = float(np.mean(alts)) if alts else scenario.origin.base_altitude_msl_m
    east, north = (float(v) for v in scenario.wind.vector_mps(alt))
    speed = math.hypot(east, north)
    # the air moves towards (east, north): it comes from the opposite bearing
    from_deg = math.degrees(math.atan2(-east, -north)) % 360.0
    return {"SIM_WIND_SPD": round(speed, 2), "SIM_WIND_DIR": round(from_deg, 1), "SIM_WIND_T": 1}


def _keeper_job(scenario: Scenario, u: SitlUav) -> dict:
    """What the ground station's schedule keeper needs: the route's waypoints (local), their times and
    the legs' EAS items, T, and the vehicle's airspeed range from the .parm."""
    from mission.parm import parse_parm

    sch = u.schedule
    seqs = [int(w["seq"]) for w in sch["waypoints"]]
    xy = [_item_local(scenario, u.mission, s)[:2].tolist() for s in seqs]
    parm = parse_parm(u.parm.read_bytes(), str(u.parm))
    from flightsim.keeper_setup import reached_before_m

    return {
        "seqs": seqs,
        "waypoints_xy_m": xy,
        "eta_s": [float(w["eta_s"]) for w in sch["waypoints"]],
        "reached_before_m": list(reached_before_m(sch)),
        "leg_eas_mps": [float(leg["speed_eas_mps"]) for leg in sch["legs"]],
        "arrival_s": float(sch["arrival_time_s"]),
        "eas_range_mps": [parm.get("AIRSPEED_MIN", 0.0), parm.get("AIRSPEED_MAX", 1e3)],
    }


def _hold_floor_tas_mps(u: SitlUav, eas2tas_hold: float, nominal_tas_mps: float, start: dict) -> float:
    """The slowest TAS the phase lock can get on the hold circle. ArduPlane's stall prevention (on by
    default) raises AIRSPEED_MIN by the turn's load factor 1/cos(bank) (AP_TECS `_update_speed`);
    measured: 40 m/s TAS commanded on a 25-degree hold, 43-45 m/s flown."""
    from mission.parm import parse_parm

    parm = parse_parm(u.parm.read_bytes(), str(u.parm))
    bank = math.atan(nominal_tas_mps**2 / (9.80665 * float(start["hold_radius_m"])))
    floor = parm.get("AIRSPEED_MIN", 0.0) * eas2tas_hold / math.cos(bank)
    return max(float(start["hold_speed_range_eas_mps"][0]) * eas2tas_hold, floor + 0.5)


def _namespace_command(job_path: Path) -> list[str]:
    inner = f"ip link set lo up && exec {sys.executable} -m flightsim.ardupilot.worker {job_path}"
    flag = "-n" if os.geteuid() == 0 else "-rn"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        raise FlightError(
            "--engine ardupilot needs `unshare` and `ip` (util-linux, iproute2) to run SITL in a "
            "private loopback-only network namespace"
        )
    return ["unshare", flag, "sh", "-c", inner]


def fly_sitl(
    plan_dir: Path,
    binary: Path,
    speedup: int | None = None,
    loiter_check_s: float = LOITER_CHECK_S,
    progress: bool = True,
    keep_schedule: bool = False,
    serve_terrain: bool = False,
) -> SitlReport:
    plan_dir = Path(plan_dir).resolve()
    scenario, uavs = _load(plan_dir)
    if speedup is None:
        # The ground station acts in wall time: at N x speed-up its latency costs N x as much simulated
        # time. 60 / n keeps a loaded 2-core machine's lag to tenths of a simulated second (at 16x with
        # six vehicles and other work running, one release was taken 12 s late).
        speedup = max(5, min(20, 60 // len(uavs)))
    work = plan_dir / "ardupilot"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    job = _job(scenario, uavs, binary, work, speedup, loiter_check_s, keep_schedule, serve_terrain)
    job_path = work / "job.json"
    job_path.write_text(json.dumps(job, indent=1))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[2]), env.get("PYTHONPATH", "")])
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=round(job["max_time_s"]),
            unit="sim s",
            desc=f"ArduPlane SITL {plan_dir.name}",
            leave=False,
            disable=None,
        )
    proc = subprocess.Popen(
        _namespace_command(job_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True
    )
    log = []
    for line in proc.stdout:
        if line.startswith("progress ") and bar is not None:
            bar.update(max(0, min(round(float(line.split()[1])), bar.total) - bar.n))
        else:
            log.append(line)
    proc.wait()
    if bar is not None:
        bar.close()
    (work / "worker.log").write_text("".join(log))
    result_path = work / "result.json"
    if not result_path.is_file():
        tail = "".join(log[-3:]).strip().replace("\n", " | ")
        raise FlightError(f"{work}: the SITL run ended without a result (exit {proc.returncode}): {tail}")
    result = json.loads(result_path.read_text())
    if "error" in result:
        raise FlightError(f"{work}: SITL: {result['error']}")
    return _report(plan_dir, scenario, uavs, work, result, keep_schedule)


def _trace(
    scenario: Scenario, u: SitlUav, sysid: int, data: dict, t0: float, res: dict, grid: np.ndarray, wind: WindField
) -> Trace:
    t = data["t_boot_s"] - t0
    keep = np.concatenate([[True], np.diff(t) > 0])
    t = t[keep]

    def on_grid(a: np.ndarray) -> np.ndarray:
        a = a[keep]
        if a.ndim == 1:
            return np.interp(grid, t, a, left=np.nan, right=np.nan)
        return np.stack([np.interp(grid, t, a[:, j], left=np.nan, right=np.nan) for j in range(a.shape[1])], 1)

    lla = on_grid(data["lla"])
    # Only instants with every value known (attitude and airspeed arrive in their own messages, so the
    # first samples after boot may lack them): the CSV and the replay take finite numbers only.
    ok = (
        np.isfinite(lla).all(axis=1)
        & np.isfinite(on_grid(data["att_rad"])).all(axis=1)
        & np.isfinite(on_grid(data["airspeed_mps"]))
        & np.isfinite(on_grid(data["groundspeed_mps"]))
        & np.isfinite(on_grid(data["throttle"]))
        & np.isfinite(on_grid(data["v_ned_mps"])).all(axis=1)
    )
    lla_ok = lla[ok]
    xyz = np.full((grid.size, 3), np.nan)
    xyz[ok] = geodetic_to_local(scenario.origin, lla_ok)
    # Outside a vehicle's telemetry (before its boot, after its stop) there is nothing to check.
    gi = grid[ok]
    att = on_grid(data["att_rad"])[ok]
    v_ned = on_grid(data["v_ned_mps"])[ok]
    seq = np.round(np.interp(gi, t, data["wp_seq"][keep].astype(float))).astype(int)
    xyz = xyz[ok]
    prev, target = _last_leg(scenario, u)
    arrival = _arrival_s(xyz, gi, prev, target, float(u.schedule["target_acceptance_radius_m"]))
    failure = res.get("failure")
    return Trace(
        name=u.name,
        sysid=sysid,
        t_s=gi,
        lla=lla_ok,
        xyz_m=xyz,
        att_rad=att,
        tas_mps=on_grid(data["airspeed_mps"])[ok],
        gs_mps=on_grid(data["groundspeed_mps"])[ok],
        vz_mps=-v_ned[:, 2],
        throttle=on_grid(data["throttle"])[ok],
        wind_mps=np.zeros((gi.size, 3)),
        wp_seq=seq,
        terrain_m=terrain_height_m(scenario.terrain, xyz[:, 0], xyz[:, 1]),
        v_ne_mps=v_ned[:, :2],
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
        airborne_from_s=_takeoff_done_s(gi, seq, u),
    )


def _takeoff_done_s(t: np.ndarray, seq: np.ndarray, u: SitlUav) -> float:
    """When the mission moved past its takeoff item (the climb-out is not held to the clearance)."""
    past = seq > 1
    return float(t[int(np.argmax(past))]) if past.any() else math.inf


def _arrival_s(xyz: np.ndarray, t: np.ndarray, prev: np.ndarray, target: np.ndarray, radius: float) -> float | None:
    """First time after the route start that the aircraft is within the target's acceptance radius
    of it along the last leg (the remaining along-track distance), as the schedule predicts it."""
    d = target[:2] - prev[:2]
    unit = d / np.hypot(*d)
    rel = target[:2] - xyz[:, :2]
    along = rel @ unit
    lateral = np.abs(rel[:, 0] * unit[1] - rel[:, 1] * unit[0])
    near = (lateral < 500.0) & (np.hypot(rel[:, 0], rel[:, 1]) < 2000.0)
    # a crossing of the acceptance line (from outside to inside) after the route start
    hit = np.zeros(t.size, dtype=bool)
    hit[1:] = (t[1:] >= 0) & (along[1:] <= radius) & (along[:-1] > radius) & near[1:]
    if not hit.any():
        return None
    k = int(np.argmax(hit))
    a0, a1 = along[k - 1] - radius, along[k] - radius
    return float(t[k - 1] + a0 / (a0 - a1) * (t[k] - t[k - 1]))


def _report(
    plan_dir: Path, scenario: Scenario, uavs: list[SitlUav], work: Path, result: dict, job_keeper: bool = False
) -> SitlReport:
    t0 = result.get("t0_s")
    wind = WindField.from_scenario(scenario, 0.0)
    datas = {u.name: dict(np.load(work / f"{u.name}.samples.npz")) for u in uavs}
    if t0 is None:
        t0 = max(float(d["t_boot_s"][-1]) for d in datas.values() if d["t_boot_s"].size)
    lo = min(float(d["t_boot_s"][0]) for d in datas.values() if d["t_boot_s"].size) - t0
    hi = max(float(d["t_boot_s"][-1]) for d in datas.values() if d["t_boot_s"].size) - t0
    grid = np.round(np.arange(math.ceil(lo * TRACE_HZ), math.floor(hi * TRACE_HZ) + 1) / TRACE_HZ, 3)
    traces = [
        _trace(scenario, u, i + 1, datas[u.name], t0, result["uavs"][u.name], grid, wind) for i, u in enumerate(uavs)
    ]
    traces = _common_span(traces)
    planned = max(float(u.schedule["arrival_time_s"]) for u in uavs)
    res = check_flight(traces, scenario, planned, {u.name: float(u.schedule["arrival_time_s"]) for u in uavs})
    latency = {u.name: result["uavs"][u.name].get("release_latency_s") for u in uavs}
    res = _judge_latency(res, latency)
    wp_times = {u.name: _waypoint_times(u, result["uavs"][u.name], t0) for u in uavs}
    flight = flight_dict(
        res,
        scenario.name,
        {u.name: f"ArduPlane SITL {SITL_MODEL}" for u in uavs},
        1.0,
        0,
        plan_sha256=plan_digest_or_none(plan_dir),
    )
    flight["engine"] = "ardupilot"
    flight["schedule_keeping"] = bool(job_keeper)
    flight["route_start_t0_s"] = round(t0, 3)
    flight["releases"] = {
        u.name: {
            k: result["uavs"][u.name].get(k)
            for k in ("captured_s", "released_s", "release_error_s", "release_latency_s")
        }
        for u in uavs
    }
    flight["sitl_earth_shift_s"] = {u.name: round(sitl_earth_shift_s(u.mission, u.schedule), 3) for u in uavs}
    served = {u.name: result["uavs"][u.name].get("terrain_grids_sent", 0) for u in uavs}
    notes = ground_notes(uavs, served)
    flight["terrain_grids_served"] = served
    flight["sitl_ground_notes"] = list(notes)
    flight["waypoint_times"] = {
        n: [{"seq": s, "predicted_s": p, "flown_s": f} for s, p, f in v] for n, v in wp_times.items()
    }
    files = []
    for tr in traces:
        files.append((plan_dir / f"{tr.name}.trajectory.csv", trajectory_csv(tr)))
        tlog = work / tr.name / f"{tr.name}.tlog"
        if tlog.is_file():
            files.append((plan_dir / f"{tr.name}.tlog", tlog.read_bytes()))
    written = write_many_atomic(with_flight_json(plan_dir, flight, files))
    planned_by = {u.name: float(u.schedule["arrival_time_s"]) for u in uavs}
    return SitlReport(
        plan_dir, res, tuple(written), t0, wp_times, planned_by, latency, dict(flight["sitl_earth_shift_s"]), notes
    )


def sitl_earth_shift_s(mission: Mission, schedule: dict) -> float:
    """Seconds by which SITL's spherical Earth moves a UAV's arrival against the real one (negative:
    earlier), along its scheduled legs: each leg's SITL length (ArduPilot's sphere of radius
    SITL_EARTH_RADIUS_M, no altitude) over its WGS84 length at the leg's mean altitude, times the leg's
    scheduled time. At 34 deg N and 4.3 km east-west legs are 0.17 % shorter in SITL, north-south ones
    0.29 % longer: crosswind_75km's 74 km eastbound route -2.5 s, crossing_6uav's northbound UAVs
    +1.3 s and eastbound ones -0.7 s, which is what ArduPlane flew."""
    items = {it.seq: it for it in mission.items}
    total = 0.0
    for leg in schedule.get("legs", []):
        a, b = items.get(leg["from_seq"]), items.get(leg["to_seq"])
        if a is None or b is None:
            continue
        lat = math.radians(0.5 * (a.lat_deg + b.lat_deg))
        dlat = math.radians(b.lat_deg - a.lat_deg)
        dlon = math.radians((b.lon_deg - a.lon_deg + 180.0) % 360.0 - 180.0)
        w = 1.0 - WGS84_E2 * math.sin(lat) ** 2
        meridian = WGS84_A_M * (1.0 - WGS84_E2) / w**1.5 + leg["mean_alt_amsl_m"]
        normal = WGS84_A_M / math.sqrt(w) + leg["mean_alt_amsl_m"]
        real = math.hypot(meridian * dlat, normal * math.cos(lat) * dlon)
        sitl = SITL_EARTH_RADIUS_M * math.hypot(dlat, math.cos(lat) * dlon)
        if real > 0.0:
            total += (float(leg["end_s"]) - float(leg["start_s"])) * (sitl / real - 1.0)
    return total


def _judge_latency(res: FlightResult, latency_s: dict) -> FlightResult:
    """A release the vehicle took more than MAX_RELEASE_LATENCY_S late makes the flight a test of the
    machine, not of the mission: its lateness goes straight into the arrival. Say so as a failure."""
    late = [(n, v) for n, v in latency_s.items() if v is not None and v > MAX_RELEASE_LATENCY_S]
    if not late:
        return res
    text = [
        f"{n}: the vehicle took its release {v:.1f} s of simulated time after the ground station sent it "
        f"(limit {MAX_RELEASE_LATENCY_S:g} s; a loaded machine): this flight does not judge the mission, "
        "fly it again on a quieter machine or with a lower --speedup"
        for n, v in late
    ]
    return dataclasses.replace(
        res, failures=(*res.failures, *text), failure_causes=(*res.failure_causes, *("other",) * len(text))
    )


def _common_span(traces: list[Trace]) -> list[Trace]:
    """Cut every trace to the times all of them have, so the checks compare the same instants."""
    if not traces:
        return traces
    lo = max(float(tr.t_s[0]) for tr in traces if tr.t_s.size)
    hi = min(float(tr.t_s[-1]) for tr in traces if tr.t_s.size)
    out = []
    for tr in traces:
        m = (tr.t_s >= lo - 1e-9) & (tr.t_s <= hi + 1e-9)
        fields = {}
        for f in tr.__dataclass_fields__:
            v = getattr(tr, f)
            fields[f] = v[m] if isinstance(v, np.ndarray) and v.shape[:1] == tr.t_s.shape else v
        out.append(Trace(**fields))
    return out


def _waypoint_times(u: SitlUav, res: dict, t0: float) -> list[tuple[int, float, float | None]]:
    """Per planned waypoint: the schedule's time and when ArduPlane reported it reached (route time)."""
    # ArduPlane's MISSION_ITEM_REACHED names the DO item that follows a waypoint (the two complete in
    # the same instant), so the waypoint comes from its own text: "Reached/Passed waypoint #N dist D".
    reached: dict[int, float] = {}
    for t, text in res["events"]:
        m = _WP_TEXT.search(text)
        if m:
            reached.setdefault(int(m.group(2)), t - t0)
    out = []
    for w in u.schedule["waypoints"]:
        seq = int(w["seq"])
        out.append((seq, float(w["eta_s"]), None if seq not in reached else round(reached[seq], 3)))
    return out
