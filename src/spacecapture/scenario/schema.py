"""The scenario schema: every number of a run, validated and frozen, with the paper's values as defaults."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import partial
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import core_schema

from ..errors import ScenarioError
from ..units import SI_UNITS, to_si

__all__ = [
    "Actuators", "Base", "Chaser", "Contact", "Control", "EndEffector", "Initial", "InitialTarget", "Link",
    "ModelError", "NOISE_DIMENSIONS", "Noise", "Part", "Plate", "Requirements", "Scenario", "Sensing",
    "Simulation", "Target", "Validation", "data_digest", "default_arm_angles",
]  # fmt: skip


@dataclass(frozen=True)
class Dim:
    """Marks a float field with its physical dimension (a key of ``SI_UNITS``) and converts a value given
    with a unit to SI before the field's own validation (its bounds)."""

    dimension: str

    @property
    def unit(self) -> str:
        return SI_UNITS[self.dimension]

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> Any:
        return core_schema.no_info_before_validator_function(partial(_bounded_si, dimension=self.dimension),
                                                             handler(source))  # fmt: skip


#: The largest magnitude a scenario value may have, by dimension (SI): physical ranges, wide (a spacecraft
#: of a million tonnes and 10 km on a side, 10 km/s, 10^4 rad/s), within which every product the model,
#: the laws and the feasibility form stays finite (a spin of 1e200 rad/s overflows the angular momentum's
#: square). Stated once here, checked on load for every field of the dimension, said in the refusal.
LARGEST: dict[str, float] = {
    "mass": 1e9, "length": 1e4, "inertia": 1e17, "angle": 1e3, "time": 1e9, "speed": 1e4,
    "angular_speed": 1e4, "angular_acceleration": 1e6, "force": 1e12, "torque": 1e12, "stiffness": 1e12,
    "damping": 1e12, "angular_stiffness": 1e12, "angular_damping": 1e12, "dimensionless": 1e15,
    "per_second": 1e6, "per_second_squared": 1e12,
}  # fmt: skip

#: The smallest positive mass [kg] and inertia [kg*m^2] of a body, and the shortest time [s]: MuJoCo
#: refuses bodies below its mjMINVAL (1e-15), and the derived quantities (a time constant's inverse, a
#: body's inverse mass) must stay finite.
LEAST_MASS, LEAST_INERTIA, LEAST_TIME = 1e-6, 1e-9, 1e-9


def _bounded_si(value: Any, dimension: str) -> float:
    """:func:`~spacecapture.units.to_si`, then within :data:`LARGEST` of its dimension."""
    number = to_si(value, dimension)
    largest = LARGEST[dimension]
    if abs(number) > largest:
        unit = f" {SI_UNITS[dimension]}" if SI_UNITS[dimension] else ""
        raise ValueError(f"{number:g}{unit} is beyond the largest magnitude accepted, {largest:g}{unit} (a "
                         "physical range in which the arithmetic stays finite)")  # fmt: skip
    return number


# Physical quantities, each declared once: floats in SI, converted from unit strings on load and bounded.
Mass = Annotated[float, Field(ge=LEAST_MASS, allow_inf_nan=False), Dim("mass")]
Length = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("length")]
Inertia = Annotated[float, Field(ge=LEAST_INERTIA, allow_inf_nan=False), Dim("inertia")]
Position = Annotated[float, Field(allow_inf_nan=False), Dim("length")]
Angle = Annotated[float, Field(allow_inf_nan=False), Dim("angle")]
Time = Annotated[float, Field(ge=LEAST_TIME, allow_inf_nan=False), Dim("time")]
NonNegTime = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("time")]
Speed = Annotated[float, Field(allow_inf_nan=False), Dim("speed")]
NonNegSpeed = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("speed")]
AngularSpeed = Annotated[float, Field(allow_inf_nan=False), Dim("angular_speed")]
Torque = Annotated[float, Field(allow_inf_nan=False), Dim("torque")]
NonNegStiffness = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("stiffness")]
NonNegDamping = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("damping")]
NonNegAngStiffness = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("angular_stiffness")]
NonNegAngDamping = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("angular_damping")]
Gap = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("length")]
Stiffness = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("stiffness")]
NonNegNumber = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("dimensionless")]
GrowthFactor = Annotated[float, Field(gt=1, allow_inf_nan=False), Dim("dimensionless")]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False), Dim("dimensionless")]
RelativeError = Annotated[float, Field(gt=-1, lt=1, allow_inf_nan=False), Dim("dimensionless")]
PosSpeed = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("speed")]
PosAngularSpeed = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("angular_speed")]
PosAngularAcceleration = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("angular_acceleration")]
PosAngle = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("angle")]
PosForce = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("force")]
PosTorque = Annotated[float, Field(gt=0, allow_inf_nan=False), Dim("torque")]
Gain = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("per_second")]
Gain2 = Annotated[float, Field(ge=0, allow_inf_nan=False), Dim("per_second_squared")]
GainVec = tuple[Gain, Gain, Gain]
Gain2Vec = tuple[Gain2, Gain2, Gain2]


DEG = math.pi / 180.0

#: The paper's constant joint torques of Section 4.2, N*m.
PAPER_VALIDATION_TORQUES = (-0.3, 2.3, 1.2)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class Base(_Section):
    """The chaser base (Table 1)."""

    mass: Mass = Field(364.07, description="base mass")
    inertia: Inertia = Field(6.29, description="planar moment of inertia about the base centre of mass")
    mount: Length = Field(
        0.45,
        description="b0: distance from the base centre of mass to joint 1, along the base x axis "
        "(assumption: half the 0.9 m base length)",
    )


class Link(_Section):
    """One revolute link: joint at its proximal end, centre of mass at half its length."""

    mass: Mass = Field(description="link mass")
    length: Length = Field(description="joint-to-joint length")
    inertia: Inertia = Field(description="planar moment of inertia about the link centre of mass")


class Part(_Section):
    """A rigid part of the end-effector."""

    mass: Mass = Field(description="mass")
    length: Length = Field(description="length along the tool axis")
    inertia: Inertia = Field(description="planar moment of inertia about its centre of mass")


