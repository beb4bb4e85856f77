"""Spatial scenarios (issue 30, item 1): ``chaser.dimension = "spatial"``, a chaser whose base has six degrees
of freedom, hinge links about any axis and the paper's compliant end-effector, and a target tumbling about any
axis; validated (:func:`~spacecapture.scenario.files.spatial_scenario_from_dict`) and frozen like the
planar :class:`~spacecapture.scenario.schema.Scenario`, which stays as it is (a planar file loads exactly as
before: ``chaser.dimension = "planar"`` is its default and is taken out before the planar schema sees it).

Conventions (docs/spatial.md):

- the base's centre of mass is its body origin; joint 1 sits ``mount`` along the base's x axis;
- each link's joint is at its proximal end, its ``axis`` in its parent's frame at that point; at zero joint
  angles every link's frame is its parent's, moved along x; the link extends along its own x to the next
  joint, its centre of mass at ``length / 2`` on x, ``inertia`` the principal moments about it (axes the
  link's own);
- or ``chaser.arm``, a user's arm (an MJCF or URDF file, :mod:`.arm`) in place of the links: its world frame
  at the mount point in the base's axes, its hinges from its root to the body ``chaser.arm_tool`` the
  chain's joints in order, the end-effector added at that body's origin, its x axis the tool axis and its
  z the torsional hinge's;
- the end-effector: the housing welded to the last link, the slider on the axial spring (a slide along the
  tool axis, x), the plate on two hinges at the slider's tip: about the plate's z axis first (the paper's
  torsional spring, the plane's normal in the planar case) then about its y axis (``tilt_spring``, its twin
  out of the plane); both let the face tilt to lie flush on the target's, which is what the paper's spring
  does; there is no twist about the tool axis (it does not bring the face flush, and the paper gives no
  stiffness for it);
- the target is a free body: ``inertia`` its principal moments, ``size`` its box's extents along them,
  ``attitude`` its turn from parallel to the plate (about the plate's z, then y, then x: ``[yaw, pitch,
  roll]``; the first is the planar ``attitude``), ``spin`` its angular velocity in its own principal axes,
  moving at ``speed`` toward the plate along the tool axis turned by ``approach_angle`` about the plate's z
  axis (in the base's plane when the plate's z is the base's) and by ``approach_elevation`` out of it.

What is built on it today: the scene (:mod:`spacecapture.plant.spatial_scene`) and its model checks, the
spatial capture law's Python reference (:mod:`spacecapture.control.spatial`) for ``run``, ``compare``
and ``campaign`` (a spatial base scenario, its keys varied and drawn) and the bound in 3-D
(:mod:`spacecapture.feasibility`); what is not, :data:`NOT_BUILT`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BeforeValidator, Field, PrivateAttr, field_validator, model_validator

from ..errors import ScenarioError
from ..units import SI_UNITS
from .arm import ArmDescription, arm_path, read_arm
from .schema import (
    DEG,
    MAX_LINKS,
    Angle,
    AngularSpeed,
    AxialSpring,
    BasePoseSensing,
    BaseTwistSensing,
    Contact,
    Control,
    Gap,
    Inertia,
    JointAnglesSensing,
    JointRatesSensing,
    Length,
    Mass,
    Noise,
    NonNegSpeed,
    PosAngularAcceleration,
    PosAngularSpeed,
    PosForce,
    Position,
    PosTorque,
    Requirements,
    Sensing,
    Simulation,
    Speed,
    SpringOffsetsSensing,
    SpringRatesSensing,
    TargetPoseSensing,
    TargetTwistSensing,
    TorsionalSpring,
    Validation,
    _bounded_si,
    _field_sensing,
    _noise_field,
    _Section,
    default_arm_angles,
    default_joint_limits,
    default_validation_torques,
    sensing_problems,
)

__all__ = [
    "NOT_BUILT", "SpatialActuators", "SpatialBase", "SpatialChaser", "SpatialControl", "SpatialEndEffector",
    "SPATIAL_NOISE_DIMENSIONS", "SpatialInitial", "SpatialInitialTarget", "SpatialLink", "SpatialNoise",
    "SpatialPart", "SpatialPlate", "SpatialScenario", "SpatialSensing", "SpatialTarget", "dimension_of",
    "planar_refusals",
]  # fmt: skip

#: What a spatial scenario cannot do yet, said by every command that would need it.
NOT_BUILT = (
    "not built for spatial scenarios yet (issue 30): 'spacecapture run', 'compare' and 'campaign' run the "
    "spatial capture law (strategies none, combined, independent, fixed_base, allocated; compiled where a "
    "compiler is found and the run is not sensed; with [chaser.actuators] and [sensing]; run and compare "
    "with their figures and report.html), 'tune' tunes a spatial scenario's keys (Eq. 26's joint limits, "
    "the end-effector's springs, ...; the law's gains are not keys yet), "
    "'animate' renders a saved spatial run, 'mjcf' and 'scenario show' take spatial scenarios (their chain "
    "[[chaser.links]] or a user's MJCF or URDF arm, chaser.arm; the bound in 3-D, feasibility, in "
    "'scenario show --json' and campaign rows), 'validate' checks the spatial law's model against the "
    "spatial scene, 'converge' runs its ladder through the spatial loop, 'view' replays a saved spatial "
    "run or opens a spatial scenario in MuJoCo's viewer"
)

_BOTH = (
    "chaser.arm and [[chaser.links]] both given: the chain is one or the other (leave the links out "
    "for a user's arm)"
)
_PLANAR = 'the chaser is planar (chaser.dimension = "planar", the default)'
_SPATIAL = 'the chaser is spatial (chaser.dimension = "spatial")'


def _three(what: str) -> Any:
    """A before-validator: the planar form (one number, or the planar pair) refused in one line saying the
    three values wanted."""

    def check(value: Any) -> Any:
        if not isinstance(value, list | tuple):
            raise ValueError(f"one value, the planar form; {_SPATIAL} and takes {what}")
        if len(value) != 3:
            raise ValueError(f"{len(value)} values; {_SPATIAL} and takes {what}")
        return value

    return BeforeValidator(check)


def _unit_axis(value: tuple[float, float, float]) -> tuple[float, float, float]:
    norm = math.sqrt(sum(v * v for v in value))
    if not norm > 1e-12:
        raise ValueError("a joint axis has a direction: give a non-zero [x, y, z]")
    return (value[0] / norm, value[1] / norm, value[2] / norm)


def _triangle(moments: tuple[float, float, float]) -> tuple[float, float, float]:
    """A rigid body's principal moments satisfy the triangle inequality (MuJoCo refuses them otherwise)."""
    a, b, c = moments
    if a + b < c or b + c < a or a + c < b:
        raise ValueError("principal moments of a rigid body satisfy Ixx + Iyy >= Izz, Iyy + Izz >= Ixx and "
                         "Izz + Ixx >= Iyy")  # fmt: skip
    return moments


