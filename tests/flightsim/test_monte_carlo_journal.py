"""The Monte Carlo journal: exact round trip of a run, a cut line dropped, another plan or seed starts
over; slow: a resumed Monte Carlo takes the journal's runs and flies the rest, and one whose worker is
killed mid-run still completes with the same numbers."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import signal
import threading
import time

import numpy as np
import pytest

from flightsim.monte_carlo import RunSummary
from flightsim.monte_carlo_journal import JOURNAL_NAME, Journal, JournalKey, inputs_digest
from flightsim.monte_carlo_tracks import UavTrack, tracks_from_json, tracks_json
from tests.flightsim.helpers import flat_toml, write_plan
from tests.flightsim.test_monte_carlo import _summaries

KEY = JournalKey("ab" * 32, 4, 1.0, 0.0, None, False)


def test_a_run_survives_the_journal_exactly():
    for s in _summaries(25):
        assert RunSummary.from_json(json.loads(json.dumps(s.to_json()))) == s


def _tracks(run: int) -> dict:
    t = np.arange(-31.0, 40.0, 0.05)
    xyz = np.column_stack([55.0 * t + run, 300.0 * np.sin(t / 9.0), 1000.0 + 0.01 * t])
    return {"UAV1": UavTrack.of(t, xyz), "UAV2": UavTrack.of(t, xyz[::-1] * 0.5)}


def _same_tracks(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(a[n].t0_s == b[n].t0_s and np.array_equal(a[n].xyz_dm, b[n].xyz_dm) for n in a)


def test_a_track_is_every_2_s_to_the_decimetre_and_survives_json_exactly():
    tr = _tracks(3)
    u = tr["UAV1"]
    assert u.t0_s == -30.0 and u.t_s[-1] == 38.0 and np.allclose(np.diff(u.t_s), 2.0)
    assert np.allclose(u.xyz_m[:, 0], 55.0 * u.t_s + 3, atol=0.05)  # interpolated at the whole steps
    assert _same_tracks(tracks_from_json(json.loads(json.dumps(tracks_json(tr)))), tr)


@pytest.mark.parametrize(
    "bad",
    [
        {"UAV1": [0.0, [1, 2]]},
        {"UAV1": [0.0, [1.5, 2, 3]]},
        {"UAV1": [1e9, []]},
        {"UAV1": "x"},
        [1, 2],
        {"UAV1": [0.0, [10**9, 0, 0]]},
    ],
)
def test_a_track_it_did_not_write_is_refused(bad):
    with pytest.raises(ValueError):
        tracks_from_json(bad)


@pytest.mark.parametrize(
    "change",
    [
        ("run", True),
        ("run", -1),
        ("passed", 1),
        ("causes", ["weather"]),
        ("numbers", [float("nan")] * 5),
        ("draws", [0.0, 0.0, 0.0, 1.0, 0.0]),
        ("failures", "text"),
    ],
)
def test_a_row_it_did_not_write_is_refused(change):
    obj = _summaries(3)[1].to_json()
    obj[change[0]] = change[1]
    with pytest.raises((ValueError, KeyError, TypeError)):
        RunSummary.from_json(obj)


def test_journal_keeps_runs_drops_a_cut_line_and_starts_over_for_another_key(tmp_path):
    runs = _summaries(6)
    j = Journal.open(tmp_path, KEY)
    assert j.done == {}
    for s in runs[1:4]:
        j.add(s, _tracks(s.run))
    with open(tmp_path / JOURNAL_NAME, "ab") as fh:  # a kill in the middle of a write
        fh.write(json.dumps(runs[4].to_json()).encode()[:40])
    again = Journal.open(tmp_path, KEY)
    assert again.done == {k: runs[k] for k in (1, 2, 3)} and again.dropped == 1
    assert all(_same_tracks(again.tracks[k], _tracks(k)) for k in (1, 2, 3))
    again.add(runs[5], _tracks(5))  # appended after the rewrite, not glued to the cut line
    assert Journal.open(tmp_path, KEY).done == {k: runs[k] for k in (1, 2, 3, 5)}
    other = Journal.open(tmp_path, dataclasses.replace(KEY, seed=5))
    assert other.done == {}
    assert Journal.open(tmp_path, KEY).done == {}  # the other key's journal replaced this one
    other.remove()
    assert not (tmp_path / JOURNAL_NAME).exists()


def test_the_inputs_digest_follows_the_mission_files(tmp_path):
    (tmp_path / "plan.json").write_text("{}")
    (tmp_path / "UAV1.waypoints").write_text("QGC WPL 110\n")
    (tmp_path / "notes.txt").write_text("not read by a flight")
    a = inputs_digest(tmp_path)
    (tmp_path / "notes.txt").write_text("changed")
    assert inputs_digest(tmp_path) == a
    (tmp_path / "UAV1.waypoints").write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t0\t0\t0\t1\n")
    assert inputs_digest(tmp_path) != a


# ---------------------------------------------------------------- flights (slow)


def _folder(tmp_path):
    text = flat_toml(2, spacing_m=8000.0).replace(
        "[flight]", "[flight]\nforecast_error_speed_mps = 2.0\nforecast_error_dir_deg = 20.0"
    )
    return write_plan(tmp_path, "flat2", text)


def _rows(d):
    return (d / "monte_carlo.csv").read_text().splitlines()


@pytest.mark.slow
def test_a_resumed_monte_carlo_takes_the_journal_runs_and_flies_the_rest(tmp_path):
    from flightsim.fly import fly_plan_dir

    d = _folder(tmp_path)
    fly_plan_dir(d, progress=False, seed=4, runs=4, loiter_check_s=0.0)
    whole = _rows(d)
    assert not (d / JOURNAL_NAME).exists()
    rep = fly_plan_dir(d, progress=False, seed=4, runs=4, loiter_check_s=0.0)
    run2 = rep.runs[2]
    key = JournalKey(inputs_digest(d), 4, 1.0, 0.0, None, False)
    marked = dataclasses.replace(run2, arrival_spread_s=99.999)  # a value no flight gives: proves it was read
    Journal.open(d, key).add(marked, {})
    fly_plan_dir(d, progress=False, seed=4, runs=4, loiter_check_s=0.0)
    resumed = _rows(d)
    assert resumed[3] != whole[3] and ",99.999," in resumed[3]
    assert [r for i, r in enumerate(resumed) if i != 3] == [r for i, r in enumerate(whole) if i != 3]
    # a journal of another seed is not used
    Journal.open(d, dataclasses.replace(key, seed=5)).add(marked, {})
    fly_plan_dir(d, progress=False, seed=4, runs=4, loiter_check_s=0.0)
    assert _rows(d) == whole


@pytest.mark.slow
def test_a_monte_carlo_whose_worker_is_killed_completes_with_the_same_numbers(tmp_path):
    from flightsim.fly import fly_plan_dir

    d = _folder(tmp_path)
    fly_plan_dir(d, progress=False, seed=4, runs=4, loiter_check_s=0.0, workers=1)
    whole = _rows(d)
    killed = []

    def kill_a_worker():
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not killed:
            kids = multiprocessing.active_children()
            if kids:
                time.sleep(1.0)  # in the middle of a run
                os.kill(kids[0].pid, signal.SIGKILL)
                killed.append(kids[0].pid)
            time.sleep(0.05)

    t = threading.Thread(target=kill_a_worker)
    t.start()
    fly_plan_dir(d, progress=False, seed=4, runs=4, loiter_check_s=0.0, workers=1)
    t.join()
    assert killed and _rows(d) == whole
