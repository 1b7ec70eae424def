"""The flight engines behind one interface (flightsim/engine.py): the checks are made once, above the
engines; the Monte Carlo asks the engine; no module mixes an engine with reporting or the Monte Carlo."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from flightsim.checks import FlightResult
from flightsim.engine import ENGINES, Flown, check, engine_named
from flightsim.errors import FlightError

ROOT = Path(__file__).resolve().parents[2]
ENGINE_MODULES = ("flightsim.jsbsim_engine", "flightsim.ardupilot.engine")
# What sits above an engine: reporting (the outputs, replay, figures, maps) and the Monte Carlo.
ABOVE = (
    "flightsim.fly",
    "flightsim.monte_carlo_flights",
    "flightsim.monte_carlo_figure",
    "flightsim.replay",
    "flightsim.figures",
    "flightsim.map_export",
    "flightsim.sitl_report",
)


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_every_engine_has_the_interface():
    for name in ENGINES:
        engine = engine_named(name)
        assert engine.name == name
        for method in ("monte_carlo_refusal", "load", "fly"):
            assert callable(getattr(engine, method))
    assert engine_named("jsbsim").monte_carlo_refusal() is None
    assert "--engine jsbsim" in engine_named("ardupilot").monte_carlo_refusal()


def test_no_module_mixes_an_engine_with_reporting_or_the_monte_carlo():
    """The engines import none of what sits above them, and what sits above imports no engine but
    through flightsim/engine.py (engine_named)."""
    for mod in ENGINE_MODULES:
        path = ROOT / (mod.replace(".", "/") + ".py")
        assert not _imports(path) & set(ABOVE), f"{mod} imports {sorted(_imports(path) & set(ABOVE))}"
    for mod in ABOVE:
        path = ROOT / (mod.replace(".", "/") + ".py")
        assert not _imports(path) & set(ENGINE_MODULES), f"{mod} imports an engine itself"


def test_the_checks_take_the_engines_own_failures_in():
    class Plan:
        scenario = None
        planned_arrival_s = None
        planned_by_uav = None

    import flightsim.engine as engine

    ok = FlightResult((), (), 0.1, 0.0, 0.0, "schedule", (), ())
    real = engine.check_flight
    try:
        engine.check_flight = lambda *args: ok
        assert check(Plan(), Flown([])) is ok
        late = check(Plan(), Flown([], None, (("other", "UAV2: late release"),)))
    finally:
        engine.check_flight = real
    assert not late.passed and late.failures == ("UAV2: late release",) and late.failure_causes == ("other",)


def test_a_sitl_monte_carlo_is_refused_through_the_interface_before_anything_is_read(tmp_path):
    from flightsim.fly import fly_plan_dir

    with pytest.raises(FlightError, match=r"^--runs 3: the ArduPlane SITL engine flies the nominal case only"):
        fly_plan_dir(tmp_path / "nowhere", runs=3, progress=False, engine=engine_named("ardupilot"))


def test_an_unknown_engine_is_named():
    with pytest.raises(ValueError, match="allowed jsbsim, ardupilot"):
        engine_named("xplane")


def _sitl_work_folder(tmp_path):
    """A plan folder and, beside DIR/ardupilot/, a SITL engine's new folder as its worker leaves it:
    traces of a JSBSim flight stand in for the telemetry's (no SITL needed)."""
    import json
    import pickle

    import numpy as np

    from flightsim.ardupilot.worker import TRACES_NAME
    from flightsim.engine import EngineOptions
    from planner.files.folder import PlanFolder
    from tests.flightsim.helpers import flat_toml, write_plan

    d = write_plan(tmp_path, "flat2", flat_toml(2))
    jsbsim = engine_named("jsbsim")
    plan = jsbsim.load(PlanFolder(d, FlightError), EngineOptions())
    flown = jsbsim.fly(plan, 0, np.random.SeedSequence(0), 1.0)
    assert len(flown.traces) == 2 and all(tr.t_s.size > 100 for tr in flown.traces)
    work = d / ".ardupilot-new-test"
    work.mkdir()
    (work / TRACES_NAME).write_bytes(pickle.dumps(flown.traces))
    stale = {"uavs": [], "pairs": [], "failures": ["from the worker"], "passed": False, "t0_utc_s": 1.0e9}
    (work / "execution.json").write_text(json.dumps({**stale, "vehicles": {}, "waypoint_times": {}}))
    (work / "UAV1.tlog").write_bytes(b"a tlog")
    return d, work, check(plan, flown)


