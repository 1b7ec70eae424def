"""Start one ArduPlane SITL vehicle per UAV and fly them with the ground station (run inside the
network namespace).

    python -m flightsim.ardupilot.worker JOB.json

One `arduplane` process per UAV (`-I n`: its own ports, its own working folder, `--home` from the
mission's home, ArduPilot's default parameters for the model, then the UAV's `.parm`, then the
SITL-only overrides), all started with the same `--start-time`, so their simulated GPS UTC is one
clock. Then the ground station of `cmpio execute` (flightsim.groundstation.execute) runs on their TCP
links, exactly as it does on real vehicles: pre-flight, launch, release, keeping, monitor, checks.

What only a simulator needs is added through the ground station's hooks (`SitlHooks`):
- **The release in simulated time.** The ground station runs on the wall clock, so at N x speed-up
  every tenth of a second it lags costs N tenths of simulated time, and the release is the one
  command whose lateness goes straight into the arrival (a loaded 2-core machine: releases taken
  3-27 s late at 8x, crossing_6uav). From `RELEASE_SLOW_S` of simulated time before its release
  until it jumps, a vehicle's own clock is slowed to `release_speedup` x (SIM_SPEEDUP, which SITL
  applies while running), then set back. The instances never interact, so slowing one clock does not
  disturb the others.
- **Terrain** (on unless `--sitl-flat-ground`): TERRAIN_REQUEST answered with the scenario's terrain
  (flightsim/ardupilot/terrain_server.py) from the moment the link is open, pre-flight included: a
  vehicle asks again only 2 s of its time after its last request, so every request left unanswered
  delays its terrain database by that much.
- **Wind**: each vehicle's SIM_WIND_* set to the scenario's wind where it flies
  (flightsim/ardupilot/wind_server.py: the forecast or its `--sitl-wind` truth, layers and zones).

Output into the job folder: `execution.json`, per vehicle `<name>.tlog`, `<name>.trajectory.csv`, its
folder (SITL's own output and dataflash logs). Progress: `progress <route s>` lines on stdout.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from flightsim.ardupilot.terrain_server import TerrainTable, requested_bits, sub_grid_heights
from flightsim.ardupilot.wind_server import WindServer, flight_field
from flightsim.errors import FlightError
from flightsim.groundstation.execute import ExecuteOptions, execute
from flightsim.groundstation.fleet import FleetOptions, FleetVehicle
from flightsim.groundstation.fleet_plan import load_fleet_plan
from flightsim.groundstation.report import fleet_traces
from planner.files.folder import PlanFolder
from planner.world.geodesy import geodetic_to_local

TRACES_NAME = "traces.pickle"  # the flown traces, for the parent's checks (engine.py); not kept

BASE_PORT = 5760
SITL_NICE = 10  # the arduplane processes run this much nicer than the ground station
RELEASE_SLOW_S = 15.0  # simulated seconds before its release from which a vehicle's clock runs slow
SPEEDUP_RESEND_S = 2.0  # simulated seconds without SITL confirming a SIM_SPEEDUP before it is sent again


def _launch(
    job: dict, i: int, name: str, sysid: int, home: list, parm: str, folder: Path, extra: dict | None = None
) -> subprocess.Popen:
    folder = folder.resolve()
    folder.mkdir(parents=True, exist_ok=True)
    overrides = folder / "sitl-overrides.parm"
    params = {**job["sitl_params"], **(extra or {})}
    overrides.write_text("".join(f"{k} {v}\n" for k, v in params.items()))
    lat, lon, alt, hdg = home
    cmd = [
        job["binary"],
        "-w",
        "--model",
        job["model"],
        "--speedup",
        str(job["speedup"]),
        "-I",
        str(i),
        "--sysid",
        str(sysid),
        "--home",
        f"{lat:.8f},{lon:.8f},{alt:.3f},{hdg:.1f}",
        "--defaults",
        ",".join([*job["defaults"], parm, str(overrides)]),
    ]
    if job.get("start_time_unix") is not None:
        cmd += ["--start-time", str(job["start_time_unix"])]
    return subprocess.Popen(
        cmd,
        cwd=folder,
        stdout=open(folder / "sitl.out", "wb"),
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        preexec_fn=_yield_to_the_ground_station,
    )


def _yield_to_the_ground_station() -> None:
    """Run in each arduplane child before exec: a lower CPU priority than this ground station's
    (`SITL_NICE`). SITL paces itself (at most --speedup x the wall clock, slower when the CPU is short,
    its simulated time unharmed), but the ground station must keep up with the telemetry: with six
    vehicles at 8x on two cores at equal priority it got 1/7 of the CPU, fell 2-90 s of simulated time
    behind the vehicles' telemetry, and every command it sent was acted on that much later."""
    os.nice(SITL_NICE)


