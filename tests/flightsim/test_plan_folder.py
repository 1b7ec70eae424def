"""The plan folder as the replay and the figures read it: a flight of another plan.json is left out."""

from __future__ import annotations

import hashlib
import json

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