def _engine_flight(d, work):
    from flightsim.ardupilot.engine import SitlPlan, _flown
    from flightsim.engine import EngineOptions
    from flightsim.groundstation.fleet_plan import load_fleet_plan
    from planner.files.folder import PlanFolder

    fleet = load_fleet_plan(d)
    return SitlPlan(fleet, EngineOptions()), _flown(fleet, PlanFolder(work, FlightError))


def test_the_sitl_engine_hands_over_what_it_flew_and_writes_no_report(tmp_path):
    """The SITL worker hands its traces over (ardupilot/worker.py TRACES_NAME); the engine returns them
    with its findings and its new folder, and writes no flight.json and no DIR/ardupilot/ itself."""
    from flightsim.ardupilot.worker import TRACES_NAME

    d, work, expected = _sitl_work_folder(tmp_path)
    plan, flown = _engine_flight(d, work)
    assert flown.folder == work and len(flown.traces) == 2
    assert check(plan, flown) == expected
    sitl = flown.extra["sitl"]
    assert sitl.t0_s == 1.0e9 and set(sitl.findings) >= {"sitl_earth_shift_s", "wind_served", "sitl_speedup"}
    assert not (work / TRACES_NAME).exists()  # not kept in DIR/ardupilot/
    assert not (work / "flight.json").exists() and not (d / "ardupilot").exists()


def test_the_sitl_flight_is_checked_and_written_above_the_engine_from_the_flown_traces(tmp_path):
    """flightsim/sitl_report.py checks the traces with engine.check, writes the verdict into flight.json
    (not the worker's own) and puts the new folder in place as DIR/ardupilot/, the last one gone."""
    import json

    from flightsim.sitl_report import write_sitl_flight

    d, work, expected = _sitl_work_folder(tmp_path)
    (d / "ardupilot").mkdir()
    (d / "ardupilot" / "flight.json").write_text('{"the": "last SITL flight"}')
    (d / "ardupilot" / "old.tlog").write_bytes(b"old")
    plan, flown = _engine_flight(d, work)
    report = write_sitl_flight(d, "ardupilot", plan, flown, False)
    assert report.result == expected
    written = json.loads((d / "ardupilot" / "flight.json").read_text())
    assert written["passed"] == expected.passed and written["failures"] == list(expected.failures)
    assert [u["name"] for u in written["uavs"]] == [u.name for u in expected.uavs]
    assert written["engine"] == "ardupilot" and written["schedule_keeping"] is False
    assert [p.name for p in report.written] == ["flight.json", "UAV1.tlog", "execution.json"]
    assert all(p.parent == (d / "ardupilot").resolve() for p in report.written)
    assert not (d / "ardupilot" / "old.tlog").exists()  # the folder replaced as a whole
    assert not list(d.glob(".ardupilot*"))


def test_a_failed_sitl_report_leaves_the_last_sitl_flight_and_the_plan_folder_as_they_were(tmp_path, monkeypatch):
    """A failure after the flight (here: the checks) removes the engine's new folder; DIR/ardupilot/ and
    the JSBSim flight's files in DIR are untouched."""
    import flightsim.sitl_report as sitl_report

    d, work, _ = _sitl_work_folder(tmp_path)
    (d / "ardupilot").mkdir()
    (d / "ardupilot" / "flight.json").write_text('{"the": "last SITL flight"}')
    (d / "flight.json").write_text('{"the": "JSBSim flight"}')
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    plan, flown = _engine_flight(d, work)

    def broken(*args):
        raise FlightError("checks: a disk that is full")

    monkeypatch.setattr(sitl_report, "check", broken)
    with pytest.raises(FlightError, match="a disk that is full"):
        sitl_report.write_sitl_flight(d, "ardupilot", plan, flown, False)
    assert (d / "ardupilot" / "flight.json").read_text() == '{"the": "last SITL flight"}'
    assert {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()} == before
    assert not list(d.glob(".ardupilot-new-*"))
