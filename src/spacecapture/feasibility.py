"""What is possible at all: necessary conditions on a capture from the momentum the target brings and the
actuator limits, whatever the controller.

Only the base's thrusters and wheels change the momentum of chaser and target together; the contact and
the joints exchange it inside. To meet requirement (b) with the base still (requirement (c)) by the last
``stable_time`` seconds, the thrusters must remove the linear momentum ``P`` the target brings and the
wheels the angular momentum ``L`` about the base's centre of mass: the thrusters act there, so about that
point they give no moment (about the system's centre of mass they would, but removing ``P`` through them
then adds exactly the moment of ``P`` about the base, which the wheels must remove as well):

- the least time: ``max(|P| / F_max, |L| / tau_max)``, which must end before the stable window does;
- meanwhile the system's centre of mass travels at least ``D = |P|^2 / (2 m F_max)`` (decelerated at
  most at ``F_max / m``). With the base within ``b`` of where it started, the target then travels at
  least ``(m / m_t) (D - b)`` relative to the base: the arm must give way that far, at most the distance
  from the contact face to the arm's root (joint 1);
- likewise the system turns by at least ``L^2 / (2 I tau_max)`` while the wheels remove ``L`` (once the
  thrusters have removed ``P``, ``L`` is the momentum about every point); with the base within
  ``theta_b`` of its attitude, the target swings about it by at least
  ``(I / I_t) (L^2 / (2 I tau_max) - theta_b)`` (``I_t``: its inertia about the system's centre of mass),
  which the joints must allow: at most the sum of their ranges of Eq. 26.

Assumptions: planar rigid bodies in the initial configuration (``m``, ``I`` of chaser and target
together), the chaser's mass at its base for the travel bound, thrusters and wheels at their full bound
from the first instant, nothing else acting (no gravity, no drag). Each condition is necessary, none is
sufficient: a scenario called infeasible cannot be captured by any controller; one called feasible may
still be beyond a given controller.

Not a condition, but printed beside them: ``friction_needed``, the least friction coefficient with which
the plate alone can remove the target's motion across its face, ``(|v_t| - v_b) / (|v_n| + v_b)`` (``v_n``,
``v_t``: the target's velocity relative to the base along and across the face's normal; ``v_b``: the
speed requirement (b) allows), if the face keeps its initial direction and the base ends at rest. The
face may turn and the base may move within (c), so it does not decide ``feasible``; where the contact's
friction is below it, no capture that holds the face square is possible.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .plant.plant import MujocoPlant
from .plant.scene import Scene
from .scenario import Scenario

__all__ = ["feasibility"]


def _system(plant: MujocoPlant) -> dict[str, float]:
    """Mass, inertia about the centre of mass, momentum (the angular about the base's centre of mass) and
    the target's share, at the initial state."""
    import mujoco

    model, data = plant.model, plant.data
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    com = data.subtree_com[0]
    mass = float(model.body_subtreemass[0])
    inertia = 0.0
    for body in range(1, model.nbody):
        offset = data.xipos[body][:2] - com[:2]
        inertia += float(model.body_inertia[body][2] + model.body_mass[body] * offset @ offset)
    target = plant.scenario.target
    t_body = model.nbody - 1  # the target is the scene's last body
    r_t = data.xipos[t_body][:2] - com[:2]
    P = mass * data.subtree_linvel[0][:2]
    arm = com[:2] - data.xipos[model.body("base").id][:2]  # L_base = L_com + (com - base) x P
    return {
        "mass": mass, "inertia": inertia, "momentum": float(np.hypot(*P)),
        "angular_momentum": abs(float(data.subtree_angmom[0][2] + arm[0] * P[1] - arm[1] * P[0])),
        "target_inertia": float(target.inertia + target.mass * r_t @ r_t),
    }  # fmt: skip


def _reach(plant: MujocoPlant) -> tuple[float, float]:
    """(the distance from the contact face to joint 1, the sum of the joints' ranges of Eq. 26)."""
    scenario = plant.scenario
    face = plant.sensor("face_pos")[:2]
    base = plant.data.qpos[plant.layout.base]
    mount = base[:2] + scenario.chaser.base.mount * np.array([math.cos(base[2]), math.sin(base[2])])
    limits = scenario.control.joint_angle_limits or ()
    swing = float(sum(hi - lo for lo, hi in limits))
    return float(np.linalg.norm(face - mount)), swing


def _friction_needed(plant: MujocoPlant) -> float:
    """The least friction coefficient with which the plate removes the target's motion across its face
    (module docstring); 0 where there is none to remove."""
    axis = plant.sensor("face_axis")[:2]
    normal = axis / np.linalg.norm(axis)
    qvel = plant.data.qvel
    # the target's velocity relative to the base
    relative = qvel[plant.layout.target][:2] - qvel[plant.layout.base][:2]
    v_n, v_t = abs(float(relative @ normal)), abs(float(relative[0] * normal[1] - relative[1] * normal[0]))
    allowed = plant.scenario.requirements.velocity
    return max(0.0, v_t - allowed) / (v_n + allowed)


def feasibility(
    scenario: Scenario, duration: float | None = None, *, scene: Scene | None = None
) -> dict[str, Any]:
    """The necessary conditions of a capture of ``scenario`` within ``duration`` (default the scenario's):
    ``min_time`` [s], ``feasible`` and the bounds each condition compares (module docstring). ``scene``:
    the scenario's scene already built (:func:`~spacecapture.plant.scene.build_scene`), else built here."""
    duration = scenario.simulation.duration if duration is None else duration
    plant = MujocoPlant(scenario, scene)
    s = _system(plant)
    act, req = scenario.chaser.actuators, scenario.requirements
    force = act.base_force if act.base_force is not None else math.inf
    torque = act.base_torque if act.base_torque is not None else math.inf
    linear_time, angular_time = s["momentum"] / force, s["angular_momentum"] / torque
    travel = s["momentum"] ** 2 / (2 * s["mass"] * force)
    least_travel = max(0.0, s["mass"] / scenario.target.mass * (travel - req.base_position))
    turn = s["angular_momentum"] ** 2 / (2 * s["inertia"] * torque)
    least_swing = max(0.0, s["inertia"] / s["target_inertia"] * (turn - req.base_attitude))
    reach, swing = _reach(plant)
    window = duration - req.stable_time
    reasons = []
    if max(linear_time, angular_time) > window:
        reasons.append(f"removing the momentum takes at least {max(linear_time, angular_time):.3g} s, "
                       f"more than the {window:.3g} s before the stable window")  # fmt: skip
    if least_travel > reach:
        reasons.append(f"the target must travel {least_travel:.3g} m relative to the base, more than the "
                       f"{reach:.3g} m from the contact face to joint 1")  # fmt: skip
    if least_swing > swing:
        reasons.append(f"the target must swing {math.degrees(least_swing):.3g} deg about the base, more "
                       f"than the joints' {math.degrees(swing):.3g} deg")  # fmt: skip
    return {
        "feasible": not reasons, "reasons": reasons, "min_time": max(linear_time, angular_time),
        "linear_time": linear_time, "angular_time": angular_time, "momentum": s["momentum"],
        "angular_momentum": s["angular_momentum"], "least_travel": least_travel, "reach": reach,
        "rigid_turn": turn, "least_swing": least_swing, "joint_range": swing, "window": window,
        "friction_needed": _friction_needed(plant),
        "units": {"min_time": "s", "linear_time": "s", "angular_time": "s", "momentum": "N*s",
                  "angular_momentum": "N*m*s", "least_travel": "m", "reach": "m", "rigid_turn": "rad",
                  "least_swing": "rad", "joint_range": "rad", "window": "s", "friction_needed": "1"},
    }  # fmt: skip
