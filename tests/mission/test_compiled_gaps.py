"""The compiled pair distances (mission/compiled_gaps.py) against HoldGaps.measure's numpy version: the
same bits for every pair of options, with and without pruning, levels (a finite or no step) and a swing;
and when measure uses them."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from mission.hold_gaps import HoldGaps
from planner import compiled
from tests.mission.test_hold_gaps import KEYS, NEED_M, _world

pytestmark = pytest.mark.skipif(not compiled.ENABLED, reason="numba is not installed or CMPIO_KERNELS=0")


@pytest.mark.parametrize("prune", [False, True])
@pytest.mark.parametrize("step_m", [150.0, math.inf])
@pytest.mark.parametrize("swing_m", [700.0, 0.0])
def test_every_pair_has_the_numpy_bits(prune: bool, step_m: float, swing_m: float) -> None:
    w = _world(11, n=8)
    gaps = HoldGaps(w.requests, w.options, w.tracks, w.ends, w.reach, KEYS, NEED_M, step_m, swing_m, prune)
    n = len(w.requests)
    rows = [(i, j, a, b) for i in range(n) for j in range(n) if i != j for a in range(4) for b in range(4)]
    i, j, a, b = (np.array(v) for v in zip(*rows, strict=True))
    numpy_m = gaps.measure(i, j, a, b, use_compiled=False)
    compiled_m = gaps.measure(i, j, a, b, use_compiled=True)
    assert np.array_equal(numpy_m.view(np.int64), compiled_m.view(np.int64))  # bits: -0.0 is not 0.0
    # a real comparison: finite, varied distances (a pair and its reverse are equal), some under need
    assert np.isfinite(numpy_m).all()
    assert len(np.unique(numpy_m)) > len(rows) // 4
    assert (numpy_m < NEED_M).any() and (numpy_m >= NEED_M).any()


def test_measure_compiles_only_where_the_planner_kernels_are_loaded(monkeypatch) -> None:
    monkeypatch.setattr(compiled, "ENABLED", True)
    monkeypatch.setattr(compiled, "ALWAYS", False)
    monkeypatch.delitem(sys.modules, "planner.kernels", raising=False)
    assert not compiled.loaded()
    monkeypatch.setitem(sys.modules, "planner.kernels", object())
    assert compiled.loaded()
    monkeypatch.setattr(compiled, "ENABLED", False)  # CMPIO_KERNELS=0 or no numba
    assert not compiled.loaded()