class Plate(Part):
    """The contact plane, hanging on the torsional spring."""

    width: Length = Field(
        0.46,
        description="in-plane width of the contact face (assumption: the uniform plate whose planar "
        "inertia is 6.89e-2 kg*m^2 at 3.75 kg)",
    )


class AxialSpring(_Section):
    stiffness: NonNegStiffness = Field(500.0, description="s_as, axial spring stiffness")
    damping: NonNegDamping = Field(5.0, description="s_ad, axial spring damping")


class TorsionalSpring(_Section):
    stiffness: NonNegAngStiffness = Field(
        0.5 / DEG, description="s_ts, torsional spring stiffness (paper: 0.5 N*m/deg)"
    )
    damping: NonNegAngDamping = Field(
        0.05 / DEG, description="s_td, torsional spring damping (paper: 0.05 N*m*s/deg)"
    )


class EndEffector(_Section):
    housing: Part = Field(
        Part(mass=0.88, length=0.3, inertia=5.42e-3), description="prismatic part 1, fixed to the last link"
    )
    slider: Part = Field(
        Part(mass=0.71, length=0.3, inertia=3.74e-3), description="prismatic part 2, slides on part 1"
    )
    plate: Plate = Field(Plate(mass=3.75, length=0.05, inertia=6.89e-2), description="contact plane")
    axial_spring: AxialSpring = Field(AxialSpring(), description="spring-damper of the prismatic joint")
    torsional_spring: TorsionalSpring = Field(TorsionalSpring(), description="spring-damper of the plate")


#: The longest chain the symbolic model is derived for (the first derivation of a 16-link chain takes
#: minutes, roughly N^3): longer chains need ``control.model = "engine"`` (or "auto").
MAX_SYMBOLIC_LINKS = 16
#: The longest chain control.model = "auto" gives the symbolic model: its first derivation takes seconds
#: (4 s at 4 and 5 links here, 15 s at 10, 51 s at 14); the paper's chain and every chain of the examples
#: and committed campaigns (1 to 4 links). Beyond, the engine's model: the same numbers to rounding, no wait.
AUTO_SYMBOLIC_LINKS = 4
#: The longest chain a scenario may have (the engine's model, MuJoCo's, has no derivation to wait for).
MAX_LINKS = 64

PAPER_LINKS = (
    Link(mass=17.10, length=1.0, inertia=1.52),
    Link(mass=17.10, length=1.0, inertia=1.52),
    Link(mass=17.35, length=1.075, inertia=1.59),
)


class Actuators(_Section):
    """What the chaser's actuators can give; a limit left out (or ``"unlimited"``) is unlimited (as in the
    paper). The plant applies at most these; the log keeps what the controller wanted beside what was
    applied."""

    @field_validator("base_force", "base_torque", "joint_torque", mode="before")
    @classmethod
    def _unlimited(cls, value: Any) -> Any:
        return None if isinstance(value, str) and value.strip().lower() == "unlimited" else value

    base_force: PosForce | None = Field(
        None, description="bound on the magnitude of the in-plane base force (thrusters); unlimited if unset"
    )
    base_torque: PosTorque | None = Field(
        None, description="bound on the base torque (reaction wheels, thrusters); unlimited if unset"
    )
    joint_torque: PosTorque | tuple[PosTorque, ...] | None = Field(
        None, description="bound on each joint torque: one value, or one per joint; unlimited if unset"
    )

    def joint_limits(self, n_links: int) -> tuple[float, ...] | None:
        """The joint torque bound per joint, or None if unlimited."""
        if self.joint_torque is None:
            return None
        if isinstance(self.joint_torque, tuple):
            return self.joint_torque
        return (self.joint_torque,) * n_links

    @property
    def limited(self) -> bool:
        return any(v is not None for v in (self.base_force, self.base_torque, self.joint_torque))


class Chaser(_Section):
    base: Base = Field(Base(), description="the free-floating base")
    links: tuple[Link, ...] = Field(
        PAPER_LINKS,
        min_length=1,
        max_length=MAX_LINKS,
        description=f"revolute links, base outward (1 to {MAX_LINKS}; beyond {AUTO_SYMBOLIC_LINKS} the "
        "controllers' model is the engine's unless control.model says 'symbolic' (up to "
        f"{MAX_SYMBOLIC_LINKS}): the symbolic derivation of a new chain grows steeply with its length, "
        "about 15 s at 10 links and 50 s at 14, once per chain)",
    )
    end_effector: EndEffector = Field(EndEffector(), description="the passive spring-damper end-effector")
    actuators: Actuators = Field(
        Actuators(), description="actuator limits (default: unlimited, as in the paper)"
    )

    @property
    def n_links(self) -> int:
        return len(self.links)


class Target(_Section):
    mass: Mass = Field(115.0, description="target mass")
    inertia: Inertia = Field(6.11, description="planar moment of inertia about the target centre of mass")
    size: tuple[Length, Length] = Field(
        (0.55, 0.58),
        description="[a, b]: extent along the approach axis and across it "
        "(assumption: the uniform box whose planar inertia is 6.11 kg*m^2 at 115 kg)",
    )


class InitialTarget(_Section):
    gap: Gap = Field(0.05, description="distance from the contact face to the target's near face")
    lateral_offset: Position = Field(0.0, description="offset of the target centre across the tool axis")
    speed: NonNegSpeed = Field(0.17, description="approach speed toward the plate")
    spin: AngularSpeed = Field(1.4 * DEG, description="target angular velocity (paper: 1.4 deg/s)")
    approach_angle: Angle = Field(0.0, description="angle of the approach velocity from the tool axis")
    attitude: Angle = Field(0.0, description="attitude of the target's near face relative to the plate")


class Initial(_Section):
    arm_angles: tuple[Angle, ...] | None = Field(
        None,
        description="th1..thN (default for N = 3: 30, -60, 30 deg; for other N a zig-zag that "
        "leaves the plate facing +x)",
    )
    base_pose: tuple[Position, Position, Angle] = Field((0.0, 0.0, 0.0), description="[x0, y0, th0]")
    base_twist: tuple[Speed, Speed, AngularSpeed] = Field((0.0, 0.0, 0.0), description="[vx0, vy0, w0]")
    target: InitialTarget = Field(InitialTarget(), description="the target relative to the contact face")


