"""Pre-flight, per vehicle, then a go/no-go table for the fleet.

For each vehicle, over its link: its heartbeat (fixed-wing ArduPilot, the sysid of its `.parm`); the
telemetry the ground station needs, asked for at its rates; every parameter of `<UAV>.parm` set and
read back (or only read and compared, `check_only`); the mission uploaded and read back item by item
(it must be the file's items, to the precision of the wire format); home and the EKF origin present;
a 3D GPS fix; GPS UTC (SYSTEM_TIME) present. Then, for the fleet, every vehicle's UTC within
`max_clock_skew_s` of the others' at one instant. Nothing is armed here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from flightsim.groundstation.clock import VehicleClock, skews_s
from flightsim.groundstation.fleet_plan import FleetPlan, UavPlan
from flightsim.groundstation.link import MAV, LinkError, ParamCheck, VehicleLink, f32
from mission.items import (
    DO_CHANGE_SPEED,
    NAV_COMMANDS,
    NAV_LOITER_TIME,
    NAV_LOITER_TURNS,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    MissionItem,
)

# Telemetry the ground station runs on, and the rates it asks for (Hz). GLOBAL_POSITION_INT at 5 Hz:
# the release anticipates the gate by one update interval and the phase lock needs a few fixes a
# second; SYSTEM_TIME at 1 Hz puts every message on UTC (and lets a tlog alone be put on it).
STREAMS_HZ = {
    MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    MAV.MAVLINK_MSG_ID_ATTITUDE: 5.0,
    MAV.MAVLINK_MSG_ID_VFR_HUD: 5.0,
    MAV.MAVLINK_MSG_ID_MISSION_CURRENT: 2.0,
    MAV.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    MAV.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
}
FAILSAFE_PARAMS = ("FS_GCS_ENABL", "FS_LONG_ACTN", "FS_LONG_TIMEOUT", "FS_SHORT_ACTN", "FS_SHORT_TIMEOUT")
CHECKS = ("link", "params", "mission", "home", "ekf origin", "gps", "utc")


@dataclass
class VehicleCheck:
    name: str
    conn: str
    sysid: int
    results: dict[str, str] = field(default_factory=dict)  # check -> "ok" or the reason it is not
    failsafe: dict[str, float | None] = field(default_factory=dict)
    clock: VehicleClock = field(default_factory=VehicleClock)

    @property
    def checks(self) -> tuple[str, ...]:
        return CHECKS + (("script",) if "script" in self.results else ())

    @property
    def go(self) -> bool:
        return all(self.results.get(c) == "ok" for c in self.checks)

    def reasons(self) -> list[str]:
        return [f"{c}: {self.results.get(c, 'not checked')}" for c in self.checks if self.results.get(c) != "ok"]


# A renamed parameter: the .parm's name, then the names later firmware knows it by (ArduPilot 4.7
# renamed SYSID_THISMAV to MAV_SYSID).
PARAM_ALIASES = {"SYSID_THISMAV": ("MAV_SYSID",)}


def ardupilot_stored(it: MissionItem) -> tuple:
    """The item as ArduPlane stores it and sends it back (AP_Mission's mission-command storage):
    acceptance radius and pass-by distance of a waypoint in whole metres (one byte each), loiter radii
    in whole metres, turns and times as integers, the loiter direction as the sign, altitudes in whole
    centimetres, lat/lon in 1e-7 degree; params a command does not store read back as 0."""
    c, p1, p2, p3, p4 = it.command, it.param1, it.param2, it.param3, it.param4
    sign = -1.0 if p3 < 0 else 1.0
    if c == NAV_WAYPOINT:
        p = (0.0, float(min(int(p2), 255)), float(min(int(p3), 255)), 0.0)
    elif c == NAV_LOITER_UNLIM:
        p = (0.0, 0.0, sign * int(abs(p3)), 0.0)
    elif c == NAV_LOITER_TURNS:
        p = (float(int(p1) & 0xFF), 0.0, sign * (int(abs(p3)) & 0xFF), 1.0 if p4 > 0 else 0.0)
    elif c == NAV_LOITER_TIME:
        p = (float(int(p1)), 0.0, sign, 1.0 if p4 > 0 else 0.0)
    elif c == NAV_TAKEOFF:
        p = (float(int(p1)), 0.0, 0.0, 0.0)
    elif c == DO_CHANGE_SPEED:
        p = (float(int(p1)), f32(p2), f32(p3), 0.0)
    else:
        p = tuple(f32(v) for v in (p1, p2, p3, p4))
    if c not in NAV_COMMANDS:  # no location stored: frame and position read back as 0
        return (0, c, *p, 0, 0, 0)
    alt_cm = int(f32(it.alt_m) * 100.0)
    return (it.frame, c, *p, round(it.lat_deg * 1e7), round(it.lon_deg * 1e7), alt_cm)


def compare_mission(uav: UavPlan, back: list) -> str:
    """'ok', or the first difference between the file's items (as ArduPlane stores them,
    `ardupilot_stored`) and what the vehicle holds. Item 0 is home, which the vehicle replaces."""
    items = uav.mission.items
    if len(back) != len(items):
        return f"the vehicle holds {len(back)} items, the file has {len(items)}"
    for it, m in zip(items[1:], back[1:], strict=True):
        want = ardupilot_stored(it)
        got = (m.frame, m.command, *(f32(v) for v in (m.param1, m.param2, m.param3, m.param4)), m.x, m.y)
        got = (*got, round(f32(m.z) * 100.0))
        if want != got:
            return f"item {it.seq} reads back differently (file {want}, vehicle {got})"
    return "ok"


def check_vehicle(
    uav: UavPlan, link: VehicleLink, check_only: bool = False, identify_s: float = 30.0, onboard: bool = False
) -> VehicleCheck:
    vc = VehicleCheck(uav.name, link.conn, uav.sysid)
    link.observers.append(
        lambda msg, wall: (
            vc.clock.system_time(msg.time_unix_usec, msg.time_boot_ms, wall)
            if msg.get_type() == "SYSTEM_TIME"
            else None
        )
    )
    try:
        link.identify(identify_s)
        vc.results["link"] = "ok"
    except LinkError as err:
        vc.results["link"] = str(err)
        return vc  # nothing is sent to a vehicle that is not the one named
    for msg_id, hz in STREAMS_HZ.items():
        link.set_message_interval(msg_id, hz)
    bad = []
    for name, value in uav.parm.items():
        for known in (name, *PARAM_ALIASES.get(name, ())):
            read = link.get_param(known) if check_only else link.set_param(known, value)
            if read is not None:
                break
        if not ParamCheck(name, value, read).ok:
            bad.append(f"{name} {'not known to the vehicle' if read is None else f'= {read:g}, wanted {value:g}'}")
    vc.results["params"] = (
        "ok" if not bad else "; ".join(bad[:4]) + (f" and {len(bad) - 4} more" if len(bad) > 4 else "")
    )
    for name in FAILSAFE_PARAMS:
        vc.failsafe[name] = link.get_param(name)
    try:
        link.upload(list(uav.mission.items))
        vc.results["mission"] = compare_mission(uav, link.download())
    except LinkError as err:
        vc.results["mission"] = str(err)
    link.set_mode("AUTO")
    vc.results["home"] = _wait_for(link, "HOME_POSITION", MAV.MAVLINK_MSG_ID_HOME_POSITION)
    vc.results["ekf origin"] = _wait_for(link, "GPS_GLOBAL_ORIGIN", MAV.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    vc.results["gps"] = _gps_fix(link)
    end = time.monotonic() + 10.0
    while not vc.clock.valid and time.monotonic() < end:
        link.hub.wait(0.2)
    vc.results["utc"] = "ok" if vc.clock.valid else "no GPS UTC in SYSTEM_TIME within 10 s"
    if onboard:
        vc.results["script"] = _script_running(link)
    return vc


def _script_running(link: VehicleLink, timeout_s: float = 15.0) -> str:
    """The on-board timing script reports its phase (NAMED_VALUE_FLOAT CMT_PH) once a second."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = link.recv(["NAMED_VALUE_FLOAT"], 1.0)
        if msg is not None and msg.name == "CMT_PH":
            return "ok"
    return (
        f"no CMT_PH from the on-board script within {timeout_s:g} s (SCR_ENABLE 1 and {link.name}.lua in the "
        "SD card's APM/scripts/, then a reboot)"
    )


