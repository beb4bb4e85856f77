"""The first scenario a user writes: ``spacecapture scenario init [--links N] FILE``.

A short file in the units a person reads (``"1.4 deg/s"``, ``"5000 N/m"``), a comment per section, and only
the keys a newcomer changes first. What depends on the number of links (the initial arm angles, the joint
limits of Eq. 26, the validation torques of Section 4.2) is left out, so that its default adapts to N: the
file runs as it is for any N. ``spacecapture scenario show FILE`` prints every key, resolved.
"""

from __future__ import annotations

__all__ = ["MAX_TEMPLATE_LINKS", "scenario_template"]

#: The most links ``scenario init`` writes: the first derivation of a longer chain takes minutes
#: (``model.codegen._estimate``: about 0.02 N^3 s) and its model, as a stiff free-floating chain, is untested.
MAX_TEMPLATE_LINKS = 8

#: The paper's arm (Table 1): mass [kg], length [m], inertia [kg*m^2] of each of its three links.
_PAPER_LINKS = ((17.1, 1.0, 1.52), (17.1, 1.0, 1.52), (17.35, 1.075, 1.59))

_HEADER = """\
# A spacecapture scenario: the paper's capture (Kang et al., Sensors 2020, Section 4.3) with {what}.
# Plain numbers are SI; a string with a unit ("1.4 deg/s", "5000 N/m") is converted on load.
# Keys left out keep their defaults, the paper's values; `spacecapture scenario show FILE` prints them all.
# Run it: spacecapture run --scenario FILE
"""

_BODY = """
# The chaser's base: a free-floating spacecraft, its arm mounted `mount` ahead of its centre of mass.
[chaser.base]
mass = "364.07 kg"
inertia = "6.29 kg*m^2"
mount = "0.45 m"

# The arm, one table per link from the base outwards (any number >= 1). The initial arm angles, the joint
# limits (Eq. 26) and the validation torques (Section 4.2) are left to their defaults, which adapt to the
# number of links; to set them, give one value per link in [initial], [control] and [validation].
{links}
# The compliant end-effector's springs (the force sensor of Eq. 1-2).
[chaser.end_effector.axial_spring]
stiffness = "500 N/m"
damping = "5 N*s/m"

[chaser.end_effector.torsional_spring]
stiffness = "0.5 N*m/deg"
damping = "0.05 N*m*s/deg"

# Actuator limits: unlimited in the paper. A real spacecraft of this size has about these
# (examples/realistic-scenario.toml); uncomment them to see which strategies still capture.
[chaser.actuators]
# base_force = "22 N"
# base_torque = "1 N*m"
# joint_torque = "100 N*m"

# The tumbling target.
[target]
mass = "115 kg"
inertia = "6.11 kg*m^2"
size = ["0.55 m", "0.58 m"]

# How the target comes in, relative to the plate's face.
[initial.target]
gap = "5 cm"
lateral_offset = "0 cm"
speed = "0.17 m/s"
spin = "1.4 deg/s"
approach_angle = "0 deg"

# The plate-target contact.
[contact]
stiffness = "1e5 N/m"
damping = "300 N*s/m"
friction = 0.3

# Time steps and the simulated time.
[simulation]
physics_step = "1 ms"
control_period = "1 ms"
duration = "40 s"

# The controller (Section 3): the base PD of Eq. 9 as force gains, the impedance of Eq. 15.
[control]
base_kp = ["5000 N/m", "5000 N/m", "1000 N*m/rad"]
base_kd = ["1000 N*s/m", "1000 N*s/m", "500 N*m*s/rad"]
impedance_stiffness = ["120 N/m", "120 N/m", "60 N*m/rad"]
impedance_damping = ["100 N*s/m", "100 N*s/m", "50 N*m*s/rad"]
impedance_mass = ["1.5 kg", "1.5 kg", "0.75 kg*m^2"]

# The five requirements of Section 4.1, checked over the final window of `stable_time`.
[requirements]
distance = "2 cm"
velocity = "0.5 cm/s"
angular_velocity = "0.05 deg/s"
base_position = "5 cm"
base_attitude = "1 deg"
contact_force = "0.1 N"
stable_time = "10 s"
"""


def _links(n: int) -> list[tuple[float, float, float]]:
    """The links of an N-link arm: the paper's three for N = 3; otherwise its total mass (51.55 kg) and
    reach (3.075 m) shared equally, each link a uniform rod (inertia m L^2 / 12 about its centre)."""
    if n == 3:
        return list(_PAPER_LINKS)
    mass = sum(m for m, _, _ in _PAPER_LINKS) / n
    length = sum(length for _, length, _ in _PAPER_LINKS) / n
    return [(mass, length, mass * length**2 / 12)] * n


def scenario_template(links: int = 3) -> str:
    """The commented scenario ``scenario init`` writes, for an arm of ``links`` links.

    Raises
    ------
    ValueError
        If ``links`` is not 1..MAX_TEMPLATE_LINKS.
    """
    if not 1 <= links <= MAX_TEMPLATE_LINKS:
        raise ValueError(f"--links = {links}: give 1 to {MAX_TEMPLATE_LINKS} links")
    tables = "".join(
        f'[[chaser.links]]\nmass = "{m:.4g} kg"\nlength = "{length:.4g} m"\ninertia = "{j:.4g} kg*m^2"\n\n'
        for m, length, j in _links(links)
    )
    what = "the paper's three-link arm" if links == 3 else f"a {links}-link arm of the paper's mass and reach"
    return _HEADER.format(what=what) + _BODY.format(links=tables)
