"""A ROS1 bag reader that walks the records in file order, without trusting the index.

rosbags' reader needs a well-formed index. Old recorders wrote index-data records whose
length field disagrees with their entry count (rosbags then fails on a bare
`AssertionError`), and a recording that was killed has no index at all. ROS's own tools
read such bags by walking the chunks, and so does this module: chunk records carry the
connections and the messages; index records are skipped using their entry count.
Messages come out in file order, which `rosbag record` writes in receive (bag-time) order.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from rosbags.rosbag1.reader import decompressors
from rosbags.typesys.msg import normalize_msgtype

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG_DATA, OP_BAG_HEADER, OP_INDEX_DATA, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = 2, 3, 4, 5, 6, 7
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<II")


class LinearReadError(Exception):
    """The file is not a readable ROS1 v2.0 bag; the message says where and why."""


@dataclass(frozen=True)
class LinearConnection:
    id: int
    topic: str
    msgtype: str
    digest: str


def _fields(buf: bytes | memoryview, start: int, end: int) -> dict[str, bytes]:
    fields: dict[str, bytes] = {}
    pos = start
    while pos < end:
        if pos + 4 > end:
            raise LinearReadError(f"record header damaged at byte {pos}")
        (size,) = _U32.unpack_from(buf, pos)
        pos += 4
        if pos + size > end:
            raise LinearReadError(f"record header field runs past its header at byte {pos}")
        item = bytes(buf[pos : pos + size])
        name, sep, value = item.partition(b"=")
        if not sep:
            raise LinearReadError(f"record header field without '=' at byte {pos}")
        fields[name.decode("ascii", "replace")] = value
        pos += size
    return fields


def _records(buf: bytes | memoryview, start: int, what: str) -> Iterator[tuple[dict, int, int]]:
    """Yield (header fields, data start, data length) of the records in buf[start:]."""
    pos, end = start, len(buf)
    while pos < end:
        if pos + 4 > end:
            raise LinearReadError(f"{what} truncated at byte {pos} of {end}")
        (hlen,) = _U32.unpack_from(buf, pos)
        if pos + 8 + hlen > end:
            raise LinearReadError(f"{what} truncated at byte {pos} of {end} (record header)")
        fields = _fields(buf, pos + 4, pos + 4 + hlen)
        (dlen,) = _U32.unpack_from(buf, pos + 4 + hlen)
        data = pos + 8 + hlen
        if data + dlen > end:
            raise LinearReadError(
                f"{what} truncated at byte {pos} of {end} (record of {dlen} bytes)"
            )
        yield fields, data, dlen
        pos = data + dlen


def _file_record(fh: BinaryIO, pos: int, end: int) -> tuple[dict, int, int]:
    """(header fields, data start, data length) of the record at byte `pos` of a bag file."""
    fh.seek(pos)
    head = fh.read(4)
    if len(head) < 4:
        raise LinearReadError(f"bag truncated at byte {pos} of {end}")
    (hlen,) = _U32.unpack(head)
    if pos + 8 + hlen > end:
        raise LinearReadError(f"bag truncated at byte {pos} of {end} (record header)")
    block = fh.read(hlen + 4)
    fields = _fields(block, 0, hlen)
    (dlen,) = _U32.unpack_from(block, hlen)
    if fields.get("op", b"\xff")[0] == OP_INDEX_DATA and fields.get("ver") == b"\x01\x00\x00\x00":
        # entries are (time, offset) = 12 bytes; some old recorders wrote a wrong length
        (count,) = _U32.unpack_from(fields.get("count", b"\0\0\0\0"))
        dlen = 12 * count
    data = pos + 8 + hlen
    if data + dlen > end:
        raise LinearReadError(f"bag truncated at byte {pos} of {end} (record of {dlen} bytes)")
    return fields, data, dlen


class LinearRos1Reader:
    """Connections and raw messages of a ROS1 v2.0 bag, read chunk by chunk in file order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        with self.path.open("rb") as fh:
            if fh.read(len(MAGIC)) != MAGIC:
                raise LinearReadError("not a ROS1 v2.0 bag (file magic)")
        self.connections: dict[int, LinearConnection] = {}
        self.counts: dict[int, int] = {}
        for _ in self._walk(count_only=True):
            pass

    def _chunks(self) -> Iterator[bytes]:
        """Decompressed chunks, read one at a time (memory bounded by the chunk size)."""
        with self.path.open("rb") as fh:
            end = fh.seek(0, 2)
            pos = fh.seek(len(MAGIC))
            while pos < end:
                fields, start, size = _file_record(fh, pos, end)
                op = fields.get("op", b"\xff")[0]
                if op == OP_CHUNK:
                    name = fields.get("compression", b"none").decode("ascii", "replace")
                    if name not in decompressors:
                        raise LinearReadError(f"chunk compression {name!r} is not supported")
                    fh.seek(start)
                    raw = fh.read(size)
                    try:
                        yield decompressors[name](raw)
                    except Exception as exc:  # a damaged bz2/lz4 stream
                        raise LinearReadError(
                            f"chunk at byte {start} does not decompress ({exc})"
                        ) from None
                elif op == OP_CONNECTION:
                    fh.seek(start)
                    self._connection(fields, fh.read(size), 0, size)
                pos = start + size

    def _connection(self, fields: dict, buf, start: int, size: int) -> None:
        (conn,) = _U32.unpack_from(fields["conn"])
        if conn in self.connections:
            return
        info = _fields(buf, start, start + size)
        self.connections[conn] = LinearConnection(
            id=conn,
            topic=fields["topic"].decode(),
            msgtype=normalize_msgtype(info["type"].decode()),
            digest=info.get("md5sum", b"").decode(),
        )

    def _walk(self, *, count_only: bool = False) -> Iterator[tuple[int, int, bytes]]:
        for chunk in self._chunks():
            for fields, start, size in _records(chunk, 0, "chunk"):
                op = fields.get("op", b"\xff")[0]
                if op == OP_CONNECTION:
                    self._connection(fields, chunk, start, size)
                elif op == OP_MSG_DATA:
                    (conn,) = _U32.unpack_from(fields["conn"])
                    if count_only:
                        self.counts[conn] = self.counts.get(conn, 0) + 1
                        continue
                    sec, nsec = _TIME.unpack_from(fields["time"])
                    yield conn, sec * 1_000_000_000 + nsec, chunk[start : start + size]

    def messages(self, conn_ids: set[int]) -> Iterator[tuple[int, int, bytes]]:
        """(connection id, bag time ns, raw bytes) of the wanted connections, in file order."""
        for conn, time_ns, raw in self._walk():
            if conn in conn_ids:
                yield conn, time_ns, raw
