"""The scenario: every number of a run, validated and frozen, with the paper's values as defaults.

A scenario file is TOML. Plain numbers are SI; a string with a unit (``"1.4 deg/s"``) is converted on load.
A file overrides only what it names; a ``[[chaser.links]]`` list replaces the whole list.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
import typing
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

from .errors import ScenarioError
from .units import SI_UNITS, to_si

__all__ = ["Scenario", "load_scenario", "scenario_to_toml", "format_validation_error"]


@dataclass(frozen=True)
class Dim:
    """Marks a float field with its physical dimension (a key of ``SI_UNITS``)."""

    dimension: str

    @property
    def unit(self) -> str:
        return SI_UNITS[self.dimension]


def _quantity(dimension: str, **bounds: float) -> Any:
    return Annotated[
        float,
        BeforeValidator(partial(to_si, dimension=dimension)),
        Field(allow_inf_nan=False, **bounds),
        Dim(dimension),
    ]


Mass = _quantity("mass", gt=0)
Length = _quantity("length", gt=0)
Inertia = _quantity("inertia", gt=0)
Position = _quantity("length")
Angle = _quantity("angle")
Time = _quantity("time", gt=0)
Speed = _quantity("speed")
NonNegSpeed = _quantity("speed", ge=0)
AngularSpeed = _quantity("angular_speed")
Torque = _quantity("torque")
NonNegStiffness = _quantity("stiffness", ge=0)
NonNegDamping = _quantity("damping", ge=0)
NonNegAngStiffness = _quantity("angular_stiffness", ge=0)
NonNegAngDamping = _quantity("angular_damping", ge=0)
Gap = _quantity("length", ge=0)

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


PAPER_LINKS = (
    Link(mass=17.10, length=1.0, inertia=1.52),
    Link(mass=17.10, length=1.0, inertia=1.52),
    Link(mass=17.35, length=1.075, inertia=1.59),
)


class Chaser(_Section):
    base: Base = Field(Base(), description="the free-floating base")
    links: tuple[Link, ...] = Field(PAPER_LINKS, min_length=1, description="revolute links, base outward")
    end_effector: EndEffector = Field(EndEffector(), description="the passive spring-damper end-effector")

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

    stiffness: _quantity("stiffness", gt=0) = Field(
        1e5, description="normal contact stiffness: 1 mm of penetration at 100 N, 200 times the axial spring"
    )
    damping: NonNegDamping = Field(
        300.0, description="normal contact damping (damping ratio about 0.23 with the plate's effective mass)"
    )
    friction: _quantity("dimensionless", ge=0) = Field(0.3, description="Coulomb friction coefficient")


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
    max_energy_growth: _quantity("dimensionless", gt=1) = Field(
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


class Validation(_Section):
    joint_torques: tuple[Torque, ...] | None = Field(
        None, description="constant joint torques of Section 4.2 (default -0.3, 2.3, 1.2 N*m)"
    )
    duration: Time = Field(5.0, description="simulated time of the model validation")


Gain = _quantity("per_second", ge=0)
Gain2 = _quantity("per_second_squared", ge=0)


def _vec3(dimension: str, **bounds: float) -> Any:
    item = _quantity(dimension, **bounds)
    return tuple[item, item, item]


class Control(_Section):
    """Gains and coefficients of Section 4.3 (paper values as defaults) and the choices the paper leaves
    open (docs/paper-mapping.md)."""

    base_kp: _vec3("per_second_squared", ge=0) = Field(
        (5000.0, 5000.0, 1000.0), description="Kp of the base PD, Eq. 9 (x, y, th0); F_b = D0 (Kp e + Kd de)"
    )
    base_kd: _vec3("per_second", ge=0) = Field(
        (1000.0, 1000.0, 500.0), description="Kd of the base PD, Eq. 9"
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
    xi: _quantity("dimensionless", ge=0, le=1) = Field(0.8, description="weight of Eq. 23")
    lam: _quantity("length", ge=0) = Field(0.1, description="lambda of Eq. 25")
    eps: _quantity("speed", gt=0) = Field(0.01, description="relative speed threshold of Eq. 25")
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
    joint_rate_limit: _quantity("angular_speed", gt=0) = Field(
        60 * DEG, description="|thd| limit of Eq. 26 (60 deg/s)"
    )
    joint_acceleration_limit: _quantity("angular_acceleration", gt=0) = Field(
        80 * DEG, description="|thdd| limit of Eq. 26 (80 deg/s^2)"
    )


class Requirements(_Section):
    """The five compliance requirements of Section 4.1."""

    distance: Length = Field(0.02, description="(a) plate-target distance, 'of the order of centimeters'")
    velocity: _quantity("speed", gt=0) = Field(0.005, description="(b) target velocity relative to the base")
    angular_velocity: _quantity("angular_speed", gt=0) = Field(
        0.05 * DEG, description="(b) target angular velocity relative to the base (0.05 deg/s)"
    )
    base_position: Length = Field(0.05, description="(c) base translational displacement")
    base_attitude: _quantity("angle", gt=0) = Field(1.0 * DEG, description="(c) base angular displacement")
    contact_force: _quantity("force", gt=0) = Field(0.1, description="(d) contact force")
    stable_time: Time = Field(10.0, description="(e) the stable state must last at least this long")


def default_arm_angles(n: int) -> tuple[float, ...]:
    """Initial joint angles for an N-link arm: the paper's 30, -60, 30 deg for N = 3, otherwise a zig-zag
    30, -60, 60, ..., closed so that the angles sum to zero (plate facing +x)."""
    if n == 1:
        return (0.0,)
    first = [30.0] + [(-60.0 if i % 2 == 0 else 60.0) for i in range(n - 2)]
    return tuple(a * DEG for a in [*first, -sum(first)])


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

    @model_validator(mode="after")
    def _resolve(self) -> Scenario:
        n = self.chaser.n_links
        angles = self.initial.arm_angles
        if angles is None:
            object.__setattr__(self.initial, "arm_angles", default_arm_angles(n))
        elif len(angles) != n:
            raise ValueError(
                f"initial.arm_angles: {len(angles)} angles given for {n} links; give exactly one per link"
            )
        for name in ("control_period", "log_period"):
            try:
                self.simulation.steps_per(getattr(self.simulation, name), name)
            except ScenarioError as exc:
                raise ValueError(str(exc)) from None
        limits = self.control.joint_angle_limits
        if limits is None:
            default = ((-90 * DEG, 270 * DEG),) + ((-180 * DEG, 180 * DEG),) * (n - 1)
            object.__setattr__(self.control, "joint_angle_limits", default)
        elif len(limits) != n or any(lo >= hi for lo, hi in limits):
            raise ValueError(
                f"control.joint_angle_limits: give one [min, max] pair with min < max per link ({n} links)"
            )
        torques = self.validation.joint_torques
        if torques is None:
            paper = PAPER_VALIDATION_TORQUES
            object.__setattr__(self.validation, "joint_torques", tuple(paper[i % 3] for i in range(n)))
        elif len(torques) != n:
            raise ValueError(
                f"validation.joint_torques: {len(torques)} torques given for {n} links; give one per link"
            )
        return self

    def digest(self) -> str:
        """A short hash of the resolved scenario, for provenance."""
        text = json.dumps(self.model_dump(mode="json"), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# Keys whose default depends on other keys: left unset when a file is merged over the defaults.
_DERIVED_DEFAULTS = (
    ("initial", "arm_angles"),
    ("validation", "joint_torques"),
    ("control", "joint_angle_limits"),
)


def _format_loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """The keys allowed at ``loc`` (a pydantic error location) of ``model``."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        field = current.model_fields.get(part) if isinstance(current, type) else None
        if field is None:
            return None
        annotation = field.annotation
        args = getattr(annotation, "__args__", ())
        candidates = [annotation, *args]
        nxt = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
        if nxt is None:
            return None
        current = nxt
    return sorted(current.model_fields) if isinstance(current, type) else None


