"""The plan folder as the replay and the figures read it: a flight of another plan.json is left out."""

from __future__ import annotations

import hashlib
import json

import pytest

from flightsim.errors import FlightError
from flightsim.plan_folder import read_plan_folder, stale_flight
from tests.flightsim.replay_fixtures import make_plan_folder


def test_a_flight_of_another_plan_is_left_out_of_the_replay(tmp_path):
    d = make_plan_folder(tmp_path / "run")
    flight = json.loads((d / "flight.json").read_text())
    flight["plan_sha256"] = hashlib.sha256((d / "plan.json").read_bytes()).hexdigest()  # as the engines write it
    (d / "flight.json").write_text(json.dumps(flight))
    assert stale_flight(d) is None and read_plan_folder(d).trajectories
    plan = json.loads((d / "plan.json").read_text())
    plan["arrival_time_s"] = plan["arrival_time_s"] + 1.0  # planned again: another plan.json
    (d / "plan.json").write_text(json.dumps(plan))
    folder = read_plan_folder(d)
    assert folder.flight is None and folder.trajectories == {}
    assert "flown from another plan.json" in folder.stale_flight and folder.stale_flight == stale_flight(d)
    del flight["plan_sha256"]  # a flight.json from before the key: taken as it is
    (d / "flight.json").write_text(json.dumps(flight))
    assert stale_flight(d) is None and read_plan_folder(d).flight is not None


def _edited(tmp_path, name: str, edit):
    d = make_plan_folder(tmp_path / "run")
    obj = json.loads((d / name).read_text())
    edit(obj)
    (d / name).write_text(json.dumps(obj))
    return d


@pytest.mark.parametrize("name, edit, key", [
    ("flight.json", lambda o: o.update(failures=5), "failures"),
    ("flight.json", lambda o: o.update(uavs=5), "uavs"),
    ("flight.json", lambda o: o.update(uavs=[{"name": 3}]), "uavs"),
    ("flight.json", lambda o: o.update(passed="yes"), "passed"),
    ("flight.json", lambda o: o.update(arrival_spread_s="x"), "arrival_spread_s"),
    ("flight.json", lambda o: o["uavs"][0].update(reached_target=1), "uavs[0].reached_target"),
    ("flight.json", lambda o: o.update(pairs="x"), "pairs"),
    ("convergence.json", lambda o: o["uavs"]["UAV1"].update(pio=["a", "b"]), "uavs"),
    ("convergence.json", lambda o: o.update(uavs=[1, 2]), "uavs"),
])
def test_wrong_types_in_files_cmpio_wrote_itself_are_one_line_errors(tmp_path, name, edit, key):
    """Once `"failures": 5` or `"uavs": 5` in flight.json and a string in convergence.json reached the
    replay as an unexpected TypeError / ValueError (exit 1)."""
    d = _edited(tmp_path, name, edit)
    with pytest.raises(FlightError) as err:
        read_plan_folder(d)
    msg = str(err.value)
    assert msg.startswith(f"{d / name}: {key}: must be") and "\n" not in msg
