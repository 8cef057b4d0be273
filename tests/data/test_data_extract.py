"""Bags → dataset, end to end, checked pair by pair against independent computations."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
from bagmaker import NS, Packet, short_params, simple_recording, write_bag

from steerfuse.config import Params, Topics
from steerfuse.data import open_dataset
from steerfuse.data.extract import BagInput, extract_dataset
from steerfuse.data.targets import nearest
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import CameraModel, DepthSpec, ScanGeometry, depth_image
from steerfuse.preprocess.events import EventFrameSpec, event_frame
from steerfuse.preprocess.geometry import camera_matrix, lidar_to_optical

BAG_NAME = {"ros1": "run.bag", "sqlite3": "run_sqlite", "mcap": "run_mcap"}


def expected_pairs(rec, params: Params, kept: np.ndarray):
    """Each kept pair's frame, depth pair, steering and stamp, from the recording itself."""
    cal = params.calibration
    rot, trans = lidar_to_optical(cal.camera_in_lidar.xyz_m, cal.camera_in_lidar.rpy_deg)
    if rec.camera_info is not None:
        w, h, k, d = rec.camera_info
    else:
        c = cal.camera
        w, h, k, d = c.width, c.height, camera_matrix(c.fx, c.fy, c.cx, c.cy), c.distortion
    cam = CameraModel(w, h, np.asarray(k), np.asarray(d, float), rot, trans)
    ex = params.extract
    spec = EventFrameSpec(
        w, h, ex.downscale, ex.events.representation, ex.events.time_bins, ex.events.dtype
    )
    dspec = DepthSpec(spec.out_width, spec.out_height, ex.downscale, ex.depth.max_range_m)
    geom = ScanGeometry(rec.angle_min, rec.angle_increment, rec.range_min, rec.range_max)
    x = np.concatenate([p.x for p in rec.packets])
    y = np.concatenate([p.y for p in rec.packets])
    p_ = np.concatenate([p.p for p in rec.packets])
    t = np.concatenate([p.t for p in rec.packets])
    stamps = np.asarray(rec.scan_stamps)
    cmd_t = np.array([c[0] for c in rec.commands])
    cmd_v = np.degrees([c[1] for c in rec.commands])
    steer, _, _ = nearest(cmd_t, cmd_v, stamps[1:], 10**12)
    out = []
    for k_ in kept:
        frame = event_frame(x, y, p_, t, stamps[k_], stamps[k_ + 1], spec)
        depth = np.stack([depth_image(rec.ranges[j], geom, cam, dspec) for j in (k_, k_ + 1)])
        out.append((frame, depth, steer[k_], stamps[k_ + 1]))
    return out


@pytest.mark.parametrize("flavour", ["ros1", "sqlite3", "mcap"])
def test_every_pair_matches_the_recording(tmp_path: Path, params: Params, flavour: str) -> None:
    rec = simple_recording(duration_s=0.5, seed=1)
    bag = write_bag(tmp_path / BAG_NAME[flavour], rec, flavour)
    manifest = extract_dataset([BagInput(bag, "run", "train")], tmp_path / "ds", params)
    seq = manifest["sequences"][0]
    assert seq["flavour"] == ("ros1" if flavour == "ros1" else "ros2")
    n_train, n_val = manifest["splits"]["train"]["pairs"], manifest["splits"]["val"]["pairs"]
    assert n_train > 5 and n_val >= 1 and manifest["splits"]["test"]["pairs"] == 0
    train, val = open_dataset(tmp_path / "ds", "train"), open_dataset(tmp_path / "ds", "val")
    kept = np.concatenate([train.pair_index, val.pair_index])
    assert np.all(np.diff(kept) > 0)
    assert val.pair_index.min() > train.pair_index.max() + 1  # the gap pair in between
    assert seq["dropped"]["val_gap"] == 1
    for i, (frame, depth, steer, stamp) in enumerate(expected_pairs(rec, params, kept)):
        ds, j = (train, i) if i < len(train) else (val, i - len(train))
        events_raw, depth_raw = ds.raw(j)
        np.testing.assert_array_equal(events_raw, frame)
        np.testing.assert_array_equal(depth_raw, depth)
        item = ds[j]
        assert item["steering"] == pytest.approx(steer, abs=1e-4)
        assert item["t_ns"] == stamp
        assert item["sequence"] == "run"
    assert seq["events"]["late"] == 0 and seq["events"]["unsorted_packets"] == 0


