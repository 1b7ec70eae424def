"""Monte Carlo flights (`cmpio fly --runs N`): what each run draws, its numbers, and the statistics.

One `np.random.SeedSequence(seed)` spawns one child per run; run k flies with the generator of child
k only, so a run's draws and flight do not depend on how many processes fly the runs or in which
order they finish. Run 0 is the nominal flight, the prediction of the ArduPlane SITL flight: the
forecast itself as the truth, steady (no background turbulence: SITL flies SIM_WIND_TURB 0, and
JSBSim's light turbulence at low altitude alone moved arrivals by +-2 s, flightsim/wind.py), the
zones at the given wind scale, and no draws beyond the turbulence seeds and hold starts. Runs 1..N-1
fly the scenario's background turbulence and draw first,
from their generator, the forecast error (flightsim/forecast_error.py: dv, ddir, the calm
direction) and the zones' wind scale ~ U(monte_carlo_wind_scale_min, _max); the flight then draws
its turbulence seeds and hold starts from the same generator.

Every run's numbers go to `monte_carlo.csv` (CSV_COLUMNS, one row per run, per UAV an
`arrival_error_s_<name>` column; an empty cell where there is no value) and, typed, to
`monte_carlo.parquet` (the same columns; null for an empty cell), rounded to the millisecond
/ millimetre as written, and the statistics are computed from exactly those numbers: median and
95th percentile (numpy's linear interpolation between order statistics) of the arrival spread over
the runs where every UAV arrived, and of |arrival error| over every UAV of every run; the smallest
separation (before and after the phase switch) and terrain clearance seen; the longest time in a
wind zone; the number of failed runs and, per cause (flightsim.checks.CAUSES), the number of runs
with at least one failure of that cause.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from flightsim.checks import CAUSES, FlightResult, fmt
from flightsim.forecast_error import ForecastError
from planner.world.scenario import FlightChecks

CSV_NAME = "monte_carlo.csv"
PARQUET_NAME = "monte_carlo.parquet"  # the same table, typed (flightsim/monte_carlo.py `parquet_bytes`)
CSV_HEAD = (
    "run",
    "wind_speed_error_mps",
    "wind_dir_error_deg",
    "calm_wind_from_deg",
    "zone_wind_scale",
    "tailwind_error_mps",
)
CSV_TAIL = (
    "arrival_spread_s",
    "min_separation_early_m",
    "min_separation_late_m",
    "min_clearance_m",
    "max_time_in_wind_zone_s",
    "passed",
    "failure_causes",
    "failures",
)


def csv_columns(uav_names: list[str]) -> tuple[str, ...]:
    return CSV_HEAD + tuple(f"arrival_error_s_{n}" for n in uav_names) + CSV_TAIL


@dataclass(frozen=True)
class RunDraws:
    """What a run flies in besides its turbulence seeds and hold starts."""

    forecast_error: ForecastError
    zone_wind_scale: float
    # Mean over the UAVs of (truth - forecast) along each one's start-to-target direction at its mean
    # route altitude: the part of the error that makes them early (+) or late (-). Filled by the flight.
    tailwind_error_mps: float = 0.0
    # The scenario's background turbulence (flight.background_turbulence_severity); off in the nominal run.
    background_turbulence: bool = True


def little_varies(flight: FlightChecks, scenario_path: str) -> str | None:
    """A warning when a Monte Carlo of this scenario would draw almost nothing: no forecast error, no
    background turbulence (their defaults), so the runs differ only by the wind zones' scale and the
    hold phase (identical flights where the routes stay clear of the zones). None when they vary."""
    if (
        flight.forecast_error_speed_mps > 0
        or flight.forecast_error_dir_deg > 0
        or flight.background_turbulence_severity > 0
    ):
        return None
    return (
        f"{scenario_path}: [flight] forecast_error_speed_mps, forecast_error_dir_deg and "
        "background_turbulence_severity are 0, so the runs draw only the wind zones' scale "
        f"({flight.monte_carlo_wind_scale_min:g}-{flight.monte_carlo_wind_scale_max:g}) and the hold phase: set them "
        "(for example 2 m/s, 20 deg and 3, a day-ahead forecast's error and light turbulence) to test the mission "
        "in the weather it will meet"
    )


def draw_run(run: int, rng: np.random.Generator, flight: FlightChecks, nominal_wind_scale: float) -> RunDraws:
    """Run 0: the nominal case (no draw, no background turbulence). Other runs: the forecast error,
    then the zones' wind scale."""
    if run == 0:
        return RunDraws(ForecastError(), float(nominal_wind_scale), background_turbulence=False)
    err = ForecastError.draw(flight, rng)
    scale = float(rng.uniform(flight.monte_carlo_wind_scale_min, flight.monte_carlo_wind_scale_max))
    return RunDraws(err, scale)


