"""The compiled law's parts and flat float64 buffers, each declared once.

A :class:`Buffer` is an ordered list of named fields whose sizes are whole numbers or ``"N"`` (the number
of links). From the one declaration come the NumPy packing (:meth:`Buffer.pack`), named views of a buffer
(:meth:`Buffer.views`) and the C header of named offsets that the compiled law is built with
(:meth:`Buffer.c_defines`): no numeric offset is written by hand on either side.

Each part of the impedance capture's law (the law's own settings and choices, the spring sensor, the
reference, the admittance, the joint command, the base PD, the estimator, the allocation, the capture
profile) is one :class:`Part` dataclass below: its fields, declared with :func:`param` (a setting, with
its value's source in the scenario) or :func:`state` (updated at every sample), are the part's buffer
layout. The Python reference's part objects (``control/``) subclass these declarations and read their
fields; :class:`Law` composes the parts into the parameter buffer (``CP_<PART>_<FIELD>``) and the state
buffer (``MEM_<PART>_<FIELD>``), packs them from the part objects, copies the state back into them and
writes the C header, with each :class:`Choice` (an enum whose members carry their C code) as named
constants (``#define BASE_LAW_ALLOCATED 3``). The pattern is MuJoCo's ``python/mujoco/introspect``: each
struct declared once, both sides generated from the declaration.

A new setting of a part is one :func:`param` line here (its size, its doc, its source) and its use in
the Python reference and in ``control/impedance_capture.c`` (``cp[CP_<PART>_<FIELD>]``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import IntEnum, StrEnum
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

__all__ = [
    "CONTACT_LEFT",
    "IMPEDANCE_LAW",
    "IMPEDANCE_OUT",
    "LAW_BUFFERS",
    "AdmittanceFields",
    "AllocationFields",
    "BaseLaw",
    "BasePDFields",
    "Buffer",
    "Choice",
    "Code",
    "EstimatorFields",
    "Field",
    "JointCommandFields",
    "Jacobian",
    "Law",
    "Part",
    "ProfileFields",
    "ProfileStage",
    "ReferenceFields",
    "SensorFields",
    "SettingsFields",
    "SPATIAL_BUFFERS",
    "SPATIAL_LAW",
    "SPATIAL_OUT",
    "SpatialAdmittanceFields",
    "SpatialAllocationFields",
    "SpatialBasePDFields",
    "SpatialEstimatorFields",
    "SpatialReferenceFields",
    "SpatialSensorFields",
    "SpatialSettingsFields",
    "Torques",
    "c_header",
    "param",
    "state",
]


@dataclass(frozen=True)
class Field:
    """One named part of a buffer: ``size`` values, a whole number or ``"N"``."""

    name: str
    size: int | str
    doc: str = ""

    def length(self, n_links: int) -> int:
        if isinstance(self.size, int):
            return self.size
        if self.size == "N":
            return n_links
        raise ValueError(f"field {self.name!r}: size {self.size!r} is a whole number or 'N'")


@dataclass(frozen=True)
class Buffer:
    """A flat float64 buffer of named fields, in order. ``prefix`` names its C offsets (``CP_...``)."""

    prefix: str
    fields: tuple[Field, ...]

    def slices(self, n_links: int) -> dict[str, slice]:
        """Each field's slice of the buffer for a chain of ``n_links``."""
        out, start = {}, 0
        for f in self.fields:
            out[f.name] = slice(start, start + f.length(n_links))
            start += f.length(n_links)
        return out

    def size(self, n_links: int) -> int:
        return sum(f.length(n_links) for f in self.fields)

    def pack(self, n_links: int, values: Mapping[str, object]) -> np.ndarray:
        """The buffer holding ``values`` (every field, each of its size; booleans as 0.0 and 1.0)."""
        missing = [f.name for f in self.fields if f.name not in values]
        extra = sorted(set(values) - {f.name for f in self.fields})
        if missing or extra:
            raise ValueError(f"{self.prefix} buffer: missing {missing}, unknown {extra}")
        out = np.empty(self.size(n_links))
        for name, part in self.slices(n_links).items():
            value = np.asarray(values[name], dtype=float).reshape(-1)
            if value.size != part.stop - part.start:
                raise ValueError(f"{self.prefix} buffer: {name} has {value.size} values; expected "
                                 f"{part.stop - part.start}")  # fmt: skip
            out[part] = value
        return out

    def views(self, buffer: np.ndarray, n_links: int) -> dict[str, np.ndarray]:
        """Named views of ``buffer`` (writing to one writes the buffer)."""
        if buffer.shape != (self.size(n_links),):
            raise ValueError(
                f"{self.prefix} buffer has shape {buffer.shape}; expected ({self.size(n_links)},)"
            )
        return {name: buffer[part] for name, part in self.slices(n_links).items()}

    def c_defines(self, n_links: int) -> str:
        """``#define PREFIX_NAME offset`` for each field and ``PREFIX_SIZE``, for a chain of ``n_links``."""
        lines = [f"/* {self.prefix}: {', '.join(f.name for f in self.fields)} */"]
        for name, part in self.slices(n_links).items():
            lines.append(f"#define {self.prefix}_{name.upper()} {part.start}")
        lines.append(f"#define {self.prefix}_SIZE {self.size(n_links)}")
        return "\n".join(lines)


