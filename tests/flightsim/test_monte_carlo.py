"""Monte Carlo: forecast-error draws, the truth's wind, the arrival-error check, monte_carlo.csv against
the report's statistics, the figure; slow: worker-count independence and schedule keeping in JSBSim."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from flightsim.checks import CAUSES, check_flight
from flightsim.forecast_error import ForecastError
from flightsim.monte_carlo import RunDraws, RunSummary, csv_bytes, csv_columns, draw_run, statistics
from flightsim.monte_carlo_figure import write_monte_carlo_figure
from flightsim.simulate import Trace
from flightsim.wind import WindField
from planner.world.scenario import WindZone
from planner.world.wind import WindForecast, WindLayer, wind_vector_mps
from tests.flightsim.helpers import flat_scenario, flat_toml, write_plan

BOUNDS = {
    "forecast_error_speed_mps": 2.0,
    "forecast_error_dir_deg": 20.0,
    "monte_carlo_wind_scale_min": 0.5,
    "monte_carlo_wind_scale_max": 1.5,
}


def _draws(seed: int, runs: int) -> list[RunDraws]:
    flight = flat_scenario(**BOUNDS).flight
    return [
        draw_run(k, np.random.default_rng(s), flight, 1.0)
        for k, s in enumerate(np.random.SeedSequence(seed).spawn(runs))
    ]


def _draw_one(args: tuple[int, np.random.SeedSequence]) -> RunDraws:
    run, seq = args
    return draw_run(run, np.random.default_rng(seq), flat_scenario(**BOUNDS).flight, 1.0)


def test_forecast_error_draws_are_deterministic_and_within_the_bounds():
    a, b = _draws(7, 300), _draws(7, 300)
    assert a == b
    assert a != _draws(8, 300)
    assert a[0] == RunDraws(ForecastError(), 1.0, background_turbulence=False)  # run 0 is the nominal flight
    assert all(d.background_turbulence for d in a[1:])
    dv = np.array([d.forecast_error.speed_error_mps for d in a[1:]])
    ddir = np.array([d.forecast_error.dir_error_deg for d in a[1:]])
    scale = np.array([d.zone_wind_scale for d in a[1:]])
    calm = np.array([d.forecast_error.calm_from_deg for d in a[1:]])
    assert np.all(np.abs(dv) <= 2.0) and np.all(np.abs(ddir) <= 20.0)
    assert np.all((scale >= 0.5) & (scale <= 1.5)) and np.all((calm >= 0.0) & (calm < 360.0))
    # they fill the bounds (uniform), not a corner of them
    assert dv.min() < -1.8 and dv.max() > 1.8 and ddir.min() < -18.0 and ddir.max() > 18.0


def test_draws_do_not_depend_on_the_worker_count():
    seqs = np.random.SeedSequence(11).spawn(8)
    jobs = list(enumerate(seqs))
    with ProcessPoolExecutor(max_workers=1) as pool:
        one = list(pool.map(_draw_one, jobs))
    with ProcessPoolExecutor(max_workers=2) as pool:
        two = list(pool.map(_draw_one, jobs))
    assert one == two == _draws(11, 8)


def test_no_error_bounds_draw_nothing_but_the_zone_scale():
    flight = flat_scenario().flight  # forecast errors default to 0
    d = draw_run(3, np.random.default_rng(1), flight, 1.0)
    assert d.forecast_error.speed_error_mps == 0.0 and d.forecast_error.dir_error_deg == 0.0
    assert d.forecast_error.truth(WindForecast(270.0, 5.0)) == WindForecast(270.0, 5.0)


def test_nominal_run_flies_no_background_turbulence_but_the_zones_own():
    """The nominal flight is the prediction of the SITL flight, which flies the forecast without
    turbulence (SIM_WIND_TURB 0): the scenario's background severity is off in it, a zone's own
    severity is kept; a Monte Carlo run flies the background severity everywhere."""
    zone = WindZone(
        x_m=5000.0,
        y_m=0.0,
        z_m=300.0,
        radius_m=1000.0,
        wind_east_mps=0.0,
        wind_north_mps=5.0,
        wind_up_mps=0.0,
        turbulence_severity=4,
        taper_m=200.0,
    )
    s = dataclasses.replace(flat_scenario(background_turbulence_severity=2), wind_zones=(zone,))
    out = (0.0, 0.0, 300.0)
    for run, expected_out in ((0, 0), (1, 2)):
        draws = draw_run(run, np.random.default_rng(3), s.flight, 1.0)
        wind = WindField.for_flight(
            s,
            draws.forecast_error.truth(s.wind),
            draws.zone_wind_scale,
            background_turbulence=draws.background_turbulence,
        )
        assert wind.sample_point(*out)[3] == expected_out
        assert wind.sample_point(5000.0, 0.0, 300.0)[3] == 4


def test_truth_rotates_offsets_turns_round_and_fills_a_calm():
    err = ForecastError(speed_error_mps=1.5, dir_error_deg=10.0, calm_from_deg=45.0)
    assert err.truth(WindForecast(270.0, 5.0)) == WindForecast(280.0, 6.5)
    # an error that more than cancels a light wind turns it round, at |s + dv|
    back = ForecastError(speed_error_mps=-2.0, dir_error_deg=10.0, calm_from_deg=45.0).truth(WindForecast(270.0, 0.5))
    assert math.isclose(back.from_deg, 100.0) and math.isclose(back.speed_mps, 1.5)
    v = back.vector_mps(4000.0)
    assert np.allclose(v, -1.5 * wind_vector_mps(280.0, 1.0))
    # calm: |dv| from the drawn direction, whatever the sign of dv
    for dv in (1.5, -1.5):
        calm = dataclasses.replace(err, speed_error_mps=dv).truth(WindForecast())
        assert calm.from_deg == 45.0 and calm.speed_mps == 1.5
    # layers: every layer's speed offset, the profile rotated, a calm layer filled
    layered = WindForecast(layers=(WindLayer(4000.0, 350.0, 4.0), WindLayer(5000.0, 0.0, 0.0)))
    t = err.truth(layered)
    assert t.layers == (WindLayer(4000.0, 0.0, 5.5), WindLayer(5000.0, 45.0, 1.5))


def _trace(name: str, arrival_s: float | None, y_m: float) -> Trace:
    t = np.arange(0.0, 100.0, 0.05)
    n = t.size
    xyz = np.column_stack([50.0 * t, np.full(n, y_m), np.full(n, 500.0)])
    z3, z1 = np.zeros((n, 3)), np.zeros(n)
    return Trace(
        name=name,
        sysid=1,
        t_s=t,
        lla=z3,
        xyz_m=xyz,
        att_rad=z3,
        tas_mps=z1 + 50.0,
        gs_mps=z1 + 50.0,
        vz_mps=z1,
        throttle=z1,
        wind_mps=z3,
        wp_seq=z1.astype(int),
        terrain_m=z1,
        v_ne_mps=z3[:, :2],
        rates_radps=z3,
        inside=np.zeros((n, 0), dtype=bool),
        xtrack_m=z1,
        alt_err_m=z1,
        speed_err_mps=z1,
        arrival_time_s=arrival_s,
        closest_target_m=0.0,
        failure=None,
    )


def test_arrival_error_check_names_the_uav_and_the_seconds():
    s = flat_scenario(max_arrival_error_s=3.0, max_arrival_spread_s=10.0)
    traces = [_trace("A", 95.0, 0.0), _trace("B", 91.0, 2000.0)]
    res = check_flight(traces, s, 90.0, {"A": 90.0, "B": 90.0})
    assert [u.arrival_error_s for u in res.uavs] == [5.0, 1.0]
    assert [u.planned_arrival_s for u in res.uavs] == [90.0, 90.0]
    assert res.failure_causes == ("arrival error",)
    (sentence,) = res.failures
    assert sentence.startswith("A arrived 5.00 s late") and "90.0 s" in sentence and "allowed 3 s" in sentence
    early = check_flight([_trace("A", 86.5, 0.0)], s, 90.0, {"A": 90.0})
    assert early.failures == ("A arrived 3.50 s early (86.5 s against the planned 90.0 s; allowed 3 s)",)
    assert check_flight(traces, s, 90.0).passed  # without the planned arrivals: no such check
    assert check_flight([_trace("A", 92.9, 0.0)], s, 90.0, {"A": 90.0}).passed


def _summaries(n: int, seed: int = 3) -> list[RunSummary]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        errs = tuple((u, round(float(rng.normal(0.0, 2.0)), 3)) for u in ("UAV1", "UAV2"))
        if k == 4:
            errs = (("UAV1", None), errs[1])  # did not arrive: no spread in that run
        spread = None if k == 4 else round(abs(errs[0][1] - errs[1][1]), 3)
        causes = tuple(
            c
            for c in CAUSES
            if (c == "arrival error" and any(abs(e or 0) > 3 for _, e in errs)) or (c == "other" and k == 4)
        )
        out.append(
            RunSummary(
                k,
                RunDraws(ForecastError(round(float(rng.uniform(-2, 2)), 4), 1.0, 2.0), 1.0 + 0.01 * k, 0.1 * k),
                errs,
                spread,
                round(float(rng.uniform(500, 900)), 3),
                round(float(rng.uniform(100, 300)), 3),
                round(float(rng.uniform(60, 200)), 3),
                0.0,
                not causes,
                causes,
                tuple(f"failure {c}, with a comma" for c in causes),
            )
        )
    return out


def test_csv_has_the_columns_and_its_rows_give_the_statistics():
    runs = _summaries(25)
    rows = list(csv.DictReader(io.StringIO(csv_bytes(runs).decode())))
    with io.StringIO(csv_bytes(runs).decode()) as fh:
        assert tuple(next(csv.reader(fh))) == csv_columns(["UAV1", "UAV2"])
    assert [int(r["run"]) for r in rows] == list(range(25))
    stats = statistics(runs)

    def num(r, k):
        return float(r[k]) if r[k] != "" else None

    spreads = [num(r, "arrival_spread_s") for r in rows if r["arrival_spread_s"] != ""]
    errs = [
        abs(num(r, f"arrival_error_s_{u}")) for r in rows for u in ("UAV1", "UAV2") if r[f"arrival_error_s_{u}"] != ""
    ]
    assert len(spreads) == 24 and len(errs) == 49 and stats["runs_without_spread"] == 1
    assert stats["median_spread_s"] == round(float(np.median(spreads)), 3)
    assert stats["p95_spread_s"] == round(float(np.percentile(spreads, 95)), 3)
    assert stats["median_abs_arrival_error_s"] == round(float(np.median(errs)), 3)
    assert stats["p95_abs_arrival_error_s"] == round(float(np.percentile(errs, 95)), 3)
    assert stats["max_abs_arrival_error_s"] == max(errs)
    assert stats["min_separation_early_m"] == min(num(r, "min_separation_early_m") for r in rows)
    assert stats["min_separation_late_m"] == min(num(r, "min_separation_late_m") for r in rows)
    assert stats["min_clearance_m"] == min(num(r, "min_clearance_m") for r in rows)
    assert stats["failed_runs"] == sum(r["passed"] == "false" for r in rows)
    by_cause = {c: sum(c in r["failure_causes"].split(";") for r in rows) for c in CAUSES}
    assert stats["failures_by_cause"] == by_cause and by_cause["other"] == 1 and by_cause["arrival error"] > 0
    assert rows[4]["failures"].startswith("failure ")  # sentences with commas survive the quoting


def test_monte_carlo_figure_is_a_png(tmp_path):
    path = write_monte_carlo_figure(
        tmp_path / "figures" / "monte_carlo.png", _summaries(30), flat_scenario(**BOUNDS).flight, "synthetic"
    )
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 30_000


# ---------------------------------------------------------------- flights (slow)


@pytest.mark.slow
def test_monte_carlo_flights_are_the_same_for_any_worker_count(tmp_path):
    """1 and 3 workers (3: run 0 and both other runs at once) and the pool's default (2 on a 2-core
    machine): the same
    monte_carlo.csv, flight.json and trajectories, byte for byte; run 0 flown on a worker is the flight
    a single run flies here."""
    from flightsim.fly import fly_plan_dir

    text = flat_toml(2, spacing_m=8000.0).replace(
        "[flight]", "[flight]\nforecast_error_speed_mps = 2.0\nforecast_error_dir_deg = 20.0"
    )
    d = write_plan(tmp_path, "flat2", text)
    out, files = {}, {}
    for workers in (1, 3, None):
        rep = fly_plan_dir(d, progress=False, seed=4, runs=3, workers=workers, loiter_check_s=0.0)
        out[workers] = ((d / "monte_carlo.csv").read_bytes(), rep.monte_carlo)
        files[workers] = [(d / n).read_bytes() for n in ("flight.json", "UAV1.trajectory.csv", "UAV2.trajectory.csv")]
    assert out[1] == out[3] == out[None]
    assert files[1] == files[3] == files[None]
    flight = json.loads((d / "flight.json").read_text())
    assert flight["monte_carlo"] == out[1][1] and flight["schedule_keeping"] is False
    rows = list(csv.DictReader(io.StringIO(out[1][0].decode())))
    assert len(rows) == 3 and float(rows[0]["wind_speed_error_mps"]) == 0.0
    assert all(u.keys() >= {"planned_arrival_s", "arrival_error_s"} for u in flight["uavs"])
    single = fly_plan_dir(d, progress=False, seed=4, runs=1, loiter_check_s=0.0)  # run 0 here, alone
    assert single.result == rep.result
    assert (d / "UAV1.trajectory.csv").read_bytes() == files[1][1]


@pytest.mark.slow
def test_schedule_keeping_in_jsbsim_holds_the_arrival_in_a_wind_the_schedule_did_not_know(tmp_path):
    """The missions are timed for still air; the flight meets a 2.5 m/s headwind (a forecast error of
    the size plateau_3uav draws). Without the keeper the UAV is late by several seconds; with it
    within 1 s."""
    from flightsim.fly import fly_plan_dir

    d = write_plan(tmp_path, "flat1", flat_toml(1))
    scen = d / "scenario.toml"
    scen.write_text(scen.read_text() + "\n[wind]\nfrom_deg = 90.0\nspeed_mps = 2.5\n")  # from the east: a headwind
    late = fly_plan_dir(d, progress=False, seed=2, loiter_check_s=0.0)
    err_late = late.result.uavs[0].arrival_error_s
    assert err_late > 5.0
    assert any("arrived" in f and "late" in f for f in late.result.failures)
    kept = fly_plan_dir(d, progress=False, seed=2, loiter_check_s=0.0, keep_schedule=True)
    assert abs(kept.result.uavs[0].arrival_error_s) < 1.0, kept.result.failures
    assert kept.passed and json.loads((d / "flight.json").read_text())["schedule_keeping"] is True


@pytest.mark.slow
def test_nominal_flight_in_a_low_steady_wind_arrives_as_scheduled_whatever_the_background_turbulence(tmp_path):
    """headwind_69n's case: a 300 m MSL base, a steady 3 m/s wind the schedule knows, background severity
    2. JSBSim's Dryden severity 2 is sigma ~1 m/s per axis at 0.3-1.5 km MSL (~0.01 m/s on the 4 km
    plateau); flown in the nominal run it moved each arrival by +-2 s at random, where ArduPlane (SITL:
    no turbulence) kept the schedule within 0.6 s. The nominal run flies the forecast alone: the same
    flight as without background turbulence, on time."""
    from flightsim.fly import fly_plan_dir

    errs = {}
    for sev in (2, 0):
        text = (
            flat_toml(1).replace("base_altitude_msl_m = 4000.0", "base_altitude_msl_m = 300.0")
            + f"\n[flight]\nbackground_turbulence_severity = {sev}\n\n[wind]\nfrom_deg = 45.0\nspeed_mps = 3.0\n"
        )
        d = write_plan(tmp_path, f"low_sev{sev}", text)
        rep = fly_plan_dir(d, progress=False, seed=1, loiter_check_s=0.0)
        errs[sev] = rep.result.uavs[0].arrival_error_s
    assert errs[2] == errs[0]
    assert abs(errs[2]) < 1.0


def test_a_monte_carlo_estimated_over_the_limit_is_refused_before_it_flies(tmp_path):
    from flightsim.errors import FlightError
    from flightsim.fly import fly_plan_dir
    from flightsim.jsbsim_engine import _load_plan
    from flightsim.monte_carlo_flights import MAX_MONTE_CARLO_S, monte_carlo_estimate_s

    d = write_plan(tmp_path, "flat2", flat_toml(2, spacing_m=8000.0))
    plan = _load_plan(d, None)
    one = monte_carlo_estimate_s(plan, 1, 2, 120.0)
    assert monte_carlo_estimate_s(plan, 100, 2, 120.0) == pytest.approx(50 * one)  # 2 workers share them
    runs = int(MAX_MONTE_CARLO_S / one * 2) + 10
    with pytest.raises(
        FlightError,
        match=rf"--runs {runs}: {runs} flights of 2 UAVs take about [0-9.]+ h on 2 "
        r"worker\(s\); allowed 6 h; fly fewer runs, or pass --force",
    ):
        fly_plan_dir(d, runs=runs, progress=False)
    assert not (d / "flight.json").exists()  # nothing flown, nothing written


def test_the_default_pool_is_one_process_per_usable_core(monkeypatch):
    import flightsim.monte_carlo_flights as engine

    monkeypatch.setattr(engine.os, "sched_getaffinity", lambda pid: {0, 3, 5})
    assert engine.usable_cores() == 3 and engine.default_workers() == 3
    monkeypatch.delattr(engine.os, "sched_getaffinity")
    monkeypatch.setattr(engine.os, "cpu_count", lambda: None)
    assert engine.usable_cores() == 1


def test_bad_worker_counts_are_one_line_errors(tmp_path):
    from flightsim.errors import FlightError
    from flightsim.fly import fly_plan_dir
    from flightsim.monte_carlo_flights import MAX_WORKERS

    d = write_plan(tmp_path, "flat1", flat_toml(1))
    for bad in (0, MAX_WORKERS + 1, True, 1.5):
        with pytest.raises(FlightError, match=r"workers: .* must be an integer in \[1, 256\]"):
            fly_plan_dir(d, runs=2, workers=bad, progress=False)


def test_a_monte_carlo_that_draws_almost_nothing_says_which_keys_to_set():
    """The defaults (no forecast error, no background turbulence) make runs that differ only by the
    zones' wind scale: the warning names the scenario, the table and the three keys."""
    from dataclasses import replace
    from pathlib import Path

    from flightsim.monte_carlo import little_varies
    from planner.world.scenario import load_scenario

    flight = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "plateau_3uav_paper.toml").flight
    quiet = replace(flight, forecast_error_speed_mps=0.0, forecast_error_dir_deg=0.0, background_turbulence_severity=0)
    text = little_varies(quiet, "x/scenario.toml")
    assert text.startswith("x/scenario.toml: [flight] forecast_error_speed_mps, forecast_error_dir_deg and ")
    assert "background_turbulence_severity are 0" in text
    assert little_varies(replace(quiet, forecast_error_dir_deg=20.0), "x") is None
    assert little_varies(replace(quiet, background_turbulence_severity=3), "x") is None
