"""Predictions against ground truth on the test bags, as a PNG (the DVC plots read the CSV)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any


def plot_predictions(rows: Sequence[dict[str, Any]], out: str | Path, *, title: str) -> None:
    """Left: steering over time, one panel row per test sequence; right: predicted vs true."""
    from steerfuse.plotting import pyplot

    plt = pyplot(out)

    sequences = list(dict.fromkeys(r["sequence"] for r in rows)) or ["(none)"]
    fig = plt.figure(figsize=(12, 2.6 * len(sequences) + 1), constrained_layout=True)
    grid = fig.add_gridspec(len(sequences), 3)
    for i, seq in enumerate(sequences):
        ax = fig.add_subplot(grid[i, :2])
        mine = [r for r in rows if r["sequence"] == seq]
        t = [r["t_s"] for r in mine]
        ax.plot(t, [r["truth_deg"] for r in mine], label="ground truth", lw=1.2)
        ax.plot(t, [r["prediction_deg"] for r in mine], label="prediction", lw=1.0)
        ax.set_ylabel("steering [deg]")
        ax.set_title(seq, fontsize=9)
        if i == 0:
            ax.legend(loc="upper right", fontsize=8)
        if i == len(sequences) - 1:
            ax.set_xlabel("time in sequence [s]")
    ax = fig.add_subplot(grid[:, 2])
    truth = [r["truth_deg"] for r in rows]
    pred = [r["prediction_deg"] for r in rows]
    ax.scatter(truth, pred, s=4, alpha=0.5)
    if truth:
        lo, hi = min(min(truth), min(pred)), max(max(truth), max(pred))
        ax.plot([lo, hi], [lo, hi], color="k", lw=0.8, ls="--")
    ax.set_xlabel("ground truth [deg]")
    ax.set_ylabel("prediction [deg]")
    ax.set_aspect("equal", adjustable="datalim")
    fig.suptitle(title)
    fig.savefig(out, dpi=110, format="png")
    plt.close(fig)