class Choice(StrEnum):
    """A choice of a strategy: the member's value is the name Python compares (a string), ``code`` the
    number the compiled law compares with, emitted into its header as ``#define <CHOICE>_<MEMBER> code``
    (``BaseLaw.ALLOCATED``: ``BASE_LAW_ALLOCATED``)."""

    code: int

    if not TYPE_CHECKING:  # members are declared ("name", code); looked up by name: BaseLaw("coupled")

        def __new__(cls, value: str, code: int) -> Choice:
            member = str.__new__(cls, value)
            member._value_ = value
            member.code = code
            return member

    @classmethod
    def c_defines(cls) -> str:
        """``#define PREFIX_MEMBER code`` for each member, the prefix the class's name in capitals."""
        return "\n".join(f"#define {_c_prefix(cls)}_{m.name} {m.code}" for m in cls)


def _c_prefix(cls: type) -> str:
    """``BaseLaw`` -> ``BASE_LAW``."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", cls.__name__).upper()


class Code(IntEnum):
    """The named values of a state field (``ProfileStage``), emitted into the header as
    ``#define PROFILE_STAGE_ENGAGED 1`` so that C compares names."""

    @classmethod
    def c_defines(cls) -> str:
        return "\n".join(f"#define {_c_prefix(cls)}_{m.name} {m.value}" for m in cls)


class BaseLaw(Choice):
    """How the base wrench is found (``ImpedanceCapture.base_law``)."""

    DECOUPLED = ("decoupled", 0)
    COUPLED = ("coupled", 1)
    GIVEN_TORQUES = ("given_torques", 2)
    ALLOCATED = ("allocated", 3)


class Jacobian(Choice):
    """The Jacobian of the inverse kinematics (``ImpedanceCapture.jacobian``)."""

    FIXED_BASE = ("fixed_base", 0)
    GENERALIZED = ("generalized", 1)


class ProfileStage(Code):
    """The capture profile's stage (``ProfileFields.stage``): waiting for the first contact, the profile
    driving the admittance, off (not needed, or handed back to the paper's reference)."""

    WAITING = 0
    ENGAGED = 1
    OFF = 2


class Torques(Choice):
    """The model of the joint torques (``ImpedanceCapture.torques``)."""

    ARM = ("arm", 0)
    COUPLED = ("coupled", 1)
    ALLOCATED = ("allocated", 2)


#: Where a parameter's value comes from: a dotted attribute of the scenario (``"control.xi"``) or a
#: function of the scenario; None: given by whoever builds the part.
Source = str | Callable[[Any], Any] | None


