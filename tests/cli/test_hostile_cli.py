"""The command line against hostile folders and its own bugs: a planted link, a folder in use, an
unexpected exception (one line, exit 1, the traceback only with --debug)."""

import fcntl
import os
import sys

import pytest

from tests.cli.test_plan_cli import cmpio, one_line_error, small


def test_a_planted_write_probe_link_is_never_followed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (out / ".cmpio-write-test").symlink_to(victim)
    res = cmpio("plan", small(tmp_path), "--out", out)
    assert res.returncode == 0, res.stderr
    assert victim.read_text() == "keep me"


def test_a_folder_in_use_is_refused_at_once_naming_the_holder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / ".cmpio.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, b"pid 4242 (cmpio run x.toml)\n")
        line = one_line_error(cmpio("plan", small(tmp_path), "--out", out))
    finally:
        os.close(fd)
    assert "in use by pid 4242 (cmpio run x.toml)" in line
    assert sorted(p.name for p in out.iterdir()) == [".cmpio.lock"]  # nothing written


def test_the_lock_of_a_killed_command_is_gone(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".cmpio.lock").write_text("pid 1 (cmpio plan, killed)\n")  # the file stays, the lock died with it
    res = cmpio("plan", small(tmp_path), "--out", out)
    assert res.returncode == 0, res.stderr


def test_an_unexpected_exception_is_one_line_and_exit_1(monkeypatch, capsys):
    from cmpio import cli

    def boom(*a, **k):
        raise RuntimeError("something\nno check caught")

    monkeypatch.setattr(cli, "load_scenario", boom)
    monkeypatch.setattr(sys, "argv", ["cmpio", "plan", "x.toml"])
    monkeypatch.setattr(cli.cli, "main", lambda **k: boom())
    with pytest.raises(SystemExit) as ex:
        cli.main()
    assert ex.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "cmpio: error: unexpected RuntimeError: something no check caught (please report it with "
        "the command; --debug shows the traceback)"
    ]
    monkeypatch.setattr(sys, "argv", ["cmpio", "--debug", "plan", "x.toml"])
    with pytest.raises(RuntimeError, match="no check caught"):
        cli.main()


def test_temporary_files_of_a_killed_command_are_removed_by_the_next_one(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".plan.json.abc123.tmp").write_text('{"half": ')  # what kill -9 mid-write leaves
    (out / "notes.tmp").write_text("the user's")  # not cmpio's pattern: kept
    res = cmpio("plan", small(tmp_path), "--out", out)
    assert res.returncode == 0, res.stderr
    assert not (out / ".plan.json.abc123.tmp").exists() and (out / "notes.tmp").exists()


def test_a_plan_too_big_for_the_machine_is_refused_before_the_folder_is_touched(tmp_path):
    text = small(tmp_path).read_text()
    big = tmp_path / "big.toml"
    lines = [ln for ln in text.splitlines() if not ln.startswith(("population", "waypoints"))]
    i = lines.index("[algorithm]")
    big.write_text("\n".join([*lines[: i + 1], "population = 100000", "waypoints = 200", *lines[i + 1 :]]) + "\n")
    out = tmp_path / "out"
    line = one_line_error(cmpio("plan", big, "--out", out))
    assert line.startswith(f"cmpio: error: {big}: algorithm: ") and "GB of memory" in line and "--force" in line
    assert not out.exists()


@pytest.mark.parametrize("manifest", [True, False], ids=["manifest", "folder-from-before-manifests"])
def test_fly_after_an_infeasible_replan_refuses_the_old_missions(tmp_path, manifest):
    """Issue 16: after an infeasible re-plan into a folder with the missions of an earlier plan, `cmpio fly`
    flew the old missions and said PASSED. Now the re-plan removes them (the run manifest); in a folder
    without a manifest they stay, and the schedules' plan SHA-256 makes `fly` refuse them."""
    from tests.cli.test_plan_cli import PAPER

    out = tmp_path / "run"
    assert cmpio("plan", PAPER, "--out", out).returncode == 0
    old = (out / "UAV1.waypoints").read_bytes()
    if not manifest:
        (out / "manifest.json").unlink()
    tiny = tmp_path / "tiny.toml"
    tiny.write_text(
        PAPER.read_text()
        .replace("population = 50", "population = 6")
        .replace("map_compass_iterations = 100", "map_compass_iterations = 2")
        .replace("landmark_iterations = 50", "landmark_iterations = 1")
        .replace("leader_candidates = 5", "leader_candidates = 3")
    )
    res = cmpio("plan", tiny, "--out", out, "--seed", "3", "--algorithm", "cm-pio")
    assert res.returncode == 3  # infeasible (CM-PIO cut short): no missions written
    line = one_line_error(cmpio("fly", out))
    if manifest:
        assert "removed 12 outputs of an older run" in res.stdout
        assert not any(out.glob("UAV*"))
        assert "no mission file for UAV1" in line, line
    else:
        assert (out / "UAV1.waypoints").read_bytes() == old  # the old missions are still there
        assert "UAV1.schedule.json: plan_sha256: written for another plan.json" in line
    assert not (out / "flight.json").exists()


