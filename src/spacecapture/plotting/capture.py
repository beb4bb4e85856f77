"""Figures 12-20 of the paper for one run, or several strategies overlaid (Fig. 10-17 style comparison)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..layout import ChainLayout
from ..requirements import Evaluation, capture_metrics
from ..result import Result
from ..scenario import Scenario
from ._common import plt, save, strategy_color

__all__ = ["capture_figures", "requirement_figure"]


def _finish(ax, ylabel: str, threshold: float | None = None, symmetric: bool = False) -> None:
    if threshold is not None:
        ax.axhline(threshold, color="k", ls=":", lw=1, label="requirement")
        if symmetric:
            ax.axhline(-threshold, color="k", ls=":", lw=1)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)


def _shade_stable(ax, evaluation: Evaluation, t_end: float, color: str) -> None:
    if evaluation.stable_since is not None:
        ax.axvspan(evaluation.stable_since, t_end, color=color, alpha=0.08, lw=0)


#: The window of the impact drawn beside each whole-run figure [s].
IMPACT_WINDOW = 3.0


def requirement_figure(runs, key: str, scale: float, ylabel: str, title: str,  # noqa: PLR0913 (a figure's options)
                       threshold=None, symmetric=False, log: bool = False, smooth: bool = False):  # fmt: skip
    """The whole run, and beside it the impact (the first ``IMPACT_WINDOW`` seconds) on the same scale:
    ``runs`` as ``(name, result, evaluation, series)``, the series ``key`` of ``series`` (else the channel
    of the result) times ``scale``, the threshold dotted; planar and spatial runs alike."""
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(10, 3), width_ratios=[2, 1], sharey=True)
    for name, result, evaluation, metrics in runs:
        color = strategy_color(name)
        values = metrics[key] if key in metrics else result[key]
        values = np.abs(values) if log else values
        for axis in (ax, zoom):
            _series(axis, result.t, values * scale, color, name, smooth)
            _shade_stable(axis, evaluation, result.t[-1], color)
    for axis in (ax, zoom):
        _finish(
            axis, ylabel if axis is ax else "", None if threshold is None else threshold * scale, symmetric
        )
        axis.set_xlabel("time [s]")
    if log:
        ax.set_yscale("symlog", linthresh=threshold * scale / 10 if threshold else 1e-3)
        ax.set_ylim(bottom=0)
    start = min(float(result.t[0]) for _n, result, _e, _m in runs)
    zoom.set_xlim(start, start + IMPACT_WINDOW)
    zoom.set_title(f"the impact: first {IMPACT_WINDOW:g} s", fontsize=9)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def _series(ax, t: np.ndarray, values: np.ndarray, color: str, name: str, smooth: bool) -> None:
    """One run's curve; ``smooth``: the raw samples light, and their mean over 50 ms (the contact rattles:
    brief touches of a few ms)."""
    if not smooth:
        ax.plot(t, values, lw=1.2, color=color, label=name)
        return
    ax.plot(t, values, lw=0.5, color=color, alpha=0.35)
    width = max(1, int(round(0.05 / np.median(np.diff(t))))) if len(t) > 1 else 1
    width = min(width, len(values))  # a run that ended early may be shorter than 50 ms
    mean = np.convolve(values, np.ones(width) / width, mode="same")
    ax.plot(t, mean, lw=1.4, color=color, label=f"{name} (50 ms mean; light: raw)")


def _base(runs, scenario):
    req = scenario.requirements
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    rows = [("x0 [mm]", 0, 1e3, "cm", 100.0), ("y0 [mm]", 1, 1e3, "cm", 100.0),
            ("th0 [deg]", 2, np.degrees(1.0), "deg", np.degrees(1.0))]  # fmt: skip
    peaks = np.zeros(3)
    for name, result, _evaluation, _metrics in runs:
        q = result["q"]
        for ax, (_label, i, scale, _unit, _f) in zip(axes, rows, strict=True):
            values = (q[:, i] - q[0, i]) * scale
            peaks[i] = max(peaks[i], np.abs(values).max())
            ax.plot(result.t, values, lw=1.2, color=strategy_color(name), label=name)
    for ax, (label, i, scale, unit, factor) in zip(axes, rows, strict=True):
        limit = req.base_attitude if i == 2 else req.base_position
        # the requirement is drawn only where it does not flatten the curves into a line
        _finish(ax, label, limit * scale if limit * scale < 5 * peaks[i] else None, symmetric=True)
        ax.text(0.99, 0.92, f"requirement: |Δ| <= {limit * factor:g} {unit}", transform=ax.transAxes,
                ha="right", va="top", fontsize=8)  # fmt: skip
    axes[0].set_title("Fig. 16: base position and attitude (from the initial pose)")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("time [s]")
    return fig


def _joints(runs, scenario, order: int):
    ctrl = scenario.control
    n = scenario.chaser.n_links
    joints = ChainLayout(n).joints
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.0 * n + 0.6), sharex=True)
    axes = np.atleast_1d(axes)
    for name, result, _evaluation, _metrics in runs:
        values = result["q" if order == 0 else "qd"][:, joints]
        if order == 2:
            values = np.gradient(values, result.t, axis=0) if len(result.t) > 1 else np.zeros_like(values)
        commanded = result.channels.get("joint_acceleration") if order == 2 else None
        for i, ax in enumerate(axes):
            label = f"{name} (measured)" if order == 2 else name
            ax.plot(result.t, np.degrees(values[:, i]), lw=1.0, color=strategy_color(name), label=label)
            if commanded is not None:
                ax.plot(result.t, np.degrees(commanded[:, i]), lw=0.8, ls="--", color=strategy_color(name),
                        label=f"{name} (asked of the plant)")  # fmt: skip
    for i, ax in enumerate(axes):
        if order == 0:
            lo, hi = np.degrees(ctrl.joint_angle_limits[i])
            ax.axhline(lo, color="k", ls=":", lw=1)
            ax.axhline(hi, color="k", ls=":", lw=1, label="limit (Eq. 26)")
            unit = "deg"
        else:
            limit = np.degrees(ctrl.joint_rate_limit if order == 1 else ctrl.joint_acceleration_limit)
            ax.axhline(limit, color="k", ls=":", lw=1, label="limit (Eq. 26)")
            ax.axhline(-limit, color="k", ls=":", lw=1)
            unit = "deg/s" if order == 1 else "deg/s²"
        ax.set_ylabel(f"θ{i + 1}{'' if order == 0 else ' rate' if order == 1 else ' accel.'} [{unit}]")
        ax.grid(alpha=0.3)
    titles = {0: "Fig. 18: joint angles", 1: "Fig. 19: joint rates",
              2: "Fig. 20: joint accelerations (Eq. 26 bounds what is asked)"}  # fmt: skip
    title = titles[order]
    axes[0].set_title(title)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("time [s]")
    return fig


def capture_figures(
    runs: list[tuple[str, Result, Evaluation]], scenario: Scenario, out: Path, prefix: str = ""
) -> dict[str, Path]:
    """Write Fig. 12-20 as PNG into ``out``; several runs are overlaid, one colour per strategy, their stable
    intervals shaded. Returns name -> path."""
    req = scenario.requirements
    with_metrics = [
        (name, result, evaluation, capture_metrics(result, scenario)) for name, result, evaluation in runs
    ]
    figures = {
        "fig12_distance": requirement_figure(with_metrics, "distance", 100.0, "distance [cm]",
                                  "Fig. 12: distance from the contact face to the target", req.distance),
        "fig13_relative_attitude": requirement_figure(with_metrics, "relative_attitude", np.degrees(1.0),
                                           "relative attitude [deg]",
                                           "Fig. 13: attitude of the plate relative to the target face"),
        "fig14_target_velocity": requirement_figure(with_metrics, "target_speed", 100.0, "speed [cm/s]",
                                         "Fig. 14: target velocity relative to the base", req.velocity,
                                         log=True),
        "fig15_target_angular_velocity": requirement_figure(with_metrics, "target_spin", np.degrees(1.0),
                                                 "angular velocity [deg/s]",
                                                 "Fig. 15: target angular velocity relative to the base",
                                                 req.angular_velocity, symmetric=True),
        "fig16_base_pose": _base(with_metrics, scenario),
        "fig17_contact_force": requirement_figure(with_metrics, "contact_force", 1.0, "contact force [N]",
                                       "Fig. 17: contact force (compressive, along the tool axis)",
                                       req.contact_force, log=True, smooth=True),
        "fig18_joint_angles": _joints(with_metrics, scenario, 0),
        "fig19_joint_rates": _joints(with_metrics, scenario, 1),
        "fig20_joint_accelerations": _joints(with_metrics, scenario, 2),
    }  # fmt: skip
    return {name: save(fig, out / f"{prefix}{name}.png") for name, fig in figures.items()}
