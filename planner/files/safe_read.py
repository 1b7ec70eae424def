"""Reading input files that may be hostile or broken: one place for the rules every reader follows.

- Only regular files are read. The file is opened without blocking and checked with fstat before a
  byte is read, so a FIFO, a device (`/dev/zero`) or a socket in place of a file is refused at once
  instead of hanging or filling memory.
- A size limit per kind of file (`MAX_BYTES`): cmpio's own files are kilobytes to a few megabytes.
- JSON: NaN and Infinity are refused (JSON has neither), as are numbers a float cannot hold
  (`1e400`, an integer of 400 digits) and integers longer than `MAX_INT_DIGITS`; nesting deeper than
  `MAX_DEPTH` is refused (Python's parser would raise RecursionError near 1000).
- TOML: the same depth limit, and the parser's RecursionError becomes the one-line error.

Every function takes the caller's error class (ScenarioError, MissionError, FlightError) so that each
package keeps raising its own one-line errors, each naming the file.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

MAX_BYTES = {
    "scenario": 1 << 20,  # 1 MiB: the bundled scenarios are 3-12 kB
    "json": 64 << 20,  # plan.json, schedules, flight.json, .plan: kB to a few MB
    "mission": 16 << 20,  # .waypoints
    "trajectory": 512 << 20,  # 10 Hz CSV: about 200 B a row, a 6-UAV hour is ~7 MB a UAV
    "parameters": 1 << 20,  # .parm
    "journal": 256 << 20,  # the Monte Carlo journal: a run's line with its tracks is 20-60 kB
    "raster": 1 << 30,  # a DEM (terrain.dem): an SRTM 1" tile is 25 MB, a county's 1 m survey a few hundred
}
MAX_DEPTH = 64  # nesting of arrays and tables; the files cmpio writes nest 5 deep at most
MAX_INT_DIGITS = 30  # the largest integer cmpio writes is a seed (< 2**64, 20 digits)


def read_regular_bytes(path: str | Path, what: str, kind: str, error: type[Exception]) -> bytes:
    """The bytes of a regular file of at most MAX_BYTES[kind]; `error` naming the file otherwise."""
    path = Path(path)
    limit = MAX_BYTES[kind]
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a {what} file") from None
    except OSError as err:
        raise error(f"{path}: cannot read ({err.strerror})") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise error(f"{path}: is a folder, not a {what} file")
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path}: is not a regular file (a device, FIFO or socket); give a {what} file")
        if st.st_size > limit:
            raise error(f"{path}: {st.st_size} bytes is too large for a {what} file; allowed up to {limit} bytes")
        chunks, total = [], 0
        while chunk := os.read(fd, 1 << 20):
            total += len(chunk)
            if total > limit:  # it grew while being read
                raise error(f"{path}: too large for a {what} file; allowed up to {limit} bytes")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as err:
        raise error(f"{path}: cannot read ({err.strerror})") from None
    finally:
        os.close(fd)


def is_finite_number(x: Any) -> bool:
    """A JSON number a reader can use: an int or float (not a bool), finite."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def decode_utf8(data: bytes, path: str | Path, error: type[Exception]) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None


def depth(obj: Any) -> int:
    """Nesting depth of lists and dicts (a scalar is 0), without recursion."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        item, d = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, d)
        if deepest > MAX_DEPTH:
            return deepest
        stack.extend((c, d + 1) for c in children)
    return deepest


class _Refused(ValueError):
    pass


def _int(text: str) -> int:
    digits = text.lstrip("-")
    if len(digits) > MAX_INT_DIGITS:
        raise _Refused(f"an integer of {len(digits)} digits is not allowed (at most {MAX_INT_DIGITS})")
    return int(text)


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"the number {text[:40]} does not fit a float")
    return value


def _too_deep(path: str | Path, error: type[Exception]) -> Exception:
    return error(f"{path}: nested too deeply; allowed {MAX_DEPTH} levels")


def loads_json(text: str, path: str | Path, error: type[Exception], where: str = "", hint: str = "") -> Any:
    """JSON text -> object under the module's rules; JSONDecodeError and refusals become `error`.
    `where` and `hint` complete the NaN/Infinity refusal (e.g. "in a .plan", "; use null ...")."""

    def constant(name: str) -> float:
        raise _Refused(f"{name} is not allowed{' ' + where if where else ''} (JSON has no {name}{hint})")

    try:
        obj = json.loads(text, parse_constant=constant, parse_int=_int, parse_float=_float)
    except json.JSONDecodeError as err:
        raise error(f"{path}: line {err.lineno} column {err.colno}: not valid JSON ({err.msg})") from None
    except _Refused as err:
        raise error(f"{path}: {err}") from None
    except RecursionError:
        raise _too_deep(path, error) from None
    if depth(obj) > MAX_DEPTH:
        raise _too_deep(path, error)
    return obj


def loads_toml(text: str, path: str | Path, error: type[Exception]) -> dict[str, Any]:
    try:
        obj = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: not valid TOML: {err}") from None
    except RecursionError:
        raise _too_deep(path, error) from None
    if depth(obj) > MAX_DEPTH:
        raise _too_deep(path, error)
    return obj