def format_validation_error(exc: ValidationError, source: str = "scenario") -> str:
    """One line per problem: field, value, what is allowed."""
    lines = []
    for err in exc.errors():
        loc = tuple(err.get("loc", ()))
        where = _format_loc(loc)
        value = err.get("input")
        kind = err.get("type", "")
        msg = err.get("msg", "")
        if kind == "extra_forbidden":
            allowed = _allowed_keys(Scenario, loc[:-1])
            hint = f"; allowed keys here: {', '.join(allowed)}" if allowed else ""
            lines.append(f"{source}: unknown key '{where}'{hint}")
            continue
        msg = msg.removeprefix("Value error, ")
        if where:
            lines.append(f"{source}: {where} = {value!r}: {msg}")
        else:
            lines.append(f"{source}: {msg}")
    return "\n".join(lines)


def _merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def default_dict() -> dict[str, Any]:
    """The paper's scenario as plain data, with the derived defaults left unset."""
    data = Scenario().model_dump()
    for section, key in _DERIVED_DEFAULTS:
        data[section][key] = None
    return data


def scenario_from_dict(data: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate ``data`` merged over the defaults. Raises :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a table of sections, got {type(data).__name__}")
    try:
        return Scenario.model_validate(_merge(default_dict(), data))
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(exc, source)) from None


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file; with no path, the paper's scenario.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file. Keys it leaves out keep their defaults.

    Raises
    ------
    ScenarioError
        If the file cannot be read or parsed, or a key or value is not allowed.
    """
    if path is None:
        return Scenario()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    return scenario_from_dict(data, source=str(path))


def _field_units(info: Any) -> list[str]:
    """Units of a field: one for a quantity, one per entry for a tuple of quantities."""
    dims = [m for m in info.metadata if isinstance(m, Dim)]
    if dims:
        return [dims[0].unit]
    units: list[str] = []

    def collect(tp: Any) -> None:
        if hasattr(tp, "__metadata__"):
            units.extend(m.unit for m in tp.__metadata__ if isinstance(m, Dim))
        else:
            for arg in typing.get_args(tp):  # tuple[...], tuple[..., ...], X | None
                collect(arg)

    collect(info.annotation)
    if len(set(units)) == 1:
        return units[:1]
    return units


def _field_comment(info: Any) -> str:
    parts = [info.description or ""]
    units = [u or "-" for u in _field_units(info)]
    if units:
        parts.append(f"[{', '.join(units)}]")
    return " ".join(p for p in parts if p)


def _fill_table(table: Any, model: BaseModel) -> None:
    import tomlkit

    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            continue
        if isinstance(value, tuple) and value and isinstance(value[0], BaseModel):
            continue
        item = tomlkit.item(list(value) if isinstance(value, tuple) else value)
        comment = _field_comment(info)
        if comment:
            item.comment(comment)
        table.add(name, item)
    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            sub = tomlkit.table()
            if info.description:
                sub.comment(info.description)
            _fill_table(sub, value)
            table.add(name, sub)
        elif isinstance(value, tuple) and value and isinstance(value[0], BaseModel):
            array = tomlkit.aot()
            for element in value:
                sub = tomlkit.table()
                _fill_table(sub, element)
                array.append(sub)
            table.add(name, array)


def scenario_to_toml(scenario: Scenario | None = None, *, header: bool = True) -> str:
    """The full scenario as commented TOML (SI units), for a user to edit."""
    import tomlkit

    scenario = scenario or Scenario()
    doc = tomlkit.document()
    if header:
        doc.add(tomlkit.comment("spacecapture scenario. Plain numbers are SI; a string with a unit, such as"))
        doc.add(tomlkit.comment('"1.4 deg/s" or "0.5 N*m/deg", is converted on load. Keys left out keep'))
        doc.add(
            tomlkit.comment("their defaults (the paper's values); [[chaser.links]] replaces the whole list.")
        )
        doc.add(tomlkit.nl())
    _fill_table(doc, scenario)
    return tomlkit.dumps(doc)