@dataclass(frozen=True)
class Slot:
    """What a part's field is in the law's buffers: a parameter or state, its size, doc, source, type."""

    kind: str
    size: int | str
    doc: str
    source: Source = None
    python_type: type = float
    codes: type[Code] | None = None
    fixed: bool = False

    def length(self, n_links: int) -> int:
        return Field("", self.size).length(n_links)

    def coerce(self, value: Any) -> Any:
        """The value as the Python reference holds it: a float, a bool or a choice for a size of 1, a
        float64 array of the field's size otherwise."""
        if self.size == 1:
            return self.python_type(value)
        out = np.array(value, dtype=float).reshape(-1)
        if isinstance(self.size, int) and out.size != self.size:
            raise ValueError(f"{out.size} values; expected {self.size}")
        return out

    def encode(self, value: Any) -> Any:
        """The value as the buffer holds it (a choice as its code, a bool as 0.0 or 1.0)."""
        return float(value.code) if isinstance(value, Choice) else value

    def decode(self, view: np.ndarray) -> Any:
        """The value of a state field from its view of the buffer (a copy)."""
        return float(view[0]) if self.size == 1 else view.copy()


def param(size: int | str, doc: str, source: Source = None, *, type: type = float,  # noqa: A002
          default: Any = dataclasses.MISSING) -> Any:  # fmt: skip
    """A part's setting: ``size`` values (a whole number or ``"N"``), read from ``source`` at reset;
    ``default``: a constant of the law (no source), the value unless one is given."""
    slot = Slot("param", size, doc, source, type, fixed=default is not dataclasses.MISSING)
    return dataclasses.field(default=default, metadata={"slot": slot})


def state(size: int | str, doc: str, *, codes: type[Code] | None = None) -> Any:
    """A part's state, updated at every sample: zeros of ``size`` until the part is reset; ``codes``:
    its named values."""
    return dataclasses.field(default=None, metadata={"slot": Slot("state", size, doc, codes=codes)})


def _lookup(scenario: Any, dotted: str) -> Any:
    value = scenario
    for name in dotted.split("."):
        value = getattr(value, name)
    return value


@dataclass(eq=False)
class Part:
    """A part of a compiled law: its dataclass fields (:func:`param`, :func:`state`) are its layout. Parts
    compare by identity (their fields are arrays)."""

    def __post_init__(self) -> None:
        slots = self.slots()
        sized = [len(getattr(self, name)) for name, s in slots.items()
                 if s.size == "N" and getattr(self, name) is not None]  # fmt: skip
        for name, slot in slots.items():
            value = getattr(self, name)
            if value is None and slot.kind == "state":
                if slot.size == "N" and not sized:
                    raise ValueError(f"{type(self).__name__}.{name}: its size N is not known; give it")
                value = np.zeros(slot.length(sized[0] if sized else 0)) if slot.size != 1 else 0.0
            try:
                setattr(self, name, slot.coerce(value))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{type(self).__name__}.{name} = {value!r}: {exc}") from None
        if len(set(sized)) > 1:
            raise ValueError(f"{type(self).__name__}: its N-sized fields have sizes {sized}")

    @classmethod
    def slots(cls) -> dict[str, Slot]:
        """The part's fields in their order, each with its :class:`Slot`."""
        return {f.name: f.metadata["slot"] for f in dataclasses.fields(cls) if "slot" in f.metadata}

    @classmethod
    def from_scenario(cls, scenario: Any, **given: Any) -> Any:
        """The part with each parameter read from its source in ``scenario`` (or from ``given``), its
        state zeros (sized for ``scenario.chaser.n_links``) until reset."""
        values = {}
        for name, slot in cls.slots().items():
            if name in given:
                values[name] = given[name]
            elif slot.kind == "state":
                values[name] = np.zeros(slot.length(scenario.chaser.n_links)) if slot.size != 1 else 0.0
            elif slot.source is None and slot.fixed:
                continue
            elif slot.source is None:
                raise TypeError(f"{cls.__name__}.{name} has no source in the scenario: give it")
            elif isinstance(slot.source, str):
                values[name] = _lookup(scenario, slot.source)
            else:
                values[name] = slot.source(scenario)
        return cls(**values)


