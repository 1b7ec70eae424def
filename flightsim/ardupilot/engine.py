"""`cmpio fly DIR --engine ardupilot`: every UAV flies its mission file in ArduPlane SITL, all at once,
timed by the same ground station as `cmpio execute` (flightsim/groundstation/).

    engine = ArdupilotEngine(binary=None)  # the binary from $CMPIO_ARDUPLANE
    report = fly_plan_dir(Path("runs/plateau"), engine=engine)  # flightsim/fly.py: checks, DIR/ardupilot/

Steps:
1. Check every input first (the binary, ArduPilot's default parameters for the airframe, the plan
   folder's missions, schedules and `.parm`s): nothing is changed when one is wrong.
2. Write a job into a new folder beside `DIR/ardupilot/` and run `flightsim.ardupilot.worker` inside a
   private network namespace that has only loopback (`unshare -n`, or `unshare -rn` for a user
   without the right to make one): SITL binds its ports to all interfaces, so it must never see a
   real one. The worker starts the vehicles and runs the ground station on their links.
3. Hand over what was flown (`Flown`): the traces on the route clock (t = 0 is the common route start
   t0; the hold and the takeoff before it have negative times), what only SITL needs said (its
   spherical Earth, its flat ground, the release latency: `SitlFlight`) and the new folder with the
   logs. This engine writes no report: flightsim/sitl_report.py judges the traces with the checks every
   engine gets, writes `flight.json` into that folder and replaces `DIR/ardupilot/` with it as one step
   (planner/files/folder.py), so the JSBSim flight's files in DIR are never touched and a failed SITL run
   leaves the last SITL flight in place.

The binary comes from `binary=` (the `--ardupilot` option) or the `CMPIO_ARDUPLANE` environment
variable; ArduPilot's default parameter files for the simulated airframe are looked up next to it
(`params/` beside the binary, or an ArduPilot source tree's `Tools/autotest/default_params/`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightsim.ardupilot.terrain_server import terrain_table
from flightsim.ardupilot.worker import TRACES_NAME
from flightsim.engine import EngineOptions, Flown
from flightsim.errors import FlightError
from flightsim.groundstation.execute import EXECUTION_JSON
from flightsim.groundstation.fleet import FleetOptions
from flightsim.groundstation.fleet_plan import FleetPlan, UavPlan, load_fleet_plan
from mission.items import FRAME_GLOBAL_RELATIVE_ALT, NAV_COMMANDS, Mission
from planner.files.folder import PlanFolder
from planner.world.scenario import Scenario

ENV_BINARY = "CMPIO_ARDUPLANE"
SITL_MODEL = "plane-jet"  # ArduPilot's built-in jet: the 40-80 m/s class of cmpio's profiles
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
# full throttle and arrived 3.2 s late. By default the terrain server gives SITL the real ground; with
# --sitl-flat-ground (no terrain served) the report names such items. The wind (SIM_WIND_*) is set per
# vehicle where it flies (flightsim/ardupilot/wind_server.py); SIM_WIND_SPD 0 here is the value before.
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


def ground_notes(uavs: list[UavPlan], served: dict[str, int] | None = None) -> tuple[str, ...]:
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


def _write_terrain_table(scenario: Scenario, work: Path) -> Path:
    """The scenario's terrain for the worker's terrain server (flightsim/ardupilot/terrain_server.py)."""
    path = work / "terrain.npz"
    terrain_table(scenario).save(path)
    return path


def route_mean_alt_msl_m(scenario: Scenario, uavs: list[UavPlan]) -> float:
    """The mean altitude (MSL) of the UAVs' scheduled legs: where a `--sitl-wind` truth is given."""
    alts = [float(leg["mean_alt_amsl_m"]) for u in uavs for leg in u.schedule["legs"] if "mean_alt_amsl_m" in leg]
    return float(np.mean(alts)) if alts else scenario.origin.base_altitude_msl_m


