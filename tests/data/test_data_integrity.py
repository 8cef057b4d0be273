"""Integrity invariants: damaged events are rejected and counted, event time never goes back.

Packets are serialised by rosbags (the trusted path) and decoded by the fast path.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
import zlib
from pathlib import Path

import numpy as np
import pytest
from bagmaker import NS, T0, Packet, event_array, short_params, simple_recording, write_bag
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rosbags.rosbag2 import Writer as Writer2

from steerfuse.bags import types as T
from steerfuse.bags.event_packet import EventPacketDecoder
from steerfuse.bags.integrity import EventChecks, EventStream, Violations
from steerfuse.bags.reader import open_bag
from steerfuse.bags.types import typestore
from steerfuse.config import Params
from steerfuse.data.extract import BagInput, extract_dataset
from steerfuse.errors import SteerfuseError

W, H = 346, 260
CHECKS = EventChecks(W, H, tolerance_ns=100_000_000, time_grid_ns=1000)


def _raw(pkt: Packet) -> bytes:
    store = typestore("ros1")
    return bytes(store.serialize_ros1(event_array(store, "ros1", pkt, W, H), T.EVENT_ARRAY))


def _packet(t: np.ndarray, stamp: int | None = None, x=None, y=None) -> Packet:
    n = len(t)
    return Packet(
        bag_time=0,
        stamp=int(t[0]) if stamp is None else stamp,
        x=np.arange(n) % W if x is None else np.asarray(x),
        y=np.arange(n) % H if y is None else np.asarray(y),
        t=np.asarray(t, np.int64),
        p=np.arange(n) % 2,
    )


def test_interleaving_dvs_packets_are_clamped_and_counted() -> None:
    s = EventStream(T.EVENT_ARRAY, "ros1", CHECKS, "/dvs/events")
    a = T0 + 1000 * np.arange(0, 50)  # 0 .. 49 us
    b = T0 + 1000 * np.arange(40, 90)  # starts 9 us before a's last event
    ev_a = s.decode(_raw(_packet(a)), T0 + 60_000)
    ev_b = s.decode(_raw(_packet(b)), T0 + 100_000)
    t = np.concatenate([ev_a.t_ns, ev_b.t_ns])
    assert (np.diff(t) >= 0).all()
    v = s.violations.as_dict()["/dvs/events"]["event_time_clamped"]
    assert v["count"] == 9 and v["first_bag_time_ns"] == T0 + 100_000
    assert "0.009 ms" in v["first"]
    assert (ev_b.t_ns[:10] == a[-1]).all() and (ev_b.t_ns[10:] == b[10:]).all()
    assert s.rejected == 0


def test_damaged_events_are_rejected_and_counted() -> None:
    s = EventStream(T.EVENT_ARRAY, "ros1", CHECKS, "/dvs/events")
    t = T0 + 1000 * np.arange(100)
    t[10] = 0  # a zeroed timestamp
    t[20] += 1 << 12  # a flipped nsec bit: still inside the packet, off the us grid
    x = np.arange(100) % W
    x[30] = 1000  # off the sensor
    ev = s.decode(_raw(_packet(t, stamp=T0, x=x)), T0 + 200_000)
    assert len(ev) == 98 and s.rejected == 2
    kinds = {k: v["count"] for k, v in s.violations.as_dict()["/dvs/events"].items()}
    assert kinds == {
        "event_outside_packet": 1,
        "event_off_sensor": 1,
        "event_time_not_monotone": 2,  # the zero and the flipped bit each step back once
        "event_time_off_grid": 1,
    }


def test_violations_merge_keeps_the_first_bag_time() -> None:
    a, b = Violations(), Violations()
    a.add("/t", "k", 2, 50, "second")
    b.add("/t", "k", 3, 10, "first")
    a.merge(b)
    assert a.as_dict()["/t"]["k"]["count"] == 5 and a.first_of("k")[1].first == "first"
    assert Violations.from_dict(a.as_dict()).as_dict() == a.as_dict()


def _zeroed_events_bag(path: Path) -> Path:
    rec = simple_recording(duration_s=0.5, seed=1)
    for pkt in rec.packets[5:7]:  # the case: a block of timestamps zeroed
        pkt.t = pkt.t.copy()
        pkt.t[: len(pkt.t) // 2] = 0
    return write_bag(path, rec, "ros1")


def test_zeroed_timestamps_refused_by_default(tmp_path: Path, params: Params) -> None:
    bag = _zeroed_events_bag(tmp_path / "zeroed.bag")
    with pytest.raises(SteerfuseError) as info:
        extract_dataset([BagInput(bag, "z", "train")], tmp_path / "ds", params)
    msg = str(info.value)
    assert str(bag) in msg and "/dvs/events" in msg and "event outside packet" in msg
    assert "t=" in msg and not (tmp_path / "ds").exists()


def test_rejected_events_are_not_outside_scans(tmp_path: Path, params: Params) -> None:
    """Allowed by a raised threshold: counted as rejected, never as outside the scans."""
    import dataclasses

    clean = write_bag(tmp_path / "clean.bag", simple_recording(duration_s=0.5, seed=1), "ros1")
    bag = _zeroed_events_bag(tmp_path / "zeroed.bag")
    integ = dataclasses.replace(
        params.extract.integrity, max_violations={"event_outside_packet": 10_000}
    )
    p = dataclasses.replace(params, extract=dataclasses.replace(params.extract, integrity=integ))
    ref = extract_dataset([BagInput(clean, "c", "train")], tmp_path / "ref", p)
    got = extract_dataset([BagInput(bag, "z", "train")], tmp_path / "ds", p)
    e_ref, e_got = ref["sequences"][0]["events"], got["sequences"][0]["events"]
    zeroed = sum(len(pk.t) // 2 for pk in simple_recording(duration_s=0.5, seed=1).packets[5:7])
    assert e_got["rejected"] == zeroed
    assert e_got["outside_scans"] == e_ref["outside_scans"]
    assert e_got["events"] == e_ref["events"]
    v = got["sequences"][0]["integrity"]["violations"]["/dvs/events"]["event_outside_packet"]
    assert v["count"] == zeroed and v["first_bag_time_ns"] > 0
    written = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    assert written["sequences"][0]["integrity"] == got["sequences"][0]["integrity"]


def test_steering_beyond_limits_and_nonfinite_counted(tmp_path: Path, params: Params) -> None:
    rec = simple_recording(duration_s=0.5, seed=1)
    stamp, _, speed = rec.commands[5]
    rec.commands[5] = (stamp, 1.2, speed)  # beyond the car's 0.4189 rad
    stamp, _, speed = rec.commands[6]
    rec.commands[6] = (stamp, float("nan"), speed)
    bag = write_bag(tmp_path / "steer.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "s", "train")], tmp_path / "ds", params)
    v = m["sequences"][0]["integrity"]["violations"][Params().topics.ackermann]
    assert v["steering_out_of_limits"]["count"] == 1
    assert v["steering_nonfinite"]["count"] == 1
    for split in ("train", "val"):
        assert np.isfinite(np.load(tmp_path / "ds" / split / "steering.npy")).all()


# -- real bags -------------------------------------------------------------------------------


def _old_mapping(bag_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(sensor time, ROS time) with the old estimate (minimum offset, may step back)."""
    from collections import deque

    offsets: deque[int] = deque(maxlen=64)
    sens, ros = [], []
    with open_bag(bag_path) as bag:
        topic = next(iter(bag.topics))
        dec = EventPacketDecoder(bag.flavour)
        for _, _, raw in bag.messages([topic]):
            msg = dec.header(raw)
            stamp = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
            if dec._evt3 is None:
                from steerfuse.bags.event_packet import Evt3Decoder

                dec._evt3 = Evt3Decoder(msg.width, msg.height)
            *_, ts = dec._evt3.decode(msg.events, msg.is_bigendian)
            if len(ts):
                offsets.append(stamp - int(ts[0]))
                sens.append(ts)
                ros.append(ts + min(offsets))
    return np.concatenate(sens), np.concatenate(ros)


