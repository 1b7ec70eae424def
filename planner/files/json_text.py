"""Indented JSON text, the same to the byte as `json.dumps(obj, indent=n, allow_nan=False)`.

The standard library writes indented JSON with its pure-Python encoder, one generator per nesting level
and value (its C encoder only writes compact JSON); here one recursive function appends to one list, with
the standard library's own pieces for the leaves: its string escaping (ensure_ascii), float.__repr__ and
int.__repr__, in its order of type checks, so subclasses (bool, numpy.float64) are written as it writes
them. A plan of the 96-UAV grid (1 MB) takes about a third of the time.
"""

from __future__ import annotations

import math
from json.encoder import encode_basestring_ascii as _string

_FLOAT = float.__repr__
_INT = int.__repr__
_finite = math.isfinite


def dumps_indented(obj: object, indent: int) -> str:
    """json.dumps(obj, indent=indent, allow_nan=False): the same text, the same ValueError for a NaN or an
    infinity and TypeError for what JSON cannot hold (no `default`, no sort_keys, keys not skipped)."""
    out: list[str] = []
    _value(obj, "\n", " " * indent, out.append)
    return "".join(out)


def _float(o: float) -> str:
    if not math.isfinite(o):
        raise ValueError("Out of range float values are not JSON compliant: " + repr(o))
    return _FLOAT(o)


def _key(k: object) -> str:
    """A dict key as json writes it (keys are always strings in JSON)."""
    if isinstance(k, str):
        return k
    if isinstance(k, float):
        return _float(k)
    if k is True:
        return "true"
    if k is False:
        return "false"
    if k is None:
        return "null"
    if isinstance(k, int):
        return _INT(k)
    raise TypeError(f"keys must be str, int, float, bool or None, not {k.__class__.__name__}")


def _value(o: object, newline: str, step: str, put) -> None:
    """Write `o` with `put` (a list's append), at the indentation `newline` (a newline and the spaces of its
    level)."""
    if isinstance(o, str):
        put(_string(o))
    elif o is None:
        put("null")
    elif o is True:
        put("true")
    elif o is False:
        put("false")
    elif isinstance(o, int):
        put(_INT(o))
    elif isinstance(o, float):
        put(_float(o))
    elif isinstance(o, list | tuple):
        if not o:
            put("[]")
            return
        inner = newline + step
        sep = "[" + inner
        for v in o:
            put(sep)
            sep = "," + inner
            t = type(v)  # the commonest leaves without a call (exact types: subclasses take _value's order)
            if t is float:
                put(_FLOAT(v) if _finite(v) else _float(v))
            elif t is int:
                put(_INT(v))
            elif t is str:
                put(_string(v))
            else:
                _value(v, inner, step, put)
        put(newline + "]")
    elif isinstance(o, dict):
        if not o:
            put("{}")
            return
        inner = newline + step
        sep = "{" + inner
        for k, v in o.items():
            put(sep)
            sep = "," + inner
            put(_string(k if type(k) is str else _key(k)))
            put(": ")
            t = type(v)
            if t is float:
                put(_FLOAT(v) if _finite(v) else _float(v))
            elif t is int:
                put(_INT(v))
            elif t is str:
                put(_string(v))
            else:
                _value(v, inner, step, put)
        put(newline + "}")
    else:
        raise TypeError(f"Object of type {o.__class__.__name__} is not JSON serializable")
