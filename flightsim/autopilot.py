"""A fixed-wing autopilot on the control surfaces, in plain Python (no JSBSim here).

Loops, outer to inner (all published algorithms, written for cmpio):
- Lateral guidance: L1 (Park, Deyst and How, "A New Nonlinear Guidance Logic for Trajectory Tracking",
  AIAA GNC 2004) on the ground velocity, in the damped form L1 = zeta T Vg / pi,
  a_lat = 4 zeta^2 Vg^2 / L1 sin(eta), bank = atan(a_lat / g). The ground velocity makes the crab
  into a crosswind come out by itself.
- Loiter at the end: the orbit-following vector field of Beard and McLain ("Small Unmanned Aircraft",
  2012, sec. 10.2), course error -> bank, plus the bank of the steady turn as feed-forward.
- Speed and height: a simplified TECS (Lambregts, "Vertical flight path and speed control autopilot
  design using total energy principles", AIAA 1983): the total specific energy rate error drives the
  throttle, the energy balance rate error drives the pitch demand. The airspeed derivative is a
  complementary filter of the inertial acceleration along the flight path and the true airspeed (a raw
  d(TAS)/dt makes the throttle bang in turbulence).
- Inner loops: bank -> aileron (PI on the bank error plus roll-rate damping), sideslip -> rudder (plus a
  yaw damper around the coordinated-turn yaw rate), pitch -> elevator (PI plus pitch-rate damping).
  Gains are scheduled with (V_ref / TAS)^2, the inverse of the dynamic pressure at constant density.

Mission logic: fly-by waypoint switching when the aircraft enters the waypoint's acceptance radius
(0.5 s early: the time to roll in) or passes the end of the leg (crosses the line through the waypoint
perpendicular to the leg), then a fly-by arc (see `_start_arc`), the leg's
airspeed from the mission's DO_CHANGE_SPEED taking effect on switching onto the leg, takeoff complete at
once (released airborne), an unlimited loiter after the target.

Sign conventions of the normalised outputs: aileron +1 rolls right, elevator +1 pitches nose down,
rudder +1 yaws left (JSBSim's c172p and cmpio_uav). Angles: course and yaw from north, clockwise.
Positions: local frame, x east, y north, z up (m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from flightsim.route import Route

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
    l1_period_s: float = 18.0
    l1_damping: float = 0.75
    roll_kp: float = 1.0  # aileron per rad of bank error
    roll_ki: float = 0.2
    roll_kd: float = 0.08  # aileron per rad/s of roll rate
    yaw_kbeta: float = 2.0  # rudder per rad of sideslip
    yaw_kr: float = 0.3  # rudder per rad/s of yaw-rate error
    pitch_kp: float = 1.2  # elevator per rad of pitch error
    pitch_ki: float = 0.5
    pitch_kq: float = 0.25  # elevator per rad/s of pitch rate
    orbit_k: float = 2.0  # orbit field gain
    roll_lead_s: float = 0.5  # start a fly-by arc this early: the time to roll into the turn
    orbit_kchi: float = 1.0  # bank per rad of course error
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
    "c172p": Gains(roll_kp=1.5, roll_ki=0.3, pitch_kp=2.0, pitch_kq=0.5, yaw_kbeta=1.0, climb_ref_mps=3.0,
                   throttle_speed_exp=1.0, ste_ki=0.3, max_climb_deg=2.5, max_dive_deg=5.0),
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


@dataclass(frozen=True)
class Controls:
    aileron: float
    elevator: float
    rudder: float
    throttle: float


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class Autopilot:
    """One aircraft's autopilot. Call `update` at a fixed control rate `dt_s`.

    After each update: `wp_seq` (the mission seq flown to, for MISSION_CURRENT), `arrived_t_s` (time
    the target's acceptance radius was entered, or None), `target_missed` (the target leg was passed
    without entering the radius), `timed_out` (a leg took far longer than planned), and the tracking
    errors `xtrack_m`, `alt_err_m`, `speed_err_mps` (None while loitering)."""

    def __init__(self, route: Route, limits: Limits, gains: Gains, dt_s: float,
                 trim_throttle: float, trim_pitch_rad: float) -> None:
        self.route = route
        extra = math.radians(gains.catch_up_deg)
        self.lim = Limits(limits.max_bank_rad,
                          min(limits.max_climb_rad + extra, math.radians(gains.max_climb_deg)),
                          min(limits.max_dive_rad + extra, math.radians(gains.max_dive_deg)),
                          limits.min_mps, limits.max_mps)
        self.g = gains
        self.dt = dt_s
        self.thr_trim0 = trim_throttle
        self.v_trim0 = route.initial_speed_mps
        self.theta_trim = trim_pitch_rad
        self.idx = 0
        self.loiter = False
        self.v_dem = route.waypoints[0].speed_mps
        self.leg_t0_s = 0.0
        self.arrived_t_s: float | None = None
        self.target_missed = False
        self.closest_target_m = math.inf
        self.timed_out = False
        self.wp_seq = route.waypoints[0].seq
        self.xtrack_m: float | None = 0.0
        self.alt_err_m: float | None = 0.0
        self.speed_err_mps: float | None = 0.0
        # Filter and integrator states.
        self._v_f: float | None = None
        self._vg_prev: tuple[float, float, float] | None = None
        self._i_roll = 0.0
        self._i_pitch = 0.0
        self._i_ste = 0.0
        self._i_seb = 0.0
        self.arc: tuple | None = None  # the fly-by arc being flown (see _start_arc)

    # ------------------------------------------------------------------ mission logic

    def _course(self, k: int) -> float:
        """Course of the leg into waypoint k (rad from north, clockwise)."""
        b = self.route.waypoints[k].xyz_m
        a = self.route.start_xyz_m if k == 0 else self.route.waypoints[k - 1].xyz_m
        return math.atan2(b[0] - a[0], b[1] - a[1])

    def _turn_rad(self, k: int) -> float:
        """Signed heading change at waypoint k (> 0: right turn); 0 at the target."""
        if k >= len(self.route.waypoints) - 1:
            return 0.0
        return _wrap(self._course(k + 1) - self._course(k))

    def _r_min_m(self, k: int) -> float:
        """Tightest turn radius after waypoint k at the bank limit, r = V^2 / (g tan(bank_max)), with
        the airspeed of the leg out of k (the mission timing model flies the arc at that speed)."""
        v = self.route.waypoints[k + 1].speed_mps
        return v * v / (G_MPS2 * math.tan(self.lim.max_bank_rad))

    def _start_arc(self, k: int) -> None:
        """Fly-by arc at waypoint k, tangent to the incoming leg where the aircraft switched (the
        acceptance radius d before the waypoint), of radius max(d / tan(|turn| / 2), r_min).

        With the first radius (d is the fly-by distance, as mission.build writes it) the arc is also
        tangent to the outgoing leg. Where the acceptance radius was capped (ArduPlane: 255 m) below the
        fly-by distance, the arc at r_min ends outside the outgoing track and L1 brings the aircraft back
        (the late turn with an S-turn of mission.timing). The arc ends when the course has turned by
        |turn|."""
        turn = self._turn_rad(k)
        if abs(turn) < math.radians(2.0):
            self.arc = None
            return
        d = self.route.waypoints[k].radius_m
        wx, wy, _ = self.route.waypoints[k].xyz_m
        c_in = self._course(k)
        ux, uy = math.sin(c_in), math.cos(c_in)
        lam = 1.0 if turn > 0 else -1.0
        r = max(d / math.tan(0.5 * abs(turn)), self._r_min_m(k))
        # Centre: from the entry tangent point, r to the side of the turn (right of (ux, uy) is (uy, -ux)).
        cx = wx - ux * d + lam * uy * r
        cy = wy - uy * d - lam * ux * r
        start = math.atan2(wx - ux * d - cx, wy - uy * d - cy)
        self.arc = (cx, cy, r, lam, start, abs(turn))

    def _leg(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        b = self.route.waypoints[self.idx].xyz_m
        a = self.route.start_xyz_m if self.idx == 0 else self.route.waypoints[self.idx - 1].xyz_m
        return a, b

    def _advance(self, t_s: float, x: float, y: float) -> None:
        a, b = self._leg()
        wp = self.route.waypoints[self.idx]
        if self.arc is not None:
            cx, cy, _, lam, start, turn = self.arc
            if lam * _wrap(math.atan2(x - cx, y - cy) - start) >= turn:
                self.arc = None
        dist = math.hypot(b[0] - x, b[1] - y)
        lx, ly = b[0] - a[0], b[1] - a[1]
        leg = math.hypot(lx, ly)
        passed = leg > 0 and ((x - a[0]) * lx + (y - a[1]) * ly) / leg >= leg
        last = self.idx == len(self.route.waypoints) - 1
        if last:
            self.closest_target_m = min(self.closest_target_m, dist)
        lead = 0.0 if last else self.g.roll_lead_s * self.route.waypoints[self.idx + 1].speed_mps
        if dist <= wp.radius_m + lead or passed:
            if last:
                if dist <= wp.radius_m:
                    self.arrived_t_s = t_s
                else:
                    self.target_missed = True
                self.loiter = True
                self.wp_seq = self.route.loiter_seq
                return
            self._start_arc(self.idx)
            self.idx += 1
            self.leg_t0_s = t_s
            self.v_dem = self.route.waypoints[self.idx].speed_mps  # DO_CHANGE_SPEED of the new leg
            self.wp_seq = self.route.waypoints[self.idx].seq
        else:
            planned_s = leg / max(wp.speed_mps, 1.0)
            if t_s - self.leg_t0_s > 3.0 * planned_s + 60.0:
                self.timed_out = True

    # ------------------------------------------------------------------ guidance

    def _l1_bank(self, x: float, y: float, ve: float, vn: float) -> float:
        g = self.g
        a, b = self._leg()
        lx, ly = b[0] - a[0], b[1] - a[1]
        leg = math.hypot(lx, ly)
        ux, uy = lx / leg, ly / leg
        rx, ry = x - a[0], y - a[1]
        s = rx * ux + ry * uy
        xt = ux * ry - uy * rx  # > 0: left of the track
        self.xtrack_m = xt
        vg = max(math.hypot(ve, vn), 1.0)
        l1 = g.l1_damping * g.l1_period_s * vg / math.pi
        ahead = math.sqrt(l1 * l1 - xt * xt) if abs(xt) < l1 else 0.0
        px, py = a[0] + ux * (s + ahead) - x, a[1] + uy * (s + ahead) - y
        eta = _wrap(math.atan2(px, py) - math.atan2(ve, vn))
        eta = _clip(eta, -0.5 * math.pi, 0.5 * math.pi)
        a_lat = 4.0 * g.l1_damping**2 * vg * vg / l1 * math.sin(eta)
        return math.atan(a_lat / G_MPS2)

    def _orbit_bank(self, x: float, y: float, ve: float, vn: float, cx: float, cy: float, r: float,
                    lam: float = 1.0) -> float:
        """Orbit of radius r around (cx, cy); lam = +1 clockwise, -1 counter-clockwise."""
        dx, dy = x - cx, y - cy
        d = math.hypot(dx, dy)
        ang = math.atan2(dx, dy)
        chi_c = ang + lam * (0.5 * math.pi + math.atan(self.g.orbit_k * (d - r) / r))
        chi = math.atan2(ve, vn)
        vg = max(math.hypot(ve, vn), 1.0)
        ff = lam * math.atan(vg * vg / (G_MPS2 * r)) if d < 2.0 * r else 0.0
        self.xtrack_m = d - r
        return ff + self.g.orbit_kchi * _wrap(chi_c - chi)

    # ------------------------------------------------------------------ the step

    def update(self, t_s: float, x_m: float, y_m: float, z_m: float, s: AirState) -> Controls:
        g, lim, dt = self.g, self.lim, self.dt
        if not self.loiter:
            self._advance(t_s, x_m, y_m)
        ve, vn, vu = s.v_east_mps, s.v_north_mps, -s.v_down_mps
        tas = max(s.tas_mps, 1.0)

        # --- lateral guidance and height demand
        if self.loiter:
            c = self.route.loiter_xyz_m
            bank_c = self._orbit_bank(x_m, y_m, ve, vn, c[0], c[1], self.route.loiter_radius_m)
            h_dem = self.route.loiter_xyz_m[2]
            hdot_ff = 0.0
            self.xtrack_m = None
        else:
            if self.arc is not None:
                cx, cy, r, lam = self.arc[:4]
                bank_c = self._orbit_bank(x_m, y_m, ve, vn, cx, cy, r, lam)
            else:
                bank_c = self._l1_bank(x_m, y_m, ve, vn)
            a, b = self._leg()
            leg = math.hypot(b[0] - a[0], b[1] - a[1])
            frac = ((x_m - a[0]) * (b[0] - a[0]) + (y_m - a[1]) * (b[1] - a[1])) / (leg * leg)
            grade = (b[2] - a[2]) / leg
            h_dem = a[2] + _clip(frac, 0.0, 1.0) * (b[2] - a[2])
            hdot_ff = grade * math.hypot(ve, vn) if 0.0 <= frac <= 1.0 else 0.0
        bank_c = _clip(bank_c, -lim.max_bank_rad, lim.max_bank_rad)
        v_dem = _clip(self.v_dem, lim.min_mps, lim.max_mps)

        # --- speed filter: complementary filter of the along-path inertial acceleration and the TAS
        vg3 = (ve, vn, vu)
        if self._v_f is None:
            self._v_f = tas
            accel = 0.0
        else:
            pe, pn, pu = self._vg_prev
            speed3 = max(math.sqrt(ve * ve + vn * vn + vu * vu), 1.0)
            accel = ((ve - pe) * ve + (vn - pn) * vn + (vu - pu) * vu) / (dt * speed3)
        self._vg_prev = vg3
        vdot_f = accel + g.speed_filter_radps * (tas - self._v_f)
        self._v_f += dt * vdot_f
        v_f = self._v_f

        # --- TECS
        h_err = h_dem - z_m
        hdot_dem = _clip(hdot_ff + g.height_k * h_err, -tas * math.sin(lim.max_dive_rad),
                         tas * math.sin(lim.max_climb_rad))
        vdot_dem = _clip(g.speed_k * (v_dem - v_f), -g.max_accel_mps2, g.max_accel_mps2)
        ste_dem = G_MPS2 * hdot_dem + v_f * vdot_dem
        ste = G_MPS2 * vu + v_f * vdot_f
        seb_dem = G_MPS2 * hdot_dem - v_f * vdot_dem
        seb = G_MPS2 * vu - v_f * vdot_f

        thr_trim = _clip(self.thr_trim0 * (v_dem / self.v_trim0) ** g.throttle_speed_exp, 0.05, 0.95)
        # Extra drag of a banked turn (load factor n: induced drag grows with n^2).
        n2 = 1.0 / max(math.cos(s.roll_rad), 0.3) ** 2
        thr_trim = min(thr_trim * (1.0 + 0.3 * (n2 - 1.0)), 1.0)
        k_thr = (1.0 - thr_trim) / (G_MPS2 * g.climb_ref_mps)
        ste_err = ste_dem - ste
        thr_raw = thr_trim + k_thr * (ste_dem + g.ste_kp * ste_err) + self._i_ste
        throttle = _clip(thr_raw, 0.0, 1.0)
        if (thr_raw < 1.0 or ste_err < 0) and (thr_raw > 0.0 or ste_err > 0):
            self._i_ste = _clip(self._i_ste + dt * g.ste_ki * k_thr * ste_err, -0.5, 0.5)

        seb_err = seb_dem - seb
        self._i_seb = _clip(self._i_seb + dt * g.seb_ki * seb_err, -G_MPS2 * 10.0, G_MPS2 * 10.0)
        theta_c = self.theta_trim + (seb_dem + g.seb_kp * seb_err + self._i_seb) / (G_MPS2 * v_f)
        theta_c = _clip(theta_c, -lim.max_dive_rad - math.radians(3.0), lim.max_climb_rad + math.radians(5.0))

        # --- inner loops, gains scheduled with dynamic pressure
        sched = _clip((g.v_ref_mps / tas) ** 2, 0.3, 3.0)
        e_roll = bank_c - s.roll_rad
        ail_raw = sched * (g.roll_kp * e_roll - g.roll_kd * s.p_radps) + self._i_roll
        aileron = _clip(ail_raw, -1.0, 1.0)
        if abs(ail_raw) < 1.0:
            self._i_roll = _clip(self._i_roll + dt * sched * g.roll_ki * e_roll, -0.3, 0.3)

        r_turn = G_MPS2 * math.tan(s.roll_rad) / tas * math.cos(s.pitch_rad)
        rudder = _clip(sched * (-g.yaw_kbeta * s.beta_rad + g.yaw_kr * (s.r_radps - r_turn)), -1.0, 1.0)

        e_pitch = theta_c - s.pitch_rad
        # +elevator is nose down: the pitch-up demand enters with a minus sign.
        ele_raw = -sched * (g.pitch_kp * e_pitch - g.pitch_kq * s.q_radps) - self._i_pitch
        elevator = _clip(ele_raw, -1.0, 1.0)
        if abs(ele_raw) < 1.0:
            self._i_pitch = _clip(self._i_pitch + dt * sched * g.pitch_ki * e_pitch, -0.5, 0.5)

        self.alt_err_m = None if self.loiter else h_err
        self.speed_err_mps = None if self.loiter else v_dem - tas
        return Controls(aileron, elevator, rudder, throttle)


def limits_from_profile(max_bank_deg: float, max_climb_deg: float, max_dive_deg: float,
                        min_mps: float, max_mps: float) -> Limits:
    return Limits(math.radians(max_bank_deg), math.radians(max_climb_deg), math.radians(max_dive_deg),
                  min_mps, max_mps)

