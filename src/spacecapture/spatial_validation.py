"""Section 4.2 in three dimensions (issue 30): the spatial law's model against the engine's plant under
constant joint torques, no base control, no contact.

The model is the one the spatial law uses, :class:`~spacecapture.control.spatial.SpatialModel` (H from
``mj_fullM``, C from ``mj_rne`` on a chaser-only ``MjModel``), with the end-effector's three springs (Eq. 1-2:
``-k q - c qd`` on the axial slide and the plate's two hinges): ``H qdd + C = Q``, the paper's Eq. 3,
integrated on its own by DOP853. The engine is the whole spatial scene (:func:`~spacecapture.plant.
spatial_scene.build_spatial_scene`) stepped by MuJoCo with the scenario's integrator and step, the target
moved out of reach and at rest; a state with a constraint (a contact, or anything else MuJoCo constrains) is
refused, as the model knows of none. Coordinates are MuJoCo's ``qvel`` (the base's linear velocity in world
axes, its angular velocity in its own), named ``x0, y0, z0, rx0, ry0, rz0, th1..thN, dxs, ths, ths_y``; the
position error of the base's attitude is the rotation vector from the engine's to the model's
(``mj_differentiatePos``), in the base's axes.

SpatialModel is MuJoCo's own dynamics, so this check is not of an independent model (the law's terms are
held against Pinocchio in tests/test_spatial_law.py): it checks that the chaser-only model is the scene's
chaser, that H, C and the springs as the law reads them give the engine's accelerations, and how far the
engine's integrator at the scenario's step drifts from a tight integration of the same equations
(docs/spatial.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .control.spatial import SpatialModel
from .scenario.spatial import SpatialScenario
from .validation import ModelValidation, checked_torques, engine_trajectory, integrated
from .watch import run_duration

__all__ = ["spatial_coordinate_names", "validate_spatial_model"]

#: Where the target is put, at rest: this many of MuJoCo's extents of the scene (``stat.extent``) plus this
#: many metres ahead of the contact face along the tool axis, out of the arm's reach.
OUT_OF_REACH = (10.0, 10.0)


def spatial_coordinate_names(n_links: int) -> tuple[str, ...]:
    """The chaser's ``qvel`` coordinates by name: the base's position and rotation, joints, springs."""
    return ("x0", "y0", "z0", "rx0", "ry0", "rz0", *(f"th{i}" for i in range(1, n_links + 1)), "dxs", "ths",
            "ths_y")  # fmt: skip


class _Equations:
    """``H qdd + C = Q`` of the spatial chaser with its springs, under constant joint torques."""

    def __init__(self, scenario: SpatialScenario, torques: tuple[float, ...]) -> None:
        ee = scenario.chaser.end_effector
        springs = (ee.axial_spring, ee.torsional_spring, ee.tilt_spring)
        self.k = np.array([s.stiffness for s in springs])
        self.c = np.array([s.damping for s in springs])
        self.dyn = SpatialModel(scenario)
        self.layout = self.dyn.layout
        self.applied = np.zeros(self.layout.nv_chaser)
        self.applied[self.layout.joints_v] = torques

    def acceleration(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """qdd (nv,) = H^-1 (Q - C), Q the joint torques and the springs' ``-k q - c qd``."""
        H, C, _, _ = self.dyn.terms(qpos, qvel)
        force = self.applied.copy()
        s_q, s_v = self.layout.springs_q, self.layout.springs_v
        force[s_v] -= self.k * qpos[s_q] + self.c * qvel[s_v]
        return np.linalg.solve(H, force - C)

    def rate(self, x: np.ndarray) -> np.ndarray:
        """d/dt of ``[qpos, qvel]``: the base's position rate its world velocity, its quaternion's
        ``q (0, w) / 2`` (w in the base's axes), each joint's angle its rate; then qdd."""
        nq = self.layout.nq_chaser
        qpos, qvel = x[:nq].copy(), x[nq:]
        qpos[3:7] /= np.linalg.norm(qpos[3:7])
        w, v, omega = qpos[3], qpos[4:7], qvel[3:6]
        turn = np.concatenate([[-0.5 * float(v @ omega)], 0.5 * (w * omega + np.cross(v, omega))])
        return np.concatenate([qvel[:3], turn, qvel[6:], self.acceleration(qpos, qvel)])

    def difference(self, engine: np.ndarray, model: np.ndarray) -> np.ndarray:
        """(T, nv) the model's positions less the engine's in ``qvel`` coordinates."""
        import mujoco

        out = np.zeros((len(engine), self.layout.nv_chaser))
        for k in range(len(engine)):
            mujoco.mj_differentiatePos(self.dyn.model, out[k], 1.0, engine[k], model[k])
        return out


