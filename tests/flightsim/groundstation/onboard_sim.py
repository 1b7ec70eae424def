"""The generated on-board script in a Lua 5.3 interpreter (lupa) with stub ArduPilot bindings, beside a
Python shadow ground station that runs release.py and keeper.py with the SITL worker's glue
(flightsim/ardupilot/worker.py `_navigate`) on the same inputs.

A small kinematic aircraft (no autopilot): on the hold it flies the circle at the commanded EAS x
the EAS->TAS factor, with the wind's along/cross components giving the ground speed as the phase
lock assumes; released, it flies straight gate -> S -> the waypoints, its ground speed the TAS plus
the wind along the track, and each waypoint's mission speed item resets the EAS as ArduPlane's does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightsim.groundstation import onboard
from flightsim.groundstation.keeper import ScheduleKeeper
from flightsim.groundstation.release import ESTABLISHED_S, HoldGeometry, ReleaseController, along_hold_circle
from planner.world.geodesy import geodetic_to_local, local_to_geodetic
from planner.world.scenario import Origin

DT_MS = 110  # not a divisor of the rules' windows (1, 2, 10, 20 s): no update lands on one exactly, where
# the two sides' different float arithmetic of the same route time would break the tie differently


class _Obj:
    """Base of the stub objects: lupa calls `obj:method(a)` as the bound method with (a)."""


class Vec(_Obj):
    def __init__(self, *v: float) -> None:
        self.v = v

    def x(self):
        return self.v[0]

    def y(self):
        return self.v[1]

    def z(self):
        return self.v[2]


class U32(_Obj):
    def __init__(self, v: int) -> None:
        self.v = int(v)

    def toint(self):
        return self.v


class Loc(_Obj):
    def __init__(self, frame: Frame, lat_e7: int = 0, lng_e7: int = 0) -> None:
        self.frame, self.la, self.lo = frame, lat_e7, lng_e7

    def lat(self, v=None):
        if v is None:
            return self.la
        self.la = int(v)

    def lng(self, v=None):
        if v is None:
            return self.lo
        self.lo = int(v)

    def get_distance_NE(self, other):
        ax, ay = self.frame.xy(self.la, self.lo)
        bx, by = self.frame.xy(other.la, other.lo)
        return Vec(by - ay, bx - ax)


class Frame:
    """Locations (1e-7 deg) <-> the plan's local frame, exact WGS84 (planner.world.geodesy), cached."""

    def __init__(self, origin: Origin) -> None:
        self.origin = origin
        self._cache: dict[tuple[int, int], tuple[float, float]] = {}

    def xy(self, lat_e7: int, lng_e7: int) -> tuple[float, float]:
        key = (lat_e7, lng_e7)
        if key not in self._cache:
            p = geodetic_to_local(self.origin, np.array([[lat_e7 / 1e7, lng_e7 / 1e7, 0.0]]))[0]
            self._cache[key] = (float(p[0]), float(p[1]))
        return self._cache[key]

    def loc(self, x: float, y: float) -> tuple[int, int]:
        ll = local_to_geodetic(self.origin, np.array([[x, y, 0.0]]))[0]
        return round(ll[0] * 1e7), round(ll[1] * 1e7)


@dataclass
class World:
    """What the stubs read and what they record."""

    frame: Frame
    t_ms: int = 0  # simulated time since boot
    gps_utc0_s: float = 0.0  # UTC at boot
    fix: int = 3
    armed: bool = True
    mode: int = 10
    lat_e7: int = 0
    lng_e7: int = 0
    vn: float = 0.0
    ve: float = 0.0
    nav: int = 0
    params: dict = field(default_factory=dict)
    texts: list = field(default_factory=list)
    named: list = field(default_factory=list)
    speeds: list = field(default_factory=list)  # (t_ms, eas)
    jumps: list = field(default_factory=list)  # (t_ms, seq)
    auth: list = field(default_factory=list)  # (t_ms, None | message)
    fix_ms: int = 0

    def gps_time(self) -> tuple[int, int]:
        """GPS week and ms of week at the last fix (5 Hz, as ArduPilot's GPS)."""
        self.fix_ms = self.t_ms - self.t_ms % 200
        gps_ms = round((self.gps_utc0_s - onboard.GPS_EPOCH_UNIX_S + onboard.GPS_LEAP_S) * 1000) + self.fix_ms
        return gps_ms // (onboard.WEEK_S * 1000), gps_ms % (onboard.WEEK_S * 1000)


