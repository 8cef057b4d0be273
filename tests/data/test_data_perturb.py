"""Evaluation-time perturbations: identity, closed-form calibration errors, dropout, seeds."""

from __future__ import annotations

import dataclasses
import json
import pickle
from pathlib import Path

import numpy as np
import pytest
from bagmaker import short_params, simple_recording, write_bag

from steerfuse.config import Extrinsics, Params, RobustnessParams
from steerfuse.config.loader import from_mapping
from steerfuse.data import open_dataset
from steerfuse.data.extract import BagInput, extract_dataset
from steerfuse.data.perturb import (
    Perturbation,
    PerturbedDataset,
    open_perturbed,
    robustness_grid,
)
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.geometry import camera_matrix

FX, FY, CX, CY = 226.38, 226.15, 173.65, 133.73


def _with(params: Params, *, rpy=None, downscale=None, view=None) -> Params:
    cal, ex = params.calibration, params.extract
    if rpy is not None:
        cal = dataclasses.replace(cal, camera_in_lidar=Extrinsics((0.05, 0.01, 0.06), rpy))
    if downscale is not None:
        ex = dataclasses.replace(ex, downscale=downscale)
    if view is not None:
        ex = dataclasses.replace(ex, depth=dataclasses.replace(ex.depth, view=view))
    return dataclasses.replace(params, calibration=cal, extract=ex)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory) -> dict[str, Path]:
    """Two bags (train, test) of a corridor, default distortion, a tilted nominal pose;
    extracted at full resolution, at downscale 2, and as a bird's-eye view."""
    tmp = tmp_path_factory.mktemp("perturb")
    a = write_bag(tmp / "a.bag", simple_recording(0.4, events_per_packet=60, seed=3), "ros1")
    b = write_bag(tmp / "b.bag", simple_recording(0.3, events_per_packet=60, seed=4), "ros1")
    inputs = [BagInput(a, "a", "train"), BagInput(b, "b", "test")]
    base = _with(short_params(), rpy=(1.5, -2.0, 3.0))
    out = {}
    for name, p in (
        ("full", base),
        ("half", _with(base, downscale=2)),
        ("bev", _with(base, view="bev", downscale=2)),
    ):
        extract_dataset(inputs, tmp / name, p)
        out[name] = tmp / name
    return out


IDENTITIES = ["none", "rotation-roll-0", "rotation-yaw-0", "translation-z-0", "lidar_dropout-0"]


@pytest.mark.parametrize("name", ["full", "half"])
@pytest.mark.parametrize("label", IDENTITIES)
def test_unperturbed_view_reproduces_the_stored_maps(corridor, name: str, label: str) -> None:
    for split in ("train", "val", "test"):
        base = open_dataset(corridor[name], split)
        view = open_perturbed(corridor[name], split, label)
        assert len(view) == len(base) > 0
        for i in range(len(base)):
            stored_depth = base.raw(i)[1]
            assert stored_depth.any()
            np.testing.assert_array_equal(view.depth_pair(i), stored_depth)  # bit for bit
            got, ref = view[i], base[i]
            assert got.keys() == ref.keys()
            np.testing.assert_array_equal(got["depth"], ref["depth"])
            np.testing.assert_array_equal(got["events"], ref["events"])
            assert (got["steering"], got["t_ns"], got["sequence"]) == (
                ref["steering"],
                ref["t_ns"],
                ref["sequence"],
            )


def test_bev_dataset_reprojects_dropout_and_refuses_calibration(corridor) -> None:
    base = open_dataset(corridor["bev"], "train")
    view = PerturbedDataset(base, Perturbation("lidar_dropout", None, 0.0))
    for i in range(len(base)):
        np.testing.assert_array_equal(view.depth_pair(i), base.raw(i)[1])
    with pytest.raises(SteerfuseError, match="changes nothing in a 'bev' depth view"):
        PerturbedDataset(base, Perturbation("rotation", "yaw", 1.0))


# -- calibration error against closed forms ---------------------------------------------


