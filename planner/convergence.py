"""convergence.json (Figure 6): the best objective per iteration of PIO and CM-PIO, each UAV planned on
its own from the same seed. Two extra planning runs; `cmpio run` writes it for the figures, and the
replay's folder reader checks it (flightsim/plan_folder.py)."""

from __future__ import annotations

from collections.abc import Callable

from planner.plan import plan_scenario
from planner.world.scenario import Scenario

ALGORITHMS = ("pio", "cm-pio")


def convergence_curves(
    scenario: Scenario,
    seed: int,
    on_run: Callable[[str], Callable[[int, int], None] | None] | None = None,
) -> dict:
    """{"seed": seed, "uavs": {name: {"pio": [...], "cm-pio": [...]}}}, values rounded to 1e-3.
    `on_run(algorithm)`, if given, is called before each planning run and may return that run's
    per-iteration callback (progress)."""
    curves: dict[str, dict[str, list[float]]] = {u.name: {} for u in scenario.uavs}
    for alg in ALGORITHMS:
        callback = on_run(alg) if on_run else None
        r = plan_scenario(scenario, algorithm=alg, seed=seed, cooperative=False, callback=callback)
        for u in r.uavs:
            curves[u.name][alg] = [round(v, 3) for v in u.best_objective_per_iteration]
    return {"seed": seed, "uavs": curves}
