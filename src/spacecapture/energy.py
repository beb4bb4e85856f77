"""Energy budget of a run: where the target's kinetic energy goes (the paper's claim that the end-effector
stores the impact energy and releases it gradually)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .plant.plant import MujocoPlant
from .result import Result
from .scenario import Scenario

__all__ = ["EnergyBudget", "energy_budget", "TERMS"]

#: The terms of the budget, in the order they are stacked, with their labels.
TERMS = {
    "kinetic_target": "kinetic energy of the target",
    "kinetic_chaser": "kinetic energy of the chaser",
    "spring_axial": "stored in the axial spring",
    "spring_torsional": "stored in the torsional spring",
    "dissipated_spring_damping": "dissipated by the spring dampers",
    "dissipated_contact": "dissipated by the contact",
    "absorbed_joint_actuators": "absorbed by the joint actuators",
    "absorbed_base_actuators": "absorbed by the base actuators",
}


@dataclass(frozen=True)
class EnergyBudget:
    """Each term is (T,) [J] on the result's time base; their sum is the initial mechanical energy.

    ``residual`` is the sum minus its initial value; ``closure`` is max |residual| over the initial kinetic
    energy of the target (the budget closes when it is small: every joule is accounted for).
    """

    t: np.ndarray
    terms: dict[str, np.ndarray]
    #: The contact's dissipation computed from the logged contact wrench and the kinematics of target and
    #: plate, (T,) [J]: shares no data with the engine's constraint power of ``dissipated_contact``.
    contact_from_force: np.ndarray | None = None

    @property
    def contact_check(self) -> float | None:
        """max |engine's contact dissipation - the one from the logged force| over the target's initial
        kinetic energy: an independent check of the contact term (and of the logged contact force)."""
        if self.contact_from_force is None:
            return None
        miss = self.terms["dissipated_contact"] - self.contact_from_force
        return float(np.abs(miss).max() / self.terms["kinetic_target"][0])

    @property
    def total(self) -> np.ndarray:
        return np.sum(list(self.terms.values()), axis=0)

    @property
    def residual(self) -> np.ndarray:
        return self.total - self.total[0]

    @property
    def closure(self) -> float:
        return float(np.abs(self.residual).max() / self.terms["kinetic_target"][0])

    def table(self) -> list[tuple[str, float, float]]:
        """(label, initial, final) per term [J]."""
        return [(TERMS[k], float(v[0]), float(v[-1])) for k, v in self.terms.items()]


def energy_budget(result: Result, scenario: Scenario | None = None) -> EnergyBudget:
    """Account for the mechanical energy of a run.

    The kinetic and spring energies come from the logged states. The actuators' work is exact for the held
    commands: the base wrench and joint torques are constant over each control interval, so their work is
    the command times the change of the coordinates it drives. The damping and contact powers come from the
    engine, replaying each logged state (``qfrc_damper . qvel`` and ``qfrc_constraint . qvel``), and are
    integrated with the trapezoid rule; the contact term includes the little energy a pressed soft contact
    holds. With logging at every physics step the budget closes to a small fraction of the target's initial
    kinetic energy; a coarser ``log_period`` integrates the powers more coarsely.
    """
    import mujoco

    if scenario is None:
        scenario = Scenario.model_validate(result.metadata["scenario"])
    plant = MujocoPlant(scenario)
    model, data = plant.model, plant.data
    lay = plant.layout
    chaser, target_part = slice(0, lay.n), lay.target
    t = result.t
    q, qd = result["q"], result["qd"]
    target_pose, target_twist = result["target_pose"], result["target_twist"]
    tau, wrench = result["tau"], result["base_wrench"]

    damping_power = np.empty(len(t))
    contact_power = np.empty(len(t))
    kinetic = np.empty(len(t))
    for k in range(len(t)):
        data.qpos[chaser], data.qpos[target_part] = q[k], target_pose[k]
        data.qvel[chaser], data.qvel[target_part] = qd[k], target_twist[k]
        data.qfrc_applied[lay.base], data.qfrc_applied[lay.joints] = wrench[k], tau[k]
        mujoco.mj_forward(model, data)
        damping_power[k] = data.qfrc_damper @ data.qvel
        contact_power[k] = data.qfrc_constraint @ data.qvel
        kinetic[k] = data.energy[1]

    from scipy.integrate import cumulative_trapezoid  # here: scipy.integrate costs a command's start

    target = scenario.target
    kinetic_target = 0.5 * target.mass * (target_twist[:, 0] ** 2 + target_twist[:, 1] ** 2)
    kinetic_target += 0.5 * target.inertia * target_twist[:, 2] ** 2
    ee = scenario.chaser.end_effector
    dq = np.diff(q, axis=0)
    joint_work = np.concatenate([[0.0], np.cumsum(np.sum(tau[:-1] * dq[:, lay.joints], axis=1))])
    base_work = np.concatenate([[0.0], np.cumsum(np.sum(wrench[:-1] * dq[:, lay.base], axis=1))])
    terms = {
        "kinetic_target": kinetic_target,
        "kinetic_chaser": kinetic - kinetic_target,
        "spring_axial": 0.5 * ee.axial_spring.stiffness * q[:, lay.axial] ** 2,
        "spring_torsional": 0.5 * ee.torsional_spring.stiffness * q[:, lay.torsional] ** 2,
        "dissipated_spring_damping": -cumulative_trapezoid(damping_power, t, initial=0.0),
        "dissipated_contact": -cumulative_trapezoid(contact_power, t, initial=0.0),
        "absorbed_joint_actuators": -joint_work,
        "absorbed_base_actuators": -base_work,
    }
    return EnergyBudget(t=t.copy(), terms=terms, contact_from_force=contact_dissipation(result))


def contact_dissipation(result: Result) -> np.ndarray:
    """The energy the contact took out of the system, cumulative (T,) [J], from the logged contact wrench
    (force and moment about the target's centre of mass, held over each log interval) and the motion over
    each interval of the target's centre of mass and of the centre P of the plate's contact face.

    The contact does work W_t = F . dx_t + M dth_t on the target and -(F . dx_P + M_P dphi) on the plate,
    with M_P = M + (r_t - r_P) x F the moment about P; what it dissipates is -(W_t + W_plate).
    """
    force, moment = result["contact_force_vector"], result["contact_torque"]
    target, face = result["target_pose"], result["ee_pose"]
    mid_t, mid_p = 0.5 * (target[1:] + target[:-1]), 0.5 * (face[1:] + face[:-1])
    f, m = force[:-1], moment[:-1]
    lever = mid_t[:, :2] - mid_p[:, :2]
    moment_p = m + lever[:, 0] * f[:, 1] - lever[:, 1] * f[:, 0]
    on_target = np.sum(f * np.diff(target[:, :2], axis=0), axis=1) + m * np.diff(target[:, 2])
    on_plate = -np.sum(f * np.diff(face[:, :2], axis=0), axis=1) - moment_p * np.diff(np.unwrap(face[:, 2]))
    return np.concatenate([[0.0], -np.cumsum(on_target + on_plate)])