@pytest.fixture(scope="module")
def beams(tmp_path_factory) -> Path:
    """Scans with three returns only (at -12, 0 and +9 deg, 3..5 m), an undistorted camera
    (CameraInfo with D = 0) and the nominal pose upright: each return is one pixel."""
    tmp = tmp_path_factory.mktemp("beams")
    rec = simple_recording(0.3, events_per_packet=40, seed=5)
    angles = rec.angle_min + rec.angle_increment * np.arange(len(rec.ranges[0]))
    picks = [int(np.argmin(np.abs(angles - np.deg2rad(a)))) for a in (-12.0, 0.0, 9.0)]
    for r in rec.ranges:
        r[:] = np.inf
        r[picks] = (3.0, 5.0, 4.0)
    rec.camera_info = (346, 260, camera_matrix(FX, FY, CX, CY), np.zeros(5))
    bag = write_bag(tmp / "beams.bag", rec, "ros1")
    extract_dataset(
        [BagInput(bag, "beams", "test")], tmp / "ds", _with(short_params(), rpy=(0, 0, 0))
    )
    return tmp / "ds"


def _pixels(depth: np.ndarray) -> list[tuple[int, int]]:
    rows, cols = np.nonzero(depth)
    return sorted(zip(rows.tolist(), cols.tolist(), strict=True), key=lambda rc: rc[1])


def _expected(ds, i: int, pose) -> list[tuple[int, int]]:
    """Closed form: the camera at c, rotated by yaw/pitch; points in its body frame."""
    entry = ds.sequence_info(i)
    scan = entry["scan"]
    r = ds.ranges(i)[1, : scan["beams"]].astype(np.float64)
    ok = np.isfinite(r)
    a = scan["angle_min"] + scan["angle_increment"] * np.flatnonzero(ok)
    p = np.stack([r[ok] * np.cos(a), r[ok] * np.sin(a), np.zeros(ok.sum())], 1)
    yaw, pitch, centre = pose
    body = p - np.asarray(centre)
    cz, sz = np.cos(yaw), np.sin(yaw)
    body = body @ np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])  # Rz(yaw)^T applied
    cp, sp = np.cos(pitch), np.sin(pitch)
    body = body @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])  # Ry(pitch)^T applied
    x, y, z = -body[:, 1], -body[:, 2], body[:, 0]  # optical
    u, v = FX * x / z + CX, FY * y / z + CY
    return sorted(
        zip(
            np.floor(v + 0.5).astype(int).tolist(),
            np.floor(u + 0.5).astype(int).tolist(),
            strict=True,
        ),
        key=lambda rc: rc[1],
    )


@pytest.mark.parametrize(
    ("label", "pose"),
    [
        ("none", (0.0, 0.0, (0.05, 0.01, 0.06))),
        ("rotation-yaw-2", (np.deg2rad(2), 0.0, (0.05, 0.01, 0.06))),
        ("rotation-yaw--5", (np.deg2rad(-5), 0.0, (0.05, 0.01, 0.06))),
        ("rotation-pitch-1", (0.0, np.deg2rad(1), (0.05, 0.01, 0.06))),
        ("translation-y-5", (0.0, 0.0, (0.05, 0.06, 0.06))),
        ("translation-z-2", (0.0, 0.0, (0.05, 0.01, 0.08))),
    ],
)
def test_calibration_error_moves_the_returns_to_the_closed_form_pixels(
    beams: Path, label: str, pose
) -> None:
    ds = open_dataset(beams, "test")
    view = open_perturbed(beams, "test", label)
    for i in (0, len(ds) - 1):
        got = _pixels(view.depth_pair(i)[1])
        assert len(got) == 3
        assert got == _expected(ds, i, pose)


