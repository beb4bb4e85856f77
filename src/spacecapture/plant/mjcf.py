"""MuJoCo model (MJCF) of the scene, generated from the Scenario: the independent plant.

The chain follows DESIGN.md: the base on three planar joints at its centre of mass (slide x, slide y,
hinge z), revolute links with the joint at the proximal end, prismatic part 1 welded to the last link,
prismatic part 2 on a slide joint (the axial spring), the contact plane on a hinge (the torsional spring).
The springs are joint stiffness and damping at rest at zero. Gravity is zero. The joint order equals the
coordinate order of the model, ``[x0, y0, th0, th1..thN, dxs, ths]``; the scene adds the target's three
planar joints ``[xt, yt, tht]`` after them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..scenario import Scenario

__all__ = ["InitialScene", "chaser_mjcf", "contact_solref", "initial_scene", "joint_names", "scene_mjcf"]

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

#: Half-thickness (m) of the visual and collision geometry out of the plane; it plays no role in the
#: planar dynamics (the inertia is set explicitly).
_DEPTH = 0.05


def joint_names(n_links: int) -> list[str]:
    return [
        "base_x",
        "base_y",
        "base_th",
        *[f"joint{i}" for i in range(1, n_links + 1)],
        "axial",
        "torsional",
    ]


def _fmt(*values: float) -> str:
    return " ".join(repr(float(v)) for v in values)


def _inertial(body: ET.Element, mass: float, inertia: float, com_x: float) -> None:
    # Only the z entry matters in the plane; x and y are set to make a valid 3-D inertia (A + B >= C).
    ET.SubElement(
        body, "inertial", pos=_fmt(com_x, 0, 0), mass=repr(mass), diaginertia=_fmt(inertia, inertia, inertia)
    )


def _part(parent: ET.Element, name: str, offset: float, part, half_section: tuple[float, float], rgba: str,
          joint: tuple | None = None) -> ET.Element:  # fmt: skip
    """An end-effector part along the tool axis from ``offset``: its body, its spring joint (name, type, axis,
    spring), its inertia and a box geom of the given half cross-section."""
    body = ET.SubElement(parent, "body", name=name, pos=_fmt(offset, 0, 0))
    if joint is not None:
        joint_name, kind, axis, spring = joint
        ET.SubElement(body, "joint", name=joint_name, type=kind, axis=axis, stiffness=repr(spring.stiffness),
                      damping=repr(spring.damping))  # fmt: skip
    _inertial(body, part.mass, part.inertia, part.length / 2)
    size = _fmt(part.length / 2, *half_section)
    ET.SubElement(body, "geom", name=f"{name}_geom", type="box", size=size, pos=_fmt(part.length / 2, 0, 0),
                  contype="0", conaffinity="0", rgba=rgba, mass="0")  # fmt: skip
    return body


def _chaser(world: ET.Element, scenario: Scenario) -> None:
    chaser = scenario.chaser
    names = joint_names(chaser.n_links)
    base = ET.SubElement(world, "body", name="base", pos="0 0 0")
    ET.SubElement(base, "joint", name=names[0], type="slide", axis="1 0 0")
    ET.SubElement(base, "joint", name=names[1], type="slide", axis="0 1 0")
    ET.SubElement(base, "joint", name=names[2], type="hinge", axis="0 0 1")
    _inertial(base, chaser.base.mass, chaser.base.inertia, 0.0)
    half = chaser.base.mount
    ET.SubElement(
        base,
        "geom",
        name="base_geom",
        type="box",
        size=_fmt(half, half, _DEPTH),
        contype="0",
        conaffinity="0",
        rgba="0.75 0.75 0.8 1",
        mass="0",
    )

    parent, offset = base, chaser.base.mount
    for i, link in enumerate(chaser.links, start=1):
        body = ET.SubElement(parent, "body", name=f"link{i}", pos=_fmt(offset, 0, 0))
        ET.SubElement(body, "joint", name=names[2 + i], type="hinge", axis="0 0 1")
        _inertial(body, link.mass, link.inertia, link.length / 2)
        ET.SubElement(
            body,
            "geom",
            name=f"link{i}_geom",
            type="capsule",
            fromto=_fmt(0, 0, 0, link.length, 0, 0),
            size="0.04",
            contype="0",
            conaffinity="0",
            rgba="0.3 0.5 0.8 1",
            mass="0",
        )
        parent, offset = body, link.length

    ee = chaser.end_effector
    _part(parent, "housing", offset, ee.housing, (0.04, 0.04), "0.5 0.5 0.5 1")
    slider = _part(parent, "slider", offset, ee.slider, (0.025, 0.025), "0.9 0.6 0.2 1",
                   joint=(names[-2], "slide", "1 0 0", ee.axial_spring))  # fmt: skip
    plate = _part(slider, "plate", ee.slider.length, ee.plate, (ee.plate.width / 2, _DEPTH), "0.85 0.3 0.3 1",
                  joint=(names[-1], "hinge", "0 0 1", ee.torsional_spring))  # fmt: skip
    ET.SubElement(plate, "site", name="contact_face", pos=_fmt(ee.plate.length, 0, 0), size="0.01")


def _root(scenario: Scenario, name: str) -> tuple[ET.Element, ET.Element]:
    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    sim = scenario.simulation
    option = ET.SubElement(
        root, "option", timestep=repr(sim.physics_step), gravity="0 0 0", integrator=sim.integrator
    )
    ET.SubElement(option, "flag", energy="enable")
    return root, ET.SubElement(root, "worldbody")


def chaser_mjcf(scenario: Scenario) -> str:
    """The free-floating chaser alone (no target, no contact) as an MJCF string.

    Parameters
    ----------
    scenario : Scenario
        Masses, lengths, inertias, springs and the physics step and integrator are taken from it.
    """
    root, world = _root(scenario, "spacecapture_chaser")
    _chaser(world, scenario)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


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


def initial_scene(scenario: Scenario) -> InitialScene:
    """Place the target's centre ``gap + a/2`` ahead of the contact face and ``lateral_offset`` across the
    tool axis, turned by ``attitude`` from parallel (its near face then lies ``gap`` ahead where it crosses
    the tool axis); moving at ``speed`` toward the plate along the tool axis turned by ``approach_angle``,
    spinning at ``spin``."""
    import mujoco

    from ..validation import initial_chaser_state

    model = mujoco.MjModel.from_xml_string(chaser_mjcf(scenario))
    data = mujoco.MjData(model)
    q0, qd0 = initial_chaser_state(scenario)
    data.qpos[:], data.qvel[:] = q0, qd0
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
    w = float(jn @ minv_jn) + 1 / target.mass + init.lateral_offset**2 / target.inertia

    qpos = np.concatenate([q0, centre, [psi + init.attitude]])
    qvel = np.concatenate([qd0, velocity, [init.spin]])
    return InitialScene(qpos=qpos, qvel=qvel, tool_axis=axis, effective_mass=1.0 / w)


def contact_solref(scenario: Scenario, effective_mass: float) -> tuple[float, float]:
    """MuJoCo's ``solref = (-k, -b)`` is per unit effective mass (a reference acceleration); the physical
    stiffness K (N/m) and damping B (N*s/m) of a normal contact of effective mass m are k = K/m, b = B/m."""
    c = scenario.contact
    return -c.stiffness / effective_mass, -c.damping / effective_mass


def scene_mjcf(scenario: Scenario) -> str:
    """The capture scene: the chaser, the target on three planar joints, and the plate-target contact in
    physical units. A keyframe ``initial`` holds the scenario's initial state (:class:`MujocoPlant` checks
    that the target does not start inside the plate).
    """
    init = initial_scene(scenario)
    root, world = _root(scenario, "spacecapture_scene")
    _chaser(world, scenario)
    target = scenario.target
    body = ET.SubElement(world, "body", name="target", pos="0 0 0")
    for name, kind, axis in (("target_x", "slide", "1 0 0"), ("target_y", "slide", "0 1 0"),
                             ("target_th", "hinge", "0 0 1")):  # fmt: skip
        ET.SubElement(body, "joint", name=name, type=kind, axis=axis)
    _inertial(body, target.mass, target.inertia, 0.0)
    a, b = target.size
    ET.SubElement(body, "geom", name=TARGET_GEOM, type="box", size=_fmt(a / 2, b / 2, _DEPTH),
                  contype="0", conaffinity="0", rgba="0.3 0.7 0.4 1", mass="0")  # fmt: skip
    ET.SubElement(body, "site", name="target_centre", size="0.01")

    contact = ET.SubElement(root, "contact")
    k, damp = contact_solref(scenario, init.effective_mass)
    mu = scenario.contact.friction
    ET.SubElement(contact, "pair", geom1=PLATE_GEOM, geom2=TARGET_GEOM, condim="3",
                  friction=_fmt(mu, mu, 0.005, 0.0001, 0.0001), solref=_fmt(k, damp),
                  solimp="0.99 0.99 0.001 0.5 2")  # fmt: skip
    # What the loop logs, computed by the engine in the same pass as the dynamics (see SENSORS).
    sensor = ET.SubElement(root, "sensor")
    ET.SubElement(sensor, "framepos", name="face_pos", objtype="site", objname="contact_face")
    ET.SubElement(sensor, "framexaxis", name="face_axis", objtype="site", objname="contact_face")
    ET.SubElement(sensor, "e_kinetic", name="kinetic_energy")
    ET.SubElement(sensor, "e_potential", name="potential_energy")
    ET.SubElement(sensor, "distance", name="plate_target_distance", geom1=PLATE_GEOM, geom2=TARGET_GEOM,
                  cutoff=repr(_DISTANCE_CUTOFF))  # fmt: skip
    ET.SubElement(sensor, "contact", name="contact", geom1=PLATE_GEOM, geom2=TARGET_GEOM, data="found force",
                  reduce="netforce", num="1")  # fmt: skip
    keyframe = ET.SubElement(root, "keyframe")
    ET.SubElement(keyframe, "key", name="initial", qpos=_fmt(*init.qpos), qvel=_fmt(*init.qvel))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