class SitlHooks:
    """The simulator-only parts of a SITL flight (module docstring): the release clock, terrain, wind,
    the processes' health, progress lines."""

    def __init__(
        self,
        job: dict,
        procs: dict,
        terrain: TerrainTable | None,
        wind: WindServer | None = None,
        origin=None,
    ) -> None:
        self.job_speedup = float(job["speedup"])
        self.release_speedup = float(job.get("release_speedup", 1))
        self.procs = procs
        self.terrain = terrain
        self.wind = wind
        self.origin = origin
        self.grids_sent: dict[str, int] = {}
        self.terrain_s: dict[str, float] = {}  # name -> wall s spent answering its TERRAIN_REQUESTs
        self.clock: dict[str, dict] = {}
        self._last_progress = time.monotonic()

    def links_opened(self, links: dict) -> None:
        """Called by the ground station as soon as its links are open: terrain is answered from then on
        (pre-flight included), not only once the operation loop runs."""
        if self.terrain is None:
            return
        for name, link in links.items():
            link.observers.append(lambda msg, wall, name=name, link=link: self._terrain(name, link, msg))

    def _terrain(self, name: str, link, msg) -> None:
        if msg.get_type() != "TERRAIN_REQUEST":
            return
        t = time.perf_counter()
        for bit in requested_bits(msg.mask):
            data = sub_grid_heights(self.terrain, self.origin, msg.lat, msg.lon, msg.grid_spacing, bit)
            link._send(link.m.mav.terrain_data_encode(msg.lat, msg.lon, msg.grid_spacing, bit, data))
            self.grids_sent[name] = self.grids_sent.get(name, 0) + 1
        self.terrain_s[name] = self.terrain_s.get(name, 0.0) + time.perf_counter() - t

    def message(self, v: FleetVehicle, msg) -> None:
        typ = msg.get_type()
        c = self.clock.setdefault(v.name, {"speedup": self.job_speedup, "confirmed": True, "sent_s": -math.inf})
        if typ == "PARAM_VALUE" and msg.param_id == "SIM_SPEEDUP":
            c["confirmed"] = abs(msg.param_value - c["speedup"]) < 1e-6
        elif typ == "MISSION_CURRENT" and msg.seq > v.plan.hold_seq and c["speedup"] != self.job_speedup:
            self._set_clock(v, c, self.job_speedup, "released: clock back to")

    def position(self, v: FleetVehicle) -> None:
        c = self.clock.setdefault(v.name, {"speedup": self.job_speedup, "confirmed": True, "sent_s": -math.inf})
        if (
            v.controller is not None
            and v.released_at is None
            and not v.held
            and v.seq == v.plan.hold_seq
            and c["speedup"] != self.release_speedup
            and v.t0 - v.plan.run_in_s - v.utc_s < RELEASE_SLOW_S
        ):
            self._set_clock(v, c, self.release_speedup, "release ahead: clock at")
        elif not c["confirmed"] and v.utc_s - c["sent_s"] > SPEEDUP_RESEND_S:
            self._set_clock(v, c, c["speedup"], "clock asked again at")
        if self.wind is not None and v.fix is not None and v.utc_s is not None:
            for name, value in self.wind.update(v.name, v.utc_s, v.fix.xyz_m).items():
                v.link.send_param(name, value)
        for name, p in self.procs.items():
            if p.poll() is not None and name == v.name and v.failure is None:
                v.failure = f"{name}: the arduplane process exited (status {p.returncode})"
        if time.monotonic() - self._last_progress > 2.0 and v.t0 is not None:
            print(f"progress {v.utc_s - v.t0:.1f}", flush=True)
            self._last_progress = time.monotonic()

    def _set_clock(self, v: FleetVehicle, c: dict, speedup: float, why: str) -> None:
        c.update(speedup=speedup, confirmed=False, sent_s=v.utc_s)
        v.link.send_param("SIM_SPEEDUP", speedup)
        v.event(f"{why} {speedup:g}x")


