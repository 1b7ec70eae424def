"""The operation: launch, hold capture, release at the gate, schedule keeping and the separation
monitor, for every vehicle at once, on the vehicles' common clock (GPS UTC, `clock`).

    result = run_fleet(fleet, links, FleetOptions(keep_schedule=True), hooks=None, display=print_lines)

Per vehicle the phases are: `ground` (in AUTO, not armed) → `takeoff` (armed: the takeoff item and
the climb to the hold follow by themselves) → `hold` (circling its hold; `captured` once it has flown
along the circle for ESTABLISHED_S) → `released` (the ground station jumped the mission to the release
item at the gate) → `route` → `arrived` (inside the target's acceptance radius; the end loiter
follows by itself). Vehicles are armed one after the other, each when the previous one has captured
its hold (neighbouring climb-outs are not deconflicted with each other). When every vehicle has
captured, the common route start t0 (UTC) is fixed so that the earliest gate (t0 less the longest
run-in) comes `hold_laps` laps after the latest capture, or is the schedules' `start_time_utc` when the
mission was written with one. The phase lock
(`release.ReleaseController`) then steers each vehicle's airspeed so that it passes its gate at
t0 − run-in, and releases it there; after the release the keeper (`keeper.ScheduleKeeper`) trims its
airspeed to the schedule.

Contingencies, each with a safe default (docs/howto/execute.md):
- **release missed** (the gate passage came more than `max_release_error_s` off its time, or the
  vehicle was not released `release_missed_laps` laps after its gate time): the vehicle is *not*
  released late — it keeps circling its hold (deconflicted for the whole operation), so it never flies
  its route into another's timed slot; the others carry on.
- **link silent** longer than `link_lost_s` (wall time): the vehicle is reported lost and taken out
  of the common clock and the monitor; what it does then is its own failsafe's (FS_GCS_ENABL,
  FS_LONG_ACTN read at pre-flight; ArduPlane's default 0 = off: it flies its mission on, a held
  vehicle keeps holding). If the link comes back the ground station takes the vehicle up again.
- **predicted breach**: the monitor's predicted closest approach within `predict_s` under the
  separation limit of that time (D before the phase switch, d after) is reported once per pair and
  episode; with `on_breach="loiter"` the later-scheduled vehicle of the pair is put in LOITER.
- **operator abort** (`abort()`, Ctrl-C in `cmpio execute`): vehicles not yet armed stay on the ground;
  vehicles taking off or holding stay in AUTO (they climb to and circle their own, deconflicted
  holds); released vehicles are put in LOITER where they are (each circles its current place; none
  flies on into the slots of the others, which stop too); arrived ones keep their end loiter.

Simulator-only work (SITL's clock rate around a release, serving terrain) goes through `hooks`, so
this module is the same for SITL and real vehicles.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from flightsim.groundstation.clock import VehicleClock
from flightsim.groundstation.fleet_plan import FleetPlan, UavPlan
from flightsim.groundstation.keeper import ScheduleKeeper
from flightsim.groundstation.link import MAV, MODE_NAMES, PLANE_MODES, LinkError, VehicleLink
from flightsim.groundstation.monitor import Fix, PairState, nearest, pair_states
from flightsim.groundstation.preflight import compare_mission
from flightsim.groundstation.release import ESTABLISHED_S, ReleaseController, along_hold_circle
from planner.world.geodesy import geodetic_to_local

RELEASE_RESEND_S = 0.3  # vehicle seconds without the jump before the release is sent again
SPEED_DEADBAND_MPS = 0.05  # the phase lock's EAS commands: smaller changes are not sent ...
SPEED_REFRESH_S = 2.0  # ... unless this long (vehicle time) has passed since the last one
SAMPLE_COLUMNS = 14  # utc, lat, lon, alt, roll, pitch, yaw, airspeed, groundspeed, throttle, vn, ve, vd, seq


def to_earliest_gate_s(plans, laps: float) -> float:
    """From the last hold capture to the earliest gate when `laps` laps of the slowest hold lie between
    them, and on to the common route start t0 (plus the longest run-in): the laps are counted to the
    gates, t0 less each run-in, not to t0 (counted to t0, a run-in of several laps, mission.hold lengthens
    it up to 6 x run_in_m, ate the phase lock's room). `plans`: the UAVs' FleetPlan entries."""
    return max(p.run_in_s for p in plans) + laps * max(p.lap_s for p in plans)


@dataclass(frozen=True)
class FleetOptions:
    keep_schedule: bool = True
    hold_laps: float = 6.0  # laps between the last capture and the earliest gate: room to shift any phase
    loiter_check_s: float = 120.0  # the end loiters are watched this long after the last arrival
    max_release_error_s: float = 3.0  # a gate passage further off its time is not released
    release_missed_laps: float = 2.0  # not released this many laps after its gate time: kept holding
    link_lost_s: float = 20.0  # wall seconds of silence after which a vehicle is reported lost
    predict_s: float = 60.0  # the monitor's prediction horizon
    on_breach: str = "warn"  # or "loiter"
    max_duration_s: float | None = None  # vehicle seconds from the first launch (None: from the schedules)
    max_wall_s: float = math.inf
    start_time_utc_s: float | None = None  # t0 given (else fixed when all have captured)
    onboard: bool = False  # the vehicles' own scripts release and keep (cmpio mission --onboard): only watch
    quiet_after_launch: bool = False  # on-board timing: after the last launch nothing more is sent (a link cut)


class FleetHooks:
    """Simulator-only additions (SITL): called with the vehicle after each of its messages and positions,
    and (`links_opened`, by `execute`) with the links as soon as they are open."""

    def links_opened(self, links: dict[str, VehicleLink]) -> None:
        pass

    def message(self, v: FleetVehicle, msg) -> None:
        pass

    def position(self, v: FleetVehicle) -> None:
        pass


@dataclass
class FleetVehicle:
    plan: UavPlan
    link: VehicleLink
    origin: object
    clock: VehicleClock = field(default_factory=VehicleClock)
    rows: list = field(default_factory=list)
    events: list = field(default_factory=list)  # (utc_s, text)
    phase: str = "ground"
    failure: str | None = None
    seq: int = 0
    mode: int | None = None
    armed: bool = False
    utc_s: float | None = None  # of the last position
    fix: Fix | None = None
    att: tuple = (math.nan, math.nan, math.nan)
    hud: tuple = (math.nan, math.nan, math.nan)
    captured_at: float | None = None
    along_since: float | None = None
    controller: ReleaseController | None = None
    keeper: ScheduleKeeper | None = None
    released_at: float | None = None  # UTC the release was sent
    jumped_at: float | None = None  # UTC the vehicle left its hold item
    release_latency_s: float | None = None
    release_sent_s: float = math.inf
    arrived_at: float | None = None
    held: bool = False  # release missed: kept on its hold
    lost: bool = False
    lost_events: int = 0
    last_eas: float = -math.inf
    last_eas_s: float = -math.inf
    lateness_s: float | None = None
    t0: float | None = None
    loitering: bool = False  # put in LOITER by the ground station
    failsafe: dict = field(default_factory=dict)  # the vehicle's FS_* parameters, read at pre-flight
    boot_ms: int = 0  # the last time_boot_ms heard (a smaller one: the vehicle rebooted)
    recheck: bool = False  # rebooted on the ground: its mission is read back again before its launch
    armed_at: float | None = None  # UTC of the last position before the ground station armed it

    @property
    def name(self) -> str:
        return self.plan.name

    def event(self, text: str) -> None:
        self.events.append((self.utc_s, text))

    @property
    def done(self) -> bool:
        return self.arrived_at is not None or self.held or self.failure is not None or self.loitering

    def samples(self, since_utc_s: float | None = None) -> dict[str, np.ndarray]:
        """The telemetry rows as columns; with `since_utc_s` only those from that instant on."""
        a = np.array(self.rows, dtype=float).reshape(-1, SAMPLE_COLUMNS)
        if since_utc_s is not None:
            a = a[a[:, 0] >= since_utc_s]
        return {
            "utc_s": a[:, 0],
            "lla": a[:, 1:4],
            "att_rad": a[:, 4:7],
            "airspeed_mps": a[:, 7],
            "groundspeed_mps": a[:, 8],
            "throttle": a[:, 9],
            "v_ned_mps": a[:, 10:13],
            "wp_seq": a[:, 13].astype(int),
        }


@dataclass
class FleetResult:
    t0_utc_s: float | None
    vehicles: list[FleetVehicle]
    breaches: list[dict]
    aborted: bool
    ended: str  # why the loop ended

    def summary(self) -> dict:
        out = {}
        for v in self.vehicles:
            c = v.controller
            out[v.name] = {
                "phase": v.phase,
                "failure": v.failure,
                "captured_utc_s": v.captured_at,
                "released_utc_s": v.released_at,
                "release_error_s": None if c is None else c.release_error_s,
                "release_latency_s": v.release_latency_s,
                "arrived_utc_s": v.arrived_at,
                "held": v.held,
                "link_lost_events": v.lost_events,
                "put_in_loiter": v.loitering,
                "events": [[None if t is None else round(t, 3), e] for t, e in v.events],
            }
        return out


class Fleet:
    """The loop of `run_fleet`, with `abort()` callable from a signal handler."""

    def __init__(
        self,
        fleet: FleetPlan,
        links: dict[str, VehicleLink],
        options: FleetOptions,
        hooks: FleetHooks | None = None,
        display=None,
    ) -> None:
        self.fleet = fleet
        self.opt = options
        self.hooks = hooks or FleetHooks()
        self.display = display
        self.vehicles = [FleetVehicle(u, links[u.name], fleet.scenario.origin) for u in fleet.uavs]
        self.t0: float | None = options.start_time_utc_s
        self.breaches: list[dict] = []
        self._breach_open: set[tuple[str, str]] = set()
        self._abort = False
        self.aborted = False
        for v in self.vehicles:
            v.link.observers.append(lambda msg, wall, v=v: self._observe(v, msg))
            # the keeper measures every vehicle's lateness; it steers only with keep_schedule
            p = v.plan
            v.keeper = ScheduleKeeper(
                p.keeper_waypoints_xy_m,
                p.keeper_eta_s,
                p.keeper_leg_eas_mps,
                p.arrival_s,
                p.eas_range_mps,
                reached_before_m=p.keeper_reached_before_m,
            )

    def abort(self) -> None:
        self._abort = True

    # ------------------------------------------------------------ messages

    def _observe(self, v: FleetVehicle, msg) -> None:
        typ = msg.get_type()
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None:
            if boot_ms + 2000 < v.boot_ms:
                self._rebooted(v)
            v.boot_ms = boot_ms
        if typ == "SYSTEM_TIME":
            v.clock.system_time(msg.time_unix_usec, msg.time_boot_ms)
        elif typ == "GLOBAL_POSITION_INT":
            utc = v.clock.utc(msg.time_boot_ms)
            if utc is None:
                return
            if v.utc_s is not None and utc <= v.utc_s:
                return  # a duplicate or reordered packet (a router, a lossy relay)
            v.utc_s = utc
            lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0
            v.rows.append((utc, lat, lon, alt, *v.att, *v.hud, msg.vx / 100, msg.vy / 100, msg.vz / 100, v.seq))
            x, y, z = geodetic_to_local(v.origin, np.array([[lat, lon, alt]]))[0]
            vel = (msg.vy / 100, msg.vx / 100, -msg.vz / 100)
            v.fix = Fix(utc, (float(x), float(y), float(z)), vel, _turn_rate(v.fix, utc, vel))
            if v.lost:
                v.lost = False
                v.event("link back: the ground station takes the vehicle up again")
            self._navigate(v)
            self.hooks.position(v)
        elif typ == "ATTITUDE":
            v.att = (msg.roll, msg.pitch, msg.yaw)
        elif typ == "VFR_HUD":
            v.hud = (msg.airspeed, msg.groundspeed, msg.throttle / 100.0)
        elif typ == "NAMED_VALUE_FLOAT" and msg.name == "CMT_LATE":
            v.lateness_s = float(msg.value)  # the on-board script's own lateness
        elif typ == "MISSION_CURRENT":
            if msg.seq != v.seq:
                v.event(f"mission item {msg.seq}")
                if self.opt.onboard and v.seq == v.plan.hold_seq and msg.seq > v.plan.hold_seq:
                    v.released_at = v.utc_s  # the script released it
                    v.event("released by its on-board script")
                if v.seq == v.plan.hold_seq and msg.seq > v.plan.hold_seq and v.released_at is not None:
                    v.jumped_at = v.utc_s
                    v.release_latency_s = None if v.utc_s is None else v.utc_s - v.released_at
                    v.phase = "route"
            v.seq = msg.seq
        elif typ == "MISSION_ITEM_REACHED":
            v.event(f"reached item {msg.seq}")
        elif typ == "STATUSTEXT":
            v.event(f"statustext: {msg.text}")
        elif typ == "HEARTBEAT":
            armed = bool(msg.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
            if msg.custom_mode != v.mode:
                if v.mode is not None:
                    v.event(f"mode {MODE_NAMES.get(msg.custom_mode, msg.custom_mode)}")
                v.mode = msg.custom_mode
            if (
                v.armed
                and armed
                and msg.custom_mode != PLANE_MODES["AUTO"]
                and not v.loitering
                and v.arrived_at is None
                and v.failure is None
            ):
                v.failure = (
                    f"{v.name}: left AUTO for {MODE_NAMES.get(msg.custom_mode, msg.custom_mode)} "
                    "(a failsafe or the pilot); the ground station no longer times it"
                )
                v.event(v.failure)
            if v.armed and not armed and v.arrived_at is None and v.failure is None:
                v.failure = f"{v.name}: disarmed in flight phase {v.phase}"
                v.event(v.failure)
        self.hooks.message(v, msg)

    # ------------------------------------------------------------ per vehicle

    def _navigate(self, v: FleetVehicle) -> None:
        p, f = v.plan, v.fix
        x, y = f.xyz_m[0], f.xyz_m[1]
        ve, vn = f.v_enu_mps[0], f.v_enu_mps[1]
        gs = math.hypot(ve, vn)
        if v.armed and v.phase == "takeoff" and v.seq >= p.hold_seq:
            v.phase = "hold"
        if v.phase == "hold" and v.captured_at is None and v.seq == p.hold_seq:
            if along_hold_circle(p.hold, x, y, ve, vn):
                if v.along_since is None:
                    v.along_since = v.utc_s
                elif v.utc_s - v.along_since >= ESTABLISHED_S:
                    v.captured_at = v.utc_s
                    v.event(f"hold captured: along its circle for {ESTABLISHED_S:g} s")
            else:
                v.along_since = None
        if v.lost or v.failure is not None or v.loitering or self.aborted:
            return  # after an abort the ground station commands nothing more
        t = None if self.t0 is None else v.utc_s - self.t0  # route time
        if self.opt.onboard:
            self._watch_onboard(v, t, x, y)
            return
        if v.controller is not None and v.phase == "hold" and v.seq == p.hold_seq and not v.held:
            self._hold(v, t, x, y, gs)
        elif v.released_at is not None and v.seq == p.hold_seq and v.utc_s - v.release_sent_s > RELEASE_RESEND_S:
            v.link.set_current(p.release_seq)  # the jump was lost or not taken yet: ask again
            v.release_sent_s = v.utc_s
            v.event("release sent again (the vehicle was still holding)")
        if v.released_at is not None and v.seq > p.keeper_seqs[0] and v.arrived_at is None and t is not None:
            leg = next((i for i, s in enumerate(p.keeper_seqs) if s >= v.seq), len(p.keeper_seqs))
            cmd = v.keeper.update(t, x, y, leg)
            v.lateness_s = v.keeper.lateness_s
            if self.opt.keep_schedule and cmd.eas_mps is not None:
                v.link.command_airspeed(cmd.eas_mps)
        self._arrival(v, x, y)

    def _arrival(self, v: FleetVehicle, x: float, y: float) -> None:
        """Arrived: the first fix inside the target's acceptance radius after the release."""
        tx, ty = v.plan.target_xy_m
        if v.arrived_at is None and v.released_at is not None and math.hypot(x - tx, y - ty) <= v.plan.target_radius_m:
            v.arrived_at = v.utc_s
            v.phase = "arrived"
            v.event("arrived at the target")

    def _watch_onboard(self, v: FleetVehicle, t: float | None, x: float, y: float) -> None:
        """On-board timing: the script releases and keeps; the ground station only records (and measures
        the lateness for the monitor with the keeper, whose commands are not sent)."""
        p = v.plan
        if v.released_at is not None and v.arrived_at is None and t is not None and v.seq > p.keeper_seqs[0]:
            leg = next((i for i, s in enumerate(p.keeper_seqs) if s >= v.seq), len(p.keeper_seqs))
            v.keeper.update(t, x, y, leg)
        if (
            t is not None
            and v.phase == "hold"
            and not v.held
            and t > -p.run_in_s + self.opt.release_missed_laps * p.lap_s
        ):
            v.held = True
            v.event("still holding 2 laps after its gate time: its on-board script keeps it on the hold")
        self._arrival(v, x, y)

    def _hold(self, v: FleetVehicle, t: float, x: float, y: float, gs: float) -> None:
        p = v.plan
        gate_t = -p.run_in_s
        if t > gate_t + self.opt.release_missed_laps * p.lap_s:
            v.held = True
            v.event(
                f"release missed: not released {self.opt.release_missed_laps:g} laps after its gate time; "
                "kept circling its hold (it does not fly its route late into the others' slots)"
            )
            return
        cmd = v.controller.update(t, x, y, gs)
        if v.controller.laps_left is not None:
            v.lateness_s = None  # the phase lock works on it; lateness is the release's
        if cmd.speed_tas_mps is not None:
            lo, hi = p.hold_eas_limits_mps()
            eas = min(max(round(cmd.speed_tas_mps / p.eas2tas_hold, 2), lo), hi)
            if abs(eas - v.last_eas) >= SPEED_DEADBAND_MPS or v.utc_s - v.last_eas_s >= SPEED_REFRESH_S:
                v.link.command_airspeed(eas)
                v.last_eas, v.last_eas_s = eas, v.utc_s
        if cmd.release:
            err = v.controller.release_error_s
            if abs(err) > self.opt.max_release_error_s:
                v.held = True
                v.event(
                    f"release refused: the gate passage is {err:+.2f} s off its time (limit "
                    f"±{self.opt.max_release_error_s:g} s); kept circling its hold"
                )
                return
            v.link.set_current(p.release_seq)
            v.released_at = v.release_sent_s = v.utc_s
            v.phase = "released"
            v.lateness_s = err
            v.event(f"released (predicted gate error {err:+.2f} s)")

    # ------------------------------------------------------------ the fleet

    def _rebooted(self, v: FleetVehicle) -> None:
        v.clock = VehicleClock()  # its boot clock starts again: UTC only from its next SYSTEM_TIME
        v.utc_s = None
        if v.armed:
            v.failure = (
                f"{v.name}: the vehicle rebooted in flight (phase {v.phase}); the ground station no longer times it"
            )
            v.event(v.failure)
        else:
            v.recheck = True
            v.event("rebooted on the ground: its mission is read back again before its launch")

    def _recheck_rebooted(self) -> None:
        """A vehicle that rebooted before its launch keeps its parameters and mission (ArduPilot stores
        both); they are read back again, and a difference keeps it on the ground."""
        for v in self.vehicles:
            if not v.recheck:
                continue
            v.recheck = False
            try:
                verdict = compare_mission(v.plan, v.link.download())
            except LinkError as err:
                verdict = str(err)
            if verdict != "ok":
                v.failure = f"{v.name}: after its reboot on the ground, mission: {verdict}; not launched"
                v.event(v.failure)
            else:
                v.event("after its reboot the mission reads back as the file's: still go")

    def _launch_next(self) -> None:
        for i, v in enumerate(self.vehicles):
            if v.armed or v.failure is not None:
                continue
            if i > 0:
                prev = self.vehicles[i - 1]
                if prev.captured_at is None and prev.failure is None:
                    return
            v.link.set_mode("AUTO")
            result = v.link.arm()
            if result != 0:
                v.failure = f"{v.name}: the vehicle refused to arm (COMMAND_ACK result {result}); not launched"
                v.event(v.failure)
                continue
            v.armed = True
            v.armed_at = v.utc_s
            v.phase = "takeoff"
            v.event("armed in AUTO: takeoff")
            if self.opt.quiet_after_launch and all(w.armed or w.failure for w in self.vehicles):
                v.link.hub.quiet = True
                for w in self.vehicles:
                    w.event("the ground station sends nothing more (--quiet-after-launch): only listens")
            return

    def _fix_t0(self) -> None:
        live = [v for v in self.vehicles if v.failure is None]
        if self.t0 is None and live and all(v.captured_at is not None for v in live):
            self.t0 = max(v.utc_s for v in live) + to_earliest_gate_s([v.plan for v in live], self.opt.hold_laps)
        if self.t0 is not None and not self.opt.onboard:
            for v in self.vehicles:
                if v.controller is None and v.captured_at is not None and v.failure is None:
                    p = v.plan
                    v.t0 = self.t0
                    v.controller = ReleaseController(
                        p.hold, -p.run_in_s, p.nominal_tas_mps, p.min_tas_mps, p.max_tas_mps
                    )
                    v.event(f"route start t0 = UTC {self.t0:.2f} s")

    def _watch_links(self) -> None:
        for v in self.vehicles:
            if not v.lost and v.armed and v.link.link_age_s() > self.opt.link_lost_s:
                v.lost = True
                v.lost_events += 1
                v.event(f"link lost: silent for {v.link.link_age_s():.0f} s (wall); {failsafe_text(v.failsafe)}")

    def _monitor(self) -> list[PairState]:
        fixes = {v.name: self._predictable(v) for v in self.vehicles if v.fix is not None and not v.lost and v.armed}
        now, pairs = pair_states(fixes, self.opt.predict_s)
        if now is None or self.t0 is None:
            return pairs
        limit = self.fleet.separation_limit_m(now - self.t0)
        for ps in pairs:
            key = (ps.a, ps.b)
            if ps.closest_m < limit:
                if key not in self._breach_open:
                    self._breach_open.add(key)
                    rec = {
                        "utc_s": round(now, 3),
                        "route_t_s": round(now - self.t0, 2),
                        "a": ps.a,
                        "b": ps.b,
                        "distance_m": round(ps.distance_m, 1),
                        "predicted_closest_m": round(ps.closest_m, 1),
                        "in_s": round(ps.in_s, 1),
                        "limit_m": limit,
                        "action": self.opt.on_breach,
                    }
                    self.breaches.append(rec)
                    for v in self.vehicles:
                        if v.name in key:
                            v.event(
                                f"separation warning: {ps.a}-{ps.b} predicted {ps.closest_m:.0f} m in "
                                f"{ps.in_s:.0f} s (limit {limit:.0f} m), now {ps.distance_m:.0f} m"
                            )
                    if self.opt.on_breach == "loiter" and not self.vehicles[0].link.hub.quiet:
                        later = max(
                            (v for v in self.vehicles if v.name in key and v.released_at is not None),
                            key=lambda v: v.plan.arrival_s,
                            default=None,
                        )
                        if later is not None and not later.loitering:
                            later.link.set_mode("LOITER")
                            later.loitering = True
                            later.event("put in LOITER where it is (predicted separation breach)")
            elif ps.closest_m > 1.1 * limit:
                self._breach_open.discard(key)
        return pairs

    def _predictable(self, v: FleetVehicle) -> Fix:
        """The vehicle's fix, with its planned path ahead while it flies its route (monitor.ahead)."""
        k = v.keeper
        on_route = v.released_at is not None and v.arrived_at is None and not v.loitering and self.t0 is not None
        if not on_route or k.lateness_s is None or v.lost:
            return v.fix
        tau = v.fix.utc_s - self.t0 - k.lateness_s  # its place on the schedule's clock
        return replace(v.fix, plan=(k.eta, k.p), tau_s=tau)

    def _do_abort(self) -> None:
        self.aborted = True  # from here on no release, no speed command (_navigate)
        self.vehicles[0].link.hub.quiet = False  # the operator's abort is sent even after --quiet-after-launch
        for v in self.vehicles:
            if not v.armed:
                v.event("operator abort: not launched")
            elif v.released_at is not None and v.arrived_at is None and not v.loitering:
                v.link.set_mode("LOITER")
                v.loitering = True
                v.event("operator abort: put in LOITER where it is")
            else:
                v.event(f"operator abort: left in AUTO ({v.phase}: it circles its own hold or end loiter)")
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:  # let the mode changes go out and their heartbeats come back
            self.vehicles[0].link.hub.pump()
            time.sleep(0.01)

    def max_duration_s(self) -> float:
        if self.opt.max_duration_s is not None:
            return self.opt.max_duration_s
        horizon = max(u.arrival_s for u in self.fleet.uavs)
        hold = to_earliest_gate_s(self.fleet.uavs, self.opt.hold_laps + 3)
        return 300.0 * len(self.vehicles) + hold + 1.5 * horizon + self.opt.loiter_check_s

    def run(self) -> FleetResult:
        hub = self.vehicles[0].link.hub
        wall_end = time.monotonic() + self.opt.max_wall_s
        start_utc: float | None = None
        last_ui = -math.inf
        pairs: list[PairState] = []
        ended = ""
        while True:
            if not hub.pump():
                time.sleep(0.002)
            if self._abort:
                self._do_abort()
                ended = "operator abort"
                break
            self._recheck_rebooted()
            self._launch_next()
            if start_utc is None:
                start_utc = next((v.utc_s for v in self.vehicles if v.armed and v.utc_s is not None), None)
            self._fix_t0()
            self._watch_links()
            if time.monotonic() - last_ui >= 1.0:
                pairs = self._monitor()
                if self.display is not None:
                    self.display(self.status_lines(pairs))
                last_ui = time.monotonic()
            live = [v for v in self.vehicles if not v.lost and v.utc_s is not None]
            now = min((v.utc_s for v in live), default=None)
            if now is not None and all(v.done or v.lost for v in self.vehicles):
                last = max((v.arrived_at for v in self.vehicles if v.arrived_at is not None), default=now)
                if now >= last + self.opt.loiter_check_s:
                    ended = "every vehicle done"
                    break
            if all(v.done or v.lost for v in self.vehicles) and all(v.lost or v.failure for v in self.vehicles):
                ended = "no vehicle left to fly"
                break
            if start_utc is not None and now is not None and now - start_utc > self.max_duration_s():
                for v in self.vehicles:
                    if not v.done:
                        v.failure = f"{v.name}: not arrived {self.max_duration_s():.0f} s after the first launch"
                        v.event(v.failure)
                ended = "time limit"
                break
            if time.monotonic() > wall_end:
                for v in self.vehicles:
                    if not v.done:
                        v.failure = f"{v.name}: stopped after {self.opt.max_wall_s:.0f} s of wall time"
                ended = "wall-time limit"
                break
        for v in self.vehicles:
            if v.lost and v.arrived_at is None and v.failure is None:
                v.failure = f"{v.name}: link lost (phase {v.phase}); not seen to arrive"
        return FleetResult(self.t0, self.vehicles, self.breaches, self.aborted, ended)

    def status_lines(self, pairs: list[PairState]) -> list[str]:
        """One line per UAV (phase, lateness, nearest UAV, link age) and one for the operation."""
        lines = []
        for v in self.vehicles:
            other, dist = nearest(pairs, v.name)
            late = "-" if v.lateness_s is None else f"{v.lateness_s:+.1f} s"
            if v.controller is not None and v.released_at is None and v.controller.laps_left is not None:
                late = f"{v.controller.laps_left} laps to gate"
            state = v.phase + (" HELD" if v.held else "") + (" LOST" if v.lost else "") + (" FAIL" if v.failure else "")
            near = "-" if other is None else f"{other} {dist:.0f} m"
            lines.append(f"{v.name:<8} {state:<16} {late:>16}  nearest {near:<14} link {v.link.link_age_s():5.1f} s")
        ref = min((v.utc_s for v in self.vehicles if v.utc_s is not None and not v.lost), default=None)
        arrived = sum(v.arrived_at is not None for v in self.vehicles)
        when = "t0 not fixed yet" if self.t0 is None or ref is None else f"route time {ref - self.t0:+.1f} s"
        lines.append(f"{when}; arrived {arrived}/{len(self.vehicles)}")
        return lines


def failsafe_text(fs: dict) -> str:
    """What the vehicle does without its ground station, from its FS_* parameters (ArduPlane)."""
    enabled = fs.get("FS_GCS_ENABL")
    if enabled is None:
        return "its own failsafe decides now (FS_GCS_ENABL was not read)"
    if int(enabled) == 0:
        return (
            "its own failsafe decides now: FS_GCS_ENABL 0 (off), so it flies its mission on in AUTO (on its "
            "hold it keeps circling; released, it flies its files at the planned speeds)"
        )
    return (
        f"its own failsafe decides now: FS_GCS_ENABL {enabled:g}, FS_LONG_ACTN {fs.get('FS_LONG_ACTN')}, after "
        f"FS_LONG_TIMEOUT {fs.get('FS_LONG_TIMEOUT')} s (ArduPlane: FS_LONG_ACTN 0 continues AUTO, 1 RTL)"
    )


def _turn_rate(prev: Fix | None, utc_s: float, v_enu: tuple) -> float:
    """The course's rate of change since the previous fix, low-passed (rad/s, clockwise positive)."""
    if prev is None or not 0.0 < utc_s - prev.utc_s <= 2.0 or math.hypot(*v_enu[:2]) < 5.0:
        return 0.0 if prev is None else prev.turn_radps
    d = math.atan2(v_enu[0], v_enu[1]) - math.atan2(prev.v_enu_mps[0], prev.v_enu_mps[1])
    d = (d + math.pi) % (2 * math.pi) - math.pi
    rate = d / (utc_s - prev.utc_s)
    return prev.turn_radps + 0.3 * (rate - prev.turn_radps)


def run_fleet(fleet: FleetPlan, links: dict[str, VehicleLink], options: FleetOptions, hooks=None, display=None):
    return Fleet(fleet, links, options, hooks, display).run()
