"""Profiles overlay params.yaml; `--params PROFILE` works for every command."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from steerfuse.cli import main
from steerfuse.config import load_params
from steerfuse.config.overlay import merge
from steerfuse.errors import SteerfuseError

REPO = Path(__file__).resolve().parents[2]


def test_merge_nested_mappings_and_replace_everything_else() -> None:
    base = {"train": {"epochs": 2, "compute": {"devices": 1, "nodes": 1}}, "sequences": [1, 2]}
    over = {"train": {"compute": {"devices": 4}}, "sequences": [3]}
    assert merge(base, over) == {
        "train": {"epochs": 2, "compute": {"devices": 4, "nodes": 1}},
        "sequences": [3],
    }
    assert base["train"]["compute"]["devices"] == 1  # inputs untouched


def test_profiles_extend_chains_and_refuse_cycles(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text(
        "train: {epochs: 3, batch_size: 4}\nmodel: {latent_rank: 8}\n"
    )
    (tmp_path / "mid.yaml").write_text("extends: base.yaml\ntrain: {epochs: 5}\n")
    (tmp_path / "top.yaml").write_text("extends: mid.yaml\ntrain: {batch_size: 7}\n")
    p = load_params(tmp_path / "top.yaml")
    assert (p.train.epochs, p.train.batch_size, p.model.latent_rank) == (5, 7, 8)
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(SteerfuseError, match="cycle"):
        load_params(tmp_path / "a.yaml")


def test_repository_profiles() -> None:
    default = load_params(REPO / "params.yaml")
    paper = load_params(REPO / "profiles" / "paper.yaml")
    bench = load_params(REPO / "profiles" / "bench.yaml")
    assert paper.extract.downscale == 1  # 346x260
    assert (paper.train.epochs, paper.train.batch_size) == (200, 64)
    assert paper.train.compute.accelerator == "gpu"
    assert bench.train.compute.accelerator == "cpu"
    assert bench.train.epochs > default.train.epochs
    assert paper.train.optimiser == default.train.optimiser  # the recipe itself is shared
    # the reference's dropout and BN momentum in the paper profile; the CPU profiles depart
    # from them (documented in their files)
    assert (paper.model.encoder_dropout, paper.model.fusion_dropout) == (0.75, 0.75)
    assert (paper.model.decoder_dropout, paper.train.bn_momentum) == (0.5, 0.1)
    assert default.model.encoder_dropout == bench.model.encoder_dropout == 0.0
    assert paper.model.latent_rank == default.model.latent_rank == 16
    assert len(bench.sequences) == len(paper.sequences) == 7
    assert default.export.parity_tolerance_deg == 1e-4  # the ONNX parity bound
    assert default.train.variants == paper.train.variants == bench.train.variants
    assert len(default.train.variants) == 11


def test_params_command_prints_the_resolved_profile(tmp_path: Path, capsys) -> None:
    assert main(["params", "--params", str(REPO / "profiles" / "paper.yaml")]) == 0
    resolved = yaml.safe_load(capsys.readouterr().out)
    assert "extends" not in resolved and resolved["train"]["epochs"] == 200
    out = tmp_path / "params.yaml"
    assert (
        main(["params", "--params", str(REPO / "profiles" / "paper.yaml"), "--out", str(out)]) == 0
    )
    assert load_params(out) == load_params(REPO / "profiles" / "paper.yaml")
