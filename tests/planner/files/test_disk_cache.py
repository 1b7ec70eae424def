"""The on-disk cache returns what was computed, and recomputes whatever it cannot trust."""

from __future__ import annotations

import math

import pytest

from planner.files import disk_cache
from planner.world.scenario import load_scenario
from planner.world.terrain import _slope_bound, slope_bound
from tests.planner.test_plan_bytes import ROOT


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("CMPIO_CACHE_DIR", str(tmp_path / "c"))
    return tmp_path / "c"


def test_value_is_kept_and_read_back(folder):
    calls = []

    def compute():
        calls.append(1)
        return math.pi / 3

    assert disk_cache.cached_float("k", ("a", 1.5), compute) == math.pi / 3
    assert disk_cache.cached_float("k", ("a", 1.5), compute) == math.pi / 3
    assert len(calls) == 1
    assert disk_cache.cached_float("k", ("a", 1.25), compute) == math.pi / 3  # another key: computed
    assert len(calls) == 2
    assert oct(folder.stat().st_mode & 0o777) == "0o700"


@pytest.mark.parametrize("content", [b"", b"{", b'{"value": "nan"}', b'{"value": 3}', b'{"value": "0x1.8p+1"}x'])
def test_damaged_entries_are_recomputed(folder, content):
    disk_cache.cached_float("k", 1, lambda: 2.0)
    (entry,) = folder.iterdir()
    entry.write_bytes(content)
    assert disk_cache.cached_float("k", 1, lambda: 5.0) == 5.0


def test_a_planted_link_is_not_followed(folder, tmp_path):
    disk_cache.cached_float("k", 1, lambda: 2.0)
    (entry,) = folder.iterdir()
    other = tmp_path / "other.json"
    other.write_text('{"value": "0x1.0p+10"}')
    entry.unlink()
    entry.symlink_to(other)
    assert disk_cache.cached_float("k", 1, lambda: 2.0) == 2.0


def test_off_and_unwritable_compute_every_time(tmp_path, monkeypatch):
    monkeypatch.setenv("CMPIO_CACHE_DIR", "off")
    assert disk_cache.cache_dir() is None
    assert disk_cache.cached_float("k", 1, lambda: 7.0) == 7.0
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("CMPIO_CACHE_DIR", str(blocker / "sub"))  # cannot be created
    assert disk_cache.cached_float("k", 1, lambda: 8.0) == 8.0


def test_slope_bound_from_the_cache_is_the_computed_one_to_the_bit(folder):
    s = load_scenario(ROOT / "scenarios" / "plateau_3uav.toml")
    exact = _slope_bound(s.terrain, s.space, 25.0)
    slope_bound.cache_clear()
    first = slope_bound(s.terrain, s.space)
    slope_bound.cache_clear()
    second = slope_bound(s.terrain, s.space)  # read from disk
    assert first.hex() == second.hex() == exact.hex()
