"""The checker's numerical context: silent on overflow, one BLAS thread whatever the caller set."""

from __future__ import annotations

import warnings

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from abfcert.interval.quiet import quiet, quietly


def _blas_threads() -> set[int]:
    return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}


def test_quiet_pins_blas_to_one_thread_inside_a_threaded_caller() -> None:
    with threadpool_limits(2, "blas"):
        outside = _blas_threads()
        with quiet():
            assert _blas_threads() == {1}
        assert _blas_threads() == outside


def test_quietly_silences_overflow() -> None:
    @quietly
    def overflow() -> float:
        return float(np.float64(1e308) * np.float64(10.0))

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert overflow() == float("inf")
