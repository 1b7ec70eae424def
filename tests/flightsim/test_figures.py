"""PNG figures of a plan folder: which files appear for which inputs, and that they are real pictures."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from flightsim.errors import FlightError
from flightsim.figures import write_figures
from tests.flightsim.replay_fixtures import (  # noqa: F401 (the *_fixture names register pytest fixtures)
    plan_folder_fixture,
    plan_only_folder_fixture,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ALL = {
    "map.png",
    "view3d.png",
    "convergence.png",
    "cooperative_fitness.png",
    "coordination.png",
    "separation.png",
    "flight_profile.png",
}


def png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_MAGIC, f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def figures(plan_folder: Path) -> list[Path]:
    return write_figures(plan_folder)


def test_every_figure_for_a_complete_folder(figures: list[Path], plan_folder: Path) -> None:
    assert {p.name for p in figures} == ALL
    assert all(p.parent == plan_folder / "figures" for p in figures)
    assert not list((plan_folder / "figures").glob(".*.tmp"))  # written atomically


def test_figures_are_non_trivial_pngs(figures: list[Path]) -> None:
    for path in figures:
        width, height = png_size(path)
        assert width >= 800 and height >= 400, (path.name, width, height)
        assert path.stat().st_size > 30_000, path.name  # a blank canvas compresses to a few kB


def test_plan_only_folder_gets_the_plan_figures(plan_only_folder: Path) -> None:
    names = {p.name for p in write_figures(plan_only_folder)}
    # No trajectories: no separation or flight profile; no convergence.json: no Figure 6.
    assert names == {"map.png", "view3d.png", "cooperative_fitness.png", "coordination.png"}


def test_folder_without_plan_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(FlightError, match=r"plan\.json: no such file") as err:
        write_figures(tmp_path)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "figures").exists()


def test_24_uavs_get_24_colours():
    from flightsim.plan_folder import uav_color

    assert len({uav_color(i) for i in range(24)}) == 24  # with six colours F1 and F7 were both red


def test_log_axes_are_labelled_in_plain_numbers(plan_folder: Path):
    """Math text is off in the figures (names are never TeX), so matplotlib's log labels showed as
    `$\\mathdefault{10^{4}}$`; the separation figure's log axis now reads 100, 1000, 10000."""
    from flightsim.figures import _plain_log_ticks, separation_figure
    from flightsim.plan_folder import read_plan_folder

    fig = separation_figure(read_plan_folder(plan_folder))
    _plain_log_ticks(fig)
    ax = fig.axes[0]
    labels = [ax.yaxis.get_major_formatter()(v, 0) for v in (100.0, 1000.0, 10000.0)]
    assert labels == ["100", "1000", "10000"]


def test_many_uavs_put_the_legend_beside_the_axes(plan_folder: Path):
    from flightsim.figures import LEGEND_INSIDE_MAX, flight_profile_figure
    from flightsim.plan_folder import read_plan_folder

    folder = read_plan_folder(plan_folder)
    few = flight_profile_figure(folder)
    assert few.axes[0].get_legend() is not None and not few.legends
    many, wps = dict(folder.trajectories), dict(folder.waypoints_m)
    for k in range(LEGEND_INSIDE_MAX + 1):  # the same tracks under more names: only the count matters here
        many[f"X{k}"] = next(iter(folder.trajectories.values()))
        wps[f"X{k}"] = next(iter(folder.waypoints_m.values()))
    import dataclasses

    fig = flight_profile_figure(dataclasses.replace(folder, trajectories=many, waypoints_m=wps))
    assert fig.axes[0].get_legend() is None and len(fig.legends) == 1


def test_an_infeasible_plan_says_so_in_every_figure(tmp_path: Path, plan_only_folder: Path) -> None:
    import json
    import shutil

    from flightsim.figures import map_figure, view3d_figure
    from flightsim.plan_folder import read_plan_folder

    folder = tmp_path / "infeasible"
    shutil.copytree(plan_only_folder, folder)
    plan = json.loads((folder / "plan.json").read_text())
    plan["feasible"] = False
    (folder / "plan.json").write_text(json.dumps(plan))
    read = read_plan_folder(folder)
    for make in (map_figure, view3d_figure):
        assert "INFEASIBLE PLAN" in make(read).axes[0].get_title()
    assert "INFEASIBLE" not in map_figure(read_plan_folder(plan_only_folder)).axes[0].get_title()
