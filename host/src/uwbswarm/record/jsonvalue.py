"""Python and numpy values to the JSON the logs hold: NaN and infinities become null.

JSON has no NaN (RFC 8259 numbers are finite), and our matrices use NaN for "no value" (a pair
without a range, a node without a position), so null is the faithful spelling; readers turn
null back into NaN where a number was expected.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


class NotJsonError(ValueError):
    """A value that has no JSON spelling; the message names where it was (a key path)."""


def to_json_value(value: Any, where: str = "") -> Any:
    """A copy of `value` made of dict, list, str, int, float (finite), bool and None.

    Accepts mappings (keys str or int), sequences (list, tuple), numpy arrays and scalars and
    dataclass instances. Raises NotJsonError naming the key path of anything else.
    """
    try:
        return _convert(value)
    except _UnconvertibleError as error:
        path = where + "".join(reversed(error.path))
        if path.startswith("."):
            path = path[1:]
        raise NotJsonError(f"{path or 'message'}: {error.problem}") from None


class _UnconvertibleError(Exception):
    """Raised deep in _convert; each level on the way out adds its key (kept off the fast path:
    building a key path for every element costs more than the conversion)."""

    def __init__(self, problem: str) -> None:
        super().__init__(problem)
        self.problem = problem
        self.path: list[str] = []


def _convert(value: Any) -> Any:
    kind = type(value)
    if kind is float:
        return value if math.isfinite(value) else None
    if kind is str or kind is int or kind is bool or value is None:
        return value
    if kind is dict or isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if type(key) is not str:
                if isinstance(key, bool) or not isinstance(key, str | int | np.integer):
                    raise _UnconvertibleError(f"key {key!r} is not a string or an integer")
                key = str(key)
            try:
                out[key] = _convert(item)
            except _UnconvertibleError as error:
                error.path.append(f".{key}")
                raise
        return out
    if kind is list or kind is tuple:
        items = []
        for k, item in enumerate(value):
            try:
                items.append(_convert(item))
            except _UnconvertibleError as error:
                error.path.append(f"[{k}]")
                raise
        return items
    if isinstance(value, float):  # a float subclass
        return float(value) if math.isfinite(value) else None
    if isinstance(value, int):
        return int(value)
    if isinstance(value, np.ndarray):
        return _array(value)
    if isinstance(value, np.generic):
        return _convert(value.item())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _convert({f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    raise _UnconvertibleError(f"a value of type {kind.__name__} has no JSON form")


def _array(array: np.ndarray) -> Any:
    if array.dtype.kind == "f":
        if np.isfinite(array).all():
            return array.tolist()  # the common case: no per-element work in Python
        return _replace_non_finite(array.tolist())
    if array.dtype.kind in "iub":
        return array.tolist()
    if array.dtype.kind == "c":
        raise _UnconvertibleError("complex numbers have no JSON form")
    return _convert(array.tolist())


def _replace_non_finite(value: Any) -> Any:
    if isinstance(value, list):
        return [_replace_non_finite(item) for item in value]
    return value if math.isfinite(value) else None


def nan_array(value: Any, where: str, ndim: int, row_width: int = 0) -> np.ndarray:
    """A JSON nested list of numbers or null → float array with NaN for null.

    For ndim 2 a whole row may be null (a node without a position): it becomes NaN, as wide as
    the other rows (`row_width` when every row is null). Raises ValueError naming `where` when
    the rows are ragged or an entry is not a number.
    """
    if ndim == 0:
        return np.asarray(_number(value, where), dtype=float)
    if not isinstance(value, list):
        raise ValueError(f"{where}: expected a list, got {type(value).__name__}")
    if ndim == 1:
        return np.array([_number(item, f"{where}[{k}]") for k, item in enumerate(value)],
                        dtype=float)
    rows = [None if item is None and ndim == 2 else nan_array(item, f"{where}[{k}]", ndim - 1)
            for k, item in enumerate(value)]
    shapes = {row.shape for row in rows if row is not None}
    if len(shapes) > 1:
        raise ValueError(f"{where}: rows of different lengths {sorted(shapes)}")
    shape = next(iter(shapes)) if shapes else (row_width,) * (ndim - 1)
    if not rows:
        return np.zeros((0, *shape))
    return np.stack([np.full(shape, np.nan) if row is None else row for row in rows])


def _number(value: Any, where: str) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}: expected a number or null, got {type(value).__name__}")
    return float(value)