def test_items_and_loader_contract(tmp_path: Path, params: Params) -> None:
    bag = write_bag(tmp_path / "a.bag", simple_recording(duration_s=0.4), "ros1")
    extract_dataset([BagInput(bag, "a", "train")], tmp_path / "ds", params)
    ds = open_dataset(tmp_path / "ds", "train")
    item = ds[0]
    assert set(item) == {"depth", "events", "steering", "t_ns", "sequence"}
    assert item["depth"].dtype == np.float32 and item["depth"].shape == (2, 260, 346)
    assert item["events"].dtype == np.float32 and item["events"].shape == (3, 260, 346)
    assert isinstance(item["steering"], float) and isinstance(item["t_ns"], int)
    assert item["depth"].min() >= 0 and item["depth"].max() <= 1
    assert 0 <= item["events"][2].max() < 1  # the time surface, scaled
    assert ds[-1]["t_ns"] == ds[len(ds) - 1]["t_ns"]
    with pytest.raises(IndexError):
        ds[len(ds)]
    # cheap in worker processes: pickling carries no array data and no open memmap
    ds[1]
    blob = pickle.dumps(ds)
    assert len(blob) < 50_000
    clone = pickle.loads(blob)
    np.testing.assert_array_equal(clone[1]["events"], ds[1]["events"])
    assert isinstance(np.load(tmp_path / "ds/train/events.npy", mmap_mode="r"), np.memmap)