Finite = Annotated[float, Field(allow_inf_nan=False)]
Moments = Annotated[
    tuple[Inertia, Inertia, Inertia],
    _three("the principal moments [Ixx, Iyy, Izz]"),
    AfterValidator(_triangle),
]
Axis = Annotated[tuple[Finite, Finite, Finite], AfterValidator(_unit_axis)]


class SpatialBase(_Section):
    """The chaser base (Table 1), six degrees of freedom."""

    mass: Mass = Field(364.07, description="base mass")
    inertia: Moments = Field((16.58, 15.57, 6.29), description="principal moments about the centre of mass")
    mount: Length = Field(
        0.45, description="b0: from the base centre of mass to joint 1, along the base x axis"
    )


class SpatialLink(_Section):
    """One hinge link: joint at its proximal end about ``axis``, extending along its own x."""

    mass: Mass = Field(description="link mass")
    length: Length = Field(description="joint-to-joint length, along the link's x")
    inertia: Moments = Field(
        description="principal moments about the link's centre of mass (length / 2 on x)"
    )
    axis: Axis = Field((0.0, 0.0, 1.0), description="the joint's axis in its parent's frame (normalized)")


class SpatialPart(_Section):
    """A rigid part of the end-effector, along the tool axis (x)."""

    mass: Mass = Field(description="mass")
    length: Length = Field(description="length along the tool axis")
    inertia: Moments = Field(description="principal moments about its centre of mass (length / 2 on x)")


