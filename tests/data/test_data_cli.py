"""`steerfuse extract / inspect / preview` through the CLI, bad input included."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest
from bagmaker import NS, simple_recording, write_bag

from steerfuse.bags import types as T
from steerfuse.cli import main
from steerfuse.config import Topics


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def assert_failed_cleanly(code: int, err: str, out_dir: Path, *must: str) -> None:
    lines = [line for line in err.splitlines() if line.startswith("steerfuse")]
    errors = [line for line in lines if ": error: " in line]
    assert code == 2
    assert len(errors) == 1, err
    assert "Traceback" not in err
    for text in must:
        assert text in errors[0], errors[0]
    assert not out_dir.exists()
    leftovers = [p.name for p in out_dir.parent.iterdir() if p.name.startswith(f".{out_dir.name}.")]
    assert leftovers == []


def test_extract_inspect_preview(tmp_path: Path, capsys, params_file: Path) -> None:
    a = write_bag(tmp_path / "a.bag", simple_recording(duration_s=0.5, seed=1), "ros1")
    b = write_bag(tmp_path / "b", simple_recording(duration_s=0.4, seed=2), "sqlite3")
    out = tmp_path / "ds"
    code, stdout, err = cli(
        capsys,
        "extract",
        "--params",
        str(params_file),
        "--out",
        str(out),
        "--train",
        str(a),
        "--test",
        str(b),
    )
    assert code == 0, err
    assert "train" in stdout and str(out) in stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert [s["name"] for s in manifest["sequences"]] == ["a", "b"]
    code, stdout, _ = cli(capsys, "inspect", str(out))
    assert code == 0 and "a " in stdout and "test" in stdout and "on_count" in stdout
    code, stdout, _ = cli(capsys, "inspect", str(out), "--json")
    assert json.loads(stdout)["splits"] == manifest["splits"]
    code, stdout, _ = cli(capsys, "inspect", str(a))
    assert code == 0 and "/dvs/events" in stdout and T.EVENT_ARRAY in stdout
    png = tmp_path / "preview.png"
    code, _, err = cli(capsys, "preview", str(out), "--out", str(png), "--pairs", "3")
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    # an existing dataset is not replaced without --force
    code, _, err = cli(
        capsys, "extract", "--params", str(params_file), "--out", str(out), "--train", str(a)
    )
    assert code == 2 and "--force" in err and (out / "manifest.json").exists()
    code, _, err = cli(
        capsys,
        "extract",
        "--params",
        str(params_file),
        "--out",
        str(out),
        "--train",
        str(a),
        "--force",
    )
    assert code == 0, err
    assert json.loads((out / "manifest.json").read_text())["splits"]["test"]["pairs"] == 0


def test_default_bags_from_params_sequences(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data/bags").mkdir(parents=True)
    write_bag(tmp_path / "data/bags/s1.bag", simple_recording(duration_s=0.4, seed=1), "ros1")
    write_bag(tmp_path / "data/bags/s2", simple_recording(duration_s=0.4, seed=2), "mcap")
    write_bag(tmp_path / "real.bag", simple_recording(duration_s=0.4, seed=3), "ros1")
    (tmp_path / "params.yaml").write_text(
        "extract:\n  cleansing: {trim_start_s: 0.05, trim_end_s: 0.05}\n"
        "sequences:\n"
        "  - {name: s1, split: train}\n"
        "  - {name: s2, split: train}\n"
        "  - {name: car, split: test, bag: real.bag}\n"
    )
    code, _, err = cli(capsys, "extract")
    assert code == 0, err
    m = json.loads((tmp_path / "data/dataset/manifest.json").read_text())
    assert [(s["name"], s["role"]) for s in m["sequences"]] == [
        ("s1", "train"),
        ("s2", "train"),
        ("car", "test"),
    ]


# -- bad input: one line, exit 2, nothing written ---------------------------------------


def _bad_bags(tmp_path: Path) -> dict[str, tuple[Path, tuple[str, ...]]]:
    good = write_bag(tmp_path / "good.bag", simple_recording(duration_s=0.5), "ros1")
    data = good.read_bytes()
    cases = {}
    (tmp_path / "truncated.bag").write_bytes(data[: int(len(data) * 0.6)])
    cases["truncated"] = (tmp_path / "truncated.bag", ("truncated",))
    corrupt = bytearray(data)
    at = corrupt.index(b"op=\x05")  # the first chunk record: garbage over most of its data
    corrupt[at + 200 : at + 60_000] = b"\xff" * (60_000 - 200)
    (tmp_path / "corrupt.bag").write_bytes(bytes(corrupt))
    cases["corrupt"] = (tmp_path / "corrupt.bag", ("corrupt",))
    (tmp_path / "text.bag").write_text("this is a shopping list, not a bag\n")
    cases["not a bag"] = (tmp_path / "text.bag", ("not a ROS bag",))
    cases["missing"] = (tmp_path / "absent.bag", ("no such bag",))
    cases["no events topic"] = (
        write_bag(
            tmp_path / "noev.bag", simple_recording(duration_s=0.4), "ros1", skip=("/dvs/events",)
        ),
        ("/dvs/events", T.EVENT_ARRAY),
    )
    cases["wrong type"] = (
        write_bag(
            tmp_path / "wrongtype.bag",
            simple_recording(duration_s=0.4),
            "ros1",
            retype={"/scan": T.IMU},
        ),
        ("/scan", "sensor_msgs/msg/Imu", T.LASER_SCAN),
    )
    one = simple_recording(duration_s=0.01)
    assert len(one.scan_stamps) == 1
    cases["one scan"] = (write_bag(tmp_path / "one.bag", one, "ros1"), ("1 scan(s)", "/scan"))
    back = simple_recording(duration_s=0.4)
    back.scan_bag_times = [s + back.scan_latency for s in back.scan_stamps]  # logged in order
    back.scan_stamps[5], back.scan_stamps[6] = back.scan_stamps[6], back.scan_stamps[5]
    cases["backwards"] = (
        write_bag(tmp_path / "back.bag", back, "ros1"),
        ("backwards", "/scan", "t="),
    )
    clock = simple_recording(duration_s=0.4)
    for p in clock.packets:  # events and packets stamped in another clock: windows empty
        p.t = p.t - 1000 * NS
        p.stamp = p.stamp - 1000 * NS
    cases["empty windows"] = (
        write_bag(tmp_path / "clock.bag", clock, "ros1"),
        ("event windows are empty", "/dvs/events"),
    )
    apart = simple_recording(duration_s=0.4)
    for p in apart.packets:  # events 1000 s before their own packet's stamp: damage
        p.t = p.t - 1000 * NS
    cases["events outside their packet"] = (
        write_bag(tmp_path / "apart.bag", apart, "ros1"),
        ("event outside packet violation", "/dvs/events", "t=", "max_violations"),
    )
    still = simple_recording(duration_s=0.4, moving_from_s=10.0)
    cases["never moves"] = (write_bag(tmp_path / "still.bag", still, "ros1"), ("speed_threshold",))
    nosteer = simple_recording(duration_s=0.4)
    cases["no steering"] = (
        write_bag(tmp_path / "nosteer.bag", nosteer, "ros1", skip=(Topics().ackermann,)),
        ("no steering command",),
    )
    return cases


@pytest.mark.parametrize(
    "case",
    [
        "truncated",
        "corrupt",
        "not a bag",
        "missing",
        "no events topic",
        "wrong type",
        "one scan",
        "backwards",
        "empty windows",
        "events outside their packet",
        "never moves",
        "no steering",
    ],
)
def test_bad_bag_fails_with_one_line(tmp_path: Path, capsys, params_file: Path, case: str) -> None:
    bag, must = _bad_bags(tmp_path)[case]
    good = tmp_path / "good.bag"
    out = tmp_path / "out" / "ds"
    out.parent.mkdir()
    # the bad bag comes second: the good one's work must not survive either
    code, _, err = cli(
        capsys,
        "extract",
        "--params",
        str(params_file),
        "--out",
        str(out),
        "--train",
        str(good),
        "--test",
        str(bag),
    )
    assert_failed_cleanly(code, err, out, str(bag), *must)


def test_corrupt_event_message_names_topic_and_time(
    tmp_path: Path, capsys, params_file: Path
) -> None:
    """An EventArray whose count disagrees with its bytes: fatal, with topic and time."""
    from rosbags.rosbag1 import Reader, Writer

    good = write_bag(tmp_path / "good.bag", simple_recording(duration_s=0.4), "ros1")
    bad = tmp_path / "badmsg.bag"
    with Reader(good) as r, Writer(bad) as w:
        conns = {
            c.id: w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest)
            for c in r.connections
        }
        n = 0
        for c, t, raw in r.messages():
            if c.topic == "/dvs/events" and (n := n + 1) == 5:
                raw = bytearray(raw)
                struct.pack_into("<I", raw, 24, 10**6)  # count field (empty frame_id)
                raw = bytes(raw)
            w.write(conns[c.id], t, raw)
    out = tmp_path / "ds"
    code, _, err = cli(
        capsys, "extract", "--params", str(params_file), "--out", str(out), "--test", str(bad)
    )
    assert_failed_cleanly(code, err, out, str(bad), "topic /dvs/events", "t=", "events need")


def test_bad_arguments(tmp_path: Path, capsys) -> None:
    out = tmp_path / "ds"
    code, _, err = cli(
        capsys, "extract", "--out", str(out), "--params", str(tmp_path / "nope.yaml")
    )
    assert_failed_cleanly(code, err, out, "nope.yaml")
    (tmp_path / "p.yaml").write_text("extract:\n  downscale: 0\n")
    code, _, err = cli(
        capsys,
        "extract",
        "--out",
        str(out),
        "--params",
        str(tmp_path / "p.yaml"),
        "--test",
        "x.bag",
    )
    assert_failed_cleanly(code, err, out, "downscale")
    (tmp_path / "empty.yaml").write_text("{}\n")
    code, _, err = cli(
        capsys, "extract", "--out", str(out), "--params", str(tmp_path / "empty.yaml")
    )
    assert_failed_cleanly(code, err, out, "no bags")
    bag = write_bag(tmp_path / "a.bag", simple_recording(duration_s=0.4), "ros1")
    code, _, err = cli(
        capsys, "extract", "--out", str(out), "--train", str(bag), "--test", str(bag)
    )
    assert_failed_cleanly(code, err, out, "given twice")


def test_inspect_and_preview_errors(tmp_path: Path, capsys) -> None:
    code, _, err = cli(capsys, "inspect", str(tmp_path / "nothing"))
    assert code == 2 and "no such" in err
    (tmp_path / "folder").mkdir()
    code, _, err = cli(capsys, "inspect", str(tmp_path / "folder"))
    assert code == 2 and "manifest.json" in err
    png = tmp_path / "p.png"
    code, _, err = cli(capsys, "preview", str(tmp_path / "folder"), "--out", str(png))
    assert code == 2 and not png.exists()


# -- the real recordings ----------------------------------------------------------------


@pytest.mark.realbags
def test_real_hokuyo_bag(real_bags: Path, tmp_path: Path, capsys) -> None:
    bag = real_bags / "hokuyo_demo.bag"
    code, stdout, _ = cli(capsys, "inspect", str(bag))
    assert code == 0
    assert "/scan" in stdout and "360 msgs" in stdout and "linearly" in stdout
    out = tmp_path / "ds"
    code, _, err = cli(capsys, "extract", "--out", str(out), "--test", str(bag))
    # its scans are readable, but it has no events: one clear line, no traceback
    assert_failed_cleanly(code, err, out, str(bag), "/dvs/events", "no topic has type")


@pytest.mark.realbags
@pytest.mark.parametrize("name", ["prophesee_evt3.bag", "prophesee_evt3_ros2"])
def test_real_prophesee_bags_have_no_scans(
    real_bags: Path, tmp_path: Path, capsys, name: str
) -> None:
    out = tmp_path / "ds"
    code, _, err = cli(capsys, "extract", "--out", str(out), "--test", str(real_bags / name))
    assert_failed_cleanly(code, err, out, "/scan", T.LASER_SCAN)


@pytest.mark.realbags
def test_real_prophesee_events_pair_with_synthetic_scans(
    real_bags: Path, tmp_path: Path, params
) -> None:
    """The real evt3 packets, merged with scans and commands in their clock, extract."""
    from rosbags.rosbag2 import Reader, Writer

    from steerfuse.data import open_dataset
    from steerfuse.data.extract import BagInput, extract_dataset

    src = real_bags / "prophesee_evt3_ros2"
    with Reader(src) as r:
        packets = [(t, bytes(raw)) for _, t, raw in r.messages()]
    start = packets[0][0]
    rec = simple_recording(duration_s=1.5, width=640, height=480, events_per_packet=1)
    shift = start + 100_000_000 - rec.scan_stamps[0]
    rec.scan_stamps = [s + shift for s in rec.scan_stamps]
    rec.commands = [(c[0] + shift, c[1], c[2]) for c in rec.commands]
    rec.odom = [(o[0] + shift, o[1]) for o in rec.odom]
    rec.packets = []
    rec.camera_info = (640, 480, [[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]], [0.0] * 5)
    merged = tmp_path / "merged"
    write_bag(merged, rec, "sqlite3")
    # append the real packets to a copy with the same scans
    from steerfuse.bags.types import typestore

    out_bag = tmp_path / "with_events"
    with Reader(merged) as r, Writer(out_bag, version=8) as w:
        store = typestore("ros2")
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=store) for c in r.connections}
        ev = w.add_connection("/event_camera/events", T.EVENT_PACKET, typestore=store)
        msgs = [(t, conns[c.id], bytes(raw)) for c, t, raw in r.messages()]
        msgs += [(t, ev, raw) for t, raw in packets]
        for t, c, raw in sorted(msgs, key=lambda m: m[0]):
            w.write(c, t, raw)
    m = extract_dataset([BagInput(out_bag, "prophesee", "test")], tmp_path / "ds", params)
    seq = m["sequences"][0]
    assert seq["topics"]["events"] == "/event_camera/events"
    assert m["resolution"]["width"] == 640
    ds = open_dataset(tmp_path / "ds", "test")
    counts = np.array([ds[i]["events"][:2].sum() for i in range(len(ds))])
    assert len(ds) > 40 and (counts > 0).mean() > 0.9
    assert seq["events"]["used"] > 200_000