class Contact(_Section):
    """Contact between the plate and the target, in physical units (converted to MuJoCo's solref)."""

    stiffness: Stiffness = Field(
        1e5, description="normal contact stiffness: 1 mm of penetration at 100 N, 200 times the axial spring"
    )
    damping: NonNegDamping = Field(
        300.0, description="normal contact damping (damping ratio about 0.23 with the plate's effective mass)"
    )
    friction: NonNegNumber = Field(0.3, description="Coulomb friction coefficient")


class Simulation(_Section):
    physics_step: Time = Field(1e-3, description="MuJoCo time step")
    control_period: Time = Field(
        1e-3, description="controller sample period (an integer multiple of the step)"
    )
    log_period: Time = Field(
        1e-3, description="logging period of the result (an integer multiple of the step)"
    )
    duration: Time = Field(40.0, description="simulated time")
    integrator: Literal["Euler", "RK4", "implicit", "implicitfast"] = Field(
        "RK4", description="MuJoCo integrator"
    )
    max_penetration: Length = Field(0.02, description="a contact deeper than this ends the run as diverged")
    max_energy_growth: GrowthFactor = Field(
        10.0,
        description="the run diverges when the mechanical energy exceeds this factor times "
        "its initial value (plus 1 J)",
    )

    def steps_per(self, period: float, name: str) -> int:
        """``period`` as a whole number of physics steps; :class:`ScenarioError` if it is not one."""
        ratio = period / self.physics_step
        k = round(ratio)
        if k < 1 or abs(ratio - k) > 1e-9 * max(1.0, ratio):
            raise ScenarioError(
                f"simulation.{name} = {period!r}: must be an integer multiple (>= 1) of "
                f"simulation.physics_step = {self.physics_step!r}"
            )
        return k

    def steps_in(self, duration: float, name: str = "duration") -> int:
        """The physics steps of a run of ``duration`` [s]: a whole number of them, the run at least one
        control period and one log period long (a shorter one would log one row, or none after t = 0, and
        be evaluated as if it had run); :class:`ScenarioError` otherwise, saying what is allowed."""
        step = self.physics_step
        shortest = max(self.control_period, self.log_period)
        if duration < shortest * (1 - 1e-9):
            which = "log_period" if self.log_period > self.control_period else "control_period"
            raise ScenarioError(f"{name} = {duration!r} s is shorter than simulation.{which} = "
                                f"{shortest!r} s: a run is at least one control period and one log period "
                                f"(>= {shortest!r} s)")  # fmt: skip
        ratio = duration / step
        k = round(ratio)
        if abs(ratio - k) > 1e-9 * max(1.0, ratio):
            low, high = math.floor(ratio) * step, math.ceil(ratio) * step
            raise ScenarioError(f"{name} = {duration!r} s is not a whole number of "
                                f"simulation.physics_step = {step!r} s: give {low:.12g} or "
                                f"{high:.12g}")  # fmt: skip
        return k


class Validation(_Section):
    joint_torques: tuple[Torque, ...] | None = Field(
        None, description="constant joint torques of Section 4.2 (default -0.3, 2.3, 1.2 N*m)"
    )
    duration: Time = Field(5.0, description="simulated time of the model validation")


#: The dimension of each component of each ``Measurement`` field ("N": one per joint, all of one dimension).
NOISE_DIMENSIONS: dict[str, tuple[str, ...]] = {
    "joint_angles": ("angle", "N"),
    "joint_rates": ("angular_speed", "N"),
    "spring_offsets": ("length", "angle"),
    "spring_rates": ("speed", "angular_speed"),
    "base_pose": ("length", "length", "angle"),
    "base_twist": ("speed", "speed", "angular_speed"),
    "target_pose": ("length", "length", "angle"),
    "target_twist": ("speed", "speed", "angular_speed"),
}


def _sigmas(value: Any, field: str, per: str = "",
            dimensions: dict[str, tuple[str, ...]] = NOISE_DIMENSIONS) -> tuple[float, ...]:  # fmt: skip
    """One 1-sigma value for every component of ``field`` or one per component, each in its own unit
    (``dimensions``: the planar table or the spatial one; ``per = "_per_root_time"``: a random walk's
    growth, that unit per square root of a second)."""
    dims = tuple(d if d == "N" else d + per for d in dimensions[field])
    per_joint = dims[-1] == "N"
    items = list(value) if isinstance(value, list | tuple) else [value]
    if not items:
        raise ValueError("give one value for every component or one per component")
    out = []
    for i, item in enumerate(items):
        # one value for all: it must read in every component's unit (a plain number is SI in each)
        wanted = dims[:1] if per_joint else ([dims[i]] if len(items) > 1 and i < len(dims) else dims)
        if not per_joint and len(items) > 1 and len(items) != len(dims):
            raise ValueError(f"{len(items)} values; give one for every component or {len(dims)} (one per "
                             "component)")  # fmt: skip
        converted = {to_si(item, dim) for dim in wanted}
        out.append(converted.pop())
    if any(x < 0 for x in out):
        raise ValueError("a standard deviation is >= 0")
    return tuple(out)


def _noise_field(field: str, what: str) -> Any:
    return Field(
        (0.0,),
        description=f"1-sigma white noise on Measurement.{field} ({what}); one value or "
        "one per component, units accepted",
    )


