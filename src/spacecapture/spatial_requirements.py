"""The five requirements of Section 4.1 in three dimensions, on a state log of the spatial scene (issue 30):
the series behind them computed from the scene's ``qpos``/``qvel`` rows, judged by the planar evaluation's
own :func:`~spacecapture.requirements.judge`.

In 3-D: (a) the signed distance from the contact face's centre to the target's box; (b) the magnitudes of
the target's velocity and angular velocity relative to the base (differences of the world-frame velocities
of the two centres of mass and of the two bodies' angular velocities, as in the plane); (c) the base's
displacement from its initial position and the angle of its rotation from its initial attitude; (d) the
contact force; (e) the time in the final stable state.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .plant.spatial_scene import SpatialScene, build_spatial_scene
from .requirements import Evaluation, capture_metrics, evaluate, judge
from .result import Result
from .scenario import Scenario
from .scenario.spatial import SpatialScenario

__all__ = [
    "SPATIAL_METRICS",
    "base_axes_wrench",
    "evaluate_spatial",
    "evaluate_spatial_result",
    "requirement_series",
    "spatial_actuator_metrics",
    "spatial_capture_metrics",
    "spatial_result_metrics",
]


def _rotations(quats: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices of (T, 4) unit quaternions [w, x, y, z]."""
    w, x, y, z = (quats / np.linalg.norm(quats, axis=1, keepdims=True)).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)  # fmt: skip


def _face_positions(scene: SpatialScene, qpos: np.ndarray) -> np.ndarray:
    """(T, 3) world positions of the contact face's centre (the scene's kinematics at each row)."""
    import mujoco

    model, data = scene.model, scene.new_data()
    site = model.site("contact_face").id
    out = np.empty((len(qpos), 3))
    for i, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        out[i] = data.site_xpos[site]
    return out