def _r(x: float | None, nd: int = 3) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), nd)


@dataclass(frozen=True)
class RunSummary:
    """One run's row of monte_carlo.csv (values rounded as written)."""

    run: int
    draws: RunDraws
    arrival_errors_s: tuple[tuple[str, float | None], ...]  # (UAV, flown - planned), in scenario order
    arrival_spread_s: float | None
    min_separation_early_m: float | None
    min_separation_late_m: float | None
    min_clearance_m: float | None
    max_time_in_wind_zone_s: float
    passed: bool
    causes: tuple[str, ...]  # the causes present, in CAUSES order
    failures: tuple[str, ...]

    @classmethod
    def of(cls, run: int, draws: RunDraws, res: FlightResult) -> RunSummary:
        early = [p.min_early_m for p in res.pairs if p.min_early_m is not None]
        late = [p.min_late_m for p in res.pairs if p.min_late_m is not None]
        clear = [u.min_clearance_m for u in res.uavs if math.isfinite(u.min_clearance_m)]
        zone = [t for u in res.uavs for t in u.time_in_wind_zones_s]
        return cls(
            run,
            draws,
            tuple((u.name, _r(u.arrival_error_s)) for u in res.uavs),
            _r(res.arrival_spread_s),
            _r(min(early)) if early else None,
            _r(min(late)) if late else None,
            _r(min(clear)) if clear else None,
            _r(max(zone, default=0.0)),
            res.passed,
            tuple(c for c in CAUSES if c in res.failure_causes),
            res.failures,
        )

    def to_json(self) -> dict:
        """Every field, exactly (the Monte Carlo journal: flightsim/monte_carlo_journal.py)."""
        e, d = self.draws.forecast_error, self.draws
        return {
            "run": self.run,
            "draws": [
                e.speed_error_mps,
                e.dir_error_deg,
                e.calm_from_deg,
                d.zone_wind_scale,
                d.tailwind_error_mps,
                d.background_turbulence,
            ],
            "arrival_errors_s": [[n, v] for n, v in self.arrival_errors_s],
            "numbers": [
                self.arrival_spread_s,
                self.min_separation_early_m,
                self.min_separation_late_m,
                self.min_clearance_m,
                self.max_time_in_wind_zone_s,
            ],
            "passed": self.passed,
            "causes": list(self.causes),
            "failures": list(self.failures),
        }

    @classmethod
    def from_json(cls, obj: dict) -> RunSummary:
        """Inverse of `to_json`; ValueError (or KeyError, TypeError) for anything it did not write."""

        def num(x: object, none_ok: bool = True) -> float | None:
            if x is None and none_ok:
                return None
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise ValueError(f"not a number: {x!r}")
            return float(x)

        def flag(x: object) -> bool:
            if not isinstance(x, bool):
                raise ValueError(f"not a bool: {x!r}")
            return x

        def texts(x: object) -> tuple[str, ...]:
            if not isinstance(x, list) or not all(isinstance(t, str) for t in x):
                raise ValueError(f"not a list of strings: {x!r}")
            return tuple(x)

        run = obj["run"]
        if isinstance(run, bool) or not isinstance(run, int) or run < 0:
            raise ValueError(f"run: {run!r}")
        dv, ddir, calm, scale, tail, turb = obj["draws"]
        draws = RunDraws(
            ForecastError(num(dv, False), num(ddir, False), num(calm, False)),
            num(scale, False),
            num(tail, False),
            flag(turb),
        )
        errors = tuple((str(n), num(v)) for n, v in obj["arrival_errors_s"] if isinstance(n, str))
        spread, early, late, clear, zone = obj["numbers"]
        causes = texts(obj["causes"])
        if any(c not in CAUSES for c in causes):
            raise ValueError(f"causes: {causes!r}")
        return cls(
            run,
            draws,
            errors,
            num(spread),
            num(early),
            num(late),
            num(clear),
            num(zone, False),
            flag(obj["passed"]),
            causes,
            texts(obj["failures"]),
        )

    @property
    def min_separation_m(self) -> float | None:
        vals = [v for v in (self.min_separation_early_m, self.min_separation_late_m) if v is not None]
        return min(vals) if vals else None

    def row(self) -> list[str]:
        e = self.draws.forecast_error
        cells = [
            self.run,
            _r(e.speed_error_mps, 4),
            _r(e.dir_error_deg, 4),
            _r(e.calm_from_deg, 4),
            _r(self.draws.zone_wind_scale, 4),
            _r(self.draws.tailwind_error_mps, 4),
            *(v for _, v in self.arrival_errors_s),
            self.arrival_spread_s,
            self.min_separation_early_m,
            self.min_separation_late_m,
            self.min_clearance_m,
            self.max_time_in_wind_zone_s,
            "true" if self.passed else "false",
            ";".join(self.causes),
            " | ".join(self.failures),
        ]
        return ["" if c is None else str(c) for c in cells]


