"""The run manifest: each step's outputs and inputs, stale records cleared, nothing outside the folder."""

from __future__ import annotations

import json
from pathlib import Path

from planner.files.run_manifest import MANIFEST_NAME, read_manifest, record_step, step_outputs


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(exist_ok=True)
    path.write_text(text)
    return path


def _plan_and_missions(folder: Path, plan_text: str, uavs: list[str]) -> None:
    _write(folder, "plan.json", plan_text)
    _write(folder, "scenario.toml", "s")
    record_step(folder, "plan", ["plan.json", "scenario.toml"])
    for u in uavs:
        _write(folder, f"{u}.waypoints", f"{plan_text} {u}")
    record_step(folder, "mission", [f"{u}.waypoints" for u in uavs], ["plan.json", "scenario.toml"])


def test_a_new_plan_clears_the_old_missions_and_flight(tmp_path):
    _plan_and_missions(tmp_path, "six", ["A", "B", "C", "D"])
    _write(tmp_path, "flight.json", "flown")
    _write(tmp_path, "A.trajectory.csv", "t")
    record_step(tmp_path, "flight", ["flight.json", "A.trajectory.csv"], ["plan.json", "A.waypoints", "B.waypoints"])
    _write(tmp_path, "figures/map.png", "png")
    record_step(tmp_path, "replay", ["figures/map.png"], ["plan.json", "flight.json"])

    _write(tmp_path, "plan.json", "three")
    removed = record_step(tmp_path, "plan", ["plan.json", "scenario.toml"])

    assert removed == [
        "A.trajectory.csv",
        "A.waypoints",
        "B.waypoints",
        "C.waypoints",
        "D.waypoints",
        "figures/map.png",
        "flight.json",
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == [MANIFEST_NAME, "plan.json", "scenario.toml"]  # figures/ too
    assert list(read_manifest(tmp_path)) == ["plan"]


def test_the_same_plan_again_keeps_what_was_made_from_it(tmp_path):
    _plan_and_missions(tmp_path, "same", ["A", "B"])
    assert record_step(tmp_path, "plan", ["plan.json", "scenario.toml"]) == []
    assert step_outputs(tmp_path, "mission") == ["A.waypoints", "B.waypoints"]
    assert (tmp_path / "A.waypoints").exists()


def test_a_step_written_again_removes_its_own_files_it_did_not_write_again(tmp_path):
    _plan_and_missions(tmp_path, "p", ["A", "B", "C"])
    (tmp_path / "C.waypoints").unlink()
    _write(tmp_path, "A.waypoints", "p A")  # same bytes
    removed = record_step(tmp_path, "mission", ["A.waypoints", "B.waypoints"], ["plan.json", "scenario.toml"])
    assert removed == []  # C was already gone
    _write(tmp_path, "B.waypoints", "p B")
    removed = record_step(tmp_path, "mission", ["A.waypoints"], ["plan.json", "scenario.toml"])
    assert removed == ["B.waypoints"]


def test_an_input_that_appears_makes_the_record_stale(tmp_path):
    _plan_and_missions(tmp_path, "p", ["A"])
    _write(tmp_path, "figures/map.png", "png")
    record_step(tmp_path, "replay", ["figures/map.png"], ["plan.json", "flight.json"])  # no flight.json yet
    _write(tmp_path, "flight.json", "flown")
    removed = record_step(tmp_path, "flight", ["flight.json"], ["plan.json", "A.waypoints"])
    assert removed == ["figures/map.png"]


def test_a_file_edited_since_cmpio_wrote_it_is_left_in_place(tmp_path):
    _plan_and_missions(tmp_path, "p", ["A", "B"])
    _write(tmp_path, "B.waypoints", "edited by hand")
    warnings: list[str] = []
    _write(tmp_path, "plan.json", "q")
    removed = record_step(tmp_path, "plan", ["plan.json", "scenario.toml"], warn=warnings.append)
    assert removed == ["A.waypoints"]
    assert (tmp_path / "B.waypoints").read_text() == "edited by hand"
    assert len(warnings) == 1 and "B.waypoints" in warnings[0] and "left in place" in warnings[0]


def test_names_that_leave_the_folder_are_never_removed(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    outside = _write(tmp_path, "victim.txt", "keep me")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    linked = _write(elsewhere, "x.png", "keep me too")
    (folder / "figures").symlink_to(elsewhere)
    (folder / "link.waypoints").symlink_to(outside)
    import hashlib

    digest = hashlib.sha256(b"keep me").hexdigest()
    hostile = {
        "format": "cmpio-run-manifest",
        "version": 1,
        "steps": {
            "mission": {
                "inputs": {"plan.json": "0" * 64},
                "outputs": {
                    "../victim.txt": digest,
                    str(outside): digest,
                    "link.waypoints": digest,
                    "figures/x.png": hashlib.sha256(b"keep me too").hexdigest(),
                },
            }
        },
    }
    _write(folder, MANIFEST_NAME, json.dumps(hostile))
    _write(folder, "plan.json", "p")
    assert record_step(folder, "plan", ["plan.json"]) == []
    assert outside.read_text() == "keep me" and linked.read_text() == "keep me too"
    assert (folder / "link.waypoints").is_symlink()


def test_a_corrupted_manifest_is_a_warning_and_is_written_again(tmp_path):
    _write(tmp_path, MANIFEST_NAME, '{"format": "cmpio-run-manifest", "version": 1, "steps": {"plan": 5}}')
    _write(tmp_path, "plan.json", "p")
    warnings: list[str] = []
    assert record_step(tmp_path, "plan", ["plan.json"], warn=warnings.append) == []
    assert len(warnings) == 1 and MANIFEST_NAME in warnings[0] and "steps.plan" in warnings[0]
    assert list(read_manifest(tmp_path)) == ["plan"]
    assert step_outputs(tmp_path, "plan") == ["plan.json"]
