"""What the ground station needs of a plan folder, read once: per UAV its mission, schedule, `.parm`,
and the numbers the release and the keeper run on (local frame, EAS/TAS at the hold, speed limits).

    fleet = load_fleet_plan(Path("runs/plateau"))
    fleet.uavs[0].hold, fleet.uavs[0].release_seq, fleet.uavs[0].keeper_waypoints_xy_m

Both `cmpio execute` (real vehicles, any link) and `cmpio fly --engine ardupilot` (SITL) fly from this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightsim.errors import FlightError
from flightsim.flight_inputs import load_flight_scenario, read_uav_mission
from flightsim.groundstation.release import HoldGeometry
from flightsim.keeper_setup import reached_before_m
from mission.items import FRAME_GLOBAL_RELATIVE_ALT, NAV_WAYPOINT, Mission, MissionError
from mission.parm import parse_parm
from mission.reader import plan_digest, read_schedule
from planner.files.folder import PlanFolder
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import Scenario


@dataclass(frozen=True)
class UavPlan:
    """One UAV's part of the operation (local frame: x east, y north, metres)."""

    name: str
    index: int
    sysid: int  # SYSID_THISMAV of the .parm (else index + 1)
    mission: Mission
    schedule: dict
    parm_path: Path
    parm: dict[str, float]
    hold: HoldGeometry
    hold_seq: int
    release_seq: int
    route_start_seq: int
    nominal_tas_mps: float  # the first leg's airspeed, flown at release
    min_tas_mps: float  # the phase lock's speed band on the hold (TAS)
    max_tas_mps: float
    eas2tas_hold: float
    run_in_s: float
    target_xy_m: tuple[float, float]
    target_radius_m: float
    arrival_s: float  # the schedule's arrival (route clock: 0 = common route start)
    keeper_seqs: tuple[int, ...]
    keeper_waypoints_xy_m: np.ndarray  # (n, 2)
    keeper_eta_s: np.ndarray  # (n,)
    keeper_reached_before_m: np.ndarray  # (n,)
    keeper_leg_eas_mps: np.ndarray  # (n - 1,)
    eas_range_mps: tuple[float, float]  # AIRSPEED_MIN, AIRSPEED_MAX of the .parm
    runway_heading_deg: float  # a simulated launch points at the UAV's own hold

    @property
    def lap_s(self) -> float:
        return 2.0 * math.pi * self.hold.radius_m / self.nominal_tas_mps

    def hold_eas_limits_mps(self) -> tuple[float, float]:
        """The phase lock's EAS band, to whole centimetres inside the TAS band."""
        lo, hi = (v / self.eas2tas_hold for v in (self.min_tas_mps, self.max_tas_mps))
        return math.ceil(lo * 100) / 100, math.floor(hi * 100) / 100


@dataclass(frozen=True)
class FleetPlan:
    plan_dir: Path
    scenario: Scenario
    uavs: tuple[UavPlan, ...]
    plan_sha256: str

    @property
    def planned_arrival_s(self) -> float:
        return max(u.arrival_s for u in self.uavs)

    def separation_limit_m(self, route_t_s: float) -> float:
        """eq 33's limit at route time t: D before the phase switch, d after."""
        c = self.scenario.cooperation
        switch = c.early_phase_fraction * self.planned_arrival_s
        return c.early_separation_m if route_t_s < switch else c.late_separation_m


def load_fleet_plan(plan_dir: Path | PlanFolder) -> FleetPlan:
    where = (plan_dir.path if isinstance(plan_dir, PlanFolder) else Path(plan_dir)).resolve()
    folder = plan_dir if isinstance(plan_dir, PlanFolder) and plan_dir.path == where else PlanFolder(where, FlightError)
    plan_dir = folder.path
    scenario = load_flight_scenario(folder)
    digest = ""
    uavs = []
    for i, uav in enumerate(scenario.uavs):
        name = uav.name
        mission = read_uav_mission(folder, name, scenario)
        for need in (f"{name}.schedule.json", f"{name}.parm"):
            if not folder.has(need):
                raise FlightError(f"{plan_dir / need}: missing; run `cmpio mission {plan_dir}` to write it")
        try:
            digest = digest or plan_digest(folder)
            schedule = read_schedule(folder.file(f"{name}.schedule.json"), digest, folder)
            parm_path = folder.file(f"{name}.parm")
            parm = parse_parm(folder.read(parm_path.name, "parameter", "parameters", MissionError), str(parm_path))
        except MissionError as err:
            raise FlightError(str(err)) from None
        if not isinstance(schedule.get("start"), dict):
            raise FlightError(
                f"{plan_dir / (name + '.schedule.json')}: start: missing; the mission has no "
                f"hold to start from (run `cmpio mission {plan_dir}` again)"
            )
        uavs.append(_uav_plan(scenario, i, name, mission, schedule, parm_path, parm))
    sysids = [u.sysid for u in uavs]
    if len(set(sysids)) != len(sysids):
        raise FlightError(f"{plan_dir}: the .parm files give two UAVs the same SYSID_THISMAV ({sysids})")
    return FleetPlan(plan_dir, scenario, tuple(uavs), digest)