def _bindings(w: World) -> dict:
    class Param(_Obj):
        def add_table(self, key, prefix, n):
            return True

        def add_param(self, key, i, name, default):
            w.params.setdefault(onboard.PARAM_PREFIX + name, float(default))
            return True

        def get(self, name):
            return w.params.get(name)

    class Gps(_Obj):
        def primary_sensor(self):
            return 0

        def status(self, i):
            return w.fix

        def time_week(self, i):
            return w.gps_time()[0] if w.fix >= 3 else 0

        def time_week_ms(self, i):
            return U32(w.gps_time()[1] if w.fix >= 3 else 0)

        def last_fix_time_ms(self, i):
            w.gps_time()
            return U32(w.fix_ms)

    class Ahrs(_Obj):
        def get_position(self):
            return Loc(w.frame, w.lat_e7, w.lng_e7)

        def get_velocity_NED(self):
            return Vec(w.vn, w.ve, 0.0)

    class Mission(_Obj):
        def get_current_nav_index(self):
            return w.nav

        def set_current_cmd(self, seq):
            w.jumps.append((w.t_ms, int(seq)))
            return True

    class Vehicle(_Obj):
        def get_mode(self):
            return w.mode

    class Arming(_Obj):
        def is_armed(self):
            return w.armed

        def get_aux_auth_id(self):
            return 1

        def set_aux_auth_failed(self, i, msg):
            w.auth.append((w.t_ms, msg))

        def set_aux_auth_passed(self, i):
            w.auth.append((w.t_ms, None))

    class Gcs(_Obj):
        def send_text(self, sev, text):
            w.texts.append((w.t_ms, text))

        def send_named_float(self, name, v):
            w.named.append((w.t_ms, name, v))

        def run_command_int(self, cmd, p):
            assert cmd == 178 and p["p1"] == 0 and p["p3"] == -1
            w.speeds.append((w.t_ms, float(p["p2"])))
            return 0

    return {
        "param": Param(),
        "gps": Gps(),
        "ahrs": Ahrs(),
        "mission": Mission(),
        "vehicle": Vehicle(),
        "arming": Arming(),
        "gcs": Gcs(),
        "millis": lambda: U32(w.t_ms),
        "Location": lambda: Loc(w.frame),
    }


class LuaScript:
    """The generated script loaded into lupa with the stubs; `step()` runs one update()."""

    def __init__(self, text: str, world: World) -> None:
        import lupa.lua53 as lua

        # (lupa's max_memory would model the small heap, but an allocation refused inside a Python
        # callback took the interpreter down; the live memory after a full collection is measured)
        self.rt = lua.LuaRuntime(unpack_returned_tuples=True)
        g = self.rt.globals()
        for k, v in _bindings(world).items():
            g[k] = v
        self.fn, self.period = self.rt.execute(text)
        self.count_hook = self.rt.eval(
            "function(f) local n = 0; debug.sethook(function() n = n + 1 end, '', 1); f(); "
            "debug.sethook(); return n end"
        )

    def step(self, count: bool = False) -> int:
        if count:
            holder = {}

            def run():
                holder["r"] = self.fn()

            n = self.count_hook(run)
            self.fn, self.period = holder["r"]
            return n
        self.fn, self.period = self.fn()
        return 0

    def memory_kb(self) -> float:
        """Live Lua memory (after a full collection)."""
        return float(self.rt.eval("(function() collectgarbage(); return collectgarbage('count') end)()"))