def csv_bytes(runs: list[RunSummary]) -> bytes:
    names = [n for n, _ in runs[0].arrival_errors_s] if runs else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(csv_columns(names))
    for r in runs:
        w.writerow(r.row())
    return buf.getvalue().encode("utf-8")


def parquet_bytes(runs: list[RunSummary]) -> bytes:
    """monte_carlo.csv as a typed Parquet table: the same columns and numbers, `run` int32, the numbers
    float64 (null where the CSV cell is empty), `passed` bool, the causes and failures text."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = [n for n, _ in runs[0].arrival_errors_s] if runs else []
    cols = csv_columns(names)
    rows = [r.row() for r in runs]
    data = {}
    for j, c in enumerate(cols):
        cells = [row[j] for row in rows]
        if c == "run":
            data[c] = pa.array([int(v) for v in cells], type=pa.int32())
        elif c == "passed":
            data[c] = pa.array([v == "true" for v in cells], type=pa.bool_())
        elif c in ("failure_causes", "failures"):
            data[c] = pa.array(cells, type=pa.string())
        else:
            data[c] = pa.array([float(v) if v != "" else None for v in cells], type=pa.float64())
    buf = io.BytesIO()
    pq.write_table(pa.table(data), buf, compression="zstd")
    return buf.getvalue()


def _median(v: list[float]) -> float | None:
    return round(float(np.median(v)), 3) if v else None


def _p95(v: list[float]) -> float | None:
    return round(float(np.percentile(v, 95.0)), 3) if v else None


def _min(v: list[float | None]) -> float | None:
    known = [x for x in v if x is not None]
    return min(known) if known else None


def statistics(runs: list[RunSummary]) -> dict:
    """The report's statistics (flight.json "monte_carlo"), from the rows' numbers."""
    spreads = [r.arrival_spread_s for r in runs if r.arrival_spread_s is not None]
    errors = [abs(e) for r in runs for _, e in r.arrival_errors_s if e is not None]
    return {
        "runs": len(runs),
        "median_spread_s": _median(spreads),
        "p95_spread_s": _p95(spreads),
        "worst_spread_s": max(spreads) if spreads and len(spreads) == len(runs) else None,
        "runs_without_spread": len(runs) - len(spreads),  # some UAV did not arrive
        "median_abs_arrival_error_s": _median(errors),
        "p95_abs_arrival_error_s": _p95(errors),
        "max_abs_arrival_error_s": max(errors) if errors else None,
        "min_separation_m": _min([r.min_separation_m for r in runs]),
        "min_separation_early_m": _min([r.min_separation_early_m for r in runs]),
        "min_separation_late_m": _min([r.min_separation_late_m for r in runs]),
        "min_clearance_m": _min([r.min_clearance_m for r in runs]),
        "max_time_in_wind_zone_s": max(r.max_time_in_wind_zone_s for r in runs) if runs else None,
        "failed_runs": sum(not r.passed for r in runs),
        "failures_by_cause": {c: sum(c in r.causes for r in runs) for c in CAUSES},
    }


def table_lines(stats: dict, flight: FlightChecks, keep_schedule: bool) -> list[str]:
    causes = ", ".join(f"{c} {n}" for c, n in stats["failures_by_cause"].items())
    return [
        f"Monte Carlo {stats['runs']} runs (run 0 nominal; forecast error +-{flight.forecast_error_speed_mps:g} m/s, "
        f"+-{flight.forecast_error_dir_deg:g} deg; zone wind scale {flight.monte_carlo_wind_scale_min:g}-"
        f"{flight.monte_carlo_wind_scale_max:g}; schedule keeping {'on' if keep_schedule else 'off'}):",
        f"  arrival spread    median {fmt(stats['median_spread_s'], 2)} s, p95 {fmt(stats['p95_spread_s'], 2)} s, "
        f"worst {fmt(stats['worst_spread_s'], 2)} s (allowed {flight.max_arrival_spread_s:g} s)"
        + (f", {stats['runs_without_spread']} runs without one" if stats["runs_without_spread"] else ""),
        f"  |arrival error|   median {fmt(stats['median_abs_arrival_error_s'], 2)} s, "
        f"p95 {fmt(stats['p95_abs_arrival_error_s'], 2)} s, worst {fmt(stats['max_abs_arrival_error_s'], 2)} s "
        f"(allowed {flight.max_arrival_error_s:g} s)",
        f"  min separation    {fmt(stats['min_separation_early_m'], 0)} m early, "
        f"{fmt(stats['min_separation_late_m'], 0)} m late; min clearance {fmt(stats['min_clearance_m'], 0)} m; "
        f"max time in a wind zone {fmt(stats['max_time_in_wind_zone_s'], 1)} s",
        f"  failed runs       {stats['failed_runs']} ({causes})",
    ]