def _engine(scenario: SpatialScenario, applied: np.ndarray, duration: float,
            torques: tuple[float, ...]) -> tuple[np.ndarray, ...]:  # fmt: skip
    """The spatial scene stepped by MuJoCo under the joint torques, the target out of reach at rest:
    ``t`` and the chaser's ``qpos``, ``qvel``, ``qacc``; a constraint at any step a ScenarioError."""
    import mujoco

    from .errors import ScenarioError
    from .plant.spatial_scene import build_spatial_scene

    scene = build_spatial_scene(scenario)
    model, data, layout = scene.model, scene.new_data(), scene.layout
    mujoco.mj_kinematics(model, data)
    face = data.site_xpos[model.site("contact_face").id].copy()
    far = OUT_OF_REACH[0] * float(model.stat.extent) + OUT_OF_REACH[1]
    data.qpos[layout.target_q.start : layout.target_q.start + 3] = face + far * scene.initial.tool_axis
    data.qvel[layout.target_v] = 0.0

    def check(data: Any, t: float) -> None:
        if data.nefc:
            what = "the plate touches the target" if data.ncon else f"MuJoCo applies {data.nefc} constraints"
            raise ScenarioError(f"joint_torques = {list(torques)}: {what} at t = {t:.4f} s, where the model "
                                "knows none; give smaller torques or a shorter duration")  # fmt: skip

    return engine_trajectory(model, data, applied, duration, torques, layout.nq_chaser, check)


def validate_spatial_model(
    scenario: SpatialScenario,
    joint_torques: tuple[float, ...] | None = None,
    duration: float | None = None,
) -> ModelValidation:
    """Section 4.2 on a spatial scenario (the module's docstring).

    Parameters
    ----------
    scenario : SpatialScenario
        Chaser, initial state, physics step and integrator.
    joint_torques : (N,) sequence, [N*m], optional
        Constant joint torques; default ``scenario.validation.joint_torques`` (the paper's -0.3, 2.3, 1.2
        N*m repeated per joint).
    duration : float, [s], optional
        Default ``scenario.validation.duration``.
    """
    torques = checked_torques(scenario, joint_torques)
    duration = run_duration(duration, scenario.validation.duration)
    equations = _Equations(scenario, torques)
    t, q_e, qd_e, qdd_e = _engine(scenario, equations.applied, duration, torques)
    qdd_m = np.array([equations.acceleration(q_e[k], qd_e[k]) for k in range(len(t))])
    nq = equations.layout.nq_chaser
    x = integrated(equations.rate, np.concatenate([q_e[0], qd_e[0]]), t, torques)
    q_m = x[:, :nq].copy()
    q_m[:, 3:7] /= np.linalg.norm(q_m[:, 3:7], axis=1, keepdims=True)
    return ModelValidation(
        coordinate_names=spatial_coordinate_names(scenario.chaser.n_links),
        joint_torques=torques,
        t=t,
        q_engine=q_e,
        qd_engine=qd_e,
        qdd_engine=qdd_e,
        qdd_model=qdd_m,
        q_model=q_m,
        integrator=scenario.simulation.integrator,
        physics_step=scenario.simulation.physics_step,
        backend="engine (SpatialModel: the spatial law's)",
        q_difference=equations.difference(q_e, q_m),
        base_size=6,
    )
