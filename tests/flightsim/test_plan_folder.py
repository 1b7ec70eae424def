"""The plan folder as the replay and the figures read it: a flight of another plan.json is left out."""

from __future__ import annotations

import hashlib
import json

import pytest

from flightsim.errors import FlightError
from flightsim.plan_folder import read_plan_folder
from tests.flightsim.replay_fixtures import make_plan_folder


def test_a_flight_of_another_plan_is_left_out_of_the_replay(tmp_path):
    d = make_plan_folder(tmp_path / "run")
    flight = json.loads((d / "flight.json").read_text())
    flight["plan_sha256"] = hashlib.sha256((d / "plan.json").read_bytes()).hexdigest()  # as the engines write it
    (d / "flight.json").write_text(json.dumps(flight))
    assert read_plan_folder(d).stale_flight is None and read_plan_folder(d).trajectories
    plan = json.loads((d / "plan.json").read_text())
    plan["arrival_time_s"] = plan["arrival_time_s"] + 1.0  # planned again: another plan.json
    (d / "plan.json").write_text(json.dumps(plan))
    folder = read_plan_folder(d)
    assert folder.flight is None and folder.trajectories == {}
    assert "flown from another plan.json" in folder.stale_flight
    del flight["plan_sha256"]  # a flight.json from before the key: taken as it is
    (d / "flight.json").write_text(json.dumps(flight))
    assert read_plan_folder(d).stale_flight is None and read_plan_folder(d).flight is not None


def _edited(tmp_path, name: str, edit):
    d = make_plan_folder(tmp_path / "run")
    obj = json.loads((d / name).read_text())
    edit(obj)
    (d / name).write_text(json.dumps(obj))
    return d


@pytest.mark.parametrize(
    "name, edit, key",
    [
        ("flight.json", lambda o: o.update(failures=5), "failures"),
        ("flight.json", lambda o: o.update(uavs=5), "uavs"),
        ("flight.json", lambda o: o.update(uavs=[{"name": 3}]), "uavs"),
        ("flight.json", lambda o: o.update(passed="yes"), "passed"),
        ("flight.json", lambda o: o.update(arrival_spread_s="x"), "arrival_spread_s"),
        ("flight.json", lambda o: o["uavs"][0].update(reached_target=1), "uavs[0].reached_target"),
        ("flight.json", lambda o: o.update(pairs="x"), "pairs"),
        ("convergence.json", lambda o: o["uavs"]["UAV1"].update(pio=["a", "b"]), "uavs"),
        ("convergence.json", lambda o: o.update(uavs=[1, 2]), "uavs"),
    ],
)
def test_wrong_types_in_files_cmpio_wrote_itself_are_one_line_errors(tmp_path, name, edit, key):
    """Once `"failures": 5` or `"uavs": 5` in flight.json and a string in convergence.json reached the
    replay as an unexpected TypeError / ValueError (exit 1)."""
    d = _edited(tmp_path, name, edit)
    with pytest.raises(FlightError) as err:
        read_plan_folder(d)
    msg = str(err.value)
    assert msg.startswith(f"{d / name}: {key}: must be") and "\n" not in msg


def test_a_trajectory_flight_json_was_not_written_with_leaves_the_flight_out(tmp_path):
    """flight.json names every output with its SHA-256 and is renamed last: a command killed among the
    renames leaves the old flight.json with some new files, which the reader refuses to show as one
    flight (the replay and figures then show the plan only, with the reason)."""
    import numpy as np

    from flightsim.outputs import with_flight_json

    d = make_plan_folder(tmp_path / "run")
    flight = json.loads((d / "flight.json").read_text())
    files = [(d / f"{n}.trajectory.csv", (d / f"{n}.trajectory.csv").read_bytes()) for n in ("UAV1", "UAV2", "UAV3")]
    for path, data in with_flight_json(d, flight, files):
        path.write_bytes(data)
    whole = read_plan_folder(d)
    assert whole.stale_flight is None and sorted(whole.trajectories) == ["UAV1", "UAV2", "UAV3"]
    assert list(json.loads((d / "flight.json").read_text())["outputs"]) == [p.name for p, _ in files]
    # the new UAV2 trajectory landed, flight.json did not: a different flight's bytes
    text = (d / "UAV2.trajectory.csv").read_text().splitlines()
    (d / "UAV2.trajectory.csv").write_text("\n".join(text[:-1]) + "\n")
    mixed = read_plan_folder(d)
    assert mixed.flight is None and mixed.trajectories == {}
    assert "UAV2.trajectory.csv is not the file" in mixed.stale_flight and "\n" not in mixed.stale_flight
    assert np.isfinite(mixed.waypoints_m["UAV1"]).all()  # the plan is still shown
