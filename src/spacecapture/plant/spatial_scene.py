"""The spatial capture scene (issue 30, item 2) as one MuJoCo ``MjSpec``, built from a
:class:`~spacecapture.scenario.spatial.SpatialScenario` in one pass and compiled once, beside the planar
:mod:`.scene` (whose helpers it shares: the spec's options, the geoms, the spring joints, the contact pair and
the sensors, so :data:`~.scene.SENSORS` reads the same here).

The spec holds the chaser (the base on a free joint at its centre of mass; the hinge links, each about its
``axis`` at its proximal end; the end-effector: the housing welded to the last link, the slider on a slide
along the tool axis (the axial spring), the plate on a hinge about its z axis (the paper's torsional spring)
then one about its y axis (the tilt spring); or, for ``chaser.arm``, a user's arm file attached with
``MjSpec.attach`` at a frame at the mount point (its names prefixed :data:`ARM_PREFIX`), the end-effector
added at its tool body's origin), the target on a free joint after it, the plate-target contact pair in
physical units, lights, the sensors and the keyframe ``initial``. The coordinates
(:class:`SpatialLayout`) are MuJoCo's: a free joint's ``qpos`` is its position and unit quaternion ``[w, x, y,
z]``, its ``qvel`` the linear velocity of the body origin in world axes and the angular velocity in the
body's own axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..scenario.spatial import SpatialScenario
from .scene import (
    _KEY,
    TARGET_GEOM,
    _contact_and_sensors,
    _full_xml_precision,
    _geom,
    _joint,
    _new_spec,
    compile_spec,
)

__all__ = [
    "ARM_PREFIX",
    "SpatialInitial",
    "SpatialLayout",
    "SpatialScene",
    "build_spatial_scene",
    "chain_joints",
    "quat_zyx",
    "spatial_chaser_model",
    "spatial_chaser_spec",
    "spatial_scene_spec",
    "spatial_viewer_mjcf",
    "spatial_viewer_model",
]


@dataclass(frozen=True)
class SpatialLayout:
    """Where each coordinate of a spatial chaser of ``n_links`` links, then the target, sits in the scene's
    ``qpos`` and ``qvel`` (the chaser alone: the first :attr:`nq_chaser` and :attr:`nv_chaser`)."""

    n_links: int

    @property
    def nq_chaser(self) -> int:
        """Base (7), joints (N), axial, torsional, tilt."""
        return 7 + self.n_links + 3

    @property
    def nv_chaser(self) -> int:
        return 6 + self.n_links + 3

    @property
    def joints_q(self) -> slice:
        return slice(7, 7 + self.n_links)

    @property
    def joints_v(self) -> slice:
        return slice(6, 6 + self.n_links)

    @property
    def springs_q(self) -> slice:
        """``[dxs, ths_z, ths_y]``."""
        return slice(7 + self.n_links, self.nq_chaser)

    @property
    def springs_v(self) -> slice:
        return slice(6 + self.n_links, self.nv_chaser)

    @property
    def target_q(self) -> slice:
        return slice(self.nq_chaser, self.nq_chaser + 7)

    @property
    def target_v(self) -> slice:
        return slice(self.nv_chaser, self.nv_chaser + 6)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The chaser's joints in coordinate order (the planar scene's names where they mean the same)."""
        return ("base_free", *(f"joint{i}" for i in range(1, self.n_links + 1)), "axial", "torsional", "tilt")


def quat_zyx(angles: Any) -> np.ndarray:
    """The unit quaternion ``[w, x, y, z]`` of the turn about z by ``angles[0]``, then about the new y by
    ``angles[1]``, then about the new x by ``angles[2]`` (intrinsic z-y-x: yaw, pitch, roll) [rad]."""
    out = np.array([1.0, 0.0, 0.0, 0.0])
    for angle, axis in zip(angles, ((0, 0, 1), (0, 1, 0), (1, 0, 0)), strict=True):
        half = 0.5 * float(angle)
        turn = np.array([math.cos(half), *(math.sin(half) * a for a in axis)])
        w0, v0, w1, v1 = out[0], out[1:], turn[0], turn[1:]
        out = np.array([w0 * w1 - v0 @ v1, *(w0 * v1 + w1 * v0 + np.cross(v0, v1))])
    return out


