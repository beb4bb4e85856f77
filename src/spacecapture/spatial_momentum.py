"""Momentum and energy accounting of a spatial run (issue 30). The momentum (:func:`spatial_momentum`): the
planar :mod:`spacecapture.momentum`'s ``total`` and ``chaser`` balances in 3-D: the base's thrusters and
wheels are the only external action on chaser and target together, so the change of their total momentum
(linear, and angular about the world origin) equals the base wrench's impulse; the chaser's alone changes by
that impulse less the contact's on the target.

The momenta are MuJoCo's own count on the spatial scene at each logged state (``mj_subtreeVel``: the
subtrees of the world and of the base). The base wrench is held over each control period and logged as
applied (the force in world axes at the base's centre of mass, the torque in the base's own axes): its
impulse is exact when the log period equals the control period (the default); the moments use the mean of
the base's position, and of its attitude's turn of the torque, at the ends of each interval. The energy
(:func:`spatial_energy`): the actuators' work and the dampers' dissipation against MuJoCo's mechanical
energy, the contact's work the remainder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control.spatial import quat_rotation
from .plant.spatial_scene import SpatialScene, build_spatial_scene
from .result import Result
from .scenario.spatial import SpatialScenario
from .spatial_simulate import spatial_state

__all__ = ["SpatialEnergy", "SpatialMomentum", "spatial_accounts", "spatial_energy", "spatial_momentum"]


@dataclass(frozen=True)
class SpatialMomentum:
    """Momenta and the base's cumulative impulse of a spatial run, each (T, 6) as ``[p (3), L about the
    world origin (3)]``: ``total`` (chaser and target), ``chaser``, ``base_impulse`` from t[0]."""

    t: np.ndarray
    total: np.ndarray
    chaser: np.ndarray
    base_impulse: np.ndarray

    def errors(self, stop: int | None = None) -> tuple[float, float]:
        """The total balance's largest miss over the rows before ``stop`` (default: all), linear and angular,
        each relative to the largest impulse of its kind over those rows, or, where the base was given none
        (``none``), to the scene's largest momentum of that kind (0 where both are 0)."""
        change = self.total[:stop] - self.total[0]
        given = self.base_impulse[:stop]
        miss = np.abs(given - change).max(axis=0)
        impulse, momentum = np.abs(given).max(axis=0), np.abs(self.total[:stop]).max(axis=0)

        def relative(kind: slice) -> float:
            scale = impulse[kind].max() or momentum[kind].max()
            return float(miss[kind].max() / scale) if scale > 0 else float(miss[kind].max())

        return relative(slice(0, 3)), relative(slice(3, 6))