class SpatialPlate(SpatialPart):
    """The contact plane, on the two hinges of the plate's compliance."""

    width: Length = Field(0.46, description="extent of the contact face along the plate's y axis")
    height: Length = Field(0.46, description="extent of the contact face along the plate's z axis")


#: Table 1's full inertias, diag(Ixx, Iyy, Izz) in kg*m^2 (the planar ones are the third entries).
PAPER_SPATIAL_LINKS = (
    SpatialLink(mass=17.10, length=1.0, inertia=(4.33e-2, 1.52, 1.52)),
    SpatialLink(mass=17.10, length=1.0, inertia=(4.33e-2, 1.52, 1.52)),
    SpatialLink(mass=17.35, length=1.075, inertia=(4.47e-2, 1.59, 1.59)),
)


class SpatialEndEffector(_Section):
    housing: SpatialPart = Field(
        SpatialPart(mass=0.88, length=0.3, inertia=(1.58e-3, 5.42e-3, 5.42e-3)),
        description="prismatic part 1, welded to the last link",
    )
    slider: SpatialPart = Field(
        SpatialPart(mass=0.71, length=0.3, inertia=(5.83e-4, 3.74e-3, 3.74e-3)),
        description="prismatic part 2, on the axial spring",
    )
    plate: SpatialPlate = Field(
        SpatialPlate(mass=3.75, length=0.05, inertia=(6.89e-2, 0.1062, 6.89e-2)), description="contact plane"
    )
    axial_spring: AxialSpring = Field(AxialSpring(), description="spring-damper along the tool axis")
    torsional_spring: TorsionalSpring = Field(
        TorsionalSpring(), description="spring-damper of the plate about its z axis (the paper's)"
    )
    tilt_spring: TorsionalSpring = Field(
        TorsionalSpring(),
        description="spring-damper of the plate about its y axis (default: the paper's values)",
    )


def _positive_bounds(dimension: str, per_axis: bool) -> Any:
    """A before-validator of an actuator bound: ``"unlimited"`` as None; one value, or three per axis of the
    base (``per_axis``) or a list (one per joint); each entry in SI and positive. A wrong length or an entry
    not positive is one line naming it (the union of one value and a tuple would say two)."""

    def check(value: Any) -> Any:
        if value is None or isinstance(value, str) and value.strip().lower() == "unlimited":
            return None
        if per_axis and isinstance(value, list | tuple) and len(value) != 3:
            raise ValueError(f"{len(value)} values; give one bound for every axis of the base's own frame "
                             "or three, [x, y, z]")  # fmt: skip
        entries = value if isinstance(value, list | tuple) else [value]
        numbers = [_bounded_si(entry, dimension) for entry in entries]
        if any(not number > 0 for number in numbers):
            unit = SI_UNITS[dimension]
            raise ValueError(f"a bound of {min(numbers):g} {unit}; each bound is positive (leave the key out "
                             'or give "unlimited" for none)')  # fmt: skip
        return tuple(numbers) if isinstance(value, list | tuple) else numbers[0]

    return BeforeValidator(check)


AxisForces = Annotated[PosForce | tuple[PosForce, PosForce, PosForce] | None,
                       _positive_bounds("force", per_axis=True)]  # fmt: skip
AxisTorques = Annotated[PosTorque | tuple[PosTorque, PosTorque, PosTorque] | None,
                        _positive_bounds("torque", per_axis=True)]  # fmt: skip
JointTorques = Annotated[PosTorque | tuple[PosTorque, ...] | None, _positive_bounds("torque", per_axis=False)]


