"""Fly every UAV of a job in ArduPlane SITL at the same time (run inside the network namespace).

    python -m flightsim.ardupilot.worker JOB.json

One `arduplane` process per UAV (`-I n`: its own ports, its own working folder, `--home` from the
mission's home, ArduPilot's default parameters for the model, then the UAV's `.parm`, then the
SITL-only overrides), all started with the same `--start-time`. Per vehicle: wait for a GPS fix,
upload the mission with the MISSION protocol and read it back (it must be the file's items), AUTO;
then the vehicles are armed one after the other, each when the previous one circles its hold (the
takeoff item and the hold follow by themselves).

**One clock.** Every instance simulates its own world on its own clock, which starts at 0 at boot
and runs at `--speedup` times the wall clock as far as the CPU allows. The instances never interact,
so their clocks need not run in lockstep: each sample, command and event is stamped with the
vehicle's own simulated time since boot (`time_boot_ms`), and every vehicle booted with the same
simulated UTC, so equal stamps mean the same simulated instant. The ground-station actions (the
release) are also timed on each vehicle's own clock.

**The start.** When every vehicle circles its hold, the common route start t0 (simulated time
since boot) is fixed `HOLD_LAPS` laps after the latest capture; from then on each vehicle's
`ReleaseController` locks its phase and releases it at its gate (MISSION_SET_CURRENT to the release
item). The run ends `loiter_check_s` after the last arrival (or at `max_time_s`).

**The release in simulated time.** The ground station runs on the wall clock, so at N x speed-up
every tenth of a second it lags costs N tenths of simulated time, and the release is the one
command whose lateness goes straight into the arrival (a loaded 2-core machine: releases taken
3-27 s late at 8x, crossing_6uav). From `RELEASE_SLOW_S` of simulated time before its release
until it jumps, a vehicle's own clock is slowed to `release_speedup` x (SIM_SPEEDUP, which SITL
applies while running: SIM_Aircraft's fill_fdm), then set back to the job's speed-up. The
instances never interact, so slowing one clock does not disturb the others.

Output into the job folder: `result.json` (t0, per vehicle: releases, events, failures) and per
vehicle `<name>.samples.npz` (10 Hz telemetry), `<name>.tlog` and its dataflash logs.
Progress: one line `progress <sim s>` on stdout every few wall seconds.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from flightsim.ardupilot.link import LinkError, VehicleLink
from flightsim.ardupilot.terrain_server import TerrainTable, requested_bits, sub_grid_heights
from flightsim.groundstation.keeper import ScheduleKeeper
from flightsim.groundstation.release import ESTABLISHED_S, HoldGeometry, ReleaseController, along_hold_circle
from mission.items import MissionItem
from planner.geodesy import geodetic_to_local
from planner.scenario import Origin

HOLD_LAPS = 6.0  # laps between the last capture and t0: room to shift any phase with speeds well inside the band
BASE_PORT = 5760
SITL_NICE = 10  # the arduplane processes run this much nicer than the ground station
RELEASE_RESEND_S = 0.3  # simulated seconds without the jump before the release is sent again
RELEASE_SLOW_S = 15.0  # simulated seconds before its release from which a vehicle's clock runs slow
SPEED_DEADBAND_MPS = 0.05  # the phase lock's EAS commands: smaller changes are not sent ...
SPEED_REFRESH_S = 2.0  # ... unless this long (simulated) has passed since the last one
SPEEDUP_RESEND_S = 2.0  # simulated seconds without SITL confirming a SIM_SPEEDUP before it is sent again


def _launch(job: dict, uav: dict, folder: Path) -> subprocess.Popen:
    folder = folder.resolve()
    folder.mkdir(parents=True, exist_ok=True)
    overrides = folder / "sitl-overrides.parm"
    overrides.write_text("".join(f"{k} {v}\n" for k, v in job["sitl_params"].items()))
    defaults = [*job["defaults"], uav["parm"], str(overrides)]
    lat, lon, alt, hdg = uav["home"]
    cmd = [
        job["binary"],
        "-w",
        "--model",
        job["model"],
        "--speedup",
        str(job["speedup"]),
        "-I",
        str(uav["instance"]),
        "--sysid",
        str(uav["sysid"]),
        "--home",
        f"{lat:.8f},{lon:.8f},{alt:.3f},{hdg:.1f}",
        "--defaults",
        ",".join(defaults),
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
    behind the vehicles' telemetry, and every command it sent (phase-lock speeds, SIM_SPEEDUP, the
    release) was acted on that much later than it meant (crossing_6uav: releases 2-93 s late)."""
    os.nice(SITL_NICE)