def test_yaw_error_shifts_the_returns_horizontally(beams: Path) -> None:
    """5 deg of yaw (camera turned left): every return moves right by about fx·Δtan."""
    ds = open_dataset(beams, "test")
    view = open_perturbed(beams, "test", "rotation-yaw-5")
    before, after = _pixels(ds.raw(0)[1][1]), _pixels(view.depth_pair(0)[1])
    for (r0, c0), (r1, c1) in zip(before, after, strict=True):
        az = np.arctan((c0 - CX) / FX)
        shift = FX * (np.tan(az + np.deg2rad(5)) - np.tan(az))
        assert abs((c1 - c0) - shift) <= 1.0  # pixel rounding of both ends
        assert abs(r1 - r0) <= 1
        assert c1 - c0 >= 18  # fx·tan(5°) = 19.8 px at the centre


# -- dropout ---------------------------------------------------------------------------


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.75, 1.0])
def test_lidar_dropout_removes_that_fraction_of_beams(corridor, fraction: float) -> None:
    base = open_dataset(corridor["half"], "train")
    view = open_perturbed(corridor["half"], "train", f"lidar_dropout-{fraction}")
    beams = base.sequence_info(0)["scan"]["beams"]
    for i in range(len(base)):
        orig = base.ranges(i)[:, :beams]
        pert = view.scan_ranges(i)
        changed = pert != orig
        assert np.all(np.isposinf(pert[changed]))
        # exactly round(f·B) beams lost per scan: the finite ones among them changed
        lost = np.isposinf(pert) & ~np.isposinf(orig)
        n_lost = round(fraction * beams)
        for j in (0, 1):
            finite = np.isfinite(orig[j])
            assert lost[j].sum() <= n_lost
            assert np.isposinf(pert[j]).sum() >= n_lost
            # the finite beams lost are the finite fraction, within a few beams' chance
            expected = fraction * finite.sum()
            assert abs(lost[j].sum() - expected) < 5 * np.sqrt(expected + 1) + 1
        assert (view.depth_pair(i) > 0).sum() <= (base.raw(i)[1] > 0).sum()
    if fraction == 1.0:
        assert not any(view.depth_pair(i).any() for i in range(len(base)))


def test_lidar_dropout_is_per_scan_seeded_and_order_free(corridor) -> None:
    path = corridor["half"]
    a = open_perturbed(path, "train", "lidar_dropout-0.5", seed=3)
    b = open_perturbed(path, "train", "lidar_dropout-0.5", seed=3)
    c = open_perturbed(path, "train", "lidar_dropout-0.5", seed=4)
    n = len(a)
    forward = [a.scan_ranges(i) for i in range(n)]
    backward = [b.scan_ranges(i) for i in reversed(range(n))][::-1]
    for x, y in zip(forward, backward, strict=True):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, c.scan_ranges(i)) for i, x in enumerate(forward))
    # consecutive pairs share a scan: it lost the same beams in both
    k = a.base.pair_index
    for i in range(n - 1):
        if k[i + 1] == k[i] + 1:
            np.testing.assert_array_equal(forward[i][1], forward[i + 1][0])
    np.testing.assert_array_equal(a[2]["depth"], b[2]["depth"])
    # what a DataLoader worker gets: the same items
    clone = pickle.loads(pickle.dumps(a))
    np.testing.assert_array_equal(clone[1]["depth"], a[1]["depth"])


def test_event_dropout_empties_every_channel(corridor) -> None:
    path = corridor["full"]
    base = open_dataset(path, "train")
    every = open_perturbed(path, "train", "event_dropout-1")
    for i in range(len(base)):
        ref, got = base[i], every[i]
        assert ref["events"].any() and ref["events"][2].any()  # counts and time surface
        assert got["events"].shape == ref["events"].shape and got["events"].dtype == np.float32
        assert not got["events"].any()
        np.testing.assert_array_equal(got["depth"], ref["depth"])
        assert got["steering"] == ref["steering"]
    half = [open_perturbed(path, "train", "event_dropout-0.5", seed=s) for s in (0, 0, 1)]
    drops = [[h.events_dropped(i) for i in range(len(base))] for h in half]
    assert drops[0] == drops[1] and drops[0] != drops[2]
    many = [  # 20 seeds x the pairs: the fraction emptied is the one asked for
        open_perturbed(path, "train", "event_dropout-0.3", seed=s).events_dropped(i)
        for s in range(20)
        for i in range(len(base))
    ]
    assert abs(np.mean(many) - 0.3) < 4 * np.sqrt(0.3 * 0.7 / len(many))
    for i, dropped in enumerate(drops[0]):
        assert half[0][i]["events"].any() != dropped
    none = open_perturbed(path, "train", "event_dropout-0")
    assert not any(none.events_dropped(i) for i in range(len(base)))


