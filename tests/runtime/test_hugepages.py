"""The sessions' weights on huge pages (runtime/hugepages.py): the range arithmetic against a
page-by-page reference, the kernel's answer on this machine, and sessions that predict alike."""

from __future__ import annotations

import functools
import json
import mmap
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from steerfuse.runtime.hugepages import (
    HUGE_PAGE,
    HugePages,
    added_ranges,
    aligned,
    anonymous_ranges,
    collapsed_allocations,
)

MAPS = """\
55d0c0a00000-55d0c0a21000 r--p 00000000 fe:01 1234 /usr/bin/python3.11
55d0c0c00000-55d0c1000000 rw-p 00000000 00:00 0 [heap]
7f0000000000-7f0000400000 rw-p 00000000 00:00 0
7f0000400000-7f0000401000 ---p 00000000 00:00 0
7f0000600000-7f0000800000 rw-s 00000000 00:01 99 /dev/shm/x
7f0000800000-7f0000a00000 rw-p 00001000 fe:01 77 /usr/lib/libfoo.so
7ffd00000000-7ffd00021000 rw-p 00000000 00:00 0 [stack]
"""


def test_only_private_writable_anonymous_memory_and_the_heap_count() -> None:
    assert anonymous_ranges(MAPS) == [
        (0x55D0C0C00000, 0x55D0C1000000),
        (0x7F0000000000, 0x7F0000400000),
    ]


