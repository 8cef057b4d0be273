"""A row's drives as pictures: paths on the track, and steering over time (matplotlib)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.collections import LineCollection

from steerfuse.atomic import atomic_path
from steerfuse.closedloop.loop import DriveLog
from steerfuse.plotting import pyplot

plt = pyplot()


def _grid(n: int, size: tuple[float, float]):
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def trajectory_plot(
    name: str, logs: list[DriveLog], experts: list[DriveLog | None], path: Path
) -> Path:
    """Walls, the expert's and the row's paths and where the car touched a wall, per start."""
    fig, axes = _grid(len(logs), (5.0, 4.5))
    for ax, log, ref in zip(axes, logs, experts, strict=True):
        if log.walls is not None:
            a, b = log.walls
            ax.add_collection(LineCollection(list(zip(a, b, strict=True)), colors="0.3", lw=1))
        if ref is not None:
            ax.plot(ref.x, ref.y, color="tab:green", lw=1.2, label="expert")
        ax.plot(log.x, log.y, color="tab:blue", lw=1.2, label=name)
        ax.plot(log.x[:1], log.y[:1], "o", color="tab:blue", ms=4)
        if log.collision_xy is not None:
            ax.plot(*log.collision_xy, "x", color="tab:red", ms=10, mew=2, label="collision")
        ax.set_title(f"{log.track} seed {log.seed}: {log.end}", fontsize=9)
        ax.set_aspect("equal")
        ax.autoscale()
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"closed loop: {name}")
    fig.tight_layout()
    return _save(fig, path)


def steering_plot(
    name: str, logs: list[DriveLog], experts: list[DriveLog | None], path: Path
) -> Path:
    """The steering command in force over time, the row's beside the expert's."""
    fig, axes = _grid(len(logs), (5.0, 3.0))
    for ax, log, ref in zip(axes, logs, experts, strict=True):
        if ref is not None:
            ax.plot(ref.t_s, ref.steering_deg, color="tab:green", lw=1, label="expert")
        ax.plot(log.t_s, log.steering_deg, color="tab:blue", lw=1, label=name)
        ax.set_title(f"{log.track} seed {log.seed}", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("steering [deg]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