def run(job_path: Path) -> int:
    work = PlanFolder(job_path.parent, FlightError)  # the new DIR/ardupilot/ (engine.py)
    job = work.json(job_path.name, "SITL job")
    out = work.path
    fleet = load_fleet_plan(Path(job["plan_dir"]))
    procs: dict[str, subprocess.Popen] = {}
    terrain = TerrainTable.load(Path(job["terrain_table"])) if job.get("terrain_table") else None
    wind = None
    if job.get("wind") is not None:
        truth = job["wind"].get("truth")
        field = flight_field(fleet.scenario, None if truth is None else tuple(truth), job["wind"]["ref_alt_msl_m"])
        wind = WindServer(field, fleet.scenario.origin.base_altitude_msl_m)
    status = 0
    try:
        for u in fleet.uavs:
            home = u.mission.items[0]
            launch_xyz = geodetic_to_local(
                fleet.scenario.origin, np.array([[home.lat_deg, home.lon_deg, u.mission.home_alt_amsl_m]])
            )[0]
            procs[u.name] = _launch(
                job,
                u.index,
                u.name,
                u.sysid,
                [home.lat_deg, home.lon_deg, u.mission.home_alt_amsl_m, u.runway_heading_deg],
                str(u.parm_path),
                out / u.name,
                None if wind is None else wind.initial(tuple(launch_xyz)),
            )
        conns = {u.name: f"tcp:127.0.0.1:{BASE_PORT + 10 * u.index}" for u in fleet.uavs}
        time.sleep(1.0)  # the TCP servers come up
        hooks = SitlHooks(job, procs, terrain, wind, fleet.scenario.origin)
        opts = ExecuteOptions(
            fleet=FleetOptions(**job["fleet_options"]),
            # every SITL instance runs its own simulated clock as fast as the CPU lets it: they agree
            # on equal stamps, not at equal wall instants (flightsim.groundstation.clock)
            max_clock_skew_s=math.inf,
            engine="ardupilot",
        )
        report = execute(fleet, conns, opts, out, confirm=None, hooks=hooks, say=lambda s: print(s, flush=True))
        fr = report.fleet_result
        if fr is not None and fr.t0_utc_s is not None:
            # The traces the checks are made from, for the engine's parent to check once (flightsim/engine.py);
            # a pickle between this process and its parent, in their private folder.
            work.write_one(TRACES_NAME, pickle.dumps(fleet_traces(fleet, fr)))
        extra = {
            "terrain_grids_sent": hooks.grids_sent,
            "terrain_answer_wall_s": {k: round(v, 3) for k, v in hooks.terrain_s.items()},
            "wind_params_sent": {} if wind is None else wind.sends,
            "speedup": job["speedup"],
        }
        work.write_one("sitl.json", json.dumps(extra).encode("utf-8"))
        if not report.go:
            status = 3
    except FlightError as err:
        work.write_one("sitl-error.txt", str(err).encode("utf-8"))
        status = 1
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        for u in fleet.uavs:
            logs = out / u.name / "logs"
            for f in sorted(logs.glob("*.BIN")) if logs.is_dir() else []:
                shutil.copy2(f, out / u.name / f"{u.name}-{f.name}")
    return status


if __name__ == "__main__":
    sys.exit(run(Path(sys.argv[1])))