class SpatialActuators(_Section):
    """What the spatial chaser's actuators can give, in the base's own axes, where its thrusters and wheels
    are fixed; a limit left out (or ``"unlimited"``) is unlimited (as in the paper). The plant applies at
    most these (the planar :class:`~spacecapture.scenario.schema.Actuators` in 3-D: a box per axis, not a
    circle, since each axis has thrusters of its own); the log keeps what the controller wanted beside what
    was applied."""

    base_force: AxisForces = Field(
        None, description="bound on the base force along each of the base's axes (thrusters): one value for "
        "every axis or [x, y, z]; unlimited if unset")  # fmt: skip
    base_torque: AxisTorques = Field(
        None, description="bound on the base torque about each of the base's axes (reaction wheels): one "
        "value for every axis or [x, y, z]; unlimited if unset")  # fmt: skip
    joint_torque: JointTorques = Field(
        None, description="bound on each joint torque: one value, or one per joint; unlimited if unset"
    )

    @staticmethod
    def _three(value: float | tuple[float, ...] | None) -> tuple[float, float, float] | None:
        if value is None or isinstance(value, tuple):
            return value  # type: ignore[return-value]
        return (value,) * 3

    @property
    def force_limits(self) -> tuple[float, float, float] | None:
        """The base force's bound per base axis [N], or None if unlimited."""
        return self._three(self.base_force)

    @property
    def torque_limits(self) -> tuple[float, float, float] | None:
        """The base torque's bound per base axis [N*m], or None if unlimited."""
        return self._three(self.base_torque)

    def joint_limits(self, n_links: int) -> tuple[float, ...] | None:
        """The joint torque bound per joint [N*m], or None if unlimited."""
        if self.joint_torque is None or isinstance(self.joint_torque, tuple):
            return self.joint_torque
        return (self.joint_torque,) * n_links

    @property
    def limited(self) -> bool:
        return any(v is not None for v in (self.base_force, self.base_torque, self.joint_torque))


class SpatialChaser(_Section):
    dimension: Literal["spatial"] = Field("spatial", description='"spatial" (the planar default: "planar")')
    base: SpatialBase = Field(SpatialBase(), description="the free-floating base, six degrees of freedom")
    arm: Annotated[str, AfterValidator(arm_path)] | None = Field(
        None, description="a user's arm instead of [[chaser.links]]: an MJCF or URDF file (relative to the "
        "scenario file), its world frame at the mount point, its hinges the chain's joints")  # fmt: skip
    arm_tool: str | None = Field(
        None, description="with arm: the body at whose frame the end-effector is added (its x axis the tool "
        "axis, its z the torsional hinge's)")  # fmt: skip
    links: tuple[SpatialLink, ...] = Field(
        PAPER_SPATIAL_LINKS, description=f"hinge links, base outward (1 to {MAX_LINKS}; none with arm)"
    )
    end_effector: SpatialEndEffector = Field(SpatialEndEffector(), description="the compliant end-effector")
    actuators: SpatialActuators = Field(
        SpatialActuators(), description="actuator limits, the base's in its own axes (default: unlimited)"
    )
    _arm: ArmDescription | None = PrivateAttr(None)

    @model_validator(mode="before")
    @classmethod
    def _arm_or_links(cls, data: Any) -> Any:
        """With ``arm``, no links (the arm's hinges are the chain)."""
        if isinstance(data, dict) and data.get("arm") is not None:
            if data.get("links"):
                raise ValueError(_BOTH)
            return {**data, "links": ()}
        return data

    @model_validator(mode="after")
    def _count(self) -> SpatialChaser:
        # checked here, not by min_length/max_length: pydantic adds a second line ("at least 1 item after
        # validation, not 0") to every error of a link's own
        if self.arm is not None:
            self._arm = read_arm(self.arm, self.arm_tool)
        elif self.arm_tool is not None:
            raise ValueError(f"chaser.arm_tool = {self.arm_tool!r} without chaser.arm: the tool body is one "
                             "of an arm file's (give chaser.arm, or leave arm_tool out)")  # fmt: skip
        elif not 1 <= len(self.links) <= MAX_LINKS:
            raise ValueError(f"chaser.links: {len(self.links)} links; give 1 to {MAX_LINKS}")
        return self

    @property
    def arm_description(self) -> ArmDescription | None:
        """The arm file as read on load (:mod:`.arm`), or None for ``[[chaser.links]]``."""
        return self._arm

    @property
    def n_links(self) -> int:
        """The chain's joints: the links', or the arm file's hinges from its root to the tool body."""
        return len(self.links) if self._arm is None else len(self._arm.joints)