class Noise(_Section):
    """White Gaussian noise added to what the controller is given, 1 sigma per ``Measurement`` field."""

    joint_angles: tuple[float, ...] = _noise_field("joint_angles", "encoders")
    joint_rates: tuple[float, ...] = _noise_field("joint_rates", "encoder rates")
    spring_offsets: tuple[float, ...] = _noise_field("spring_offsets", "the spring sensors: m, rad")
    spring_rates: tuple[float, ...] = _noise_field("spring_rates", "m/s, rad/s")
    base_pose: tuple[float, ...] = _noise_field("base_pose", "navigation: m, m, rad")
    base_twist: tuple[float, ...] = _noise_field("base_twist", "m/s, m/s, rad/s")
    target_pose: tuple[float, ...] = _noise_field("target_pose", "relative navigation: m, m, rad")
    target_twist: tuple[float, ...] = _noise_field("target_twist", "m/s, m/s, rad/s")

    #: Each field's components and their dimensions (the spatial scenario's table in its subclass).
    _dimensions: ClassVar[dict[str, tuple[str, ...]]] = NOISE_DIMENSIONS

    @field_validator(*NOISE_DIMENSIONS, mode="before")
    @classmethod
    def _convert(cls, value: Any, info: ValidationInfo) -> tuple[float, ...]:
        assert info.field_name is not None
        return _sigmas(value, info.field_name, dimensions=cls._dimensions)

    @property
    def any(self) -> bool:
        return any(any(getattr(self, key)) for key in NOISE_DIMENSIONS)


def _rate(value: Any) -> float:
    """A rate given as a frequency (``"10 Hz"``, a plain number in Hz) or as its period (``"0.1 s"``); 0: a
    new value at every control sample."""
    if value is None:
        return 0.0
    try:
        return to_si(value, "frequency")
    except ValueError as as_frequency:
        try:
            period = to_si(value, "time")
        except ValueError:
            raise as_frequency from None
        if period <= 0:
            raise ValueError(f"a period is > 0, got {value!r}") from None
        return 1.0 / period


#: The error models of a field: its 1-sigma tuples and the unit suffix of each.
_ERROR_MODELS = {"white": "", "markov": "", "bias": "", "random_walk": "_per_root_time"}


class FieldSensing(_Section):
    """How one ``Measurement`` field reaches the controller: its rate and latency, and its errors (each
    1 sigma, one value or one per component, in the field's units). Default: the truth at every sample."""

    rate: float = Field(
        0.0, ge=0, allow_inf_nan=False,
        description="a new value this often ('10 Hz' or '0.1 s'), held between; 0 (the default): at every "
        "control sample; its period a whole number of physics steps, at least the control period",
    )  # fmt: skip
    latency: NonNegTime = Field(
        0.0, description="age of each value when it arrives, on top of sensing.delay (whole physics steps)"
    )
    white: tuple[float, ...] = Field((0.0,), description="1-sigma white noise, drawn anew for each value")
    markov: tuple[float, ...] = Field(
        (0.0,), description="stationary 1-sigma of a first-order Gauss-Markov error (correlation markov_time)"
    )
    markov_time: Time = Field(1.0, description="correlation time of the Gauss-Markov error")
    bias: tuple[float, ...] = Field((0.0,), description="1-sigma of a bias drawn once per run")
    random_walk: tuple[float, ...] = Field(
        (0.0,), description="1-sigma growth of a random walk per square root of a second (e.g. 'deg/h**0.5')"
    )

    _field: ClassVar[str] = ""  # the Measurement field, whose units its values are read in
    _dimensions: ClassVar[dict[str, tuple[str, ...]]] = NOISE_DIMENSIONS  # its components' (planar here)

    @field_validator(*_ERROR_MODELS, mode="before")
    @classmethod
    def _convert(cls, value: Any, info: ValidationInfo) -> tuple[float, ...]:
        assert info.field_name is not None
        return _sigmas(value, cls._field, _ERROR_MODELS[info.field_name], cls._dimensions)

    @field_validator("rate", mode="before")
    @classmethod
    def _frequency(cls, value: Any) -> float:
        return _rate(value)

    @property
    def timed(self) -> bool:
        """Whether the field has a rate or latency of its own."""
        return self.rate > 0 or self.latency > 0

    @property
    def any(self) -> bool:
        return self.timed or any(any(getattr(self, key)) for key in _ERROR_MODELS)


def _field_sensing(model: type[FieldSensing], what: str) -> Any:
    field = model._field
    return Field(model(), description=f"rate, latency and errors of Measurement.{field} ({what})")


# one table per Measurement field, its values read in that field's units
class JointAnglesSensing(FieldSensing):
    _field = "joint_angles"


class JointRatesSensing(FieldSensing):
    _field = "joint_rates"


class SpringOffsetsSensing(FieldSensing):
    _field = "spring_offsets"


class SpringRatesSensing(FieldSensing):
    _field = "spring_rates"


class BasePoseSensing(FieldSensing):
    _field = "base_pose"


class BaseTwistSensing(FieldSensing):
    _field = "base_twist"


class TargetPoseSensing(FieldSensing):
    _field = "target_pose"


class TargetTwistSensing(FieldSensing):
    _field = "target_twist"


class Sensing(_Section):
    """What the controller is given: the state ``delay`` old, with white noise (default: the truth); per
    ``Measurement`` field a table of its own (``[sensing.target_pose]``: rate, latency, white,
    Gauss-Markov, bias and random-walk errors; docs/paper-mapping.md)."""

    delay: NonNegTime = Field(
        0.0, description="age of the measurement at the controller (a multiple of the physics step)"
    )
    seed: int = Field(0, ge=0, description="seed of the noise; the same seed gives the same run bit for bit")
    noise: Noise = Field(Noise(), description="1-sigma white noise per Measurement field (the shorthand of "
                         "[sensing.<field>].white)")  # fmt: skip
    joint_angles: JointAnglesSensing = _field_sensing(JointAnglesSensing, "encoders")
    joint_rates: JointRatesSensing = _field_sensing(JointRatesSensing, "encoder rates")
    spring_offsets: SpringOffsetsSensing = _field_sensing(SpringOffsetsSensing, "the spring sensors: m, rad")
    spring_rates: SpringRatesSensing = _field_sensing(SpringRatesSensing, "m/s, rad/s")
    base_pose: BasePoseSensing = _field_sensing(BasePoseSensing, "navigation: m, m, rad")
    base_twist: BaseTwistSensing = _field_sensing(BaseTwistSensing, "m/s, m/s, rad/s")
    target_pose: TargetPoseSensing = _field_sensing(TargetPoseSensing, "relative navigation: m, m, rad")
    target_twist: TargetTwistSensing = _field_sensing(TargetTwistSensing, "m/s, m/s, rad/s")

    #: Each field's components and their dimensions (the spatial scenario's table in its subclass).
    _dimensions: ClassVar[dict[str, tuple[str, ...]]] = NOISE_DIMENSIONS

    @model_validator(mode="after")
    def _one_white(self) -> Sensing:
        for key in NOISE_DIMENSIONS:
            if any(getattr(self.noise, key)) and any(getattr(self, key).white):
                raise ValueError(f"sensing.noise.{key} and sensing.{key}.white both given: they are the same "
                                 "white noise; give one")  # fmt: skip
        return self

    def white(self, field: str) -> tuple[float, ...]:
        """The white noise of ``field``: ``[sensing.<field>].white`` or its shorthand ``[sensing.noise]``."""
        own = getattr(self, field).white
        return own if any(own) else getattr(self.noise, field)

    @property
    def active(self) -> bool:
        return self.delay > 0 or self.noise.any or any(getattr(self, key).any for key in NOISE_DIMENSIONS)


