"""MAVLink links to the vehicles: any pymavlink connection string, several vehicles per connection.

    hub = LinkHub()
    uav1 = hub.attach("UAV1", "udpin:0.0.0.0:14550", sysid=1, tlog_path=Path("UAV1.tlog"))
    uav2 = hub.attach("UAV2", "udpin:0.0.0.0:14550", sysid=2)   # the same router port: told apart by sysid
    uav1.identify()                                             # HEARTBEAT: fixed wing, ArduPilot, sysid 1

A connection string is what pymavlink takes (`udpin:0.0.0.0:14550`, `udpout:10.0.0.2:14550`,
`tcp:127.0.0.1:5760`, `/dev/ttyUSB0`), or a serial device with its baud rate after a comma
(`/dev/ttyUSB0,57600`, as MAVProxy's `--master` writes it). Each distinct string is opened once; the
messages of every vehicle on it are routed by their system id, so one link can carry the whole fleet
(a MAVLink router, MAVProxy `--out`), or each vehicle its own radio.

The hub sends a GCS HEARTBEAT once a second on every connection (what a ground station does: it keeps
a `udpout:` peer informed and is what ArduPilot's GCS failsafe watches). Every message received from a
vehicle's autopilot (component 1), and every command sent to it, goes into that vehicle's `.tlog`
(8-byte big-endian microseconds of the host's wall clock, then the packet: the QGC/MAVProxy format).
Every wait is bounded in wall time; a vehicle that does not answer raises `LinkError` naming it and
the step.
"""

from __future__ import annotations

import collections
import contextlib
import math
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil

from mission.items import MissionItem

MAV = mavutil.mavlink
GCS_SYSID = 255
GCS_COMPID = MAV.MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPID = MAV.MAV_COMP_ID_AUTOPILOT1
PLANE_MODES = mavutil.mode_mapping_byname(MAV.MAV_TYPE_FIXED_WING)  # ArduPlane's custom modes by name
MODE_NAMES = {v: k for k, v in PLANE_MODES.items()}
HEARTBEAT_EVERY_S = 1.0
REQUEST_RESEND_S = 1.5  # a protocol step not answered within this is asked again (lost packets)
INBOX_MAX = 4000


class LinkError(RuntimeError):
    """A vehicle did not answer as the protocol says (the message names the vehicle and the step)."""


class _Cancelled(Exception):
    """The vehicle cancelled an upload (MAV_MISSION_OPERATION_CANCELLED)."""


def open_connection(conn: str):
    """A pymavlink connection for `conn` (module docstring); serial `DEVICE,BAUD` split here."""
    baud = 57600
    device = conn
    if "," in conn and not conn.startswith(("udp", "tcp")):
        device, _, b = conn.rpartition(",")
        try:
            baud = int(b)
        except ValueError:
            raise LinkError(
                f"{conn}: the baud rate after the comma must be a whole number, e.g. /dev/ttyUSB0,57600"
            ) from None
    try:
        return mavutil.mavlink_connection(
            device,
            baud=baud,
            source_system=GCS_SYSID,
            source_component=GCS_COMPID,
            autoreconnect=device.startswith("tcp:"),
            retries=20,
        )
    except Exception as err:  # pymavlink raises OSError, serial errors or plain Exception by transport
        raise LinkError(f"{conn}: cannot open the MAVLink connection ({err})") from None