def spatial_capture_metrics(scene: SpatialScene, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
    """The series behind the requirements, each (T,), from ``qpos`` (T, nq) and ``qvel`` (T, nv) rows of
    ``scene``: ``distance`` [m] (<= 0 inside the box), ``target_speed`` [m/s], ``target_spin`` [rad/s]
    (magnitudes relative to the base), ``base_displacement`` [m], ``base_rotation`` [rad] (the angle of the
    base's turn from its first row, >= 0)."""
    layout = scene.layout
    target_q, target_v = qpos[:, layout.target_q], qvel[:, layout.target_v]
    base_rot, target_rot = _rotations(qpos[:, 3:7]), _rotations(target_q[:, 3:])
    offset = _face_positions(scene, qpos) - target_q[:, :3]
    local = np.einsum("tji,tj->ti", target_rot, offset)  # in the target's axes
    excess = np.abs(local) - np.asarray(scene.scenario.target.size) / 2
    distance = np.linalg.norm(np.maximum(excess, 0.0), axis=1) + np.minimum(excess.max(axis=1), 0.0)
    spin = np.einsum("tij,tj->ti", target_rot, target_v[:, 3:]) - np.einsum(
        "tij,tj->ti", base_rot, qvel[:, 3:6]
    )
    # the turn from the first row, conj(q0) * q, its angle by atan2 (accurate for small angles too)
    w0, v0, w, v = qpos[0, 3], qpos[0, 4:7], qpos[:, 3], qpos[:, 4:7]
    turn_w, turn_v = w0 * w + v @ v0, w0 * v - w[:, None] * v0 - np.cross(v0, v)
    return {
        "distance": distance,
        "target_speed": np.linalg.norm(target_v[:, :3] - qvel[:, :3], axis=1),
        "target_spin": np.linalg.norm(spin, axis=1),
        "base_displacement": np.linalg.norm(qpos[:, :3] - qpos[0, :3], axis=1),
        "base_rotation": 2 * np.arctan2(np.linalg.norm(turn_v, axis=1), np.abs(turn_w)),
    }


def spatial_result_metrics(result: Result, scenario: SpatialScenario | None = None) -> dict[str, np.ndarray]:
    """The series behind the requirements of a spatial run, each (T,): :func:`spatial_capture_metrics` on
    its state channels and its compressive ``contact_force`` [N]; the scenario from the run's metadata
    unless given. The keys are the planar :func:`~spacecapture.requirements.capture_metrics`' (without
    ``relative_attitude``), so that a figure of either reads the same names."""
    from .scenario.files import spatial_scenario_from_dict
    from .spatial_simulate import spatial_state

    if scenario is None:
        scenario = spatial_scenario_from_dict(result.metadata["scenario"])
    qpos, qvel = spatial_state(result)
    series = spatial_capture_metrics(build_spatial_scene(scenario), qpos, qvel)
    return {**series, "contact_force": np.asarray(result["contact_force"])}


def evaluate_spatial(scene: SpatialScene, t: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                     contact_force: np.ndarray, status: str = "completed") -> Evaluation:  # fmt: skip
    """The five requirements (the scenario's thresholds) on a state log of ``scene``: times ``t`` (T,) [s],
    ``qpos`` (T, nq), ``qvel`` (T, nv) and the compressive ``contact_force`` (T,) [N]; ``status`` the run's.
    The same stable state and windows as the planar :func:`~spacecapture.requirements.evaluate`."""
    series = spatial_capture_metrics(scene, np.asarray(qpos), np.asarray(qvel))
    t = np.asarray(t, dtype=float)
    checks, stable_since, start = judge(t, {**series, "contact_force": np.asarray(contact_force)},
                                        scene.scenario.requirements)  # fmt: skip
    return Evaluation(strategy="", status=status, requirements=checks, stable_since=stable_since,
                      window=(float(max(start, t[0])), float(t[-1])))  # fmt: skip


def evaluate_spatial_result(result: Result, scenario: SpatialScenario | None = None,
                            scene: SpatialScene | None = None) -> Evaluation:  # fmt: skip
    """The five requirements of a spatial run (:func:`~spacecapture.simulate`'s result of a spatial
    scenario): :func:`evaluate_spatial` on its state channels, the scene built from ``scenario`` (default:
    the one in the result's metadata) unless given."""
    from .scenario.files import spatial_scenario_from_dict
    from .spatial_simulate import spatial_state

    if scene is None:
        if scenario is None:
            scenario = spatial_scenario_from_dict(result.metadata["scenario"])
        scene = build_spatial_scene(scenario)
    if len(result.t) == 0:
        from .requirements import _nothing_logged

        return _nothing_logged(result, scene.scenario)  # type: ignore[arg-type]
    qpos, qvel = spatial_state(result)
    evaluation = evaluate_spatial(scene, result.t, qpos, qvel, result["contact_force"], result.status.value)
    return dataclasses.replace(evaluation, strategy=str(result.metadata.get("strategy", "")),
                               metrics=spatial_actuator_metrics(result))  # fmt: skip


def base_axes_wrench(result: Result, channel: str = "base_wrench") -> np.ndarray:
    """(T, 6) a spatial run's base wrench (``channel``: ``base_wrench`` as applied, or
    ``base_wrench_wanted``) in the base's own axes, where ``chaser.actuators`` bounds it: the force turned
    from world axes, ``R^T F``, at the logged attitude; the torque as logged (MuJoCo's free joint takes it
    in the base's axes)."""
    wrench = result[channel]
    rotations = _rotations(result["base_quaternion"])
    return np.c_[np.einsum("tji,tj->ti", rotations, wrench[:, :3]), wrench[:, 3:]]


#: The metrics of a spatial run (:func:`spatial_actuator_metrics`): name -> (unit, what it is), as the planar
#: :data:`~spacecapture.metrics.METRICS`.
SPATIAL_METRICS: dict[str, tuple[str, str]] = {
    "peak_base_force": ("N", "largest base force applied (magnitude of the 3-vector)"),
    "peak_base_force_axis": ("N", "largest base force applied along any one of the base's axes"),
    "peak_base_torque": ("N*m", "largest base torque applied (magnitude of the 3-vector)"),
    "peak_base_torque_axis": ("N*m", "largest base torque applied about any one of the base's axes"),
    "peak_joint_torque": ("N*m", "largest joint torque applied, any joint"),
    "base_impulse": ("N*s", "integral of the base force magnitude: the thrusters' budget"),
    "peak_wanted_base_force": ("N", "largest base force the controller asked for (magnitude)"),
    "peak_wanted_base_torque": ("N*m", "largest base torque the controller asked for (magnitude)"),
    "peak_wanted_joint_torque": ("N*m", "largest joint torque the controller asked for"),
    "peak_contact_force": ("N", "largest compressive contact force"),
}  # fmt: skip


def spatial_actuator_metrics(result: Result) -> dict[str, float]:
    """What a spatial run asked of its actuators, the planar metrics' (:mod:`spacecapture.metrics`) in 3-D:
    the largest base force and torque applied (magnitudes of the 3-vectors) and along any one of the base's
    own axes (what ``chaser.actuators`` bounds), joint torque and compressive contact force, the base
    impulse (the integral of the force's magnitude), and the largest the controller wanted of each."""
    wrench, wanted = result["base_wrench"], result["base_wrench_wanted"]
    force, torque = np.linalg.norm(wrench[:, :3], axis=1), np.linalg.norm(wrench[:, 3:], axis=1)
    local = base_axes_wrench(result)
    dt = np.diff(result.t)
    return {
        "peak_base_force": float(force.max()), "peak_base_torque": float(torque.max()),
        "peak_base_force_axis": float(np.abs(local[:, :3]).max()),
        "peak_base_torque_axis": float(np.abs(local[:, 3:]).max()),
        "peak_joint_torque": float(np.abs(result["tau"]).max()),
        "base_impulse": float(np.sum(force[:-1] * dt)),
        "peak_contact_force": float(result["contact_force"].max()),
        "peak_wanted_base_force": float(np.linalg.norm(wanted[:, :3], axis=1).max()),
        "peak_wanted_base_torque": float(np.linalg.norm(wanted[:, 3:], axis=1).max()),
        "peak_wanted_joint_torque": float(np.abs(result["tau_wanted"]).max()),
    }  # fmt: skip


def requirement_series(result: Result, scenario: Scenario | SpatialScenario) -> dict[str, np.ndarray]:
    """The series behind the requirements of a planar or a spatial run, by the same names (``distance``,
    ``target_speed``, ``target_spin``, ``base_displacement``, ``base_rotation``; a spatial run's with its
    ``contact_force``): :func:`spatial_result_metrics`, or :func:`~.requirements.capture_metrics`."""
    if isinstance(scenario, SpatialScenario):
        return spatial_result_metrics(result, scenario)
    return capture_metrics(result, scenario)


def evaluate_run(result: Result, scenario: Scenario | SpatialScenario | None = None, *,
                 metrics: bool = True) -> Evaluation:  # fmt: skip
    """The five requirements of Section 4.1 of a planar or a spatial run (``spacecapture.evaluate``): a
    spatial run's result (its metadata's ``dimension``) or a spatial scenario in 3-D
    (:func:`evaluate_spatial_result`; ``metrics`` is the planar evaluation's), any other by
    :func:`spacecapture.requirements.evaluate`."""
    if result.metadata.get("dimension") == "spatial" or isinstance(scenario, SpatialScenario):
        return evaluate_spatial_result(result, scenario)  # type: ignore[arg-type]
    return evaluate(result, scenario, metrics=metrics)
