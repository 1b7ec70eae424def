"""MAVLink telemetry logs (`.tlog`) of a flown trajectory, one per UAV, readable by pymavlink/mavlogdump.

A tlog is a sequence of records: an 8-byte big-endian timestamp in microseconds (Unix time), then one
raw MAVLink 2 packet. Timestamps start at a fixed past instant (`EPOCH_US`, so the bytes are the same
on every run and QGroundControl does not byte-swap future times) plus the flight time.

Per UAV (its own sysid, component 1): HEARTBEAT at 1 Hz (fixed wing, ArduPilot, AUTO = custom
mode 10, armed), and at `rate_hz` GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD, GPS_RAW_INT, plus
MISSION_CURRENT at 1 Hz and whenever the mission item changes.
"""

from __future__ import annotations

import io
import math
import struct

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from flightsim.simulate import Trace

EPOCH_US = 1_704_067_200_000_000  # 2024-01-01T00:00:00Z
ARDUPLANE_AUTO = mavutil.mode_mapping_byname(mavlink2.MAV_TYPE_FIXED_WING)["AUTO"]  # custom mode 10


class _Recorder(io.RawIOBase):
    """File-like sink for pymavlink: prefixes each packet with the current tlog timestamp."""

    def __init__(self) -> None:
        self.buf = io.BytesIO()
        self.t_us = EPOCH_US

    def write(self, data: bytes) -> int:
        self.buf.write(struct.pack(">Q", self.t_us))
        self.buf.write(data)
        return len(data)


def tlog_bytes(
    trace: Trace, home_alt_amsl_m: float, n_mission_items: int, rate_hz: float = 4.0, boot_at_s: float | None = None
) -> bytes:
    """The tlog of one trace (see the module docstring). `time_boot_ms` counts from `boot_at_s` on the
    trace's clock (default: its first sample if that is negative, else 0): the route clock starts
    negative during the hold, and the writer gives every UAV of a flight the same boot instant so equal
    stamps mean the same moment, as in the SITL engine's logs."""
    rec = _Recorder()
    mav = mavlink2.MAVLink(rec, srcSystem=trace.sysid, srcComponent=1)
    t = trace.t_s
    if t.size == 0:
        return b""
    boot = min(float(t[0]), 0.0) if boot_at_s is None else boot_at_s
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.05
    every = max(1, round(1.0 / (rate_hz * dt)))
    hb_every = max(1, round(1.0 / dt))
    base_mode = (
        mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
        | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
        | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    )
    last_seq = None
    # Python floats and ints, not numpy scalars, in the loop: indexing the arrays sample by sample was a
    # third of the writing; the numbers are the same.
    t_l, seq_l = t.tolist(), trace.wp_seq.astype(int).tolist()
    lla_l, att_l, vne_l, rates_l = (a.tolist() for a in (trace.lla, trace.att_rad, trace.v_ne_mps, trace.rates_radps))
    vz_l, tas_l, gs_l, thr_l = (a.tolist() for a in (trace.vz_mps, trace.tas_mps, trace.gs_mps, trace.throttle))
    for k in range(t.size):
        seq = seq_l[k]
        heartbeat = k % hb_every == 0
        if not (heartbeat or k % every == 0 or seq != last_seq):
            continue
        tk = t_l[k]
        rec.t_us = EPOCH_US + round(tk * 1e6)
        boot_ms = round((tk - boot) * 1000.0)
        if heartbeat:
            mav.heartbeat_send(
                mavlink2.MAV_TYPE_FIXED_WING,
                mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                base_mode,
                ARDUPLANE_AUTO,
                mavlink2.MAV_STATE_ACTIVE,
            )
        if heartbeat or seq != last_seq:
            mav.mission_current_send(seq, n_mission_items)
            last_seq = seq
        if k % every:
            continue
        lat, lon, alt = lla_l[k]
        roll, pitch, yaw = att_l[k]
        vn, ve = vne_l[k]
        vz = vz_l[k]
        lat_e7, lon_e7 = round(lat * 1e7), round(lon * 1e7)
        hdg_deg = math.degrees(yaw) % 360.0
        cog_deg = math.degrees(math.atan2(ve, vn)) % 360.0
        mav.global_position_int_send(
            boot_ms,
            lat_e7,
            lon_e7,
            round(alt * 1000.0),
            round((alt - home_alt_amsl_m) * 1000.0),
            round(vn * 100.0),
            round(ve * 100.0),
            round(-vz * 100.0),
            round(hdg_deg * 100.0) % 36000,
        )
        p, q, r = rates_l[k]
        mav.attitude_send(boot_ms, float(roll), float(pitch), float(_wrap(yaw)), float(p), float(q), float(r))
        mav.vfr_hud_send(
            tas_l[k],
            gs_l[k],
            round(hdg_deg) % 360,
            round(100.0 * thr_l[k]),
            float(alt),
            float(vz),
        )
        mav.gps_raw_int_send(
            round(tk * 1e6) + EPOCH_US,
            3,
            lat_e7,
            lon_e7,
            round(alt * 1000.0),
            80,
            120,
            round(gs_l[k] * 100.0),
            round(cog_deg * 100.0) % 36000,
            14,
        )
    return rec.buf.getvalue()


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