class Law:
    """A compiled law's parts, in order, each the attribute ``name`` of its owner (the strategy), an
    instance of (a subclass of) its :class:`Part`: the parameter buffer ``CP`` and the state buffer
    ``MEM`` of their fields, ``<name>_<field>`` each, packed from the owner's parts and copied back."""

    def __init__(self, parts: tuple[tuple[str, type[Part]], ...]) -> None:
        self.parts = parts
        self._slots = {kind: [(attr, name, slot) for attr, part in parts
                              for name, slot in part.slots().items() if slot.kind == kind]
                       for kind in ("param", "state")}  # fmt: skip
        self.params = self._buffer("CP", "param")
        self.state = self._buffer("MEM", "state")

    def _buffer(self, prefix: str, kind: str) -> Buffer:
        return Buffer(prefix, tuple(Field(f"{a}_{n}", s.size, s.doc) for a, n, s in self._slots[kind]))

    def values(self, owner: Any, kind: str) -> dict[str, Any]:
        """The owner's parts' fields of ``kind`` ("param" or "state"), by their names in the buffer."""
        return {f"{a}_{n}": s.encode(getattr(getattr(owner, a), n)) for a, n, s in self._slots[kind]}

    def pack(self, owner: Any, kind: str, n_links: int) -> np.ndarray:
        """The buffer of ``kind`` holding the owner's parts' fields (each part checked to be its
        declaration's)."""
        for attr, part in self.parts:
            if not isinstance(getattr(owner, attr, None), part):
                raise TypeError(f"{type(owner).__name__}.{attr} is not a {part.__name__}")
        return (self.params if kind == "param" else self.state).pack(n_links, self.values(owner, kind))

    def restore(self, owner: Any, buffer: np.ndarray, n_links: int) -> None:
        """Set the owner's parts' state from a state buffer (copies), as the Python reference holds it."""
        views = self.state.views(buffer, n_links)
        for a, n, s in self._slots["state"]:
            setattr(getattr(owner, a), n, s.decode(views[f"{a}_{n}"]))

    def named_codes(self) -> tuple[type[Choice] | type[Code], ...]:
        """The choices among the parameters and the named values of the state, in order."""
        found: list[type[Choice] | type[Code]] = []
        found += [s.python_type for _, _, s in self._slots["param"] if issubclass(s.python_type, Choice)]
        found += [s.codes for _, _, s in self._slots["state"] if s.codes is not None]
        return tuple(dict.fromkeys(found))

    def c_defines(self, n_links: int) -> str:
        """The named offsets of both buffers and the named codes."""
        parts = [self.params.c_defines(n_links), self.state.c_defines(n_links)]
        return "\n".join(parts + [c.c_defines() for c in self.named_codes()])


class _Declares(Protocol):
    def c_defines(self, n_links: int) -> str: ...


def c_header(declarations: tuple[_Declares, ...], n_links: int) -> str:
    """The C header of ``declarations`` (buffers, laws) for a chain of ``n_links``."""
    return "\n".join(d.c_defines(n_links) for d in declarations) + "\n"


def _or_zero(key: str) -> Callable[[Any], float]:
    """A ``[control]`` setting whose unset value (None) means 0: none."""
    return lambda s: getattr(s.control, key) or 0.0


def _bound(value: float | None) -> float:
    """An actuator bound; unlimited (None) as -1."""
    return -1.0 if value is None else value


def _springs(attr: str) -> Callable[[Any], tuple[float, float]]:
    ee = "chaser.end_effector"
    return lambda s: (_lookup(s, f"{ee}.axial_spring.{attr}"), _lookup(s, f"{ee}.torsional_spring.{attr}"))


def _base_inertia(s: Any) -> tuple[float, float, float]:
    return s.chaser.base.mass, s.chaser.base.mass, s.chaser.base.inertia


