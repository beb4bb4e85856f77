"""The capture scene as one MuJoCo ``MjSpec``, built from the scenario in one pass, and compiled once.

The spec holds the chaser (the free-floating base on three planar joints at its centre of mass, the revolute
links with their joints at their proximal ends, the spring-damper end-effector: the housing welded to the
last link, the slider on a slide joint (the axial spring), the contact plane on a hinge (the torsional
spring)), the target on three planar joints after it (``[xt, yt, tht]``), the one plate-target contact pair
in physical units, a light, the sensors the loop logs and the keyframe ``initial``. The springs are joint
stiffness and damping at rest at zero; gravity is zero; the joint order is the coordinate order of
:class:`~spacecapture.layout.ChainLayout`. This module is the only one that knows MJCF: the plant's model,
the initial state, ``spacecapture mjcf``, the viewer, the renderer and ``feasibility`` all come from here.

:func:`build_scene` compiles the spec once and computes the initial state on that compiled model (the
contact face's pose and the effective mass of a normal contact there). The two values that depend on it,
the keyframe and the contact's ``solref``, are written into the spec and into the compiled model's own
fields; nothing structural is edited after compiling (tests/test_scene.py checks the model against a fresh
compile of the finished spec, field for field).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..layout import ChainLayout
from ..scenario import Scenario
from ..scenario.spatial import SpatialScenario

__all__ = [
    "DEPTH",
    "PLATE_GEOM",
    "SENSORS",
    "TARGET_GEOM",
    "InitialScene",
    "Scene",
    "build_scene",
    "chaser_model",
    "chaser_spec",
    "compile_spec",
    "contact_solref",
    "initial_chaser_state",
    "initial_scene",
    "scene_spec",
    "viewer_mjcf",
    "viewer_spec",
]

#: Half-thickness (m) of the visual and collision geometry out of the plane; it plays no role in the
#: planar dynamics (the inertia is set explicitly).
DEPTH = 0.05

#: The geoms that collide: the plate's contact face and the target. Nothing else has contact.
PLATE_GEOM = "plate_geom"
TARGET_GEOM = "target_geom"

#: Layout of the scene's sensordata: name -> slice. The contact force is the net force of the plate on
#: the target in world axes; the distance is signed (negative: penetration), capped at the cutoff.
SENSORS = {
    "face_pos": slice(0, 3),
    "face_axis": slice(3, 6),
    "kinetic_energy": slice(6, 7),
    "potential_energy": slice(7, 8),
    "distance": slice(8, 9),
    "contact_count": slice(9, 10),
    "contact_force": slice(10, 13),
}
_DISTANCE_CUTOFF = 0.05
_KEY = "initial"


@dataclass(frozen=True)
class InitialScene:
    """Initial state of the scene and the contact calibration, computed from the scenario.

    ``qpos``/``qvel`` are (n + 3,): the chaser coordinates then ``[xt, yt, tht]``. ``tool_axis`` is the unit
    vector of the plate's outward normal at the start; ``effective_mass`` (kg) is the reduced mass of a
    centred normal contact between the plate's face and the target at the start, which turns the physical
    contact stiffness and damping into MuJoCo's mass-normalized ``solref``.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    tool_axis: np.ndarray
    effective_mass: float


@dataclass(frozen=True, eq=False)
class Scene:
    """The scene of ``scenario``: its spec, its one compiled model (the plant's truth) and the initial state
    computed on it.

    ``model`` is MuJoCo's compile of ``spec`` with the keyframe ``initial`` and the contact's ``solref`` of
    ``initial``; a caller that edits ``spec`` compiles it again (:func:`compile_spec`), never edits
    ``model``'s structure. Plants that share a scene share its model, each with a data of its own
    (:meth:`new_data`).
    """

    scenario: Scenario
    spec: Any  # mujoco.MjSpec
    model: Any  # mujoco.MjModel
    initial: InitialScene
    #: The data the initial state was computed on, for the first :meth:`new_data` (a data's arena, 14 MiB
    #: by MuJoCo's default for this scene, costs about as much to allocate as the scene to compile).
    _spare: list[Any] = field(default_factory=list, repr=False)

    def new_data(self):
        """A data of ``model`` for one user, reset to the keyframe ``initial`` (``mj_resetDataKeyframe``: the
        same state as a new data reset there): the first call hands over the data the initial state was
        computed on, later calls make new ones."""
        import mujoco

        data = self._spare.pop() if self._spare else mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, 0)
        return data


