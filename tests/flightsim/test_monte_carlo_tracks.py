"""The Monte Carlo tracks file and the per-run Parquet table: same numbers, same bytes, read back by
pyarrow; a file cmpio did not write is a one-line error; the replay draws all runs faintly or one run
brightly on the timeline, and leaves out tracks of another plan."""

from __future__ import annotations

import csv
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from rerun.chunk import RrdReader

from flightsim.errors import FlightError
from flightsim.monte_carlo import csv_bytes, parquet_bytes
from flightsim.monte_carlo_tracks import TRACKS_NAME, UavTrack, read_tracks, tracks_parquet_bytes
from flightsim.replay import write_replay
from mission.reader import plan_digest
from tests.flightsim.replay_fixtures import plan_folder_fixture  # noqa: F401 (registers the fixture)
from tests.flightsim.test_monte_carlo import _summaries
from tests.flightsim.test_replay import rows


def _runs(n: int, names=("UAV1", "UAV2", "UAV3")) -> dict:
    out = {}
    for k in range(n):
        t = np.arange(-20.0, 300.0 + k, 0.1)
        out[k] = {
            name: UavTrack.of(t, np.column_stack([50.0 * t + 100 * i, 2000.0 * i + 30.0 * k + 0 * t, 800.0 + 0.1 * t]))
            for i, name in enumerate(names)
        }
    return out


def test_the_tracks_file_is_deterministic_and_reads_back(tmp_path):
    runs = _runs(4)
    data = tracks_parquet_bytes(runs, "ab" * 32)
    assert data == tracks_parquet_bytes(runs, "ab" * 32)
    (tmp_path / TRACKS_NAME).write_bytes(data)
    table = pq.read_table(tmp_path / TRACKS_NAME)
    assert table.column_names == ["run", "uav", "t_s", "east_m", "north_m", "up_m"]
    assert table.num_rows == sum(len(tr.xyz_dm) for r in runs.values() for tr in r.values())
    back = read_tracks(tmp_path / TRACKS_NAME, 250_000.0)
    assert back.plan_sha256 == "ab" * 32 and sorted(back.runs) == [0, 1, 2, 3]
    for k, r in runs.items():
        for name, tr in r.items():
            assert np.array_equal(back.runs[k][name].t_s, tr.t_s)
            assert np.allclose(back.runs[k][name].xyz_m, tr.xyz_m, atol=2e-3)  # float32 in the file


def test_the_parquet_table_holds_the_csvs_numbers():
    runs = _summaries(6)
    table = pq.read_table(io.BytesIO(parquet_bytes(runs)))
    rows_csv = list(csv.DictReader(io.StringIO(csv_bytes(runs).decode())))
    assert table.column_names == list(rows_csv[0].keys())
    assert table.schema.field("run").type == pa.int32() and table.schema.field("passed").type == pa.bool_()
    for got, want in zip(table.to_pylist(), rows_csv, strict=True):
        for c, v in want.items():
            g = got[c]
            if c == "passed":
                assert g == (v == "true")
            elif isinstance(g, str):
                assert g == v
            else:
                assert (g is None and v == "") or g == float(v)
    assert parquet_bytes(runs) == parquet_bytes(runs)


@pytest.mark.parametrize("damage", ["text", "columns", "nan", "far", "fifo"])
def test_a_tracks_file_cmpio_did_not_write_is_a_one_line_error(tmp_path, damage):
    path = tmp_path / TRACKS_NAME
    good = pq.read_table(io.BytesIO(tracks_parquet_bytes(_runs(2), "")))
    if damage == "text":
        path.write_text("run,uav\n1,UAV1\n")
    elif damage == "columns":
        pq.write_table(good.drop_columns(["up_m"]), path)
    elif damage in ("nan", "far"):
        col = good["east_m"].to_numpy().copy()
        col[3] = np.nan if damage == "nan" else 1e7
        pq.write_table(good.set_column(3, "east_m", pa.array(col, type=pa.float32())), path)
    else:
        import os

        os.mkfifo(path)
    with pytest.raises(FlightError) as err:
        read_tracks(path, 250_000.0)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


@pytest.fixture()
def mc_folder(tmp_path, plan_folder):
    d = tmp_path / "mc"
    shutil.copytree(plan_folder, d)
    flight = json.loads((d / "flight.json").read_text())
    flight["plan_sha256"] = plan_digest(d)
    (d / "flight.json").write_text(json.dumps(flight))
    (d / TRACKS_NAME).write_bytes(tracks_parquet_bytes(_runs(5), flight["plan_sha256"]))
    return d


def _store(d: Path):
    return RrdReader(d / "replay.rrd").store()


def test_the_replay_draws_every_run_faintly(mc_folder):
    write_replay(mc_folder)
    strips, _ = rows(_store(mc_folder), "/world/monte_carlo/all/UAV2", "LineStrips3D:strips", static=True)
    assert len(strips) == 1 and len(strips[0]) == 4  # runs 1..4 (run 0 is the nominal flight itself)
    first = np.array(strips[0][0])
    assert np.allclose(first, _runs(5)[1]["UAV2"].xyz_m, atol=2e-3)


def test_the_replay_draws_a_chosen_run_on_the_timeline(mc_folder):
    write_replay(mc_folder, monte_carlo=3)
    store = _store(mc_folder)
    pos, t = rows(store, "/world/monte_carlo/run_3/UAV1/position", "Points3D:positions", static=False)
    want = _runs(5)[3]["UAV1"]
    assert np.array_equal(t, want.t_s) and np.allclose(np.array(pos)[:, 0], want.xyz_m, atol=2e-3)
    with pytest.raises(FlightError, match=r"--monte-carlo 9: no such run .* allowed 0\.\.4"):
        write_replay(mc_folder, monte_carlo=9)


def test_the_replay_leaves_out_tracks_of_another_plan(mc_folder):
    (mc_folder / TRACKS_NAME).write_bytes(tracks_parquet_bytes(_runs(3), "cd" * 32))
    warnings = []
    write_replay(mc_folder, warn=warnings.append)
    paths = set(_store(mc_folder).schema().entity_paths())
    assert not any("monte_carlo" in p for p in paths)
    assert len(warnings) == 1 and "another plan" in warnings[0]
    with pytest.raises(FlightError, match=r"not of the flight in flight\.json"):
        write_replay(mc_folder, monte_carlo=1)
    assert set(_store(mc_folder).schema().entity_paths()) == paths  # the refused call wrote nothing


def test_the_replay_leaves_out_tracks_the_flight_did_not_write(mc_folder):
    """A later single flight (the SITL engine leaves other files alone) lists its outputs in flight.json;
    the tracks of the earlier Monte Carlo are not among them and are left out."""
    from flightsim.outputs import with_flight_json

    flight = json.loads((mc_folder / "flight.json").read_text())
    files = [(p, p.read_bytes()) for p in sorted(mc_folder.glob("*.trajectory.csv"))]
    for path, data in with_flight_json(mc_folder, flight, files):
        path.write_bytes(data)
    warnings = []
    write_replay(mc_folder, warn=warnings.append)
    assert not any("monte_carlo" in p for p in _store(mc_folder).schema().entity_paths())
    assert len(warnings) == 1 and "not of the flight in flight.json" in warnings[0]
    # listed with its hash: drawn
    tracks = (mc_folder / TRACKS_NAME).read_bytes()
    for path, data in with_flight_json(mc_folder, flight, [*files, (mc_folder / TRACKS_NAME, tracks)]):
        path.write_bytes(data)
    write_replay(mc_folder)
    assert any("monte_carlo/all" in p for p in _store(mc_folder).schema().entity_paths())
