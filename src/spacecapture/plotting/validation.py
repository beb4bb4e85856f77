"""Figures 6-9 of the paper: base and joint accelerations, model against engine, and their errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..validation import ModelValidation
from ._common import plt, save

_UNITS = {"x0": "m/s²", "y0": "m/s²", "z0": "m/s²"}


def _label(name: str) -> str:
    return f"{name} accel. [{_UNITS.get(name, 'rad/s²')}]"


def _accelerations(v: ModelValidation, idx: list[int], title: str) -> plt.Figure:
    fig, axes = plt.subplots(len(idx), 1, figsize=(7, 2.2 * len(idx)), sharex=True)
    for ax, i in zip(np.atleast_1d(axes), idx, strict=True):
        name = v.coordinate_names[i]
        ax.plot(v.t, v.qdd_engine[:, i], lw=2.5, color="0.7", label="MuJoCo (engine)")
        ax.plot(v.t, v.qdd_model[:, i], lw=1.0, ls="--", color="C0", label="model, Eq. 3")
        ax.set_ylabel(_label(name))
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="best", fontsize=8)
    np.atleast_1d(axes)[0].set_title(title)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    return fig


def _errors(v: ModelValidation, idx: list[int], title: str) -> plt.Figure:
    fig, axes = plt.subplots(len(idx), 1, figsize=(7, 2.2 * len(idx)), sharex=True)
    rel = v.statewise_max_rel_error
    for ax, i in zip(np.atleast_1d(axes), idx, strict=True):
        name = v.coordinate_names[i]
        scale = np.abs(v.qdd_engine[:, i]).max()
        pct = 100 * v.acceleration_error[:, i] / scale if scale > 0 else v.acceleration_error[:, i] * 0
        ax.plot(v.t, pct, lw=1.0, color="C3")
        ax.set_ylabel(f"{name} error [%]")
        ax.text(
            0.99,
            0.9,
            f"max {100 * rel[name]:.2e} %",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
        )
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_title(title + " (model − engine, % of the engine's peak)")
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    return fig


def validation_figures(v: ModelValidation, out: Path) -> dict[str, Path]:
    """Write fig6..fig9 PNGs into ``out``; returns name -> path."""
    n_links = len(v.joint_torques)
    base = list(range(v.base_size))
    joints = list(range(v.base_size, v.base_size + n_links))
    return {
        "fig6_base_accelerations": save(
            _accelerations(v, base, "Base accelerations"), out / "fig6_base_accelerations.png"
        ),
        "fig7_base_errors": save(_errors(v, base, "Base acceleration errors"), out / "fig7_base_errors.png"),
        "fig8_joint_accelerations": save(
            _accelerations(v, joints, "Joint accelerations"), out / "fig8_joint_accelerations.png"
        ),
        "fig9_joint_errors": save(
            _errors(v, joints, "Joint acceleration errors"), out / "fig9_joint_errors.png"
        ),
    }
