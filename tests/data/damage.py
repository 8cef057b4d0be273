"""Ways a recording gets damaged on the car's disk or on its way off it (for the fuzz test).

Each function writes a damaged copy of a bag file; `rng` makes every case reproducible.
"""

from __future__ import annotations

import struct

import numpy as np

ROS1_MAGIC = b"#ROSBAG V2.0\n"


def truncate(data: bytes, rng: np.random.Generator) -> bytes:
    """Cut the file at a random offset (a recorder killed, a copy interrupted)."""
    return data[: int(rng.integers(len(data) // 10, len(data) - 1))]


def flip_bits(
    data: bytes, rng: np.random.Generator, flips: int = 16, stretch: int = 65536
) -> bytes:
    """`flips` random bits flipped within one `stretch`-byte window (a bad sector, bad RAM)."""
    buf = bytearray(data)
    start = int(rng.integers(len(buf) // 10, max(len(buf) // 10 + 1, len(buf) - stretch)))
    for pos in rng.integers(start, min(len(buf), start + stretch), flips):
        buf[int(pos)] ^= 1 << int(rng.integers(0, 8))
    return bytes(buf)


def zero_block(data: bytes, rng: np.random.Generator, size: int = 16384) -> bytes:
    """A `size`-byte block zeroed at a random offset in the middle 80% (a lost flash page)."""
    buf = bytearray(data)
    start = int(rng.integers(len(buf) // 10, len(buf) * 9 // 10 - size))
    buf[start : start + size] = bytes(size)
    return bytes(buf)


def _ros1_records(data: bytes) -> list[tuple[int, int, int]]:
    """(start, end, op) of the top-level records of a ROS1 v2.0 bag."""
    out, pos = [], len(ROS1_MAGIC)
    while pos < len(data):
        (hlen,) = struct.unpack_from("<I", data, pos)
        header = data[pos + 4 : pos + 4 + hlen]
        op = header[header.index(b"op=") + 3]
        (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
        end = pos + 8 + hlen + dlen
        out.append((pos, end, op))
        pos = end
    return out


def shuffle_chunks(data: bytes, rng: np.random.Generator) -> bytes:
    """The chunk records (each with its index records) of a ROS1 bag in a shuffled order.

    What a tool that reassembles a file from blocks in the wrong order leaves; the index at
    the end still points at the old offsets.
    """
    records = _ros1_records(data)
    groups: list[list[tuple[int, int, int]]] = []
    head, tail = [], []
    for rec in records:
        if rec[2] == 5:  # chunk
            groups.append([rec])
        elif rec[2] == 4 and groups and not tail:  # its index data
            groups[-1].append(rec)
        elif not groups:
            head.append(rec)
        else:
            tail.append(rec)
    if len(groups) < 2:
        raise ValueError("the bag has fewer than two chunks")
    order = rng.permutation(len(groups))
    while (order == np.arange(len(groups))).all():
        order = rng.permutation(len(groups))
    parts = [data[: len(ROS1_MAGIC)]]
    parts += [data[s:e] for s, e, _ in head]
    for g in order:
        parts += [data[s:e] for s, e, _ in groups[g]]
    parts += [data[s:e] for s, e, _ in tail]
    return b"".join(parts)


DAMAGE = {
    "truncated": truncate,
    "bit flips": flip_bits,
    "zeroed block": zero_block,
    "shuffled chunks": shuffle_chunks,
}
