"""Momentum accounting of a run: the impulses that entered the system against the momentum it gained.

Three balances, linear (N*s) and angular (N*m*s about the world origin), each over any window:

- **total**: the base thrusters are the only external action on chaser and target together, so the
  change of their total momentum equals the base wrench's impulse. It checks the engine and the logged
  (applied) base wrench; it shares no data with the contact channel.
- **chaser**: the chaser's momentum changes by the base impulse minus the contact impulse on the target
  (the target pushes back). It checks the logged contact force against the chaser's own motion.
- **target**: the target's momentum changes by the contact impulse alone (about its centre of mass for
  the angular part). The contact channel is built from the target's momentum (``applied_contact_wrench``),
  so this one holds to rounding by construction; it is reported for completeness.

The base wrench is held over each control period and logged as applied: its impulse is exact when the log
period equals the control period (the default); the moments of the forces about the origin use the mean of
the point of application at the ends of each interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layout import ChainLayout
from .result import Result
from .scenario import Scenario

__all__ = ["MomentumBalance", "momentum_balance"]


def _moment(points: np.ndarray, force: np.ndarray) -> np.ndarray:
    """z-moment about the origin of forces (T, 2) acting at points (T, 2)."""
    return points[:, 0] * force[:, 1] - points[:, 1] * force[:, 0]


def _impulse(t: np.ndarray, wrench: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Cumulative impulse (T, 3) of wrenches [fx, fy, m about the point] held over each interval, the
    angular part about the world origin."""
    dt = np.diff(t)[:, None]
    mid = 0.5 * (points[1:] + points[:-1])
    about_origin = np.column_stack([wrench[:-1, :2], wrench[:-1, 2] + _moment(mid, wrench[:-1, :2])])
    return np.vstack([np.zeros((1, 3)), np.cumsum(about_origin * dt, axis=0)])


@dataclass(frozen=True)
class MomentumBalance:
    """Momenta and cumulative impulses of a run, each (T, 3) as [px, py, L about the origin].

    ``chaser`` and ``target`` are the momenta, ``base_impulse`` and ``contact_impulse`` (on the target)
    the cumulative impulses from t[0]. ``scale`` is the target's initial linear momentum magnitude
    (N*s), the yardstick of the relative errors.
    """

    t: np.ndarray
    chaser: np.ndarray
    target: np.ndarray
    base_impulse: np.ndarray
    contact_impulse: np.ndarray
    scale: float

    def _pairs(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {
            "total": (self.chaser + self.target, self.base_impulse),
            "chaser": (self.chaser, self.base_impulse - self.contact_impulse),
            "target": (self.target, self.contact_impulse),
        }

    def errors(self, window: float = 1.0) -> dict[str, dict[str, float]]:
        """For each balance, the largest |impulse - momentum change| over every window of ``window``
        seconds (starting at each second) and over the whole run, linear [N*s] and angular [N*m*s], and
        the linear one relative to ``scale``, the momentum the target brought."""
        t = self.t
        starts = np.searchsorted(t, np.arange(t[0], t[-1] - window + 1e-9, 1.0))
        ends = np.searchsorted(t, t[starts] + window - 1e-9)
        bounds = [*zip(starts, np.minimum(ends, len(t) - 1), strict=True), (0, len(t) - 1)]
        out = {}
        for name, (momentum, impulse) in self._pairs().items():
            lin, ang = 0.0, 0.0
            for a, b in bounds:
                change, given = momentum[b] - momentum[a], impulse[b] - impulse[a]
                miss = np.abs(given - change)
                lin, ang = max(lin, float(np.hypot(*miss[:2]))), max(ang, float(miss[2]))
            out[name] = {"linear": lin, "angular": ang, "relative": lin / self.scale}
        return out

    def summary(self) -> dict[str, float | dict]:
        """The errors and the impulses over the whole run (what report.html and ``run --json`` show)."""
        return {
            "base_impulse_linear": float(np.hypot(*self.base_impulse[-1, :2])),
            "contact_impulse_linear": float(np.hypot(*self.contact_impulse[-1, :2])),
            "target_initial_momentum": self.scale,
            "errors_1s_windows": self.errors(1.0),
        }


def momentum_balance(result: Result, scenario: Scenario | None = None) -> MomentumBalance:
    """The momentum accounting of a run (see the module's docstring)."""
    from .model import controller_model

    if scenario is None:
        scenario = Scenario.model_validate(result.metadata["scenario"])
    layout = ChainLayout(scenario.chaser.n_links)
    dyn = controller_model(scenario)
    t, q, qd = result.t, result["q"], result["qd"]
    chaser = dyn.momentum_series(q, qd)
    target = scenario.target
    pose, twist = result["target_pose"], result["target_twist"]
    linear = target.mass * twist[:, :2]
    target_momentum = np.column_stack([linear, target.inertia * twist[:, 2] + _moment(pose[:, :2], linear)])
    contact = np.column_stack([result["contact_force_vector"], result["contact_torque"]])
    return MomentumBalance(
        t=t,
        chaser=chaser,
        target=target_momentum,
        base_impulse=_impulse(t, result["base_wrench"], q[:, layout.base][:, :2]),
        contact_impulse=_impulse(t, contact, pose[:, :2]),
        scale=float(target.mass * np.hypot(*twist[0, :2])) or 1.0,
    )
