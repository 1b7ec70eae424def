"""dumps_indented writes what json.dumps(obj, indent=n, allow_nan=False) writes, to the byte."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.files.json_text import dumps_indented

_LEAVES = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text()
    | st.sampled_from([0.1, -0.0, 1e300, 5e-324, 688.597, 'é\n"\\\u2028', ""])
)
_KEYS = st.text() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.booleans() | st.none()
_JSON = st.recursive(
    _LEAVES,
    lambda inner: st.lists(inner, max_size=6) | st.tuples(inner, inner) | st.dictionaries(_KEYS, inner, max_size=6),
    max_leaves=60,
)


@settings(max_examples=400, deadline=None)
@given(_JSON, st.sampled_from([0, 1, 2, 4]))
def test_same_text_as_json_dumps(obj, indent: int) -> None:
    assert dumps_indented(obj, indent) == json.dumps(obj, indent=indent, allow_nan=False)


def test_subclasses_are_written_as_json_writes_them() -> None:
    obj = {"f": np.float64(0.1), "b": [True, False, None], True: 1, 2.5: [np.float64(-3.0)], None: {}, 7: []}
    assert dumps_indented(obj, 2) == json.dumps(obj, indent=2, allow_nan=False)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, [1.0, math.nan], {"a": math.inf}, {math.nan: 1}])
def test_nan_and_infinity_are_refused_like_json(bad) -> None:
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        json.dumps(bad, indent=2, allow_nan=False)
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        dumps_indented(bad, 2)


@pytest.mark.parametrize("bad", [np.int64(3), [np.float32(1.0)], {"a": object()}, {(1, 2): 3}])
def test_what_json_cannot_hold_is_a_type_error(bad) -> None:
    with pytest.raises(TypeError):
        json.dumps(bad, indent=2, allow_nan=False)
    with pytest.raises(TypeError):
        dumps_indented(bad, 2)
