"""The other commands from the command line: folders without a plan, unwritable outputs, and one
whole `cmpio run` (slow)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli.test_plan_cli import PAPER, ROOT, cmpio, one_line_error


@pytest.mark.parametrize("command", ["mission", "fly", "replay"])
def test_folder_without_a_plan(tmp_path, command):
    line = one_line_error(cmpio(command, tmp_path))
    assert "not a plan folder, plan.json is missing" in line
    line = one_line_error(cmpio(command, tmp_path / "nowhere"))
    assert "no such plan folder" in line


def test_run_with_missing_scenario(tmp_path):
    res = cmpio("run", tmp_path / "none.toml", "--out", tmp_path / "o")
    assert "no such scenario file" in one_line_error(res)
    assert "[1/5]" not in res.stdout  # the error comes before the first step is announced


def test_run_refuses_a_scenario_no_plan_can_fly_before_the_first_step(tmp_path):
    """Issue 30: `algorithm.waypoints = 1000` had planned for more than 12 minutes in silence."""
    from tests.cli.test_plan_cli import small

    res = cmpio("run", small(tmp_path, **{"waypoints = 11": "waypoints = 1000"}), "--out", tmp_path / "o")
    assert "algorithm.waypoints: 1000 waypoints make 999 legs" in one_line_error(res)
    assert "[1/5]" not in res.stdout and not (tmp_path / "o").exists()


def test_run_offers_what_the_steps_offer():
    text = " ".join(cmpio("run", "--help").stdout.split())
    for option in ("--independent", "--firmware", "--runs", "--keep-schedule", "--scheduler", "--alt-frame"):
        assert option in text
    for command in ("plan", "fly"):
        res = " ".join(cmpio(command, "--help").stdout.split())
        assert "Seed of the" in res  # plan's seed and fly's seed say which generator they seed


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    line = one_line_error(cmpio("plan", PAPER, "--out", blocker / "sub"))
    assert "cannot create the output folder" in line


def test_fly_rejects_bad_wind_scale(tmp_path):
    line = one_line_error(cmpio("fly", tmp_path, "--wind-scale", "9"))
    assert "--wind-scale" in line


def test_help_lists_the_commands():
    res = cmpio("--help")
    assert res.returncode == 0
    for c in ("plan", "mission", "fly", "replay", "run"):
        assert c in res.stdout


@pytest.mark.slow
def test_run_end_to_end_on_the_default_scenario(tmp_path):
    out = tmp_path / "plateau"
    res = cmpio("run", ROOT / "scenarios" / "plateau_3uav.toml", "--out", out)
    assert res.returncode == 0, res.stdout + res.stderr
    plan = json.loads((out / "plan.json").read_text())
    flight = json.loads((out / "flight.json").read_text())
    assert plan["feasible"] and flight["passed"]
    names = [u["name"] for u in plan["uavs"]]
    for n in names:
        for suffix in (".waypoints", ".plan", ".schedule.json", ".trajectory.csv", ".tlog"):
            assert (out / f"{n}{suffix}").stat().st_size > 0
    assert (out / "replay.rrd").stat().st_size > 100_000
    for fig in (
        "map.png",
        "view3d.png",
        "convergence.png",
        "cooperative_fitness.png",
        "coordination.png",
        "separation.png",
    ):
        assert (out / "figures" / fig).stat().st_size > 10_000
    assert flight["arrival_spread_s"] <= 3.0
    assert "flight checks PASSED" in res.stdout
    for listed in (
        "UAV1.waypoints",
        "UAV1.plan",
        "UAV1.schedule.json",
        "UAV1.parm",
        "UAV1.tlog",
        "UAV1.trajectory.csv",
        "replay.rrd",
    ):
        assert listed in res.stdout.split("outputs:")[1]
    rerun = Path(sys.executable).with_name("rerun")
    if rerun.exists():
        assert subprocess.run([rerun, "rrd", "verify", out / "replay.rrd"], capture_output=True).returncode == 0


@pytest.mark.slow
def test_plateau_3uav_flies_every_arrival_within_a_second_of_the_schedule(tmp_path):
    out = tmp_path / "p"
    assert cmpio("plan", ROOT / "scenarios" / "plateau_3uav.toml", "--out", out).returncode == 0
    res = cmpio("fly", out)
    assert res.returncode == 0, res.stdout + res.stderr
    flight = json.loads((out / "flight.json").read_text())
    assert flight["engine"] == "jsbsim" and flight["passed"]
    for u in flight["uavs"]:
        planned = json.loads((out / f"{u['name']}.schedule.json").read_text())["arrival_time_s"]
        assert abs(u["arrival_time_s"] - planned) < 1.0, u["name"]
        times = flight["waypoint_times"][u["name"]]
        assert all(w["flown_s"] is not None and abs(w["flown_s"] - w["predicted_s"]) < 1.0 for w in times)


def test_mission_start_time_in_the_past_is_refused(tmp_path):
    out = tmp_path / "p"
    assert cmpio("plan", PAPER, "--out", out).returncode == 0
    line = one_line_error(cmpio("mission", out, "--start-time", "2001-01-01T00:00:00Z"))
    assert "--start-time" in line and "must be in the future" in line
    res = cmpio("mission", out, "--start-time", "2099-05-01T06:30:00Z")
    assert res.returncode == 0, res.stderr
    sched = json.loads((out / "UAV1.schedule.json").read_text())
    assert sched["start"]["start_time_utc"] == "2099-05-01T06:30:00Z"


def test_fly_help_names_schedule_keeping_and_the_monte_carlo_files():
    res = cmpio("fly", "--help")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    assert "--keep-schedule" in text and "in either engine" in text
    assert "monte_carlo.csv" in text and "figures/monte_carlo.png" in text


def _folder_bytes(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file() and p.name != ".cmpio.lock"}


def test_a_scheduler_that_cannot_be_reached_is_a_one_line_error_before_anything_flies(tmp_path):
    out = tmp_path / "p"
    assert cmpio("plan", PAPER, "--out", out).returncode == 0
    before = _folder_bytes(out)
    line = one_line_error(cmpio("fly", out, "--runs", "3", "--scheduler", "tcp://127.0.0.1:9"))
    assert "--scheduler: cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in line
    assert _folder_bytes(out) == before
    env_res = subprocess.run(
        [sys.executable, "-m", "cmpio.cli", "fly", str(out), "--runs", "3"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "CMPIO_SCHEDULER": "tcp://127.0.0.1:9"},
    )
    assert "$CMPIO_SCHEDULER" in one_line_error(env_res)
    line = one_line_error(cmpio("fly", out, "--engine", "ardupilot", "--scheduler", "tcp://127.0.0.1:9"))
    assert "--scheduler are for the JSBSim engine" in line
    assert _folder_bytes(out) == before


def test_plan_convergence_writes_what_the_replay_draws_convergence_png_from(tmp_path):
    """Issue 15: convergence.png silently appeared only after `cmpio run`."""
    from tests.cli.test_plan_cli import small

    scenario = small(tmp_path)
    plain, conv = tmp_path / "plain", tmp_path / "conv"
    assert cmpio("plan", scenario, "--out", plain).returncode == 0
    res = cmpio("replay", plain)
    assert res.returncode == 0 and "no convergence.png" in res.stdout and "--convergence" in res.stdout
    res = cmpio("plan", scenario, "--out", conv, "--convergence")
    assert res.returncode == 0 and f"convergence: {conv / 'convergence.json'}" in res.stdout, res.stdout
    for alg in ("pio", "cm-pio"):  # the two extra planning runs each announced (issue 30: progress)
        assert f"  convergence: planning every UAV alone with {alg} (3 runs of one flock each)" in res.stdout
    assert "  convergence: done in " in res.stdout
    res = cmpio("replay", conv)
    assert res.returncode == 0 and (conv / "figures" / "convergence.png").exists()
    assert "no convergence.png" not in res.stdout
    steps = [s.split(" (")[0].split(" ...")[0] for s in res.stdout.splitlines() if s.startswith("  replay: ")]
    assert steps[0].startswith("  replay: writing ") and steps[1:3] == ["  replay: figures", "  replay: maps"]
    assert steps[3].startswith("  replay: done in ")
    manifest = json.loads((conv / "manifest.json").read_text())
    assert list(manifest["steps"]["convergence"]["outputs"]) == ["convergence.json"]


def test_run_takes_the_flights_seed_and_can_skip_the_convergence_runs(tmp_path):
    """`--seed` is the planner's in every command; `run --flight-seed` is the flights' (as `fly --seed`),
    and `--no-convergence` leaves out step 4 (independent PIO/CM-PIO runs drawn only as a figure)."""
    import json

    from tests.cli.in_process import run_cmpio

    out = tmp_path / "run"
    status, text = run_cmpio(
        ["run", "scenarios/plateau_3uav.toml", "--out", str(out), "--flight-seed", "5", "--no-convergence"], 600
    )
    assert status == 0, text
    assert not (out / "convergence.json").exists()
    assert json.loads((out / "flight.json").read_text())["seed"] == 5
    assert json.loads((out / "plan.json").read_text())["seed"] == 1


def test_mission_says_when_it_starts_and_ends_on_stdout(tmp_path):
    """Issue 30: `cmpio mission` built the phases and files in silence (a profile at 390 m/s ran for
    minutes after the last line). Its start line comes once the inputs are checked, its end line after
    the files are written, both on stdout like `cmpio plan`'s; a bad folder is still one line on stderr."""
    out = tmp_path / "p"
    assert cmpio("plan", PAPER, "--out", out).returncode == 0
    res = cmpio("mission", out)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].startswith("  missions: 3 UAVs of ") and lines[0].endswith("(relative altitudes) ...")
    assert "phases (holds, run-ins, end loiters) and ardupilot mission files" in lines[0]
    assert lines[1].startswith("  missions: 12 files written in ") and lines[1].endswith(" s")
    assert [Path(line).name for line in lines[2:]][:4] == [
        "UAV1.waypoints",
        "UAV1.plan",
        "UAV1.schedule.json",
        "UAV1.parm",
    ]
    (out / "plan.json").write_text("{")
    bad = cmpio("mission", out)
    assert "plan.json" in one_line_error(bad) and "missions:" not in bad.stdout


