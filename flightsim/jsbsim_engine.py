"""The JSBSim flight engine (flightsim/engine.py `Engine`): every UAV's mission file flown in JSBSim.

    engine = JsbsimEngine()
    plan = engine.load(PlanFolder(Path("plans/plateau"), FlightError), EngineOptions())
    flown = engine.fly(plan, 0, np.random.SeedSequence(0), wind_scale=1.0)

The plan folder holds `scenario.toml` and per UAV `<name>.waypoints` (or `<name>.plan`) and
`<name>.schedule.json` (and `<name>.parm`, the ArduPlane parameters the autopilot flies by:
flightsim/vehicle_params.py). Each UAV flies the aircraft of its profile (`aircraft=` overrides it for
all) through the scenario's wind zones scaled by `wind_scale`. With a hold (the schedule's `start`
block) it begins on its hold circle at a phase and a hold time drawn from the run's generator
(HOLD_LAPS + U(0, 1) laps before its gate time t = -run_in_s, the route start t = 0 less the run-in:
takeoffs that went differently), is phase-locked and released by the ground-station logic of
flightsim/groundstation/release.py, and flies until `loiter_check_s` after the last arrival.

The wind flown is the truth (flightsim/wind.py `for_flight`): the scenario's forecast (steady or
layered) plus the wind zones scaled by `wind_scale`; in the nominal flight (run 0) the forecast exactly
and without the background turbulence (the air the SITL engine gives ArduPlane), in the Monte Carlo
runs with it and with their drawn forecast error (flightsim/monte_carlo.py `draw_run`).

Schedule keeping (`keep_schedule`): the ground station trims each UAV's EAS in flight to its
schedule (flightsim/groundstation/keeper.py, set up by flightsim/keeper_setup.py) in every run.

What the flight is judged by, the outputs and the Monte Carlo are not here: flightsim/fly.py and
flightsim/monte_carlo_flights.py, the same for every engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from flightsim.engine import EngineOptions, Flown
from flightsim.errors import FlightError
from flightsim.flight_inputs import load_flight_scenario, read_uav_mission
from flightsim.groundstation.release import HoldGeometry
from flightsim.jsbsim_model import check_aircraft
from flightsim.keeper_setup import keeper_setup
from flightsim.monte_carlo import RunDraws, draw_run
from flightsim.navigator import HoldStart
from flightsim.route import RouteError, route_from_mission
from flightsim.simulate import LOITER_CHECK_S, Trace, UavSetup, simulate
from flightsim.vehicle_params import vehicle_params
from flightsim.wind import WindField
from mission.items import Mission, MissionError
from mission.reader import plan_digest, read_schedule
from planner.files.folder import PlanFolder, as_folder
from planner.world.atmosphere import eas2tas
from planner.world.scenario import Scenario
from planner.world.wind import WindForecast

# Laps of hold before the gate, plus U(0, 1): some lap count is in the phase lock's reach once its speed band
# spans a lap of arc before the final settle (about 4.3 laps for plateau_3uav's UAV1). Counted from the
# gate, not the route start, so a long run-in does not eat the hold: counted from t = 0, a 9000 m run-in
# (2 laps) left 2.5-3.5 laps, and 10 of 200 drawn starts of that UAV were released more than 3 s off their
# gate time or not at all (a kinematic hold in still air).
HOLD_LAPS = 4.5


@dataclass(frozen=True)
class _Plan:
    scenario: Scenario
    setups: tuple[UavSetup, ...]  # seeds 0, no start; filled per run
    planned_arrival_s: float | None
    home_alt_amsl_m: dict[str, float]
    n_items: dict[str, int]
    max_time_s: float
    schedules: dict[str, dict]  # name -> schedule (UAVs that have one)
    loiter_check_s: float = LOITER_CHECK_S  # flown after the last arrival

    @property
    def planned_by_uav(self) -> dict[str, float]:
        return {n: float(sc["arrival_time_s"]) for n, sc in self.schedules.items()}

    @property
    def aircraft_by_uav(self) -> dict[str, str]:
        return {s.name: s.aircraft for s in self.setups}


def _load_plan(plan_dir: Path | PlanFolder, aircraft: str | None, keep_schedule: bool = False) -> _Plan:
    folder = as_folder(plan_dir, FlightError)
    scenario = load_flight_scenario(folder)
    dtemp = scenario.atmosphere.temperature_offset_k
    setups, homes, n_items, arrivals, leg_times, schedules = [], {}, {}, [], [], {}
    digest = ""  # plan.json's plan_digest, read once at the first schedule
    for i, uav in enumerate(scenario.uavs):
        name = uav.name
        ac = aircraft or uav.profile.aircraft
        check_aircraft(ac)
        mission: Mission = read_uav_mission(folder, name, scenario)
        sched_path = folder.file(f"{name}.schedule.json")
        target_radius = None  # without a schedule: the target's own acceptance radius
        if folder.has(sched_path.name):
            try:
                digest = digest or plan_digest(folder)
                sched = read_schedule(sched_path, digest, folder)
            except MissionError as err:
                raise FlightError(str(err)) from None
            schedules[name] = sched
            arrivals.append(float(sched["arrival_time_s"]))
            target_radius = sched.get("target_acceptance_radius_m")
        params = vehicle_params(uav.profile, folder.file(f"{name}.parm"), folder)
        cruise = params.airspeed_cruise_eas_mps or uav.profile.cruise_mps
        route, why = None, ""
        try:
            route = route_from_mission(mission, scenario.origin, cruise, dtemp, params.wp_loiter_rad_m)
            slowest = min(w.eas_mps for w in route.waypoints)
            leg_times.append(route.planned_length_m() / max(slowest, 1.0))
        except RouteError as err:
            why = str(err)
        keeper = None
        if keep_schedule and route is not None and name in schedules:
            keeper = keeper_setup(name, schedules[name], route, params, uav.profile)
        setups.append(
            UavSetup(
                name=name,
                sysid=i + 1,
                aircraft=ac,
                profile=uav.profile,
                route=route,
                seed=0,
                route_error=why,
                params=params,
                target_radius_m=target_radius,
                temperature_offset_k=dtemp,
                keeper=keeper,
            )
        )
        homes[name] = mission.home_alt_amsl_m
        n_items[name] = len(mission.items)
    planned = max(arrivals) if arrivals else None
    horizon = max([planned or 0.0, *leg_times])
    return _Plan(scenario, tuple(setups), planned, homes, n_items, 1.5 * horizon + 120.0, schedules)


def _hold_start(scenario: Scenario, sched: dict, rng: np.random.Generator) -> HoldStart | None:
    """The schedule's hold as the SITL worker sets up its ReleaseController, with the start drawn:
    a phase on the circle and HOLD_LAPS + U(0, 1) laps of hold before the gate (t = -run_in_s)."""
    st = sched.get("start")
    if not isinstance(st, dict):
        return None
    try:
        k = float(
            eas2tas(
                scenario.origin.base_altitude_msl_m + float(st["hold_centre_m"][2]),
                scenario.atmosphere.temperature_offset_k,
            )
        )
        geom = HoldGeometry(
            tuple(float(v) for v in st["hold_centre_m"][:2]),
            float(st["hold_radius_m"]),
            1 if st["hold_direction"] == "cw" else -1,
            tuple(float(v) for v in st["gate_m"][:2]),
            tuple(float(v) for v in st.get("hold_wind_mps", (0.0, 0.0))),
        )
        nominal = float(sched["legs"][0]["speed_tas_mps"])
        lo, hi = (float(v) * k for v in st["hold_speed_range_eas_mps"])
        run_in = float(st["run_in_s"])
    except (KeyError, IndexError, TypeError, ValueError) as err:
        raise FlightError(
            f"{sched.get('name', '?')}.schedule.json: start block: {err!r} is missing or malformed"
        ) from None
    phase = float(rng.uniform(0.0, 2.0 * math.pi))
    laps = HOLD_LAPS + float(rng.uniform(0.0, 1.0))
    lap_s = 2.0 * math.pi * geom.radius_m / nominal
    return HoldStart(geom, -run_in, nominal, lo, hi, k, -run_in - laps * lap_s, phase)


# ---------------------------------------------------------------- flying


def _fly(
    plan: _Plan, draws: RunDraws, rng: np.random.Generator, progress=None, loiter_check_s: float = LOITER_CHECK_S
) -> list[Trace]:
    seeds = rng.integers(1, 2**31 - 1, size=len(plan.setups))
    setups = []
    for i, s in enumerate(plan.setups):
        sched = plan.schedules.get(s.name)
        start = None if sched is None else _hold_start(plan.scenario, sched, rng)
        setups.append(replace(s, seed=int(seeds[i]), start=start))
    truth = draws.forecast_error.truth(plan.scenario.wind)
    wind = WindField.for_flight(
        plan.scenario, truth, draws.zone_wind_scale, background_turbulence=draws.background_turbulence
    )
    return simulate(
        setups, plan.scenario, wind, plan.max_time_s + loiter_check_s, progress=progress, loiter_check_s=loiter_check_s
    )


def tailwind_error_mps(plan: _Plan, truth: WindForecast) -> float:
    """RunDraws.tailwind_error_mps: (truth - forecast) along each route's start-to-target direction at
    its mean altitude, averaged over the UAVs that have a route."""
    fc, base_m = plan.scenario.wind, plan.scenario.origin.base_altitude_msl_m
    vals = []
    for s in plan.setups:
        if s.route is None:
            continue
        a, b = np.array(s.route.waypoints[0].xyz_m), np.array(s.route.target.xyz_m)
        d = (b - a)[:2] / max(float(np.linalg.norm((b - a)[:2])), 1e-9)
        alt = base_m + float(np.mean([w.xyz_m[2] for w in s.route.waypoints]))
        vals.append(float((truth.vector_mps(alt) - fc.vector_mps(alt)) @ d))
    return float(np.mean(vals)) if vals else 0.0


class JsbsimEngine:
    """The JSBSim engine behind flightsim/engine.py's interface; it flies Monte Carlo runs."""

    name = "jsbsim"

    def monte_carlo_refusal(self) -> str | None:
        return None

    def load(self, folder: PlanFolder, options: EngineOptions) -> _Plan:
        plan = _load_plan(folder, options.aircraft, options.keep_schedule)
        return replace(plan, loiter_check_s=options.loiter_check_s)

    def fly(self, plan: _Plan, run: int, seq: np.random.SeedSequence, wind_scale: float, tick=None) -> Flown:
        """Run `run` from its generator `seq`: the draws first (flightsim/monte_carlo.py), then the flight.
        Run 0 is the nominal flight (the forecast as the truth)."""
        rng = np.random.default_rng(seq)
        draws = draw_run(run, rng, plan.scenario.flight, wind_scale)
        if run != 0:
            truth = draws.forecast_error.truth(plan.scenario.wind)
            draws = replace(draws, tailwind_error_mps=tailwind_error_mps(plan, truth))
        return Flown(_fly(plan, draws, rng, tick, plan.loiter_check_s), draws)
