"""Section 4.2: the model against the engine under constant joint torques, no base control, no contact."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ScenarioError
from .model import ChainModel, controller_model
from .scenario import Scenario
from .watch import run_duration

__all__ = ["ModelValidation", "validate_model", "PAPER_MAX_ERRORS"]

#: Section 4.2: maximum acceleration errors of the paper's model against Adams during 3-5 s, percent.
PAPER_MAX_ERRORS: dict[str, float] = {
    "x0": 3.83,
    "y0": 4.27,
    "th0": 3.28,
    "th1": 3.21,
    "th2": 6.27,
    "th3": 6.10,
}

#: The interval over which the paper reports its errors, s.
PAPER_WINDOW = (3.0, 5.0)


@dataclass(frozen=True)
class ModelValidation:
    """Engine trajectory, model accelerations along it, and the model integrated on its own.

    Arrays are (T, n) in the coordinate order of :class:`ChaserDynamics`; ``t`` is (T,) in s. A spatial
    chaser's (:mod:`spacecapture.spatial_validation`): ``q_engine`` and ``q_model`` (T, nq) are MuJoCo's
    ``qpos`` (the base's attitude a quaternion), the rates, accelerations and ``coordinate_names`` its (T, nv)
    ``qvel`` coordinates, ``q_difference`` (T, nv) the model's position less the engine's in them, and the
    base has ``base_size`` = 6 coordinates (3 in the plane).
    """

    coordinate_names: tuple[str, ...]
    joint_torques: tuple[float, ...]
    t: np.ndarray
    q_engine: np.ndarray
    qd_engine: np.ndarray
    qdd_engine: np.ndarray
    qdd_model: np.ndarray
    q_model: np.ndarray
    integrator: str
    physics_step: float
    backend: str
    extra: dict = field(default_factory=dict)
    q_difference: np.ndarray | None = None
    base_size: int = 3

    def _per_coordinate(self, values: np.ndarray) -> dict[str, float]:
        return {name: float(v) for name, v in zip(self.coordinate_names, values, strict=True)}

    @property
    def acceleration_error(self) -> np.ndarray:
        """Model minus engine acceleration, (T, n)."""
        return self.qdd_model - self.qdd_engine

    def statewise_rel_error(self, window: tuple[float, float] | None = None) -> dict[str, float]:
        """max |qdd_model - qdd_engine| / max |qdd_engine| per coordinate, over the run or a window."""
        mask = (
            np.ones_like(self.t, dtype=bool)
            if window is None
            else (self.t >= window[0]) & (self.t <= window[1])
        )
        if not mask.any():
            return {}
        err = np.abs(self.acceleration_error[mask]).max(axis=0)
        scale = np.abs(self.qdd_engine[mask]).max(axis=0)
        rel = np.divide(err, scale, out=np.zeros_like(err), where=scale > 0)
        return self._per_coordinate(rel)

    @property
    def statewise_max_rel_error(self) -> dict[str, float]:
        return self.statewise_rel_error()

    @property
    def statewise_max_abs_error(self) -> dict[str, float]:
        return self._per_coordinate(np.abs(self.acceleration_error).max(axis=0))

    @property
    def trajectory_max_abs_error(self) -> dict[str, float]:
        """max |q_model - q_engine| per coordinate [m or rad]: the model integrated on its own."""
        difference = self.q_model - self.q_engine if self.q_difference is None else self.q_difference
        return self._per_coordinate(np.abs(difference).max(axis=0))

    def summary(self) -> dict:
        window = PAPER_WINDOW if self.t[-1] >= PAPER_WINDOW[1] else None
        return {
            "joint_torques": list(self.joint_torques),
            "duration": float(self.t[-1]),
            "physics_step": self.physics_step,
            "integrator": self.integrator,
            "model_backend": self.backend,
            "statewise_max_rel_error": self.statewise_max_rel_error,
            "statewise_max_abs_error": self.statewise_max_abs_error,
            "statewise_rel_error_3_5s": self.statewise_rel_error(window) if window else None,
            "trajectory_max_abs_error": self.trajectory_max_abs_error,
            "paper_max_rel_error_percent_3_5s": PAPER_MAX_ERRORS,
        }


#: The model's integration stops past this many evaluations (the paper's case takes about 3000).
MAX_MODEL_EVALUATIONS = 200_000


class _TooStiff(Exception):
    """The model's integration ran past ``MAX_MODEL_EVALUATIONS``."""


def _model_checked(scenario: Scenario) -> Scenario:
    """The scenario whose controllers' model Section 4.2 checks against the engine: with control.model
    "auto", the symbolic model wherever it can be derived (up to MAX_SYMBOLIC_LINKS; "auto" runs give the
    engine's beyond AUTO_SYMBOLIC_LINKS, which checked against the engine would check only the
    integration); otherwise the model asked for."""
    from .scenario.schema import MAX_SYMBOLIC_LINKS

    if scenario.control.model != "auto" or scenario.chaser.n_links > MAX_SYMBOLIC_LINKS:
        return scenario
    control = scenario.control.model_copy(update={"model": "symbolic"})
    return scenario.model_copy(update={"control": control})


def validate_model(
    scenario: Scenario,
    joint_torques: tuple[float, ...] | None = None,
    duration: float | None = None,
    *,
    dynamics: ChainModel | None = None,
) -> ModelValidation:
    """Run the Section 4.2 experiment.

    Parameters
    ----------
    scenario : Scenario
        Chaser, initial state, physics step and integrator.
    joint_torques : (N,) sequence, [N*m], optional
        Constant joint torques; default ``scenario.validation.joint_torques``.
    duration : float, [s], optional
        Default ``scenario.validation.duration``.
    dynamics : ChaserDynamics, optional
        A model already built for ``scenario.chaser``.
    """
    import mujoco

    from .plant.scene import chaser_model, initial_chaser_state

    torques = checked_torques(scenario, joint_torques)
    duration = run_duration(duration, scenario.validation.duration)
    dyn = dynamics or controller_model(_model_checked(scenario))
    model = chaser_model(scenario)
    data = mujoco.MjData(model)
    q0, qd0 = initial_chaser_state(scenario)
    data.qpos[:] = q0
    data.qvel[:] = qd0
    n = dyn.n
    applied = np.zeros(n)
    applied[dyn.layout.joints] = torques
    t, q_e, qd_e, qdd_e = engine_trajectory(model, data, applied, duration, torques, n)

    wrench = np.zeros(3)
    tau = np.array(torques)
    qdd_m = np.array([dyn.forward_dynamics(q_e[k], qd_e[k], wrench, tau) for k in range(len(t))])

    def rhs(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[n:], dyn.forward_dynamics(x[:n], x[n:], wrench, tau)])

    x = integrated(rhs, np.concatenate([q0, qd0]), t, torques)
    return ModelValidation(
        coordinate_names=dyn.coordinate_names,
        joint_torques=torques,
        t=t,
        q_engine=q_e,
        qd_engine=qd_e,
        qdd_engine=qdd_e,
        qdd_model=qdd_m,
        q_model=x[:, :n].copy(),
        integrator=scenario.simulation.integrator,
        physics_step=scenario.simulation.physics_step,
        backend=dyn.backend,
    )