def _two_uavs(tmp_path):
    """The paper scenario with UAV3 left out and a small flock (a different plan, fewer UAVs)."""
    from tests.cli.test_plan_cli import PAPER

    text = PAPER.read_text()
    start = text.index('[[uavs]]\nname = "UAV3"')
    end = text.index("[cost]")
    p = tmp_path / "two.toml"
    p.write_text(text[:start] + text[end:])
    return p


def _names(folder) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name != ".cmpio.lock")


def test_planning_another_scenario_into_a_used_folder_leaves_no_file_of_the_old_run(tmp_path):
    """Issue 15: planning another scenario into a folder left the old UAVs' missions next to the new
    plan.json. The run manifest records what each step wrote from what; a step whose inputs changed has
    its outputs removed."""
    from tests.cli.test_plan_cli import PAPER

    out = tmp_path / "run"
    assert cmpio("plan", PAPER, "--out", out).returncode == 0
    assert cmpio("replay", out).returncode == 0
    assert (out / "UAV3.waypoints").exists() and (out / "replay.rrd").exists()
    res = cmpio("plan", _two_uavs(tmp_path), "--out", out)
    assert res.returncode == 0, res.stderr
    assert "outputs of an older run that no longer belong here" in res.stdout
    expected = ["manifest.json", "plan.json", "scenario.toml", "timing.json"] + [
        f"UAV{i}{s}" for i in (1, 2) for s in (".parm", ".plan", ".schedule.json", ".waypoints")
    ]
    assert _names(out) == sorted(expected)  # the old replay and figures (and figures/) are gone too
    res = cmpio("replay", out)
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr


@pytest.mark.slow
def test_no_command_mixes_two_runs_after_a_flown_folder_is_planned_again(tmp_path):
    """Issue 15 with a real flight: `cmpio run` of the paper scenario, then a 2-UAV plan into the same
    folder: the flight of the 3-UAV plan (flight.json, trajectories, tlogs, replay, figures) is gone, and
    flying and replaying the new plan writes only its own UAVs' files."""
    from tests.cli.test_plan_cli import PAPER

    out = tmp_path / "run"
    assert cmpio("run", PAPER, "--out", out).returncode == 0
    assert (out / "UAV3.trajectory.csv").exists() and (out / "convergence.json").exists()
    assert cmpio("plan", _two_uavs(tmp_path), "--out", out).returncode == 0
    assert not any(n.startswith("UAV3") for n in _names(out))
    for gone in ("flight.json", "UAV1.tlog", "UAV1.trajectory.csv", "replay.rrd", "convergence.json"):
        assert not (out / gone).exists(), gone
    assert cmpio("fly", out).returncode == 0
    res = cmpio("replay", out)
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr
    assert not any(n.startswith("UAV3") for n in _names(out))
    flown = [u["name"] for u in __import__("json").loads((out / "flight.json").read_text())["uavs"]]
    assert flown == ["UAV1", "UAV2"]


def test_sitl_terrain_with_the_jsbsim_engine_is_one_line(tmp_path):
    line = one_line_error(cmpio("fly", tmp_path, "--sitl-terrain"))
    assert "--sitl-terrain is for --engine ardupilot" in line


def test_sitl_flat_ground_with_the_jsbsim_engine_is_one_line(tmp_path):
    line = one_line_error(cmpio("fly", tmp_path, "--sitl-flat-ground"))
    assert "--sitl-flat-ground is for --engine ardupilot" in line


def test_sitl_terrain_and_flat_ground_together_is_one_line(tmp_path):
    line = one_line_error(cmpio("fly", tmp_path, "--engine", "ardupilot", "--sitl-terrain", "--sitl-flat-ground"))
    assert "contradict each other" in line
