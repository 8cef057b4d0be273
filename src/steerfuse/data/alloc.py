"""Allocator tuning for streaming big per-packet arrays (glibc only; a no-op elsewhere).

glibc serves blocks above 128 KB with fresh mmaps and gives them back on free, so a stream
of same-sized packet arrays (a few MB each at 10 M events/s) page-faults on every packet:
measured, a third of extraction's time. Raising the mmap and trim thresholds keeps freed
blocks for reuse. Memory stays bounded by the peak working set, which is independent of
the bag's length. Called by the extraction and benchmark processes, never on import.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_MAX = 32 * 1024 * 1024  # glibc's ceiling on 64-bit
TRIM_THRESHOLD = 256 * 1024 * 1024


def keep_freed_blocks() -> bool:
    """Tune glibc's malloc for streaming; False where there is no glibc."""
    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX) == 1
    return bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1 and ok)
