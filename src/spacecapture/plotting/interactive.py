"""The time series of a run's requirements as one interactive figure (plotly), to zoom into the impact and
read values off: embedded in report.html with its script inline, once, so the page stays one
self-contained file that fetches nothing."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..result import Result
from ..scenario import Scenario
from ..scenario.spatial import SpatialScenario
from ..spatial_requirements import requirement_series
from ._common import strategy_color

__all__ = ["interactive_figure"]

#: (title, channel or metric, scale, unit) of each row.
_ROWS = (
    ("(a) distance from the contact face to the target", "distance", 100.0, "cm"),
    ("(b) target speed relative to the base", "target_speed", 100.0, "cm/s"),
    ("(b) target angular velocity relative to the base", "target_spin", float(np.degrees(1.0)), "deg/s"),
    ("(c) base displacement", "base_displacement", 100.0, "cm"),
    ("(c) base rotation", "base_rotation", float(np.degrees(1.0)), "deg"),
    ("(d) contact force", "contact_force", 1.0, "N"),
)


def _samples(t: np.ndarray, impact: float = 3.0, rest: int = 4000) -> np.ndarray:
    """The rows drawn: every sample of the first ``impact`` seconds, about ``rest`` of the remainder."""
    head = np.flatnonzero(t <= t[0] + impact)
    tail = np.flatnonzero(t > t[0] + impact)
    step = max(1, len(tail) // rest)
    return np.concatenate([head, tail[::step], tail[-1:]]) if len(tail) else head


def interactive_figure(runs: list[tuple[str, Result, Any]], scenario: Scenario | SpatialScenario) -> str:
    """The HTML of one figure (its plotly script inline) of the requirements' time series of ``runs``,
    one colour per strategy, the thresholds dotted; "" for runs that logged nothing."""
    from matplotlib.colors import to_hex
    from plotly.subplots import make_subplots

    logged = [(name, result) for name, result, _e in runs if len(result.t) > 1]
    if not logged:
        return ""
    req = scenario.requirements
    thresholds = {"distance": req.distance, "target_speed": req.velocity,
                  "target_spin": req.angular_velocity, "base_displacement": req.base_position,
                  "base_rotation": req.base_attitude, "contact_force": req.contact_force}  # fmt: skip
    fig = make_subplots(rows=len(_ROWS), cols=1, shared_xaxes=True, vertical_spacing=0.03,
                        subplot_titles=[f"{title} [{unit}]" for title, _k, _s, unit in _ROWS])  # fmt: skip
    for name, result in logged:
        metrics = requirement_series(result, scenario)
        rows = _samples(result.t)
        for i, (_title, key, scale, unit) in enumerate(_ROWS, start=1):
            values = (metrics[key] if key in metrics else result[key])[rows] * scale
            line = {"color": to_hex(strategy_color(name)), "width": 1.2}
            fig.add_scatter(x=result.t[rows], y=values, name=name, legendgroup=name, showlegend=i == 1,
                            line=line, row=i, col=1,
                            hovertemplate=f"%{{x:.3f}} s, %{{y:.4g}} {unit}<extra>{name}</extra>",
                            )  # fmt: skip
    for i, (_title, key, scale, _unit) in enumerate(_ROWS, start=1):
        signed = key in ("target_spin", "base_rotation") and isinstance(scenario, Scenario)  # 3-D: magnitudes
        for sign in (1, -1) if signed else (1,):
            fig.add_hline(y=sign * thresholds[key] * scale, line={"dash": "dot", "width": 1}, row=i, col=1)
    fig.update_xaxes(title_text="time [s]", row=len(_ROWS), col=1)
    fig.update_layout(height=220 * len(_ROWS), margin={"l": 60, "r": 20, "t": 40, "b": 40},
                      template="simple_white")  # fmt: skip
    return fig.to_html(full_html=False, include_plotlyjs=True, include_mathjax=False,
                       config={"displaylogo": False})  # fmt: skip