class _Vehicle:
    def __init__(self, job: dict, uav: dict, folder: Path, terrain: TerrainTable | None = None) -> None:
        self.uav = uav
        self.terrain = terrain
        self.terrain_grids_sent = 0
        self.name = uav["name"]
        self.folder = folder
        self.origin = Origin(**job["origin"])
        self.rows: list[tuple] = []
        self.events: list[tuple[float, str]] = []
        self.failure: str | None = None
        self.t_s = 0.0
        self.seq = 0
        self.att = (math.nan, math.nan, math.nan)
        self.hud = (math.nan, math.nan, math.nan)  # airspeed, groundspeed, throttle
        self.captured_at: float | None = None  # established on its hold (the next vehicle may launch)
        self._along_since: float | None = None
        self.arrived_at: float | None = None
        self.controller: ReleaseController | None = None
        h = uav["hold"]
        self.hold = HoldGeometry(
            tuple(h["centre_xy_m"]),
            h["radius_m"],
            h["direction"],
            tuple(h["gate_xy_m"]),
            tuple(h.get("wind_mps", (0.0, 0.0))),
        )
        self.link: VehicleLink | None = None
        self.job_speedup = float(job["speedup"])
        self.release_speedup = float(job.get("release_speedup", 1))
        self.armed = False
        self._release_sent_s = math.inf
        self._first_release_s: float | None = None
        self.release_latency_s: float | None = None  # simulated time from our jump to the vehicle's
        self.t0: float | None = None
        self.speedup = self.job_speedup  # the clock rate asked for last
        self._last_eas, self._last_eas_s = -math.inf, -math.inf  # the phase lock's last airspeed command
        self._speedup_confirmed = True
        self._speedup_sent_s = -math.inf
        self.keeper: ScheduleKeeper | None = None
        k = uav.get("keeper")
        if k:
            self.keeper = ScheduleKeeper(
                np.array(k["waypoints_xy_m"]),
                np.array(k["eta_s"]),
                np.array(k["leg_eas_mps"]),
                k["arrival_s"],
                tuple(k["eas_range_mps"]),
                reached_before_m=np.array(k["reached_before_m"]),
            )
            self.keeper_seqs = list(k["seqs"])

    def connect(self) -> None:
        try:
            self.link = VehicleLink(
                self.name,
                BASE_PORT + 10 * self.uav["instance"],
                self.uav["sysid"],
                str(self.folder / f"{self.name}.tlog"),
            )
        except LinkError as err:
            out = self.folder / "sitl.out"
            lines = out.read_text(errors="replace").splitlines() if out.is_file() else []
            why = next((ln for ln in lines if "PANIC" in ln or "rror" in ln), lines[-1] if lines else "")
            raise LinkError(f"{err}; arduplane said: {why.strip()}" if why else str(err)) from None

    def prepare(self) -> list:
        link = self.link
        link.wait_gps_fix()
        items = [MissionItem(*it) for it in self.uav["items"]]
        link.upload(items)
        back = link.download()
        link.set_auto()
        return back

    def launch(self) -> None:
        self.link.arm()  # the vehicle's own arming checks wait for the EKF origin (see README)
        self.armed = True
        self.events.append((self.t_s, "armed in AUTO: takeoff"))

    def handle(self, msg) -> None:
        typ = msg.get_type()
        if typ == "GLOBAL_POSITION_INT":
            self.t_s = msg.time_boot_ms / 1000.0
            self.rows.append(
                (
                    self.t_s,
                    msg.lat / 1e7,
                    msg.lon / 1e7,
                    msg.alt / 1000.0,
                    *self.att,
                    *self.hud,
                    msg.vx / 100.0,
                    msg.vy / 100.0,
                    msg.vz / 100.0,
                    self.seq,
                )
            )
            self._navigate(msg)
        elif typ == "ATTITUDE":
            self.att = (msg.roll, msg.pitch, msg.yaw)
        elif typ == "VFR_HUD":
            self.hud = (msg.airspeed, msg.groundspeed, msg.throttle / 100.0)
        elif typ == "MISSION_CURRENT":
            if msg.seq != self.seq:
                self.events.append((self.t_s, f"mission item {msg.seq}"))
                if self.seq == self.uav["hold_seq"] and self.release_latency_s is None and self._first_release_s:
                    self.release_latency_s = self.t_s - self._first_release_s
            self.seq = msg.seq
            if self.seq > self.uav["hold_seq"] and self.speedup != self.job_speedup:
                self._set_clock(self.job_speedup, "released: clock back to")
        elif typ == "PARAM_VALUE" and msg.param_id == "SIM_SPEEDUP":
            self._speedup_confirmed = abs(msg.param_value - self.speedup) < 1e-6
        elif typ == "TERRAIN_REQUEST" and self.terrain is not None:
            self._serve_terrain(msg)
        elif typ == "MISSION_ITEM_REACHED":
            self.events.append((self.t_s, f"reached item {msg.seq}"))
        elif typ == "STATUSTEXT":
            self.events.append((self.t_s, f"statustext: {msg.text}"))
        elif (
            typ == "HEARTBEAT"
            and msg.get_srcSystem() == self.uav["sysid"]
            and self.arrived_at is None
            and self.armed
            and msg.custom_mode != 10
            and self.failure is None
        ):
            self.failure = f"{self.name}: the autopilot left AUTO (mode {msg.custom_mode}) at t_boot = {self.t_s:.1f} s"

    def _serve_terrain(self, msg) -> None:
        """Answer a TERRAIN_REQUEST with the scenario's terrain, one TERRAIN_DATA per requested 4 x 4 grid."""
        for bit in requested_bits(msg.mask):
            data = sub_grid_heights(self.terrain, self.origin, msg.lat, msg.lon, msg.grid_spacing, bit)
            self.link.m.mav.terrain_data_send(msg.lat, msg.lon, msg.grid_spacing, bit, data)
            self.terrain_grids_sent += 1

    def _set_clock(self, speedup: float, why: str) -> None:
        self.speedup = speedup
        self._speedup_confirmed = False
        self._speedup_sent_s = self.t_s
        self.link.set_param("SIM_SPEEDUP", speedup)
        self.events.append((self.t_s, f"{why} {speedup:g}x"))

    def _pace(self) -> None:
        """Slow this vehicle's clock for its release (module docstring), and ask again until SITL confirms."""
        c = self.controller
        if (
            c is not None
            and c.released_at_s is None
            and self.seq == self.uav["hold_seq"]
            and self.speedup != self.release_speedup
            and self.t0 - self.uav["run_in_s"] - self.t_s < RELEASE_SLOW_S
        ):
            self._set_clock(self.release_speedup, "release ahead: clock at")
        elif not self._speedup_confirmed and self.t_s - self._speedup_sent_s > SPEEDUP_RESEND_S:
            self._set_clock(self.speedup, "clock asked again at")

    def _navigate(self, msg) -> None:
        self._pace()
        x, y, _z = geodetic_to_local(self.origin, np.array([[msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0]]))[0]
        gs = math.hypot(msg.vx, msg.vy) / 100.0
        if self.seq == self.uav["hold_seq"] and self.captured_at is None:
            # GLOBAL_POSITION_INT: vx north, vy east (cm/s)
            if along_hold_circle(self.hold, x, y, msg.vy / 100.0, msg.vx / 100.0):
                if self._along_since is None:
                    self._along_since = self.t_s
                elif self.t_s - self._along_since >= ESTABLISHED_S:
                    self.captured_at = self.t_s
                    self.events.append((self.t_s, f"hold captured: along its circle for {ESTABLISHED_S:g} s"))
            else:
                self._along_since = None
        if self.controller is not None and self.seq == self.uav["hold_seq"]:
            cmd = self.controller.update(self.t_s, x, y, gs)
            if cmd.speed_tas_mps is not None:
                lo, hi = (v / self.uav["eas2tas_hold"] for v in (self.uav["min_tas_mps"], self.uav["max_tas_mps"]))
                eas = min(
                    max(round(cmd.speed_tas_mps / self.uav["eas2tas_hold"], 2), math.ceil(lo * 100) / 100),
                    math.floor(hi * 100) / 100,
                )
                # A command per update (5-10 a simulated second) answered by an ACK and a STATUSTEXT each
                # loaded the link of six vehicles at 8x; a change under SPEED_DEADBAND_MPS is not sent
                # (0.1 % of the speed for at most SPEED_REFRESH_S).
                if abs(eas - self._last_eas) >= SPEED_DEADBAND_MPS or self.t_s - self._last_eas_s >= SPEED_REFRESH_S:
                    self.link.command_airspeed(eas)
                    self._last_eas, self._last_eas_s = eas, self.t_s
            if cmd.release:
                self.link.set_current(self.uav["release_seq"])
                self._release_sent_s = self._first_release_s = self.t_s
                self.events.append(
                    (self.t_s, f"released (predicted gate error {self.controller.release_error_s:+.2f} s)")
                )
        elif (
            self.controller is not None
            and self.controller.released_at_s is not None
            and self.seq == self.uav["hold_seq"]
            and self.t_s - self._release_sent_s > RELEASE_RESEND_S
        ):
            # The vehicle is still holding: the jump was lost or not taken yet (measured once: taken
            # 12 s of simulated time late on a loaded machine). Ask again.
            self.link.set_current(self.uav["release_seq"])
            self._release_sent_s = self.t_s
            self.events.append((self.t_s, "release sent again (the vehicle was still holding)"))
        if (
            self.keeper is not None
            and self.t0 is not None
            and self.controller is not None
            and self.controller.released_at_s is not None
            and self.seq > self.keeper_seqs[0]
            and self.arrived_at is None
        ):
            leg = next((i for i, s in enumerate(self.keeper_seqs) if s >= self.seq), len(self.keeper_seqs))
            cmd = self.keeper.update(self.t_s - self.t0, x, y, leg)
            if cmd.eas_mps is not None:
                self.link.command_airspeed(cmd.eas_mps)
        tx, ty = self.uav["target_xy_m"]
        if (
            self.arrived_at is None
            and self.controller is not None
            and self.controller.released_at_s is not None
            and math.hypot(x - tx, y - ty) <= self.uav["target_radius_m"]
        ):
            self.arrived_at = self.t_s
            self.events.append((self.t_s, "arrived at the target"))

    def samples(self) -> dict[str, np.ndarray]:
        a = np.array(self.rows, dtype=float).reshape(-1, 14)
        return {
            "t_boot_s": a[:, 0],
            "lla": a[:, 1:4],
            "att_rad": a[:, 4:7],
            "airspeed_mps": a[:, 7],
            "groundspeed_mps": a[:, 8],
            "throttle": a[:, 9],
            "v_ned_mps": a[:, 10:13],
            "wp_seq": a[:, 13].astype(int),
        }