def contact_solref(scenario: Scenario | SpatialScenario, effective_mass: float) -> tuple[float, float]:
    """MuJoCo's ``solref = (-k, -b)`` is per unit effective mass (a reference acceleration); the physical
    stiffness K (N/m) and damping B (N*s/m) of a normal contact of effective mass m are k = K/m, b = B/m."""
    c = scenario.contact
    return -c.stiffness / effective_mass, -c.damping / effective_mass


def initial_chaser_state(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """q0, qd0 of the chaser, (N + 5,) each, from ``scenario.initial``: springs at rest, arm at rest, the
    base at ``base_pose`` moving with ``base_twist``."""
    init = scenario.initial
    q0 = np.array([*init.base_pose, *(init.arm_angles or ()), 0.0, 0.0])
    qd0 = np.zeros_like(q0)
    qd0[ChainLayout(scenario.chaser.n_links).base] = init.base_twist
    return q0, qd0


# --- the spec -------------------------------------------------------------------------------------------


def _new_spec(scenario: Scenario | SpatialScenario, name: str):
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    sim, option = scenario.simulation, spec.option
    option.timestep = sim.physics_step
    option.gravity = [0.0, 0.0, 0.0]
    option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{sim.integrator.upper()}")
    option.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    return spec


def _inertial(body, mass: float, inertia: float, com_x: float) -> None:
    # Only the z entry matters in the plane; x and y are set to make a valid 3-D inertia (A + B >= C).
    body.explicitinertial = True
    body.ipos = [com_x, 0.0, 0.0]
    body.mass = mass
    body.inertia = [inertia, inertia, inertia]


def _geom(body, name: str, kind: str, size: list[float], rgba: tuple[float, ...], **placed: Any) -> None:
    """A massless visual geom that collides with nothing (the one pair is explicit)."""
    import mujoco

    body.add_geom(name=name, type=getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}"), size=size,
                  contype=0, conaffinity=0, rgba=list(rgba), mass=0.0, **placed)  # fmt: skip


def _joint(body, name: str, kind: str, axis: tuple[float, float, float], spring=None) -> None:
    import mujoco

    joint = body.add_joint(name=name, type=getattr(mujoco.mjtJoint, f"mjJNT_{kind.upper()}"), axis=list(axis))
    if spring is not None:
        joint.stiffness[0], joint.damping[0] = spring.stiffness, spring.damping


def _planar_joints(body, names: tuple[str, ...]) -> None:
    """Slide x, slide y, hinge z: a body's three planar coordinates."""
    for name, kind, axis in zip(names, ("slide", "slide", "hinge"), ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
                                strict=True):  # fmt: skip
        _joint(body, name, kind, axis)


def _part(parent, name: str, offset: float, part, half_section: tuple[float, float],
          rgba: tuple[float, ...], joint: tuple | None = None):  # fmt: skip
    """An end-effector part along the tool axis from ``offset``: its body, its spring joint (name, kind,
    axis, spring), its inertia and a box geom of the given half cross-section."""
    body = parent.add_body(name=name, pos=[offset, 0.0, 0.0])
    if joint is not None:
        _joint(body, *joint)
    _inertial(body, part.mass, part.inertia, part.length / 2)
    _geom(body, f"{name}_geom", "box", [part.length / 2, *half_section], rgba, pos=[part.length / 2, 0, 0])
    return body


