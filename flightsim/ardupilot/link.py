"""The ground-station side of the MAVLink protocols the SITL engine speaks with one vehicle.

Mission upload (MISSION_COUNT -> MISSION_REQUEST_INT n -> MISSION_ITEM_INT n -> MISSION_ACK) and
download (MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT -> MISSION_ITEM_INT -> ACK),
arming, mode changes, airspeed commands and the release jump (MISSION_SET_CURRENT: ArduPlane then
flies direct from where the aircraft is, ArduPlane `GCS_MAVLINK_Plane::handle_mission_set_current`).
Every wait is bounded in wall time; a vehicle that does not answer raises `LinkError`.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")

import contextlib

from pymavlink import mavutil

from mission.items import MissionItem

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_CHANGE_SPEED = 178
ARDUPLANE_MODE_AUTO = 10
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_OPERATION_CANCELLED = 15
UPLOAD_ATTEMPTS = 3
GCS_SYSID = 255


class LinkError(RuntimeError):
    """A vehicle did not answer as the protocol says (the message names the vehicle and the step)."""


class _Cancelled(Exception):
    """The vehicle cancelled an upload (MAV_MISSION_OPERATION_CANCELLED)."""


class VehicleLink:
    """One TCP MAVLink connection to one SITL vehicle (its sysid, component 1)."""

    def __init__(self, name: str, port: int, sysid: int, tlog_path: str | None = None, timeout_s: float = 60.0) -> None:
        self.name = name
        self.sysid = sysid
        deadline = time.monotonic() + timeout_s
        last: Exception | None = None
        while time.monotonic() < deadline:
            try:
                self.m = mavutil.mavlink_connection(
                    f"tcp:127.0.0.1:{port}", source_system=GCS_SYSID, autoreconnect=False
                )
                break
            except OSError as err:
                last = err
                time.sleep(0.2)
        else:
            raise LinkError(f"{name}: no MAVLink connection on tcp:127.0.0.1:{port} ({last})")
        if tlog_path:
            self.m.setup_logfile(tlog_path, mode="wb")
        if self.m.wait_heartbeat(timeout=timeout_s) is None:
            raise LinkError(f"{name}: no HEARTBEAT within {timeout_s:g} s")

    def recv(self, types: list[str] | None = None, timeout_s: float = 5.0):
        return self.m.recv_match(type=types, blocking=True, timeout=timeout_s)

    def poll(self):
        """The next message already received, or None (never blocks)."""
        return self.m.recv_match(blocking=False)

    def wait_gps_fix(self, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.recv(["GPS_RAW_INT"], 1.0)
            if msg is not None and msg.fix_type >= 3:
                return
        raise LinkError(f"{self.name}: no 3D GPS fix within {timeout_s:g} s")

    def upload(self, items: list[MissionItem], timeout_s: float = 60.0, attempts: int = UPLOAD_ATTEMPTS) -> None:
        """The MISSION protocol upload; the vehicle must end with MISSION_ACK accepted. An upload the
        vehicle cancels (its item timeout is simulated time, --speedup times faster than ours: on a loaded
        machine it gave up on crossing_6uav's N10) is started again, up to `attempts` times in all."""
        for attempt in range(1, attempts + 1):
            try:
                return self._upload_once(items, timeout_s)
            except _Cancelled:
                if attempt == attempts:
                    raise LinkError(
                        f"{self.name}: mission upload cancelled by the vehicle {attempts} times "
                        "(MISSION_ACK type 15: it timed out waiting for items)"
                    ) from None

    def _upload_once(self, items: list[MissionItem], timeout_s: float) -> None:
        self.m.mav.mission_count_send(self.sysid, 1, len(items), 0)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 2.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == MAV_MISSION_INVALID_SEQUENCE:
                    # A NAK for an answer that came after the vehicle had re-asked (its timeout is
                    # simulated time, which runs --speedup times faster): keep serving its requests.
                    continue
                if msg.type == MAV_MISSION_OPERATION_CANCELLED:
                    raise _Cancelled
                if msg.type != 0:
                    raise LinkError(f"{self.name}: mission upload refused (MISSION_ACK type {msg.type})")
                return
            if not 0 <= msg.seq < len(items):
                raise LinkError(f"{self.name}: vehicle asked for item {msg.seq} of {len(items)}")
            it = items[msg.seq]
            self.m.mav.mission_item_int_send(
                self.sysid,
                1,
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
        raise LinkError(f"{self.name}: mission upload did not finish within {timeout_s:g} s")

    def download(self, timeout_s: float = 60.0) -> list:
        """The vehicle's mission as MISSION_ITEM_INT messages, item 0 (home) first."""
        deadline = time.monotonic() + timeout_s
        count = None
        while count is None and time.monotonic() < deadline:
            self.m.mav.mission_request_list_send(self.sysid, 1, 0)
            msg = self.recv(["MISSION_COUNT"], 2.0)
            count = None if msg is None else msg.count
        if count is None:
            raise LinkError(f"{self.name}: no MISSION_COUNT")
        out = []
        for seq in range(count):
            while True:
                if time.monotonic() > deadline:
                    raise LinkError(f"{self.name}: mission download stopped at item {seq} of {count}")
                self.m.mav.mission_request_int_send(self.sysid, 1, seq, 0)
                msg = self.recv(["MISSION_ITEM_INT"], 2.0)
                if msg is not None and msg.seq == seq:
                    out.append(msg)
                    break
        self.m.mav.mission_ack_send(self.sysid, 1, 0, 0)
        return out

    def set_param(self, name: str, value: float) -> None:
        self.m.mav.param_set_send(self.sysid, 1, name.encode(), float(value), mavutil.mavlink.MAV_PARAM_TYPE_REAL32)

    def set_auto(self) -> None:
        self.m.mav.set_mode_send(self.sysid, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPLANE_MODE_AUTO)

    def arm(self, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.m.mav.command_long_send(self.sysid, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = self.recv(["COMMAND_ACK"], 2.0)
            if ack is not None and ack.command == MAV_CMD_COMPONENT_ARM_DISARM and ack.result == 0:
                return
            time.sleep(0.5)
        raise LinkError(f"{self.name}: the vehicle did not arm within {timeout_s:g} s")

    def command_airspeed(self, eas_mps: float) -> None:
        self.m.mav.command_long_send(self.sysid, 1, MAV_CMD_DO_CHANGE_SPEED, 0, 0, eas_mps, -1, 0, 0, 0, 0)

    def set_current(self, seq: int) -> None:
        self.m.mav.mission_set_current_send(self.sysid, 1, seq)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.m.close()
