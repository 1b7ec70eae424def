"""The flight-engine interface: fly these mission files in this world, return the trajectories on one clock.

    engine = engine_named("jsbsim")
    plan = engine.load(folder, EngineOptions(aircraft=None, keep_schedule=False))  # every input checked
    flown = engine.fly(plan, run=0, seq=np.random.SeedSequence(0).spawn(1)[0], wind_scale=1.0)
    result = check(plan, flown)  # the checks, computed here once, whatever engine flew

Two implementations: the JSBSim engine (flightsim/jsbsim_engine.py: our aircraft models, autopilot and
ground-station rules in one process, one run a function of its seed) and the ArduPlane SITL engine
(flightsim/ardupilot/engine.py: ArduPlane itself, the ground station of `cmpio execute`, in a private
network namespace). What sits above an engine does not ask which one it has: `flightsim/fly.py` checks
the flight and writes `flight.json` and the trajectories (of a flight with its own log folder, through
flightsim/sitl_report.py into DIR/<engine name>/), `flightsim/monte_carlo_flights.py` flies the
Monte Carlo runs through an executor. An engine that cannot fly Monte Carlo runs says why in one line
(`monte_carlo_refusal`), and the Monte Carlo refuses with that line.

Every trace is on the route clock (t = 0 is the common route start; the hold before it is negative).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from flightsim.checks import FlightResult, check_flight
from flightsim.monte_carlo import RunDraws
from flightsim.simulate import Trace
from planner.files.folder import PlanFolder
from planner.world.scenario import Scenario


@dataclass(frozen=True)
class EngineOptions:
    """What an engine's `load` is told besides the folder."""

    aircraft: str | None = None  # the JSBSim aircraft for every UAV (None: each profile's)
    keep_schedule: bool = False  # the ground station trims each UAV's airspeed to its schedule
    loiter_check_s: float = 120.0  # flown after the last arrival, for the end loiters' checks


class LoadedPlan(Protocol):
    """What `Engine.load` returns: the engine's own prepared plan, with what the checks need."""

    scenario: Scenario
    planned_arrival_s: float | None

    @property
    def planned_by_uav(self) -> dict[str, float]: ...


@dataclass(frozen=True)
class Flown:
    """One flight of an engine: one Trace per UAV that flew, on the route clock; the run's draws (what
    the Monte Carlo varied); what only this engine knows, for the report (`extra`); and, for an engine
    that keeps logs of its own (SITL: its tlogs, trajectories and output), the new folder beside
    DIR/<engine name>/ that holds them (`folder`). That folder is handed over: the reporting side
    (flightsim/fly.py) writes flight.json into it and puts it in place as DIR/<engine name>/, or removes it."""

    traces: list[Trace]
    draws: RunDraws | None = None
    # Failures the engine adds to the checks (a SITL release the vehicle took too late): (cause, sentence)
    engine_failures: tuple[tuple[str, str], ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    folder: Path | None = None


class Engine(Protocol):
    name: str

    def monte_carlo_refusal(self) -> str | None:
        """None if the engine can fly Monte Carlo runs, else why not (one line)."""

    def load(self, folder: PlanFolder, options: EngineOptions) -> LoadedPlan:
        """Read and check every input of the folder (FlightError, one line): nothing is changed."""

    def fly(self, plan: LoadedPlan, run: int, seq: np.random.SeedSequence, wind_scale: float, tick=None) -> Flown:
        """Fly run `run` (0: the nominal flight) with the draws of its generator `seq`."""


def check(plan: LoadedPlan, flown: Flown) -> FlightResult:
    """The flight checks (flightsim/checks.py) of what an engine flew: the same for every engine."""
    import dataclasses

    res = check_flight(flown.traces, plan.scenario, plan.planned_arrival_s, plan.planned_by_uav)
    if not flown.engine_failures:
        return res
    causes, text = zip(*flown.engine_failures, strict=True)
    return dataclasses.replace(res, failures=(*res.failures, *text), failure_causes=(*res.failure_causes, *causes))


ENGINES = ("jsbsim", "ardupilot")


def engine_named(name: str, **settings: Any) -> Engine:
    """The engine called `name` (ENGINES), made with its own `settings` (the SITL binary, speed-up ...)."""
    if name == "jsbsim":
        from flightsim.jsbsim_engine import JsbsimEngine

        return JsbsimEngine(**settings)
    if name == "ardupilot":
        from flightsim.ardupilot.engine import ArdupilotEngine

        return ArdupilotEngine(**settings)
    raise ValueError(f"engine: {name!r} is not one; allowed {', '.join(ENGINES)}")
