"""benchmarks/bytecode.py: the packages' bytecode is written whatever PYTHONDONTWRITEBYTECODE says."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from benchmarks import bytecode


def test_every_package_gets_its_bytecode_even_where_writing_it_is_switched_off(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    for name in bytecode.PACKAGES:
        (tmp_path / name / "sub").mkdir(parents=True)
        (tmp_path / name / "__init__.py").write_text("X = 1\n")
        (tmp_path / name / "sub" / "mod.py").write_text("Y = 2\n")
    line = bytecode.cache_bytecode(tmp_path)
    assert line.startswith("bytecode: cached") and "PYTHONDONTWRITEBYTECODE" in line
    for name in bytecode.PACKAGES:
        for source in (tmp_path / name / "__init__.py", tmp_path / name / "sub" / "mod.py"):
            assert Path(importlib.util.cache_from_source(str(source))).is_file(), source
    (tmp_path / "cmpio" / "broken.py").write_text("def (:\n")
    assert bytecode.cache_bytecode(tmp_path).startswith("bytecode: NOT all cached")