def _joint_torques(s: Any) -> Any:
    limits = s.chaser.actuators.joint_limits(s.chaser.n_links)
    return np.full(s.chaser.n_links, -1.0) if limits is None else limits


@dataclass(eq=False)
class SettingsFields(Part):
    """The law's own settings: its period, the strategy's three choices, the joint tracking loop."""

    dt: float = param(1, "control period [s]", "simulation.control_period")
    base_law: BaseLaw = param(1, "the base law (Eq. 9-14; given by the strategy)", type=BaseLaw)
    jacobian: Jacobian = param(1, "the Jacobian of the inverse kinematics (Eq. 24)", type=Jacobian)
    torques: Torques = param(1, "the model of the joint torques", type=Torques)
    joint_kp: float = param(1, "joint tracking stiffness (acceleration gain) [1/s^2]", "control.joint_kp")
    joint_kd: float = param(1, "joint tracking damping [1/s]", "control.joint_kd")


@dataclass(eq=False)
class SensorFields(Part):
    """The contact wrench sensed through the end-effector's springs (Eq. 1-2)."""

    k: np.ndarray = param(2, "axial and torsional spring stiffness (Eq. 1-2)", _springs("stiffness"))
    c: np.ndarray = param(2, "axial and torsional spring damping", _springs("damping"))


@dataclass(eq=False)
class ReferenceFields(Part):
    """The reference trajectory of Eq. 22-23 and 25."""

    xi: float = param(1, "weight of Eq. 23", "control.xi")
    lam: float = param(1, "lambda of Eq. 25 [m]", "control.lam")
    eps: float = param(1, "speed threshold of Eq. 25 [m/s, rad/s]", "control.eps")
    value: np.ndarray = state(3, "the reference x_ed of Eq. 23")


@dataclass(eq=False)
class AdmittanceFields(Part):
    """The admittance of Eq. 15 (diagonal per task coordinate x, y, phi)."""

    m: np.ndarray = param(3, "Mc of Eq. 15", "control.impedance_mass")
    b: np.ndarray = param(3, "Bc of Eq. 15", "control.impedance_damping")
    k: np.ndarray = param(3, "Kc of Eq. 15", "control.impedance_stiffness")
    pose: np.ndarray = state(3, "the commanded pose Xc")
    rate: np.ndarray = state(3, "its rate")


@dataclass(eq=False)
class JointCommandFields(Part):
    """The joint command of Eq. 24 within the limits of Eq. 26."""

    lo: np.ndarray = param("N", "lower joint angle limits (Eq. 26) [rad]",
                           lambda s: [lo for lo, _ in s.control.joint_angle_limits])  # fmt: skip
    hi: np.ndarray = param("N", "upper joint angle limits [rad]",
                           lambda s: [hi for _, hi in s.control.joint_angle_limits])  # fmt: skip
    rate_limit: float = param(1, "joint rate limit [rad/s]", "control.joint_rate_limit")
    accel_limit: float = param(1, "joint acceleration limit [rad/s^2]", "control.joint_acceleration_limit")
    ik_gain: float = param(1, "pose-error gain of the inverse kinematics [1/s]", "control.ik_gain")
    tau: float = param(1, "time constant of the joint rate command [s]", "control.command_time_constant")
    angles: np.ndarray = state("N", "commanded joint angles")
    rates: np.ndarray = state("N", "commanded joint rates")
    accels: np.ndarray = state("N", "commanded joint accelerations")


@dataclass(eq=False)
class BasePDFields(Part):
    """The base PD of Eq. 9 and the decoupled base wrench of Eq. 12-13."""

    kp: np.ndarray = param(3, "Kp of the base PD (Eq. 9) [1/s^2]", "control.base_kp")
    kd: np.ndarray = param(3, "Kd of the base PD [1/s]", "control.base_kd")
    d0: np.ndarray = param(3, "D0 = diag(M0, M0, J0) of Eq. 12-13", _base_inertia)
    pose_d: np.ndarray = state(3, "the base pose the PD holds")