def test_fly_and_run_take_the_flight_step_options_from_one_block():
    """`fly` and `run` share --aircraft and the block of cmpio/cli.py `flight_options` (--runs, the
    flights' seed, --keep-schedule, --scheduler, --workers): the same values parse to the same parameters, and
    the flights' seed is `fly --seed` and `run --flight-seed` (run's --seed stays the planner's)."""
    import click

    from cmpio.cli import cli

    # parsed under the group's context, as `cmpio fly` is (click keeps the help option a command first
    # made: without the group's -h it would lose -h for the rest of the session)
    root = click.Context(cli, info_name="cmpio", **cli.context_settings)
    shared = ["--aircraft", "cmpio_uav", "--runs", "3", "--keep-schedule", "--scheduler", "tcp://127.0.0.1:9"]
    shared += ["--workers", "2"]
    fly = cli.commands["fly"].make_context("fly", ["DIR", *shared, "--seed", "7"], parent=root).params
    run = cli.commands["run"].make_context("run", ["S.toml", "--out", "O", *shared, "--flight-seed", "7"], parent=root)
    run = run.params
    for key in ("aircraft", "runs", "flight_seed", "keep_schedule", "scheduler", "workers"):
        assert fly[key] == run[key], key
    assert fly["flight_seed"] == 7 and run["seed"] == 1  # run's --seed: the planner's, by default 1
    options = {c: {o for p in cli.commands[c].params for o in p.opts} for c in ("fly", "run")}
    assert {"--aircraft", "--runs", "--keep-schedule", "--scheduler", "--workers", "--force"} <= options[
        "fly"
    ] & options["run"]
    assert "--seed" in options["fly"] and "--flight-seed" in options["run"] and "--flight-seed" not in options["fly"]