def _momenta(scene: SpatialScene, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 6) the momenta of the world's subtree (chaser and target) and the base's (the chaser), ``[p, L
    about the world origin]``. ``mj_subtreeVel`` needs the positions and the bodies' velocities alone
    (``mj_kinematics``, ``mj_comPos``, ``mj_comVel``), not ``mj_forward``'s collisions and constraints: the
    same values to the bit (40001 rows of examples/spatial-paper.toml's capture), 8 times faster; the
    products are formed once over all rows."""
    import mujoco

    model, data = scene.model, scene.new_data()
    bodies = [0, model.body("base").id]
    subtree = np.empty((3, len(qpos), 2, 3))  # linear velocity, angular momentum, centre of mass
    for i in range(len(qpos)):
        data.qpos[:], data.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_subtreeVel(model, data)
        subtree[:, i] = data.subtree_linvel[bodies], data.subtree_angmom[bodies], data.subtree_com[bodies]
    linear = model.body_subtreemass[bodies][None, :, None] * subtree[0]
    out = np.concatenate([linear, subtree[1] + np.cross(subtree[2], linear)], axis=2)
    return out[:, 0], out[:, 1]


def _base_impulse(result: Result) -> np.ndarray:
    """(T, 6) the base wrench's cumulative impulse, its moment about the world origin."""
    t, wrench, position = result.t, result["base_wrench"], result["base_position"]
    turned = np.array([quat_rotation(q) for q in result["base_quaternion"]])
    force, torque = wrench[:-1, :3], wrench[:-1, 3:]
    in_world = 0.5 * (
        np.einsum("tij,tj->ti", turned[:-1], torque) + np.einsum("tij,tj->ti", turned[1:], torque)
    )
    moment = np.cross(0.5 * (position[:-1] + position[1:]), force) + in_world
    steps = np.c_[force, moment] * np.diff(t)[:, None]
    return np.vstack([np.zeros((1, 6)), np.cumsum(steps, axis=0)])


def spatial_momentum(result: Result, scenario: SpatialScenario | None = None) -> SpatialMomentum:
    """The momentum accounting of a spatial run (the module's docstring); the scenario from the run's
    metadata unless given."""
    if scenario is None:
        from .scenario.files import spatial_scenario_from_dict

        scenario = spatial_scenario_from_dict(result.metadata["scenario"])
    qpos, qvel = spatial_state(result)
    total, chaser = _momenta(build_spatial_scene(scenario), qpos, qvel)
    return SpatialMomentum(t=result.t, total=total, chaser=chaser, base_impulse=_base_impulse(result))


@dataclass(frozen=True)
class SpatialEnergy:
    """The energy accounting of a spatial run, each (T,) [J] from t[0]: ``mechanical`` the scene's kinetic
    and springs' potential energy (MuJoCo's), ``base_work`` and ``joint_work`` what the actuators did on
    the chaser (the held command times the rates, trapezoidal), ``spring_damping`` what the end-effector's
    dampers dissipated, and ``contact`` the rest: the work of the plate-target contact (<= 0: it dissipates;
    0 in free motion, where its size is the accounting's own error)."""

    t: np.ndarray
    mechanical: np.ndarray
    base_work: np.ndarray
    joint_work: np.ndarray
    spring_damping: np.ndarray

    @property
    def contact(self) -> np.ndarray:
        change = self.mechanical - self.mechanical[0]
        return change - self.base_work - self.joint_work + self.spring_damping


def _integral(power: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The cumulative integral of (T,) ``power`` over ``t``, trapezoidal, from 0."""
    return np.r_[0.0, np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))]


def spatial_energy(result: Result, scenario: SpatialScenario | None = None) -> SpatialEnergy:
    """The energy accounting of a spatial run (:class:`SpatialEnergy`); the scenario from the run's metadata
    unless given (its springs' damping)."""
    if scenario is None:
        from .scenario.files import spatial_scenario_from_dict

        scenario = spatial_scenario_from_dict(result.metadata["scenario"])
    ee, t, wrench = scenario.chaser.end_effector, result.t, result["base_wrench"]
    damping = np.array([ee.axial_spring.damping, ee.torsional_spring.damping, ee.tilt_spring.damping])
    # the command held over [t_k, t_k+1] against the rates at both ends
    held = np.vstack([wrench[:1], wrench[:-1]]), np.vstack([result["tau"][:1], result["tau"][:-1]])
    rates = np.c_[result["base_velocity"], result["base_angular_velocity"]]

    def work(command: np.ndarray, rate: np.ndarray) -> np.ndarray:
        ends = 0.5 * (np.sum(command[1:] * rate[1:], axis=1) + np.sum(command[1:] * rate[:-1], axis=1))
        return np.r_[0.0, np.cumsum(ends * np.diff(t))]

    return SpatialEnergy(
        t=t, mechanical=result["energy"].sum(axis=1), base_work=work(held[0], rates),
        joint_work=work(held[1], result["joint_rates"]),
        spring_damping=_integral(np.sum(damping * result["spring_rates"] ** 2, axis=1), t),
    )  # fmt: skip


def spatial_accounts(result: Result, scenario: SpatialScenario | None = None) -> dict[str, dict[str, float]]:
    """A spatial run's accounts as its report shows them: ``momentum``, the total balance's largest misses
    (:meth:`SpatialMomentum.errors`: ``linear`` and ``angular``, each relative); ``energy`` [J], the
    mechanical energy at the start and the end, and at the end the actuators' work, the dampers'
    dissipation and the contact's work (:class:`SpatialEnergy`), with the contact's largest (> 0 only by
    the accounting's own error)."""
    linear, angular = spatial_momentum(result, scenario).errors()
    energy = spatial_energy(result, scenario)
    return {
        "momentum": {"linear": linear, "angular": angular},
        "energy": {
            "mechanical_initial": float(energy.mechanical[0]),
            "mechanical_final": float(energy.mechanical[-1]),
            "base_work": float(energy.base_work[-1]), "joint_work": float(energy.joint_work[-1]),
            "spring_damping": float(energy.spring_damping[-1]), "contact": float(energy.contact[-1]),
            "contact_largest": float(energy.contact.max()),
        },
    }  # fmt: skip