def _timing_problems(sim: Simulation, key: str, field: FieldSensing) -> list[str]:
    """A field's period a whole number of physics steps and at least the control period; its latency
    whole physics steps."""
    problems: list[str] = []
    if field.rate > 0:
        period = 1.0 / field.rate
        try:
            steps = sim.steps_per(period, "control_period")
            least = sim.steps_per(sim.control_period, "control_period")
        except ScenarioError:  # the period's; a bad control period is said once, by its own check
            steps, least = 0, 0 if period % sim.physics_step else 1
        if steps < least or (steps == 0 and least == 0):
            problems.append(
                f"sensing.{key}.rate = {field.rate!r} Hz: its period {period!r} s must be a whole number "
                f"of simulation.physics_step = {sim.physics_step!r} s and at least "
                f"simulation.control_period = {sim.control_period!r} s"
            )
    if field.latency > 0:
        try:
            sim.steps_per(field.latency, "latency")
        except ScenarioError:
            problems.append(f"sensing.{key}.latency = {field.latency!r}: must be a whole number of "
                            f"simulation.physics_step = {sim.physics_step!r}")  # fmt: skip
    return problems


def sensing_problems(sensing: Sensing, sim: Simulation, n: int) -> list[str]:
    """The lengths of each field's tuples (one value, or one per component of the sensing's own table of
    dimensions: planar or spatial; ``n`` joints), each field's rate and latency in whole physics steps and
    the delay's: one line each (the planar and the spatial scenario's one home)."""
    problems = []
    for key, dims in sensing._dimensions.items():
        size = n if dims[-1] == "N" else len(dims)
        field = getattr(sensing, key)
        given = {f"noise.{key}": getattr(sensing.noise, key)}
        given.update({f"{key}.{model}": getattr(field, model) for model in _ERROR_MODELS})
        for where, values in given.items():
            if len(values) not in (1, size):
                problems.append(f"sensing.{where} = {list(values)!r}: {len(values)} values; give one, or "
                                f"{size} (one per component)")  # fmt: skip
        problems += _timing_problems(sim, key, field)
    if sensing.delay > 0:
        try:
            sim.steps_per(sensing.delay, "delay")
        except ScenarioError:
            problems.append(f"sensing.delay = {sensing.delay!r}: must be a whole number of "
                            f"simulation.physics_step = {sim.physics_step!r}")  # fmt: skip
    return problems


class ModelError(_Section):
    """Relative errors of the chaser's mass properties as the controllers' model believes them (the plant
    keeps the true values): one value for every body, or one per body (base, links, housing, slider,
    plate)."""

    mass: RelativeError | tuple[RelativeError, ...] = Field(0.0, description="relative mass error")
    inertia: RelativeError | tuple[RelativeError, ...] = Field(0.0, description="relative inertia error")

    def per_body(self, key: str, n_bodies: int) -> tuple[float, ...]:
        value = getattr(self, key)
        return tuple(value) if isinstance(value, tuple) else (value,) * n_bodies

    @property
    def any(self) -> bool:
        return any(self.per_body("mass", 1)) or any(self.per_body("inertia", 1))