def _inertial(body, mass: float, moments: tuple[float, float, float], com_x: float) -> None:
    body.explicitinertial = True
    body.ipos = [com_x, 0.0, 0.0]
    body.mass = mass
    body.inertia = list(moments)


def _part(parent, name: str, offset: float, part, half_section: tuple[float, float], rgba: tuple[float, ...]):
    body = parent.add_body(name=name, pos=[offset, 0.0, 0.0])
    _inertial(body, part.mass, part.inertia, part.length / 2)
    _geom(body, f"{name}_geom", "box", [part.length / 2, *half_section], rgba, pos=[part.length / 2, 0, 0])
    return body


#: The prefix of a user's arm's names in the scene (``chaser.arm``): none can clash with the scene's own.
ARM_PREFIX = "arm/"
_MOUNT = "arm_mount"


def _links(base, scenario: SpatialScenario, names: tuple[str, ...]) -> tuple[Any, float]:
    """The hinge links of ``[[chaser.links]]`` from the mount point; the last link and its length (where
    the end-effector begins)."""
    parent, offset = base, scenario.chaser.base.mount
    for i, link in enumerate(scenario.chaser.links, start=1):
        body = parent.add_body(name=f"link{i}", pos=[offset, 0.0, 0.0])
        _joint(body, names[i], "hinge", link.axis)
        _inertial(body, link.mass, link.inertia, link.length / 2)
        _geom(body, f"link{i}_geom", "capsule", [0.04, 0, 0], (0.3, 0.5, 0.8, 1),
              fromto=[0, 0, 0, link.length, 0, 0])  # fmt: skip
        parent, offset = body, link.length
    return parent, offset


def _attached_arm(spec, base, scenario: SpatialScenario) -> tuple[Any, float]:
    """A user's arm (``chaser.arm``) attached with ``MjSpec.attach`` at a frame at the mount point (the
    base's axes), its names prefixed with :data:`ARM_PREFIX`; its tool body (``chaser.arm_tool``), where the
    end-effector begins, at its own origin."""
    from ..scenario.arm import arm_spec

    chaser = scenario.chaser
    frame = base.add_frame(name=_MOUNT, pos=[chaser.base.mount, 0.0, 0.0])
    spec.attach(arm_spec(str(chaser.arm)), frame=frame, prefix=ARM_PREFIX)
    return spec.body(ARM_PREFIX + str(chaser.arm_tool)), 0.0


def _chaser(spec, scenario: SpatialScenario) -> None:
    """Base (free joint), hinge links or a user's arm, end-effector (slide, then the plate's two hinges)."""
    import mujoco

    chaser = scenario.chaser
    names = SpatialLayout(chaser.n_links).joint_names
    base = spec.worldbody.add_body(name="base", pos=[0.0, 0.0, 0.0])
    base.add_joint(name=names[0], type=mujoco.mjtJoint.mjJNT_FREE)
    _inertial(base, chaser.base.mass, chaser.base.inertia, 0.0)
    half = chaser.base.mount
    _geom(base, "base_geom", "box", [half, half, half], (0.75, 0.75, 0.8, 1))
    if chaser.arm is None:
        parent, offset = _links(base, scenario, names)
    else:
        parent, offset = _attached_arm(spec, base, scenario)
    ee = chaser.end_effector
    _part(parent, "housing", offset, ee.housing, (0.04, 0.04), (0.5, 0.5, 0.5, 1))
    slider = _part(parent, "slider", offset, ee.slider, (0.025, 0.025), (0.9, 0.6, 0.2, 1))
    _joint(slider, names[-3], "slide", (1, 0, 0), ee.axial_spring)
    plate = _part(slider, "plate", ee.slider.length, ee.plate, (ee.plate.width / 2, ee.plate.height / 2),
                  (0.85, 0.3, 0.3, 1))  # fmt: skip
    _joint(plate, names[-2], "hinge", (0, 0, 1), ee.torsional_spring)
    _joint(plate, names[-1], "hinge", (0, 1, 0), ee.tilt_spring)
    plate.add_site(name="contact_face", pos=[ee.plate.length, 0.0, 0.0], size=[0.01, 0.005, 0.005])