class Shadow:
    """The Python ground station's glue (worker.py `_navigate`) around release.py and keeper.py,
    created as the script creates its own: on capture, with the start set."""

    def __init__(self, inp: dict, keep: bool = True) -> None:
        h = inp["hold"]
        self.inp = inp
        self.hold = HoldGeometry((h["cx"], h["cy"]), h["r"], h["dir"], (h["gx"], h["gy"]), (h["wx"], h["wy"]))
        self.along_since: float | None = None
        self.captured = False
        self.controller: ReleaseController | None = None
        self.keeper: ScheduleKeeper | None = None
        self.keep = keep
        self.last_eas, self.last_eas_s = -math.inf, -math.inf
        self.speeds: list = []
        self.jumps: list = []

    def update(self, t_ms: int, route_t_s: float, x: float, y: float, ve: float, vn: float, seq: int, kxy) -> None:
        u = self.inp
        t_boot = t_ms / 1000.0
        if seq == u["hold_seq"] and not self.captured:
            if along_hold_circle(self.hold, x, y, ve, vn):
                if self.along_since is None:
                    self.along_since = t_boot
                elif t_boot - self.along_since >= ESTABLISHED_S:
                    self.captured = True
            else:
                self.along_since = None
        if self.captured and self.controller is None:
            self.controller = ReleaseController(
                self.hold, -u["run_in_s"], u["nominal_tas_mps"], u["min_tas_mps"], u["max_tas_mps"]
            )
        c = self.controller
        if c is not None and seq == u["hold_seq"]:
            cmd = c.update(route_t_s, x, y, math.hypot(ve, vn))
            if cmd.speed_tas_mps is not None:
                k = u["eas2tas_hold"]
                lo, hi = u["min_tas_mps"] / k, u["max_tas_mps"] / k
                eas = min(max(round(cmd.speed_tas_mps / k, 2), math.ceil(lo * 100) / 100), math.floor(hi * 100) / 100)
                if abs(eas - self.last_eas) >= 0.05 or route_t_s - self.last_eas_s >= 2.0:
                    self.speeds.append((t_ms, eas))
                    self.last_eas, self.last_eas_s = eas, route_t_s
            if cmd.release:
                self.jumps.append((t_ms, u["release_seq"]))
        k = u["keeper"]
        if self.keep and c is not None and c.released_at_s is not None and seq > k["seqs"][0]:
            if self.keeper is None:
                self.keeper = ScheduleKeeper(
                    np.array(kxy),
                    np.array(k["eta_s"]),
                    np.array(k["leg_eas_mps"]),
                    k["arrival_s"],
                    (k["eas_lo"], k["eas_hi"]),
                    reached_before_m=np.array(k["before_m"]),
                )
            leg = next((i for i, s in enumerate(k["seqs"]) if s >= seq), len(k["seqs"]))
            tx, ty = u["target_x"], u["target_y"]
            if math.hypot(x - tx, y - ty) > u["target_radius_m"]:
                cmd = self.keeper.update(route_t_s, x, y, leg)
                if cmd.eas_mps is not None:
                    self.speeds.append((t_ms, cmd.eas_mps))


@dataclass
class Flight:
    world: World
    script: LuaScript
    shadow: Shadow
    release_ms: int | None
    arrival_route_s: float | None
    max_instructions: int
    max_memory_kb: float


