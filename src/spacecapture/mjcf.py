"""MuJoCo model (MJCF) of the scene, generated from the Scenario: the independent plant.

The chain follows DESIGN.md: the base on three planar joints at its centre of mass (slide x, slide y,
hinge z), revolute links with the joint at the proximal end, prismatic part 1 welded to the last link,
prismatic part 2 on a slide joint (the axial spring), the contact plane on a hinge (the torsional spring).
The springs are joint stiffness and damping at rest at zero. Gravity is zero. The joint order equals the
coordinate order of the model, ``[x0, y0, th0, th1..thN, dxs, ths]``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .scenario import Scenario

__all__ = ["chaser_mjcf", "joint_names"]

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
    housing = ET.SubElement(parent, "body", name="housing", pos=_fmt(offset, 0, 0))
    _inertial(housing, ee.housing.mass, ee.housing.inertia, ee.housing.length / 2)
    ET.SubElement(
        housing,
        "geom",
        name="housing_geom",
        type="box",
        size=_fmt(ee.housing.length / 2, 0.04, 0.04),
        pos=_fmt(ee.housing.length / 2, 0, 0),
        contype="0",
        conaffinity="0",
        rgba="0.5 0.5 0.5 1",
        mass="0",
    )

    slider = ET.SubElement(parent, "body", name="slider", pos=_fmt(offset, 0, 0))
    ET.SubElement(
        slider,
        "joint",
        name=names[-2],
        type="slide",
        axis="1 0 0",
        stiffness=repr(ee.axial_spring.stiffness),
        damping=repr(ee.axial_spring.damping),
    )
    _inertial(slider, ee.slider.mass, ee.slider.inertia, ee.slider.length / 2)
    ET.SubElement(
        slider,
        "geom",
        name="slider_geom",
        type="box",
        size=_fmt(ee.slider.length / 2, 0.025, 0.025),
        pos=_fmt(ee.slider.length / 2, 0, 0),
        contype="0",
        conaffinity="0",
        rgba="0.9 0.6 0.2 1",
        mass="0",
    )

    plate = ET.SubElement(slider, "body", name="plate", pos=_fmt(ee.slider.length, 0, 0))
    ET.SubElement(
        plate,
        "joint",
        name=names[-1],
        type="hinge",
        axis="0 0 1",
        stiffness=repr(ee.torsional_spring.stiffness),
        damping=repr(ee.torsional_spring.damping),
    )
    _inertial(plate, ee.plate.mass, ee.plate.inertia, ee.plate.length / 2)
    ET.SubElement(
        plate,
        "geom",
        name="plate_geom",
        type="box",
        size=_fmt(ee.plate.length / 2, ee.plate.width / 2, _DEPTH),
        pos=_fmt(ee.plate.length / 2, 0, 0),
        contype="0",
        conaffinity="0",
        rgba="0.85 0.3 0.3 1",
        mass="0",
    )
    ET.SubElement(plate, "site", name="contact_face", pos=_fmt(ee.plate.length, 0, 0), size="0.01")


def chaser_mjcf(scenario: Scenario) -> str:
    """The free-floating chaser alone (no target, no contact) as an MJCF string.

    Parameters
    ----------
    scenario : Scenario
        Masses, lengths, inertias, springs and the physics step and integrator are taken from it.
    """
    root = ET.Element("mujoco", model="spacecapture_chaser")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    sim = scenario.simulation
    ET.SubElement(root, "option", timestep=repr(sim.physics_step), gravity="0 0 0", integrator=sim.integrator)
    world = ET.SubElement(root, "worldbody")
    _chaser(world, scenario)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
