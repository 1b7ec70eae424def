"""Small scenarios built in code, for planner tests."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from planner.world.scenario import Scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "plateau_3uav_paper.toml"


def flat_dict(**algorithm) -> dict:
    """A flat 10 x 10 km world with no peaks and no wind zones, two UAVs."""
    return {
        "name": "flat",
        "origin": {"lat_deg": 34.0, "lon_deg": 92.0, "base_altitude_msl_m": 4000.0},
        "space": {"x_max_m": 10000.0, "y_max_m": 10000.0, "z_max_m": 3000.0},
        "terrain": {"a": 0.0, "b": 0.0, "c": 0.0, "d": 0.0, "e": 0.0, "f": 0.0, "g": 0.0, "datum_scale_m": 0.0},
        "profiles": {
            "p": {
                "max_length_m": 30000.0,
                "min_leg_m": 200.0,
                "max_turn_deg": 60.0,
                "max_climb_deg": 10.0,
                "max_dive_deg": 10.0,
                "ceiling_m": 1000.0,
                "cruise_mps": 50.0,
                "min_mps": 40.0,
                "max_mps": 60.0,
            }
        },
        "uavs": [
            {"name": "A", "profile": "p", "start_m": [0.0, 1000.0, 300.0], "target_m": [9000.0, 1000.0, 300.0]},
            {"name": "B", "profile": "p", "start_m": [0.0, 5000.0, 300.0], "target_m": [9000.0, 5000.0, 300.0]},
        ],
        "algorithm": {"population": 20, "map_compass_iterations": 20, "landmark_iterations": 10, **algorithm},
    }


@pytest.fixture
def flat() -> Scenario:
    return scenario_from_dict(flat_dict(), "flat.toml")


@pytest.fixture
def paper_dict() -> dict:
    return tomllib.loads(PAPER.read_text())


@pytest.fixture
def paper(paper_dict) -> Scenario:
    return scenario_from_dict(copy.deepcopy(paper_dict), PAPER)


def small_budget(raw: dict, population: int = 20, mc: int = 20, lm: int = 10) -> dict:
    raw = copy.deepcopy(raw)
    raw.setdefault("algorithm", {}).update(
        {"population": population, "map_compass_iterations": mc, "landmark_iterations": lm}
    )
    return raw
