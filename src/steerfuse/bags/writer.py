"""One writer for ROS1 bags and ROS2 bags (sqlite3 or mcap), streaming to disk.

Built on rosbags' writers, so files, indexes, message definitions and md5 sums /
type hashes are what ROS tools expect. Any message type the typestore knows can be
written from a rosbags message object (`write`); `dvs_msgs/EventArray` also has a fast
path (`write_events`) that serialises straight from numpy arrays, with no Python object
per event, producing exactly the bytes of `serialize_ros1` / `serialize_cdr`.

    with BagWriter("out.bag", "ros1") as bag:
        bag.add_topic("/scan", LASER_SCAN, callerid="/urg_node")
        bag.write("/scan", scan_msg, time_ns)
        bag.add_topic("/dvs/events", EVENT_ARRAY)
        bag.write_events("/dvs/events", time_ns, stamp_ns=..., x=x, y=y, t_ns=t, polarity=p,
                         height=260, width=346)

The target must not exist; `staged_bag(target, flavour)` gives a temporary path that is
renamed to the target only when writing succeeded.
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer

from steerfuse.atomic import atomic_path
from steerfuse.bags.types import Flavour, typestore

NS = 1_000_000_000
CDR_LE_HEADER = b"\x00\x01\x00\x00"

# dvs_msgs/Event on the wire: ROS1 packs 13 bytes; CDR aligns sec/nsec to 4 and the next
# event's x to 2, so event 0 (starting 4-aligned) takes 14 bytes and every later one 16.
_ROS1_EVENT = np.dtype(
    {
        "names": ["x", "y", "sec", "nsec", "p"],
        "formats": ["<u2", "<u2", "<u4", "<u4", "u1"],
        "offsets": [0, 2, 4, 8, 12],
        "itemsize": 13,
    }
)
_CDR_FIRST = np.dtype(
    {
        "names": ["x", "y", "sec", "nsec", "p"],
        "formats": ["<u2", "<u2", "<i4", "<u4", "u1"],
        "offsets": [0, 2, 4, 8, 12],
        "itemsize": 14,
    }
)
_CDR_REST = np.dtype(
    {
        "names": ["x", "y", "sec", "nsec", "p"],
        "formats": ["<u2", "<u2", "<i4", "<u4", "u1"],
        "offsets": [0, 2, 6, 10, 14],
        "itemsize": 16,
    }
)


def _fill(view: np.ndarray, x, y, t_ns, polarity) -> None:
    view["x"] = x
    view["y"] = y
    view["sec"] = t_ns // NS
    view["nsec"] = t_ns % NS
    view["p"] = polarity


def serialize_event_array_ros1(
    *,
    seq: int,
    stamp_ns: int,
    frame_id: str,
    height: int,
    width: int,
    x: np.ndarray,
    y: np.ndarray,
    t_ns: np.ndarray,
    polarity: np.ndarray,
) -> bytes:
    """ROS1 wire bytes of a dvs_msgs/EventArray (x, y uint16; t_ns int64; polarity 0/1)."""
    fid = frame_id.encode()
    n = len(t_ns)
    head = struct.pack(
        f"<III I{len(fid)}s III",
        seq,
        stamp_ns // NS,
        stamp_ns % NS,
        len(fid),
        fid,
        height,
        width,
        n,
    )
    buf = bytearray(len(head) + 13 * n)
    buf[: len(head)] = head
    _fill(
        np.frombuffer(buf, dtype=_ROS1_EVENT, count=n, offset=len(head)),
        x,
        y,
        np.asarray(t_ns),
        polarity,
    )
    return bytes(buf)


def serialize_event_array_cdr(
    *,
    stamp_ns: int,
    frame_id: str,
    height: int,
    width: int,
    x: np.ndarray,
    y: np.ndarray,
    t_ns: np.ndarray,
    polarity: np.ndarray,
) -> bytes:
    """ROS2 CDR (little endian) bytes of a dvs_msgs/EventArray."""
    fid = frame_id.encode() + b"\x00"
    head = struct.pack(f"<iII{len(fid)}s", stamp_ns // NS, stamp_ns % NS, len(fid), fid)
    head += b"\x00" * (-len(head) % 4)
    n = len(t_ns)
    head += struct.pack("<III", height, width, n)
    body = 0 if n == 0 else 13 + 16 * (n - 1)
    buf = bytearray(len(CDR_LE_HEADER) + len(head) + body + 3)  # slack for the last view
    buf[:4] = CDR_LE_HEADER
    start = 4 + len(head)
    buf[4:start] = head
    t_ns = np.asarray(t_ns)
    if n:
        first = np.frombuffer(buf, dtype=_CDR_FIRST, count=1, offset=start)
        _fill(first, x[:1], y[:1], t_ns[:1], polarity[:1])
        if n > 1:
            rest = np.frombuffer(buf, dtype=_CDR_REST, count=n - 1, offset=start + 14)
            _fill(rest, x[1:], y[1:], t_ns[1:], polarity[1:])
    return bytes(buf[: start + body])


@contextlib.contextmanager
def staged_bag(target: str | Path, flavour: Flavour) -> Iterator[Path]:
    """A path to give BagWriter, moved to `target` only if the block succeeds (else removed).

    A ROS2 bag is staged in a subfolder named like `target`, so that its storage file
    (named after the folder by rosbag2 writers) and metadata carry the final name.
    """
    target = Path(target)
    with atomic_path(target) as tmp:
        if flavour == "ros1":
            yield tmp
            return
        tmp.mkdir()
        inner = tmp / target.name
        yield inner
        for item in sorted(inner.iterdir()):
            item.rename(tmp / item.name)
        inner.rmdir()


class BagWriter:
    """Stream messages into `path`: a .bag file (ros1) or a rosbag2 folder (ros2)."""

    def __init__(
        self,
        path: str | Path,
        flavour: Flavour = "ros1",
        storage: Literal["sqlite3", "mcap"] = "sqlite3",
        *,
        ros1_chunk_bytes: int = 768 * 1024,
        ros2_version: Literal[8, 9] = 9,
    ) -> None:
        self.path = Path(path)
        self.flavour = flavour
        self.typestore = typestore(flavour)
        self._connections: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        if flavour == "ros1":
            self._writer = Ros1Writer(self.path)
            self._writer.chunk_threshold = ros1_chunk_bytes
        elif flavour == "ros2":
            plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
            self._writer = Ros2Writer(self.path, version=ros2_version, storage_plugin=plugin)
        else:
            raise ValueError(f"unknown bag flavour {flavour!r}")

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self._writer.close()
        else:
            self._writer.abort()

    def add_topic(
        self, topic: str, msgtype: str, *, callerid: str | None = None, latching: bool = False
    ) -> None:
        """Register a topic; ROS1 connection headers get `callerid` and `latching` as rosbag record does."""
        if self.flavour == "ros1":
            conn = self._writer.add_connection(
                topic, msgtype, typestore=self.typestore, callerid=callerid, latching=int(latching)
            )
        else:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
        self._connections[topic] = conn
        self._types[topic] = msgtype

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        if self.flavour == "ros1":
            return bytes(self.typestore.serialize_ros1(msg, msgtype))
        return bytes(self.typestore.serialize_cdr(msg, msgtype))

    def write(self, topic: str, msg: Any, time_ns: int) -> None:
        """Serialise a rosbags message object of the topic's type and write it at bag time `time_ns`."""
        self.write_raw(topic, self.serialize(msg, self._types[topic]), time_ns)

    def write_raw(self, topic: str, data: bytes | memoryview, time_ns: int) -> None:
        self._writer.write(self._connections[topic], int(time_ns), data)

    def write_events(
        self,
        topic: str,
        time_ns: int,
        *,
        stamp_ns: int,
        x: np.ndarray,
        y: np.ndarray,
        t_ns: np.ndarray,
        polarity: np.ndarray,
        height: int,
        width: int,
        frame_id: str = "",
        seq: int = 0,
    ) -> None:
        """Write a dvs_msgs/EventArray from arrays (fast path; `seq` exists only in ROS1)."""
        fields = dict(
            stamp_ns=int(stamp_ns),
            frame_id=frame_id,
            height=height,
            width=width,
            x=x,
            y=y,
            t_ns=t_ns,
            polarity=polarity,
        )
        if self.flavour == "ros1":
            data = serialize_event_array_ros1(seq=seq, **fields)
        else:
            data = serialize_event_array_cdr(**fields)
        self.write_raw(topic, data, time_ns)