class Control(_Section):
    """Gains and coefficients of Section 4.3 (paper values as defaults) and the choices the paper leaves
    open (docs/paper-mapping.md)."""

    base_kp: Gain2Vec | None = Field(
        None,
        description="Kp of the base PD, Eq. 9 (x, y, th0), as acceleration gains (1/s^2, plain numbers) or "
        "force gains ('5000 N/m', '1000 N*m/rad', converted through D0 = diag(M0, M0, J0)); default the "
        "paper's 5000 N/m, 5000 N/m, 1000 N*m/rad",
    )
    base_kd: GainVec | None = Field(
        None,
        description="Kd of the base PD, Eq. 9, as acceleration gains (1/s) or force gains ('1000 N*s/m', "
        "'500 N*m*s/rad'); default the paper's 1000 N*s/m, 1000 N*s/m, 500 N*m*s/rad",
    )
    impedance_stiffness: tuple[NonNegStiffness, NonNegStiffness, NonNegAngStiffness] = Field(
        (120.0, 120.0, 60.0), description="Kc = 120 diag(1, 1, 0.5), Eq. 15 (x, y: N/m; phi: N*m/rad)"
    )
    impedance_damping: tuple[NonNegDamping, NonNegDamping, NonNegAngDamping] = Field(
        (100.0, 100.0, 50.0), description="Bc = 100 diag(1, 1, 0.5), Eq. 15"
    )
    impedance_mass: tuple[Mass, Mass, Inertia] = Field(
        (1.5, 1.5, 0.75), description="Mc = 1.5 diag(1, 1, 0.5), Eq. 15 (kg, kg, kg*m^2)"
    )
    xi: Fraction = Field(0.8, description="weight of Eq. 23")
    lam: Gap = Field(0.1, description="lambda of Eq. 25")
    eps: PosSpeed = Field(0.01, description="relative speed threshold of Eq. 25")
    joint_kp: Gain2 = Field(
        100.0,
        description="stiffness of the joint tracking loop (acceleration gain; 10 rad/s, critically damped)",
    )
    joint_kd: Gain = Field(20.0, description="damping of the joint tracking loop (acceleration gain)")
    ik_gain: Gain = Field(20.0, description="pose-error gain of the closed-loop inverse kinematics")
    command_time_constant: Time = Field(
        0.05, description="time constant with which the joint rate command follows the inverse kinematics"
    )
    joint_angle_limits: tuple[tuple[Angle, Angle], ...] | None = Field(
        None,
        description="[min, max] per joint (default Eq. 26: -90..270 deg for joint 1, -180..180 deg others)",
    )
    joint_rate_limit: PosAngularSpeed = Field(60 * DEG, description="|thd| limit of Eq. 26 (60 deg/s)")
    joint_acceleration_limit: PosAngularAcceleration = Field(
        80 * DEG, description="|thdd| limit of Eq. 26 (80 deg/s^2)"
    )
    allocation_weights: tuple[NonNegNumber, NonNegNumber, NonNegNumber] = Field(
        (100.0, 100.0, 100.0),
        description="allocated: weights of the base's x, y and attitude accelerations against the joints' "
        "(1) in the allocation (base stillness above joint tracking)",
    )
    allocation_effort: NonNegNumber = Field(
        0.0, description="allocated: weight of the squared command |u|^2 in the allocation (0: none)"
    )
    # unset (None): derived by allocated's design rules (spacecapture.control.design), off for the others
    relative_twist_filter: NonNegTime | None = Field(
        None,
        description="time constant of a first-order low-pass filter on the target's measured relative "
        "twist before the reference of Eq. 23-25 uses it (an estimator for noisy navigation; 0: none; "
        "unset: allocated's design rule, none for the others)",
    )
    joint_filter: NonNegTime | None = Field(
        None,
        description="time constant of a first-order low-pass filter on the measured joint angles and rates "
        "before the impedance capture uses them (an estimator for noisy encoders; 0: none; unset: "
        "allocated's design rule, none for the others)",
    )
    held_base_kinematics: bool | None = Field(
        None,
        description="impedance capture: the arm's kinematics and model at the base pose the PD holds instead "
        "of the measured one, so that the base's navigation noise reaches only the base PD (false: measured; "
        "unset: allocated's design rule, false for the others)",
    )
    contact_twist: bool | None = Field(
        None,
        description="impedance capture: in contact (the spring-sensed force above contact_threshold), the "
        "target's relative twist the capture profile's force law follows taken as the plate's, from the "
        "joints and springs, not the navigation's (unset: allocated's design rule, false for the others)",
    )
    momentum_budget: Fraction | None = Field(
        None,
        description="impedance capture: the share of the wheels' torque the capture profile plans to use "
        "removing the target's angular momentum (spacecapture.control.profile; 0: no profile, the paper's "
        "reference throughout; unset: allocated's design rule, 0 for the others)",
    )
    profile_engage: NonNegTime = Field(
        0.5, description="the capture profile engages when the wheels need longer than this to remove it"
    )
    profile_end: Time = Field(1.0, description="the capture profile's least time-to-go of its force law")
    profile_handback: NonNegTime = Field(
        0.5, description="time after the profile's end when the paper's reference takes over again"
    )
    contact_threshold: PosForce = Field(
        5.0,
        description="spring-sensed force that marks the first contact, for the capture profile (its default "
        "in allocated: design rule F, half the first impact's force on the axial spring, at most this 5 N)",
    )
    contact_floor: PosForce | None = Field(
        None,
        description="impedance capture: the spring-sensed force above which the plate still touches the "
        "target once the capture profile holds it: the profile hands back after profile_end below it, and "
        "contact_twist follows the plate above it (unset: allocated's design rule L, a tenth of "
        "contact_threshold for the others)",
    )
    model_error: ModelError = Field(
        ModelError(), description="errors of the controllers' model of the chaser (default: none)"
    )
    model: Literal["auto", "symbolic", "engine"] = Field(
        "auto",
        description="the controllers' model of the chaser (H, C, the Jacobians, J_g, the momentum): "
        "'symbolic', the SymPy derivation of the paper's Lagrangian (Section 2); 'engine', MuJoCo's own "
        "functions (mj_fullM, mj_rne, mj_jacSite) on a chaser-only model compiled from the scene's spec "
        "with model_error applied, the same numbers to rounding; 'auto', the symbolic model up to "
        f"{AUTO_SYMBOLIC_LINKS} links (the paper's chain and the examples': a derivation of seconds) and "
        f"the engine's beyond (a first derivation there takes from seconds to minutes; 'symbolic' is "
        f"allowed up to {MAX_SYMBOLIC_LINKS})",
    )
    design_rules: bool = Field(
        True,
        description="allocated: the settings left at their defaults derived from the spacecraft by the "
        "design rules of spacecapture.control.design (false: the defaults as they are)",
    )

    @model_validator(mode="after")
    def _allocation_determined(self) -> Control:
        # a zero weight without an effort term leaves that base acceleration free in the allocation's
        # objective: its problem has no unique solution and every sample would be the fallback's
        if self.allocation_effort == 0 and min(self.allocation_weights) == 0:
            weights = list(self.allocation_weights)
            raise ValueError(f"allocation_weights = {weights} with allocation_effort = 0: a weight of 0 "
                             "leaves that base acceleration undetermined; give every weight > 0, or an "
                             "allocation_effort > 0")  # fmt: skip
        return self


class Requirements(_Section):
    """The five compliance requirements of Section 4.1."""

    distance: Length = Field(0.02, description="(a) plate-target distance, 'of the order of centimeters'")
    velocity: PosSpeed = Field(0.005, description="(b) target velocity relative to the base")
    angular_velocity: PosAngularSpeed = Field(
        0.05 * DEG, description="(b) target angular velocity relative to the base (0.05 deg/s)"
    )
    base_position: Length = Field(0.05, description="(c) base translational displacement")
    base_attitude: PosAngle = Field(1.0 * DEG, description="(c) base angular displacement")
    contact_force: PosForce = Field(0.1, description="(d) contact force")
    stable_time: Time = Field(10.0, description="(e) the stable state must last at least this long")