def _target(world, scenario: SpatialScenario) -> None:
    import mujoco

    target = scenario.target
    body = world.add_body(name="target", pos=[0.0, 0.0, 0.0])
    body.add_joint(name="target_free", type=mujoco.mjtJoint.mjJNT_FREE)
    _inertial(body, target.mass, target.inertia, 0.0)
    _geom(body, TARGET_GEOM, "box", [s / 2 for s in target.size], (0.3, 0.7, 0.4, 1))
    body.add_site(name="target_centre", size=[0.01, 0.005, 0.005])


def spatial_chaser_spec(scenario: SpatialScenario):
    """The free-floating spatial chaser alone (no target, no contact) as an ``MjSpec``."""
    spec = _new_spec(scenario, "spacecapture_spatial_chaser")
    _chaser(spec, scenario)
    return spec


def spatial_chaser_model(scenario: SpatialScenario):
    """:func:`spatial_chaser_spec` compiled: the engine's own dynamics of the spatial chain."""
    return compile_spec(spatial_chaser_spec(scenario))


def spatial_scene_spec(scenario: SpatialScenario):
    """The whole spatial scene as an ``MjSpec``: chaser, target, contact pair, lights, sensors and the
    keyframe ``initial`` (at the default pose until :func:`build_spatial_scene` computes it on the compiled
    model)."""
    import mujoco

    spec = _new_spec(scenario, "spacecapture_spatial_scene")
    world = spec.worldbody
    directional = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    world.add_light(name="sun", type=directional, pos=[0, 0, 10], dir=[0, 0, -1], diffuse=[0.7] * 3,
                    specular=[0.2] * 3)  # fmt: skip
    world.add_light(name="fill", type=directional, pos=[-10, -10, 5], dir=[1, 1, -0.5], diffuse=[0.3] * 3,
                    specular=[0.0] * 3)  # fmt: skip
    _chaser(spec, scenario)
    _target(world, scenario)
    _contact_and_sensors(spec, scenario)
    spec.add_key(name=_KEY)
    return spec


@dataclass(frozen=True)
class SpatialInitial:
    """The initial state: ``qpos`` (nq,), ``qvel`` (nv,); ``tool_axis`` (3,) the plate's outward normal;
    ``effective_mass`` [kg] of a normal contact at the face's centre (for the contact's ``solref``)."""

    qpos: np.ndarray
    qvel: np.ndarray
    tool_axis: np.ndarray
    effective_mass: float


@dataclass(frozen=True, eq=False)
class SpatialScene:
    """The spatial scene of ``scenario``: its spec, its one compiled model and the initial state on it."""

    scenario: SpatialScenario
    spec: Any  # mujoco.MjSpec
    model: Any  # mujoco.MjModel
    initial: SpatialInitial

    @property
    def layout(self) -> SpatialLayout:
        return SpatialLayout(self.scenario.chaser.n_links)

    def new_data(self):
        """A data of ``model`` reset to the keyframe ``initial``."""
        import mujoco

        data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, 0)
        return data


def _chaser_state(scenario: SpatialScenario, layout: SpatialLayout) -> tuple[np.ndarray, np.ndarray]:
    init = scenario.initial
    qpos, qvel = np.zeros(layout.nq_chaser), np.zeros(layout.nv_chaser)
    qpos[:3], qpos[3:7] = init.base_pose[:3], quat_zyx(init.base_pose[3:])
    qpos[layout.joints_q] = scenario.arm_angles
    qvel[:6] = init.base_twist
    return qpos, qvel