def _chaser(world, scenario: Scenario) -> None:
    chaser = scenario.chaser
    names = ChainLayout(chaser.n_links).mjcf_joint_names
    base = world.add_body(name="base", pos=[0.0, 0.0, 0.0])
    _planar_joints(base, names[:3])
    _inertial(base, chaser.base.mass, chaser.base.inertia, 0.0)
    half = chaser.base.mount
    _geom(base, "base_geom", "box", [half, half, DEPTH], (0.75, 0.75, 0.8, 1))
    parent, offset = base, chaser.base.mount
    for i, link in enumerate(chaser.links, start=1):
        body = parent.add_body(name=f"link{i}", pos=[offset, 0.0, 0.0])
        _joint(body, names[2 + i], "hinge", (0, 0, 1))
        _inertial(body, link.mass, link.inertia, link.length / 2)
        _geom(body, f"link{i}_geom", "capsule", [0.04, 0, 0], (0.3, 0.5, 0.8, 1),
              fromto=[0, 0, 0, link.length, 0, 0])  # fmt: skip
        parent, offset = body, link.length
    ee = chaser.end_effector
    _part(parent, "housing", offset, ee.housing, (0.04, 0.04), (0.5, 0.5, 0.5, 1))
    slider = _part(parent, "slider", offset, ee.slider, (0.025, 0.025), (0.9, 0.6, 0.2, 1),
                   joint=(names[-2], "slide", (1, 0, 0), ee.axial_spring))  # fmt: skip
    torsional = (names[-1], "hinge", (0, 0, 1), ee.torsional_spring)
    section = (ee.plate.width / 2, DEPTH)
    plate = _part(slider, "plate", ee.slider.length, ee.plate, section, (0.85, 0.3, 0.3, 1), joint=torsional)
    plate.add_site(name="contact_face", pos=[ee.plate.length, 0.0, 0.0], size=[0.01, 0.005, 0.005])


def _target(world, scenario: Scenario) -> None:
    target = scenario.target
    body = world.add_body(name="target", pos=[0.0, 0.0, 0.0])
    _planar_joints(body, ("target_x", "target_y", "target_th"))
    _inertial(body, target.mass, target.inertia, 0.0)
    a, b = target.size
    _geom(body, TARGET_GEOM, "box", [a / 2, b / 2, DEPTH], (0.3, 0.7, 0.4, 1))
    body.add_site(name="target_centre", size=[0.01, 0.005, 0.005])


def _contact_and_sensors(spec, scenario: Scenario | SpatialScenario) -> None:
    """The plate-target pair (its ``solref`` set by :func:`build_scene`) and what the loop logs, computed by
    the engine in the same pass as the dynamics (see :data:`SENSORS`)."""
    import mujoco

    mu = scenario.contact.friction
    # mu = 0 is a frictionless contact (condim 1): a condim-3 contact with zero friction is ill-posed
    spec.add_pair(geomname1=PLATE_GEOM, geomname2=TARGET_GEOM, condim=1 if mu == 0 else 3,
                  friction=[mu, mu, 0.005, 0.0001, 0.0001], solimp=[0.99, 0.99, 0.001, 0.5, 2])  # fmt: skip
    sens, obj = mujoco.mjtSensor, mujoco.mjtObj
    site = {"objtype": obj.mjOBJ_SITE, "objname": "contact_face"}
    plate, target = (obj.mjOBJ_GEOM, PLATE_GEOM), (obj.mjOBJ_GEOM, TARGET_GEOM)
    pair = dict(zip(("objtype", "objname", "reftype", "refname"), plate + target, strict=True))
    spec.add_sensor(name="face_pos", type=sens.mjSENS_FRAMEPOS, **site)
    spec.add_sensor(name="face_axis", type=sens.mjSENS_FRAMEXAXIS, **site)
    spec.add_sensor(name="kinetic_energy", type=sens.mjSENS_E_KINETIC)
    spec.add_sensor(name="potential_energy", type=sens.mjSENS_E_POTENTIAL)
    spec.add_sensor(name="plate_target_distance", type=sens.mjSENS_GEOMDIST, cutoff=_DISTANCE_CUTOFF, **pair)
    # data "found force" (bits 0 and 1: 3), reduce "netforce" (3), one slot: MJCF's <contact> sensor
    spec.add_sensor(name="contact", type=sens.mjSENS_CONTACT, intprm=[3, 3, 1], **pair)


def chaser_spec(scenario: Scenario):
    """The free-floating chaser alone (no target, no contact), as an ``MjSpec``: masses, lengths, inertias,
    springs, the physics step and the integrator from ``scenario``."""
    spec = _new_spec(scenario, "spacecapture_chaser")
    _chaser(spec.worldbody, scenario)
    return spec


