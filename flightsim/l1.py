"""ArduPlane's L1 lateral guidance (ArduPlane AP_L1_Control.cpp `update_waypoint`, `update_loiter`,
`_prevent_indecision`, `nav_roll_cd`), written for cmpio in the local frame.

ArduPilot works with north-east vectors and a % b = a.n·b.e − a.e·b.n; positions here are local
x east, y north, so every vector is turned into (north, east) first. A positive lateral acceleration
is a right turn (positive bank).

Waypoint tracking of the line A -> B:
    L1 = (1/π)·ζ·P·Vg,  Nu = Nu1 + Nu2,  Nu1 = asin(clamp(xtrack/L1, ±0.7071)) (+ the cross-track
    integrator, NAVL1_XTRACK_I), Nu2 = angle of the ground velocity to AB, Nu clamped to ±90°,
    a_lat = 4ζ²·Vg²/L1·sin(Nu),
with ArduPlane's two special cases: behind A by more than L1 (within ±135° of the back direction) fly
to A; more than 3 s past B fly to B.
Loiter: the capture law towards the centre, or a PD law on the radial error (ω = 2π/P, Kx = ω²,
Kv = 2ζω) plus the centripetal term, whichever ArduPlane would pick.
bank = cos(pitch)·atan(a_lat / g), limited by the caller to ROLL_LIMIT_DEG.
"""

from __future__ import annotations

import math

G_MPS2 = 9.80665
_SIN_NU1_MAX = 0.7071  # ArduPlane: a controlled 45 deg track capture angle
_XTRACK_I_NU1_MAX_RAD = math.radians(5.0)  # the cross-track integrator works only this close to the track
_INDECISION_NU_RAD = 0.9 * math.pi  # _prevent_indecision acts only beyond this |Nu|
_HALF_PI = 0.5 * math.pi


def _cross(a: tuple[float, float], b: tuple[float, float]) -> float:
    return a[0] * b[1] - a[1] * b[0]


def _dot(a: tuple[float, float], b: tuple[float, float]) -> float:
    return a[0] * b[0] + a[1] * b[1]


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