def _initial_on(model, data, scenario: SpatialScenario) -> SpatialInitial:
    """The target's centre ``gap + a/2`` ahead of the contact face along the tool axis, offset along the
    plate's y and z, turned by ``attitude`` from the plate's frame; moving at ``speed`` toward the plate along
    the tool axis turned by ``approach_angle`` about the plate's z and ``approach_elevation`` toward it;
    spinning at ``spin`` (its own axes). Computed on the compiled scene at the chaser's initial state."""
    import mujoco

    layout = SpatialLayout(scenario.chaser.n_links)
    q0, qd0 = _chaser_state(scenario, layout)
    data.qpos[: layout.nq_chaser], data.qvel[: layout.nv_chaser] = q0, qd0
    mujoco.mj_forward(model, data)
    site = model.site("contact_face").id
    face, frame = data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()
    axis, across, up = frame[:, 0], frame[:, 1], frame[:, 2]
    init, target = scenario.initial.target, scenario.target
    centre = (
        face
        + (init.gap + target.size[0] / 2) * axis
        + init.lateral_offset * across
        + init.vertical_offset * up
    )
    face_quat = np.zeros(4)
    mujoco.mju_mat2Quat(face_quat, frame.flatten())
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, face_quat, quat_zyx(init.attitude))
    az, el = init.approach_angle, init.approach_elevation
    direction = math.cos(el) * (math.cos(az) * axis + math.sin(az) * across) + math.sin(el) * up
    # inverse effective masses along the normal at the face centre: the chaser's n^T Jp M^-1 Jp^T n, the
    # target's 1/m + c^T I_w^-1 c with c = r x n, r from the target's centre to the face
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    jn = axis @ jacp
    minv_jn = np.zeros(model.nv)
    mujoco.mj_solveM(model, data, minv_jn.reshape(1, -1), jn.reshape(1, -1))
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    c = np.cross(face - centre, axis) @ rot.reshape(3, 3)  # in the target's principal axes
    n = layout.nv_chaser
    w = float(jn[:n] @ minv_jn[:n]) + 1 / target.mass + float(c @ (c / np.asarray(target.inertia)))
    qpos = np.concatenate([q0, centre, quat])
    qvel = np.concatenate([qd0, -init.speed * direction, init.spin])
    return SpatialInitial(qpos=qpos, qvel=qvel, tool_axis=axis.copy(), effective_mass=1.0 / w)


def build_spatial_scene(scenario: SpatialScenario) -> SpatialScene:
    """The spatial scene: its spec compiled once, the initial state computed on that model, the keyframe
    ``initial`` and the contact's ``solref`` written into spec and model (values, not structure).

    Raises
    ------
    ScenarioError
        If MuJoCo's compiler refuses the scene, or the target starts inside the plate.
    """
    import mujoco

    from .scene import SENSORS, contact_solref

    spec = spatial_scene_spec(scenario)
    model = compile_spec(spec)
    data = mujoco.MjData(model)
    initial = _initial_on(model, data, scenario)
    key, pair = spec.key(_KEY), spec.pairs[0]
    key.qpos, key.qvel = initial.qpos.tolist(), initial.qvel.tolist()
    pair.solref = list(contact_solref(scenario, initial.effective_mass))
    model.key_qpos[0], model.key_qvel[0], model.pair_solref[0] = key.qpos, key.qvel, pair.solref
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    depth = -float(data.sensordata[SENSORS["distance"]][0])
    if depth > 0:
        raise ScenarioError(f"initial.target: the target starts {depth * 1e3:.3g} mm inside the plate "
                            f"(gap = {scenario.initial.target.gap!r} m); it must start clear of it: increase "
                            "gap or reduce attitude")  # fmt: skip
    return SpatialScene(scenario, spec, model, initial)


def _viewer_spec(scene: SpatialScene):
    """The scene's spec opening at its initial state: each free body placed at its initial pose (a free
    joint's ``qpos0``), each link's body turned about its one hinge by the initial angle with that angle its
    ``ref`` (a turn about the hinge's own axis leaves the axis as it was, so each coordinate keeps its
    meaning; a user's arm's ``ref`` in the unit its own file's compiler reads, degrees where it says so);
    the springs start at rest, at their bodies' own frames."""
    spec = scene.spec.copy()
    qpos, layout = scene.initial.qpos, scene.layout
    base, target = spec.body("base"), spec.body("target")
    base.pos, base.quat = qpos[:3].tolist(), qpos[3:7].tolist()
    target.pos, target.quat = qpos[layout.target_q][:3].tolist(), qpos[layout.target_q][3:].tolist()
    if np.any(qpos[layout.springs_q] != 0.0):
        raise AssertionError("the springs start at rest")
    arm = scene.scenario.chaser.arm_description
    unit = math.degrees(1.0) if arm is not None and arm.degree else 1.0  # the ref's unit, per radian
    for name, angle in zip(chain_joints(scene.scenario), qpos[layout.joints_q], strict=True):
        _turned(spec, scene.model, name, float(angle), unit)
    return spec