def scene_spec(scenario: Scenario):
    """The whole capture scene as an ``MjSpec``: the chaser, the target, the contact pair, a light, the
    sensors and the keyframe ``initial`` (left at the default pose and the pair at MuJoCo's default
    ``solref`` until :func:`build_scene` computes them on the compiled model)."""
    import mujoco

    spec = _new_spec(scenario, "spacecapture_scene")
    world = spec.worldbody
    # a light from above the plane, for MuJoCo's renderer and viewer (lights take no part in the dynamics)
    world.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 10], dir=[0, 0, -1],
                    diffuse=[0.8] * 3, specular=[0.2] * 3)  # fmt: skip
    _chaser(world, scenario)
    _target(world, scenario)
    _contact_and_sensors(spec, scenario)
    spec.add_key(name=_KEY)
    return spec


# --- compiled -------------------------------------------------------------------------------------------


def compile_spec(spec):
    """The spec's ``MjModel``; what MuJoCo's compiler refuses (a mass below its mjMINVAL = 1e-15) as a
    :class:`ScenarioError`."""
    try:
        return spec.compile()
    except ValueError as exc:
        said = " ".join(str(exc).removeprefix("Error: ").split())
        raise ScenarioError(f"the scenario's scene does not compile in MuJoCo: {said}; give masses and "
                            "inertias above 1e-15 (MuJoCo's mjMINVAL)") from None  # fmt: skip


def chaser_model(scenario: Scenario):
    """The chaser alone (:func:`chaser_spec`) compiled: the engine's own dynamics of the chain."""
    return compile_spec(chaser_spec(scenario))


def _initial_on(model, data, scenario: Scenario) -> InitialScene:
    """Place the target's centre ``gap + a/2`` ahead of the contact face and ``lateral_offset`` across the
    tool axis, turned by ``attitude`` from parallel (its near face then lies ``gap`` ahead where it crosses
    the tool axis); moving at ``speed`` toward the plate along the tool axis turned by ``approach_angle``,
    spinning at ``spin``. The face and the chaser's mass matrix are the compiled scene's at the chaser's
    initial state (the target is a tree of its own: the chaser's block of the mass matrix is the chaser's).
    """
    import mujoco

    q0, qd0 = initial_chaser_state(scenario)
    n = len(q0)
    data.qpos[:n], data.qvel[:n] = q0, qd0
    mujoco.mj_forward(model, data)
    site = model.site("contact_face").id
    face = data.site_xpos[site][:2].copy()
    axis = data.site_xmat[site].reshape(3, 3)[:2, 0].copy()
    across = np.array([-axis[1], axis[0]])
    psi = float(np.arctan2(axis[1], axis[0]))

    init = scenario.initial.target
    depth = scenario.target.size[0]
    centre = face + (init.gap + depth / 2) * axis + init.lateral_offset * across
    heading = psi + init.approach_angle
    velocity = -init.speed * np.array([np.cos(heading), np.sin(heading)])

    # inverse effective masses along the normal at the face centre: chaser side n^T Jp M^-1 Jp^T n,
    # target side 1/m + (r x n)^2 / I with r x n = lateral offset
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    jn = axis @ jacp[:2]
    minv_jn = np.zeros(model.nv)
    mujoco.mj_solveM(model, data, minv_jn.reshape(1, -1), jn.reshape(1, -1))
    target = scenario.target
    w = float(jn[:n] @ minv_jn[:n]) + 1 / target.mass + init.lateral_offset**2 / target.inertia

    qpos = np.concatenate([q0, centre, [psi + init.attitude]])
    qvel = np.concatenate([qd0, velocity, [init.spin]])
    return InitialScene(qpos=qpos, qvel=qvel, tool_axis=axis, effective_mass=1.0 / w)


def build_scene(scenario: Scenario) -> Scene:
    """The scene of ``scenario``: its spec, compiled once, and the initial state computed on that model; the
    keyframe ``initial`` and the contact's ``solref`` written into both spec and model.

    Raises
    ------
    ScenarioError
        If MuJoCo's compiler refuses the scene (a mass or inertia below 1e-15).
    """
    import mujoco

    spec = scene_spec(scenario)
    model = compile_spec(spec)
    data = mujoco.MjData(model)
    initial = _initial_on(model, data, scenario)
    key, pair = spec.key(_KEY), spec.pairs[0]
    key.qpos, key.qvel = initial.qpos.tolist(), initial.qvel.tolist()
    pair.solref = list(contact_solref(scenario, initial.effective_mass))
    # values of the model, not its structure: what a compile of the finished spec gives (tests/test_scene.py)
    model.key_qpos[0], model.key_qvel[0], model.pair_solref[0] = key.qpos, key.qvel, pair.solref
    return Scene(scenario, spec, model, initial, [data])