def default_arm_angles(n: int) -> tuple[float, ...]:
    """Initial joint angles for an N-link arm: the paper's 30, -60, 30 deg for N = 3, otherwise a zig-zag
    30, -60, 60, ..., closed so that the angles sum to zero (plate facing +x)."""
    if n == 1:
        return (0.0,)
    first = [30.0] + [(-60.0 if i % 2 == 0 else 60.0) for i in range(n - 2)]
    return tuple(a * DEG for a in [*first, -sum(first)])


def default_joint_limits(n: int) -> tuple[tuple[float, float], ...]:
    """Eq. 26: -90..270 deg for joint 1, -180..180 deg for the others."""
    return ((-90 * DEG, 270 * DEG),) + ((-180 * DEG, 180 * DEG),) * (n - 1)


def default_validation_torques(n: int) -> tuple[float, ...]:
    """The paper's -0.3, 2.3, 1.2 N*m of Section 4.2, repeated for longer chains."""
    return tuple(PAPER_VALIDATION_TORQUES[i % 3] for i in range(n))


#: Base gains given as force gains, per component (x, y, th0), and the SI unit each divides by D0 into.
_FORCE_GAINS = {
    "base_kp": (("stiffness", "stiffness", "angular_stiffness"), "per_second_squared"),
    "base_kd": (("damping", "damping", "angular_damping"), "per_second"),
}


def _base_inertia(chaser: Any) -> tuple[float, float]:
    """(M0 [kg], J0 [kg*m^2]) of the chaser base given as a model, raw data or not at all."""
    if isinstance(chaser, Chaser):
        return chaser.base.mass, chaser.base.inertia
    base = chaser.get("base", {}) if isinstance(chaser, dict) else {}
    if isinstance(base, Base):
        return base.mass, base.inertia
    default = Base()
    try:
        mass = to_si(base.get("mass", default.mass), "mass")
        inertia = to_si(base.get("inertia", default.inertia), "inertia")
    except (ValueError, AttributeError):
        return default.mass, default.inertia  # the base's own validation reports the bad value
    if not (LEAST_MASS <= mass <= LARGEST["mass"] and LEAST_INERTIA <= inertia <= LARGEST["inertia"]):
        return default.mass, default.inertia  # likewise (the gains are not refused for it too)
    return mass, inertia


def _base_gains_as_accelerations(control: dict, chaser: Any) -> dict:
    """``control`` with base gains given as force gains ("5000 N/m", "1000 N*m/rad", "1000 N*s/m",
    "500 N*m*s/rad") converted to the acceleration gains of Eq. 9 through D0 = diag(M0, M0, J0); plain
    numbers and acceleration-gain strings ("5000 1/s^2") are left to the field's own conversion."""
    mass, inertia = _base_inertia(chaser)
    out = dict(control)
    for key, (dimensions, accel_dim) in _FORCE_GAINS.items():
        values = out.get(key)
        if not isinstance(values, list | tuple):
            continue
        converted = list(values)
        for i, (value, dimension) in enumerate(zip(values, dimensions, strict=False)):
            if not isinstance(value, str):
                continue
            try:
                to_si(value, accel_dim)
                continue  # an acceleration gain: the field converts it
            except ValueError:
                pass
            try:
                converted[i] = to_si(value, dimension) / (mass if i < 2 else inertia)
            except ValueError:
                raise ValueError(
                    f"control.{key}[{i}] = {value!r}: give an acceleration gain ({SI_UNITS[accel_dim]}, "
                    f"a plain number) or a force gain in {SI_UNITS[dimension]}"
                ) from None
        out[key] = converted
    return out


#: The paper's base gains (Section 4.3), read as force gains (docs/paper-mapping.md says why), in SI:
#: Kp [N/m, N/m, N*m/rad], Kd [N*s/m, N*s/m, N*m*s/rad]. Numbers, not unit strings: every scenario
#: resolves them, and parsing a unit costs the unit registry's import (a second of a command's start).
PAPER_BASE_KP = (5000.0, 5000.0, 1000.0)
PAPER_BASE_KD = (1000.0, 1000.0, 500.0)


def _resolve_base_gains(control: Any, chaser: Any) -> Any:
    """``control`` (a model, raw data or None) with the base gains as acceleration gains: unset ones are
    the paper's force gains, and force gains are converted through the base's own D0."""
    if isinstance(control, BaseModel):
        if control.base_kp is not None and control.base_kd is not None:  # type: ignore[attr-defined]
            return control
        control = control.model_dump(exclude_none=True)
    data = dict(control) if isinstance(control, dict) else {}
    mass, inertia = _base_inertia(chaser)
    for key, paper in (("base_kp", PAPER_BASE_KP), ("base_kd", PAPER_BASE_KD)):
        if data.get(key) is None:  # the paper's force gains through the base's own D0
            data[key] = [value / (mass if i < 2 else inertia) for i, value in enumerate(paper)]
    return _base_gains_as_accelerations(data, chaser)


def _count_links(chaser: Any) -> int | None:
    """The number of links of a chaser given as a model, as raw data or not at all; None if malformed."""
    if chaser is None:
        return len(PAPER_LINKS)
    if isinstance(chaser, Chaser):
        return chaser.n_links
    if isinstance(chaser, dict):
        links = chaser.get("links", PAPER_LINKS)
        return len(links) if isinstance(links, list | tuple) and links else None
    return None


def _with_default(section: Any, key: str, value: Any) -> Any:
    """``section`` (a model, raw data or None) with ``key`` set to ``value`` where it is unset; a model is
    copied, never changed in place."""
    if section is None:
        return {key: value}
    if isinstance(section, BaseModel):
        return section if getattr(section, key) is not None else section.model_copy(update={key: value})
    if isinstance(section, dict) and section.get(key) is None:
        return {**section, key: value}
    return section


