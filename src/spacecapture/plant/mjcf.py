"""The capture scene as MJCF, generated from the scenario: the chaser (:mod:`.chain`), the target on three
planar joints after it (``[xt, yt, tht]``), the one plate-target contact pair in physical units, the
sensors the loop logs and the keyframe of the initial state."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..scenario import Scenario
from .chain import DEPTH, chaser_mjcf, chaser_to, fmt, inertial, mjcf_root
from .initial import initial_scene

__all__ = [
    "PLATE_GEOM",
    "SENSORS",
    "TARGET_GEOM",
    "chaser_mjcf",
    "contact_solref",
    "scene_mjcf",
    "viewer_mjcf",
]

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
    return _as_text(_scene(scenario))


def viewer_mjcf(scenario: Scenario) -> str:
    """The capture scene as :func:`scene_mjcf`, written so that its default pose (``qpos0``) is the initial
    state: a viewer opens it there, not with the target inside the base. Each joint's ``ref`` is its initial
    value and its body is placed at that value, so that every joint coordinate means what it means in the
    plant's scene (the same world pose at the same ``qpos``; tests/test_render.py checks the two against
    each other). The plant keeps :func:`scene_mjcf`, whose frames carry no rounding of these placements.
    """
    root = _scene(scenario)
    _rest_at(root.find("worldbody"), initial_scene(scenario).qpos)
    return _as_text(root)


def _rest_at(world: ET.Element | None, qpos) -> None:
    """Moves every body to the pose its joints give at ``qpos`` and sets those values as the joints'
    ``ref``. The scene's bodies start unrotated, with their slide joints before their hinges (about z)."""
    assert world is not None
    values = iter(float(v) for v in qpos)
    for body in world.iter("body"):
        assert body.get("quat") is None, "a scene body is written unrotated"
        pos = [float(v) for v in body.get("pos", "0 0 0").split()]
        turn, slides = 0.0, []
        for joint in body.findall("joint"):
            value, axis = next(values), [float(v) for v in joint.get("axis", "0 0 1").split()]
            joint.set("ref", repr(value))
            if joint.get("type") == "slide":
                assert turn == 0.0, "a slide after a hinge in one body"
                pos = [p + value * a for p, a in zip(pos, axis, strict=True)]
                slides.append((joint, axis))
            else:
                assert axis == [0.0, 0.0, 1.0], "hinges turn about z"
                turn += value
        body.set("pos", fmt(*pos))
        if turn != 0.0:
            body.set("quat", fmt(math.cos(turn / 2), 0, 0, math.sin(turn / 2)))
            c, s = math.cos(turn), math.sin(turn)  # the slides keep their parent-frame axes
            for joint, (ax, ay, az) in slides:
                joint.set("axis", fmt(c * ax + s * ay, -s * ax + c * ay, az))
    assert next(values, None) is None, "one value per joint"


def _as_text(root: ET.Element) -> str:
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _scene(scenario: Scenario) -> ET.Element:
    init = initial_scene(scenario)
    root, world = mjcf_root(scenario, "spacecapture_scene")
    # a light from above the plane, for MuJoCo's renderer and viewer (lights take no part in the dynamics)
    ET.SubElement(world, "light", name="sun", directional="true", pos="0 0 10", dir="0 0 -1",
                  diffuse="0.8 0.8 0.8", specular="0.2 0.2 0.2")  # fmt: skip
    chaser_to(world, scenario)
    target = scenario.target
    body = ET.SubElement(world, "body", name="target", pos="0 0 0")
    for name, kind, axis in (("target_x", "slide", "1 0 0"), ("target_y", "slide", "0 1 0"),
                             ("target_th", "hinge", "0 0 1")):  # fmt: skip
        ET.SubElement(body, "joint", name=name, type=kind, axis=axis)
    inertial(body, target.mass, target.inertia, 0.0)
    a, b = target.size
    ET.SubElement(body, "geom", name=TARGET_GEOM, type="box", size=fmt(a / 2, b / 2, DEPTH),
                  contype="0", conaffinity="0", rgba="0.3 0.7 0.4 1", mass="0")  # fmt: skip
    ET.SubElement(body, "site", name="target_centre", size="0.01")

    contact = ET.SubElement(root, "contact")
    k, damp = contact_solref(scenario, init.effective_mass)
    mu = scenario.contact.friction
    # mu = 0 is a frictionless contact (condim 1): a condim-3 contact with zero friction is ill-posed
    condim = "1" if mu == 0 else "3"
    ET.SubElement(contact, "pair", geom1=PLATE_GEOM, geom2=TARGET_GEOM, condim=condim,
                  friction=fmt(mu, mu, 0.005, 0.0001, 0.0001), solref=fmt(k, damp),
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
    ET.SubElement(keyframe, "key", name="initial", qpos=fmt(*init.qpos), qvel=fmt(*init.qvel))
    return root