def initial_scene(scenario: Scenario) -> InitialScene:
    """The initial state of ``scenario``'s scene (:func:`build_scene`)."""
    return build_scene(scenario).initial


# --- the viewer's scene ---------------------------------------------------------------------------------


def viewer_spec(scene: Scene):
    """The scene's spec written so that its default pose (``qpos0``) is the initial state: a viewer opens it
    there, not with the target inside the base. Each joint's ``ref`` is its initial value and its body is
    placed at that value, so that every joint coordinate means what it means in the plant's scene (the
    same world pose at the same ``qpos``; tests/test_render.py checks the two against each other). The
    plant keeps the scene's own spec, whose frames carry no rounding of these placements."""
    spec = scene.spec.copy()
    values = iter(float(v) for v in scene.initial.qpos)
    for body in spec.bodies[1:]:  # the world first, then depth first: the order of the joints' coordinates
        _rest_at(body, values)
    if next(values, None) is not None:
        raise AssertionError("one value per joint")
    return spec


def _rest_at(body, values) -> None:
    """Moves ``body`` to the pose its joints give at the next values and sets those as the joints' ``ref``.
    The scene's bodies start unrotated, with their slide joints before their hinges (about z)."""
    import mujoco

    if list(body.quat) != [1.0, 0.0, 0.0, 0.0]:
        raise AssertionError("a scene body is built unrotated")
    pos, turn, slides = list(body.pos), 0.0, []
    for joint in body.joints:
        value, axis = next(values), [float(a) for a in joint.axis]
        joint.ref = value
        if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
            if turn != 0.0:
                raise AssertionError("a slide after a hinge in one body")
            pos = [p + value * a for p, a in zip(pos, axis, strict=True)]
            slides.append((joint, axis))
        else:
            if axis != [0.0, 0.0, 1.0]:
                raise AssertionError("hinges turn about z")
            turn += value
    body.pos = pos
    if turn != 0.0:
        body.quat = [math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)]
        c, s = math.cos(turn), math.sin(turn)  # the slides keep their parent-frame axes
        for joint, (ax, ay, az) in slides:
            joint.axis = [c * ax + s * ay, -s * ax + c * ay, az]


def viewer_mjcf(scenario: Scenario, scene: Scene | None = None) -> str:
    """The viewer's scene (:func:`viewer_spec`) as MJCF text, MuJoCo's own ``to_xml`` of the spec, with its
    numbers at full precision where this MuJoCo offers it (17 significant digits, every double as it is;
    otherwise MuJoCo's default 6, said in the text's header comment). ``scene``: ``scenario``'s, already
    built (default: built here)."""
    spec = viewer_spec(build_scene(scenario) if scene is None else scene)
    full = _full_xml_precision()
    spec.comment = (
        " spacecapture's capture scene (an MjSpec built from the scenario), opening at the initial state: "
        "each joint's ref is its initial value, its body placed there. Numbers at "
        f"{'17 significant digits (as computed)' if full else '6 significant digits (MuJoCo default)'}. "
    )
    try:
        return spec.to_xml()
    finally:
        if full:
            full(6)


def _full_xml_precision():
    """MuJoCo's XML writer prints 6 significant digits unless its precision is raised (what MuJoCo's own
    tests do, ``FullFloatPrecision``); the switch is in the library the bindings loaded, not in the
    bindings. Sets 17 for this thread and returns the setter (to put 6 back), or None where it is absent.
    """
    import mujoco

    from .stepper import _mujoco_library

    lib = _mujoco_library(mujoco)
    setter = getattr(lib, "_mjPRIVATE__set_xml_precision", None) if lib is not None else None
    if setter is None:
        return None
    setter.argtypes, setter.restype = [ctypes.c_int], None
    setter(17)
    return setter