def _sitl_wind(scenario: Scenario, uavs: list[UavPlan]) -> dict[str, float]:
    """SITL's simulated wind = the forecast: SIM_WIND_SPD and SIM_WIND_DIR (where it blows from) of the
    forecast at the mean altitude of the routes (SITL's wind does not change with altitude above
    SIM_WIND_T_ALT = 60 m, so a layered forecast is flown as that one wind). The wind zones are not
    simulated in SITL (it has no wind field in space); the check still counts time inside them."""
    if scenario.wind.is_calm:
        return {}
    alt = route_mean_alt_msl_m(scenario, uavs)
    east, north = (float(v) for v in scenario.wind.vector_mps(alt))
    speed = math.hypot(east, north)
    # the air moves towards (east, north): it comes from the opposite bearing
    from_deg = math.degrees(math.atan2(-east, -north)) % 360.0
    return {"SIM_WIND_SPD": round(speed, 2), "SIM_WIND_DIR": round(from_deg, 1), "SIM_WIND_T": 1}


def _namespace_command(job_path: Path) -> list[str]:
    inner = f"ip link set lo up && exec {sys.executable} -m flightsim.ardupilot.worker {job_path}"
    flag = "-n" if os.geteuid() == 0 else "-rn"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        raise FlightError(
            "--engine ardupilot needs `unshare` and `ip` (util-linux, iproute2) to run SITL in a "
            "private loopback-only network namespace"
        )
    return ["unshare", flag, "sh", "-c", inner]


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


def latency_failures(latency_s: dict) -> tuple[tuple[str, str], ...]:
    """A release the vehicle took more than MAX_RELEASE_LATENCY_S late makes the flight a test of the
    machine, not of the mission: its lateness goes straight into the arrival. Said as a failure
    (cause, sentence) that the engine adds to the checks (flightsim/engine.py `Flown.engine_failures`)."""
    late = [(n, v) for n, v in latency_s.items() if v is not None and v > MAX_RELEASE_LATENCY_S]
    return tuple(
        (
            "other",
            f"{n}: the vehicle took its release {v:.1f} s of simulated time after the ground station sent it "
            f"(limit {MAX_RELEASE_LATENCY_S:g} s; a loaded machine): this flight does not judge the mission, "
            "fly it again on a quieter machine or with a lower --speedup",
        )
        for n, v in late
    )


@dataclass(frozen=True)
class SitlPlan:
    """The SITL engine's loaded plan (flightsim/engine.py LoadedPlan): the fleet the ground station flies."""

    fleet: FleetPlan
    options: EngineOptions

    @property
    def scenario(self) -> Scenario:
        return self.fleet.scenario

    @property
    def planned_arrival_s(self) -> float | None:
        return self.fleet.planned_arrival_s

    @property
    def planned_by_uav(self) -> dict[str, float]:
        return {u.name: u.arrival_s for u in self.fleet.uavs}

    @property
    def max_time_s(self) -> float:
        return self.fleet.planned_arrival_s

    @property
    def aircraft_by_uav(self) -> dict[str, str]:
        return {u.name: SITL_MODEL for u in self.fleet.uavs}


class ArdupilotEngine:
    """The ArduPlane SITL engine behind flightsim/engine.py's interface. It flies the nominal case: its
    flights are ArduPlane's own, in simulated time a few times the wall clock, in a network namespace."""

    name = "ardupilot"

    def __init__(
        self,
        binary: str | os.PathLike | None = None,
        speedup: int | None = None,
        progress: bool = True,
        serve_terrain: bool = True,
        wind_truth: tuple[float, float] | None = None,
    ) -> None:
        self.binary, self.speedup, self.progress = binary, speedup, progress
        self.serve_terrain, self.wind_truth = serve_terrain, wind_truth

    def monte_carlo_refusal(self) -> str | None:
        return (
            "the ArduPlane SITL engine flies the nominal case only (each flight is ArduPlane in its own "
            "namespace at a few times the wall clock: minutes a run); fly the Monte Carlo with --engine jsbsim"
        )

    def load(self, folder: PlanFolder, options: EngineOptions) -> SitlPlan:
        if options.aircraft is not None:
            raise FlightError(f"--aircraft {options.aircraft}: the SITL engine flies ArduPilot's {SITL_MODEL}")
        binary = find_binary(self.binary)
        fleet = load_fleet_plan(folder)
        default_params(binary)  # ArduPilot's defaults beside the binary, checked before anything changes
        return SitlPlan(fleet, options)

    def fly(self, plan: SitlPlan, run: int, seq, wind_scale: float, tick=None) -> Flown:
        """The nominal flight (run 0) in SITL (fly_sitl): its traces, what only SITL knows
        (`extra["sitl"]`, a SitlFlight) and its logs in a new folder (`folder`), handed over."""
        if run != 0 or wind_scale != 1.0:
            raise FlightError(self.monte_carlo_refusal())
        return fly_sitl(
            plan.fleet,
            find_binary(self.binary),
            speedup=self.speedup,
            loiter_check_s=plan.options.loiter_check_s,
            progress=self.progress,
            keep_schedule=plan.options.keep_schedule,
            serve_terrain=self.serve_terrain,
            wind_truth=self.wind_truth,
            tick=tick,
        )


