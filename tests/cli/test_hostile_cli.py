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
    big.write_text("\n".join([*lines[: i + 1], "population = 100000", "waypoints = 1000", *lines[i + 1 :]]) + "\n")
    out = tmp_path / "out"
    line = one_line_error(cmpio("plan", big, "--out", out))
    assert line.startswith(f"cmpio: error: {big}: algorithm: ") and "GB of memory" in line and "--force" in line
    assert not out.exists()


def test_fly_after_an_infeasible_replan_refuses_the_old_missions(tmp_path):
    """Issue 16: after an infeasible re-plan into a folder with the missions of an earlier plan, `cmpio fly`
    flew the old missions and said PASSED. The schedules name the plan.json they were made from."""
    from tests.cli.test_plan_cli import PAPER

    out = tmp_path / "run"
    assert cmpio("plan", PAPER, "--out", out).returncode == 0
    old = (out / "UAV1.waypoints").read_bytes()
    tiny = tmp_path / "tiny.toml"
    tiny.write_text(
        PAPER.read_text()
        .replace("population = 50", "population = 6")
        .replace("map_compass_iterations = 100", "map_compass_iterations = 2")
        .replace("landmark_iterations = 50", "landmark_iterations = 1")
        .replace("leader_candidates = 5", "leader_candidates = 3")
    )
    assert cmpio("plan", tiny, "--out", out, "--seed", "3").returncode == 3  # infeasible: no missions written
    assert (out / "UAV1.waypoints").read_bytes() == old  # the old missions are still there
    line = one_line_error(cmpio("fly", out))
    assert "UAV1.schedule.json: plan_sha256: written for another plan.json" in line
    assert not (out / "flight.json").exists()