class L1Controller:
    """One aircraft's L1 state (the cross-track integrator and the last Nu, for the indecision guard).
    Call `waypoint` or `loiter` every control step; `lat_acc_mps2` and `xtrack_m` hold the result."""

    def __init__(self, period_s: float, damping: float, xtrack_i_gain: float, dt_s: float) -> None:
        self.period = period_s
        self.damping = damping
        self.xtrack_i_gain = xtrack_i_gain
        self.dt = dt_s
        self.xtrack_i = 0.0
        self.last_nu = 0.0
        self.l1_dist_m = 0.0
        self.lat_acc_mps2 = 0.0
        self.xtrack_m = 0.0
        self._damping_period = damping * period_s  # damping * period * Vg / pi: this product comes first
        self._k_l1 = 4.0 * damping**2

    def l1_distance_m(self, groundspeed_mps: float) -> float:
        return self.damping * self.period * groundspeed_mps / math.pi

    def _prevent_indecision(self, nu: float, target_bearing: float, yaw: float) -> float:
        """Keep the previous turn direction when pointing away from the target and Nu flips sign."""
        limit = _INDECISION_NU_RAD
        away = abs((target_bearing - yaw + math.pi) % (2 * math.pi) - math.pi) > math.radians(120.0)
        if abs(nu) > limit and abs(self.last_nu) > limit and away and nu * self.last_nu < 0.0:
            return self.last_nu
        return nu

    def waypoint(
        self,
        a_xy: tuple[float, float],
        b_xy: tuple[float, float],
        x: float,
        y: float,
        v_east: float,
        v_north: float,
        yaw_rad: float,
    ) -> float:
        """Track the line from A to B (local x, y); returns the lateral acceleration demand."""
        # Called per aircraft and control step: vectors as pairs of floats rather than tuples, the
        # indecision guard's bearing only when the guard can act; the same operations in the same order.
        vg_n, vg_e = v_north, v_east
        gs = math.hypot(vg_n, vg_e)
        if gs < 0.1:
            gs = 0.1
            vg_n, vg_e = math.cos(yaw_rad) * gs, math.sin(yaw_rad) * gs
        l1 = self._damping_period * gs / math.pi  # l1_distance_m(gs)
        self.l1_dist_m = l1
        ax, ay = a_xy
        bx, by = b_xy
        ab_n, ab_e = by - ay, bx - ax
        ab_len = math.hypot(ab_n, ab_e)
        if ab_len < 1e-6:
            ab_n, ab_e = by - y, bx - x
            if math.hypot(ab_n, ab_e) < 1e-6:
                ab_n, ab_e = math.cos(yaw_rad), math.sin(yaw_rad)
        n = math.hypot(ab_n, ab_e)
        ab_n, ab_e = ab_n / n, ab_e / n
        a_n, a_e = y - ay, x - ax
        self.xtrack_m = xtrack = a_n * ab_e - a_e * ab_n
        wp_a_dist = math.hypot(a_n, a_e)
        along = a_n * ab_n + a_e * ab_e
        if wp_a_dist > l1 and along / (1.0 if wp_a_dist < 1.0 else wp_a_dist) < -0.7071:  # max(d, 1)
            u_n, u_e = -a_n / wp_a_dist, -a_e / wp_a_dist  # towards A
            nu = math.atan2(vg_n * u_e - vg_e * u_n, vg_n * u_n + vg_e * u_e)
        elif along > ab_len + gs * 3.0:
            b_n, b_e = y - by, x - bx
            d = max(math.hypot(b_n, b_e), 1e-9)
            u_n, u_e = -b_n / d, -b_e / d  # towards B
            nu = math.atan2(vg_n * u_e - vg_e * u_n, vg_n * u_n + vg_e * u_e)
        else:
            nu2 = math.atan2(vg_n * ab_e - vg_e * ab_n, vg_n * ab_n + vg_e * ab_e)
            v = xtrack / (0.1 if l1 < 0.1 else l1)  # max(l1, 0.1)
            nu1 = math.asin(-_SIN_NU1_MAX if v < -_SIN_NU1_MAX else _SIN_NU1_MAX if v > _SIN_NU1_MAX else v)
            if self.xtrack_i_gain <= 0:
                self.xtrack_i = 0.0
            elif abs(nu1) < _XTRACK_I_NU1_MAX_RAD:
                self.xtrack_i = _clip(self.xtrack_i + nu1 * self.xtrack_i_gain * self.dt, -0.1, 0.1)
            nu = nu1 + self.xtrack_i + nu2
        last = self.last_nu
        if abs(nu) > _INDECISION_NU_RAD and abs(last) > _INDECISION_NU_RAD and nu * last < 0.0:
            nu = self._prevent_indecision(nu, math.atan2(bx - x, by - y), yaw_rad)
        self.last_nu = nu
        nu = -_HALF_PI if nu < -_HALF_PI else _HALF_PI if nu > _HALF_PI else nu
        self.lat_acc_mps2 = self._k_l1 * gs * gs / l1 * math.sin(nu)
        return self.lat_acc_mps2

    def loiter(
        self,
        c_xy: tuple[float, float],
        radius_m: float,
        direction: int,
        x: float,
        y: float,
        v_east: float,
        v_north: float,
        yaw_rad: float,
    ) -> float:
        """Circle (local x, y) centre at `radius_m` (already the flown radius), direction +1 clockwise."""
        omega = 2.0 * math.pi / self.period
        kx, kv = omega * omega, 2.0 * self.damping * omega
        k_l1 = 4.0 * self.damping**2
        vg = (v_north, v_east)
        gs = max(math.hypot(*vg), 1.0)
        l1 = self.l1_distance_m(gs)
        self.l1_dist_m = l1
        a_air = (y - c_xy[1], x - c_xy[0])
        d = math.hypot(*a_air)
        if d > 0.1:
            u = (a_air[0] / d, a_air[1] / d)
        elif math.hypot(*vg) >= 0.1:
            u = (vg[0] / math.hypot(*vg), vg[1] / math.hypot(*vg))
        else:
            u = (math.cos(yaw_rad), math.sin(yaw_rad))
        xtrack_vel_cap = _cross(u, vg)
        ltrack_vel_cap = -_dot(vg, u)
        nu = math.atan2(xtrack_vel_cap, ltrack_vel_cap)
        nu = self._prevent_indecision(nu, math.atan2(c_xy[0] - x, c_xy[1] - y), yaw_rad)
        self.last_nu = nu
        nu = _clip(nu, -0.5 * math.pi, 0.5 * math.pi)
        acc_cap = k_l1 * gs * gs / l1 * math.sin(nu)
        xtrack_vel_circ = -ltrack_vel_cap
        xtrack_err_circ = d - radius_m
        self.xtrack_m = xtrack_err_circ
        acc_pd = xtrack_err_circ * kx + xtrack_vel_circ * kv
        vel_tangent = xtrack_vel_cap * direction
        if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
            acc_pd = max(acc_pd, 0.0)  # flying the wrong way round: do not let PD turn the wrong way
        acc_ctr = vel_tangent * vel_tangent / max(0.5 * radius_m, radius_m + xtrack_err_circ)
        acc_circ = direction * (acc_pd + acc_ctr)
        if xtrack_err_circ > 0.0 and direction * acc_cap < direction * acc_circ:
            self.lat_acc_mps2 = acc_cap
        else:
            self.lat_acc_mps2 = acc_circ
        return self.lat_acc_mps2


def bank_from_lat_acc_rad(lat_acc_mps2: float, pitch_rad: float) -> float:
    """ArduPlane AP_L1_Control `nav_roll_cd`: cos(pitch)·atan(a_lat / g)."""
    return math.cos(pitch_rad) * math.atan(lat_acc_mps2 / G_MPS2)
