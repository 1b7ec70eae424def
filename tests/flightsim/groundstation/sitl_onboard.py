"""Fly a plan folder's on-board scripts in ArduPlane SITL with the ground silent after the start.

    unshare -n sh -c 'ip link set lo up; python -m tests.flightsim.groundstation.sitl_onboard JOB.json'

Run inside a loopback-only network namespace (SITL binds all interfaces). Per UAV: an `arduplane`
in its own folder with `scripts/<UAV>.lua`, ArduPilot's defaults for plane-jet, the UAV's `.parm`
(with the scripting lines of `cmpio mission --onboard`) and the SITL-only overrides of
flightsim/ardupilot/engine.py (telemetry rates, no terrain, no autoland, SIM_ARSPD_RATIO, the wind).
The ground: wait for GPS, upload and read back the mission, AUTO, set the start (CMT_WEEK/CMT_TOW
from `onboard.start_params`) and read it back, arm. From then on it only listens: every write on the
links is refused (`_silence`), so the release and the keeping are the scripts' alone. Arrival: the
first sample within the target's acceptance radius after the script's release, on the vehicle's
UTC (SYSTEM_TIME), as route time (t = 0 at the start). Writes `result.json` into the job folder.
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

from flightsim.groundstation import onboard
from flightsim.groundstation.link import LinkError, LinkHub
from mission.items import MissionItem
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import Origin

BASE_PORT = 5760


class VehicleLink:
    """This launcher's link to one SITL vehicle: the ground station's link (flightsim.groundstation.link)
    on its TCP port, one hub per vehicle and no GCS heartbeats (after the start the ground is silent)."""

    def __init__(self, name: str, port: int, sysid: int, tlog_path: str | None) -> None:
        self.hub = LinkHub(heartbeats=False)
        self.v = self.hub.attach(name, f"tcp:127.0.0.1:{port}", sysid, None if tlog_path is None else Path(tlog_path))
        self.name, self.m = name, self.v.m
        self.v.identify(60.0)

    def recv(self, types, timeout_s: float):
        return self.v.recv(types, timeout_s)

    def poll(self):
        return self.v.poll()

    def wait_gps_fix(self, timeout_s: float = 120.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.v.recv(["GPS_RAW_INT"], 1.0)
            if msg is not None and msg.fix_type >= 3:
                return
        raise LinkError(f"{self.name}: no 3D GPS fix within {timeout_s:g} s")

    def upload(self, items) -> None:
        self.v.upload(items)

    def download(self) -> list:
        return self.v.download()

    def set_auto(self) -> None:
        self.v.set_mode("AUTO")

    def arm(self) -> None:
        if self.v.arm(120.0) != 0:
            raise LinkError(f"{self.name}: the vehicle did not arm")

    def set_param(self, name: str, value: float) -> None:
        self.v.send_param(name, value)


def _nice() -> None:
    os.nice(5)


def _launch(job: dict, u: dict, folder: Path) -> subprocess.Popen:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scripts").mkdir(exist_ok=True)
    shutil.copy(u["lua"], folder / "scripts" / Path(u["lua"]).name)
    over = folder / "sitl-overrides.parm"
    over.write_text("".join(f"{k} {v}\n" for k, v in job["sitl_params"].items()))
    lat, lon, alt, hdg = u["home"]
    cmd = [
        job["binary"], "-w", "--model", "plane-jet", "--speedup", str(job["speedup"]),
        "-I", str(u["instance"]), "--sysid", str(u["sysid"]),
        "--home", f"{lat:.8f},{lon:.8f},{alt:.3f},{hdg:.1f}",
        "--defaults", ",".join([*job["defaults"], u["parm"], str(over)]),
        "--start-time", str(job["start_time_unix"]),
    ]  # fmt: skip
    out = open(folder / "sitl.out", "wb")  # noqa: SIM115 (the child's, for its lifetime)
    return subprocess.Popen(cmd, cwd=folder, stdout=out, stderr=subprocess.STDOUT, preexec_fn=_nice)


def _silence(link: VehicleLink) -> list[int]:
    """From now on a write on this link raises (and is counted): the test's proof of a silent ground."""
    refused: list[int] = []

    def write(buf):
        refused.append(len(buf))
        raise RuntimeError(f"{link.name}: the ground sent {len(buf)} bytes after the start was set")

    link.m.write = write
    return refused


