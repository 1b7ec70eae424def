"""The Rerun replay, read back with Rerun's own reader (and checked by `rerun rrd verify`)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from flightsim.errors import FlightError
from flightsim.replay import write_replay
from planner.world.scenario import load_scenario
from tests.flightsim.replay_fixtures import (  # noqa: F401 (the *_fixture names register pytest fixtures)
    COLUMNS,
    make_plan_folder,
    plan_folder_fixture,
    plan_only_folder_fixture,
)

NAMES = ("UAV1", "UAV2", "UAV3")


@pytest.fixture(scope="module")
def replay(plan_folder: Path) -> Path:
    return write_replay(plan_folder)


@pytest.fixture(scope="module")
def store(replay: Path):
    return RrdReader(replay).store()


def rows(store, entity: str, component: str, *, static: bool) -> tuple[list, np.ndarray | None]:
    """All rows of one component of one entity (static or time-indexed), and their sim_time in s."""
    values, times = [], []
    for chunk in store.stream().filter(content=entity, is_static=static).to_chunks():
        if chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        if component not in rb.schema.names:
            continue
        values += rb.column(component).to_pylist()
        if not static:
            times.append(rb.column("sim_time").cast(pa.int64()).to_numpy() / 1e9)
    return values, (np.concatenate(times) if times else None)


def trajectory(folder: Path, name: str) -> dict[str, np.ndarray]:
    table = np.loadtxt(folder / f"{name}.trajectory.csv", delimiter=",", skiprows=1)
    return {c: table[:, k] for k, c in enumerate(COLUMNS)}


def texts(store) -> list[tuple[float, str, str]]:
    text, t = rows(store, "/events", "TextLog:text", static=False)
    level, _ = rows(store, "/events", "TextLog:level", static=False)
    return [(float(ti), lv[0], tx[0]) for ti, lv, tx in zip(t, level, text, strict=True)]


def test_written_atomically_with_one_recording_and_a_blueprint(replay: Path) -> None:
    assert replay == replay.parent / "replay.rrd"
    assert not list(replay.parent.glob(".replay.rrd.*"))  # no temporary file left behind
    reader = RrdReader(replay)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1


def test_static_scene(store, plan_folder: Path) -> None:
    scenario = load_scenario(plan_folder / "scenario.toml")
    sp = scenario.space
    (vertices,), _ = rows(store, "/world/terrain", "Mesh3D:vertex_positions", static=True)
    (triangles,), _ = rows(store, "/world/terrain", "Mesh3D:triangle_indices", static=True)
    nx, ny = round(sp.x_max_m / 100) + 1, round(sp.y_max_m / 100) + 1
    assert len(vertices) == nx * ny
    assert len(triangles) == 2 * (nx - 1) * (ny - 1)
    v = np.asarray(vertices)
    assert v[:, 2].max() > 1000.0  # the 1.5 km peak is in the mesh

    (centers,), _ = rows(store, "/world/wind_zones", "Ellipsoids3D:centers", static=True)
    (half_sizes,), _ = rows(store, "/world/wind_zones", "Ellipsoids3D:half_sizes", static=True)
    (colors,), _ = rows(store, "/world/wind_zones", "Ellipsoids3D:colors", static=True)
    np.testing.assert_allclose(centers, [w.centre_m for w in scenario.wind_zones])
    np.testing.assert_allclose(half_sizes, [[w.radius_m] * 3 for w in scenario.wind_zones])
    assert all(0 < (c & 0xFF) < 255 for c in colors)  # translucent (RGBA, alpha in the low byte)

    plan = json.loads((plan_folder / "plan.json").read_text())
    for u in plan["uavs"]:
        (strips,), _ = rows(store, f"/world/plan/{u['name']}", "LineStrips3D:strips", static=True)
        assert len(strips) == 1
        np.testing.assert_allclose(strips[0], u["waypoints_m"], atol=1e-3)


@pytest.mark.parametrize("name", NAMES)
def test_trajectory_on_sim_time_equals_the_csv(store, plan_folder: Path, name: str) -> None:
    traj = trajectory(plan_folder, name)
    want = np.column_stack([traj["x_m"], traj["y_m"], traj["z_m"]]).astype(np.float32)
    points, t = rows(store, f"/world/trails/{name}", "Points3D:positions", static=False)
    np.testing.assert_allclose(t, traj["t_s"], atol=1e-9)
    np.testing.assert_array_equal(np.asarray([p[0] for p in points], dtype=np.float32), want)
    # The moving marker's transform follows the same positions.
    translation, t_marker = rows(store, f"/world/uavs/{name}", "Transform3D:translation", static=False)
    np.testing.assert_allclose(t_marker, traj["t_s"], atol=1e-9)
    np.testing.assert_array_equal(np.asarray([p[0] for p in translation], dtype=np.float32), want)
    (labels,), _ = rows(store, f"/world/uavs/{name}/marker", "Points3D:labels", static=True)
    assert labels == [name]
    for key, col in (
        ("airspeed", "airspeed_mps"),
        ("altitude", "alt_msl_m"),
        ("height_above_terrain", "height_above_terrain_m"),
    ):
        values, _ = rows(store, f"/plots/{key}/{name}", "Scalars:scalars", static=False)
        np.testing.assert_allclose(np.ravel(values), traj[col])


def test_separation_series_and_thresholds(store, plan_folder: Path) -> None:
    scenario = load_scenario(plan_folder / "scenario.toml")
    trajs = {n: trajectory(plan_folder, n) for n in NAMES}
    for i, a in enumerate(NAMES):
        for b in NAMES[i + 1 :]:
            pa_, pb_ = (np.column_stack([trajs[n][k] for k in ("x_m", "y_m", "z_m")]) for n in (a, b))
            values, t = rows(store, f"/plots/separation/{a}-{b}", "Scalars:scalars", static=False)
            np.testing.assert_allclose(t, trajs[a]["t_s"], atol=1e-9)  # same 10 Hz clock in the fixture
            np.testing.assert_allclose(np.ravel(values), np.linalg.norm(pa_ - pb_, axis=1), rtol=1e-9)
    c = scenario.cooperation
    for symbol, value in (("D", c.early_separation_m), ("d", c.late_separation_m)):
        values, t = rows(store, f"/plots/separation/{symbol}_threshold", "Scalars:scalars", static=False)
        assert np.ravel(values).tolist() == [value, value]
        (names,), _ = rows(store, f"/plots/separation/{symbol}_threshold", "SeriesLines:names", static=True)
        assert names[0].startswith(f"{symbol} = {value:g} m")
    # D holds over the early phase, d from early_phase_fraction * arrival time to the end.
    _, t_early = rows(store, "/plots/separation/D_threshold", "Scalars:scalars", static=False)
    _, t_late = rows(store, "/plots/separation/d_threshold", "Scalars:scalars", static=False)
    assert t_early[1] == pytest.approx(c.early_phase_fraction * 600.0) == t_late[0]


def test_events(store) -> None:
    events = texts(store)
    for name in NAMES:
        reached = [e for e in events if e[2].startswith(f"{name} reached mission item")]
        assert len(reached) == 9  # 11 waypoints: seq 1 -> 10, nine changes
        assert any(e[2].startswith(f"{name} arrived at its target") for e in events)
    assert [e[0] for e in events] == sorted(e[0] for e in events)
    assert any(level == "INFO" and text.startswith("flight checks passed") for _, level, text in events)


def test_separation_below_threshold_is_an_event(tmp_path: Path) -> None:
    folder = make_plan_folder(tmp_path, duration_s=120.0, convergence=False, early_separation_m=5000.0)
    events = texts(RrdReader(write_replay(folder)).store())
    warns = [text for _, level, text in events if level == "WARN"]
    assert any(t.startswith("UAV1-UAV2 separation below D = 5000 m") for t in warns), warns


def test_flight_report_sets_the_phase_switch_and_failures(tmp_path: Path, plan_folder: Path) -> None:
    folder = tmp_path / "failed"
    shutil.copytree(plan_folder, folder)
    report = json.loads((folder / "flight.json").read_text())
    report.update(passed=False, phase_switch_s=100.0, failures=["UAV2 stalled at t = 300.0 s"])
    report["uavs"][1].update(reached_target=False, arrival_time_s=None, failure="stall")
    (folder / "flight.json").write_text(json.dumps(report))
    store = RrdReader(write_replay(folder)).store()
    _, t_late = rows(store, "/plots/separation/d_threshold", "Scalars:scalars", static=False)
    assert t_late[0] == 100.0
    errors = [text for _, level, text in texts(store) if level == "ERROR"]
    assert "UAV2 did not reach its target: stall" in errors
    assert "flight check failed: UAV2 stalled at t = 300.0 s" in errors
    assert "flight checks FAILED, arrival spread 0.00 s" in errors


def test_plan_only_folder(plan_only_folder: Path) -> None:
    store = RrdReader(write_replay(plan_only_folder)).store()
    paths = set(store.schema().entity_paths())
    assert {"/world/terrain", "/world/wind_zones", "/world/plan/UAV1"} <= paths
    assert not any(p.startswith(("/world/trails", "/plots")) for p in paths)


@pytest.mark.skipif(shutil.which("rerun") is None, reason="the rerun executable is not on PATH")
def test_rerun_rrd_verify_accepts_the_file(replay: Path) -> None:
    out = subprocess.run(["rerun", "rrd", "verify", str(replay)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr


def test_missing_plan_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(FlightError, match=r"plan\.json: no such file") as err:
        write_replay(tmp_path)
    assert "\n" not in str(err.value)
    with pytest.raises(FlightError, match="no such folder"):
        write_replay(tmp_path / "absent")


def test_unreadable_files_are_one_line_errors(tmp_path: Path, plan_only_folder: Path) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(plan_only_folder, folder)
    (folder / "replay.rrd").unlink(missing_ok=True)
    (folder / "plan.json").write_text("{not json")
    with pytest.raises(FlightError, match=r"plan\.json: line 1 column 2: not valid JSON"):
        write_replay(folder)
    shutil.copy(plan_only_folder / "plan.json", folder / "plan.json")
    (folder / "UAV2.trajectory.csv").write_text("t_s,x_m\n0,1\n")
    with pytest.raises(FlightError, match=r"UAV2\.trajectory\.csv: header must be exactly t_s,x_m,y_m"):
        write_replay(folder)
    assert not (folder / "replay.rrd").exists()


def test_rerun_switched_off_is_an_error_not_an_empty_file(plan_only_folder: Path, monkeypatch) -> None:
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(FlightError, match="RERUN=off"):
        write_replay(plan_only_folder)


def test_unwritable_folder_is_a_one_line_error(plan_only_folder: Path, monkeypatch) -> None:
    # Running as root defeats chmod, and a full disk cannot be made here: the writer's OSError is injected.
    import errno

    import planner.files.folder as folder_mod  # the replay is written by the folder's one writer

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(folder_mod, "write_bytes_atomic", full)
    with pytest.raises(FlightError, match=r"replay\.rrd: cannot write \(No space left on device\)$") as err:
        write_replay(plan_only_folder)
    assert "\n" not in str(err.value)
    assert not list(plan_only_folder.glob(".replay.rrd.*"))


def test_an_encoding_that_never_finishes_is_a_one_line_error_not_a_hang(plan_only_folder: Path, monkeypatch) -> None:
    # Rerun's file sink once hung for good in flush() on a full disk; the stream is read with a timeout.
    out = plan_only_folder / "replay.rrd"
    before = out.read_bytes() if out.exists() else None
    monkeypatch.setattr(rr.BinaryStream, "read", lambda self, **kw: None)
    with pytest.raises(FlightError, match=r"replay\.rrd: Rerun did not finish encoding the replay within"):
        write_replay(plan_only_folder)
    assert (out.read_bytes() if out.exists() else None) == before  # an earlier replay.rrd is kept as it was


def test_an_absurd_but_finite_coordinate_in_the_plan_is_refused(tmp_path: Path, plan_only_folder: Path) -> None:
    import json

    folder = tmp_path / "absurd"
    shutil.copytree(plan_only_folder, folder)
    plan = json.loads((folder / "plan.json").read_text())
    plan["uavs"][0]["waypoints_m"][1][0] = -1e308
    (folder / "plan.json").write_text(json.dumps(plan))
    with pytest.raises(FlightError, match=r"uavs\[0\]\.waypoints_m\[1\]: a coordinate of 1e\+308 m; allowed within"):
        write_replay(folder)


def test_an_infeasible_plan_says_so_in_the_replay(tmp_path: Path, plan_only_folder: Path) -> None:
    """Issue 15: a replay of an infeasible plan looked like any other."""
    folder = tmp_path / "infeasible"
    shutil.copytree(plan_only_folder, folder)
    plan = json.loads((folder / "plan.json").read_text())
    plan.update(feasible=False, reasons=["UAV2: its target is unreachable under the ceiling"])
    (folder / "plan.json").write_text(json.dumps(plan))
    store = RrdReader(write_replay(folder)).store()
    text, _ = rows(store, "/events/plan", "TextLog:text", static=True)
    level, _ = rows(store, "/events/plan", "TextLog:level", static=True)
    assert text == [["INFEASIBLE PLAN, not for flight: UAV2: its target is unreachable under the ceiling"]]
    assert level == [["ERROR"]]
    feasible = RrdReader(write_replay(plan_only_folder)).store()
    assert rows(feasible, "/events/plan", "TextLog:text", static=True)[0] == []


def test_map_view_holds_routes_tracks_and_zones_in_latitude_longitude(store, plan_folder: Path) -> None:
    from planner.world.geodesy import local_to_geodetic

    scenario = load_scenario(plan_folder / "scenario.toml")
    plan = json.loads((plan_folder / "plan.json").read_text())
    for u in plan["uavs"]:
        (strings,), _ = rows(store, f"/map/planned_route/{u['name']}", "GeoLineStrings:line_strings", static=True)
        want = local_to_geodetic(scenario.origin, np.asarray(u["waypoints_m"]))[:, :2]
        np.testing.assert_allclose(strings[0], want, atol=1e-9)
        traj = trajectory(plan_folder, u["name"])
        points, t = rows(store, f"/map/uavs/{u['name']}", "GeoPoints:positions", static=False)
        np.testing.assert_allclose(t, traj["t_s"], atol=1e-9)
        xyz = np.column_stack([traj["x_m"], traj["y_m"], traj["z_m"]])
        np.testing.assert_allclose([p[0] for p in points], local_to_geodetic(scenario.origin, xyz)[:, :2], atol=1e-9)
    (zone,), _ = rows(store, "/map/wind_zone/wind_zone_0", "GeoLineStrings:line_strings", static=True)
    assert len(zone[0]) > 40  # a traced circle
    # the default layout holds a map view beside the 3D view
    reader = RrdReader(plan_folder / "replay.rrd")
    bp = reader.store(store=reader.blueprints()[0])
    classes = []
    for chunk in bp.stream().to_chunks():
        rb = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" in rb.schema.names:
            classes += [c[0] for c in rb.column("ViewBlueprint:class_identifier").to_pylist()]
    assert classes.count("Map") == 1 and classes.count("3D") == 1


def test_another_flight_of_the_plan_is_replayed_into_its_own_folder(tmp_path) -> None:
    """`cmpio replay DIR --flight ardupilot` (a SITL flight) or `--flight executions/<time>` (cmpio
    execute, whose report is execution.json): read from that folder, written into it; the plan
    folder's own flight and replay are left alone."""
    from tests.cli.in_process import run_cmpio
    from tests.flightsim.replay_fixtures import make_plan_folder

    d = make_plan_folder(tmp_path / "run")
    for sub, report in (("ardupilot", "flight.json"), ("executions/20270101T000000Z", "execution.json")):
        flown = d / sub
        flown.mkdir(parents=True)
        for f in d.glob("*.trajectory.csv"):
            shutil.copy(f, flown / f.name)
        shutil.copy(d / "flight.json", flown / report)
        status, out = run_cmpio(["replay", str(d), "--flight", sub], 300)
        assert status == 0, out
        assert (flown / "replay.rrd").stat().st_size > 10_000 and (flown / "figures" / "map.png").is_file()
        assert (flown / "map.geojson").is_file()
    assert not (d / "replay.rrd").exists()  # the plan folder's own replay was not made
    status, out = run_cmpio(["replay", str(d), "--flight", "../elsewhere"], 60)
    assert status == 2 and "must be a folder inside" in out
    status, out = run_cmpio(["replay", str(d), "--flight", "nothing"], 60)
    assert status == 2 and "no such flight folder" in out
