"""Open any recording the car or a ROS2 team makes: ROS1 `.bag`, rosbag2 sqlite3 or mcap.

rosbags does the reading. This module adds what extraction needs around it: raw message
bytes per topic (the fast event decoder works on those), deserialisation with the
project's typestore, a fallback for ROS1 bags whose index rosbags rejects, and one-line
`SteerfuseError`s naming the file, topic and time for everything a user can cause.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2 import Reader as Reader2

from steerfuse.bags.ros1_linear import MAGIC, LinearReadError, LinearRos1Reader
from steerfuse.bags.storage_check import (
    locate_mcap_damage,
    mcap_crc_note,
    sqlite_problem,
    storage_files,
)
from steerfuse.bags.types import Flavour, typestore
from steerfuse.errors import SteerfuseError

log = logging.getLogger(__name__)

ROS2_SUFFIXES = (".db3", ".mcap")


@dataclass(frozen=True)
class TopicInfo:
    name: str
    msgtype: str
    count: int
    digest: str  # ROS1 md5 or ROS2 RIHS01 of the writer's definition ("" when unknown)


def _flavour(path: Path) -> Flavour:
    if path.is_dir():
        if not (path / "metadata.yaml").exists():
            raise SteerfuseError("not a ROS bag (a folder without metadata.yaml)", file=str(path))
        return "ros2"
    if path.suffix in ROS2_SUFFIXES:
        return "ros2"
    try:
        with path.open("rb") as fh:
            head = fh.read(len(MAGIC))
    except OSError as exc:
        raise SteerfuseError(f"cannot read ({exc.strerror})", file=str(path)) from None
    if head == MAGIC:
        return "ros1"
    if not head:
        raise SteerfuseError("empty file, not a ROS bag", file=str(path))
    if head.startswith(b"#ROSBAG"):
        raise SteerfuseError(
            f"unsupported ROS1 bag version {head.strip().decode(errors='replace')!r}",
            file=str(path),
        )
    raise SteerfuseError(
        "not a ROS bag (expected a ROS1 .bag, a rosbag2 folder, .db3 or .mcap)", file=str(path)
    )


def _reason(exc: BaseException) -> str:
    text = str(exc).strip() or f"a bare {type(exc).__name__}"
    return text.splitlines()[0]


class Bag:
    """An open recording: its topics, raw messages in bag-time order, deserialisation.

    Use `open_bag(path)`; close with `close()` or a `with` block.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.notes: list[str] = []
        if not self.path.exists():
            raise SteerfuseError("no such bag", file=str(self.path))
        self.flavour: Flavour = _flavour(self.path)
        self.typestore = typestore(self.flavour)
        self._reader: Any = None
        self._linear: LinearRos1Reader | None = None
        self._conns: dict[str, list[Any]] = {}
        self.topics: dict[str, TopicInfo] = {}
        if self.flavour == "ros1":
            self._open_ros1()
        else:
            self._open_ros2()

    # -- opening ---------------------------------------------------------------
    def _open_ros1(self) -> None:
        reader = Reader1(self.path)
        try:
            reader.open()
        except Exception as exc:  # rosbags raises bare AssertionErrors on some old indexes
            first = _reason(exc)
            try:
                self._linear = LinearRos1Reader(self.path)
            except LinearReadError as exc2:
                raise SteerfuseError(
                    f"corrupt or truncated ROS1 bag: {exc2} (rosbags: {first})", file=str(self.path)
                ) from None
            except OSError as exc2:
                raise SteerfuseError(
                    f"cannot read ({exc2.strerror})", file=str(self.path)
                ) from None
            note = (
                f"rosbags could not read the bag index ({first}); read its chunks linearly instead"
            )
            self.notes.append(note)
            log.warning("%s: %s", self.path, note)
            by_topic: dict[str, list] = {}
            for conn in self._linear.connections.values():
                by_topic.setdefault(conn.topic, []).append(conn)
            for topic, conns in by_topic.items():
                self._conns[topic] = conns
                self.topics[topic] = TopicInfo(
                    topic,
                    conns[0].msgtype,
                    sum(self._linear.counts.get(c.id, 0) for c in conns),
                    conns[0].digest,
                )
            return
        self._reader = reader
        self._index_connections(reader)

    def _open_ros2(self) -> None:
        try:
            reader = Reader2(self.path)
            reader.open()
        except Exception as exc:
            raise SteerfuseError(
                f"cannot open ROS2 bag: {_reason(exc)}", file=str(self.path)
            ) from None
        self._reader = reader
        self._index_connections(reader)

    def _index_connections(self, reader: Any) -> None:
        for conn in reader.connections:
            self._conns.setdefault(conn.topic, []).append(conn)
        for topic, conns in self._conns.items():
            self.topics[topic] = TopicInfo(
                topic, conns[0].msgtype, sum(c.msgcount for c in conns), conns[0].digest or ""
            )

    # -- reading ---------------------------------------------------------------
    def messages(
        self, topics: Sequence[str], start: int | None = None, stop: int | None = None
    ) -> Iterator[tuple[str, int, bytes]]:
        """(topic, bag time ns, raw message bytes) for `topics`, in bag-time order.

        `start` / `stop` (bag time, ns) limit the stretch read: start <= time < stop.
        """
        missing = [t for t in topics if t not in self._conns]
        if missing:
            raise SteerfuseError("topic not in bag", file=str(self.path), topic=missing[0])
        last_time: int | None = None
        last_topic: str | None = None
        try:
            if self._linear is not None:
                ids = {c.id: c.topic for t in topics for c in self._conns[t]}
                for conn_id, time_ns, raw in self._linear.messages(set(ids)):
                    if (start is not None and time_ns < start) or (
                        stop is not None and time_ns >= stop
                    ):
                        continue
                    last_time, last_topic = time_ns, ids[conn_id]
                    yield last_topic, time_ns, raw
            else:
                conns = [c for t in topics for c in self._conns[t]]
                stretch = self._reader.messages(connections=conns, start=start, stop=stop)
                for conn, time_ns, raw in stretch:
                    last_time, last_topic = time_ns, conn.topic
                    yield conn.topic, time_ns, raw
        except SteerfuseError:
            raise
        except GeneratorExit:
            raise
        except Exception as exc:
            where = "reading the first message" if last_time is None else "after this message"
            reason = _reason(exc)
            damage = self._mcap_damage()
            if damage:
                reason = f"{damage} (rosbags: {reason})"
            raise SteerfuseError(
                f"corrupt or truncated bag, {where}: {reason}",
                file=str(self.path),
                topic=last_topic,
                time_ns=last_time,
            ) from None

    def _mcap_damage(self) -> str | None:
        """Which mcap chunk is damaged (named by the `mcap` library), for an error message."""
        if self.flavour != "ros2":
            return None
        for f in storage_files(self.path):
            if f.suffix == ".mcap":
                found = locate_mcap_damage(f)
                if found:
                    return f"{f.name}: {found}"
        return None

    def verify_storage(self) -> None:
        """Check what the storage itself can check: sqlite3 integrity, mcap CRC presence.

        mcap chunk CRCs are verified by rosbags as each chunk is read (`messages`); a
        mismatch is reported there, naming the chunk. A ROS1 bag has no checksum: the
        data's invariants (`steerfuse.bags.integrity`) stand in for one.
        """
        if self.flavour != "ros2":
            return
        for f in storage_files(self.path):
            if f.suffix == ".db3":
                problem = sqlite_problem(f)
                if problem:
                    raise SteerfuseError(f"{f.name}: {problem}", file=str(self.path))
            elif f.suffix == ".mcap":
                note = mcap_crc_note(f)
                if note and note not in self.notes:
                    self.notes.append(note)
                    log.warning("%s: %s", self.path, note)

    def first_message(self, topic: str) -> tuple[int, bytes] | None:
        """(bag time, raw bytes) of the first message of `topic`, None if it has none."""
        gen = self.messages([topic])
        try:
            for _, time_ns, raw in gen:
                return time_ns, raw
        finally:
            gen.close()
        return None

    def deserialize(self, raw: bytes, msgtype: str, *, topic: str, time_ns: int) -> Any:
        """A message object through rosbags' (slow, generic, trusted) deserialiser."""
        try:
            if self.flavour == "ros1":
                return self.typestore.deserialize_ros1(raw, msgtype)
            return self.typestore.deserialize_cdr(raw, msgtype)
        except Exception as exc:
            raise SteerfuseError(
                f"cannot decode {msgtype} message: {_reason(exc)}",
                file=str(self.path),
                topic=topic,
                time_ns=time_ns,
            ) from None

    def expected_digest(self, msgtype: str) -> str:
        """The definition hash steerfuse's typestore gives `msgtype` in this bag's flavour."""
        if self.flavour == "ros1":
            return self.typestore.generate_msgdef(msgtype)[1]
        return self.typestore.hash_rihs01(msgtype)

    def close(self) -> None:
        if self._reader is not None:
            reader, self._reader = self._reader, None
            reader.close()

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bag(path: str | Path) -> Bag:
    """Open a ROS1 bag file, a rosbag2 folder, or a bare .db3 / .mcap file."""
    return Bag(path)