@dataclass(eq=False)
class EstimatorFields(Part):
    """What the law makes of the measurements: the low-pass filters of the target's relative twist and of
    the joints, the base at the pose its PD holds, the target's twist from the plate's in contact."""

    twist_filter: float = param(1, "time constant of the relative twist's low-pass filter [s]; 0: none",
                                _or_zero("relative_twist_filter"))  # fmt: skip
    joint_filter: float = param(1, "time constant of the joint angles' and rates' low-pass filter [s]; 0: "
                                "none", _or_zero("joint_filter"))  # fmt: skip
    held_base: bool = param(1, "the kinematics and model at the base pose the PD holds, not the measured",
                            "control.held_base_kinematics", type=bool)  # fmt: skip
    contact_twist: bool = param(1, "in contact, the target's twist from the plate's (joints and springs)",
                                "control.contact_twist", type=bool)  # fmt: skip
    twist: np.ndarray = state(3, "the target's relative twist as filtered")
    joint_angles: np.ndarray = state("N", "the joint angles as filtered")
    joint_rates: np.ndarray = state("N", "the joint rates as filtered")


@dataclass(eq=False)
class AllocationFields(Part):
    """What ``allocated``'s allocation may ask of the actuators (control/allocation.py); < 0: unlimited."""

    base_force: float = param(1, "the bound on |F_b| [N]", lambda s: _bound(s.chaser.actuators.base_force))
    base_torque: float = param(1, "the bound on the base torque [N*m]",
                               lambda s: _bound(s.chaser.actuators.base_torque))  # fmt: skip
    joint_torques: np.ndarray = param("N", "the bound on each joint torque [N*m]", _joint_torques)
    weights: np.ndarray = param(3, "the weights of the base accelerations (the joints': 1)",
                                "control.allocation_weights")  # fmt: skip
    effort: float = param(1, "the weight rho of |u|^2", "control.allocation_effort")
    relaxed: float = state(1, "the samples so far at which Eq. 26 gave way (level 1)")
    fallback: float = state(1, "the samples so far commanded by the fallback (level 2)")


#: The share of control.contact_threshold below which the springs no longer feel the target, where
#: control.contact_floor is unset (allocated's design rule L sets it: the push its profile holds can be
#: below a newton, and below this share of the threshold that marks the first impact).
CONTACT_LEFT = 0.1


def _contact_floor(control: Any) -> float:
    floor = control.contact_floor
    return CONTACT_LEFT * control.contact_threshold if floor is None else floor


@dataclass(eq=False)
class ProfileFields(Part):
    """The capture profile (control/profile.py)."""

    target_mass: float = param(1, "the target's mass [kg]", "target.mass")
    target_inertia: float = param(1, "the target's inertia about its centre of mass [kg*m^2]",
                                  "target.inertia")  # fmt: skip
    wheel_torque: float = param(1, "the wheels' bound [N*m]; < 0: unlimited",
                                lambda s: _bound(s.chaser.actuators.base_torque))  # fmt: skip
    budget: float = param(1, "the profile's share of the wheels' torque; 0: no profile",
                          _or_zero("momentum_budget"))  # fmt: skip
    engage: float = param(1, "it engages when the wheels need longer than this [s]", "control.profile_engage")
    end: float = param(1, "the least time-to-go of its force law [s]", "control.profile_end")
    handback: float = param(1, "time after its end when the paper's reference takes over [s]",
                            "control.profile_handback")  # fmt: skip
    threshold: float = param(1, "the spring-sensed force of the first contact [N]",
                             "control.contact_threshold")  # fmt: skip
    floor: float = param(1, "the spring-sensed force above which the plate still touches the target once the "
                         "profile holds it [N] (control.contact_floor; unset: CONTACT_LEFT of threshold)",
                         lambda s: _contact_floor(s.control))  # fmt: skip
    clock: float = state(1, "the time since the start [s]")
    stage: float = state(1, "waiting for contact, the profile driving the admittance, off",
                         codes=ProfileStage)  # fmt: skip
    contact_time: float = state(1, "its clock at the first contact [s]")
    duration: float = state(1, "T, the wheels' time to remove the momentum at the budget [s]")
    axis: np.ndarray = state(2, "the face's normal at contact (world)")
    tangential_speed: float = state(1, "the target's speed across the face at contact [m/s]")
    contact_pose: np.ndarray = state(3, "the admittance's pose at contact")
    travel: float = state(1, "the travel across the face since contact [m]")
    last_contact: float = state(1, "its clock when the springs last sensed the contact [s]")


