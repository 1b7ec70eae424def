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


def test_many_puts_every_file_on_the_disk_before_the_first_rename(tmp_path, monkeypatch):
    """The syncs run together (threads) but all of them end before any file is renamed into place."""
    events = []
    fsync, replace = os.fsync, os.replace

    def synced(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        fsync(fd)

    def renamed(src, dst):
        events.append(("replace", str(src)))
        replace(src, dst)

    monkeypatch.setattr(atomic.os, "fsync", synced)
    monkeypatch.setattr(atomic.os, "replace", renamed)
    files = [(tmp_path / f"U{k}.waypoints", f"mission {k}\n".encode()) for k in range(20)]
    assert atomic.write_many_atomic(files) == [p for p, _ in files]
    kinds = [kind for kind, _ in events]
    assert kinds == ["fsync"] * 20 + ["replace"] * 20
    assert sorted(name for _, name in events[:20]) == sorted(name for _, name in events[20:])
    assert [p.read_bytes() for p, _ in files] == [data for _, data in files]


def test_many_names_the_file_whose_sync_fails_and_leaves_nothing(tmp_path, monkeypatch):
    fsync = os.fsync

    def failing(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(".tmp") and ".b.waypoints." in os.readlink(
            f"/proc/self/fd/{fd}"
        ):
            raise OSError(5, "Input/output error")
        fsync(fd)

    monkeypatch.setattr(atomic.os, "fsync", failing)
    (tmp_path / "b.waypoints").write_bytes(b"old")
    with pytest.raises(OSError) as err:
        atomic.write_many_atomic([(tmp_path / "a.waypoints", b"x"), (tmp_path / "b.waypoints", b"y")])
    assert err.value.filename == str(tmp_path / "b.waypoints")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.waypoints"]
    assert (tmp_path / "b.waypoints").read_bytes() == b"old"
