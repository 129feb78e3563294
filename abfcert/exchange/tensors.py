"""ONNX tensors → float64 arrays, exactly and defensively.

A float32 (or float16) value widens to float64 exactly, so the candidate holds precisely the
numbers the ONNX file holds. The file is untrusted: the element count is bounded *before*
anything is allocated, the stored bytes must match the declared shape, data stored outside the
file (``external_data``) is refused rather than followed, and NaN/±Inf are refused.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from abfcert.errors import InputError
from abfcert.schema.common import Limits

MAX_ELEMENTS = Limits.MAX_PARAMETERS
MAX_RANK = 4

# onnx.TensorProto.DataType values (stable across ONNX releases)
FLOAT, FLOAT16, DOUBLE, INT64 = 1, 10, 11, 7
EXTERNAL = 1  # TensorProto.DataLocation.EXTERNAL
_RAW_DTYPES = {FLOAT: "<f4", FLOAT16: "<f2", DOUBLE: "<f8", INT64: "<i8"}
_TYPE_NAMES = {FLOAT: "float32", FLOAT16: "float16", DOUBLE: "float64", INT64: "int64"}


def element_count(dims: list[int], what: str) -> int:
    """The product of ``dims``, refused early when negative, of high rank or too large."""
    if len(dims) > MAX_RANK:
        raise InputError(f"{what} has rank {len(dims)} (at most {MAX_RANK} is read)")
    n = 1
    for d in dims:
        if d < 0:
            raise InputError(f"{what} has a negative dimension {d}")
        n *= d
        if n > MAX_ELEMENTS:
            raise InputError(f"{what} has more than {MAX_ELEMENTS:,} elements")
    return n


def to_float64(t: Any, what: str) -> np.ndarray:
    """A TensorProto of float32/float16/float64 as a float64 array of its shape (exact)."""
    if int(t.data_location) == EXTERNAL or len(t.external_data) > 0:
        raise InputError(f"{what} refers to external data; only self-contained ONNX files are read")
    dims = [int(d) for d in t.dims]
    n = element_count(dims, what)
    dtype = int(t.data_type)
    if dtype not in (FLOAT, FLOAT16, DOUBLE):
        name = _TYPE_NAMES.get(dtype, f"data type {dtype}")
        raise InputError(f"{what} is {name}; weights must be float32, float16 or float64")
    values = _values(t, dtype, n, what)
    if not np.isfinite(values).all():
        raise InputError(f"{what} holds NaN or infinite values")
    return values.reshape(dims)


def to_int64(t: Any, what: str) -> np.ndarray:
    """A small int64 TensorProto (axes, shapes, indices) as an int64 array."""
    if int(t.data_location) == EXTERNAL or len(t.external_data) > 0:
        raise InputError(f"{what} refers to external data; only self-contained ONNX files are read")
    dims = [int(d) for d in t.dims]
    n = element_count(dims, what)
    if int(t.data_type) != INT64:
        raise InputError(f"{what} must be int64")
    if t.raw_data:
        raw = bytes(t.raw_data)
        if len(raw) != 8 * n:
            raise InputError(f"{what} stores {len(raw)} bytes for {n} int64 elements")
        out = np.frombuffer(raw, dtype="<i8").astype(np.int64)
    else:
        if len(t.int64_data) != n:
            raise InputError(f"{what} stores {len(t.int64_data)} values for {n} elements")
        out = np.array(list(t.int64_data), dtype=np.int64)
    return out.reshape(dims)


def _values(t: Any, dtype: int, n: int, what: str) -> np.ndarray:
    """The n stored values, widened to float64 (widening float32/float16 is exact)."""
    raw = bytes(t.raw_data)
    typed = {FLOAT: t.float_data, DOUBLE: t.double_data, FLOAT16: t.int32_data}[dtype]
    if raw and len(typed):
        raise InputError(f"{what} stores its values twice (raw_data and typed fields)")
    if raw:
        size = np.dtype(_RAW_DTYPES[dtype]).itemsize
        if len(raw) != size * n:
            raise InputError(
                f"{what} stores {len(raw)} bytes for {n} elements of {_TYPE_NAMES[dtype]} "
                "(wrong shape)"
            )
        return np.frombuffer(raw, dtype=_RAW_DTYPES[dtype]).astype(np.float64)
    if len(typed) != n:
        raise InputError(f"{what} stores {len(typed)} values for {n} elements (wrong shape)")
    if dtype == FLOAT16:
        # float16 values live in int32_data as their 16-bit patterns
        bits = np.array(list(typed), dtype=np.int64)
        if ((bits < 0) | (bits > 0xFFFF)).any():
            raise InputError(f"{what} holds float16 bit patterns out of range")
        return bits.astype(np.uint16).view(np.float16).astype(np.float64)
    # protobuf hands float32 fields over as Python floats holding the float32 values exactly
    return np.array(list(typed), dtype=np.float64)


def scalar(values: np.ndarray, what: str) -> float:
    """The one element of a size-1 array."""
    if values.size != 1:
        raise InputError(f"{what} must be a single number, got shape {list(values.shape)}")
    x = float(values.reshape(-1)[0])
    if not math.isfinite(x):  # pragma: no cover - to_float64 refuses non-finite values
        raise InputError(f"{what} is not finite")
    return x