#: The impedance capture's law (``control/impedance_capture.c``): its parts, each the strategy's attribute
#: of that name, in the order of their buffers.
IMPEDANCE_LAW = Law((
    ("settings", SettingsFields), ("sensor", SensorFields), ("reference", ReferenceFields),
    ("admittance", AdmittanceFields), ("joints", JointCommandFields), ("base", BasePDFields),
    ("estimator", EstimatorFields), ("allocation", AllocationFields), ("profile", ProfileFields),
))  # fmt: skip

#: The outputs of the impedance capture's compiled law (``out``): the command, then the declared channels.
IMPEDANCE_OUT = Buffer("OUT", (
    Field("base_wrench", 3, "[N, N, N*m]"),
    Field("joint_torques", "N", "[N*m]"),
    Field("ee_ref", 3, "the reference of Eq. 23"),
    Field("joint_acceleration", "N", "the joint accelerations asked of the plant"),
    Field("allocation_level", 1, "allocated: 0 all met, 1 Eq. 26 relaxed, 2 the fallback (the last field: "
          "the other strategies do not declare it)"),
))  # fmt: skip


#: What the chain's compiled code is built with: the law's offsets and choices, the outputs' offsets.
LAW_BUFFERS = (IMPEDANCE_LAW, IMPEDANCE_OUT)


# --- the spatial capture law (control/spatial.py, control/spatial_capture.c) ------------------------------


@dataclass(eq=False)
class SpatialSettingsFields(SettingsFields):
    """The spatial law's own settings: the planar law's, the task attitude's origin and the indices of the
    chaser-only model's bodies and joints the spring sensor reads."""

    origin: np.ndarray = param(9, "R0: the face's first attitude with the springs at rest (world, row-major)")
    slider: float = param(1, "the slider's body id in the chaser-only model (its x: the tool axis)")
    hinges: np.ndarray = param(2, "the torsional and tilt hinges' joint ids in the chaser-only model")


@dataclass(eq=False)
class SpatialSensorFields(Part):
    """The contact wrench sensed through the end-effector's three springs (Eq. 1-2 in 3-D)."""

    k: np.ndarray = param(3, "the axial, torsional and tilt springs' stiffness")
    c: np.ndarray = param(3, "their damping")


@dataclass(eq=False)
class SpatialReferenceFields(Part):
    """The reference of Eq. 22-23 and 25 on the face's position and attitude (a rotation vector)."""

    xi: float = param(1, "weight of Eq. 23")
    lam: float = param(1, "lambda of Eq. 25 [m]")
    eps: float = param(1, "speed threshold of Eq. 25 [m/s, rad/s]")
    value: np.ndarray = state(6, "the reference x_ed of Eq. 23 (position, rotation vector from R0)")


@dataclass(eq=False)
class SpatialAdmittanceFields(Part):
    """The admittance of Eq. 15 per task coordinate (x, y, z, and about each)."""

    m: np.ndarray = param(6, "Mc of Eq. 15")
    b: np.ndarray = param(6, "Bc of Eq. 15")
    k: np.ndarray = param(6, "Kc of Eq. 15")
    pose: np.ndarray = state(6, "the commanded pose Xc")
    rate: np.ndarray = state(6, "its rate")