@dataclass(frozen=True)
class SitlFlight:
    """What a SITL flight was besides its traces (`Flown.extra["sitl"]`): the ground station's record and
    what only SITL needs said. The reporting side (flightsim/sitl_report.py) judges the traces and
    writes flight.json from these."""

    execution: dict  # the ground station's execution.json, as the worker wrote it
    t0_s: float | None  # the route start, UTC s of the vehicles' (simulated) clock
    waypoint_times: dict  # name -> [(seq, predicted_s, flown_s | None)]
    planned_s: dict  # name -> the schedule's arrival_time_s
    release_latency_s: dict  # name -> simulated s from the ground station's release to the vehicle's jump
    earth_shift_s: dict  # name -> sitl_earth_shift_s
    ground_notes: tuple[str, ...]  # items SITL's flat ground reaches (near_sitl_ground)
    findings: dict  # flight.json's SITL-only keys (sitl_earth_shift_s ... sitl_speedup), in their order


def sitl_wind_params(scenario: Scenario, uavs, truth: tuple[float, float] | None) -> dict[str, float]:
    """SITL's simulated wind: the forecast (`_sitl_wind`), or `truth` = (speed m/s, from deg) when the
    flight is to test a forecast error (SIM_WIND_SPD/DIR: where it blows from)."""
    if truth is None:
        return _sitl_wind(scenario, list(uavs))
    return {"SIM_WIND_SPD": round(truth[0], 2), "SIM_WIND_DIR": round(truth[1] % 360.0, 1), "SIM_WIND_T": 1}


