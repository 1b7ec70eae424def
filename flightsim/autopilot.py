"""A fixed-wing autopilot on the control surfaces, in plain Python (no JSBSim here): the loops below
ArduPlane's navigation.

The guidance (which item, lateral acceleration, height, EAS) is flightsim/navigator.py with
ArduPlane's L1 (flightsim/l1.py) and waypoint rules (flightsim/switching.py); the airspeed demand is
flightsim/speed_demand.py (EAS -> TAS at the current altitude, TECS's rate limit). This module turns
those demands into surface and throttle commands:
- Speed and height: a simplified TECS (Lambregts, "Vertical flight path and speed control autopilot
  design using total energy principles", AIAA 1983): the total specific energy rate error drives the
  throttle, the energy balance rate error drives the pitch demand; the rate of the speed demand is a
  feed-forward, as in ArduPlane's TECS. The airspeed derivative is a complementary filter of the
  inertial acceleration along the flight path and the true airspeed (a raw d(TAS)/dt makes the
  throttle bang in turbulence).
- Inner loops: bank -> aileron (PI on the bank error plus roll-rate damping), sideslip -> rudder (plus a
  yaw damper around the coordinated-turn yaw rate), pitch -> elevator (PI plus pitch-rate damping).
  Gains are scheduled with (V_ref / TAS)^2, the inverse of the dynamic pressure at constant density.

Sign conventions of the normalised outputs: aileron +1 rolls right, elevator +1 pitches nose down,
rudder +1 yaws left (JSBSim's c172p and cmpio_uav). Angles: course and yaw from north, clockwise.
Positions: local frame, x east, y north, z up (m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

G_MPS2 = 9.80665


class AirState(Protocol):
    """What the autopilot reads from the aircraft (SI; ground velocity NED)."""

    roll_rad: float
    pitch_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    tas_mps: float
    beta_rad: float
    v_north_mps: float
    v_east_mps: float
    v_down_mps: float


@dataclass(frozen=True)
class Gains:
    """Loop gains (tuned on cmpio_uav at 40-60 m/s, 4-5 km MSL)."""

    v_ref_mps: float = 50.0  # gain-scheduling reference speed
    roll_kp: float = 1.0  # aileron per rad of bank error
    roll_ki: float = 0.2
    roll_kd: float = 0.08  # aileron per rad/s of roll rate
    yaw_kbeta: float = 2.0  # rudder per rad of sideslip
    yaw_kr: float = 0.3  # rudder per rad/s of yaw-rate error
    pitch_kp: float = 1.2  # elevator per rad of pitch error
    pitch_ki: float = 0.5
    pitch_kq: float = 0.25  # elevator per rad/s of pitch rate
    height_k: float = 0.25  # 1/s: climb-rate demand per m of height error
    speed_k: float = 0.3  # 1/s: acceleration demand per m/s of speed error
    max_accel_mps2: float = 2.0
    ste_kp: float = 0.5  # throttle loop damping (x the feed-forward)
    ste_ki: float = 0.15  # 1/s
    seb_kp: float = 0.5
    seb_ki: float = 0.1  # 1/s
    speed_filter_radps: float = 0.5
    climb_ref_mps: float = 12.0  # climb rate at full throttle, scales the throttle feed-forward
    throttle_speed_exp: float = 2.7  # trim throttle ~ V^exp (cmpio_uav: 0.20, 0.36, 0.60 at 40, 50, 60)
    # What the airframe can hold whatever the profile says (benchmarks/aircraft_check.py, 4.3-5 km MSL:
    # steepest steady climb 7.8 deg at 60 m/s, steepest idle glide 6.8 deg at 40 m/s).
    max_climb_deg: float = 8.0
    max_dive_deg: float = 7.0
    # Room above the profile's climb and dive angles to catch up with a path that steepens.
    catch_up_deg: float = 1.5


GAINS = {
    "cmpio_uav": Gains(),
    # c172p: a heavier, slower-responding airframe with a piston engine that lapses at altitude.
    "c172p": Gains(
        roll_kp=1.5,
        roll_ki=0.3,
        pitch_kp=2.0,
        pitch_kq=0.5,
        yaw_kbeta=1.0,
        climb_ref_mps=3.0,
        throttle_speed_exp=1.0,
        ste_ki=0.3,
        max_climb_deg=2.5,
        max_dive_deg=5.0,
    ),
}


def gains_for(aircraft: str) -> Gains:
    return GAINS.get(aircraft, Gains())


@dataclass(frozen=True)
class Limits:
    max_bank_rad: float
    max_climb_rad: float
    max_dive_rad: float
    min_mps: float
    max_mps: float


class Controls(NamedTuple):  # one per control step: a tuple is cheaper to make than a frozen dataclass
    aileron: float
    elevator: float
    rudder: float
    throttle: float


_new = tuple.__new__


class Autopilot:
    """One aircraft's inner loops and TECS. Call `update` at a fixed control rate `dt_s` with the
    navigator's demands: bank (rad), height (local z, m), climb-rate feed-forward, and the TAS demand
    with its rate (flightsim/speed_demand.py)."""

    def __init__(
        self,
        limits: Limits,
        gains: Gains,
        dt_s: float,
        trim_throttle: float,
        trim_pitch_rad: float,
        trim_tas_mps: float,
    ) -> None:
        extra = math.radians(gains.catch_up_deg)
        self.lim = Limits(
            limits.max_bank_rad,
            min(limits.max_climb_rad + extra, math.radians(gains.max_climb_deg)),
            min(limits.max_dive_rad + extra, math.radians(gains.max_dive_deg)),
            limits.min_mps,
            limits.max_mps,
        )
        self.g = gains
        self.dt = dt_s
        self.thr_trim0 = trim_throttle
        self.v_trim0 = trim_tas_mps
        self.theta_trim = trim_pitch_rad
        # Filter and integrator states.
        self._v_f: float | None = None
        self._vg_prev: tuple[float, float, float] | None = None
        self._i_roll = 0.0
        self._i_pitch = 0.0
        self._i_ste = 0.0
        self._i_seb = 0.0
        # Constants of update(), computed once (the same floats it computed every step).
        lim = self.lim
        self._sin_dive = math.sin(lim.max_dive_rad)
        self._sin_climb = math.sin(lim.max_climb_rad)
        self._theta_lo = -lim.max_dive_rad - math.radians(3.0)
        self._theta_hi = lim.max_climb_rad + math.radians(5.0)
        self._bank_lo, self._bank_hi = -lim.max_bank_rad, lim.max_bank_rad
        self._accel_lo, self._accel_hi = -gains.max_accel_mps2, gains.max_accel_mps2
        self._g_climb_ref = G_MPS2 * gains.climb_ref_mps
        self._dt_ste_ki = dt_s * gains.ste_ki  # dt * ste_ki * k_thr * err: (dt * ste_ki) comes first
        self._dt_seb_ki = dt_s * gains.seb_ki
        self._i_seb_lo, self._i_seb_hi = -G_MPS2 * 10.0, G_MPS2 * 10.0
        self._neg_kbeta = -gains.yaw_kbeta

    def update(
        self, bank_c: float, h_dem: float, hdot_ff: float, v_dem: float, v_dem_rate: float, z_m: float, s: AirState
    ) -> Controls:
        # Per control step and aircraft: the clips are written out inline and the gains read from
        # attributes set once (a function call and two attribute look-ups each were a measurable part
        # of the flight loop); every expression keeps the order of its operations, so the floats are
        # the same.
        g, dt = self.g, self.dt
        ve, vn, vu = s.v_east_mps, s.v_north_mps, -s.v_down_mps
        tas = s.tas_mps
        if tas < 1.0:
            tas = 1.0
        roll = s.roll_rad
        lo, hi = self._bank_lo, self._bank_hi
        bank_c = lo if bank_c < lo else hi if bank_c > hi else bank_c

        # --- speed filter: complementary filter of the along-path inertial acceleration and the TAS
        if self._v_f is None:
            self._v_f = tas
            accel = 0.0
        else:
            pe, pn, pu = self._vg_prev
            speed3 = math.sqrt(ve * ve + vn * vn + vu * vu)
            if speed3 < 1.0:
                speed3 = 1.0
            accel = ((ve - pe) * ve + (vn - pn) * vn + (vu - pu) * vu) / (dt * speed3)
        self._vg_prev = (ve, vn, vu)
        vdot_f = accel + g.speed_filter_radps * (tas - self._v_f)
        self._v_f += dt * vdot_f
        v_f = self._v_f

        # --- TECS
        h_err = h_dem - z_m
        v = hdot_ff + g.height_k * h_err
        lo, hi = -tas * self._sin_dive, tas * self._sin_climb
        hdot_dem = lo if v < lo else hi if v > hi else v
        v = v_dem_rate + g.speed_k * (v_dem - v_f)
        lo, hi = self._accel_lo, self._accel_hi
        vdot_dem = lo if v < lo else hi if v > hi else v
        ste_dem = G_MPS2 * hdot_dem + v_f * vdot_dem
        ste = G_MPS2 * vu + v_f * vdot_f
        seb_dem = G_MPS2 * hdot_dem - v_f * vdot_dem
        seb = G_MPS2 * vu - v_f * vdot_f

        v = self.thr_trim0 * (v_dem / self.v_trim0) ** g.throttle_speed_exp
        thr_trim = 0.05 if v < 0.05 else 0.95 if v > 0.95 else v
        # Extra drag of a banked turn (load factor n: induced drag grows with n^2).
        c = math.cos(roll)
        n2 = 1.0 / (c if c >= 0.3 else 0.3) ** 2
        v = thr_trim * (1.0 + 0.3 * (n2 - 1.0))
        thr_trim = 1.0 if v > 1.0 else v  # min(v, 1)
        k_thr = (1.0 - thr_trim) / self._g_climb_ref
        ste_err = ste_dem - ste
        thr_raw = thr_trim + k_thr * (ste_dem + g.ste_kp * ste_err) + self._i_ste
        throttle = 0.0 if thr_raw < 0.0 else 1.0 if thr_raw > 1.0 else thr_raw
        if (thr_raw < 1.0 or ste_err < 0) and (thr_raw > 0.0 or ste_err > 0):
            v = self._i_ste + self._dt_ste_ki * k_thr * ste_err
            self._i_ste = -0.5 if v < -0.5 else 0.5 if v > 0.5 else v

        seb_err = seb_dem - seb
        v = self._i_seb + self._dt_seb_ki * seb_err
        lo, hi = self._i_seb_lo, self._i_seb_hi
        self._i_seb = lo if v < lo else hi if v > hi else v
        v = self.theta_trim + (seb_dem + g.seb_kp * seb_err + self._i_seb) / (G_MPS2 * v_f)
        lo, hi = self._theta_lo, self._theta_hi
        theta_c = lo if v < lo else hi if v > hi else v

        # --- inner loops, gains scheduled with dynamic pressure
        v = (g.v_ref_mps / tas) ** 2
        sched = 0.3 if v < 0.3 else 3.0 if v > 3.0 else v
        e_roll = bank_c - roll
        ail_raw = sched * (g.roll_kp * e_roll - g.roll_kd * s.p_radps) + self._i_roll
        aileron = -1.0 if ail_raw < -1.0 else 1.0 if ail_raw > 1.0 else ail_raw
        if abs(ail_raw) < 1.0:
            v = self._i_roll + dt * sched * g.roll_ki * e_roll
            self._i_roll = -0.3 if v < -0.3 else 0.3 if v > 0.3 else v

        pitch = s.pitch_rad
        r_turn = G_MPS2 * math.tan(roll) / tas * math.cos(pitch)
        v = sched * (self._neg_kbeta * s.beta_rad + g.yaw_kr * (s.r_radps - r_turn))
        rudder = -1.0 if v < -1.0 else 1.0 if v > 1.0 else v

        e_pitch = theta_c - pitch
        # +elevator is nose down: the pitch-up demand enters with a minus sign.
        ele_raw = -sched * (g.pitch_kp * e_pitch - g.pitch_kq * s.q_radps) - self._i_pitch
        elevator = -1.0 if ele_raw < -1.0 else 1.0 if ele_raw > 1.0 else ele_raw
        if abs(ele_raw) < 1.0:
            v = self._i_pitch + dt * sched * g.pitch_ki * e_pitch
            self._i_pitch = -0.5 if v < -0.5 else 0.5 if v > 0.5 else v

        self.alt_err_m = h_err
        self.speed_err_mps = v_dem - tas
        return _new(Controls, (aileron, elevator, rudder, throttle))  # Controls(...) without its __new__


def limits_from_profile(
    max_bank_deg: float, max_climb_deg: float, max_dive_deg: float, min_mps: float, max_mps: float
) -> Limits:
    return Limits(math.radians(max_bank_deg), math.radians(max_climb_deg), math.radians(max_dive_deg), min_mps, max_mps)
