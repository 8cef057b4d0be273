"""`steerfuse models`: the table, --json, and its failure paths."""

from __future__ import annotations

import json

from steerfuse.cli import main
from steerfuse.config import ModelParams
from steerfuse.models import ROWS, count
from steerfuse.reports.paper import TABLE_I


def test_json_lists_every_row(capsys):
    assert main(["models", "--json", "--height", "64", "--width", "96"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["variant"] for r in rows] == list(ROWS)
    for r in rows:
        assert set(r) == {"variant", "params", "flops", "paper_params", "paper_flops"}
        assert r["paper_params"] == TABLE_I[r["variant"]].params
        assert r["paper_flops"] == TABLE_I[r["variant"]].flops
    ours = next(r for r in rows if r["variant"] == "ours")
    expected = count("ours", height=64, width=96)
    assert (ours["params"], ours["flops"]) == (expected.params, expected.flops)


def test_table(capsys, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("model:\n  latent_rank: 4\n")
    assert main(["models", "--params", str(params), "--height", "32", "--width", "32"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["row", "params", "paper", "ratio", "GFLOPs", "paper", "ratio"]
    body = {line.split()[0]: line.split() for line in out[1 : 1 + len(ROWS)]}
    assert list(body) == list(ROWS)
    assert body["ours"][1] == f"{count('ours', ModelParams(latent_rank=4)).params:,}"
    assert body["ramnet"][2] == "500.363M"
    assert "r = 4" in out[-1] and "32x32" in out[-1]


def test_bad_size_is_one_line_error(capsys):
    assert main(["models", "--height", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["steerfuse models: error: --height and --width must be positive, got 0x346"]


def test_missing_params_file_is_one_line_error(capsys, tmp_path):
    missing = tmp_path / "nope.yaml"
    assert main(["models", "--params", str(missing)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(missing) in err[0] and "not found" in err[0]


def test_bad_model_setting_is_one_line_error(capsys, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("model:\n  encoder_dropout: 1.5\n")
    assert main(["models", "--params", str(params)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "encoder_dropout must be in [0, 1)" in err[0]
