"""The flat float64 buffers that compiled laws read and write, each declared once.

A :class:`Buffer` is an ordered list of named fields whose sizes are whole numbers or ``"N"`` (the number
of links). From the one declaration come the NumPy packing (:meth:`Buffer.pack`), named views of a buffer
(:meth:`Buffer.views`) and the C header of named offsets that the compiled law is built with
(:meth:`Buffer.c_defines`): no numeric offset is written by hand on either side.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "IMPEDANCE_OUT",
    "IMPEDANCE_PARAMS",
    "IMPEDANCE_STATE",
    "LAW_BUFFERS",
    "Buffer",
    "Field",
    "c_header",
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
    """A flat float64 buffer of named fields, in order. ``prefix`` names its C offsets (``CP_DT``)."""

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


def c_header(buffers: tuple[Buffer, ...], n_links: int) -> str:
    """The C header of named offsets of ``buffers`` for a chain of ``n_links``."""
    return "\n".join(b.c_defines(n_links) for b in buffers) + "\n"


#: Parameters of the impedance capture's compiled law (``cp``), from its controller at reset.
IMPEDANCE_PARAMS = Buffer("CP", (
    Field("dt", 1, "control period [s]"),
    Field("xi", 1, "weight of Eq. 23"),
    Field("lam", 1, "lambda of Eq. 25"),
    Field("eps", 1, "speed threshold of Eq. 25"),
    Field("adm_m", 3, "Mc of Eq. 15"),
    Field("adm_b", 3, "Bc of Eq. 15"),
    Field("adm_k", 3, "Kc of Eq. 15"),
    Field("spring_k", 2, "axial and torsional spring stiffness (Eq. 1-2)"),
    Field("spring_c", 2, "axial and torsional spring damping"),
    Field("angle_lo", "N", "lower joint angle limits (Eq. 26)"),
    Field("angle_hi", "N", "upper joint angle limits"),
    Field("rate_limit", 1, "joint rate limit"),
    Field("accel_limit", 1, "joint acceleration limit"),
    Field("ik_gain", 1, "pose-error gain of the inverse kinematics"),
    Field("tau", 1, "time constant of the joint rate command"),
    Field("joint_kp", 1, "joint tracking stiffness (acceleration gain)"),
    Field("joint_kd", 1, "joint tracking damping"),
    Field("base_kp", 3, "Kp of the base PD (Eq. 9)"),
    Field("base_kd", 3, "Kd of the base PD"),
    Field("d0", 3, "D0 = diag(M0, M0, J0)"),
    Field("base_law", 1, "0: decoupled, 1: coupled, 2: given the joint torques (Eq. 11-14), 3: allocated"),
    Field("generalized", 1, "1: J_g, 0: J_m"),
    Field("torques_coupled", 1, "1: the coupled joint rows, 0: the arm's own model"),
    Field("base_force_limit", 1, "the allocation's bound on |F_b| [N]; < 0: unlimited"),
    Field("base_torque_limit", 1, "its bound on the base torque [N*m]; < 0: unlimited"),
    Field("joint_torque_limit", "N", "its bound on each joint torque [N*m]; < 0: unlimited"),
    Field("alloc_weights", 3, "the allocation's weights of the base accelerations (the joints': 1)"),
    Field("alloc_rho", 1, "the allocation's weight of |u|^2"),
    Field("twist_filter", 1, "time constant of the relative twist's low-pass filter [s]; 0: none"),
    Field("joint_filter", 1, "time constant of the joint angles' and rates' low-pass filter [s]; 0: none"),
    Field("held_base", 1, "1: the kinematics and model at the base pose the PD holds; 0: the measured"),
    Field("contact_twist", 1, "1: in contact, the target's twist from the plate's (joints and springs)"),
    Field("target_mass", 1, "the target's mass, for the capture profile [kg]"),
    Field("target_inertia", 1, "the target's inertia about its centre of mass, for the profile [kg*m^2]"),
    Field("momentum_budget", 1, "the capture profile's share of the wheels' torque; 0: no profile"),
    Field("profile_engage", 1, "the profile engages when the wheels need longer than this [s]"),
    Field("profile_end", 1, "the least time-to-go of its force law [s]"),
    Field("profile_handback", 1, "time after its end when the paper's reference takes over [s]"),
    Field("contact_threshold", 1, "the spring-sensed force of the first contact [N]"),
    Field("contact_floor", 1, "the spring-sensed force above which the plate still touches the target [N]"),
))  # fmt: skip

#: The state of the impedance capture's compiled law (``mem``), updated in place at every sample.
IMPEDANCE_STATE = Buffer("MEM", (
    Field("ref", 3, "the reference of Eq. 23"),
    Field("adm_pose", 3, "the admittance's commanded pose Xc"),
    Field("adm_rate", 3, "its rate"),
    Field("angles", "N", "commanded joint angles"),
    Field("rates", "N", "commanded joint rates"),
    Field("accels", "N", "commanded joint accelerations"),
    Field("base_pose_d", 3, "the base pose the PD holds"),
    Field("twist", 3, "the target's relative twist as filtered (control.relative_twist_filter)"),
    Field("joint_angles_f", "N", "the joint angles as filtered (control.joint_filter)"),
    Field("joint_rates_f", "N", "the joint rates as filtered"),
    Field("clock", 1, "the capture profile's time since the start [s]"),
    Field("stage", 1, "0: waiting for contact, 1: the profile drives the admittance, 2: off"),
    Field("contact_time", 1, "its clock at the first contact [s]"),
    Field("profile_time", 1, "T, the wheels' time to remove the momentum at the budget [s]"),
    Field("axis", 2, "the face's normal at contact (world)"),
    Field("tangential_speed", 1, "the target's speed across the face at contact [m/s]"),
    Field("contact_pose", 3, "the admittance's pose at contact"),
    Field("travel", 1, "the profile's travel across the face since contact [m]"),
    Field("last_contact", 1, "its clock when the springs last sensed the contact [s]"),
    Field("alloc_relaxed", 1, "allocated: the samples so far at which Eq. 26 gave way (level 1)"),
    Field("alloc_fallback", 1, "allocated: the samples so far commanded by the fallback (level 2)"),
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

#: The buffers whose offsets the chain's compiled code is built with.
LAW_BUFFERS = (IMPEDANCE_PARAMS, IMPEDANCE_STATE, IMPEDANCE_OUT)
