"""plan.json's reader: versions it reads, the renamed curve of version 1."""

from __future__ import annotations

import json

import pytest

from planner.files.plan_file import PLAN_VERSION, PlanFileError, read_plan_file


def _plan(version, **uav) -> dict:
    return {
        "format": "cmpio-plan",
        "version": version,
        "mode": "independent",
        "feasible": True,
        "arrival_time_s": None,
        "reasons": [],
        "uavs": [{"name": "UAV1", "feasible": True, "waypoints_m": [[0, 0, 100], [10, 0, 100]], **uav}],
    }


def test_a_version_1_plan_is_read_with_the_curve_under_its_new_name(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_plan(1, best_fitness_per_iteration=[3.0, 2.0])))
    u = read_plan_file(path, PlanFileError)["uavs"][0]
    assert u["best_objective_per_iteration"] == [3.0, 2.0] and "best_fitness_per_iteration" not in u


def test_the_current_version_keeps_its_keys(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_plan(PLAN_VERSION, best_objective_per_iteration=[1.0])))
    assert read_plan_file(path, PlanFileError)["uavs"][0]["best_objective_per_iteration"] == [1.0]


@pytest.mark.parametrize("version", [0, 3, True, 2.0, "2", None])
def test_other_versions_are_refused_naming_the_key(tmp_path, version):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_plan(version)))
    with pytest.raises(PlanFileError, match=r"plan\.json: version: expected 2 \(or 1\)"):
        read_plan_file(path, PlanFileError)


def test_a_plan_beside_another_scenario_than_its_own_is_refused(tmp_path):
    import hashlib

    (tmp_path / "scenario.toml").write_text("name = 'a'\n")
    plan = _plan(PLAN_VERSION)
    plan["scenario_sha256"] = hashlib.sha256(b"name = 'a'\n").hexdigest()
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(plan))
    assert read_plan_file(path, PlanFileError)["scenario_sha256"] == plan["scenario_sha256"]
    (tmp_path / "scenario.toml").write_text("name = 'b'\n")  # edited, or a write cut short
    with pytest.raises(PlanFileError, match=r"plan\.json: scenario_sha256: planned from another scenario than"):
        read_plan_file(path, PlanFileError)
    plan["scenario_sha256"] = "abc"
    path.write_text(json.dumps(plan))
    with pytest.raises(PlanFileError, match="must be the SHA-256"):
        read_plan_file(path, PlanFileError)