class _Tlog:
    """One vehicle's telemetry log: received packets and the commands sent to it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.f = open(path, "wb")  # noqa: SIM115 (closed by LinkHub.close)

    def write(self, buf: bytes) -> None:
        self.f.write(struct.pack(">Q", int(time.time() * 1e6)) + buf)

    def close(self) -> None:
        self.f.close()


class LinkHub:
    """The ground station's connections and the vehicles on them."""

    def __init__(self, heartbeats: bool = True) -> None:
        self.heartbeats = heartbeats  # a GCS HEARTBEAT once a second on every connection
        self.conns: dict[str, object] = {}
        self.vehicles: dict[tuple[str, int], VehicleLink] = {}
        self._last_hb: dict[str, float] = {}
        self.heard: dict[tuple[str, int], dict] = {}  # (conn, sysid) -> the last heartbeat's facts
        self.quiet = False  # send nothing, not even heartbeats (on-board timing after the launches)

    def attach(self, name: str, conn: str, sysid: int, tlog_path: Path | None = None) -> VehicleLink:
        if conn not in self.conns:
            self.conns[conn] = open_connection(conn)
            self._last_hb[conn] = -math.inf
        link = VehicleLink(self, name, conn, sysid, tlog_path)
        self.vehicles[(conn, sysid)] = link
        return link

    def pump(self) -> bool:
        """Read every message already received, route each to its vehicle; send due heartbeats.
        True when anything arrived."""
        now = time.monotonic()
        got = False
        for conn, m in self.conns.items():
            if self.heartbeats and not self.quiet and now - self._last_hb[conn] >= HEARTBEAT_EVERY_S:
                self._last_hb[conn] = now
                with contextlib.suppress(OSError):
                    m.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, MAV.MAV_STATE_ACTIVE)
            for _ in range(500):
                try:
                    msg = m.recv_msg()
                except (OSError, ConnectionError):
                    msg = None
                if msg is None:
                    break
                got = True
                if msg.get_type() == "BAD_DATA":
                    continue
                src, comp = msg.get_srcSystem(), msg.get_srcComponent()
                if msg.get_type() == "HEARTBEAT" and comp == AUTOPILOT_COMPID:
                    self.heard[(conn, src)] = {"type": msg.type, "autopilot": msg.autopilot, "wall": now}
                v = self.vehicles.get((conn, src))
                if v is not None and comp == AUTOPILOT_COMPID:
                    v._receive(msg, now)
        return got

    def wait(self, seconds: float) -> None:
        """Pump for `seconds` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if not self.pump():
                time.sleep(0.002)

    def close(self) -> None:
        for v in self.vehicles.values():
            if v.tlog is not None:
                v.tlog.close()
        for m in self.conns.values():
            with contextlib.suppress(OSError):
                m.close()


@dataclass
class ParamCheck:
    name: str
    wanted: float
    read: float | None

    @property
    def ok(self) -> bool:
        return self.read is not None and f32(self.read) == f32(self.wanted)


def f32(x: float) -> float:
    """`x` as a float32 holds it (MAVLink's parameter and mission-item values)."""
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


class VehicleLink:
    """One vehicle (sysid, autopilot component 1) on one connection of a `LinkHub`."""

    def __init__(self, hub: LinkHub, name: str, conn: str, sysid: int, tlog_path: Path | None) -> None:
        self.hub = hub
        self.name = name
        self.conn = conn
        self.sysid = sysid
        self.m = hub.conns[conn]
        self.tlog = _Tlog(tlog_path) if tlog_path is not None else None
        self.inbox: collections.deque = collections.deque(maxlen=INBOX_MAX)
        self.last_heard_wall = -math.inf
        self.observers: list = []  # callables(msg, wall_s), called for every message as it arrives

    # ------------------------------------------------------------ receiving

    def _receive(self, msg, wall: float) -> None:
        self.last_heard_wall = wall
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf())
        for ob in self.observers:
            ob(msg, wall)
        self.inbox.append(msg)

    def link_age_s(self) -> float:
        """Wall seconds since the last message from this vehicle."""
        return time.monotonic() - self.last_heard_wall

    def poll(self):
        """The next message received from this vehicle, or None (never blocks)."""
        if not self.inbox:
            self.hub.pump()
        return self.inbox.popleft() if self.inbox else None

    def recv(self, types: list[str] | None, timeout_s: float):
        """The next message of one of `types` (None: any) within `timeout_s` of wall time (others are
        dropped from this vehicle's inbox; the observers have seen them), or None."""
        end = time.monotonic() + timeout_s
        while True:
            while self.inbox:
                msg = self.inbox.popleft()
                if types is None or msg.get_type() in types:
                    return msg
            if time.monotonic() >= end:
                return None
            if not self.hub.pump():
                time.sleep(0.002)

    # ------------------------------------------------------------ sending

    def _send(self, msg) -> None:
        if self.hub.quiet:
            raise LinkError(f"{self.name}: the ground station was told to send nothing more (--quiet-after-launch)")
        try:
            self.m.mav.send(msg)
        except OSError as err:
            raise LinkError(f"{self.name}: cannot send on {self.conn} ({err.strerror or err})") from None
        if self.tlog is not None:
            self.tlog.write(msg.get_msgbuf())

    def command(self, command: int, *params: float) -> None:
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self._send(self.m.mav.command_long_encode(self.sysid, AUTOPILOT_COMPID, command, 0, *p))

    def command_ack(self, command: int, *params: float, timeout_s: float = 10.0, attempts: int = 4) -> int | None:
        """COMMAND_LONG until its COMMAND_ACK arrives; the result (MAV_RESULT), or None."""
        for _ in range(attempts):
            self.command(command, *params)
            end = time.monotonic() + timeout_s / attempts
            while time.monotonic() < end:
                ack = self.recv(["COMMAND_ACK"], end - time.monotonic())
                if ack is not None and ack.command == command:
                    return int(ack.result)
        return None

    def identify(self, timeout_s: float = 30.0) -> dict:
        """Wait for this vehicle's HEARTBEAT; LinkError if another vehicle answers instead or it is not
        a fixed-wing ArduPilot. Returns the heartbeat's facts."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            hb = self.hub.heard.get((self.conn, self.sysid))
            if hb is not None:
                if hb["type"] != MAV.MAV_TYPE_FIXED_WING or hb["autopilot"] != MAV.MAV_AUTOPILOT_ARDUPILOTMEGA:
                    raise LinkError(
                        f"{self.name}: sysid {self.sysid} on {self.conn} is MAV_TYPE {hb['type']} with autopilot "
                        f"{hb['autopilot']}; cmpio flies fixed-wing ArduPilot (ArduPlane) vehicles "
                        f"(MAV_TYPE {MAV.MAV_TYPE_FIXED_WING}, autopilot {MAV.MAV_AUTOPILOT_ARDUPILOTMEGA})"
                    )
                return hb
            if not self.hub.pump():
                time.sleep(0.005)
        others = sorted(s for (c, s) in self.hub.heard if c == self.conn and s != self.sysid)
        if others:
            raise LinkError(
                f"{self.name}: no heartbeat from sysid {self.sysid} (SYSID_THISMAV of its .parm) on {self.conn} "
                f"within {timeout_s:g} s, but sysid {', '.join(map(str, others))} answered there: the link or "
                "the .parm names the wrong vehicle; nothing was sent to it"
            )
        raise LinkError(f"{self.name}: no heartbeat on {self.conn} within {timeout_s:g} s (is the vehicle on?)")

    # ------------------------------------------------------------ parameters

    def get_param(self, name: str, timeout_s: float = 3.0) -> float | None:
        """The vehicle's value of `name` (PARAM_REQUEST_READ, asked three times), or None: ArduPilot does
        not answer for a name it does not know."""
        for _ in range(3):
            self._send(self.m.mav.param_request_read_encode(self.sysid, AUTOPILOT_COMPID, name.encode(), -1))
            end = time.monotonic() + timeout_s / 3
            while time.monotonic() < end:
                msg = self.recv(["PARAM_VALUE"], end - time.monotonic())
                if msg is not None and msg.param_id == name:
                    return float(msg.param_value)
        return None

    def set_param(self, name: str, value: float, timeout_s: float = 4.5) -> float | None:
        """PARAM_SET and the vehicle's PARAM_VALUE echo (asked again if lost): the value it now holds,
        or None for a name the vehicle does not know (no echo, and no answer when read)."""
        for _ in range(3):
            self._send(
                self.m.mav.param_set_encode(
                    self.sysid, AUTOPILOT_COMPID, name.encode(), float(value), MAV.MAV_PARAM_TYPE_REAL32
                )
            )
            end = time.monotonic() + timeout_s / 3
            while time.monotonic() < end:
                msg = self.recv(["PARAM_VALUE"], end - time.monotonic())
                if msg is not None and msg.param_id == name:
                    return float(msg.param_value)
        return self.get_param(name)

    def send_param(self, name: str, value: float) -> None:
        """PARAM_SET without waiting for the echo (a setting repeated often, e.g. SITL's clock rate)."""
        self._send(
            self.m.mav.param_set_encode(
                self.sysid, AUTOPILOT_COMPID, name.encode(), float(value), MAV.MAV_PARAM_TYPE_REAL32
            )
        )

    # ------------------------------------------------------------ missions

    def upload(self, items: list[MissionItem], timeout_s: float = 90.0, attempts: int = 3) -> None:
        """The MISSION protocol upload, ending with MISSION_ACK accepted. A lost MISSION_COUNT is sent
        again; an upload the vehicle cancels (it timed out waiting for an item) is started again."""
        for attempt in range(1, attempts + 1):
            try:
                return self._upload_once(items, timeout_s)
            except _Cancelled:
                if attempt == attempts:
                    raise LinkError(
                        f"{self.name}: mission upload cancelled by the vehicle {attempts} times "
                        "(MISSION_ACK: it timed out waiting for items; a lossy or slow link)"
                    ) from None

    def _upload_once(self, items: list[MissionItem], timeout_s: float) -> None:
        count_msg = self.m.mav.mission_count_encode(self.sysid, AUTOPILOT_COMPID, len(items), 0)
        self._send(count_msg)
        end = time.monotonic() + timeout_s
        asked = False
        last_any = time.monotonic()
        while time.monotonic() < end:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 0.5)
            if msg is None:
                if time.monotonic() - last_any > REQUEST_RESEND_S and not asked:
                    self._send(count_msg)  # the count (or the first request) was lost
                    last_any = time.monotonic()
                continue
            last_any = time.monotonic()
            if msg.get_type() == "MISSION_ACK":
                if msg.type == MAV.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # an answer that crossed a re-request: keep serving the requests
                if msg.type == MAV.MAV_MISSION_OPERATION_CANCELLED:
                    raise _Cancelled
                if msg.type != MAV.MAV_MISSION_ACCEPTED:
                    raise LinkError(f"{self.name}: mission upload refused (MISSION_ACK type {msg.type})")
                if not asked and items:
                    continue  # an ACK of an older transfer
                return
            asked = True
            if not 0 <= msg.seq < len(items):
                raise LinkError(f"{self.name}: the vehicle asked for item {msg.seq} of {len(items)}")
            it = items[msg.seq]
            self._send(
                self.m.mav.mission_item_int_encode(
                    self.sysid,
                    AUTOPILOT_COMPID,
                    msg.seq,
                    it.frame,
                    it.command,
                    it.current,
                    it.autocontinue,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    round(it.lat_deg * 1e7),
                    round(it.lon_deg * 1e7),
                    it.alt_m,
                    0,
                )
            )
        raise LinkError(f"{self.name}: mission upload did not finish within {timeout_s:g} s")

    def download(self, timeout_s: float = 90.0) -> list:
        """The vehicle's mission as MISSION_ITEM_INT messages, item 0 (home) first."""
        end = time.monotonic() + timeout_s
        count = None
        while count is None and time.monotonic() < end:
            self._send(self.m.mav.mission_request_list_encode(self.sysid, AUTOPILOT_COMPID, 0))
            msg = self.recv(["MISSION_COUNT"], REQUEST_RESEND_S)
            count = None if msg is None else msg.count
        if count is None:
            raise LinkError(f"{self.name}: no MISSION_COUNT within {timeout_s:g} s")
        out = []
        for seq in range(count):
            while True:
                if time.monotonic() > end:
                    raise LinkError(f"{self.name}: mission download stopped at item {seq} of {count}")
                self._send(self.m.mav.mission_request_int_encode(self.sysid, AUTOPILOT_COMPID, seq, 0))
                msg = self.recv(["MISSION_ITEM_INT"], REQUEST_RESEND_S)
                if msg is not None and msg.seq == seq:
                    out.append(msg)
                    break
        self._send(self.m.mav.mission_ack_encode(self.sysid, AUTOPILOT_COMPID, MAV.MAV_MISSION_ACCEPTED, 0))
        return out

    # ------------------------------------------------------------ flying

    def set_mode(self, mode: str) -> None:
        self._send(self.m.mav.set_mode_encode(self.sysid, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PLANE_MODES[mode]))

    def arm(self, timeout_s: float = 60.0) -> int | None:
        """Arm, asked again every 2 s while the vehicle refuses (its own pre-arm checks, e.g. the EKF
        still settling after the GPS fix) up to `timeout_s`: the last MAV_RESULT, 0 when armed."""
        end = time.monotonic() + timeout_s
        result = None
        while time.monotonic() < end:
            result = self.command_ack(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=4.0, attempts=2)
            if result == MAV.MAV_RESULT_ACCEPTED:
                return result
            self.hub.wait(2.0)
        return result

    def command_airspeed(self, eas_mps: float) -> None:
        """DO_CHANGE_SPEED, airspeed type: ArduPlane takes it as EAS within AIRSPEED_MIN..MAX."""
        self.command(MAV.MAV_CMD_DO_CHANGE_SPEED, 0, eas_mps, -1)

    def set_current(self, seq: int) -> None:
        """Jump the mission to item `seq` (ArduPlane then flies direct from where it is)."""
        self._send(self.m.mav.mission_set_current_encode(self.sysid, AUTOPILOT_COMPID, seq))

    def request_message(self, msg_id: int) -> None:
        self.command(MAV.MAV_CMD_REQUEST_MESSAGE, msg_id)

    def set_message_interval(self, msg_id: int, hz: float) -> None:
        self.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
