"""Overflow policy: an overflow or an invalid operation inside a bound is an *unknown*, never an
error and never a warning.

Every bound is written so that ±inf is a valid enclosure and a NaN fails every test it enters
(tests are "the bound is strictly on the good side"), and the affine layers turn non-finite
outputs into ``[−inf, inf]``; so IEEE overflow is sound by construction. What is left is noise:
numpy's RuntimeWarnings, which this context silences around the checker's entry points.

The same context pins BLAS to one thread. A threaded GEMM sums in a different order, so the
bounds' last bits (sound either way) would depend on the caller's environment variables, and a
certificate's bounds digest would not recheck bit-identically from a library caller or a test
runner that imported numpy before ``abfcert.cli`` set ``OPENBLAS_NUM_THREADS``."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import ParamSpec, TypeVar

import numpy as np
from threadpoolctl import threadpool_limits

P = ParamSpec("P")
R = TypeVar("R")


@contextmanager
def quiet() -> Iterator[None]:
    """No floating-point warnings inside (numpy's error state and RuntimeWarnings), one BLAS
    thread."""
    with np.errstate(all="ignore"), warnings.catch_warnings(), threadpool_limits(1, "blas"):
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def quietly(fn: Callable[P, R]) -> Callable[P, R]:
    """Run ``fn`` inside :func:`quiet`."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with quiet():
            return fn(*args, **kwargs)

    return wrapper