def run(job_path: Path) -> int:
    job = json.loads(job_path.read_text())
    out = job_path.parent
    procs, vehicles = [], []
    status = 0
    terrain = TerrainTable.load(Path(job["terrain_table"])) if job.get("terrain_table") else None
    try:
        for uav in job["uavs"]:
            folder = out / uav["name"]
            procs.append(_launch(job, uav, folder))
            vehicles.append(_Vehicle(job, uav, folder, terrain))
        for v in vehicles:
            v.connect()
        readback = {}
        for v in vehicles:
            back = v.prepare()
            readback[v.name] = [
                [m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z]
                for m in back
            ]
        # One launch at a time, the next when the previous one circles its hold: the climb-outs from
        # neighbouring launch sites to the holds are not deconflicted (in SITL, six simultaneous
        # launches of crossing_6uav brought two UAVs within 284 m on the way to their holds).
        vehicles[0].launch()
        launched = 1
        t0 = None
        last_progress = time.monotonic()
        wall_deadline = time.monotonic() + job["max_wall_s"]
        while True:
            busy = False
            for v in vehicles:
                while (msg := v.link.poll()) is not None:
                    busy = True
                    if msg.get_type() == "BAD_DATA":
                        continue
                    v.handle(msg)
            if launched < len(vehicles) and vehicles[launched - 1].captured_at is not None:
                vehicles[launched].launch()
                launched += 1
            if t0 is None and all(v.captured_at is not None for v in vehicles):
                lap_s = max(2 * math.pi * v.hold.radius_m / v.uav["nominal_tas_mps"] for v in vehicles)
                t0 = max(v.t_s for v in vehicles) + HOLD_LAPS * lap_s
                for v in vehicles:
                    u = v.uav
                    v.t0 = t0
                    v.controller = ReleaseController(
                        v.hold, t0 - u["run_in_s"], u["nominal_tas_mps"], u["min_tas_mps"], u["max_tas_mps"]
                    )
                    v.events.append((v.t_s, f"route start t0 = {t0:.2f} s (simulated time since boot)"))
            now_sim = min(v.t_s for v in vehicles)
            if t0 is not None:
                done = [v.failure is not None or v.arrived_at is not None for v in vehicles]
                if all(done):
                    last = max((v.arrived_at for v in vehicles if v.arrived_at is not None), default=now_sim)
                    if now_sim >= last + job["loiter_check_s"]:
                        break
            if now_sim > job["max_time_s"] or any(v.t_s > job["max_time_s"] + 60 for v in vehicles):
                for v in vehicles:
                    if v.failure is None and v.arrived_at is None:
                        v.failure = f"{v.name}: did not reach the target within {job['max_time_s']:.0f} s"
                break
            if time.monotonic() > wall_deadline:
                for v in vehicles:
                    if v.failure is None and v.arrived_at is None:
                        v.failure = f"{v.name}: SITL run stopped after {job['max_wall_s']:.0f} s of wall time"
                break
            for p, v in zip(procs, vehicles, strict=True):
                if p.poll() is not None and v.failure is None:
                    v.failure = f"{v.name}: the arduplane process exited (status {p.returncode})"
            if all(p.poll() is not None for p in procs):
                break
            if time.monotonic() - last_progress > 2.0:
                print(f"progress {now_sim:.1f}", flush=True)
                last_progress = time.monotonic()
            if not busy:
                time.sleep(0.001)
        result = {"t0_s": t0, "readback": readback, "uavs": {}}
        for v in vehicles:
            np.savez(out / f"{v.name}.samples.npz", **v.samples())
            c = v.controller
            result["uavs"][v.name] = {
                "failure": v.failure,
                "events": v.events,
                "captured_s": v.captured_at,
                "released_s": None if c is None else c.released_at_s,
                "release_error_s": None if c is None else c.release_error_s,
                "arrived_s": v.arrived_at,
                "release_latency_s": v.release_latency_s,
                "terrain_grids_sent": v.terrain_grids_sent,
            }
        (out / "result.json").write_text(json.dumps(result, indent=1))
    except LinkError as err:
        (out / "result.json").write_text(json.dumps({"error": str(err)}))
        status = 1
    finally:
        for v in vehicles:
            if v.link is not None:
                v.link.close()
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        for v in vehicles:
            logs = v.folder / "logs"
            for f in sorted(logs.glob("*.BIN")) if logs.is_dir() else []:
                shutil.copy2(f, v.folder / f"{v.name}-{f.name}")
    return status


if __name__ == "__main__":
    sys.exit(run(Path(sys.argv[1])))
