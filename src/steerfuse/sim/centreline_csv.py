"""Centreline CSV files in the f1tenth_racetracks layout: read with line-level errors, write.

    # x_m, y_m, w_tr_right_m, w_tr_left_m
    0.000, 0.000, 1.100, 1.100
    ...

One point per line, metres; widths are the free width right and left of the direction of
travel (the order of the points). The loop is closed implicitly, from the last point back
to the first, as in the f1tenth_racetracks files (a last point repeating the first is
dropped). Lines starting with `#` and blank lines are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from steerfuse.atomic import write_text_atomic
from steerfuse.errors import SteerfuseError

HEADER = "# x_m, y_m, w_tr_right_m, w_tr_left_m"


class TrackFileError(SteerfuseError):
    """A centreline CSV that is not a usable track (names the file and the line)."""

    def __init__(self, path: str | Path, line: int | None, message: str) -> None:
        where = f"line {line}: " if line is not None else ""
        super().__init__(f"{where}{message}", file=str(path))
        self.line = line


@dataclass(frozen=True)
class Centreline:
    """Points of a closed centreline and their widths, with the file line of each point."""

    points: np.ndarray  # (N, 2) m
    right: np.ndarray  # (N,) m, right of the direction of travel
    left: np.ndarray  # (N,) m
    lines: np.ndarray  # (N,) 1-based line numbers in the file


def read_centreline(path: str | Path, *, min_points: int, close_factor: float) -> Centreline:
    """Parse and check a centreline CSV: four finite numbers a line, positive widths, closed.

    Closed means the gap from the last point back to the first is at most `close_factor`
    times the median point spacing.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise TrackFileError(path, None, "not a text file") from None
    except OSError as exc:
        raise TrackFileError(path, None, f"cannot read ({exc.strerror or exc})") from None
    rows, lines = [], []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != 4:
            raise TrackFileError(
                path,
                number,
                f"{len(fields)} fields, expected 4 (x_m, y_m, w_tr_right_m, w_tr_left_m)",
            )
        try:
            values = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_number(f))
            raise TrackFileError(path, number, f"{bad!r} is not a number") from None
        if not all(math.isfinite(v) for v in values):
            raise TrackFileError(path, number, "NaN or infinite value")
        if values[2] <= 0 or values[3] <= 0:
            raise TrackFileError(path, number, "widths must be positive")
        rows.append(values)
        lines.append(number)
    if len(rows) < min_points:
        raise TrackFileError(
            path, lines[-1] if lines else None, f"{len(rows)} points, a track needs >= {min_points}"
        )
    data = np.array(rows)
    numbers = np.array(lines)
    if np.array_equal(data[-1, :2], data[0, :2]):  # explicitly closed: drop the repeat
        data, numbers = data[:-1], numbers[:-1]
    step = np.hypot(*np.diff(data[:, :2], axis=0).T)
    repeat = np.flatnonzero(step == 0)
    if len(repeat):
        raise TrackFileError(path, int(numbers[repeat[0] + 1]), "repeats the previous point")
    gap = float(np.hypot(*(data[0, :2] - data[-1, :2])))
    spacing = float(np.median(step))
    if gap > close_factor * spacing:
        raise TrackFileError(
            path,
            int(numbers[-1]),
            f"the centreline does not close: the last point is {gap:.3f} m from the first "
            f"(median spacing {spacing:.3f} m, at most {close_factor:g}x allowed)",
        )
    return Centreline(data[:, :2].copy(), data[:, 2].copy(), data[:, 3].copy(), numbers)


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def format_centreline(points: np.ndarray, right: np.ndarray, left: np.ndarray) -> str:
    """The CSV text of a closed centreline (the loop closes from the last point to the first)."""
    body = "\n".join(
        f"{x:.6f}, {y:.6f}, {r:.6f}, {w:.6f}"
        for (x, y), r, w in zip(points.tolist(), right.tolist(), left.tolist(), strict=True)
    )
    return f"{HEADER}\n{body}\n"


def write_centreline(path: str | Path, points: np.ndarray, right: np.ndarray, left: np.ndarray):
    """Write the CSV atomically (a failed write leaves no file)."""
    write_text_atomic(path, format_centreline(points, right, left))