def _wait_for(link: VehicleLink, typ: str, msg_id: int, timeout_s: float = 60.0) -> str:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        link.request_message(msg_id)
        if link.recv([typ], 2.0) is not None:
            return "ok"
    return f"no {typ} within {timeout_s:g} s"


def _gps_fix(link: VehicleLink, timeout_s: float = 120.0) -> str:
    end = time.monotonic() + timeout_s
    best = None
    while time.monotonic() < end:
        msg = link.recv(["GPS_RAW_INT"], 2.0)
        if msg is not None:
            best = max(best or 0, msg.fix_type)
            if msg.fix_type >= 3:
                return "ok"
    return f"no 3D GPS fix within {timeout_s:g} s (best fix type {best})"


def check_fleet(
    fleet: FleetPlan,
    links: dict[str, VehicleLink],
    check_only: bool = False,
    max_clock_skew_s: float = 1.0,
    progress=None,
    identify_s: float = 30.0,
    onboard: bool = False,
) -> list[VehicleCheck]:
    """Every vehicle's checks, then the fleet's UTC agreement (into each vehicle's `utc` result)."""
    checks = []
    for u in fleet.uavs:
        if progress is not None:
            progress(f"pre-flight {u.name} on {links[u.name].conn} (sysid {u.sysid})")
        checks.append(check_vehicle(u, links[u.name], check_only, identify_s, onboard))
    links[fleet.uavs[0].name].hub.wait(1.5)  # a couple more SYSTEM_TIMEs for each clock's rate
    skews = skews_s({c.name: c.clock for c in checks})
    for c in checks:
        s = skews[c.name]
        if c.results.get("utc") == "ok" and math.isfinite(s) and abs(s) > max_clock_skew_s:
            c.results["utc"] = f"UTC {s:+.2f} s off the fleet's (limit ±{max_clock_skew_s:g} s)"
    return checks


def go_table(checks: list[VehicleCheck]) -> str:
    columns = checks[0].checks if checks else CHECKS
    head = f"{'UAV':<8} {'sysid':>5}  " + "  ".join(f"{c:<10}" for c in columns) + "  verdict"
    rows = [head]
    for vc in checks:
        cells = "  ".join(f"{('ok' if vc.results.get(c) == 'ok' else 'NO'):<10}" for c in columns)
        rows.append(f"{vc.name:<8} {vc.sysid:>5}  {cells}  {'GO' if vc.go else 'NO-GO'}")
    for vc in checks:
        rows.extend(f"  {vc.name}: {r}" for r in vc.reasons())
    go = all(vc.go for vc in checks)
    rows.append(f"fleet: {'GO' if go else 'NO-GO'} ({sum(vc.go for vc in checks)}/{len(checks)} vehicles go)")
    return "\n".join(rows)
