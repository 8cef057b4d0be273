"""A picture of a few pairs for a person to check: depth, bird's-eye view, events, steering.

matplotlib comes with the `train` extra; it is imported only when drawing (steerfuse.plotting).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from steerfuse.atomic import atomic_path
from steerfuse.data.dataset import open_dataset
from steerfuse.errors import SteerfuseError
from steerfuse.preprocess.depth import DepthSpec, ScanGeometry, bev_image


def _event_rgb(frame: np.ndarray) -> np.ndarray:
    """On counts red, off counts blue, scaled to the 99th percentile of busy pixels."""
    on, off = frame[0].astype(np.float32), frame[1].astype(np.float32)
    busy = np.concatenate([on[on > 0], off[off > 0]])
    top = float(np.percentile(busy, 99)) if len(busy) else 1.0
    rgb = np.zeros((*on.shape, 3), np.float32)
    rgb[..., 0] = np.clip(on / max(top, 1.0), 0, 1)
    rgb[..., 2] = np.clip(off / max(top, 1.0), 0, 1)
    return rgb


def _thicken(depth: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.dilate(depth, np.ones((3, 3), np.uint8))


def write_preview(
    dataset: str | Path, out: str | Path, split: str = "train", pairs: int = 4
) -> Path:
    """Draw `pairs` pairs spread over `split` into the PNG `out`."""
    from steerfuse.plotting import pyplot

    plt = pyplot(out)
    ds = open_dataset(dataset, split)
    if len(ds) == 0:
        raise SteerfuseError(f"split {split!r} has no pairs", file=str(dataset))
    out = Path(out)
    if out.suffix.lower() != ".png":
        raise SteerfuseError("preview is written as PNG: name the file *.png", file=str(out))
    m = ds.manifest
    res, dp = m["resolution"], m["depth"]
    bev_spec = DepthSpec(
        width=res["width"],
        height=res["height"],
        max_range_m=dp["max_range_m"],
        bev_range_m=dp["bev_range_m"],
    )
    picks = np.unique(np.linspace(0, len(ds) - 1, min(pairs, len(ds))).round().astype(int))
    fig, axes = plt.subplots(len(picks), 4, figsize=(16, 3.2 * len(picks)), squeeze=False)
    for row, i in enumerate(picks):
        item = ds[int(i)]
        events, depth = ds.raw(int(i))
        scan = ds.sequence_info(int(i))["scan"]
        geom = ScanGeometry(
            scan["angle_min"], scan["angle_increment"], scan["range_min"], scan["range_max"]
        )
        ranges = ds.ranges(int(i))[1, : scan["beams"]]
        bev = bev_image(ranges, geom, bev_spec)
        k = int(ds.pair_index[i])
        name = f"{item['sequence']} pair {k}"
        ax = axes[row]
        ax[0].imshow(_thicken(depth[0]), cmap="inferno", vmin=0, vmax=255)
        ax[0].set_title(f"{name}: depth scan k ({dp['view']})")
        ax[1].imshow(_thicken(depth[1]), cmap="inferno", vmin=0, vmax=255)
        ax[1].set_title("depth scan k+1")
        ax[2].imshow(_thicken(bev), cmap="inferno", vmin=0, vmax=255)
        ax[2].set_title(f"bird's-eye view, {dp['bev_range_m']:.0f} m ahead")
        ax[3].imshow(_event_rgb(events))
        n_on, n_off = int(events[0].sum()), int(events[1].sum())
        ax[3].set_title(f"events: {n_on} on (red), {n_off} off (blue)")
        h, w = events.shape[1:]
        # steering arrow: straight up is 0 deg, positive = left
        a = np.radians(item["steering"])
        ax[3].annotate(
            "",
            xy=(w / 2 - 0.35 * h * np.sin(a), h - 0.35 * h * np.cos(a)),
            xytext=(w / 2, h - 1),
            arrowprops={"color": "lime", "width": 2},
        )
        ax[3].text(4, 14, f"steering {item['steering']:+.1f} deg", color="lime", fontsize=10)
        for a_ in ax:
            a_.set_xticks([])
            a_.set_yticks([])
    fig.suptitle(f"{Path(dataset).name} / {split}: {len(ds)} pairs")
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=80)
    plt.close(fig)
    return out