def _pages(ranges: list[tuple[int, int]], unit: int) -> set[int]:
    return {p for a, b in ranges for p in range(a // unit, b // unit)}


def test_added_ranges_are_the_pages_only_after_holds() -> None:
    rng = np.random.default_rng(0)
    unit = 4096
    for _ in range(300):

        def ranges(n: int) -> list[tuple[int, int]]:
            starts = np.sort(rng.choice(200, size=2 * n, replace=False))
            return [(int(a) * unit, int(b) * unit) for a, b in starts.reshape(-1, 2)]

        before, after = ranges(int(rng.integers(0, 6))), ranges(int(rng.integers(1, 6)))
        added = added_ranges(before, after)
        assert _pages(added, unit) == _pages(after, unit) - _pages(before, unit)
        assert all(a < b for a, b in added)
    # a heap grown at its end: the growth only
    heap = (0x1000000, 0x1400000)
    assert added_ranges([heap], [(heap[0], 0x2000000)]) == [(heap[1], 0x2000000)]


def test_aligned_keeps_whole_huge_pages_inside_each_range() -> None:
    h = HUGE_PAGE
    got = aligned([(h + 4096, 4 * h + 100), (10 * h, 10 * h + h - 1), (20 * h, 22 * h)])
    assert got == [(2 * h, 4 * h), (20 * h, 22 * h)]


def test_switched_off_touches_nothing_and_says_so() -> None:
    with collapsed_allocations(False) as pages:
        np.ones(8 * HUGE_PAGE // 8)
    assert pages == HugePages(reason="switched off (runtime.huge_pages: false)")


@functools.cache
def _kernel_can_collapse() -> bool:
    """Whether this kernel collapses a fresh private mapping when asked directly (libc's
    madvise, not the module under test): Linux 6.1+, THP not `never`, no sandbox refusing it."""
    if not sys.platform.startswith("linux"):
        return False
    release = re.match(r"(\d+)\.(\d+)", os.uname().release)
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as fh:
            mode = fh.read()
    except OSError:
        return False
    if not release or tuple(map(int, release.groups())) < (6, 1) or "[never]" in mode:
        return False
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    area = mmap.mmap(-1, 2 * HUGE_PAGE, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    try:
        view = (ctypes.c_char * len(area)).from_buffer(area)
        base = ctypes.addressof(view)
        page = (base + HUGE_PAGE - 1) // HUGE_PAGE * HUGE_PAGE
        ctypes.memset(base, 1, len(area))
        ok = libc.madvise(page, HUGE_PAGE, 25) == 0  # MADV_COLLAPSE, a page inside the area
        del view
    finally:
        area.close()
    return ok


def _huge_kib(address: int) -> int:
    """AnonHugePages of the mapping holding `address` (/proc/self/smaps)."""
    inside = False
    with open("/proc/self/smaps") as fh:
        for line in fh:
            head = re.match(r"^([0-9a-f]+)-([0-9a-f]+) ", line)
            if head:
                inside = int(head.group(1), 16) <= address < int(head.group(2), 16)
            elif inside and line.startswith("AnonHugePages:"):
                return int(line.split()[1])
    raise AssertionError(f"no mapping holds {address:#x}")


def test_memory_mapped_in_the_block_lands_on_huge_pages_with_its_bytes() -> None:
    size = 4 * HUGE_PAGE  # a private anonymous mapping of its own, as malloc makes for weights
    with collapsed_allocations() as pages:
        area = mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
        block = np.frombuffer(area, dtype=np.float64)
        block[:] = np.arange(block.size)
    if not _kernel_can_collapse():
        assert pages.reason  # the report says why nothing changed
        pytest.skip(f"no MADV_COLLAPSE here: {pages.reason}")
    assert pages.reason is None and pages.added_bytes >= size
    assert pages.collapsed_bytes >= size - 2 * HUGE_PAGE  # whole aligned pages only
    assert _huge_kib(block.ctypes.data) >= (size - 2 * HUGE_PAGE) // 1024
    np.testing.assert_array_equal(block, np.arange(block.size, dtype=np.float64))
    del block
    area.close()


CHILD = """
import json, sys
from dataclasses import asdict
import numpy as np
from steerfuse.runtime.runner import SteeringRunner
from steerfuse.runtime.session import SessionConfig
config = SessionConfig(execution="branches", blocked_layout=True, huge_pages=True)
runner = SteeringRunner(sys.argv[1], session=config)  # first thing, as the car's node does
rng = np.random.default_rng(1)
d = rng.standard_normal((3, *runner.preprocessing.depth_shape)).astype(np.float32)
e = rng.standard_normal((3, *runner.preprocessing.events_shape)).astype(np.float32)
out = runner.infer(d, e)
print(json.dumps({"pages": asdict(runner.session.huge_pages), "steering": out.tolist()}))
"""


@pytest.mark.slow
def test_sessions_on_huge_pages_predict_exactly_what_small_pages_do(workspace) -> None:
    from steerfuse.runtime.runner import SteeringRunner
    from steerfuse.runtime.session import SessionConfig

    # a fresh process: here the trained workspace's freed memory would hold the new session
    child = subprocess.run(
        [sys.executable, "-c", CHILD, str(workspace.onnx)],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    got = json.loads(child.stdout.strip().splitlines()[-1])
    pages = HugePages(**got["pages"])
    if _kernel_can_collapse():
        assert pages.reason is None and pages.collapsed_bytes > 0
        assert pages.collapsed_bytes <= pages.added_bytes
    else:
        assert pages.reason
    config = SessionConfig(execution="branches", blocked_layout=True)
    small = SteeringRunner(workspace.onnx, session=config)
    assert small.session.huge_pages.reason == "switched off (runtime.huge_pages: false)"
    rng = np.random.default_rng(1)
    d = rng.standard_normal((3, *small.preprocessing.depth_shape)).astype(np.float32)
    e = rng.standard_normal((3, *small.preprocessing.events_shape)).astype(np.float32)
    # the same bytes through the same kernels: the same steering, bit for bit
    np.testing.assert_array_equal(np.asarray(got["steering"], np.float32), small.infer(d, e))


def test_a_page_the_kernel_refuses_leaves_the_others_collapsed() -> None:
    """Three aligned huge pages whose middle one is unmapped: the outer two collapse, the hole
    is counted as refused (one madvise over all three collapses the two as well, but answers
    ENOMEM alone: no count of what it did)."""
    if not _kernel_can_collapse():
        pytest.skip("no MADV_COLLAPSE here")
    import ctypes

    from steerfuse.runtime.hugepages import collapse

    libc = ctypes.CDLL(None, use_errno=True)
    libc.mmap.restype = ctypes.c_void_p
    libc.mmap.argtypes = [
        ctypes.c_void_p,
        ctypes.c_size_t,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.c_long,
    ]
    libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    size = 4 * HUGE_PAGE
    flags = mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS
    base = libc.mmap(None, size, mmap.PROT_READ | mmap.PROT_WRITE, flags, -1, 0)
    assert base not in (None, ctypes.c_void_p(-1).value)
    start = (base + HUGE_PAGE - 1) // HUGE_PAGE * HUGE_PAGE
    try:
        ctypes.memset(start, 1, 3 * HUGE_PAGE)
        assert libc.munmap(start + HUGE_PAGE, HUGE_PAGE) == 0
        pages = HugePages()
        collapse([(start, start + 3 * HUGE_PAGE)], pages)
        assert pages.collapsed_bytes == 2 * HUGE_PAGE and pages.refused == 1
        assert pages.reason is None
        assert _huge_kib(start) == HUGE_PAGE // 1024
        assert ctypes.string_at(start + 2 * HUGE_PAGE, 4) == b"\x01" * 4
    finally:
        libc.munmap(start, HUGE_PAGE)
        libc.munmap(start + 2 * HUGE_PAGE, HUGE_PAGE)
        head, tail = start - base, base + size - (start + 3 * HUGE_PAGE)
        if head:
            libc.munmap(base, head)
        if tail:
            libc.munmap(start + 3 * HUGE_PAGE, tail)