def checked_torques(scenario: Any, joint_torques: tuple[float, ...] | None) -> tuple[float, ...]:
    """The validation's constant joint torques [N*m]: ``joint_torques``, else the scenario's
    ``[validation]``; one per link and finite, else a :class:`ScenarioError`."""
    n_links = scenario.chaser.n_links
    given = joint_torques if joint_torques is not None else scenario.validation.joint_torques
    torques = tuple(float(x) for x in (given or ()))
    if len(torques) != n_links:
        raise ScenarioError(
            f"joint_torques = {list(torques)}: {len(torques)} values for {n_links} links; give one per link"
        )
    if not all(np.isfinite(torques)):
        raise ScenarioError(f"joint_torques = {list(torques)}: every torque must be a finite number [N*m]")
    return torques


def engine_trajectory(
    model: Any,
    data: Any,
    applied: np.ndarray,
    duration: float,
    torques: tuple[float, ...],
    nq: int,
    check: Callable[[Any, float], None] | None = None,
) -> tuple[np.ndarray, ...]:
    """MuJoCo stepping ``model`` from ``data``'s state under the constant generalized force ``applied`` (the
    first ``len(applied)`` dofs: the chaser's): ``t`` (T,) and the chaser's ``qpos`` (its first ``nq``),
    ``qvel`` and ``qacc`` of every step, each read before the step moves it. ``check(data, t)`` may refuse a
    state (raise)."""
    import mujoco

    from .plant.plant import engine_warnings

    nv = len(applied)
    data.qfrc_applied[:nv] = applied
    dt = model.opt.timestep
    steps = int(round(duration / dt))
    t = np.arange(steps + 1) * dt
    q_e, qd_e, qdd_e = np.empty((steps + 1, nq)), np.empty((steps + 1, nv)), np.empty((steps + 1, nv))
    with engine_warnings([]) as warned:
        for k in range(steps + 1):
            mujoco.mj_forward(model, data)  # qacc of the current state, before the step moves it
            q_e[k], qd_e[k], qdd_e[k] = data.qpos[:nq], data.qvel[:nv], data.qacc[:nv]
            if warned:  # MuJoCo reset the state: nothing after is a trajectory to compare
                raise ScenarioError(f"joint_torques = {list(torques)}: the engine's state is no longer "
                                    f"physical at t = {k * dt:.4f} s (MuJoCo: {warned[0]}); give smaller "
                                    "torques")  # fmt: skip
            if check is not None:
                check(data, float(t[k]))
            if k < steps:
                mujoco.mj_step(model, data)
    return t, q_e, qd_e, qdd_e


def integrated(rhs: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, t: np.ndarray,
               torques: tuple[float, ...]) -> np.ndarray:  # fmt: skip
    """The model on its own: ``dx/dt = rhs(x)`` from ``x0`` by DOP853 (rtol 1e-11, atol 1e-12), (T, len(x0))
    at ``t``; bounded work (:data:`MAX_MODEL_EVALUATIONS`), else a :class:`ScenarioError`."""
    from scipy.integrate import solve_ivp  # here: scipy.integrate costs a command's start

    calls = [0]

    def counted(_t: float, x: np.ndarray) -> np.ndarray:
        calls[0] += 1
        if calls[0] > MAX_MODEL_EVALUATIONS:  # bounded work whatever the torques: a clear error instead
            raise _TooStiff
        return rhs(x)

    try:
        sol = solve_ivp(counted, (0.0, t[-1]), x0, method="DOP853", t_eval=t, rtol=1e-11, atol=1e-12)
    except _TooStiff:
        raise ScenarioError(
            f"joint_torques = {list(torques)}: integrating the model took more than {MAX_MODEL_EVALUATIONS} "
            f"evaluations before {t[-1]:g} s (the paper's torques take about 3000): the motion they drive "
            "is too fast to validate; give smaller torques or a shorter duration"
        ) from None
    if not sol.success:
        raise ScenarioError(f"joint_torques = {list(torques)}: integrating the model failed: {sol.message}")
    return sol.y.T