@pytest.mark.parametrize("value", ["0", "257", "x"])
def test_run_refuses_a_bad_workers_count_in_one_line_as_fly_does(tmp_path, value):
    """`run --workers` is fly's option (the flight block): a count outside 1-256 is one line naming the
    option, before the first step and before --out is made."""
    out = tmp_path / "o"
    line = one_line_error(cmpio("run", PAPER, "--out", out, "--workers", value))
    assert "'--workers'" in line and "1<=x<=256" in line, line
    assert not out.exists()
    fly = one_line_error(cmpio("fly", tmp_path, "--workers", value))
    assert fly == line  # the same answer from both commands


def test_run_passes_workers_to_the_flights(tmp_path, monkeypatch):
    """`run --workers 2` reaches the flight step (flightsim/fly.py `fly_plan_dir`) as workers=2, unset as
    None (one per core); the flight itself is stubbed, stopping the run after step 3 begins."""
    import flightsim.fly
    from cmpio.cli import CliError
    from tests.cli.in_process import run_cmpio
    from tests.cli.test_plan_cli import small

    seen = []

    def flights(plan_dir, **options):
        seen.append(options["workers"])
        raise CliError("stopped before flying (test)")

    monkeypatch.setattr(flightsim.fly, "fly_plan_dir", flights)
    scenario = small(tmp_path)
    for argv, workers in ((["--workers", "2"], 2), ([], None)):
        status, err = run_cmpio(["run", str(scenario), "--out", str(tmp_path / "o"), *argv], 300)
        assert status == 2 and "stopped before flying (test)" in err, err
        assert seen.pop() == workers
