"""Checks on the flown trajectories: arrival, spread, separation (eq 33), clearance, wind zones, errors.

All traces share one clock and one sample grid (the simulation's control rate; the SITL engine's
10 Hz grid), but may begin and end at different times (each UAV enters its hold at its own time), so
pairwise separation is evaluated at every common sample time, matched by time. The phase switch of eq 33 is at
`early_phase_fraction` x T, with T the planned common arrival time from the schedules (their
largest `arrival_time_s`), or the last flown arrival when no schedule gives one: separation >= D
(`early_separation_m`) before, >= d (`late_separation_m`) after.

Pass thresholds come from `scenario.flight` (spread, clearance, time in a wind zone) and
`scenario.cooperation` (D, d). Every violated threshold and every in-flight failure becomes one
readable sentence in `failures`, and its cause (one of CAUSES) the same place in `failure_causes`.

Every failure names the phase of the flight it happened in (`phase_of`: takeoff, hold, run-in,
route, end loiter, from the mission item flown and the arrival). Before the phase switch two UAVs
that are both still in their start phases (takeoff, hold, run-in) are also separated when they are
at least `stacked_minimum_m` (d) apart in height: the missions stack holds d + margins.separation_m
apart (mission.hold.Stacking, docs/phases.md), as they place them D + margins.separation_m apart
horizontally and the check asks for D.

Arrival error: with the UAVs' own planned arrivals (`planned_by_uav`, their schedules'
`arrival_time_s`), each UAV's arrival error is its flown arrival minus its planned one, and
|error| <= `flight.max_arrival_error_s` is a check. Arriving together (the spread) is not enough: a
wind the forecast missed delays every UAV alike, and the mission's timing is what the others (a
strike, a survey window) were told.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from flightsim.simulate import Trace
from mission.build import HOLD_SEQ, ROUTE_START_SEQ
from planner.world.scenario import Scenario

PHASES = ("takeoff", "hold", "run-in", "route", "end loiter")
START_PHASES = (0, 1, 2)  # takeoff, hold, run-in: indexes into PHASES


def phase_of(trace: Trace) -> np.ndarray:
    """(k,) index into PHASES of every sample: the mission item flown (MISSION_CURRENT) before the hold
    is the takeoff's, the hold's is the hold, the release item's and S's the run-in, the route's the
    route; from the arrival on, the end loiter. A flight that never flies the hold item (a bare route)
    is route until its arrival."""
    seq = np.asarray(trace.wp_seq)
    out = np.full(seq.shape, 3, dtype=np.int8)
    # A flight of cmpio's mission layout: released from its hold (JSBSim starts on it), or climbing out
    # of a takeoff into the hold item (SITL). A bare route (tests, replays) has no start phases.
    if trace.released_s is not None or (seq.size and seq[0] < HOLD_SEQ and (seq == HOLD_SEQ).any()):
        out[seq < HOLD_SEQ] = 0
        out[seq == HOLD_SEQ] = 1
        out[(seq > HOLD_SEQ) & (seq <= ROUTE_START_SEQ)] = 2
    if trace.arrival_time_s is not None:
        out[trace.t_s >= trace.arrival_time_s] = 4
    return out


def stacked_minimum_m(scenario: Scenario) -> float:
    """The least height between two stacked holds in flight: d (planned d + margins.separation_m)."""
    return scenario.cooperation.late_separation_m


def _phases_text(phases: np.ndarray, dt_s: float) -> str:
    """'hold 12.0 s, end loiter 3.0 s' for the samples given (indexes into PHASES)."""
    counts = np.bincount(phases.astype(int), minlength=len(PHASES))
    return ", ".join(f"{PHASES[k]} {c * dt_s:.1f} s" for k, c in enumerate(counts) if c)


@dataclass(frozen=True)
class ErrorStats:
    mean_abs: float | None
    rms: float | None
    max_abs: float | None

    @classmethod
    def of(cls, values: np.ndarray) -> ErrorStats:
        v = values[np.isfinite(values)]
        if v.size == 0:
            return cls(None, None, None)
        return cls(float(np.mean(np.abs(v))), float(np.sqrt(np.mean(v * v))), float(np.max(np.abs(v))))

    def as_dict(self) -> dict:
        return {"mean_abs": _r(self.mean_abs), "rms": _r(self.rms), "max_abs": _r(self.max_abs)}


@dataclass(frozen=True)
class UavResult:
    name: str
    arrival_time_s: float | None
    reached_target: bool
    min_clearance_m: float
    time_in_wind_zones_s: tuple[float, ...]  # per scenario wind zone
    xtrack: ErrorStats
    altitude: ErrorStats
    airspeed: ErrorStats
    failure: str | None
    planned_arrival_s: float | None = None  # the UAV's schedule's arrival_time_s
    arrival_error_s: float | None = None  # flown - planned


# What a failed check is about (the Monte Carlo report counts failures by these).
CAUSES = ("separation", "clearance", "wind zone", "arrival error", "spread", "other")


@dataclass(frozen=True)
class PairResult:
    a: str
    b: str
    min_early_m: float | None  # None: no common instant in that phase
    min_late_m: float | None


@dataclass(frozen=True)
class FlightResult:
    uavs: tuple[UavResult, ...]
    pairs: tuple[PairResult, ...]
    arrival_spread_s: float | None
    phase_switch_s: float
    reference_time_s: float
    reference_source: str  # "schedule" or "last arrival"
    failures: tuple[str, ...]
    failure_causes: tuple[str, ...] = field(default=())  # one of CAUSES per failure

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def min_separation_m(self) -> float | None:
        vals = [v for p in self.pairs for v in (p.min_early_m, p.min_late_m) if v is not None]
        return min(vals) if vals else None


def _r(x: float | None, nd: int = 3) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


def check_flight(
    traces: list[Trace],
    scenario: Scenario,
    planned_arrival_s: float | None,
    planned_by_uav: dict[str, float] | None = None,
) -> FlightResult:
    fl, coop = scenario.flight, scenario.cooperation
    failures: list[str] = []
    causes: list[str] = []

    def fail(cause: str, sentence: str) -> None:
        failures.append(sentence)
        causes.append(cause)

    planned_by_uav = planned_by_uav or {}
    uavs = []
    phases = {tr.name: phase_of(tr) for tr in traces}
    for tr in traces:
        dt = float(np.median(np.diff(tr.t_s))) if tr.t_s.size > 1 else 0.0
        airborne = tr.t_s >= tr.airborne_from_s
        clearance = (tr.xyz_m[:, 2] - tr.terrain_m)[airborne]
        min_clear = float(clearance.min()) if clearance.size else math.nan
        clear_phase = PHASES[int(phases[tr.name][airborne][int(np.argmin(clearance))])] if clearance.size else ""
        t_zone = (
            tuple(float(v) for v in tr.inside.sum(axis=0) * dt)
            if tr.inside.size
            else tuple(0.0 for _ in scenario.wind_zones)
        )
        planned = planned_by_uav.get(tr.name)
        error = None if planned is None or tr.arrival_time_s is None else tr.arrival_time_s - planned
        res = UavResult(
            name=tr.name,
            arrival_time_s=tr.arrival_time_s,
            reached_target=tr.reached_target,
            min_clearance_m=min_clear,
            time_in_wind_zones_s=t_zone,
            xtrack=ErrorStats.of(tr.xtrack_m),
            altitude=ErrorStats.of(tr.alt_err_m),
            airspeed=ErrorStats.of(tr.speed_err_mps),
            failure=tr.failure,
            planned_arrival_s=planned,
            arrival_error_s=error,
        )
        uavs.append(res)
        if tr.failure:
            fail("other", tr.failure)
        elif not tr.reached_target:
            fail("other", f"{tr.name}: did not reach its target")
        if math.isfinite(min_clear) and min_clear < fl.min_clearance_m:
            fail(
                "clearance",
                f"{tr.name}: terrain clearance {min_clear:.1f} m ({clear_phase}) is below the required "
                f"{fl.min_clearance_m:g} m",
            )
        for k, t in enumerate(t_zone):
            if t > fl.max_time_in_wind_zone_s:
                where = _phases_text(phases[tr.name][tr.inside[:, k]], dt)
                fail(
                    "wind zone",
                    f"{tr.name}: {t:.1f} s inside wind zone {k} ({where}; allowed {fl.max_time_in_wind_zone_s:g} s)",
                )
        if error is not None and abs(error) > fl.max_arrival_error_s:
            fail(
                "arrival error",
                f"{tr.name} arrived {abs(error):.2f} s {'late' if error > 0 else 'early'} "
                f"({tr.arrival_time_s:.1f} s against the planned {planned:.1f} s; allowed "
                f"{fl.max_arrival_error_s:g} s)",
            )

    arrivals = [u.arrival_time_s for u in uavs if u.arrival_time_s is not None]
    spread = max(arrivals) - min(arrivals) if len(arrivals) == len(uavs) and arrivals else None
    if spread is not None and spread > fl.max_arrival_spread_s:
        fail(
            "spread",
            f"arrival spread {spread:.2f} s exceeds the allowed {fl.max_arrival_spread_s:g} s "
            f"(" + ", ".join(f"{u.name} {u.arrival_time_s:.1f} s" for u in uavs) + ")",
        )

    if planned_arrival_s is not None:
        t_ref, source = planned_arrival_s, "schedule"
    else:
        t_ref = max(arrivals) if arrivals else max(float(tr.t_s[-1]) for tr in traces if tr.t_s.size)
        source = "last arrival"
    t_switch = coop.early_phase_fraction * t_ref

    step_m = stacked_minimum_m(scenario)
    pairs = []
    for ta, tb in itertools.combinations(traces, 2):
        ia, ib = _common_samples(ta.t_s, tb.t_s)
        d = np.linalg.norm(ta.xyz_m[ia] - tb.xyz_m[ib], axis=1)
        pa, pb = phases[ta.name][ia], phases[tb.name][ib]
        t_pair = ta.t_s[ia]
        early = t_pair < t_switch
        min_e = float(d[early].min()) if early.any() else None
        min_l = float(d[~early].min()) if (~early).any() else None
        pairs.append(PairResult(ta.name, tb.name, min_e, min_l))
        # stacked holds: both in their start phases and a level apart in height are separated too
        stacked = np.isin(pa, START_PHASES) & np.isin(pb, START_PHASES)
        stacked &= np.abs(ta.xyz_m[ia, 2] - tb.xyz_m[ib, 2]) >= step_m
        short_e = early & (d < coop.early_separation_m) & ~stacked
        if short_e.any():
            k = int(np.argmin(np.where(short_e, d, np.inf)))
            fail(
                "separation",
                f"{ta.name} ({PHASES[pa[k]]}) and {tb.name} ({PHASES[pb[k]]}) came within {d[k]:.0f} m at "
                f"t = {t_pair[k]:.1f} s, closer than D = {coop.early_separation_m:g} m (before {t_switch:.0f} s)"
                + (
                    f" and less than {step_m:g} m apart in height"
                    if pa[k] in START_PHASES and pb[k] in START_PHASES
                    else ""
                ),
            )
        if min_l is not None and min_l < coop.late_separation_m:
            k = int(np.argmin(np.where(~early, d, np.inf)))
            fail(
                "separation",
                f"{ta.name} ({PHASES[pa[k]]}) and {tb.name} ({PHASES[pb[k]]}) came within {min_l:.0f} m at "
                f"t = {t_pair[k]:.1f} s, closer than d = {coop.late_separation_m:g} m (after {t_switch:.0f} s)",
            )
    return FlightResult(tuple(uavs), tuple(pairs), spread, t_switch, t_ref, source, tuple(failures), tuple(causes))


def _common_samples(ta: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the sample times two traces share (to a millisecond: both lie on one grid)."""
    ka, kb = np.round(ta * 1000.0).astype(np.int64), np.round(tb * 1000.0).astype(np.int64)
    _, ia, ib = np.intersect1d(ka, kb, assume_unique=True, return_indices=True)
    return ia, ib


def fmt(x: float | None, nd: int) -> str:
    """A figure for the report tables: `nd` decimals, "-" when missing or not finite."""
    return "-" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


def pair_lines(res: FlightResult, note: str = "") -> list[str]:
    """The report tables' line per pair: its smallest separation before and after the phase switch."""
    return [
        f"{p.a}-{p.b}: min separation {fmt(p.min_early_m, 0)} m before {res.phase_switch_s:.0f} s, "
        f"{fmt(p.min_late_m, 0)} m after{note}"
        for p in res.pairs
    ]
