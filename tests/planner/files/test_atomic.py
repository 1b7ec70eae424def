"""Atomic outputs: a failed write leaves the old file whole and no temporary behind."""

import os

import pytest

from planner.files import atomic


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "plan.json"
    atomic.write_json_atomic(target, {"old": True})

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError):
        atomic.write_json_atomic(target, {"new": True})
    assert target.read_text() == '{\n  "old": true\n}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_many_is_all_or_nothing_when_staging_fails(tmp_path):
    good = tmp_path / "a.waypoints"
    with pytest.raises(OSError):
        atomic.write_many_atomic([(good, b"x"), (tmp_path / "missing" / "b.waypoints", b"y")])
    assert list(tmp_path.iterdir()) == []


def test_files_get_the_ordinary_mode(tmp_path):
    p = atomic.write_text_atomic(tmp_path / "x.txt", "hi\n")
    mask = os.umask(0)
    os.umask(mask)
    assert os.stat(p).st_mode & 0o777 == 0o666 & ~mask
