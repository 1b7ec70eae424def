"""A test double of an ArduPlane vehicle for the ground station's fast tests: real MAVLink over a real
socket, a kinematic aircraft on its own simulated clock (`rate` x the wall clock).

It speaks what `cmpio execute` uses: HEARTBEAT (fixed wing, ArduPilot, AUTO = custom mode 10),
SYSTEM_TIME (a GPS UTC), GLOBAL_POSITION_INT / ATTITUDE / VFR_HUD / GPS_RAW_INT / MISSION_CURRENT,
the mission upload and download protocols (items stored the way ArduPlane's AP_Mission stores them:
whole-metre radii, centimetre altitudes, no frame or position for DO items), PARAM_SET /
PARAM_REQUEST_READ, COMMAND_LONG (arm, DO_CHANGE_SPEED, REQUEST_MESSAGE, SET_MESSAGE_INTERVAL),
SET_MODE and MISSION_SET_CURRENT. It flies: a climb-out along the runway heading to the takeoff
altitude, a loiter captured by a vector field onto its circle (radius scaled by (EAS/TAS)^2 as
ArduPlane does with NAVL1_LIM_BANK 0), straight legs to waypoints completed inside their acceptance
radius, the airspeed (EAS) of the last speed command, TAS = EAS x eas2tas at its altitude.

It is not ArduPlane (no energy or roll dynamics): the slow tests fly SITL for that. Faults for the
tests: `go_quiet(s)` (sends and hears nothing for s wall seconds), `mutate_seq` (stores one item with a
changed param2), `reboot()` (on the ground), `kill()` (stops answering at all).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
from pymavlink import mavutil

from planner.world.atmosphere import eas2tas
from planner.world.geodesy import geodetic_to_local, local_to_geodetic
from planner.world.scenario import Origin

MAV = mavutil.mavlink
STEP_S = 0.05
AUTO, LOITER = 10, 12
DO_CHANGE_SPEED, NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_TAKEOFF = 178, 16, 17, 22


class FakePlane(threading.Thread):
    def __init__(
        self,
        conn: str,
        sysid: int,
        origin: Origin,
        home_lla: tuple[float, float, float],
        runway_deg: float,
        params: dict[str, float],
        rate: float = 40.0,
        start_unix_s: float = 1_767_225_600.0,
        mutate_seq: int | None = None,
        vehicle_type: int = MAV.MAV_TYPE_FIXED_WING,
    ) -> None:
        super().__init__(daemon=True)
        self.conn_str = conn
        self.sysid = sysid
        self.origin = origin
        self.home = home_lla
        self.rate = rate
        self.unix0 = start_unix_s
        self.mutate_seq = mutate_seq
        self.quiet_until = -math.inf
        self.vehicle_type = vehicle_type
        fs = {"FS_GCS_ENABL": 0.0, "FS_LONG_ACTN": 0.0, "FS_LONG_TIMEOUT": 5.0, "FS_SHORT_ACTN": 0.0}
        self.params = {"MAV_SYSID": float(sysid), **fs, "FS_SHORT_TIMEOUT": 1.5, **params}
        self.params.pop("SYSID_THISMAV", None)  # the 4.7 name, as the SITL binary has it
        self.items: list[tuple] = []  # stored MISSION_ITEM_INT fields
        self._upload: list | None = None
        self.t = 0.0  # simulated seconds since boot
        self.x, self.y = (float(v) for v in geodetic_to_local(origin, np.array([home_lla]))[0][:2])
        self.z = home_lla[2]
        self.course = math.radians(runway_deg)
        self.eas = 0.0
        self.armed = False
        self.mode = 0  # MANUAL
        self.seq = 0
        self.released_from_hold = False
        self._halt = threading.Event()
        self._dead = False
        self.received_types: list[str] = []

    # ------------------------------------------------------------ control

    def go_quiet(self, wall_s: float) -> None:
        """Send nothing and hear nothing for `wall_s` seconds of wall time (a link that drops)."""
        self.quiet_until = time.monotonic() + wall_s

    def reboot(self) -> None:
        """A reboot on the ground: the boot clock starts at 0 again (its GPS UTC goes on), the mode is
        the boot mode; the parameters and the mission are kept, as ArduPilot keeps them."""
        self.unix0 = self.utc_s()
        self.t = self._next_pos = self._next_slow = 0.0
        self.mode = 0
        self.armed = False
        self.seq = 0

    def kill(self) -> None:
        self._dead = True

    def halt(self) -> None:
        self._halt.set()

    def utc_s(self) -> float:
        return self.unix0 + self.t

    # ------------------------------------------------------------ the loop

    def run(self) -> None:
        self.m = mavutil.mavlink_connection(self.conn_str, source_system=self.sysid, source_component=1)
        last_wall = time.monotonic()
        next_hb = 0.0
        self._next_pos = self._next_slow = 0.0
        while not self._halt.is_set():
            now = time.monotonic()
            dt = min(now - last_wall, 0.02) * self.rate  # a starved thread slows its clock, never skips
            last_wall = now
            if self._dead:
                time.sleep(0.01)
                continue
            quiet = now < self.quiet_until
            while True:
                try:
                    msg = self.m.recv_msg()
                except (OSError, ConnectionError):
                    msg = None
                if msg is None:
                    break
                if not quiet and msg.get_type() != "BAD_DATA":
                    self._handle(msg)
            n = max(1, round(dt / STEP_S))
            for _ in range(n):
                self._fly(dt / n)
                if not quiet and self.t >= self._next_pos:  # every fix at 10 Hz of its clock, as ArduPlane does
                    self._next_pos = self.t + 0.1
                    self._send_fast()
            if not quiet:
                if self.t >= self._next_slow:
                    self._next_slow = self.t + 1.0
                    self._send_slow()
                if now >= next_hb:
                    next_hb = now + 0.25
                    self._send(
                        self.m.mav.heartbeat_encode(
                            self.vehicle_type,
                            MAV.MAV_AUTOPILOT_ARDUPILOTMEGA,
                            MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0),
                            self.mode,
                            MAV.MAV_STATE_ACTIVE if self.armed else MAV.MAV_STATE_STANDBY,
                        )
                    )
            time.sleep(0.002)
        with contextlib.suppress(OSError):
            self.m.close()

    def _send(self, msg) -> None:
        if time.monotonic() < self.quiet_until:
            return
        with contextlib.suppress(OSError):
            self.m.mav.send(msg)

    def _boot_ms(self) -> int:
        return int(self.t * 1000)

    def _send_fast(self) -> None:
        lat, lon, _ = local_to_geodetic(self.origin, np.array([[self.x, self.y, self.z]]))[0]
        tas = self._tas()
        ve, vn = tas * math.sin(self.course), tas * math.cos(self.course)
        self._send(
            self.m.mav.global_position_int_encode(
                self._boot_ms(),
                round(lat * 1e7),
                round(lon * 1e7),
                round(self.z * 1000),
                round((self.z - self.home[2]) * 1000),
                round(vn * 100),
                round(ve * 100),
                0,
                round(math.degrees(self.course) % 360 * 100),
            )
        )
        self._send(self.m.mav.attitude_encode(self._boot_ms(), 0.0, 0.0, self.course, 0.0, 0.0, 0.0))
        self._send(self.m.mav.vfr_hud_encode(self.eas, tas, round(math.degrees(self.course)) % 360, 50, self.z, 0.0))

    def _send_slow(self) -> None:
        self._send(self.m.mav.system_time_encode(int(self.utc_s() * 1e6), self._boot_ms()))
        self._send(self.m.mav.mission_current_encode(self.seq))
        lat, lon, _ = local_to_geodetic(self.origin, np.array([[self.x, self.y, self.z]]))[0]
        self._send(
            self.m.mav.gps_raw_int_encode(
                int(self.t * 1e6), 3, round(lat * 1e7), round(lon * 1e7), round(self.z * 1000), 100, 100, 0, 0, 12
            )
        )

    # ------------------------------------------------------------ MAVLink

    def _handle(self, msg) -> None:
        typ = msg.get_type()
        self.received_types.append(typ)
        if getattr(msg, "target_system", self.sysid) not in (self.sysid, 0):
            return
        if typ == "MISSION_COUNT":
            self._upload = [None] * msg.count
            self._request(0)
        elif typ == "MISSION_ITEM_INT" and self._upload is not None:
            if 0 <= msg.seq < len(self._upload) and self._upload[msg.seq] is None:
                self._upload[msg.seq] = self._store(msg)
            missing = [i for i, it in enumerate(self._upload) if it is None]
            if missing:
                self._request(missing[0])
            else:
                self.items, self._upload = self._upload, None
                self._send(self.m.mav.mission_ack_encode(255, 190, MAV.MAV_MISSION_ACCEPTED, 0))
        elif typ == "MISSION_REQUEST_LIST":
            self._send(self.m.mav.mission_count_encode(255, 190, len(self.items), 0))
        elif typ == "MISSION_REQUEST_INT" and 0 <= msg.seq < len(self.items):
            f, c, p1, p2, p3, p4, x, y, z = self.items[msg.seq]
            self._send(self.m.mav.mission_item_int_encode(255, 190, msg.seq, f, c, 0, 1, p1, p2, p3, p4, x, y, z, 0))
        elif typ == "PARAM_SET":
            name = msg.param_id
            if name in self.params:
                self.params[name] = float(msg.param_value)
                self._param(name)
        elif typ == "PARAM_REQUEST_READ":
            if msg.param_id in self.params:
                self._param(msg.param_id)
        elif typ == "SET_MODE":
            self.mode = msg.custom_mode
        elif typ == "MISSION_SET_CURRENT":
            self._jump(msg.seq)
        elif typ == "COMMAND_LONG":
            self._command(msg)

    def _request(self, seq: int) -> None:
        self._send(self.m.mav.mission_request_int_encode(255, 190, seq, 0))

    def _store(self, m) -> tuple:
        """As AP_Mission stores and returns the items cmpio writes."""
        c, p1, p2, p3, p4 = m.command, m.param1, m.param2, m.param3, m.param4
        if c == NAV_WAYPOINT:
            p = (0.0, float(min(int(p2), 255)), float(min(int(p3), 255)), 0.0)
        elif c == NAV_LOITER_UNLIM:
            p = (0.0, 0.0, math.copysign(int(abs(p3)), p3), 0.0)
        elif c == NAV_TAKEOFF:
            p = (float(int(p1)), 0.0, 0.0, 0.0)
        elif c == DO_CHANGE_SPEED:
            p = (float(int(p1)), p2, p3, 0.0)
        else:
            p = (p1, p2, p3, p4)
        if self.mutate_seq is not None and m.seq == self.mutate_seq:
            p = (p[0], p[1] + 7.0, p[2], p[3])
        if c == DO_CHANGE_SPEED:
            return (0, c, *p, 0, 0, 0.0)
        return (m.frame, c, *p, m.x, m.y, int(m.z * 100) / 100.0)

    def _param(self, name: str) -> None:
        self._send(self.m.mav.param_value_encode(name.encode(), self.params[name], MAV.MAV_PARAM_TYPE_REAL32, 100, 0))

    def _command(self, msg) -> None:
        cmd = msg.command
        result = MAV.MAV_RESULT_ACCEPTED
        if cmd == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1 and self.mode == AUTO and self.items:
                self.armed = True
                self.seq = 1
                self.eas = self.params.get("AIRSPEED_CRUISE", 40.0)
            else:
                result = MAV.MAV_RESULT_FAILED
        elif cmd == MAV.MAV_CMD_DO_CHANGE_SPEED:
            if self.params.get("AIRSPEED_MIN", 0) <= msg.param2 <= self.params.get("AIRSPEED_MAX", 1e3):
                self.eas = msg.param2
        elif cmd == MAV.MAV_CMD_REQUEST_MESSAGE:
            lat, lon, alt = self.home
            if int(msg.param1) == MAV.MAVLINK_MSG_ID_HOME_POSITION:
                self._send(
                    self.m.mav.home_position_encode(
                        round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
                    )
                )
            elif int(msg.param1) == MAV.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
                self._send(self.m.mav.gps_global_origin_encode(round(lat * 1e7), round(lon * 1e7), round(alt * 1000)))
        self._send(self.m.mav.command_ack_encode(cmd, result))

    # ------------------------------------------------------------ flying

    def _tas(self) -> float:
        return self.eas * eas2tas(self.z, 0.0)

    def _local(self, seq: int) -> tuple[float, float, float]:
        f, x, y, z = self.items[seq][0], *self.items[seq][6:]
        alt = z + self.home[2] if f == 3 else z
        lx, ly, _ = geodetic_to_local(self.origin, np.array([[x / 1e7, y / 1e7, alt]]))[0]
        return float(lx), float(ly), alt

    def _jump(self, seq: int) -> None:
        self.seq = seq
        self._do_items()

    def _do_items(self) -> None:
        while self.seq < len(self.items) and self.items[self.seq][1] == DO_CHANGE_SPEED:
            self.eas = self.items[self.seq][3]
            self.seq += 1
        self._send(self.m.mav.mission_current_encode(self.seq))

    def _fly(self, dt: float) -> None:
        self.t += dt
        if not self.armed or not self.items:
            return
        item = self.items[self.seq] if self.seq < len(self.items) else self.items[-1]
        tas = self._tas()
        if self.mode == LOITER or (self.seq >= len(self.items)):
            self.course += tas / 300.0 * dt
        elif item[1] == NAV_TAKEOFF:
            self.z = min(self.z + 10.0 * dt, self.home[2] + item[8])
            if self.z >= self.home[2] + item[8] - 0.01:
                self.seq += 1
                self._do_items()
        elif item[1] == NAV_LOITER_UNLIM:
            cx, cy, alt = self._local(self.seq)
            r0 = abs(item[4]) * eas2tas(self.z, 0.0) ** 2
            ccw = item[4] < 0
            dx, dy = self.x - cx, self.y - cy
            rho = math.hypot(dx, dy) or 1.0
            bearing = math.atan2(dx, dy)
            tangent = bearing + (-math.pi / 2 if ccw else math.pi / 2)
            # outside the circle (err > 0) turn towards the centre: right of the tangent when clockwise
            err = (rho - r0) / r0
            self.course = tangent - math.atan(3.0 * err) if ccw else tangent + math.atan(3.0 * err)
            self.z += max(-5 * dt, min(5 * dt, alt - self.z))
        elif item[1] == NAV_WAYPOINT:
            tx, ty, alt = self._local(self.seq)
            self.course = math.atan2(tx - self.x, ty - self.y)
            dist = math.hypot(tx - self.x, ty - self.y)
            self.z += max(-8 * dt, min(8 * dt, alt - self.z))
            if dist <= max(item[3], 1.0) or dist < tas * dt:
                self.seq += 1
                self._do_items()
        else:
            self.seq += 1
            return
        self.x += tas * math.sin(self.course) * dt
        self.y += tas * math.cos(self.course) * dt