def item_local(scenario: Scenario, mission: Mission, seq: int) -> np.ndarray:
    """Local [x, y, z] of mission item `seq` (its lat/lon; z from its altitude frame)."""
    it = mission.items[seq]
    alt = it.alt_m + mission.home_alt_amsl_m if it.frame == FRAME_GLOBAL_RELATIVE_ALT else it.alt_m
    return geodetic_to_local(scenario.origin, np.array([[it.lat_deg, it.lon_deg, alt]]))[0]


def last_leg(scenario: Scenario, mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Local positions of the waypoint before the target and of the target (the last two NAV_WAYPOINTs)."""
    seqs = [it.seq for it in mission.items[1:] if it.command == NAV_WAYPOINT]
    return item_local(scenario, mission, seqs[-2]), item_local(scenario, mission, seqs[-1])


def _uav_plan(
    scenario: Scenario, i: int, name: str, mission: Mission, sch: dict, parm_path: Path, parm: dict
) -> UavPlan:
    st = sch["start"]
    o = scenario.origin
    dt_off = scenario.atmosphere.temperature_offset_k if hasattr(scenario, "atmosphere") else 0.0
    k = eas2tas(o.base_altitude_msl_m + st["hold_centre_m"][2], dt_off)
    nominal = float(sch["legs"][0]["speed_tas_mps"])
    hold_radius = float(st["hold_radius_m"])
    # ArduPlane's stall prevention (on by default) raises AIRSPEED_MIN by the turn's load factor
    # 1/cos(bank) (AP_TECS `_update_speed`); measured: 40 m/s TAS commanded on a 25-degree hold,
    # 43-45 m/s flown. The phase lock's floor is what the autopilot will fly.
    bank = math.atan(nominal**2 / (9.80665 * hold_radius))
    floor = parm.get("AIRSPEED_MIN", 0.0) * k / math.cos(bank)
    min_tas = max(float(st["hold_speed_range_eas_mps"][0]) * k, floor + 0.5)
    seqs = tuple(int(w["seq"]) for w in sch["waypoints"])
    hold = HoldGeometry(
        tuple(st["hold_centre_m"][:2]),
        hold_radius,
        1 if st["hold_direction"] == "cw" else -1,
        tuple(st["gate_m"][:2]),
        tuple(st.get("hold_wind_mps", (0.0, 0.0))),
    )
    target = last_leg(scenario, mission)[1]
    return UavPlan(
        name=name,
        index=i,
        sysid=int(parm.get("SYSID_THISMAV", i + 1)),
        mission=mission,
        schedule=sch,
        parm_path=parm_path,
        parm=parm,
        hold=hold,
        hold_seq=int(st["hold_seq"]),
        release_seq=int(st["release_seq"]),
        route_start_seq=int(st["route_start_seq"]),
        nominal_tas_mps=nominal,
        min_tas_mps=min_tas,
        max_tas_mps=float(st["hold_speed_range_eas_mps"][1]) * k,
        eas2tas_hold=k,
        run_in_s=float(st["run_in_s"]),
        target_xy_m=(float(target[0]), float(target[1])),
        target_radius_m=float(sch["target_acceptance_radius_m"]),
        arrival_s=float(sch["arrival_time_s"]),
        keeper_seqs=seqs,
        keeper_waypoints_xy_m=np.array([item_local(scenario, mission, s)[:2] for s in seqs]),
        keeper_eta_s=np.array([float(w["eta_s"]) for w in sch["waypoints"]]),
        keeper_reached_before_m=np.array(reached_before_m(sch)),
        keeper_leg_eas_mps=np.array([float(leg["speed_eas_mps"]) for leg in sch["legs"]]),
        eas_range_mps=(parm.get("AIRSPEED_MIN", 0.0), parm.get("AIRSPEED_MAX", 1e3)),
        runway_heading_deg=_runway_heading_deg(scenario, mission, st),
    )


def _runway_heading_deg(scenario: Scenario, mission: Mission, st: dict) -> float:
    """The simulated runway points from the launch site (home, under S) towards the UAV's own hold
    centre, so the climb-out heads straight for its own hold; a real launch may point anywhere (the hold
    absorbs it). Along the first leg instead, climb-outs crossed a neighbour's hold (446 m at
    crossing_6uav)."""
    hx, hy = st["hold_centre_m"][:2]
    sx, sy = item_local(scenario, mission, st["route_start_seq"])[:2]
    if math.hypot(hx - sx, hy - sy) < 1.0:
        gx, gy = st["gate_m"][:2]
        return math.degrees(math.atan2(sx - gx, sy - gy)) % 360.0
    return math.degrees(math.atan2(hx - sx, hy - sy)) % 360.0
