"""QGC WPL 110 (`.waypoints`) text: writer and strict reader.

Written form (what every reader we know accepts: pymavlink, MAVProxy, MAVSDK, QGroundControl): first line
`QGC WPL 110`, then one line per item with 12 TAB-separated fields (seq, current, frame, command,
param1..param4, lat, lon, alt, autocontinue), LF line endings, no comments or blank lines, integers
without decimals in the integer columns, lat/lon with 8 decimals (about 1 mm), every other number with
6 decimals. Item 0 is home, in frame 0 (AMSL).

The reader accepts CRLF line endings (QGroundControl on Windows writes them) and a missing final
newline, and rejects anything else that some reader would refuse, with one line naming the file,
the line number and the field.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from mission.items import FRAME_GLOBAL, WPL_FIELDS, WPL_INT_FIELDS, Mission, MissionError, MissionItem

HEADER = "QGC WPL 110"
LATLON_DECIMALS = 8
OTHER_DECIMALS = 6
_INT_RE = re.compile(r"-?[0-9]+")
_FLOAT_RE = re.compile(r"[-+]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?")
_INT_RANGES = {
    "seq": (0, 65535),
    "current": (0, 1),
    "frame": (0, 255),
    "command": (0, 65535),
    "autocontinue": (0, 1),
}


def format_line(item: MissionItem) -> str:
    f = OTHER_DECIMALS
    ll = LATLON_DECIMALS
    fields = [
        str(int(item.seq)),
        str(int(item.current)),
        str(int(item.frame)),
        str(int(item.command)),
        f"{item.param1:.{f}f}",
        f"{item.param2:.{f}f}",
        f"{item.param3:.{f}f}",
        f"{item.param4:.{f}f}",
        f"{item.lat_deg:.{ll}f}",
        f"{item.lon_deg:.{ll}f}",
        f"{item.alt_m:.{f}f}",
        str(int(item.autocontinue)),
    ]
    return "\t".join(_no_negative_zero(s) for s in fields)


def _no_negative_zero(s: str) -> str:
    # "-0.000000" would read back as a different float and looks like a bug to a human reader.
    return s[1:] if s.startswith("-") and not s.strip("-0.") else s


def format_waypoints(mission: Mission) -> bytes:
    """The file's bytes: header plus one LF-terminated line per item."""
    lines = [HEADER, *(format_line(it) for it in mission.items)]
    return ("\n".join(lines) + "\n").encode("ascii")


def parse_waypoints(data: bytes, source: str | Path = "<waypoints>") -> Mission:
    """Parse `.waypoints` bytes; `source` names the file in messages."""

    def fail(line_no: int | None, why: str) -> MissionError:
        where = f"{source}: line {line_no}" if line_no is not None else f"{source}"
        return MissionError(f"{where}: {why}")

    if data.startswith(b"\xef\xbb\xbf"):
        raise fail(1, "starts with a UTF-8 byte-order mark (BOM); QGC WPL files must begin with 'QGC WPL 110'")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as err:
        line_no = data[: err.start].count(b"\n") + 1
        raise fail(line_no, f"non-ASCII byte 0x{data[err.start]:02x}; QGC WPL files are plain ASCII") from None
    if not text:
        raise fail(None, f"is empty; expected the header '{HEADER}'")
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()  # the final newline
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]  # CRLF accepted
    for i, ln in enumerate(lines, start=1):
        if "\r" in ln:
            raise fail(i, "stray carriage return; lines must end with LF or CRLF")
    if lines[0] != HEADER:
        raise fail(1, f"header: expected '{HEADER}', got {lines[0][:40]!r}")
    if len(lines) < 2:
        raise fail(None, "has no items; expected home at seq 0")
    items = []
    for i, ln in enumerate(lines[1:], start=2):
        items.append(_parse_item(ln, i, len(items), fail))
    home = items[0]
    if home.frame != FRAME_GLOBAL:
        raise fail(2, f"field 'frame': home (seq 0) must be in frame {FRAME_GLOBAL} (AMSL), got {home.frame}")
    return Mission(items=tuple(items), home_alt_amsl_m=home.alt_m)


def _parse_item(ln: str, line_no: int, expected_seq: int, fail) -> MissionItem:
    if not ln.strip():
        raise fail(line_no, "blank line; QGroundControl treats a file with blank lines as corrupted")
    if ln.lstrip().startswith("#"):
        raise fail(line_no, "comment line; QGroundControl treats a file with comments as corrupted")
    fields = ln.split("\t")
    if len(fields) != len(WPL_FIELDS):
        hint = " (fields must be separated by TAB, not spaces)" if len(fields) == 1 and " " in ln else ""
        raise fail(line_no, f"expected {len(WPL_FIELDS)} TAB-separated fields, got {len(fields)}{hint}")
    values: dict[str, float | int] = {}
    for col, (name, raw) in enumerate(zip(WPL_FIELDS, fields, strict=True), start=1):
        where = f"field '{name}' (column {col})"
        if name in WPL_INT_FIELDS:
            if not _INT_RE.fullmatch(raw):
                raise fail(line_no, f"{where}: {raw!r} is not an integer")
            val = int(raw)
            lo, hi = _INT_RANGES[name]
            if not lo <= val <= hi:
                raise fail(line_no, f"{where}: {val} is out of range; allowed [{lo}, {hi}]")
            values[name] = val
        else:
            if not _FLOAT_RE.fullmatch(raw):
                if raw.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
                    raise fail(line_no, f"{where}: {raw!r} is not a finite number")
                raise fail(line_no, f"{where}: {raw!r} is not a number")
            val = float(raw)
            if not math.isfinite(val):
                raise fail(line_no, f"{where}: {raw!r} is not a finite number")
            values[name] = val
    if values["seq"] != expected_seq:
        raise fail(line_no, f"field 'seq' (column 1): expected {expected_seq}, got {values['seq']}")
    if not -90.0 <= values["lat_deg"] <= 90.0:
        raise fail(line_no, f"field 'lat_deg' (column 9): {values['lat_deg']:g} is out of range; allowed [-90, 90]")
    if not -180.0 <= values["lon_deg"] <= 180.0:
        raise fail(
            line_no,
            f"field 'lon_deg' (column 10): {values['lon_deg']:g} is out of range; allowed [-180, 180]",
        )
    return MissionItem(**values)
