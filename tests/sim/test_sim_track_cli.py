"""`steerfuse track` and CSV tracks through `simulate` and `sequences`, bad files included."""

from __future__ import annotations

from sim_helpers import write_params

from steerfuse.cli import main


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_track_writes_a_csv_that_simulate_and_sequences_drive(tmp_path, capsys):
    csv = tmp_path / "oval.csv"
    code, out, _ = _run(capsys, "track", "--track", "oval", "--seed", 3, "--out", csv)
    assert code == 0 and csv.is_file() and "lap 24." in out
    before = csv.read_bytes()
    code, _, err = _run(capsys, "track", "--track", "oval", "--out", csv)
    assert code == 2 and "exists" in err and csv.read_bytes() == before
    params = write_params(
        tmp_path / "params.yaml",
        sequences=[
            {
                "name": "s1",
                "split": "train",
                "seed": 2,
                "duration_s": 0.4,
                "track": str(csv),
                "track_scale": 1.2,
                "reverse": True,
            }
        ],
    )
    bag = tmp_path / "a.bag"
    code, out, _ = _run(
        capsys,
        "simulate",
        "--out",
        bag,
        "--seed",
        1,
        "--duration",
        0.4,
        "--track",
        csv,
        "--params",
        params,
    )
    assert code == 0 and bag.is_file() and "oval.csv" in out
    code, out, _ = _run(capsys, "inspect", bag)
    assert code == 0 and "/scan" in out and "/dvs/events" in out
    seq_bag = tmp_path / "s1.bag"
    code, out, _ = _run(
        capsys, "simulate", "--out", seq_bag, "--sequence", "s1", "--params", params
    )
    assert code == 0 and seq_bag.is_file()
    assert seq_bag.read_bytes() != bag.read_bytes()  # scaled and reversed
    dvc_bag = tmp_path / "dvc.bag"  # as the pipeline's simulate stage calls it
    code, _, _ = _run(
        capsys,
        "simulate",
        "--out",
        dvc_bag,
        "--seed",
        2,
        "--duration",
        0.4,
        "--track",
        csv,
        "--sequence",
        "s1",
        "--params",
        params,
    )
    assert code == 0 and dvc_bag.read_bytes() == seq_bag.read_bytes()


def test_a_bad_csv_fails_in_one_line_and_writes_nothing(tmp_path, capsys):
    csv = tmp_path / "open.csv"
    csv.write_text(
        "# x_m, y_m, w_tr_right_m, w_tr_left_m\n"
        + "".join(f"{x}, 0, 1.1, 1.1\n" for x in range(12))
    )
    params = write_params(tmp_path / "params.yaml")
    bag = tmp_path / "a.bag"
    code, _, err = _run(
        capsys,
        "simulate",
        "--out",
        bag,
        "--seed",
        1,
        "--duration",
        0.4,
        "--track",
        csv,
        "--params",
        params,
    )
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "open.csv" in err and "line 13" in err and "does not close" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["open.csv", "params.yaml"]
    code, _, err = _run(capsys, "track", "--track", "nowhere.csv")
    assert code == 2 and "not found" in err
    code, _, err = _run(capsys, "track", "--track", "oval", "--track-scale", 2)
    assert code == 2 and "CSV tracks only" in err
    code, out, _ = _run(capsys, "track", "--list")
    assert code == 0 and "circuit: seeded" in out and "oval: fixed" in out


def test_drive_starts_name_a_csv_and_a_bad_one_fails_before_driving(tmp_path, capsys):
    from sim_helpers import small_params

    from steerfuse.closedloop.loop import drive
    from steerfuse.config.drive import DriveStart

    csv = tmp_path / "hall.csv"
    assert main(["track", "--track", "hall", "--out", str(csv)]) == 0
    log = drive(
        small_params(), DriveStart(str(csv), 1, reverse=True), None, camera=False, duration_s=3.0
    )
    assert log.end == "timeout" and log.progress_m[-1] > 2.0  # drove on, no wall touched
    bad = tmp_path / "bad.csv"
    bad.write_text(csv.read_text().replace("1.100000\n", "0.100000\n", 1))
    params = write_params(tmp_path / "params.yaml")
    code, _, err = _run(
        capsys, "drive", "--expert", "--track", bad, "--params", params, "--out", tmp_path / "o"
    )
    assert code == 2 and "bad.csv: line 2:" in err and "half width" in err
    assert not (tmp_path / "o").exists()