def test_splits_by_bag_and_manifest(tmp_path: Path, params: Params) -> None:
    a = write_bag(tmp_path / "a.bag", simple_recording(duration_s=0.5, seed=1), "ros1")
    b = write_bag(tmp_path / "b_mcap", simple_recording(duration_s=0.5, seed=2), "mcap")
    c = write_bag(tmp_path / "c.bag", simple_recording(duration_s=0.4, seed=3), "ros1")
    inputs = [BagInput(a, "a", "train"), BagInput(b, "b", "train"), BagInput(c, "c", "test")]
    m = extract_dataset(inputs, tmp_path / "ds", params)
    assert m["splits"]["train"]["by_sequence"].keys() == {"a", "b"}
    assert m["splits"]["val"]["by_sequence"].keys() == {"a", "b"}
    assert m["splits"]["test"]["by_sequence"].keys() == {"c"}
    test = open_dataset(tmp_path / "ds", "test")
    assert {test[i]["sequence"] for i in range(len(test))} == {"c"}
    # within a split, pairs of one bag are contiguous and never mix with another bag
    train = open_dataset(tmp_path / "ds", "train")
    seqs = train.sequence_index.tolist()
    assert seqs == sorted(seqs)
    for name, path in (("a", a), ("c", c)):
        entry = next(s for s in m["sequences"] if s["name"] == name)
        assert entry["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert len(next(s for s in m["sequences"] if s["name"] == "b")["sha256"]) == 64
    on_disk = json.loads((tmp_path / "ds/manifest.json").read_text())
    assert on_disk["steerfuse_version"] and on_disk["resolution"]["width"] == 346
    assert on_disk["events"]["channels"] == ["on_count", "off_count", "time_surface"]
    assert on_disk["sequences"][0]["calibration"]["source"] == "params"
    assert on_disk["params"]["extract"]["splits"]["val_fraction"] == 0.15
    total = sum(on_disk["splits"][s]["pairs"] for s in ("train", "val", "test"))
    assert total == sum(sum(s["pairs"].values()) for s in on_disk["sequences"])


def test_cleansing_drops_idle_start_and_end(tmp_path: Path, params: Params) -> None:
    rec = simple_recording(duration_s=1.0, moving_from_s=0.3, moving_until_s=0.7)
    bag = write_bag(tmp_path / "idle.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "idle", "test")], tmp_path / "ds", params)
    seq = m["sequences"][0]
    assert seq["speed_source"] == "odom"
    test = open_dataset(tmp_path / "ds", "test")
    stamps = np.asarray(rec.scan_stamps)
    first = stamps[test.pair_index]
    # odometry moves from 0.298 s (first sample >= 0.3 s, stamped 3 ms late); 0.05 s trims
    assert first.min() >= stamps[0] + 0.3 * NS and test.t_ns.max() <= stamps[0] + 0.7 * NS
    dropped = seq["dropped"]
    assert dropped["idle_start"] >= 13 and dropped["idle_end"] >= 12
    assert (
        dropped["idle_start"] + dropped["idle_end"] + len(test) == seq["counts"]["candidate_pairs"]
    )


def test_commanded_speed_when_there_is_no_odometry(tmp_path: Path, params: Params) -> None:
    rec = simple_recording(duration_s=1.0, moving_from_s=0.3, with_odom=False)
    bag = write_bag(tmp_path / "cmd.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "cmd", "test")], tmp_path / "ds", params)
    assert m["sequences"][0]["speed_source"] == "command"
    assert m["sequences"][0]["dropped"]["idle_start"] >= 13


def test_target_tolerance_drops_pairs(tmp_path: Path) -> None:
    rec = simple_recording(duration_s=0.5)
    # a 100 ms hole in the commands: scans inside it have no command within 20 ms
    hole = (rec.scan_stamps[0] + 200_000_000, rec.scan_stamps[0] + 300_000_000)
    rec.commands = [c for c in rec.commands if not hole[0] <= c[0] <= hole[1]]
    bag = write_bag(tmp_path / "hole.bag", rec, "ros1")
    params = short_params(
        pairing=dataclasses.replace(short_params().extract.pairing, target_tolerance_s=0.02)
    )
    m = extract_dataset([BagInput(bag, "hole", "test")], tmp_path / "ds", params)
    # commands remain at 195 and 305 ms: second scans at 225, 250, 275 ms are > 20 ms away
    assert m["sequences"][0]["dropped"]["no_target"] == 3
    t = open_dataset(tmp_path / "ds", "test").t_ns - rec.scan_stamps[0]
    assert not np.any((t > 215_000_000) & (t < 285_000_000))


def test_camera_info_calibration_is_used(tmp_path: Path, params: Params) -> None:
    rec = simple_recording(duration_s=0.4)
    k = camera_matrix(200.0, 200.0, 170.0, 120.0)
    rec.camera_info = (346, 260, k, [0.0, 0.0, 0.0, 0.0, 0.0])
    bag = write_bag(tmp_path / "cal.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "cal", "test")], tmp_path / "ds", params)
    cal = m["sequences"][0]["calibration"]
    assert cal["source"] == "camera_info" and cal["K"][0][0] == 200.0
    ds = open_dataset(tmp_path / "ds", "test")
    kept = ds.pair_index
    _frame, depth, _, _ = expected_pairs(rec, params, kept[:1])[0]
    np.testing.assert_array_equal(ds.raw(0)[1], depth)


def test_topic_fallback_and_servo_steering(tmp_path: Path, params: Params) -> None:
    """Another car's names: the only EventArray topic is used, steering from the servo."""
    rec = simple_recording(duration_s=0.4)
    gain, offset = -1.1, 0.495
    rec.servo = [(c[0] + 500_000, gain * c[1] + offset) for c in rec.commands]
    topics = Topics(events="/camera/events")
    bag = write_bag(tmp_path / "other.bag", rec, "ros1", topics=topics, skip=(topics.ackermann,))
    m = extract_dataset([BagInput(bag, "other", "test")], tmp_path / "ds", params)
    seq = m["sequences"][0]
    assert seq["topics"]["events"] == "/camera/events"
    assert any("/camera/events" in n and "/dvs/events" in n for n in seq["notes"])
    assert seq["steering_source"] == "servo"
    assert seq["speed_source"] == "odom"
    ds = open_dataset(tmp_path / "ds", "test")
    stamps = np.asarray(rec.scan_stamps)
    servo_t = np.array([s[0] for s in rec.servo])
    servo_deg = np.degrees((np.array([s[1] for s in rec.servo]) - offset) / gain)
    want, _, _ = nearest(servo_t, servo_deg, stamps[ds.pair_index + 1], 10**12)
    np.testing.assert_allclose(ds.steering_deg, want, atol=1e-4)


def test_zero_stamps_fall_back_to_bag_time(tmp_path: Path, params: Params) -> None:
    rec = simple_recording(duration_s=0.4)
    bag_times = [s + rec.scan_latency for s in rec.scan_stamps]
    rec.scan_bag_times = bag_times
    rec.scan_stamps = [0] * len(bag_times)
    bag = write_bag(tmp_path / "zero.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "zero", "test")], tmp_path / "ds", params)
    seq = m["sequences"][0]
    assert seq["counts"]["zero_stamps"] == len(bag_times)
    assert any("zero header stamp" in n for n in seq["notes"])
    ds = open_dataset(tmp_path / "ds", "test")
    assert set(ds.t_ns.tolist()) <= set(bag_times)


def test_late_packets_within_the_horizon(tmp_path: Path, params: Params) -> None:
    """Event packets logged 200 ms after their events: bag order is not stamp order."""
    rec = simple_recording(duration_s=0.5, seed=4)
    for p in rec.packets:
        p.bag_time += 200_000_000
    bag = write_bag(tmp_path / "late.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "late", "test")], tmp_path / "ds", params)
    assert m["sequences"][0]["events"]["late"] == 0
    ds = open_dataset(tmp_path / "ds", "test")
    want = expected_pairs(rec, params, ds.pair_index)
    for i, (frame, _, _, _) in enumerate(want):
        np.testing.assert_array_equal(ds.raw(i)[0], frame)
    # a horizon shorter than the delay: all events late, and the error says what to change
    short = short_params(
        pairing=dataclasses.replace(params.extract.pairing, reorder_horizon_s=0.05)
    )
    with pytest.raises(SteerfuseError, match="reorder_horizon_s"):
        extract_dataset([BagInput(bag, "late", "test")], tmp_path / "ds2", short)
    assert not (tmp_path / "ds2").exists()


def test_some_late_packets_are_counted_not_misplaced(tmp_path: Path) -> None:
    rec = simple_recording(duration_s=0.5, seed=5)
    for p in rec.packets[::4]:
        p.bag_time += 300_000_000
    bag = write_bag(tmp_path / "late.bag", rec, "ros1")
    params = short_params(
        pairing=dataclasses.replace(short_params().extract.pairing, reorder_horizon_s=0.05)
    )
    m = extract_dataset([BagInput(bag, "late", "test")], tmp_path / "ds", params)
    ev = m["sequences"][0]["events"]
    assert ev["late"] > 0
    assert ev["used"] + ev["late"] + ev["in_dropped_pairs"] + ev["outside_scans"] == ev["events"]


def test_downscaled_counts_representation(tmp_path: Path) -> None:
    params = short_params(downscale=2)
    params = dataclasses.replace(
        params,
        extract=dataclasses.replace(
            params.extract,
            events=dataclasses.replace(params.extract.events, representation="counts"),
        ),
    )
    rec = simple_recording(duration_s=0.4)
    bag = write_bag(tmp_path / "ds2.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "d", "test")], tmp_path / "ds", params)
    assert (m["resolution"]["width"], m["resolution"]["height"]) == (173, 130)
    ds = open_dataset(tmp_path / "ds", "test")
    item = ds[0]
    assert item["events"].shape == (2, 130, 173) and item["depth"].shape == (2, 130, 173)
    frame, depth, _, _ = expected_pairs(rec, params, ds.pair_index[:1])[0]
    np.testing.assert_array_equal(ds.raw(0)[0], frame)
    np.testing.assert_array_equal(ds.raw(0)[1], depth)


def test_recoverable_problems_are_counted(tmp_path: Path, params: Params) -> None:
    """NaN/inf beams and a few empty event windows: reported, the dataset is written."""
    rec = simple_recording(duration_s=0.5)
    for r in rec.ranges:
        r[::10] = np.nan
        r[5::10] = np.inf
    t0 = rec.scan_stamps[0]
    gap = (t0 + 200_000_000, t0 + 260_000_000)
    for p in rec.packets:
        keep = (p.t < gap[0]) | (p.t >= gap[1])
        p.x, p.y, p.t, p.p = p.x[keep], p.y[keep], p.t[keep], p.p[keep]
    rec.packets.append(
        Packet(
            rec.packets[-1].bag_time + 1,
            rec.packets[-1].stamp,
            *(np.zeros(0, d) for d in (np.uint16, np.uint16, np.int64, np.uint8)),
        )
    )
    bag = write_bag(tmp_path / "nan.bag", rec, "ros1")
    m = extract_dataset([BagInput(bag, "nan", "test")], tmp_path / "ds", params)
    d = m["sequences"][0]["depth"]
    assert d["nonfinite_beams"] >= 2 * (1081 // 10) * 10
    assert 1 <= d["empty_windows"] <= 3
    assert m["sequences"][0]["events"]["empty_packets"] >= 2  # ours and one the gap emptied


def test_worker_processes_write_the_same_dataset(tmp_path: Path) -> None:
    """Two shares of one bag in two processes: byte-identical arrays, the same counts."""
    rec = simple_recording(duration_s=2.0, events_per_packet=200, seed=6)
    for p in rec.packets[::3]:
        p.bag_time += 100_000_000  # bag order is not stamp order around the share border
    bag = write_bag(tmp_path / "two.bag", rec, "ros1")
    one = extract_dataset([BagInput(bag, "two", "test")], tmp_path / "one", short_params())
    two = extract_dataset([BagInput(bag, "two", "test")], tmp_path / "two", short_params(workers=2))
    assert two["sequences"][0]["shares"] == 2 and one["sequences"][0]["shares"] == 1
    for name in ("events", "depth", "ranges", "steering", "t_ns", "sequence", "pair"):
        a = np.load(tmp_path / f"one/test/{name}.npy")
        b = np.load(tmp_path / f"two/test/{name}.npy")
        np.testing.assert_array_equal(a, b, err_msg=name)
    ev1, ev2 = one["sequences"][0]["events"], two["sequences"][0]["events"]
    for key in ("events", "used", "late", "in_dropped_pairs", "outside_scans", "off_sensor"):
        assert ev1[key] == ev2[key], key
    assert ev1["events"] == sum(len(p.t) for p in rec.packets)
    assert one["sequences"][0]["depth"] == {
        **two["sequences"][0]["depth"],
        "max_open_windows": one["sequences"][0]["depth"]["max_open_windows"],
    }
