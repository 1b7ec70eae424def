"""The kernels are used where they pay for their loading, and the plan is the same either way."""

from __future__ import annotations

import pytest

from planner import compiled
from planner.files.atomic import json_bytes
from planner.plan import plan_scenario, uses_kernels
from planner.world.scenario import load_scenario
from tests.planner.test_plan_bytes import ROOT


@pytest.fixture
def enabled(monkeypatch):
    monkeypatch.setattr(compiled, "ENABLED", True)


def test_small_default_plans_stay_in_numpy_flock_algorithms_and_large_plans_compile(enabled):
    s = load_scenario(ROOT / "scenarios" / "plateau_3uav.toml")
    assert not uses_kernels(s, "route+cma")
    assert uses_kernels(s, "cm-pio") and uses_kernels(s, "route+cm-pio")
    assert not compiled.pays(6, 1040) and compiled.pays(12, 1040)


def test_choose_sets_the_default_inside_its_block_only(enabled):
    with compiled.choose(False):
        assert not compiled.wanted(None) and compiled.wanted(True)
        with compiled.choose(True):
            assert compiled.wanted(None)
        assert not compiled.wanted(None)
    assert compiled.wanted(None)


def test_without_numba_nothing_is_chosen(monkeypatch):
    monkeypatch.setattr(compiled, "ENABLED", False)
    assert not compiled.pays(100, 10**6)
    with compiled.choose(True):
        assert not compiled.wanted(None)


@pytest.mark.skipif(not compiled.ENABLED, reason="numba is not installed or CMPIO_KERNELS=0")
def test_the_default_plan_is_the_same_with_and_without_kernels(monkeypatch):
    s = load_scenario(ROOT / "scenarios" / "crossing_6uav.toml")
    plans = []
    for use in (True, False):
        monkeypatch.setattr(compiled, "pays", lambda n, e, use=use: use)
        plans.append(json_bytes(plan_scenario(s, "route+cma", 2).to_dict()))
    assert plans[0] == plans[1]
