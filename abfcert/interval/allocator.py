"""Keep glibc from returning the bound computations' scratch memory to the kernel.

Every fixed batch allocates a few dozen temporaries of 256 × 256 float64 (512 KiB). glibc
serves blocks above its mmap threshold with fresh ``mmap`` pages and trims the heap top once it
holds a few free MiB, so each batch paid for hundreds of page faults again: measured on the
planning machine, the sound IBP pass of the 742,500-cell grid took 5.7 ms per batch with the
default allocator and 3.0 ms after :func:`keep_freed_memory` (benchmarks/bounds_throughput.py).

Only the allocation strategy changes; no computed value can. Peak memory is the same order,
since freed blocks are reused by the next batch rather than returned.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 * 1024 * 1024
"""Blocks below this come from the heap (glibc's maximum on 64-bit systems)."""
TRIM_THRESHOLD = 256 * 1024 * 1024
"""Free memory the heap top may keep before glibc trims it."""

_done = False


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process (and processes it forks).

    Idempotent; returns whether the settings apply (False off glibc, e.g. on macOS)."""
    global _done
    if _done:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and other C libraries have no mallopt
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    _done = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )
    return _done
