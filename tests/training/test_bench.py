"""`steerfuse bench train` prints measured per-row costs and a projection from them."""

from __future__ import annotations

import json

from steerfuse.cli import main
from steerfuse.data import open_dataset


def test_bench_train_json(mini, tmp_path, capsys) -> None:
    root, params = mini.root(tmp_path)
    argv = ["bench", "train", "--variants", "lidar", "ours", "--steps", "2", "--json"]
    assert main([*argv, "--params", str(params), "--root", str(root)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["input"] == [33, 44] and res["batch_size"] == 8
    assert res["pairs"]["test"] == len(open_dataset(mini.dataset, "test"))
    assert [r["variant"] for r in res["rows"]] == ["lidar", "ours"]
    for r in res["rows"]:
        assert 0 < r["step_s_min"] <= r["step_s_median"] and r["eval_ms_per_pair"] > 0
        # both layouts timed, interleaved; the row's figure is the layout it trains in
        assert set(r["layouts"]) == {"contiguous", "channels_last"}
        assert r["step_s_min"] == r["layouts"]["channels_last"]["step_s_min"]
        assert all(0 < t["step_s_min"] <= t["step_s_median"] for t in r["layouts"].values())
        p = r["projection"]
        assert p["steps_per_epoch"] == 24 // 8  # max_train_pairs / batch
        assert (
            p["train_s"] == round(2 * p["epoch_s"], 2)
            or abs(p["train_s"] - 2 * p["epoch_s"]) < 0.02
        )
    total = sum(r["projection"]["train_s"] + r["projection"]["evaluate_s"] for r in res["rows"])
    assert abs(res["projected_train_and_evaluate_s"] - total) < 0.2


def test_bench_train_refuses_unknown_rows(tmp_path, capsys) -> None:
    (tmp_path / "p.yaml").write_text("{}\n")
    argv = ["bench", "train", "--variants", "nope", "--params", str(tmp_path / "p.yaml")]
    assert main(argv) == 2
    assert "unknown variant 'nope'" in capsys.readouterr().err
