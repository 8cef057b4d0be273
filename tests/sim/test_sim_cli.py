"""`steerfuse simulate` and `steerfuse bench simulate` through the CLI, bad input included."""

from __future__ import annotations

import json

import pytest

from steerfuse.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_writes_a_bag_and_refuses_to_overwrite(tmp_path, params_file, capsys):
    out = tmp_path / "a.bag"
    args = [
        "simulate",
        "--out",
        str(out),
        "--seed",
        "1",
        "--duration",
        "0.5",
        "--track",
        "oval",
        "--params",
        str(params_file),
    ]
    code, stdout, _ = _run(capsys, *args)
    assert code == 0 and out.is_file() and "a.bag" in stdout
    before = out.read_bytes()
    code, _, err = _run(capsys, *args)
    assert code == 2 and "exists" in err and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == before
    code, _, _ = _run(capsys, *args, "--force")
    assert code == 0 and out.read_bytes() == before  # same seed, same bytes
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "a.bag",
        "params.yaml",
    ]  # no temp files left


def test_simulate_ros2_folder(tmp_path, params_file, capsys):
    out = tmp_path / "run2"
    code, _, _ = _run(
        capsys,
        "simulate",
        "--out",
        str(out),
        "--seed",
        "1",
        "--duration",
        "0.3",
        "--format",
        "ros2",
        "--storage",
        "mcap",
        "--params",
        str(params_file),
    )
    assert code == 0 and sorted(p.name for p in out.iterdir()) == ["metadata.yaml", "run2.mcap"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--track", "monza"],
            "unknown track 'monza' (known: oval, hall, lshape, chicane, random, circuit, or a centreline .csv)",
        ),
        (["--duration", "0"], "--duration must be a positive"),
        (["--duration", "-3"], "--duration must be a positive"),
        (["--format", "ros2"], "a ROS2 recording is a folder"),
        (["--sequence", "nope"], "unknown sequence 'nope'"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, params_file, capsys, extra, message):
    out = tmp_path / "x.bag"
    base = {"--seed": "1", "--duration": "0.5", "--track": "oval"}
    for flag, value in zip(extra[::2], extra[1::2], strict=True):
        base[flag] = value
    argv = ["simulate", "--out", str(out), "--params", str(params_file)]
    for flag, value in base.items():
        argv += [flag, value]
    code, _, err = _run(capsys, *argv)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml"]


def test_unwritable_output_path(tmp_path, params_file, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out = blocker / "sub" / "x.bag"
    code, _, err = _run(
        capsys,
        "simulate",
        "--out",
        str(out),
        "--seed",
        "1",
        "--duration",
        "0.3",
        "--params",
        str(params_file),
    )
    assert code == 2 and "cannot write" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "params.yaml"]


def test_ros1_output_must_be_a_bag_file(tmp_path, params_file, capsys):
    code, _, err = _run(
        capsys,
        "simulate",
        "--out",
        str(tmp_path / "folder"),
        "--seed",
        "1",
        "--duration",
        "0.3",
        "--params",
        str(params_file),
    )
    assert code == 2 and ".bag" in err and not (tmp_path / "folder").exists()


def test_missing_seed_or_duration(tmp_path, params_file, capsys):
    code, _, err = _run(
        capsys, "simulate", "--out", str(tmp_path / "y.bag"), "--params", str(params_file)
    )
    assert code == 2 and "--seed" in err


def test_bench_simulate_json(params_file, capsys):
    code, out, _ = _run(
        capsys, "bench", "simulate", "--json", "--duration", "0.6", "--params", str(params_file)
    )
    assert code == 0
    result = json.loads(out)
    assert result["sim_s_per_wall_s"] > 0 and result["peak_rss_mb"] > 0 and result["events"] > 0
    assert result["resolution"] == "88x66"


def test_bench_simulate_closed_loop_json(params_file, capsys):
    code, out, _ = _run(
        capsys,
        "bench",
        "simulate",
        "--closed-loop",
        "--json",
        "--duration",
        "0.3",
        "--params",
        str(params_file),
    )
    assert code == 0
    r = json.loads(out)
    assert r["mode"] == "closed-loop" and r["threads"] == 1 and r["resolution"] == "88x66"
    assert r["no_camera"]["sim_s_per_cpu_s"] > r["recordings_camera"]["sim_s_per_cpu_s"] > 0
    assert r["drive_camera"]["sim_s_per_wall_s"] > 0
    assert r["drive_camera"]["render_px"] == 2.0 and r["recordings_camera"]["render_px"] == 1.0
    assert r["drive_camera"]["events"] > 0 and r["recordings_camera"]["events"] > 0
    blocks = r[f"blocks_{r['model_blocks']}x{r['model_blocks']}"]
    assert 0.5 < blocks["ratio"] < 1.5 and -1 <= blocks["corr"] <= 1
    assert r["cpu"] and r["cores"] >= 1 and len(r["load_average"]) == 3


def test_bench_simulate_closed_loop_bad_track(params_file, capsys):
    code, _, err = _run(
        capsys,
        "bench",
        "simulate",
        "--closed-loop",
        "--track",
        "nowhere",
        "--params",
        str(params_file),
    )
    assert code != 0 and "unknown track 'nowhere'" in err
