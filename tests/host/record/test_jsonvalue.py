"""The JSON spelling of our values: NaN as null both ways, key paths in errors."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from uwbswarm.record.jsonvalue import NotJsonError, nan_array, to_json_value


@dataclass
class Sample:
    mode: str
    vel_ned_mps: np.ndarray


def test_values_become_json_with_null_for_non_finite() -> None:
    value = {"a": [1, {"b": np.array([1.0, np.nan])}], 3: (np.float32(2.5), True, None),
             "s": Sample("GUIDED", np.array([np.inf, 0.0, -1.0])), "i": np.arange(3, dtype=np.int16)}
    assert to_json_value(value) == {"a": [1, {"b": [1.0, None]}], "3": [2.5, True, None],
                                    "s": {"mode": "GUIDED", "vel_ned_mps": [None, 0.0, -1.0]},
                                    "i": [0, 1, 2]}
    assert to_json_value(-math.inf) is None


@pytest.mark.parametrize(("value", "message"), [
    ({"a": [1, {"b": [object()]}]}, "m.a[1].b[0]: a value of type object has no JSON form"),
    ({"a": np.array([1j])}, "m.a: complex numbers have no JSON form"),
    ({(1, 2): 3}, "m: key (1, 2) is not a string or an integer"),
])
def test_values_without_json_form_name_their_place(value: object, message: str) -> None:
    with pytest.raises(NotJsonError) as error:
        to_json_value(value, "m")
    assert str(error.value) == message


def test_null_reads_back_as_nan_with_null_rows() -> None:
    got = nan_array([[1.0, None, 3], None, [4, 5, 6]], "p", 2)
    np.testing.assert_array_equal(got, [[1.0, np.nan, 3.0], [np.nan] * 3, [4.0, 5.0, 6.0]])
    assert nan_array([None, None], "p", 2, row_width=3).shape == (2, 3)
    assert nan_array([], "p", 2, row_width=3).shape == (0, 3)
    with pytest.raises(ValueError, match=r"p: rows of different lengths"):
        nan_array([[1.0], [1.0, 2.0]], "p", 2)
    with pytest.raises(ValueError, match=r"p\[1\]\[0\]: expected a number or null, got str"):
        nan_array([[1.0], ["x"]], "p", 2)
    with pytest.raises(ValueError, match=r"p: expected a list, got float"):
        nan_array(1.0, "p", 1)