class SpatialTarget(_Section):
    mass: Mass = Field(115.0, description="target mass")
    inertia: Moments = Field(
        (11.54, 11.12, 6.11), description="principal moments about the centre of mass (Section 4)"
    )
    size: Annotated[tuple[Length, Length, Length], _three("a box's extents [a, b, c]")] = Field(
        (0.55, 0.58, 0.93),
        description="[a, b, c]: box extents along its principal axes, a along the approach (assumption: the "
        "uniform box of the paper's inertias at 115 kg, 0.545 x 0.584 x 0.929 m)",
    )


Angles3 = Annotated[tuple[Angle, Angle, Angle], _three("three angles [yaw, pitch, roll]")]


class SpatialInitialTarget(_Section):
    gap: Gap = Field(0.05, description="distance from the contact face to the target's near face")
    lateral_offset: Position = Field(0.0, description="offset of the target centre along the plate's y")
    vertical_offset: Position = Field(0.0, description="offset of the target centre along the plate's z")
    speed: NonNegSpeed = Field(0.17, description="approach speed toward the plate")
    spin: Annotated[tuple[AngularSpeed, AngularSpeed, AngularSpeed], _three("[wx, wy, wz]")] = Field(
        (0.0, 0.0, 1.4 * DEG),
        description="angular velocity in the target's principal axes (paper: 1.4 deg/s)",
    )
    approach_angle: Angle = Field(
        0.0, description="approach direction from the tool axis, about the plate's z"
    )
    approach_elevation: Angle = Field(0.0, description="approach direction out of the plate's x-y plane")
    attitude: Angles3 = Field(
        (0.0, 0.0, 0.0), description="[yaw, pitch, roll] of the target from parallel to the plate (z, y, x)"
    )


class SpatialInitial(_Section):
    arm_angles: tuple[Angle, ...] | None = Field(None, description="th1..thN (default as in the planar case)")
    base_pose: tuple[Position, Position, Position, Angle, Angle, Angle] = Field(
        (0.0,) * 6,
        description="[x, y, z, yaw, pitch, roll]: the base's centre of mass and attitude (z, y, x)",
    )
    base_twist: tuple[Speed, Speed, Speed, AngularSpeed, AngularSpeed, AngularSpeed] = Field(
        (0.0,) * 6, description="[vx, vy, vz] in world axes, [wx, wy, wz] in the base's own axes"
    )
    target: SpatialInitialTarget = Field(
        SpatialInitialTarget(), description="the target relative to the plate"
    )

    @field_validator("base_pose", "base_twist", mode="before")
    @classmethod
    def _six(cls, value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) == 3:
            raise ValueError(f"three values, the planar form; {_SPATIAL} and takes six")
        return value


_POSE, _TWIST = ("length",) * 3 + ("angle",) * 3, ("speed",) * 3 + ("angular_speed",) * 3
#: The dimension of each component of each spatial ``Measurement`` field ("N": one per joint), the planar
#: :data:`~.schema.NOISE_DIMENSIONS` in 3-D: the poses' position then the attitude's small rotation vector
#: (the error turns the quaternion: :mod:`spacecapture.spatial_sensing`), the twists' linear then angular
#: velocity, the springs' ``[dxs, ths, ths_y]``.
SPATIAL_NOISE_DIMENSIONS: dict[str, tuple[str, ...]] = {
    "joint_angles": ("angle", "N"),
    "joint_rates": ("angular_speed", "N"),
    "spring_offsets": ("length", "angle", "angle"),
    "spring_rates": ("speed", "angular_speed", "angular_speed"),
    "base_pose": _POSE,
    "base_twist": _TWIST,
    "target_pose": _POSE,
    "target_twist": _TWIST,
}


