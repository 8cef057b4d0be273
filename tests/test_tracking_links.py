"""MLflow artifacts on a local store as hard links to the DVC outputs (no second copy)."""

from __future__ import annotations

import os

from steerfuse.tracking import link_local_copy


def test_a_local_copy_with_the_same_bytes_becomes_a_link(tmp_path) -> None:
    source = tmp_path / "models" / "model.ckpt"
    source.parent.mkdir()
    source.write_bytes(b"weights" * 1000)
    store = tmp_path / "mlruns" / "run" / "artifacts"
    (store / "checkpoint").mkdir(parents=True)
    copy = store / "checkpoint" / "model.ckpt"
    copy.write_bytes(source.read_bytes())
    assert link_local_copy(store.as_uri(), "checkpoint/model.ckpt", source)
    assert os.path.samefile(copy, source)
    assert copy.read_bytes() == source.read_bytes()
    assert not list(store.rglob(".*.link"))  # the temporary name is gone


def test_different_bytes_a_server_or_a_missing_copy_are_left_alone(tmp_path) -> None:
    source = tmp_path / "a.onnx"
    source.write_bytes(b"x" * 100)
    store = tmp_path / "store"
    store.mkdir()
    other = store / "a.onnx"
    other.write_bytes(b"y" * 100)  # same size, other bytes
    assert not link_local_copy(store.as_uri(), "a.onnx", source)
    assert other.read_bytes() == b"y" * 100 and not os.path.samefile(other, source)
    assert not link_local_copy("mlflow-artifacts:/1/run/artifacts", "a.onnx", source)
    assert not link_local_copy(store.as_uri(), "missing.onnx", source)