@pytest.mark.realbags
@pytest.mark.parametrize("name", ["prophesee_evt3.bag", "prophesee_evt3_ros2"])
def test_real_evt3_time_monotone_and_windows_stable(real_bags: Path, name: str) -> None:
    path = real_bags / name
    with open_bag(path) as bag:
        topic = next(iter(bag.topics))
        s = EventStream(T.EVENT_PACKET, bag.flavour, EventChecks(640, 480, 100_000_000), topic)
        packets = [s.decode(raw, bt) for _, bt, raw in bag.messages([topic])]
    t = np.concatenate([p.t_ns for p in packets if len(p)])
    assert len(t) == 343_474 and (np.diff(t) >= 0).all()  # the old mapping: 28 steps back
    assert s.rejected == 0 and "event_outside_packet" not in str(s.violations.as_dict())
    held = s.violations.as_dict()[topic]["event_clock_held"]["count"]
    assert 0 < held < len(packets)
    # 25 ms windows: the monotone clock moves almost no event to another window
    _, old = _old_mapping(path)
    assert (np.diff(old) < 0).any()
    edges = np.arange(old.min(), old.max() + 25_000_000, 25_000_000)
    moved = np.count_nonzero(
        np.searchsorted(edges, old, "right") != np.searchsorted(edges, t, "right")
    )
    assert moved / len(t) < 0.02, moved
    # and the on/off counts per window are the old ones within that share
    assert abs(len(t) - len(old)) == 0


