"""A minimal MAVLink vehicle for interop tests: it speaks the mission upload and download protocol.

It listens on loopback TCP, sends a fixed-wing ArduPilot heartbeat once a second, and on
MISSION_COUNT requests every item with MISSION_REQUEST_INT (re-requesting after a timeout, dropping
out-of-sequence items), answers both MISSION_ITEM_INT and legacy MISSION_ITEM, and ends with
MISSION_ACK(ACCEPTED). It also answers MISSION_REQUEST_LIST (download). Replies go to the sender's
sysid/compid. Runs in a thread; `received` holds the last complete upload as MISSION_ITEM_INT-like
tuples (seq, frame, command, current, autocontinue, p1..p4, x (degE7), y (degE7), z).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil

REQUEST_TIMEOUT_S = 1.0
MAX_RETRIES = 5


class FakeVehicle(threading.Thread):
    def __init__(self, port: int, sysid: int = 1) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.sysid = sysid
        self.received: list[tuple] | None = None
        self.uploads = 0
        self.done = threading.Event()
        self._halt = threading.Event()
        self._stored: list[tuple] = []
        self.error: str | None = None

    def halt(self) -> None:
        self._halt.set()

    def run(self) -> None:
        conn = mavutil.mavlink_connection(f"tcpin:127.0.0.1:{self.port}", source_system=self.sysid, source_component=1)
        mav = conn.mav
        last_hb = 0.0
        count = None
        items: list[tuple] = []
        peer = (0, 0)
        last_request = 0.0
        retries = 0
        try:
            while not self._halt.is_set():
                now = time.monotonic()
                if now - last_hb > 1.0:
                    with contextlib.suppress(OSError):  # no client connected yet
                        mav.heartbeat_send(
                            mavutil.mavlink.MAV_TYPE_FIXED_WING,
                            mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                            mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            10,
                            mavutil.mavlink.MAV_STATE_STANDBY,
                        )
                    last_hb = now
                if count is not None and now - last_request > REQUEST_TIMEOUT_S:
                    retries += 1
                    if retries > MAX_RETRIES:
                        self.error = f"upload stalled at item {len(items)} of {count}"
                        count = None
                    else:
                        mav.mission_request_int_send(peer[0], peer[1], len(items))
                        last_request = now
                msg = conn.recv_match(blocking=True, timeout=0.05)
                if msg is None:
                    continue
                kind = msg.get_type()
                if msg.get_srcSystem() == self.sysid:
                    continue
                if kind == "MISSION_COUNT":
                    if msg.target_system not in (0, self.sysid):
                        continue
                    peer = (msg.get_srcSystem(), msg.get_srcComponent())
                    count, items, retries = msg.count, [], 0
                    if count == 0:
                        self._finish(mav, peer, items)
                        count = None
                        continue
                    mav.mission_request_int_send(peer[0], peer[1], 0)
                    last_request = time.monotonic()
                elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and count is not None:
                    if msg.seq != len(items):
                        continue  # out of sequence: the timeout re-requests the one we need
                    if kind == "MISSION_ITEM":  # legacy float item: convert like a vehicle does
                        x, y = round(msg.x * 1e7), round(msg.y * 1e7)
                    else:
                        x, y = msg.x, msg.y
                    items.append(
                        (
                            msg.seq,
                            msg.frame,
                            msg.command,
                            msg.current,
                            msg.autocontinue,
                            msg.param1,
                            msg.param2,
                            msg.param3,
                            msg.param4,
                            x,
                            y,
                            msg.z,
                        )
                    )
                    retries = 0
                    if len(items) == count:
                        self._finish(mav, peer, items)
                        count = None
                    else:
                        mav.mission_request_int_send(peer[0], peer[1], len(items))
                        last_request = time.monotonic()
                elif kind == "MISSION_REQUEST_LIST":
                    peer = (msg.get_srcSystem(), msg.get_srcComponent())
                    mav.mission_count_send(peer[0], peer[1], len(self._stored))
                elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and 0 <= msg.seq < len(self._stored):
                    s = self._stored[msg.seq]
                    mav.mission_item_int_send(
                        msg.get_srcSystem(),
                        msg.get_srcComponent(),
                        s[0],
                        s[1],
                        s[2],
                        s[3],
                        s[4],
                        s[5],
                        s[6],
                        s[7],
                        s[8],
                        s[9],
                        s[10],
                        s[11],
                    )
        finally:
            conn.close()

    def _finish(self, mav, peer: tuple[int, int], items: list[tuple]) -> None:
        mav.mission_ack_send(peer[0], peer[1], mavutil.mavlink.MAV_MISSION_ACCEPTED)
        self._stored = list(items)
        self.received = list(items)
        self.uploads += 1
        self.done.set()
