"""The one matplotlib set-up: a file-only backend, and a clear error where it is missing."""

from __future__ import annotations

from types import ModuleType

from steerfuse.errors import SteerfuseError


def pyplot(out: object | None = None) -> ModuleType:
    """`matplotlib.pyplot` on the Agg backend (files only: no display on the car or in CI).

    matplotlib comes with the `train` extra; without it the error names `out`, the figure
    that was to be drawn.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SteerfuseError(
            "drawing figures needs matplotlib (install steerfuse[train])",
            file=None if out is None else str(out),
        ) from None
    return plt
