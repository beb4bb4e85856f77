"""Success maps of a campaign: where in the varied keys a capture meets every requirement."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import plt, save

__all__ = ["success_maps"]

_LABELS = {
    "initial.target.speed": ("approach speed [cm/s]", 100.0),
    "initial.target.spin": ("spin [deg/s]", 180.0 / np.pi),
    "initial.target.lateral_offset": ("lateral offset [cm]", 100.0),
    "initial.target.approach_angle": ("approach angle [deg]", 180.0 / np.pi),
    "initial.target.attitude": ("attitude [deg]", 180.0 / np.pi),
}


def _axis(key: str) -> tuple[str, float]:
    return _LABELS.get(key, (key, 1.0))


def success_maps(table, keys: list[str], path: Path, title: str = "") -> Path | None:
    """One panel per strategy: all requirements passed (green) or not (red) over the first two varied keys
    (a grid as cells, random draws as points). Returns None if fewer than two keys vary."""
    if len(keys) < 2:
        return None
    kx, ky = keys[:2]
    (lx, fx), (ly, fy) = _axis(kx), _axis(ky)
    strategies = list(dict.fromkeys(table["strategy"]))
    fig, axes = plt.subplots(1, len(strategies), figsize=(4.6 * len(strategies), 4), squeeze=False)
    for ax, strategy in zip(axes[0], strategies, strict=True):
        group = table[table["strategy"] == strategy]
        x = group[f"value:{kx}"].to_numpy() * fx
        y = group[f"value:{ky}"].to_numpy() * fy
        ok = group["all_passed"].astype(bool).to_numpy()
        xs, ys = np.unique(x), np.unique(y)
        if len(xs) * len(ys) == len(group):  # a full grid: cells
            grid = np.full((len(ys), len(xs)), np.nan)
            for xi, yi, passed in zip(x, y, ok, strict=True):
                grid[np.searchsorted(ys, yi), np.searchsorted(xs, xi)] = passed
            ax.imshow(grid, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto",
                      extent=_extent(xs, ys))  # fmt: skip
            for xi, yi, passed in zip(x, y, ok, strict=True):
                ax.text(xi, yi, "✓" if passed else "✗", ha="center", va="center", fontsize=10)
        else:
            ax.scatter(x[ok], y[ok], c="tab:green", marker="o", label="all passed")
            ax.scatter(x[~ok], y[~ok], c="tab:red", marker="x", label="failed")
            ax.legend(fontsize=8)
        ax.set_xlabel(lx)
        ax.set_ylabel(ly)
        ax.set_title(f"{strategy}: {ok.mean():.0%} of {len(group)} runs pass all five")
    fig.suptitle(title or "Capture envelope: all five requirements of Section 4.1")
    fig.tight_layout()
    return save(fig, path)


def _extent(xs: np.ndarray, ys: np.ndarray) -> list[float]:
    def edges(v: np.ndarray) -> tuple[float, float]:
        step = (v[-1] - v[0]) / (len(v) - 1) if len(v) > 1 else 1.0
        return v[0] - step / 2, v[-1] + step / 2

    return [*edges(xs), *edges(ys)]
