"""The figures of a spatial run, or several strategies overlaid (issue 30): each requirement of Section 4.1
in 3-D against its threshold over time, and what the actuators were asked and gave, per axis of the base's
own frame and per joint, against their bounds (``chaser.actuators``) and Eq. 26's joint rates."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..requirements import REQUIREMENT, Evaluation
from ..result import Result
from ..scenario.spatial import SpatialScenario
from ..spatial_requirements import base_axes_wrench, spatial_result_metrics
from ._common import plt, save, strategy_color
from .capture import requirement_figure

__all__ = ["ACTUATOR_FIGURES", "REQUIREMENT_FIGURES", "spatial_capture_figures"]

#: The requirements' figures: (figure, series of :func:`~spacecapture.spatial_requirements.
#: spatial_result_metrics`, requirement key (its threshold, unit and name), title, log scale, smoothed).
REQUIREMENT_FIGURES = (
    ("a_distance", "distance", "a_distance", "distance from the contact face to the target's box", False,
     False),
    ("b_target_speed", "target_speed", "b_velocity", "the target's speed relative to the base", True, False),
    ("b_target_spin", "target_spin", "b_angular_velocity",
     "the target's angular velocity relative to the base, magnitude", True, False),
    ("c_base_displacement", "base_displacement", "c_base_position",
     "the base's displacement from its initial position", False, False),
    ("c_base_rotation", "base_rotation", "c_base_attitude",
     "the angle of the base's rotation from its initial attitude", False, False),
    ("d_contact_force", "contact_force", "d_contact_force",
     "contact force (compressive, along the face's normal)", True, True),
)  # fmt: skip

#: The actuators' figures: figure -> title.
ACTUATOR_FIGURES = {
    "actuators_base_force": "base force along each of the base's axes (thrusters)",
    "actuators_base_torque": "base torque about each of the base's axes (wheels)",
    "actuators_joint_torques": "joint torques",
    "actuators_joint_rates": "joint rates (Eq. 26)",
    "actuators_joint_angles": "joint angles (Eq. 26)",
}

_Runs = list[tuple[str, Result, Evaluation, dict[str, np.ndarray]]]


def _requirement(runs: _Runs, scenario: SpatialScenario, row: tuple) -> plt.Figure:
    """One requirement's series against its threshold: the whole run and the impact. On a linear scale the
    threshold is drawn only where it does not flatten the curves into a line (as the planar Fig. 16), and
    said in words either way."""
    _figure, series, key, title, log, smooth = row
    req = REQUIREMENT[key]
    threshold = float(getattr(scenario.requirements, req.field))
    peak = max(float(np.abs(metrics[series]).max()) for _n, _r, _e, metrics in runs)
    drawn = threshold if log or threshold < 5 * peak else None
    ylabel = f"{req.name.split(') ')[1]} [{req.display_unit}]"
    fig = requirement_figure(runs, series, req.display_factor, ylabel, f"{req.name[:3]} {title}", drawn,
                             log=log, smooth=smooth)  # fmt: skip
    said = f"requirement: <= {req.display(threshold)}" + ("" if drawn is not None else " (off the scale)")
    fig.axes[0].text(0.99, 0.92, said, transform=fig.axes[0].transAxes, ha="right", va="top", fontsize=8)
    return fig


def _per_axis(runs: _Runs, title: str, labels: list[str], unit: str, scale: float,
              channels: Callable[[Result], tuple[np.ndarray, np.ndarray | None]],
              limits: np.ndarray | None) -> plt.Figure:  # fmt: skip
    """One row per axis: each run's applied (or measured) values, solid, and, where given, what the
    controller asked, dashed; the bounds dotted where they do not flatten the curves, and said in words.
    ``limits``: (N,) the bound +-limit of each axis, or (N, 2) its [low, high]; None: unlimited."""
    fig, axes = plt.subplots(len(labels), 1, figsize=(7, 1.6 * len(labels) + 0.8), sharex=True)
    axes = np.atleast_1d(axes)
    spans = np.tile([np.inf, -np.inf], (len(labels), 1))  # the smallest and largest value on each axis
    for name, result, _evaluation, _metrics in runs:
        applied, wanted = channels(result)
        color = strategy_color(name)
        for i, ax in enumerate(axes):
            what = "applied" if wanted is not None else "measured"
            shown = applied[:, i] * scale
            ax.plot(result.t, shown, lw=1.1, color=color, label=f"{name} ({what})")
            spans[i] = min(spans[i, 0], shown.min()), max(spans[i, 1], shown.max())
            if wanted is not None and not np.array_equal(wanted[:, i], applied[:, i]):
                ax.plot(result.t, wanted[:, i] * scale, lw=0.8, ls="--", color=color, label=f"{name} (asked)")
    bounds = None if limits is None else np.c_[-limits, limits] if limits.ndim == 1 else limits
    for i, ax in enumerate(axes):
        said = "unlimited"
        if bounds is not None:
            low, high = bounds[i] * scale
            said = f"bound ±{high:.4g} {unit}" if low == -high else f"limits [{low:.4g}, {high:.4g}] {unit}"
            if high - low < 5 * max(spans[i, 1] - spans[i, 0], 1e-300):  # else it flattens the curves
                ax.axhline(high, color="k", ls=":", lw=1, label="bound")
                ax.axhline(low, color="k", ls=":", lw=1)
            else:
                said += " (off the scale)"
        ax.text(0.99, 0.92, said, transform=ax.transAxes, ha="right", va="top", fontsize=8)
        ax.set_ylabel(f"{labels[i]} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def _actuators(runs: _Runs, scenario: SpatialScenario) -> dict[str, plt.Figure]:
    act, n = scenario.chaser.actuators, scenario.chaser.n_links
    joints = [f"θ{i}" for i in range(1, n + 1)]

    def limits(values: tuple[float, ...] | None) -> np.ndarray | None:
        return None if values is None else np.asarray(values, dtype=float)

    def wrench(part: slice) -> Callable[[Result], tuple[np.ndarray, np.ndarray]]:
        return lambda r: (base_axes_wrench(r)[:, part], base_axes_wrench(r, "base_wrench_wanted")[:, part])

    rates = np.full(n, scenario.control.joint_rate_limit)
    parts = {  # figure -> (labels, unit, scale, channels, bounds)
        "actuators_base_force": (["Fx", "Fy", "Fz"], "N", 1.0, wrench(slice(0, 3)), limits(act.force_limits)),
        "actuators_base_torque": (["Mx", "My", "Mz"], "N·m", 1.0, wrench(slice(3, 6)),
                                  limits(act.torque_limits)),
        "actuators_joint_torques": ([f"τ{i}" for i in range(1, n + 1)], "N·m", 1.0,
                                    lambda r: (r["tau"], r["tau_wanted"]), limits(act.joint_limits(n))),
        "actuators_joint_rates": ([f"{j} rate" for j in joints], "deg/s", float(np.degrees(1.0)),
                                  lambda r: (r["joint_rates"], None), rates),
        "actuators_joint_angles": (joints, "deg", float(np.degrees(1.0)), lambda r: (r["joint_angles"], None),
                                   np.asarray(scenario.joint_limits, dtype=float)),
    }  # fmt: skip
    return {name: _per_axis(runs, ACTUATOR_FIGURES[name], *part) for name, part in parts.items()}


def spatial_capture_figures(runs: list[tuple[str, Result, Evaluation]], scenario: SpatialScenario,
                            out: Path) -> dict[str, Path]:  # fmt: skip
    """Write the figures of :data:`REQUIREMENT_FIGURES` and :data:`ACTUATOR_FIGURES` as PNG into ``out``;
    several runs overlaid, one colour per strategy, their stable intervals shaded. Returns name -> path."""
    with_metrics = [(name, result, evaluation, spatial_result_metrics(result, scenario))
                    for name, result, evaluation in runs]  # fmt: skip
    figures = {row[0]: _requirement(with_metrics, scenario, row) for row in REQUIREMENT_FIGURES}
    figures |= _actuators(with_metrics, scenario)
    return {name: save(fig, out / f"{name}.png") for name, fig in figures.items()}