# -- the grid and bad specs --------------------------------------------------------------


def test_grid_lists_each_point_once_with_the_baseline_first() -> None:
    grid = robustness_grid(RobustnessParams())
    assert grid[0] == Perturbation()
    assert len(grid) == 1 + 3 * 4 + 3 * 3 + 1 + 3
    labels = [p.label for p in grid]
    assert len(set(labels)) == len(labels)
    assert "rotation-yaw-0.5" in labels and "translation-x-5" in labels
    assert "event_dropout-1" in labels and "lidar_dropout-0.25" in labels
    assert all(Perturbation.parse(p.label) == p for p in grid)
    assert {p.unit for p in grid if p.kind == "rotation"} == {"deg"}
    small = robustness_grid(
        RobustnessParams(
            rotation_axes=("yaw",),
            rotation_deg=(0.0, 1.0, 1.0),
            translation_axes=(),
            event_dropout=(),
            lidar_beam_dropout=(0.0,),
        )
    )
    assert [p.label for p in small] == ["none", "rotation-yaw-1"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("shear", None, 1.0), "unknown perturbation 'shear'"),
        (("rotation", None, 1.0), "needs an axis"),
        (("rotation", "x", 1.0), "needs an axis, one of roll, pitch, yaw"),
        (("translation", "yaw", 1.0), "one of x, y, z"),
        (("lidar_dropout", "x", 0.5), "takes no axis"),
        (("rotation", "yaw", float("nan")), "finite"),
        (("rotation", "yaw", "2"), "finite number"),
        (("rotation", "yaw", 95.0), r"within \(-90, 90\)"),
        (("lidar_dropout", None, 1.5), r"fraction must be in \[0, 1\]"),
        (("event_dropout", None, -0.1), r"fraction must be in \[0, 1\]"),
        (("none", None, 1.0), "no magnitude"),
    ],
)
def test_bad_perturbations_are_one_line_errors(args, message: str) -> None:
    with pytest.raises(SteerfuseError, match=message):
        Perturbation(*args)


@pytest.mark.parametrize("text", ["", "rotation", "rotation-yaw", "rotation-yaw-big", "x-1"])
def test_unreadable_labels(text: str) -> None:
    with pytest.raises(SteerfuseError):
        Perturbation.parse(text)


def test_bad_seed_old_ranges_and_bad_params(corridor, tmp_path: Path) -> None:
    base = open_dataset(corridor["half"], "test")
    with pytest.raises(SteerfuseError, match="non-negative integer"):
        PerturbedDataset(base, Perturbation("lidar_dropout", None, 0.5), seed=-1)
    # a dataset written before ranges were kept exactly cannot be re-projected
    old = tmp_path / "old"
    old.mkdir()
    for item in corridor["half"].iterdir():
        (old / item.name).symlink_to(item)
    (old / "manifest.json").unlink()
    manifest = json.loads((corridor["half"] / "manifest.json").read_text())
    manifest["ranges"]["dtype"] = "float16"
    (old / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(SteerfuseError, match="float16, which cannot reproduce"):
        open_perturbed(old, "test", "rotation-yaw-1")
    assert len(open_perturbed(old, "test", "event_dropout-1")) == len(base)  # no re-projection
    with pytest.raises(SteerfuseError, match="robustness: lidar_beam_dropout"):
        from_mapping(Params, {"robustness": {"lidar_beam_dropout": [1.5]}})
    with pytest.raises(SteerfuseError, match=r"robustness\.rotation_axes"):
        from_mapping(Params, {"robustness": {"rotation_axes": ["sideways"]}})
