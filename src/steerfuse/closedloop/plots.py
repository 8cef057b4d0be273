"""A row's laps as pictures: paths on each track, and steering over time (matplotlib)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.collections import LineCollection

from steerfuse.atomic import atomic_path
from steerfuse.config import Params
from steerfuse.config.drive import DriveStart
from steerfuse.plotting import pyplot

plt = pyplot()


def track_label(track: str, seed: int) -> str:
    """`hall/201`; a circuit file by its stem."""
    return f"{Path(track).stem if '/' in track or '.' in track else track}/{seed}"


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


def _on(track: DriveStart, laps: list[dict]) -> list[dict]:
    return [d for d in laps if (d["track"], d["seed"]) == (track.track, track.seed)]


def draw_track(ax, params: Params, track: DriveStart) -> None:
    from steerfuse.closedloop.laps import track_walls

    a, b = track_walls(params, track)
    ax.add_collection(LineCollection(list(zip(a, b, strict=True)), colors="0.3", lw=1))
    ax.set_aspect("equal")


def draw_laps(ax, laps: list[dict], color: str, label: str, lw: float = 1.2) -> None:
    """Each lap's path, its start (dot) and where it touched a wall (cross)."""
    for k, d in enumerate(laps):
        x, y = d["path"]["x"], d["path"]["y"]
        ax.plot(x, y, color=color, lw=lw, alpha=0.8, label=label if k == 0 else None)
        ax.plot(x[:1], y[:1], "o", color=color, ms=3)
        if d.get("collision_xy") is not None:
            ax.plot(*d["collision_xy"], "x", color="tab:red", ms=8, mew=2)


def trajectory_plot(
    params: Params,
    name: str,
    tracks: tuple[DriveStart, ...],
    drives: list[dict],
    experts: list[dict],
    path: Path,
) -> Path:
    """Per track: walls, the expert's and the row's laps, where the car touched a wall."""
    fig, axes = _grid(len(tracks), (5.0, 4.5))
    for ax, t in zip(axes, tracks, strict=False):
        draw_track(ax, params, t)
        mine = _on(t, drives)
        if experts:
            draw_laps(ax, _on(t, experts), "tab:green", "expert", lw=0.8)
        draw_laps(ax, mine, "tab:blue", name)
        done = sum(d["completed"] for d in mine)
        ax.set_title(f"{track_label(t.track, t.seed)}: {done}/{len(mine)} laps", fontsize=9)
        ax.autoscale()
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"closed loop: {name} (x: wall contact)")
    fig.tight_layout()
    return _save(fig, path)


def steering_plot(
    name: str,
    tracks: tuple[DriveStart, ...],
    drives: list[dict],
    experts: list[dict],
    path: Path,
) -> Path:
    """The steering command in force over each track's first lap, the row's and the expert's."""
    fig, axes = _grid(len(tracks), (5.0, 3.0))
    for ax, t in zip(axes, tracks, strict=False):
        for laps, color, label in ((experts, "tab:green", "expert"), (drives, "tab:blue", name)):
            first = _on(t, laps)[:1]
            for d in first:
                s = d["series"]
                ax.plot(s["t_s"], s["steering_deg"], color=color, lw=1, label=label)
        ax.set_title(f"{track_label(t.track, t.seed)}, lap 0", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("steering [deg]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
