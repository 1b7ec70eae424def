"""flightsim.checks: every failure names its phase; stacked holds are separated by height."""

from __future__ import annotations

import numpy as np

from flightsim.checks import PHASES, check_flight, phase_of, stacked_minimum_m
from flightsim.simulate import Trace
from mission.build import HOLD_SEQ, RELEASE_SEQ, ROUTE_START_SEQ
from tests.flightsim.helpers import flat_scenario


def _trace(name: str, xyz: np.ndarray, seq: np.ndarray, arrival_s: float | None) -> Trace:
    n = len(xyz)
    z3, z1 = np.zeros((n, 3)), np.zeros(n)
    return Trace(name=name, sysid=1, t_s=np.arange(n, dtype=float), lla=z3, xyz_m=xyz, att_rad=z3,
                 tas_mps=z1 + 50.0, gs_mps=z1 + 50.0, vz_mps=z1, throttle=z1, wind_mps=z3,
                 wp_seq=seq.astype(int), terrain_m=z1, v_ne_mps=z3[:, :2], rates_radps=z3,
                 inside=np.zeros((n, 0), dtype=bool), xtrack_m=z1, alt_err_m=z1, speed_err_mps=z1,
                 arrival_time_s=arrival_s, closest_target_m=0.0, failure=None)  # fmt: skip


def _seq(n: int) -> np.ndarray:
    """As SITL flies cmpio's layout: takeoff 0-9 s, hold 10-49 s, run-in 50-59 s, route from 60 s."""
    seq = np.full(n, ROUTE_START_SEQ + 1)
    seq[:10], seq[10:50], seq[50:55], seq[55:60] = 1, HOLD_SEQ, RELEASE_SEQ, ROUTE_START_SEQ
    return seq


def test_phase_of_names_every_part_of_the_flight() -> None:
    n = 100
    tr = _trace("A", np.zeros((n, 3)), _seq(n), 90.0)
    p = phase_of(tr)
    assert [PHASES[k] for k in p[[0, 10, 50, 57, 60, 89, 90, 99]]] == [
        "takeoff", "hold", "run-in", "run-in", "route", "route", "end loiter", "end loiter"
    ]  # fmt: skip


def test_stacked_holds_a_level_apart_pass_and_a_closer_pair_fails_naming_its_phases() -> None:
    s = flat_scenario(max_arrival_spread_s=100.0)
    step = stacked_minimum_m(s)
    assert step == s.cooperation.late_separation_m
    n = 100
    a = np.column_stack([np.arange(n) * 50.0, np.zeros(n), np.full(n, 500.0)])
    b = a.copy()
    b[:, 1] = 1000.0  # 1 km apart on the route ...
    b[:60, 1] = 0.0  # ... but over each other in the start phases, a level up
    b[:60, 2] = 500.0 + step
    res = check_flight([_trace("A", a, _seq(n), 99.0), _trace("B", b, _seq(n), 99.0)], s, 1000.0)
    assert res.passed, res.failures
    b[:60, 2] = 500.0 + step - 20.0  # less than a level apart: D is broken in the hold
    res = check_flight([_trace("A", a, _seq(n), 99.0), _trace("B", b, _seq(n), 99.0)], s, 1000.0)
    (sentence,) = res.failures
    assert sentence.startswith("A (takeoff) and B (takeoff) came within") or "(hold)" in sentence
    assert f"less than {step:g} m apart in height" in sentence
    # On the route, height alone does not separate: a pair d apart vertically there fails D.
    b = a.copy()
    b[:, 2] += step
    res = check_flight([_trace("A", a, _seq(n), 99.0), _trace("B", b, _seq(n), 99.0)], s, 1000.0)
    assert any("(route)" in f and f"came within {step:.0f} m" in f for f in res.failures), res.failures
