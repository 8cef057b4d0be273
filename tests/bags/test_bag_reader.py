"""The bag reader: ROS1, rosbag2 sqlite3 and mcap, the linear fallback, damaged files."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2 import Reader as Reader2

from steerfuse.bags.reader import open_bag
from steerfuse.bags.ros1_linear import LinearRos1Reader
from steerfuse.bags.types import LASER_SCAN
from steerfuse.errors import SteerfuseError


def _rosbags_messages(path: Path, flavour: str):
    reader = Reader1(path) if flavour == "ros1" else Reader2(path)
    with reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def _top_records(data: bytes):
    """(offset, header fields, data offset, data length) of the top-level records."""
    pos = 13
    while pos < len(data):
        (hlen,) = struct.unpack_from("<I", data, pos)
        fields, q = {}, pos + 4
        while q < pos + 4 + hlen:
            (flen,) = struct.unpack_from("<I", data, q)
            name, _, value = data[q + 4 : q + 4 + flen].partition(b"=")
            fields[name] = value
            q += 4 + flen
        (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
        yield pos, fields, pos + 8 + hlen, dlen
        pos += 8 + hlen + dlen


@pytest.mark.parametrize("flavour", ["ros1", "sqlite3", "mcap"])
def test_raw_messages_equal_rosbags(small_bag, flavour: str) -> None:
    path = small_bag(flavour)
    with open_bag(path) as bag:
        assert bag.flavour == ("ros1" if flavour == "ros1" else "ros2")
        assert set(bag.topics) == {"/scan", "/dvs/events"}
        assert bag.topics["/scan"].count == 6
        assert bag.topics["/scan"].msgtype == LASER_SCAN
        ours = [(t, time, bytes(raw)) for t, time, raw in bag.messages(["/scan", "/dvs/events"])]
        assert bag.notes == []
    assert ours == _rosbags_messages(path, flavour)


def test_single_topic_and_first_message(small_bag) -> None:
    path = small_bag("ros1")
    with open_bag(path) as bag:
        scans = list(bag.messages(["/scan"]))
        assert [t for t, _, _ in scans] == ["/scan"] * 6
        time_ns, _raw = bag.first_message("/dvs/events")
        assert time_ns == scans[0][1] + 1_000_000
        msg = bag.deserialize(scans[0][2], LASER_SCAN, topic="/scan", time_ns=scans[0][1])
        assert len(msg.ranges) == 5


def test_linear_reader_equals_rosbags_on_a_healthy_bag(small_bag) -> None:
    path = small_bag("ros1")
    linear = LinearRos1Reader(path)
    topics = {c.id: c.topic for c in linear.connections.values()}
    got = [(topics[c], t, bytes(raw)) for c, t, raw in linear.messages(set(topics))]
    assert got == _rosbags_messages(path, "ros1")
    assert sorted(linear.counts.values()) == [6, 6]


def test_unindexed_bag_is_read_linearly(small_bag, tmp_path: Path) -> None:
    """A recording killed before its index was written: rosbags refuses, we read the chunks."""
    path = small_bag("ros1")
    data = bytearray(path.read_bytes())
    _, fields, _, _ = next(_top_records(bytes(data)))
    (index_pos,) = struct.unpack("<Q", fields[b"index_pos"])
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)
    broken = tmp_path / "unindexed.bag"
    broken.write_bytes(bytes(data[:index_pos]))
    with pytest.raises(Exception):  # noqa: B017 - whatever rosbags raises
        Reader1(broken).open()
    with open_bag(broken) as bag:
        assert any("linearly" in n for n in bag.notes)
        got = [(t, time, bytes(raw)) for t, time, raw in bag.messages(["/scan", "/dvs/events"])]
    assert sorted(got) == sorted(_rosbags_messages(path, "ros1"))


def test_old_index_records_are_read_linearly(small_bag, tmp_path: Path) -> None:
    """Index-data records whose length disagrees with their count (as old recorders wrote)."""
    path = small_bag("ros1")
    data = bytearray(path.read_bytes())
    patched = 0
    for _, fields, dpos, dlen in list(_top_records(bytes(data))):
        if fields.get(b"op") == b"\x04":
            (count,) = struct.unpack("<I", fields[b"count"])
            assert dlen == 12 * count
            struct.pack_into("<I", data, dpos - 4, 20 * count)
            patched += 1
    assert patched
    old = tmp_path / "old.bag"
    old.write_bytes(bytes(data))
    with pytest.raises(AssertionError):
        Reader1(old).open()
    with open_bag(old) as bag:
        assert bag.topics["/scan"].count == 6
        assert any("AssertionError" in n for n in bag.notes)
        got = [(t, time, bytes(raw)) for t, time, raw in bag.messages(["/scan", "/dvs/events"])]
    assert got == _rosbags_messages(path, "ros1")


def test_truncated_bag_is_one_clear_error(small_bag, tmp_path: Path) -> None:
    path = small_bag("ros1")
    data = path.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(SteerfuseError) as info, open_bag(cut) as bag:
        list(bag.messages(list(bag.topics)))
    msg = str(info.value)
    assert str(cut) in msg and "truncated" in msg and "\n" not in msg


def test_corrupt_chunk_is_one_clear_error(small_bag, tmp_path: Path) -> None:
    """Garbage in the middle of a chunk: the reader names the file and stops."""
    path = small_bag("ros1")
    data = bytearray(path.read_bytes())
    for _, fields, dpos, dlen in _top_records(bytes(data)):
        if fields.get(b"op") == b"\x05":
            data[dpos + dlen // 3 : dpos + dlen] = b"\xff" * (dlen - dlen // 3)
            break
    bad = tmp_path / "corrupt.bag"
    bad.write_bytes(bytes(data))
    with pytest.raises(SteerfuseError) as info, open_bag(bad) as bag:
        for topic, time_ns, raw in bag.messages(["/scan", "/dvs/events"]):
            if topic == "/scan":
                bag.deserialize(raw, LASER_SCAN, topic=topic, time_ns=time_ns)
    assert str(bad) in str(info.value)


@pytest.mark.parametrize(
    ("name", "content", "expect"),
    [
        ("notes.bag", b"hello, I am text\n" * 10, "not a ROS bag"),
        ("empty.bag", b"", "empty"),
        ("v1.bag", b"#ROSBAG V1.2\n" + bytes(100), "version"),
        ("photo.png", b"\x89PNG\r\n\x1a\n" + bytes(64), "not a ROS bag"),
    ],
)
def test_not_a_bag(tmp_path: Path, name: str, content: bytes, expect: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(SteerfuseError) as info:
        open_bag(path)
    assert expect in str(info.value) and str(path) in str(info.value)


def test_folder_without_metadata_and_missing_path(tmp_path: Path) -> None:
    (tmp_path / "folder").mkdir()
    with pytest.raises(SteerfuseError, match=r"metadata\.yaml"):
        open_bag(tmp_path / "folder")
    with pytest.raises(SteerfuseError, match="no such bag"):
        open_bag(tmp_path / "absent.bag")


def test_damaged_sqlite_is_one_clear_error(small_bag) -> None:
    path = small_bag("sqlite3")
    db = next(path.glob("*.db3"))
    db.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(SteerfuseError) as info, open_bag(path) as bag:
        list(bag.messages(["/scan"]))
    assert str(path) in str(info.value)


# -- the real recordings (skipped where ../shared is absent) ---------------------------


@pytest.mark.realbags
def test_real_hokuyo_bag_scans_are_read(real_bags: Path) -> None:
    path = real_bags / "hokuyo_demo.bag"
    with pytest.raises(AssertionError):  # the premise: rosbags alone cannot open it
        Reader1(path).open()
    with open_bag(path) as bag:
        assert bag.topics["/scan"].count == 360
        assert any("AssertionError" in n for n in bag.notes)
        scans = [
            bag.deserialize(raw, LASER_SCAN, topic=t, time_ns=tn)
            for t, tn, raw in bag.messages(["/scan"])
        ]
    assert len(scans) == 360
    assert {len(s.ranges) for s in scans} == {681}
    assert scans[0].header.frame_id == "/laser"
    assert abs(scans[0].angle_max - 2.0862) < 1e-3
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in scans]
    assert np.all(np.diff(stamps) > 0) and 35 < stamps[-1] - stamps[0] < 36.5
    finite = np.concatenate([np.asarray(s.ranges) for s in scans])
    finite = finite[np.isfinite(finite)]
    assert finite.min() >= 0.0 and finite.max() <= 5.7


@pytest.mark.realbags
@pytest.mark.parametrize("name", ["prophesee_evt3.bag", "prophesee_evt3_ros2"])
def test_real_event_packet_bags_open(real_bags: Path, name: str) -> None:
    with open_bag(real_bags / name) as bag:
        info = bag.topics["/event_camera/events"]
        assert info.msgtype == "event_camera_msgs/msg/EventPacket"
        assert info.count == 517
        assert bag.expected_digest(info.msgtype) == info.digest
        assert sum(1 for _ in bag.messages(["/event_camera/events"])) == 517