@dataclass(eq=False)
class SpatialBasePDFields(Part):
    """The base PD of Eq. 9 in 3-D and the decoupled base wrench of Eq. 12-13."""

    kp: np.ndarray = param(6, "Kp per axis (Eq. 9) [1/s^2]")
    kd: np.ndarray = param(6, "Kd per axis [1/s]")
    d0: np.ndarray = param(6, "D0 = diag(M0, M0, M0, Ixx, Iyy, Izz) of Eq. 12-13")
    position_d: np.ndarray = state(3, "the base position the PD holds (world)")
    quat_d: np.ndarray = state(4, "the base attitude the PD holds (unit quaternion)")


@dataclass(eq=False)
class SpatialAllocationFields(Part):
    """What the spatial ``allocated``'s allocation may ask of the actuators (control/allocation.py's box of
    the base's axes); < 0: unlimited."""

    weights: np.ndarray = param(6, "the weights of the base's accelerations (the joints': 1)")
    effort: float = param(1, "the weight rho of |u|^2")
    force: np.ndarray = param(3, "the bound on the base force along each of its axes [N]")
    torque: np.ndarray = param(3, "the bound on the base torque about each of its axes [N*m]")
    joint_torques: np.ndarray = param("N", "the bound on each joint torque [N*m]")
    relaxed: float = state(1, "the samples so far at which Eq. 26 gave way (level 1)")
    fallback: float = state(1, "the samples so far commanded by the fallback (level 2)")


@dataclass(eq=False)
class SpatialEstimatorFields(Part):
    """What the spatial law makes of the measurements (``allocated``'s rules J, V, B and S in 3-D): the
    low-pass filters of the target's relative twist (six components) and of the joints, the base at the
    pose its PD holds, in contact the plate's velocity along the normal; and where the relative twist comes
    from (a sensing plan's delivery, or the scene's state)."""

    twist_filter: float = param(1, "time constant of the relative twist's low-pass filter [s]; 0: none")
    joint_filter: float = param(1, "time constant of the joints' low-pass filter [s]; 0: none")
    held_base: bool = param(1, "the kinematics and model at the base pose the PD holds, not the measured",
                            type=bool)  # fmt: skip
    contact_twist: bool = param(1, "in contact, the relative velocity along the tool axis the plate's "
                                "(rule S)", type=bool, default=False)  # fmt: skip
    floor: float = param(1, "the spring-sensed force above which the plate touches the target (rule S) [N]",
                         default=0.0)  # fmt: skip
    delivered: bool = param(1, "the relative twist as a sensing plan delivered it (the law's rel); 0: formed "
                            "from the scene's state", type=bool, default=False)  # fmt: skip
    twist: np.ndarray = state(6, "the target's relative twist as filtered (world axes)")
    joint_angles: np.ndarray = state("N", "the joint angles as filtered")
    joint_rates: np.ndarray = state("N", "the joint rates as filtered")


#: The spatial capture's compiled law (``control/spatial_capture.c``): its parts, each the spatial
#: strategy's attribute of that name (``law``: its own settings), in the order of their buffers.
SPATIAL_LAW = Law((
    ("law", SpatialSettingsFields), ("sensor", SpatialSensorFields), ("reference", SpatialReferenceFields),
    ("admittance", SpatialAdmittanceFields), ("joints", JointCommandFields), ("base", SpatialBasePDFields),
    ("allocation", SpatialAllocationFields), ("estimator", SpatialEstimatorFields),
))  # fmt: skip

#: The outputs of the spatial compiled law: the command, then the declared channels.
SPATIAL_OUT = Buffer("OUT", (
    Field("base_wrench", 6, "[Fx, Fy, Fz] world, the torque in the base's axes [N, N*m]"),
    Field("joint_torques", "N", "[N*m]"),
    Field("ee_ref", 6, "the reference of Eq. 23"),
    Field("joint_acceleration", "N", "the joint accelerations asked of the plant"),
    Field("allocation_level", 1, "allocated: 0 all met, 1 Eq. 26 relaxed, 2 the fallback (the last field: "
          "the other strategies do not declare it)"),
))  # fmt: skip

#: What the spatial law's compiled code is built with.
SPATIAL_BUFFERS = (SPATIAL_LAW, SPATIAL_OUT)
