"""`cmpio plan` from the command line: exit statuses, one-line errors, byte-identical output."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from planner.optimizer import DEFAULT_PLANNER

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "plateau_3uav_paper.toml"


def cmpio(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "cmpio.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def small(tmp_path: Path, **replace) -> Path:
    text = PAPER.read_text()
    text = (
        text.replace("population = 50", "population = 12")
        .replace("map_compass_iterations = 100", "map_compass_iterations = 10")
        .replace("landmark_iterations = 50", "landmark_iterations = 5")
    )
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / "small.toml"
    p.write_text(text)
    return p


def one_line_error(res, status=2):
    assert res.returncode == status, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("cmpio: error: ")
    return lines[0]


def test_missing_scenario(tmp_path):
    line = one_line_error(cmpio("plan", tmp_path / "none.toml", "--out", tmp_path / "o"))
    assert "none.toml: no such scenario file" in line


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        ("population = 12", "population = 2", "algorithm.population: 2 is out of range; allowed [4, 100000]"),
        ("k1 = 0.4", "k1 = 'a lot'", "cost.k1: must be a number"),
        (
            "start_m = [0.0, 0.0, 300.0]",
            "start_m = [0.0, 0.0, 0.0]",
            "uavs[0].start_m: z = 0 m lies inside the terrain",
        ),
        ("ceiling_m = 1200.0", "ceiling_m = 1200.0\nwingspan_m = 3.0", "profiles.paper.wingspan_m: unknown key"),
        ('name = "UAV2"', "", "uavs[1].name: missing required key"),
    ],
)
def test_bad_scenarios_exit_2_with_their_message(tmp_path, old, new, fragment):
    path = small(tmp_path)
    text = path.read_text().replace(old, new, 1)
    path.write_text(text)
    line = one_line_error(cmpio("plan", path, "--out", tmp_path / "o"))
    assert fragment in line
    assert str(path) in line
    assert not (tmp_path / "o" / "plan.json").exists()


def test_bad_option_values(tmp_path):
    line = one_line_error(cmpio("plan", PAPER, "--out", tmp_path / "o", "--algorithm", "ga"))
    assert "--algorithm" in line
    one_line_error(cmpio("plan", PAPER, "--out", tmp_path / "o", "--seed", "minus"))


def test_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    line = one_line_error(cmpio("plan", small(tmp_path), "--out", f))
    assert "is not a folder" in line


def test_same_seed_gives_byte_identical_plan(tmp_path):
    path = small(tmp_path)
    for d in ("a", "b"):
        res = cmpio("plan", path, "--out", tmp_path / d, "--independent", "--seed", "4", "--allow-infeasible")
        assert res.returncode in (0, 3), res.stderr
    a = (tmp_path / "a" / "plan.json").read_bytes()
    assert a == (tmp_path / "b" / "plan.json").read_bytes()
    plan = json.loads(a)
    assert plan["mode"] == "independent" and plan["seed"] == 4 and plan["algorithm"] == DEFAULT_PLANNER
    assert plan["evaluations"] > 0
    assert plan["scenario_sha256"] == __import__("hashlib").sha256(path.read_bytes()).hexdigest()
    assert (tmp_path / "a" / "scenario.toml").read_bytes() == path.read_bytes()
    u = plan["uavs"][0]
    assert set(u) >= {
        "name",
        "waypoints_m",
        "length_m",
        "cost",
        "fitness",
        "feasible",
        "violations",
        "best_objective_per_iteration",
    }
    assert u["waypoints_m"][0] == [0.0, 0.0, 300.0]
    assert (tmp_path / "a" / "timing.json").exists()


def test_impossible_scenario_exits_3_and_records_reasons(tmp_path):
    # UAV2's target 50 m from UAV1's, with d = 100 m
    path = small(tmp_path, **{"target_m = [19800.0, 19800.0, 1000.0]": "target_m = [19950.0, 19800.0, 1000.0]"})
    res = cmpio("plan", path, "--out", tmp_path / "o")
    assert res.returncode == 3, res.stderr
    plan = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert plan["feasible"] is False
    assert any("UAV1 and UAV2" in r and "d = 100 m" in r for r in plan["reasons"])
    assert not list((tmp_path / "o").glob("*.waypoints"))
    assert "no mission files written" in res.stdout


def test_route_cma_from_the_command_line(tmp_path):
    res = cmpio("plan", PAPER, "--out", tmp_path / "o", "--algorithm", "route+cma")
    assert res.returncode == 0, res.stderr
    plan = json.loads((tmp_path / "o" / "plan.json").read_text())
    assert plan["algorithm"] == "route+cma" and plan["feasible"]
    assert (tmp_path / "o" / "UAV1.waypoints").exists()
    line = one_line_error(cmpio("plan", PAPER, "--out", tmp_path / "p", "--algorithm", "route+pso"))
    assert "--algorithm" in line and "route+cma" in line


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [  # issue 30: the two fuzzed scenarios that ran more than 12 minutes in silence
        ("waypoints = 11", "waypoints = 1000", "algorithm.waypoints: 1000 waypoints make 999 legs"),
        ("max_mps = 60.0", "max_mps = 400.0", "profiles.paper.max_mps: 400.0 is out of range; allowed [1, 340]"),
        ("max_mps = 60.0", "max_mps = 300.0", "profiles.paper.max_mps: 300 m/s at max_bank_deg = 30 turns on a hold"),
    ],
)
def test_the_fuzzed_hangs_are_refused_at_once_with_the_key_and_its_range(tmp_path, old, new, fragment):
    path = small(tmp_path, **{old: new})
    line = one_line_error(cmpio("plan", path, "--out", tmp_path / "o"))
    assert fragment in line and "allowed [" in line, line
    assert not (tmp_path / "o").exists()


def test_planning_says_when_it_starts_and_ends(tmp_path):
    res = cmpio("plan", small(tmp_path), "--out", tmp_path / "o")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    start = next(i for i, s in enumerate(lines) if s.startswith("  planning plateau_3uav_paper (route+cma): "))
    assert "3 UAVs x population 12 x 11 waypoints, estimated at most" in lines[start]
    assert lines[start + 1].startswith("  planned in ") and "path evaluations" in lines[start + 1]
    assert any(s.startswith("  phase stage (holds, run-ins, end loiters, mission files) in ") for s in lines)


def test_a_launch_area_bounds_the_start_phases_and_a_plan_that_leaves_it_is_infeasible(tmp_path):
    """Issue 29 item 1: with [launch_area] the holds, run-ins, takeoffs and climb-outs stay inside it or the
    flight space; where they cannot, `cmpio plan` says INFEASIBLE and names the phase (bundled scenarios state
    none: their holds lie 0.5-8.7 km outside their flight spaces, behind the starts)."""
    roomy = "\n[launch_area]\nx_min_m = -9000.0\nx_max_m = 0.0\ny_min_m = -6000.0\ny_max_m = 12000.0\n"
    path = small(tmp_path)
    path.write_text(path.read_text() + roomy)
    res = cmpio("plan", path, "--out", tmp_path / "ok")
    assert res.returncode == 0, res.stdout + res.stderr
    tight = roomy.replace("x_min_m = -9000.0", "x_min_m = -300.0")
    path.write_text(small(tmp_path).read_text() + tight)
    res = cmpio("plan", path, "--out", tmp_path / "no")
    assert res.returncode == 3, res.stdout + res.stderr
    reasons = json.loads((tmp_path / "no" / "plan.json").read_text())["reasons"]
    assert any(
        ": launch_area: UAV" in r and "m outside the flight space and the launch area (x in" in r for r in reasons
    )
    assert not list((tmp_path / "no").glob("*.waypoints"))
    path.write_text(small(tmp_path).read_text() + roomy.replace("x_max_m = 0.0", "x_max_m = -9000.0"))
    line = one_line_error(cmpio("plan", path, "--out", tmp_path / "bad"))
    assert "launch_area.x_min_m: -9000 must be below launch_area.x_max_m = -9000" in line