class Scenario(_Section):
    """Everything a run needs. Construct with :func:`load_scenario`; instances are frozen."""

    chaser: Chaser = Field(Chaser(), description="the chaser spacecraft")
    target: Target = Field(Target(), description="the target spacecraft")
    initial: Initial = Field(Initial(), description="initial conditions")
    contact: Contact = Field(Contact(), description="plate-target contact")
    simulation: Simulation = Field(Simulation(), description="time steps and duration")
    control: Control = Field(Control(), description="the controllers of Section 3 and 4.3")
    requirements: Requirements = Field(Requirements(), description="the requirements of Section 4.1")
    validation: Validation = Field(Validation(), description="the model validation of Section 4.2")
    sensing: Sensing = Field(Sensing(), description="what the controller is given: delay and noise")

    @model_validator(mode="before")
    @classmethod
    def _derived_defaults(cls, data: Any) -> Any:
        """Fill the defaults that depend on the number of links into the *input*, before any frozen section
        exists: the shared default sections are never changed, so scenarios never change each other."""
        if not isinstance(data, dict):
            return data
        data = dict(data)
        data["control"] = _resolve_base_gains(data.get("control"), data.get("chaser"))
        n = _count_links(data.get("chaser"))
        if n is None:
            return data  # the chaser is malformed: its own validation says why
        for section, key, default in (
            ("initial", "arm_angles", default_arm_angles),
            ("control", "joint_angle_limits", default_joint_limits),
            ("validation", "joint_torques", default_validation_torques),
        ):
            data[section] = _with_default(data.get(section), key, default(n))
        return data

    @model_validator(mode="after")
    def _check_lengths(self) -> Scenario:
        """Every size that depends on the number of links, and the periods in whole physics steps: all the
        problems at once, one line each (a user mends them in one edit, not one per attempt)."""
        problems = self._length_problems(self.chaser.n_links) + self._realism_problems(self.chaser.n_links)
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def _length_problems(self, n: int) -> list[str]:
        """The per-link tuples' lengths, the model a chain this long can have and the control and log
        periods."""
        problems = []
        if n > MAX_SYMBOLIC_LINKS and self.control.model == "symbolic":
            problems.append(f"control.model = 'symbolic' for {n} links: the symbolic model is derived "
                            f"for at most {MAX_SYMBOLIC_LINKS}; use 'engine' or 'auto' (MuJoCo's "
                            "model)")  # fmt: skip
        joint_torque = self.chaser.actuators.joint_torque
        if isinstance(joint_torque, tuple) and len(joint_torque) != n:
            problems.append(f"chaser.actuators.joint_torque: {len(joint_torque)} bounds given for {n} links; "
                            "give one value for all joints or one per joint")  # fmt: skip
        angles = self.initial.arm_angles
        if angles is not None and len(angles) != n:
            problems.append(
                f"initial.arm_angles: {len(angles)} angles given for {n} links; give exactly one per link"
            )
        for name in ("control_period", "log_period"):
            try:
                self.simulation.steps_per(getattr(self.simulation, name), name)
            except ScenarioError as exc:
                problems.append(str(exc))
        try:
            self.simulation.steps_in(self.simulation.duration, "simulation.duration")
        except ScenarioError as exc:
            problems.append(str(exc))
        limits = self.control.joint_angle_limits
        if limits is not None and (len(limits) != n or any(lo >= hi for lo, hi in limits)):
            problems.append(
                f"control.joint_angle_limits: give one [min, max] pair with min < max per link ({n} links)"
            )
        elif limits is not None and angles is not None and len(angles) == n:
            for i, (a, (lo, hi)) in enumerate(zip(angles, limits, strict=True)):
                if not lo <= a <= hi:
                    bounds = f"[{math.degrees(lo):.6g}, {math.degrees(hi):.6g}]"
                    problems.append(f"initial.arm_angles[{i}] = {math.degrees(a):.6g} deg: beyond control."
                                    f"joint_angle_limits[{i}] = {bounds} deg (Eq. 26); start the arm within "
                                    "its limits")  # fmt: skip
        torques = self.validation.joint_torques
        if torques is not None and len(torques) != n:
            problems.append(
                f"validation.joint_torques: {len(torques)} torques given for {n} links; give one per link"
            )
        return problems

    def _realism_problems(self, n: int) -> list[str]:
        """The sensing's lengths and timing (:func:`sensing_problems`) and the model-error tuples'."""
        problems = sensing_problems(self.sensing, self.simulation, n)
        bodies = 1 + n + 3
        for key in ("mass", "inertia"):
            value = getattr(self.control.model_error, key)
            if isinstance(value, tuple) and len(value) != bodies:
                problems.append(f"control.model_error.{key}: {len(value)} values; give one for every body, "
                                f"or {bodies} (base, {n} links, housing, slider, plate)")  # fmt: skip
        return problems

    def believed(self) -> Scenario:
        """The scenario as the controllers' model believes it: the chaser's masses and inertias times
        (1 + control.model_error), the error itself then zero. The scenario itself when there is none."""
        error = self.control.model_error
        if not error.any:
            return self
        n = self.chaser.n_links
        mass, inertia = error.per_body("mass", n + 4), error.per_body("inertia", n + 4)

        def scaled(body: Any, i: int) -> Any:
            return body.model_copy(update={"mass": body.mass * (1 + mass[i]),
                                           "inertia": body.inertia * (1 + inertia[i])})  # fmt: skip

        ch, ee = self.chaser, self.chaser.end_effector
        parts = {k: scaled(getattr(ee, k), n + 1 + i) for i, k in enumerate(("housing", "slider", "plate"))}
        links = tuple(scaled(link, 1 + i) for i, link in enumerate(ch.links))
        update = {"base": scaled(ch.base, 0), "links": links, "end_effector": ee.model_copy(update=parts)}
        chaser = ch.model_copy(update=update)
        control = self.control.model_copy(update={"model_error": ModelError()})
        return self.model_copy(update={"chaser": chaser, "control": control})

    def digest(self) -> str:
        """A short hash of the resolved scenario, for provenance (:func:`data_digest` of its data)."""
        return data_digest(self.model_dump(mode="json"))


def data_digest(data: Any) -> str:
    """The short hash :meth:`Scenario.digest` gives, of scenario data as ``model_dump(mode="json")``
    writes it."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]