def fly(
    inp: dict,
    origin: Origin,
    *,
    start_in_s: float = 600.0,
    wind_truth: tuple[float, float] | None = None,
    keeper_wind: tuple[float, float] = (0.0, 0.0),
    tas_scale: float = 1.0,
    until_s: float | None = None,
    gps_out: tuple[float, float] | None = None,
    start_params: dict | None = None,
    params: dict | None = None,
    events: dict | None = None,
    count: bool = False,
    script_text: str | None = None,
    radius_wobble_m: float = 4.0,
) -> Flight:
    """Fly the script and the shadow side by side. The aircraft starts on its hold circle, opposite
    the gate; the start t0 is `start_in_s` after boot (UTC boot time fixed). `wind_truth`: the wind
    on the hold (default: the forecast); `keeper_wind`: the wind on the route (the forecast is calm
    along it in these tests: an error the keeper answers); `tas_scale`: the vehicle flies this x the
    commanded TAS (a pitot error); `gps_out`: (from, to) boot seconds without a GPS fix; `events`:
    {boot s: callable(world)}."""
    frame = Frame(origin)
    utc0 = 1_767_225_600.0
    w = World(frame, gps_utc0_s=utc0, nav=inp["hold_seq"])
    w.params.update(start_params if start_params is not None else onboard.start_params(utc0 + start_in_s))
    w.params.update({"AIRSPEED_MIN": inp["airspeed_min"], "AIRSPEED_MAX": inp["airspeed_max"]})
    w.params.update(params or {})
    text = script_text or onboard.script_text(inp)
    script = LuaScript(text, w)
    shadow = Shadow(inp)
    t0_boot_s = start_params and (onboard.start_utc_s(start_params) - utc0)
    h = inp["hold"]
    wind = np.array(wind_truth if wind_truth is not None else (h["wx"], h["wy"]), dtype=float)
    k = inp["eas2tas_hold"]
    eas = inp["nominal_tas_mps"] / k
    # on the circle opposite the gate
    gb = math.atan2(h["gx"] - h["cx"], h["gy"] - h["cy"])
    b = gb + math.pi
    kxy = [frame.xy(la, lo) for la, lo in zip(inp["keeper"]["lat_e7"], inp["keeper"]["lng_e7"], strict=True)]
    seqs = inp["keeper"]["seqs"]
    leg_eas = inp["keeper"]["leg_eas_mps"]
    before = inp["keeper"]["before_m"]
    pos = None
    released_ms = None
    arrival = None
    max_n, max_mem = 0, 0.0
    end_ms = int(1000 * (until_s if until_s is not None else start_in_s + inp["arrival_s"] + 60))
    seq_i = 0
    events = dict(events or {})
    while w.t_ms <= end_ms:
        t = w.t_ms / 1000.0
        for at in [a for a in events if a <= t]:
            events.pop(at)(w)
        w.fix = 0 if gps_out and gps_out[0] <= t < gps_out[1] else 3
        # the state now
        if pos is None:  # on the hold
            r = h["r"] + radius_wobble_m * math.sin(t / 7.0)
            x, y = h["cx"] + r * math.sin(b), h["cy"] + r * math.cos(b)
            track = b + h["dir"] * 0.5 * math.pi
            ux, uy = math.sin(track), math.cos(track)
            tas = eas * k * tas_scale
            along = wind[0] * ux + wind[1] * uy
            cross = wind[0] * uy - wind[1] * ux
            g = math.sqrt(max(tas * tas - cross * cross, 1e-9)) + along
            ve, vn = g * ux, g * uy
        else:
            x, y = pos
            tgt = np.array(kxy[seq_i]) if seq_i < len(kxy) else None
            d = (tgt - pos) if tgt is not None else np.array([1.0, 0.0])
            u_ = d / max(np.linalg.norm(d), 1e-9)
            g = eas * k * tas_scale + float(np.dot(keeper_wind, u_))
            ve, vn = g * u_[0], g * u_[1]
        w.lat_e7, w.lng_e7 = frame.loc(x, y)
        w.ve, w.vn = ve, vn
        # both ground stations see the same state (the shadow: GLOBAL_POSITION_INT's rounding)
        xs, ys = frame.xy(w.lat_e7, w.lng_e7)
        n = script.step(count=count)
        max_n = max(max_n, n)
        if w.fix >= 3 and start_params is None:
            shadow.update(w.t_ms, t - start_in_s, xs, ys, ve, vn, w.nav, kxy)
        elif w.fix >= 3 and t0_boot_s is not None:
            shadow.update(w.t_ms, t - t0_boot_s, xs, ys, ve, vn, w.nav, kxy)
        # the vehicle answers the commands
        for tm, v in w.speeds:
            if tm == w.t_ms:
                eas = v
        if released_ms is None and any(tm == w.t_ms for tm, _ in w.jumps):
            released_ms = w.t_ms
            # release item: fly straight from here to S (ArduPlane: DO_CHANGE_SPEED then NAV to S)
            pos = np.array([x, y], dtype=float)
            w.nav = seqs[0]
            eas = leg_eas[0]
            seq_i = 0
        dt = DT_MS / 1000.0
        if pos is None:
            b += h["dir"] * g * dt / (h["r"] + radius_wobble_m * math.sin(t / 7.0))
        else:
            pos = pos + np.array([ve, vn]) * dt
            if seq_i < len(kxy):
                dist = float(np.linalg.norm(np.array(kxy[seq_i]) - pos))
                reach = max(before[seq_i], 2.0 * g * dt) if seq_i < len(kxy) - 1 else inp["target_radius_m"]
                if dist <= reach:
                    if seq_i == len(kxy) - 1:
                        if arrival is None:
                            arrival = t + dt - (t0_boot_s if t0_boot_s is not None else start_in_s)
                    else:
                        seq_i += 1
                        w.nav = seqs[seq_i]
                        eas = leg_eas[seq_i - 1]  # the mission's speed item before this waypoint
        w.t_ms += DT_MS
    return Flight(w, script, shadow, released_ms, arrival, max_n, max_mem)