def fly_sitl(
    fleet: FleetPlan,
    binary: Path,
    speedup: int | None = None,
    loiter_check_s: float = LOITER_CHECK_S,
    progress: bool = True,
    keep_schedule: bool = False,
    serve_terrain: bool = True,
    wind_truth: tuple[float, float] | None = None,
    serve_wind: bool = True,
    tick=None,
) -> Flown:
    """Fly the fleet's missions in ArduPlane SITL (module docstring), its inputs checked already
    (ArdupilotEngine.load). `serve_terrain`: SITL's ground is the scenario's terrain (False: flat at each
    home); `serve_wind`: each vehicle's SITL wind is the scenario's wind where it flies, layers and zones
    included (flightsim/ardupilot/wind_server.py; False: one wind for all, the forecast at the routes'
    mean altitude or `wind_truth`). `tick(route s)`: told as the flight goes (else a bar of its own when
    `progress`). The logs stay in a new folder beside DIR/ardupilot/ (`Flown.folder`), removed here
    if the flight fails, else the caller's to put in place or remove."""
    plan_dir = Path(fleet.plan_dir).resolve()
    defaults = default_params(binary)
    if speedup is None:
        # The ground station acts in wall time: at N x speed-up its latency costs N x as much simulated
        # time. 60 / n keeps a loaded 2-core machine's lag to tenths of a simulated second.
        speedup = max(5, min(20, 60 // len(fleet.uavs)))
    work = PlanFolder(plan_dir, FlightError).stage_folder("ardupilot")
    try:
        job = {
            "plan_dir": str(plan_dir),
            "binary": str(binary),
            "defaults": [str(p) for p in defaults],
            "model": SITL_MODEL,
            "speedup": speedup,
            "release_speedup": RELEASE_SPEEDUP,
            "start_time_unix": SITL_START_TIME_UNIX,
            # the terrain database only where our ground station fills it (not with --sitl-flat-ground)
            "sitl_params": {
                **SITL_PARAMS,
                **({} if serve_wind else sitl_wind_params(fleet.scenario, fleet.uavs, wind_truth)),
                "TERRAIN_ENABLE": int(serve_terrain),
            },
            # the worker's wind server: each vehicle's wind where it flies (its boot value at its home)
            "wind": {
                "truth": None if wind_truth is None else list(wind_truth),
                "ref_alt_msl_m": route_mean_alt_msl_m(fleet.scenario, list(fleet.uavs)),
            }
            if serve_wind
            else None,
            "terrain_table": str(_write_terrain_table(fleet.scenario, work)) if serve_terrain else None,
            "fleet_options": dataclasses.asdict(
                FleetOptions(keep_schedule=keep_schedule, loiter_check_s=loiter_check_s, max_wall_s=3600.0)
            ),
        }
        new = PlanFolder(work, FlightError)  # DIR/ardupilot/ to be
        job_path = new.write_one("job.json", json.dumps(job, indent=1).encode("utf-8"))
        log = _run_worker(job_path, plan_dir, progress, tick)
        new.write_one("worker.log", "".join(log).encode("utf-8"))
        if new.has("sitl-error.txt"):
            raise FlightError(f"ArduPlane SITL: {new.text('sitl-error.txt', 'SITL error').strip()}")
        if not new.has(EXECUTION_JSON):
            tail = "".join(log[-3:]).strip().replace("\n", " | ")
            raise FlightError(f"ArduPlane SITL ended without a result: {tail}")
        flown = _flown(fleet, new)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return flown


def _run_worker(job_path: Path, plan_dir: Path, progress: bool, tick=None) -> list[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[2]), env.get("PYTHONPATH", "")])
    bar = None
    if progress and tick is None:
        from tqdm import tqdm

        bar = tqdm(desc=f"ArduPlane SITL {plan_dir.name}", unit="route s", leave=False, disable=None)
    proc = subprocess.Popen(
        _namespace_command(job_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True
    )
    log = []
    try:
        for line in proc.stdout:
            if line.startswith("progress "):
                t_s = float(line.split()[1])
                if tick is not None:
                    tick(t_s)
                if bar is not None:
                    bar.set_postfix_str(f"route t {t_s:+.0f} s")
            else:
                log.append(line)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait()
        if bar is not None:
            bar.close()
    return log


def _flown(fleet: FleetPlan, new: PlanFolder) -> Flown:
    """What the worker flew, read back from its folder: the traces it handed over (not kept in the
    logs), the ground station's record and what only SITL needs said. Judged by the reporting side."""
    ex = new.json(EXECUTION_JSON, "execution")
    trs: list = []
    if new.has(TRACES_NAME):
        trs = pickle.loads(new.read(TRACES_NAME, "SITL traces", "trajectory"))  # our own worker's
        new.remove(TRACES_NAME)
    sitl = new.json("sitl.json", "SITL") if new.has("sitl.json") else {}
    uavs = fleet.uavs
    notes = ground_notes(list(uavs), sitl.get("terrain_grids_sent"))
    shift = {u.name: round(sitl_earth_shift_s(u.mission, u.schedule), 3) for u in uavs}
    vehicles = ex.get("vehicles", {})
    latency = {n: v.get("release_latency_s") for n, v in vehicles.items()}
    wp = {
        n: [(r["seq"], r["predicted_s"], r["flown_s"]) for r in rows]
        for n, rows in ex.get("waypoint_times", {}).items()
    }
    findings = {
        "sitl_earth_shift_s": shift,
        "terrain_grids_served": sitl.get("terrain_grids_sent", {}),
        "terrain_answer_wall_s": sitl.get("terrain_answer_wall_s", {}),
        "wind_served": "per vehicle" if job_wind(new) else "one wind",
        "wind_params_sent": sitl.get("wind_params_sent", {}),
        "sitl_ground_notes": list(notes),
        "sitl_speedup": sitl.get("speedup"),
    }
    planned = {u.name: u.arrival_s for u in uavs}
    flight = SitlFlight(ex, ex.get("t0_utc_s"), wp, planned, latency, shift, notes, findings)
    return Flown(trs, None, latency_failures(latency), {"sitl": flight}, new.path)


def job_wind(work: PlanFolder) -> bool:
    """True when the job served each vehicle its own wind (the worker's wind server)."""
    return work.has("job.json") and work.json("job.json", "SITL job").get("wind") is not None
