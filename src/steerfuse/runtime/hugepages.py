"""The sessions' weights on 2 MiB pages (Linux transparent huge pages), collapsed at start.

At batch 1 each encoder streams its ~16 MB of fp32 weights from memory for every pair; with
4 KiB pages that is ~4,000 pages per encoder per pair, more than the CPU's TLB holds, so the
stream also pays page-table walks. onnxruntime allocates the weights while a session opens,
through malloc; on Debian and Ubuntu transparent huge pages are `madvise` only, so that
memory stays on 4 KiB pages. `collapsed_allocations` notes the process's private anonymous
memory before the sessions open and asks the kernel to back what was added meanwhile with
huge pages at once (`madvise(MADV_COLLAPSE)`, Linux 6.1+, whatever the THP mode short of
`never`). The bytes and the arithmetic are the same, so the predictions are too.

Best effort: on another OS, an older kernel, or THP `never`, nothing changes and `HugePages`
says why. A page the kernel refuses (EINVAL, EAGAIN, ENOMEM) is counted and left as it is.
numpy-free, torch-free: ctypes and /proc only.
"""

from __future__ import annotations

import ctypes
import errno
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

MADV_COLLAPSE = 25  # linux/mman-common.h
HUGE_PAGE = 2 << 20  # x86-64 and arm64 (4 KiB base pages) PMD size
MAPS = "/proc/self/maps"

Range = tuple[int, int]


@dataclass
class HugePages:
    """What `collapsed_allocations` did: bytes now on huge pages, pages refused, or why not."""

    collapsed_bytes: int = 0
    added_bytes: int = 0  # private anonymous memory the sessions added
    refused: int = 0  # 2 MiB pages the kernel would not collapse
    reason: str | None = None  # None: collapsed what it could; else why nothing was tried


def anonymous_ranges(maps: str) -> list[Range]:
    """The private, writable, anonymous mappings (the malloc heap included) of a
    /proc/PID/maps text, as (start, end) addresses."""
    out: list[Range] = []
    for line in maps.splitlines():
        fields = line.split()
        if len(fields) < 5 or not fields[1].startswith("rw") or fields[1][3] != "p":
            continue
        name = fields[5] if len(fields) > 5 else ""
        if name not in ("", "[heap]"):
            continue
        start, end = (int(v, 16) for v in fields[0].split("-"))
        out.append((start, end))
    return out


def added_ranges(before: list[Range], after: list[Range]) -> list[Range]:
    """The parts of `after` covered by no range of `before` (new mappings, a grown heap)."""
    old = sorted(before)
    out: list[Range] = []
    for start, end in sorted(after):
        cursor = start
        for a, b in old:
            if b <= cursor or a >= end:
                continue
            if a > cursor:
                out.append((cursor, a))
            cursor = max(cursor, b)
            if cursor >= end:
                break
        if cursor < end:
            out.append((cursor, end))
    return out


def aligned(ranges: list[Range], page: int = HUGE_PAGE) -> list[Range]:
    """The whole huge pages inside each range (a huge page must be aligned to its size)."""
    out = []
    for start, end in ranges:
        a = (start + page - 1) // page * page
        b = end // page * page
        if b > a:
            out.append((a, b))
    return out


def _unavailable() -> str | None:
    if not sys.platform.startswith("linux"):
        return f"not Linux ({sys.platform})"
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as fh:
            if "[never]" in fh.read():
                return "transparent huge pages are off (THP mode never)"
    except OSError:
        return "this kernel has no transparent huge pages"
    return None


def _read_maps() -> list[Range]:
    with open(MAPS) as fh:
        return anonymous_ranges(fh.read())


def _collapse_page(libc: ctypes.CDLL, page: int) -> int:
    """0, or the errno of the last try (EAGAIN, a busy page or no free huge page at once:
    tried once more)."""
    err = 0
    for _ in range(2):
        if libc.madvise(page, HUGE_PAGE, MADV_COLLAPSE) == 0:
            return 0
        err = ctypes.get_errno()
        if err != errno.EAGAIN:
            break
    return err


def collapse(ranges: list[Range], result: HugePages) -> None:
    """Ask the kernel to put each 2 MiB-aligned page of `ranges` on a huge page, one call per
    page: a call over many collapses what it can but answers only its last failure (ENOMEM
    for a hole, EAGAIN for a busy page), so what was collapsed is counted page by page."""
    libc = ctypes.CDLL(None, use_errno=True)  # the process's own libc (no library search)
    libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    libc.madvise.restype = ctypes.c_int
    errors: set[str] = set()
    for start, end in aligned(ranges):
        for page in range(start, end, HUGE_PAGE):
            err = _collapse_page(libc, page)
            if err:
                result.refused += 1
                errors.add(os.strerror(err))
            else:
                result.collapsed_bytes += HUGE_PAGE
    if not result.collapsed_bytes and errors:  # e.g. a kernel before 6.1: EINVAL throughout
        result.reason = "madvise(MADV_COLLAPSE) refused: " + "; ".join(sorted(errors))


@contextmanager
def collapsed_allocations(enabled: bool = True) -> Iterator[HugePages]:
    """Collapse the private anonymous memory allocated inside the block onto huge pages
    (`enabled` False: do nothing, `reason` says so)."""
    result = HugePages()
    result.reason = _unavailable() if enabled else "switched off (runtime.huge_pages: false)"
    if result.reason is not None:
        yield result
        return
    before = _read_maps()
    yield result
    added = added_ranges(before, _read_maps())
    result.added_bytes = sum(b - a for a, b in added)
    collapse(added, result)
