"""What is possible at all: a necessary condition on a capture from the momentum the system brings, the
actuators' limits and the requirements' thresholds, whatever the controller; beside it an estimate for
a plan and the friction the plate needs.

The bound (``min_time``), derived
---------------------------------
Notation: ``F`` and ``tau`` the thrusters' and wheels' bounds (``chaser.actuators.base_force``,
``base_torque``); ``b`` requirement (c)'s ``base_position``; ``v`` and ``w`` requirement (b)'s ``velocity``
and ``angular_velocity``; ``S`` requirement (e)'s ``stable_time``; ``T`` the run's duration; ``m_t`` and
``I_t`` the target's mass and inertia about its centre; ``P`` and ``L`` the system's (chaser and target)
linear momentum and angular momentum about ``O``, the base's centre of mass at the start (a fixed point).
The capture time ``t_c`` is the start of the final stable state (``Evaluation.stable_since``, the rows'
``stable_since``): from it to the end (a), (b) and (d) hold, and (e) puts it at ``T - S`` at the latest.

Assumptions:

1. Planar rigid bodies and nothing acting from outside but the base's actuators: the thrusters' force on
   the base's centre of mass ``x_b``, ``|f| <= F`` (the plant scales the in-plane force to that
   magnitude), and the base torque ``|u| <= tau`` (the wheels as a torque on the base: the scenario
   models no storage limit for them, so none enters). No gravity, no drag; contact, springs and joints
   act inside the system. Hence ``dP/dt = f`` and ``dL/dt = u + (x_b - O) x f``.
2. Requirement (c) holds over the whole run: ``|x_b - O| <= b``, so ``|dL/dt| <= tau + b F``: the
   thrusters' moment about ``O`` is at most their force times how far (c) lets the base move.
3. At ``t_c`` the chaser is at rest (its base still, its arm holding) and the target moves relative to
   it within (b): speed ``<= v``, spin ``<= w``. The requirements do not name the chaser's own velocity;
   this reads (b)-(e) as the paper's stable state, a still chaser holding the target. What the thresholds
   let remain is not demanded: ``|P(t_c)| <= m_t v`` and ``|L(t_c)| <= I_t w + rho |P(t_c)|``, with ``rho``
   the farthest the target's centre can be from ``O`` while the plate holds it (a): ``b`` + joint 1's
   mount + the links + the slider (at its rest offset: the plate only pushes) + the plate + (a)'s
   distance + the target's half-diagonal.

Then, from ``|P(0)| - |P(t_c)| <= |integral of f| <= F t_c``:

    ``t_c >= t_P = max(0, |P(0)| - m_t v) / F``                                    (linear_time)

and from ``|L(0)| <= |L(t_c)| + (tau + b F) t_c`` with ``|P(t_c)| <= min(m_t v, |P(0)| + F t_c)``:

    ``t_c >= t_L``, the least ``t >= 0`` with
    ``I_t w + rho min(m_t v, |P(0)| + F t) + (tau + b F) t >= |L(0)|``             (angular_time)

(the target's own spin ``I_t w0`` is part of ``L(0)``). ``min_time = max(t_P, t_L)``; ``feasible`` is
false only when ``min_time > T - S``: then no controller can meet the five requirements. Unlimited
actuators make no time. The two bounds share the thrusters' force (a force removing ``P`` can at once
have its full moment), so their maximum is all they give together. A feasible scenario may still be
beyond every controller: the bound knows nothing of the arm's reach, Eq. 26 or the friction.

Beside it (not conditions)
--------------------------
``plan_time``: an estimate for a plan, not a bound: ``max(|P(0)| / F, |L_b| / tau)`` with ``L_b`` the
angular momentum about the base's centre of mass, the time the full thrust and wheel torque take with
the base held at its start (the thrusters then give no moment, and the thresholds are not subtracted);
the earlier ``min_time``.

``friction_needed``: the least friction coefficient with which the plate alone can remove the target's
motion across its face, ``(|v_t| - v) / (|v_n| + v)`` (``v_n``, ``v_t``: the target's velocity relative
to the base along and across the face's normal), if the face keeps its initial direction and the base
ends at rest: the plate only pushes, so the impulse across the face is at most the friction coefficient
times the impulse along it, at most ``m_t (|v_n| + v)``. The face may turn and the base may move within
(c), so it does not decide ``feasible``; a plan that decelerates the target uniformly along its
velocity needs ``tan`` of the approach angle, more than this.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ScenarioError
from .plant.plant import MujocoPlant
from .plant.scene import Scene
from .scenario import Scenario

__all__ = ["feasibility", "least_times"]

_UNITS = {"min_time": "s", "linear_time": "s", "angular_time": "s", "plan_time": "s", "momentum": "N*s",
          "angular_momentum": "N*m*s", "thrust_moment": "N*m", "target_reach": "m", "window": "s",
          "friction_needed": "1"}  # fmt: skip


def _limits(scenario: Scenario) -> tuple[float, float]:
    """(the thrusters' force bound [N], the base torque bound [N*m]); inf where unlimited."""
    act = scenario.chaser.actuators
    return (math.inf if act.base_force is None else act.base_force,
            math.inf if act.base_torque is None else act.base_torque)  # fmt: skip


def _system(plant: MujocoPlant) -> dict[str, float]:
    """|P| and |L| about the base's starting centre of mass ``O`` at the initial state; the base's centre
    of mass is ``O`` then, so ``L`` is also the angular momentum about the base's centre of mass."""
    import mujoco

    model, data = plant.model, plant.data
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    com = data.subtree_com[0]
    P = float(model.body_subtreemass[0]) * data.subtree_linvel[0][:2]
    arm = com[:2] - data.xipos[model.body("base").id][:2]  # L_O = L_com + (com - O) x P
    L = float(data.subtree_angmom[0][2] + arm[0] * P[1] - arm[1] * P[0])
    return {"momentum": math.hypot(*P), "angular_momentum": abs(L)}


def _target_reach(scenario: Scenario) -> float:
    """``rho``: the farthest the target's centre can be from the base's starting centre of mass while the
    plate holds it within requirement (a) and the base is within (c) (module docstring, assumption 3)."""
    chaser, req = scenario.chaser, scenario.requirements
    ee = chaser.end_effector
    face = chaser.base.mount + sum(link.length for link in chaser.links) + ee.slider.length + ee.plate.length
    half_diagonal = math.hypot(*scenario.target.size) / 2
    return req.base_position + face + req.distance + half_diagonal


def least_times(momentum: float, angular_momentum: float, scenario: Scenario) -> tuple[float, float]:
    """``(t_P, t_L)`` [s]: the least times in which the actuators can remove the linear momentum
    ``momentum`` [N*s] and the angular momentum ``angular_momentum`` [N*m*s] about the base's starting
    centre of mass down to what the requirements let remain (module docstring); 0 where unlimited."""
    req, target = scenario.requirements, scenario.target
    force, torque = _limits(scenario)
    residual = target.mass * req.velocity  # the most |P| the target may keep at t_c
    linear = max(0.0, momentum - residual) / force
    if math.isinf(force) or math.isinf(torque):  # an unlimited moment: b > 0 by the schema
        return linear, 0.0
    rho, rate = _target_reach(scenario), torque + req.base_position * force
    _finite({"target_reach": rho, "base_torque + thrust_moment": rate},
            {"requirements.base_position": req.base_position, "requirements.distance": req.distance,
             "chaser.actuators.base_force": force, "chaser.actuators.base_torque": torque,
             "target.size": list(target.size)})  # fmt: skip
    excess = angular_momentum - target.inertia * req.angular_velocity
    if excess <= rho * min(residual, momentum):
        return linear, 0.0
    if momentum < residual:  # |P(t_c)| may still grow at F: I_t w + rho (|P0| + F t) + rate t
        early = (excess - rho * momentum) / (rate + rho * force)
        if momentum + force * early <= residual:
            return linear, early
    return linear, (excess - rho * residual) / rate


def _finite(values: dict[str, float], fields: dict[str, Any]) -> None:
    """A clear error where an intermediate value is not a finite number (inputs whose products overflow a
    double), naming the scenario's ``fields`` it is made of."""
    bad = [f"{k} = {v}" for k, v in values.items() if not math.isfinite(v)]
    if bad:
        named = ", ".join(f"{k} = {'unlimited' if v is None else v}" for k, v in fields.items())
        raise ScenarioError(f"feasibility: {', '.join(bad)} overflow a double, from {named}; allowed: "
                            "values whose products stay finite (below 1.8e308)")  # fmt: skip


def _state_fields(scenario: Scenario) -> dict[str, Any]:
    """The scenario's fields the momentum is made of, with their units, for :func:`_finite`."""
    t, target, act = scenario.initial.target, scenario.target, scenario.chaser.actuators
    return {
        "initial.target.speed": f"{t.speed:g} m/s",
        "initial.target.spin": f"{t.spin:g} rad/s",
        "initial.base_twist": list(scenario.initial.base_twist),
        "target.mass": f"{target.mass:g} kg",
        "target.inertia": f"{target.inertia:g} kg*m^2",
        "chaser.actuators.base_force": act.base_force,
        "chaser.actuators.base_torque": act.base_torque,
    }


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
    """The necessary condition of a capture of ``scenario`` within ``duration`` (default the scenario's);
    ``scene``: the scenario's scene already built (:func:`~spacecapture.plant.scene.build_scene`), else
    built here.

    ``min_time`` [s] is a lower bound on the capture time (the start of the final stable state) that no
    controller can beat: the larger of ``linear_time``, the thrusters' time for the linear momentum, and
    ``angular_time``, the wheels' and the thrusters' moment's time for the angular momentum about the
    base's starting centre of mass, each less what the requirements let remain (the derivation and its
    assumptions are in :mod:`spacecapture.feasibility`). ``feasible`` is false, with ``reasons``, only
    when ``min_time`` exceeds ``window`` (the duration less requirement (e)'s stable time). Beside it,
    not conditions: ``plan_time``, an estimate for a plan, and ``friction_needed``.

    Raises
    ------
    ScenarioError
        Where the scenario's values make an intermediate value overflow (not a finite number).
    """
    duration = scenario.simulation.duration if duration is None else duration
    plant = MujocoPlant(scenario, scene)
    s = _system(plant)
    req, (force, torque) = scenario.requirements, _limits(scenario)
    friction = _friction_needed(plant)
    _finite(s | {"friction_needed": friction}, _state_fields(scenario))
    linear, angular = least_times(s["momentum"], s["angular_momentum"], scenario)
    plan = max(s["momentum"] / force, s["angular_momentum"] / torque)
    window, least = duration - req.stable_time, max(linear, angular)
    _finite({"min_time": least, "plan_time": plan}, _state_fields(scenario))
    reasons = []
    if least > window:
        which = "linear" if linear >= angular else "angular"
        reasons.append(f"removing the {which} momentum takes at least {least:.3g} s, more than the "
                       f"{window:.3g} s before the stable window")  # fmt: skip
    return {
        "feasible": not reasons, "reasons": reasons, "min_time": least, "linear_time": linear,
        "angular_time": angular, "plan_time": plan, "momentum": s["momentum"],
        "angular_momentum": s["angular_momentum"],
        "thrust_moment": None if math.isinf(force) else req.base_position * force,
        "target_reach": _target_reach(scenario), "window": window, "friction_needed": friction,
        "units": dict(_UNITS),
    }  # fmt: skip