def _wait_text(link: VehicleLink, needle: str, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = link.recv(["STATUSTEXT"], 1.0)
        if msg is not None and needle in msg.text:
            return
    raise RuntimeError(f"{link.name}: no STATUSTEXT {needle!r} within {timeout_s:g} s")


def _set_checked(link: VehicleLink, name: str, value: float) -> None:
    for _ in range(20):
        link.set_param(name, value)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            msg = link.recv(["PARAM_VALUE"], 0.5)
            if msg is not None and msg.param_id == name and float(np.float32(value)) == msg.param_value:
                return
    raise RuntimeError(f"{link.name}: {name} = {value} not confirmed")


def make_job(
    plan_dir: Path, binary: Path, work: Path, speedup: int = 8, lead_s: float = 600.0, wind: dict | None = None
) -> Path:
    """Write `work/job.json` for `run`: the SITL overrides of the SITL engine (its wind = the forecast,
    or `wind`, e.g. {"SIM_WIND_SPD": 2, "SIM_WIND_DIR": 20}, for a forecast error)."""
    import dataclasses

    from flightsim.ardupilot import engine as e
    from flightsim.groundstation.fleet_plan import load_fleet_plan

    fleet = load_fleet_plan(plan_dir)
    scenario, uavs = fleet.scenario, list(fleet.uavs)
    o = scenario.origin
    job_uavs = []
    for i, u in enumerate(uavs):
        home = u.mission.items[0]
        target = u.target_xy_m
        job_uavs.append(
            {
                "name": u.name,
                "instance": i,
                "sysid": i + 1,
                "home": [home.lat_deg, home.lon_deg, u.mission.home_alt_amsl_m, u.runway_heading_deg],
                "parm": str((plan_dir / f"{u.name}.parm").resolve()),
                "lua": str((plan_dir / f"{u.name}.lua").resolve()),
                "items": [list(dataclasses.astuple(it)) for it in u.mission.items],
                "target_xy_m": [float(target[0]), float(target[1])],
                "target_radius_m": u.schedule["target_acceptance_radius_m"],
                "arrival_s": float(u.schedule["arrival_time_s"]),
                "hold_seq": int(u.schedule["start"]["hold_seq"]),
            }
        )
    sitl = {**e.SITL_PARAMS, **e._sitl_wind(scenario, uavs), "TERRAIN_ENABLE": 0, **(wind or {})}
    job = {
        "binary": str(binary),
        "defaults": [str(p) for p in e.default_params(binary)],
        "speedup": speedup,
        "start_time_unix": e.SITL_START_TIME_UNIX,
        "origin": {"lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "base_altitude_msl_m": o.base_altitude_msl_m},
        "sitl_params": sitl,
        "lead_s": lead_s,
        "gate_run_in_s": float(uavs[0].schedule["start"]["run_in_s"]),
        "max_wall_s": 2400.0,
        "uavs": job_uavs,
    }
    work.mkdir(parents=True, exist_ok=True)
    path = work / "job.json"
    path.write_text(json.dumps(job, indent=1))
    return path


def run(job_path: Path) -> int:
    job = json.loads(job_path.read_text())
    out = job_path.parent
    origin = Origin(**job["origin"])
    procs, links = [], []
    res: dict = {"uavs": {}}
    try:
        for u in job["uavs"]:
            procs.append(_launch(job, u, out / u["name"]))
        for u in job["uavs"]:
            tlog = str(out / f"{u['name']}.tlog")
            links.append(VehicleLink(u["name"], BASE_PORT + 10 * u["instance"], u["sysid"], tlog))
        for u, link in zip(job["uavs"], links, strict=True):
            _wait_text(link, "on-board timing loaded", 60.0)
            link.wait_gps_fix()
            link.upload([MissionItem(*it) for it in u["items"]])
            if len(link.download()) != len(u["items"]):
                raise RuntimeError(f"{u['name']}: the mission read back differs")
            link.set_auto()
        # the start: the vehicles' common UTC now + the lead (SITL boots every vehicle at one UTC)
        msg = links[0].recv(["SYSTEM_TIME"], 10.0)
        utc_now = msg.time_unix_usec / 1e6
        params = onboard.start_params(utc_now + job["lead_s"])
        t0_utc = onboard.start_utc_s(params)
        for link in links:
            for k, v in params.items():
                _set_checked(link, k, v)
        for link in links:
            link.arm()
        refused = [_silence(link) for link in links]
        res.update({"t0_utc_s": t0_utc, "start_params": params, "silent_from_utc_s": utc_now})
        state = {
            u["name"]: {"sys": None, "arrived_s": None, "released": False, "texts": [], "named": {}}
            for u in job["uavs"]
        }
        deadline = time.monotonic() + job["max_wall_s"]
        horizon = t0_utc + max(u["arrival_s"] for u in job["uavs"]) + 60.0
        done = False
        while not done and time.monotonic() < deadline:
            busy = False
            for u, link in zip(job["uavs"], links, strict=True):
                s = state[u["name"]]
                while (m := link.poll()) is not None:
                    busy = True
                    typ = m.get_type()
                    if typ == "SYSTEM_TIME" and m.time_unix_usec > 0:
                        s["sys"] = (m.time_boot_ms, m.time_unix_usec / 1e6)
                    elif typ == "STATUSTEXT" and m.text.startswith("CMT"):
                        s["texts"].append(m.text)
                        if "released" in m.text:
                            s["released"] = True
                    elif typ == "NAMED_VALUE_FLOAT" and m.name.startswith("CMT"):
                        s["named"][m.name] = m.value
                    elif typ == "GLOBAL_POSITION_INT" and s["sys"] is not None and s["released"]:
                        utc = s["sys"][1] + (m.time_boot_ms - s["sys"][0]) / 1000.0
                        s["utc"] = utc
                        x, y, _ = geodetic_to_local(origin, np.array([[m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0]]))[0]
                        tx, ty = u["target_xy_m"]
                        if s["arrived_s"] is None and math.hypot(x - tx, y - ty) <= u["target_radius_m"]:
                            s["arrived_s"] = utc - t0_utc
            if all(st.get("utc", 0) > horizon or st["arrived_s"] is not None for st in state.values()):
                done = all(st["arrived_s"] is not None for st in state.values()) or all(
                    st.get("utc", 0) > horizon for st in state.values()
                )
            for p in procs:
                if p.poll() is not None:
                    done = True
            if not busy:
                time.sleep(0.002)
        for u in job["uavs"]:
            s = state[u["name"]]
            res["uavs"][u["name"]] = {
                "planned_s": u["arrival_s"],
                "arrived_s": s["arrived_s"],
                "error_s": None if s["arrived_s"] is None else s["arrived_s"] - u["arrival_s"],
                "texts": s["texts"],
            }
        res["refused_writes"] = sum(len(r) for r in refused)
        (out / "result.json").write_text(json.dumps(res, indent=1))
        return 0
    except Exception as err:  # one line into the result for the test
        res["error"] = f"{type(err).__name__}: {err}"
        (out / "result.json").write_text(json.dumps(res, indent=1))
        return 1
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def separation(run_dir: Path) -> dict:
    """Per pair of UAVs, from their tlogs on the vehicles' UTC as route time (0.5 s grid): the closest
    approach on the route before 80 % of the latest arrival T ("early_m") and after it ("late_m",
    the end loiters included), and before t0 ("before_t0_m": takeoffs and holds)."""
    import itertools

    from pymavlink import mavutil

    job = json.loads((run_dir / "job.json").read_text())
    t0 = json.loads((run_dir / "result.json").read_text())["t0_utc_s"]
    origin = Origin(**job["origin"])
    tracks = {}
    for u in job["uavs"]:
        m = mavutil.mavlink_connection(str(run_dir / f"{u['name']}.tlog"))
        sys_t, rows = None, []
        while (x := m.recv_match(type=["SYSTEM_TIME", "GLOBAL_POSITION_INT"])) is not None:
            if x.get_type() == "SYSTEM_TIME":
                if x.time_unix_usec > 0:
                    sys_t = (x.time_boot_ms, x.time_unix_usec / 1e6)
            elif sys_t is not None:
                utc = sys_t[1] + (x.time_boot_ms - sys_t[0]) / 1000.0
                rows.append((utc - t0, x.lat / 1e7, x.lon / 1e7, x.alt / 1000.0))
        a = np.array(rows)
        tracks[u["name"]] = (a[:, 0], geodetic_to_local(origin, a[:, 1:4]))
    grid = np.arange(max(t[0] for t, _ in tracks.values()), min(t[-1] for t, _ in tracks.values()), 0.5)
    pos = {n: np.column_stack([np.interp(grid, t, p[:, i]) for i in range(3)]) for n, (t, p) in tracks.items()}
    switch = 0.8 * max(u["arrival_s"] for u in job["uavs"])
    out = {}
    for a, b in itertools.combinations(pos, 2):
        d = np.linalg.norm(pos[a] - pos[b], axis=1)
        out[f"{a}-{b}"] = {
            "early_m": float(d[(grid >= 0) & (grid < switch)].min()),
            "late_m": float(d[grid >= switch].min()),
            "before_t0_m": float(d[grid < 0].min()),
        }
    return out


def _try_arm(link: VehicleLink, sysid: int, timeout_s: float = 20.0) -> tuple[bool, list[str]]:
    """Ask to arm every 2 s until armed or `timeout_s`: (armed, the CMT pre-arm lines seen)."""
    end, texts = time.monotonic() + timeout_s, []
    while time.monotonic() < end:
        link.m.mav.command_long_send(sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # COMPONENT_ARM_DISARM
        t1 = time.monotonic() + 2.0
        while time.monotonic() < t1:
            m = link.recv(["COMMAND_ACK", "STATUSTEXT"], 0.5)
            if m is None:
                continue
            if m.get_type() == "STATUSTEXT" and m.text.startswith("PreArm: CMT"):
                texts.append(m.text)
            elif m.get_type() == "COMMAND_ACK" and m.command == 400 and m.result == 0:
                return True, texts
    return False, texts


def prearm(job_path: Path) -> int:
    """One vehicle (the job's first), mission uploaded, AUTO: arm without a start, with a start in
    the past, with a valid start. Writes `prearm.json` ([armed, pre-arm lines] per case)."""
    job = json.loads(job_path.read_text())
    u = job["uavs"][0]
    p = _launch(job, u, job_path.parent / u["name"])
    out: dict = {}
    try:
        link = VehicleLink(u["name"], BASE_PORT + 10 * u["instance"], u["sysid"], None)
        _wait_text(link, "on-board timing loaded", 60.0)
        link.wait_gps_fix()
        link.upload([MissionItem(*it) for it in u["items"]])
        link.set_auto()
        out["no_start"] = _try_arm(link, u["sysid"])
        utc = link.recv(["SYSTEM_TIME"], 10.0).time_unix_usec / 1e6
        for case, lead in (("past", -50.0), ("valid", 900.0)):
            for k, v in onboard.start_params(utc + lead).items():
                _set_checked(link, k, v)
            out[case] = _try_arm(link, u["sysid"])
    except Exception as err:  # one line into the result for the test
        out["error"] = f"{type(err).__name__}: {err}"
    finally:
        p.terminate()
        p.wait(timeout=10)
    (job_path.parent / "prearm.json").write_text(json.dumps(out, indent=1))
    return 0 if "error" not in out else 1


def gps_loss(job_path: Path, off_s: tuple[float, float] = (-60.0, 10.0)) -> int:
    """One vehicle (the job's first): armed with the start set, then the *simulator's* GPS is switched
    off from `off_s[0]` to `off_s[1]` route seconds around its gate time (SIM_GPS1_ENABLE: the test
    world, not the ground station talking to the autopilot). Expected: no release, the script says
    the GPS time was lost and the release missed, the vehicle still holds. Writes `gps_loss.json`."""
    job = json.loads(job_path.read_text())
    u = job["uavs"][0]
    p = _launch(job, u, job_path.parent / u["name"])
    out: dict = {"texts": [], "seq_end": None}
    try:
        link = VehicleLink(u["name"], BASE_PORT + 10 * u["instance"], u["sysid"], None)
        _wait_text(link, "on-board timing loaded", 60.0)
        link.wait_gps_fix()
        link.upload([MissionItem(*it) for it in u["items"]])
        link.set_auto()
        utc = link.recv(["SYSTEM_TIME"], 10.0).time_unix_usec / 1e6
        params = onboard.start_params(utc + job["lead_s"])
        t0 = onboard.start_utc_s(params)
        for k, v in params.items():
            _set_checked(link, k, v)
        link.arm()
        gate = -job["gate_run_in_s"]
        phase, sys_t, seq, off_at, on_at = 0, None, None, gate + off_s[0], gate + off_s[1]
        end = time.monotonic() + job["max_wall_s"]
        while time.monotonic() < end:
            m = link.recv(None, 1.0)
            if m is None:
                continue
            typ = m.get_type()
            if typ == "SYSTEM_TIME" and m.time_unix_usec > 0:
                sys_t = m.time_unix_usec / 1e6 - t0
            elif typ == "STATUSTEXT" and m.text.startswith("CMT"):
                out["texts"].append([sys_t, m.text])
            elif typ == "MISSION_CURRENT":
                seq = m.seq
            if sys_t is None:
                continue
            if phase == 0 and sys_t >= off_at:
                _set_checked(link, "SIM_GPS1_ENABLE", 0)
                out["gps_off_s"], phase = sys_t, 1
            elif phase == 1 and sys_t >= on_at:
                _set_checked(link, "SIM_GPS1_ENABLE", 1)
                out["gps_on_s"], phase = sys_t, 2
            elif phase == 2 and sys_t >= on_at + 120.0:
                break
        out["seq_end"], out["hold_seq"] = seq, u["hold_seq"]
    except Exception as err:  # one line into the result for the test
        out["error"] = f"{type(err).__name__}: {err}"
    finally:
        p.terminate()
        p.wait(timeout=10)
    (job_path.parent / "gps_loss.json").write_text(json.dumps(out, indent=1))
    return 0 if "error" not in out else 1


if __name__ == "__main__":
    modes = {"--prearm": prearm, "--gps-loss": gps_loss}
    sys.exit(modes.get(sys.argv[1], run)(Path(sys.argv[-1])))