def chain_joints(scenario: SpatialScenario) -> tuple[str, ...]:
    """The scene's names of the chain's hinges, base outward: ``joint1..N``, or a user's arm's hinges
    prefixed with :data:`ARM_PREFIX`."""
    arm = scenario.chaser.arm_description
    if arm is None:
        return SpatialLayout(scenario.chaser.n_links).joint_names[1:-3]
    return tuple(ARM_PREFIX + name for name in arm.joints)


def _mount_shift(body) -> np.ndarray:
    """What the frames around ``body`` add to its compiled position: the mount frame's shift (the frames
    ``attach`` adds are identities); a frame of the arm's own file turned or moved is refused in one line
    (its part of the compiled pose is not known here)."""
    import mujoco

    shift, frame, quat = np.zeros(3), body.frame, mujoco.mjtOrientation.mjORIENTATION_QUAT
    while frame is not None:
        if frame.name == _MOUNT:
            shift += np.asarray(frame.pos)
        elif np.any(frame.pos != 0) or np.any(frame.quat != [1, 0, 0, 0]) or frame.alt.type != quat:
            raise ScenarioError(f"chaser.arm: body {body.name!r} lies in a <frame> of the arm's file; the "
                                "scene opening at the initial state (spacecapture mjcf, view) is not built "
                                "for such an arm: give the body its pose without a frame")  # fmt: skip
        frame = frame.frame
    return shift


def _turned(spec, model, name: str, angle: float, unit: float = 1.0) -> None:
    """The body of the hinge ``name`` turned about it by ``angle`` [rad] from the compiled ``model``'s frame
    (its axis through its anchor ``p``: the body moves by ``R (p - R_hinge p)``), the angle its ``ref``,
    written as ``angle * unit`` (the joint's compiler's unit per radian)."""
    import mujoco

    joint, compiled = spec.joint(name), model.joint(name)
    body = joint.parent
    frame = model.body(body.name)
    turn, quat = np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, compiled.axis, angle - float(model.qpos0[compiled.qposadr[0]]))
    mujoco.mju_mulQuat(quat, frame.quat, turn)
    anchor, moved, shift = np.asarray(compiled.pos, dtype=float), np.zeros(3), np.zeros(3)
    mujoco.mju_rotVecQuat(moved, anchor, turn)
    mujoco.mju_rotVecQuat(shift, anchor - moved, frame.quat)
    pos = frame.pos + shift - _mount_shift(body)
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    body.pos, body.quat = pos.tolist(), quat.tolist()
    joint.ref = angle * unit


def spatial_viewer_model(scene: SpatialScene):
    """The spatial scene opening at its initial state, compiled (``spacecapture view`` on a spatial
    scenario): its ``qpos0`` the initial positions, its keyframe ``initial`` the initial state."""
    return compile_spec(_viewer_spec(scene))


def spatial_viewer_mjcf(scene: SpatialScene) -> str:
    """The spatial scene opening at its initial state as MJCF text (MuJoCo's ``to_xml``), numbers at 17
    significant digits where this MuJoCo offers it (as :func:`~.scene.viewer_mjcf`)."""
    spec = _viewer_spec(scene)
    full = _full_xml_precision()
    spec.comment = (
        " spacecapture's spatial capture scene (an MjSpec built from the scenario), opening at the initial "
        "state: the plant alone (the spatial capture law is spacecapture.control.spatial). "
    )
    try:
        return spec.to_xml()
    finally:
        if full:
            full(6)