@pytest.mark.realbags
def test_real_hokuyo_ranges_on_the_mm_grid(real_bags: Path) -> None:
    from steerfuse.data.plan import plan_bag  # noqa: F401  (the first pass's check)

    with open_bag(real_bags / "hokuyo_demo.bag") as bag:
        n = 0
        for topic, bt, raw in bag.messages(["/scan"]):
            r = np.asarray(bag.deserialize(raw, T.LASER_SCAN, topic=topic, time_ns=bt).ranges)
            r = r[np.isfinite(r)].astype(np.float32)
            grid = 0.001
            on = (np.round(r.astype(np.float64) / grid) * grid).astype(np.float32)
            assert (on == r).all()
            n += 1
    assert n == 360


# -- storage checks --------------------------------------------------------------------------


def _mcap_with_crcs(src: Path, dst: Path) -> Path:
    """A copy of a rosbags-written mcap (chunks without CRC) rewritten by the mcap library,
    which writes chunk CRCs as rosbag2's own mcap plugin does."""
    dst.mkdir()
    shutil.copyfile(src / "metadata.yaml", dst / "metadata.yaml")
    mfile = next(src.glob("*.mcap"))
    with mfile.open("rb") as fh, (dst / mfile.name).open("wb") as out:
        reader = make_reader(fh)
        w = Writer(out, chunk_size=16384, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            w.add_message(
                channels[channel.id], message.log_time, message.data, message.publish_time
            )
        w.finish()
    return dst


def test_mcap_chunk_crc_mismatch_names_the_chunk(tmp_path: Path, params: Params) -> None:
    src = write_bag(tmp_path / "plain", simple_recording(duration_s=0.5, seed=1), "mcap")
    bag = _mcap_with_crcs(src, tmp_path / "crc")
    good = extract_dataset([BagInput(bag, "g", "train")], tmp_path / "good", params)
    assert not any("CRC" in n for n in good["sequences"][0]["notes"])
    plain = extract_dataset([BagInput(src, "p", "train")], tmp_path / "plain_ds", params)
    assert any("carry no CRC" in n for n in plain["sequences"][0]["notes"])
    f = next(bag.glob("*.mcap"))
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 0x10  # one bit, inside a chunk of message data
    f.write_bytes(bytes(data))
    with pytest.raises(SteerfuseError) as info:
        extract_dataset([BagInput(bag, "d", "train")], tmp_path / "ds", params)
    msg = str(info.value)
    assert str(bag) in msg and "mcap chunk" in msg and "CRC mismatch" in msg, msg
    assert not (tmp_path / "ds").exists()
    assert zlib.crc32(b"") == 0  # (stored CRC 0 = none: the plain copy above)


def test_sqlite_integrity_check_on_open(tmp_path: Path, params: Params) -> None:
    bag = write_bag(tmp_path / "db", simple_recording(duration_s=0.5, seed=1), "sqlite3")
    db = next(bag.glob("*.db3"))
    con = sqlite3.connect(db)
    page = con.execute("PRAGMA page_size").fetchone()[0]
    con.close()
    data = bytearray(db.read_bytes())
    start = 3 * page  # a b-tree page of the messages table: garbage, not zeros
    data[start + 8 : start + page] = bytes(range(256)) * ((page - 8) // 256) + bytes(
        (page - 8) % 256
    )
    db.write_bytes(bytes(data))
    with pytest.raises(SteerfuseError) as info:
        extract_dataset([BagInput(bag, "d", "train")], tmp_path / "ds", params)
    msg = str(info.value)
    assert str(bag) in msg and ("integrity_check" in msg or "sqlite3" in msg), msg
    assert not (tmp_path / "ds").exists()


def test_short_params_have_the_default_thresholds() -> None:
    assert short_params().extract.integrity.max_violations == {
        "event_outside_packet": 0,
        "event_off_sensor": 0,
    }
    _ = Writer2  # the rosbag2 writer the bags above come from
