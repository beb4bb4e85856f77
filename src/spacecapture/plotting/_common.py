"""Shared figure set-up: a non-interactive back end and one way to save."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plt", "save", "strategy_color"]

#: The built-in strategies keep their colours in every figure; any other strategy gets the next free
#: colour of the default cycle, the same one in every figure of a process.
_COLORS = {"combined": "C0", "independent": "C3", "none": "0.5"}
_FREE = ["C1", "C2", "C4", "C5", "C6", "C8", "C9", "C7"]


def save(fig: plt.Figure, path: Path) -> Path:
    from ..writing import write_via

    path.parent.mkdir(parents=True, exist_ok=True)
    try:  # a fresh name, then renamed: never through a link, never a figure cut short
        write_via(path, lambda tmp: fig.savefig(tmp, dpi=120, bbox_inches="tight", format=path.suffix[1:]))
    finally:
        plt.close(fig)
    return path


def strategy_color(name: str) -> str:
    """The colour of a strategy's lines."""
    if name not in _COLORS:
        used = set(_COLORS.values())
        free = [c for c in _FREE if c not in used]
        _COLORS[name] = free[0] if free else _FREE[len(_COLORS) % len(_FREE)]
    return _COLORS[name]
