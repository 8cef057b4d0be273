"""What users can get wrong: one line on stderr, exit code 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from steerfuse.cli import main


def _fails(argv: list[str], capsys, fragment: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and fragment in err, err
    assert "Traceback" not in err


def test_unknown_variant(tmp_path: Path, capsys) -> None:
    (tmp_path / "p.yaml").write_text("train: {epochs: 1}\n")
    argv = ["train", "--variant", "nope", "--params", str(tmp_path / "p.yaml")]
    _fails([*argv, "--root", str(tmp_path)], capsys, "unknown variant 'nope' (known: event")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.yaml"]


def test_no_dataset(tmp_path: Path, capsys) -> None:
    (tmp_path / "p.yaml").write_text("train: {epochs: 1}\n")
    for command in ("train", "evaluate"):
        argv = [command, "--variant", "ours", "--params", str(tmp_path / "p.yaml")]
        _fails([*argv, "--root", str(tmp_path)], capsys, "run `steerfuse extract` first")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.yaml"]


def test_evaluate_before_training(mini, tmp_path: Path, capsys) -> None:
    root, params = mini.root(tmp_path)
    argv = ["evaluate", "--variant", "cmx", "--params", str(params), "--root", str(root)]
    _fails(argv, capsys, "run `steerfuse train` for this variant first")
    assert not (root / "metrics").exists() and not (root / "plots").exists()


def test_damaged_checkpoint(mini, tmp_path: Path, capsys) -> None:
    root, params = mini.root(tmp_path)
    (root / "models" / "ours").mkdir(parents=True)
    (root / "models" / "ours" / "model.ckpt").write_bytes(b"not a checkpoint")
    argv = ["evaluate", "--variant", "ours", "--params", str(params), "--root", str(root)]
    _fails(argv, capsys, "cannot load checkpoint")
    assert not (root / "metrics").exists()


@pytest.mark.parametrize(
    ("yaml", "fragment"),
    [
        ("train: {epochs: 0}\n", "train: epochs must be at least 1"),
        ("train: {flip_p: 2}\n", "flip_p must be within [0, 1]"),
        ("train: {progres: bar}\n", "train.progres: unknown setting"),
        ("train: {compute: {devices: 0}}\n", "devices and nodes must be at least 1"),
        ("train: {compute: {threads: 0}}\n", "threads and interop_threads must be at least 1"),
        ("train: {compute: {interop_threads: -1}}\n", "must be at least 1, got 2 and -1"),
        ("train: {optimiser: {lr: .nan}}\n", "lr must be a finite number, got nan"),
        ("train: {kl_weight: .inf}\n", "kl_weight must be a finite number, got inf"),
        ("train: {rows: {renet: {lr: .inf}}}\n", "lr must be a finite number, got inf"),
        ("train: {init_ulp_perturbation: -1}\n", "init_ulp_perturbation must be in [0, 1000]"),
        ("train: {channels_last: 1}\n", "train.channels_last: must be true or false"),
        ("model: {renet_normalised_products: yes please}\n", "must be true or false"),
        ("extends: missing.yaml\n", "base file"),
        ("tracking: {experiment: ''}\n", "experiment must not be empty"),
    ],
)
def test_bad_parameters_are_named(tmp_path: Path, capsys, yaml: str, fragment: str) -> None:
    (tmp_path / "p.yaml").write_text(yaml)
    for command in (["train", "--variant", "ours"], ["report"], ["params"]):
        _fails([*command, "--params", str(tmp_path / "p.yaml")], capsys, fragment)


def test_params_out_unwritable(tmp_path: Path, capsys) -> None:
    (tmp_path / "p.yaml").write_text("{}\n")
    target = tmp_path / "no" / "such" / "dir"
    (tmp_path / "no").write_text("a file, not a folder")
    _fails(
        ["params", "--params", str(tmp_path / "p.yaml"), "--out", str(target)],
        capsys,
        "cannot write",
    )


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--perturbations", "threads0"], "perturbation 'threads0': expected base, threadsN"),
        (["--perturbations", "ulp"], "perturbation 'ulp': expected base, threadsN or ulpN"),
        (["--seeds", "1", "1"], "--seeds must be distinct and non-negative"),
        (["--variants", "nope"], "unknown variant 'nope'"),
    ],
)
def test_bad_perturbation_study(tmp_path: Path, capsys, args: list[str], fragment: str) -> None:
    (tmp_path / "p.yaml").write_text("{}\n")
    argv = ["perturb", *args, "--params", str(tmp_path / "p.yaml"), "--root", str(tmp_path)]
    _fails(argv, capsys, fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.yaml"]