class SpatialNoise(Noise):
    """``[sensing.noise]`` of a spatial scenario: the planar shorthand on the spatial fields."""

    _dimensions = SPATIAL_NOISE_DIMENSIONS
    spring_offsets: tuple[float, ...] = _noise_field("spring_offsets", "m, rad, rad")
    spring_rates: tuple[float, ...] = _noise_field("spring_rates", "m/s, rad/s, rad/s")
    base_pose: tuple[float, ...] = _noise_field("base_pose", "m (3), rad (3)")
    base_twist: tuple[float, ...] = _noise_field("base_twist", "m/s (3), rad/s (3)")
    target_pose: tuple[float, ...] = _noise_field("target_pose", "m (3), rad (3)")
    target_twist: tuple[float, ...] = _noise_field("target_twist", "m/s (3), rad/s (3)")


# each planar field's table, its values read in the spatial field's units
class SpatialJointAnglesSensing(JointAnglesSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialJointRatesSensing(JointRatesSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialSpringOffsetsSensing(SpringOffsetsSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialSpringRatesSensing(SpringRatesSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialBasePoseSensing(BasePoseSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialBaseTwistSensing(BaseTwistSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialTargetPoseSensing(TargetPoseSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialTargetTwistSensing(TargetTwistSensing):
    _dimensions = SPATIAL_NOISE_DIMENSIONS


class SpatialSensing(Sensing):
    """``[sensing]`` of a spatial scenario: the planar tables and keys (``delay``, ``seed``, ``noise``,
    ``[sensing.<field>]`` with rate, latency, white, markov, markov_time, bias, random_walk) on the spatial
    fields (:data:`SPATIAL_NOISE_DIMENSIONS`); the target's pose and twist relative to the base's.
    Applied by :mod:`spacecapture.spatial_sensing`."""

    _dimensions = SPATIAL_NOISE_DIMENSIONS
    noise: SpatialNoise = Field(SpatialNoise(), description="1-sigma white noise per Measurement field (the "
                                "shorthand of [sensing.<field>].white)")  # fmt: skip
    joint_angles: SpatialJointAnglesSensing = _field_sensing(SpatialJointAnglesSensing, "encoders")
    joint_rates: SpatialJointRatesSensing = _field_sensing(SpatialJointRatesSensing, "encoder rates")
    spring_offsets: SpatialSpringOffsetsSensing = _field_sensing(SpatialSpringOffsetsSensing, "m, rad, rad")
    spring_rates: SpatialSpringRatesSensing = _field_sensing(SpatialSpringRatesSensing, "m/s, rad/s, rad/s")
    base_pose: SpatialBasePoseSensing = _field_sensing(SpatialBasePoseSensing, "m (3), rad (3)")
    base_twist: SpatialBaseTwistSensing = _field_sensing(SpatialBaseTwistSensing, "m/s (3), rad/s (3)")
    target_pose: SpatialTargetPoseSensing = _field_sensing(SpatialTargetPoseSensing, "m (3), rad (3)")
    target_twist: SpatialTargetTwistSensing = _field_sensing(SpatialTargetTwistSensing, "m/s (3), rad/s (3)")


def _paper(name: str) -> Any:
    """The planar ``[control]``'s default of ``name`` (the paper's value: its one home)."""
    return Control.model_fields[name].default


class SpatialControl(_Section):
    """What a spatial scenario may set of the spatial law (:mod:`spacecapture.control.spatial`): the joint
    limits of Eq. 26. Its other settings are the paper's, the planar ``[control]`` defaults."""

    joint_angle_limits: tuple[tuple[Angle, Angle], ...] | None = Field(
        None,
        description="[min, max] per joint (default Eq. 26: -90..270 deg for joint 1, -180..180 deg others)",
    )
    joint_rate_limit: PosAngularSpeed = Field(
        _paper("joint_rate_limit"), description="|thd| limit of Eq. 26, every joint (60 deg/s)"
    )
    joint_acceleration_limit: PosAngularAcceleration = Field(
        _paper("joint_acceleration_limit"), description="|thdd| limit of Eq. 26, every joint (80 deg/s^2)"
    )


class SpatialScenario(_Section):
    """A spatial capture scenario (module docstring); from data: ``files.spatial_scenario_from_dict``."""

    chaser: SpatialChaser = Field(SpatialChaser(), description="the chaser spacecraft")
    target: SpatialTarget = Field(SpatialTarget(), description="the target spacecraft")
    initial: SpatialInitial = Field(SpatialInitial(), description="initial conditions")
    contact: Contact = Field(Contact(), description="plate-target contact")
    simulation: Simulation = Field(Simulation(), description="time steps and duration")
    requirements: Requirements = Field(Requirements(), description="the requirements of Section 4.1")
    control: SpatialControl = Field(SpatialControl(), description="the spatial law's joint limits (Eq. 26)")
    sensing: SpatialSensing = Field(
        SpatialSensing(), description="what the spatial law is given: delay, rates, latencies and errors"
    )
    validation: Validation = Field(Validation(), description="the model validation of Section 4.2 in 3-D "
                                   "(spacecapture.spatial_validation)")  # fmt: skip

    @model_validator(mode="before")
    @classmethod
    def _derived_defaults(cls, data: Any) -> Any:
        """The arm angles', the joint limits' and the validation torques' defaults (as the planar ones: the
        paper's -0.3, 2.3, 1.2 N*m repeated per joint) filled into the input."""
        if not isinstance(data, dict):
            return data
        chaser, initial = data.get("chaser", {}), data.get("initial", {})
        links = chaser.get("links", PAPER_SPATIAL_LINKS) if isinstance(chaser, dict) else None
        ranges = _arm_ranges(chaser)
        n = len(ranges) if ranges is not None else len(links) if isinstance(links, list | tuple) else 0
        if n and isinstance(initial, dict):
            if initial.get("arm_angles") is None:
                data = {**data, "initial": {**initial, "arm_angles": default_arm_angles(n)}}
        control = data.get("control", {})
        if n and isinstance(control, dict):
            if control.get("joint_angle_limits") is None:
                limits = default_joint_limits(n)
                if ranges is not None:  # the file's own ranges where it limits a joint
                    limits = tuple(r or d for r, d in zip(ranges, limits, strict=True))
                data = {**data, "control": {**control, "joint_angle_limits": limits}}
        validation = data.get("validation", {})
        if n and isinstance(validation, dict) and validation.get("joint_torques") is None:
            data = {**data, "validation": {**validation, "joint_torques": default_validation_torques(n)}}
        return data

    @model_validator(mode="after")
    def _arm_angles(self) -> SpatialScenario:
        n, angles = self.chaser.n_links, self.arm_angles
        if len(angles) != n:
            raise ValueError(
                f"initial.arm_angles: {len(angles)} angles given for {n} links; give one per link"
            )
        torques = self.chaser.actuators.joint_torque
        if isinstance(torques, tuple) and len(torques) != n:
            raise ValueError(f"chaser.actuators.joint_torque: {len(torques)} bounds given for {n} links; "
                             "give one value for all joints or one per joint")  # fmt: skip
        torques = self.validation.joint_torques
        if torques is not None and len(torques) != n:
            raise ValueError(f"validation.joint_torques: {len(torques)} torques given for {n} links; give "
                             "one per link")  # fmt: skip
        limits = self.control.joint_angle_limits or ()
        if len(limits) != n or any(lo >= hi for lo, hi in limits):
            raise ValueError(f"control.joint_angle_limits: give one [min, max] pair with min < max per link "
                             f"({n} links)")  # fmt: skip
        problems = sensing_problems(self.sensing, self.simulation, n)
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def joint_limits(self) -> tuple[tuple[float, float], ...]:
        """``control.joint_angle_limits``, filled on construction (Eq. 26 by default)."""
        limits = self.control.joint_angle_limits
        assert limits is not None  # filled on construction
        return limits

    @property
    def arm_angles(self) -> tuple[float, ...]:
        angles = self.initial.arm_angles
        assert angles is not None  # filled on construction
        return angles


def _arm_ranges(chaser: Any) -> tuple[tuple[float, float] | None, ...] | None:
    """The ranges of an arm file's chain (:func:`.arm.read_arm`; None without ``chaser.arm``); an arm given
    with links, or a file that cannot be used, a ``ValueError`` in one line."""
    if not isinstance(chaser, dict) or chaser.get("arm") is None:
        return None
    if chaser.get("links"):
        raise ValueError(_BOTH)
    return read_arm(chaser["arm"], chaser.get("arm_tool")).ranges


def dimension_of(data: Any, source: str = "scenario") -> str:
    """``chaser.dimension`` of raw scenario data: "planar" (the default) or "spatial"; anything else a
    :class:`ScenarioError` naming the value and what is allowed."""
    chaser = data.get("chaser") if isinstance(data, dict) else None
    value = chaser.get("dimension", "planar") if isinstance(chaser, dict) else "planar"
    if value not in ("planar", "spatial"):
        raise ScenarioError(f'{source}: chaser.dimension = {value!r}: give "planar" (the default, the '
                            'paper\'s) or "spatial"')  # fmt: skip
    return value


def _get(data: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        if isinstance(part, int):
            if not isinstance(data, list) or part >= len(data):
                return None
            data = data[part]
        elif isinstance(data, dict):
            data = data.get(part)
        else:
            return None
    return data


def _dotted(path: tuple[Any, ...]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


def _spatial_values(data: dict) -> list[tuple[tuple[Any, ...], str]]:
    """Each (key, the planar form) where ``data`` may hold a spatial value."""
    links = _get(data, ("chaser", "links"))
    n = len(links) if isinstance(links, list) else 0
    parts = [("chaser", "end_effector", p) for p in ("housing", "slider", "plate")]
    moments = [("chaser", "base"), *(("chaser", "links", i) for i in range(n)), *parts, ("target",)]
    out: list[tuple[tuple[Any, ...], str]] = [(p + ("inertia",), "one moment about z") for p in moments]
    out += [(("chaser", "links", i, "axis"), "no axis (every joint is about z)") for i in range(n)]
    out += [(("chaser", "arm"), "[[chaser.links]] (a user's arm file is spatial)"),
            (("chaser", "arm_tool"), "[[chaser.links]] (a user's arm file is spatial)"),
            (("chaser", "end_effector", "tilt_spring"), "the torsional spring alone"),
            (("chaser", "end_effector", "plate", "height"), "the plate's width alone"),
            (("initial", "target", "approach_elevation"), "the approach angle alone"),
            (("initial", "target", "vertical_offset"), "the lateral offset alone")]  # fmt: skip
    out += [(("initial", "target", k), "one value") for k in ("spin", "attitude")]
    return out


#: The keys whose spatial form is longer than the planar one: (key, planar length, spatial length).
_SIZED = ((("target", "size"), 2, 3), (("initial", "base_pose"), 3, 6), (("initial", "base_twist"), 3, 6))


def planar_refusals(data: Any, source: str = "scenario") -> list[str]:
    """One line for each spatial value in the raw data of a planar scenario: the key, the value and what the
    planar schema takes, or ``chaser.dimension = "spatial"``."""
    if not isinstance(data, dict):
        return []
    lines = []
    for path, planar in _spatial_values(data):
        value = _get(data, path)
        listed = isinstance(value, list)
        if value is None or (path[-1] in ("inertia", "spin", "attitude") and not listed):
            continue
        lines.append(f"{source}: {_dotted(path)} = {value!r}: a spatial value, and {_PLANAR}: it takes "
                     f'{planar}; set chaser.dimension = "spatial" for a spatial scenario')  # fmt: skip
    for path, count, spatial in _SIZED:
        value = _get(data, path)
        if isinstance(value, list) and len(value) == spatial:
            lines.append(f"{source}: {_dotted(path)} = {value!r}: a spatial value, and {_PLANAR}: it takes "
                         f'{count} values; set chaser.dimension = "spatial" for a spatial '
                         "scenario")  # fmt: skip
    return lines
