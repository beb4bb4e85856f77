"""The spatial capture law (issue 30, item 2), the readable Python reference: the planar law of
:mod:`.strategies` with every part in three dimensions (docs/spatial.md). ``combined``, ``independent``,
``fixed_base`` and ``allocated`` run compiled where a compiler is found (``spatial_capture.c``,
:class:`~.compiled.SpatialCompiledLaw`; a sensed run's too, its estimator included), this reference
otherwise and with ``implementation="python"``.

The parts, each the planar one's reading in 3-D:

- the model (:class:`SpatialModel`): H from ``mj_fullM``, C from ``mj_rne`` (no gravity: Coriolis and
  centrifugal terms), the contact face's Jacobian from ``mj_jacSite`` and the generalized Jacobian of the
  free-floating chain, on a chaser-only ``MjModel`` compiled from the spatial scene's spec (as
  :class:`~spacecapture.model.engine.EngineDynamics` in the plane). Its coordinates are MuJoCo's: the base's
  linear velocity in world axes and its angular velocity in its own, so the base's generalized force is a
  world force and a torque in the base's axes;
- the base PD of Eq. 9 (:class:`SpatialBasePD`) on position and attitude, the attitude error the rotation
  vector of the quaternion error, the paper's gains per axis through D0 (Eq. 12-13);
- the spring-sensed contact wrench (:class:`SpatialSpringSensor`, Eq. 1-2 in 3-D): the axial spring along
  the tool axis, the plate's two hinges about their axes;
- the reference of Eq. 22-25 (:class:`SpatialReference`) and the impedance of Eq. 15-21
  (:class:`SpatialAdmittance`) on the face's position and its attitude as a rotation vector from its first
  attitude; the paper's Kc, Bc, Mc are equal along x and y in the plane (the same along the contact normal
  and across it), so in 3-D they are the same along every axis and about every axis: frame-invariant;
- the joint command of Eq. 24 and 26 (:class:`~.joints.JointCommand`, the planar one, its damped least
  squares on the six task rows) and the joint torques as the planar law computes them;
- ``allocated``'s allocation (:class:`SpatialAllocation`): the actuated accelerations realized by the
  allocation's quadratic program (:mod:`.allocation`) over the six base rows and the N joints', within the
  actuator limits per axis of the base and Eq. 26; its base gains by design rule H in 3-D
  (:func:`~.design.spatial_hold`) where the base's actuators are bounded;
- ``allocated``'s estimator (:class:`SpatialEstimator`, the planar :class:`~.estimate.Estimator` in 3-D) and
  Eq. 25's threshold by design rules J, V, B, S and E in 3-D (:func:`~.design.spatial_estimator`): the
  joints and the relative twist low-passed, the arm's kinematics at the base pose the PD holds, in contact
  the plate's velocity along the normal, where the sensors have errors. No rule P or L nor capture profile
  in 3-D: the rest of the spatial law has the paper's settings (docs/spatial.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..buffers import (
    CONTACT_LEFT,
    BaseLaw,
    Jacobian,
    SpatialAdmittanceFields,
    SpatialAllocationFields,
    SpatialBasePDFields,
    SpatialEstimatorFields,
    SpatialReferenceFields,
    SpatialSensorFields,
    SpatialSettingsFields,
    Torques,
)
from ..interface import Channel, Command, LawInC
from ..model.engine import SpatialEngine
from ..plant.plant import SpatialActuatorLimits
from ..plant.spatial_scene import SpatialLayout, spatial_chaser_model
from ..scenario.schema import PAPER_BASE_KD, PAPER_BASE_KP, Control
from ..scenario.spatial import SpatialScenario
from .allocation import FALLBACK, RELAXED, SpatialLimits, allocate
from .compiled import SpatialCompiledLaw
from .design import RULES, spatial_estimator, spatial_hold
from .estimate import low_pass
from .joints import JointCommand
from .reference import shift

__all__ = [
    "SPATIAL_STRATEGIES",
    "SpatialAdmittance",
    "SpatialAllocation",
    "SpatialBasePD",
    "SpatialCapture",
    "SpatialEstimator",
    "SpatialMeasurement",
    "SpatialModel",
    "SpatialNone",
    "SpatialReference",
    "SpatialSettings",
    "SpatialSpringSensor",
    "make_spatial_controller",
    "quat_rotation",
    "quat_turned",
    "relative_pose",
    "relative_twist",
    "rotation_vector",
]

#: The task coordinates of the spatial law: the face's centre and its attitude as a rotation vector.
SPATIAL_TASK = ("xe", "ye", "ze", "rxe", "rye", "rze")
SPATIAL_TASK_UNITS = ("m", "m", "m", "rad", "rad", "rad")


# --- rotations ------------------------------------------------------------------------------------------


def quat_rotation(quat: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a unit quaternion ``[w, x, y, z]`` (MuJoCo's ``mju_quat2Mat``)."""
    import mujoco

    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(quat, dtype=float))
    return out.reshape(3, 3)


def _quat_of(rotation: np.ndarray) -> np.ndarray:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).reshape(-1))
    return quat


def _quat_vector(quat: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle, in ``[0, pi]``) of a unit quaternion: ``2 atan2(|v|, w) v/|v|``
    on the short way round (w >= 0); accurate for small angles."""
    w, v = float(quat[0]), np.asarray(quat[1:], dtype=float)
    if w < 0:
        w, v = -w, -v
    s = math.sqrt(float(v @ v))
    return v * (2.0 * math.atan2(s, w) / s) if s > 0 else np.zeros(3)


def rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector of a (3, 3) rotation matrix (its logarithm), world axes when ``rotation`` is a
    turn between two world attitudes."""
    return _quat_vector(_quat_of(rotation))


def _rotation_of(vector: np.ndarray) -> np.ndarray:
    """The (3, 3) rotation of a rotation vector (its exponential)."""
    import mujoco

    angle = math.sqrt(float(vector @ vector))
    if angle == 0:
        return np.eye(3)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, vector / angle, angle)
    return quat_rotation(quat)


def quat_turned(quat: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """The unit quaternion ``quat * exp(vector)``: ``quat`` turned by the rotation vector ``vector`` in its
    own axes (a small attitude error applied to an attitude); ``quat`` itself when ``vector`` is zero."""
    import mujoco

    angle = math.sqrt(float(vector @ vector))
    if angle == 0:
        return np.array(quat, dtype=float)
    turn, out = np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, vector / angle, angle)
    mujoco.mju_mulQuat(out, np.asarray(quat, dtype=float), turn)
    return out


def _quat_error(current: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """The rotation vector, in the axes of ``current``, of the turn from ``current`` to ``wanted`` (unit
    quaternions): ``conj(current) * wanted``."""
    import mujoco

    conjugate, turn = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(conjugate, current)
    mujoco.mju_mulQuat(turn, conjugate, wanted)
    return _quat_vector(turn)


# --- what the law is given ------------------------------------------------------------------------------


def relative_pose(base_q: np.ndarray, target_q: np.ndarray) -> np.ndarray:
    """(7,) the target's pose relative to the base from their free joints' ``qpos`` (position, quaternion):
    the difference of the positions (world axes) and the target's attitude in the base's axes,
    ``conj(q_b) q_t`` (the planar ``target_pose`` in 3-D)."""
    import mujoco

    conjugate, attitude = np.zeros(4), np.zeros(4)
    mujoco.mju_negQuat(conjugate, base_q[3:7])
    mujoco.mju_mulQuat(attitude, conjugate, target_q[3:7])
    return np.concatenate([target_q[:3] - base_q[:3], attitude])


def relative_twist(base_q: np.ndarray, base_v: np.ndarray, target_q: np.ndarray,
                   target_v: np.ndarray) -> np.ndarray:  # fmt: skip
    """(6,) the target's velocity and angular velocity relative to the base, world axes, from their free
    joints' ``qpos`` and ``qvel``: the differences of the centres of mass' world velocities and of the
    bodies' world angular velocities (the planar ``target_twist`` in 3-D)."""
    import mujoco

    target, base = np.zeros(3), np.zeros(3)
    mujoco.mju_rotVecQuat(target, target_v[3:6], target_q[3:7])  # each body's angular velocity in world axes
    mujoco.mju_rotVecQuat(base, base_v[3:6], base_q[3:7])
    return np.concatenate([target_v[:3] - base_v[:3], target - base])


class SpatialMeasurement:
    """What the spatial law may use at one sample: the scene's state ``[time, qpos, qvel]`` (the chaser's
    coordinates, then the target's free joint), as views. MuJoCo's free joints: position and unit
    quaternion ``[w, x, y, z]``; linear velocity in world axes, angular velocity in the body's own axes.
    ``relative`` (13,), where a sensing plan delivered them (:mod:`spacecapture.spatial_sensing`): the
    target's measured pose (7) and twist (6) relative to the base, which :meth:`relative_pose` and
    :meth:`relative_twist` then return as delivered (the target's coordinates in ``state`` are placed by
    them and the measured base)."""

    __slots__ = ("_state", "layout", "_nq", "_relative")

    def __init__(self, state: np.ndarray, layout: SpatialLayout, relative: np.ndarray | None = None) -> None:
        self._state, self.layout, self._relative = state, layout, relative
        self._nq = layout.nq_chaser + 7

    @property
    def t(self) -> float:
        return float(self._state[0])

    @property
    def qpos(self) -> np.ndarray:
        """(7 + N + 3,) the chaser's coordinates."""
        return self._state[1 : 1 + self.layout.nq_chaser]

    @property
    def qvel(self) -> np.ndarray:
        """(6 + N + 3,) the chaser's rates."""
        start = 1 + self._nq
        return self._state[start : start + self.layout.nv_chaser]

    def _target(self, part: slice, start: int) -> np.ndarray:
        return self._state[start + part.start : start + part.stop]

    @property
    def target_qpos(self) -> np.ndarray:
        """(7,) the target's position and quaternion (world)."""
        return self._target(self.layout.target_q, 1)

    @property
    def target_qvel(self) -> np.ndarray:
        """(6,) the target's world velocity and its angular velocity in its own axes."""
        return self._target(self.layout.target_v, 1 + self._nq)

    @property
    def delivered(self) -> bool:
        """Whether a sensing plan delivered the relative pose and twist (the state is then measured)."""
        return self._relative is not None

    def relative_pose(self) -> np.ndarray:
        """(7,) the target's pose relative to the base (:func:`relative_pose`), or as delivered."""
        if self._relative is not None:
            return self._relative[:7].copy()
        return relative_pose(self.qpos, self.target_qpos)

    def relative_twist(self) -> np.ndarray:
        """(6,) the target's twist relative to the base, world axes (:func:`relative_twist`), or as
        delivered."""
        if self._relative is not None:
            return self._relative[7:].copy()
        return relative_twist(self.qpos, self.qvel, self.target_qpos, self.target_qvel)


# --- the model ------------------------------------------------------------------------------------------


class SpatialModel:
    """The spatial chaser's dynamics and kinematics from MuJoCo on the chaser-only model of
    :func:`~spacecapture.plant.spatial_scene.spatial_chaser_model`: ``H qdd + C = Q`` in MuJoCo's
    coordinates (the module's docstring), the contact face's pose and Jacobian, the springs' axes."""

    def __init__(self, scenario: SpatialScenario) -> None:
        import mujoco

        self._mj = mujoco
        self.model = spatial_chaser_model(scenario)
        self.data = mujoco.MjData(self.model)
        self.layout = SpatialLayout(scenario.chaser.n_links)
        nv = self.model.nv
        self._site = self.model.site("contact_face").id
        #: The slider's body id and the torsional and tilt hinges' joint ids (the springs' axes).
        self.slider = self.model.body("slider").id
        self.hinges = (self.model.joint("torsional").id, self.model.joint("tilt").id)
        self.H, self.C, self._J = np.zeros((nv, nv)), np.zeros(nv), np.zeros((6, nv))

    def kinematics(self, qpos: np.ndarray) -> None:
        """The model's data at ``qpos`` (positions and frames only)."""
        self.data.qpos[:] = qpos
        self._mj.mj_kinematics(self.model, self.data)

    def terms(
        self, qpos: np.ndarray, qvel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """H (nv, nv), C (nv,), J (6, nv): the face's ``[linear; angular]`` world velocity per rate, and the
        generalized Jacobian J_g (6, N) = J_m - J_b H_bb^-1 H_bm (Eq. 24; the base's rows of H are its
        momentum, so J_g gives the face's twist per joint rate at zero momentum, springs held). Leaves the
        data at ``qpos``."""
        mj, model, data = self._mj, self.model, self.data
        self.kinematics(qpos)
        mj.mj_comPos(model, data)
        mj.mj_makeM(model, data)
        mj.mj_fullM(model, data, self.H)
        data.qvel[:] = qvel
        mj.mj_comVel(model, data)
        mj.mj_rne(model, data, 0, self.C)
        J = self._J
        mj.mj_jacSite(model, data, J[:3], J[3:], self._site)
        b, j = slice(0, 6), self.layout.joints_v
        Jg = J[:, j] - J[:, b] @ np.linalg.solve(self.H[b, b], self.H[b, j])
        return self.H.copy(), self.C.copy(), J.copy(), Jg

    def face(self) -> tuple[np.ndarray, np.ndarray]:
        """The contact face's centre (3,) and attitude (3, 3), world, at the data's ``qpos``."""
        return (self.data.site_xpos[self._site].copy(), self.data.site_xmat[self._site].reshape(3, 3).copy())

    def face_at(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.kinematics(qpos)
        return self.face()

    def spring_axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World axes, at the data's ``qpos``, of the axial spring (the slider's x: the tool axis), the
        torsional hinge (the plate's z) and the tilt hinge (the plate's y after the torsional turn)."""
        data = self.data
        z, y = self.hinges
        return data.xmat[self.slider].reshape(3, 3)[:, 0].copy(), data.xaxis[z].copy(), data.xaxis[y].copy()


# --- the settings ---------------------------------------------------------------------------------------


def _same_along_every_axis(values: tuple[float, float, float], name: str) -> np.ndarray:
    """The planar (x, y, phi) impedance entries as six: x on every axis, phi about every axis; x and y are
    equal in the paper (and in every spatial scenario: its [control] sets the joint limits alone)."""
    if values[0] != values[1]:
        raise ValueError(f"control.{name} = {values}: the spatial law takes the same x and y entries")
    return np.array([values[0]] * 3 + [values[2]] * 3, dtype=float)


@dataclass(frozen=True)
class SpatialSettings:
    """Every number of the spatial law, from the scenario (its ``[control]``: the joint limits of Eq. 26)
    and the planar ``[control]`` defaults (the paper's) for the rest. Arrays of six are ``[x, y, z, about
    x, about y, about z]``; the base's are in world axes for the position and the base's own for the
    attitude."""

    dt: float
    base_kp: np.ndarray
    base_kd: np.ndarray
    d0: np.ndarray
    spring_k: np.ndarray
    spring_c: np.ndarray
    control: Control
    impedance_m: np.ndarray
    impedance_b: np.ndarray
    impedance_k: np.ndarray
    joint_limits: tuple[tuple[float, float], ...]
    rate_limit: float
    accel_limit: float
    allocation_weights: np.ndarray

    @classmethod
    def from_scenario(cls, scenario: SpatialScenario) -> SpatialSettings:
        """Eq. 9's gains per axis: the paper's force gains (Kp 5000 N/m on every axis, 1000 N*m/rad about
        every axis; Kd 1000 N*s/m, 500 N*m*s/rad) through D0 = diag(M0, M0, M0, Ixx, Iyy, Izz), the base's
        principal moments (its own axes, which the attitude error and rate are in); ``allocated``'s weights
        of the base's accelerations, the planar default's x on every axis and its attitude's about every
        axis."""
        base, ee = scenario.chaser.base, scenario.chaser.end_effector
        d0 = np.array([base.mass] * 3 + list(base.inertia), dtype=float)
        kp = np.array([PAPER_BASE_KP[0]] * 3 + [PAPER_BASE_KP[2]] * 3) / d0
        kd = np.array([PAPER_BASE_KD[0]] * 3 + [PAPER_BASE_KD[2]] * 3) / d0
        springs = (ee.axial_spring, ee.torsional_spring, ee.tilt_spring)
        control = Control()
        return cls(
            dt=scenario.simulation.control_period, base_kp=kp, base_kd=kd, d0=d0,
            spring_k=np.array([s.stiffness for s in springs]),
            spring_c=np.array([s.damping for s in springs]), control=control,
            impedance_m=_same_along_every_axis(control.impedance_mass, "impedance_mass"),
            impedance_b=_same_along_every_axis(control.impedance_damping, "impedance_damping"),
            impedance_k=_same_along_every_axis(control.impedance_stiffness, "impedance_stiffness"),
            joint_limits=scenario.joint_limits,
            rate_limit=scenario.control.joint_rate_limit,
            accel_limit=scenario.control.joint_acceleration_limit,
            allocation_weights=_same_along_every_axis(control.allocation_weights, "allocation_weights"),
        )  # fmt: skip


# --- the parts ------------------------------------------------------------------------------------------


class SpatialBasePD(SpatialBasePDFields):
    """Eq. 9 in 3-D: the base's wanted acceleration ``Kp e - Kd v`` holding it at its first pose; the
    position error in world axes, the attitude error the rotation vector of ``conj(q) q_d`` in the base's
    axes (the quaternion error), the rates MuJoCo's (world linear, the base's own angular).
    :meth:`wrench_decoupled` is Eq. 12-13, ``D0 a`` per axis, the base taken alone. Its fields are declared
    in :class:`~spacecapture.buffers.SpatialBasePDFields` (the compiled law's layout)."""

    def reset(self, position: np.ndarray, quat: np.ndarray) -> None:
        self.position_d, self.quat_d = np.array(position, dtype=float), np.array(quat, dtype=float)

    def acceleration(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """(6,) from the chaser's ``qpos`` and ``qvel`` (their first 7 and 6 entries: the base's)."""
        error = np.concatenate([self.position_d - qpos[:3], _quat_error(qpos[3:7], self.quat_d)])
        return self.kp * error - self.kd * qvel[:6]

    def wrench_decoupled(self, acceleration: np.ndarray) -> np.ndarray:
        return self.d0 * acceleration


class SpatialEstimator(SpatialEstimatorFields):
    """The planar :class:`~.estimate.Estimator` in 3-D (``allocated``; design rules J, V, B and S,
    :func:`~.design.spatial_estimator`): the target's relative twist (6) low-passed with ``twist_filter``,
    the joints' angles and rates with ``joint_filter`` (first order at the control period,
    :func:`~.estimate.low_pass`; 0: as measured), and with ``held_base`` the base at the pose its PD holds
    in the coordinates the law's kinematics and model read. The base PD reads the measured base. With
    ``contact_twist`` (rule S in 3-D), in contact (the spring-sensed force above ``floor``) the relative
    twist's component along the tool axis is the plate's (:meth:`in_contact`). Its fields are declared in
    :class:`~spacecapture.buffers.SpatialEstimatorFields` (the compiled law's layout; ``estimator_*`` in
    ``spatial_capture.c``)."""

    @classmethod
    def from_control(cls, control: Control, n_links: int, floor: float) -> SpatialEstimator:
        return cls(control.relative_twist_filter or 0.0, control.joint_filter or 0.0,
                   bool(control.held_base_kinematics), bool(control.contact_twist), floor,
                   joint_angles=np.zeros(n_links), joint_rates=np.zeros(n_links))  # fmt: skip

    def reset(self, first: SpatialMeasurement) -> None:
        """From the first measurement: the filters start at the measured values."""
        lay = first.layout
        self.delivered = first.delivered
        self.twist = first.relative_twist()
        self.joint_angles, self.joint_rates = first.qpos[lay.joints_q].copy(), first.qvel[lay.joints_v].copy()

    def filtered(self, dt: float, twist: np.ndarray) -> np.ndarray:
        """The relative twist (6,), low-passed where ``twist_filter`` > 0; as measured otherwise."""
        if self.twist_filter <= 0:
            return twist
        self.twist = low_pass(self.twist, twist, dt, self.twist_filter)
        return self.twist

    def in_contact(self, twist: np.ndarray, plate: np.ndarray, tool: np.ndarray, force: float,
                   floor: float) -> np.ndarray:  # fmt: skip
        """Rule S in 3-D, along the contact normal: while the spring-sensed ``force`` is above ``floor`` (and
        ``contact_twist``), ``twist`` (6,) with its velocity's component along ``tool`` (the tool axis, the
        normal the axial spring senses) replaced by the plate's, ``plate`` (3,) the face's velocity relative
        to the base from the joints and springs: the plate moves with the target along the normal while it
        touches it, sensed without the navigation's error and delay. Across the face and the angular
        velocity stay the navigation's (the plate may slide and turn on the target)."""
        if not self.contact_twist or force <= floor:
            return twist
        out = np.array(twist, dtype=float)
        out[:3] += tool * (float(tool @ plate) - float(tool @ out[:3]))
        return out

    def estimated(self, dt: float, m: SpatialMeasurement, position: np.ndarray,
                  quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """The chaser's ``qpos`` and ``qvel`` the law works with: the joints low-passed, and with
        ``held_base`` the base at the held ``position`` and ``quat``; the measured ones otherwise."""
        q, qd = m.qpos, m.qvel
        if self.joint_filter <= 0 and not self.held_base:
            return q, qd
        q, qd, lay = q.copy(), qd.copy(), m.layout
        if self.joint_filter > 0:
            self.joint_angles = low_pass(self.joint_angles, q[lay.joints_q], dt, self.joint_filter)
            self.joint_rates = low_pass(self.joint_rates, qd[lay.joints_v], dt, self.joint_filter)
            q[lay.joints_q], qd[lay.joints_v] = self.joint_angles, self.joint_rates
        if self.held_base:
            q[:3], q[3:7] = position, quat
        return q, qd


class SpatialSpringSensor(SpatialSensorFields):
    """Eq. 1-2 in 3-D, no force sensor: with the slider and the plate light against the target, the axial
    spring carries the contact force along the tool axis, the plate's hinges the contact moment about their
    axes. The target's wrench on the end-effector, world axes, at the face: ``[s_a a, T_z h_z + T_y h_y]``
    with ``s = k offset + c rate`` of each spring (the axial one compressive when < 0). Its fields:
    :class:`~spacecapture.buffers.SpatialSensorFields`."""

    def wrench(self, offsets: np.ndarray, rates: np.ndarray,
               axes: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:  # fmt: skip
        s = self.k * offsets + self.c * rates
        tool, hinge_z, hinge_y = axes
        return np.concatenate([s[0] * tool, s[1] * hinge_z + s[2] * hinge_y])


class SpatialReference(SpatialReferenceFields):
    """Eq. 23 and 25 in 3-D, per sample: while the relative speed is at least eps, ``x_ed <- xi x_e + (1 -
    xi) x_ed + G(v_ct)`` with G along the relative velocity (Eq. 22: the impact direction), of magnitude
    :func:`~.reference.shift`; the attitude likewise, keyed on the relative angular velocity and along it.
    Its fields: :class:`~spacecapture.buffers.SpatialReferenceFields`."""

    def reset(self, pose: np.ndarray) -> None:
        self.value = np.array(pose, dtype=float)

    def update(self, pose: np.ndarray, relative: np.ndarray) -> np.ndarray:
        xi, ref = self.xi, self.value
        for part in (slice(0, 3), slice(3, 6)):
            v = relative[part]
            speed = math.sqrt(float(v @ v))
            g = shift(speed, self.lam, self.eps) / speed if speed > 0 else 0.0
            ref[part] = xi * pose[part] + (1 - xi) * ref[part] + g * v
        return ref


class SpatialAdmittance(SpatialAdmittanceFields):
    """Eq. 15 per task coordinate, ``Mc Xc_ddot + Bc Xc_dot + Kc (Xc - X_ed) = F_ext``, integrated at the
    control period (semi-implicit Euler), as the planar :class:`~.impedance.Admittance`. Its fields:
    :class:`~spacecapture.buffers.SpatialAdmittanceFields`."""

    def reset(self, pose: np.ndarray) -> None:
        self.pose, self.rate = np.array(pose, dtype=float), np.zeros(6)

    def step(self, dt: float, reference: np.ndarray, wrench: np.ndarray) -> None:
        accel = (wrench - self.b * self.rate - self.k * (self.pose - reference)) / self.m
        self.rate = self.rate + accel * dt
        self.pose = self.pose + self.rate * dt


def _bounds(values: np.ndarray | None, size: int) -> np.ndarray:
    """An actuator's bounds as the allocation's part holds them: < 0 unlimited (None)."""
    if values is None:
        return np.full(size, -1.0)
    return np.broadcast_to(np.asarray(values, dtype=float), (size,))


def _given(bounds: np.ndarray) -> tuple[float, ...] | None:
    return None if bool(np.all(bounds < 0)) else tuple(float(v) for v in bounds)


class SpatialAllocation(SpatialAllocationFields):
    """``allocated``'s allocation in 3-D (:mod:`.allocation`): each sample, the accelerations of the six base
    rows and the N joints nearest the wanted ones (weights ``weights`` of the base's six, above the joints'
    1) whose generalized force ``u = H_aa a + C_a - J_a^T F_e`` the actuators can give (per axis of the
    base's frame, turned into world axes at the sample's attitude, and per joint) with Eq. 26's ``a_max`` as
    constraints; the levels ``MET``, ``RELAXED`` and ``FALLBACK`` as in the plane, the samples at the last two
    counted. Its fields: :class:`~spacecapture.buffers.SpatialAllocationFields` (the bounds, < 0
    unlimited)."""

    @classmethod
    def of(cls, weights: np.ndarray, effort: float, actuators: SpatialActuatorLimits,
           n_joints: int) -> SpatialAllocation:  # fmt: skip
        return cls(weights=weights, effort=effort, force=_bounds(actuators.force, 3),
                   torque=_bounds(actuators.torque, 3),
                   joint_torques=_bounds(actuators.joint_torque, n_joints))  # fmt: skip

    @property
    def actuators(self) -> SpatialActuatorLimits:
        """The plant's limits these bounds are."""
        return SpatialActuatorLimits(_given(self.force), _given(self.torque), _given(self.joint_torques))

    def __call__(self, M: np.ndarray, h: np.ndarray, wanted: np.ndarray, quat: np.ndarray,
                 a_max: float) -> tuple[np.ndarray, np.ndarray, int]:  # fmt: skip
        """``(a, u, level)`` for ``M = H_aa``, ``h = C_a - J_a^T F_e``, the wanted accelerations (6 + N,),
        the base's quaternion ``[w, x, y, z]`` and Eq. 26's bound ``a_max``."""
        weights = np.concatenate([self.weights, np.ones(len(wanted) - 6)])
        limits = SpatialLimits(self.actuators, quat_rotation(quat))
        a, u, level = allocate(M, h, wanted, weights, self.effort, limits, a_max)
        self.relaxed += level == RELAXED
        self.fallback += level == FALLBACK
        return a, u, level


# --- the strategies -------------------------------------------------------------------------------------


class SpatialCapture:
    """The capture of Section 3 in 3-D, the planar :class:`~.strategies.ImpedanceCapture` part for part;
    the same three choices tell the strategies apart (``base_law``: coupled or decoupled; ``jacobian``:
    generalized or fixed-base; ``torques``: coupled or arm). Its command: the base wrench (6,), ``[Fx, Fy,
    Fz]`` in world axes and the torque in the base's own axes (thrusters and wheels fixed to it, MuJoCo's
    free joint), and the joint torques (N,)."""

    base_law: BaseLaw = BaseLaw.COUPLED
    jacobian: Jacobian = Jacobian.GENERALIZED
    torques: Torques = Torques.COUPLED
    #: True: the compiled law (one C call per sample, ``spatial_capture.c``) where it is built for the
    #: strategy and a compiler is found; False: the Python reference; None: as the run's implementation
    #: says. The two agree from the same state to what rounding allows (tests/test_spatial_compiled.py).
    compiled: bool | None = None

    def reset(self, scenario: SpatialScenario, first: SpatialMeasurement) -> None:
        self.dyn = SpatialModel(scenario)
        self.settings = s = self._settings(scenario, first)
        c = s.control
        self.layout = self.dyn.layout
        self.sensor = SpatialSpringSensor(s.spring_k, s.spring_c)
        self.base = SpatialBasePD(s.base_kp, s.base_kd, s.d0)
        self.reference = SpatialReference(c.xi, c.lam, c.eps)
        # rule S's floor: the tenth of the first impact's threshold, as the planar law without rule L's
        self.estimator = SpatialEstimator.from_control(c, scenario.chaser.n_links,
                                                       CONTACT_LEFT * c.contact_threshold)  # fmt: skip
        self.admittance = SpatialAdmittance(s.impedance_m, s.impedance_b, s.impedance_k)
        lo, hi = (np.array(side) for side in zip(*s.joint_limits, strict=True))
        self.joints = JointCommand(lo=lo, hi=hi, rate_limit=s.rate_limit, accel_limit=s.accel_limit,
                                   ik_gain=c.ik_gain, tau=c.command_time_constant)  # fmt: skip
        n = self.layout.n_links
        self.channels = {
            "ee_ref": Channel(SPATIAL_TASK, SPATIAL_TASK_UNITS),
            "joint_acceleration": Channel(tuple(f"th{i}" for i in range(1, n + 1)), ("rad/s^2",) * n),
        }
        self.ee_ref, self.joint_acceleration = np.full(6, np.nan), np.zeros(n)
        #: ``allocated``'s allocation (every strategy has the part, as the compiled law's buffers do;
        #: only ``allocated`` calls it)
        self.allocation = SpatialAllocation.of(
            s.allocation_weights, c.allocation_effort, SpatialActuatorLimits.from_scenario(scenario), n
        )
        if self.base_law == BaseLaw.ALLOCATED:
            self.channels["allocation_level"] = Channel(("allocation_level",), ("",))
            self.allocation_level = np.zeros(1)
        q = first.qpos
        self.estimator.reset(first)
        self.base.reset(q[:3], q[3:7])
        self.joints.reset(q[self.layout.joints_q])
        # the attitude's origin: the face's first attitude with the springs at rest (the pose the arm
        # commands); every attitude of the task is a rotation vector from it, in world axes
        position, self._R0 = self.dyn.face_at(self._rigid(q))
        self.admittance.reset(np.concatenate([position, np.zeros(3)]))
        self.reference.reset(self._pose(*self.dyn.face_at(q)))
        c = s.control
        #: The law's own settings as the compiled law reads them (SPATIAL_LAW's part ``law``).
        self.law = SpatialSettingsFields(
            dt=s.dt, base_law=self.base_law, jacobian=self.jacobian, torques=self.torques,
            joint_kp=c.joint_kp, joint_kd=c.joint_kd, origin=self._R0.reshape(-1),
            slider=float(self.dyn.slider), hinges=np.array(self.dyn.hinges, dtype=float),
        )  # fmt: skip
        self._law = self._compiled_law()

    def _compiled_law(self) -> SpatialCompiledLaw | None:
        """The law in C (:class:`~.compiled.SpatialCompiledLaw`), its own settings the part ``law``, its
        estimator the part ``estimator`` (a sensed run's: the relative twist as delivered, rules J, V, B
        and S), unless the Python reference is asked for or no compiler is found: None, the Python
        reference runs."""
        if self.compiled is False:
            return None
        engine = SpatialEngine(self.dyn.model, self.layout.n_links)
        return SpatialCompiledLaw(self, engine) if engine.available else None

    def law_in_c(self) -> LawInC | None:
        """The compiled law for the loop in C (None: the Python reference runs)."""
        return None if self._law is None else self._law.in_c(self)

    def finish(self) -> None:
        """After a run whose samples ran in C: the parts' state and the channels as C left them."""
        if self._law is not None:
            self._law.finish(self)

    def _settings(self, scenario: SpatialScenario, first: SpatialMeasurement) -> SpatialSettings:
        """The paper's settings; ``allocated``'s estimator and Eq. 25's threshold by rules J, V, B, S and E
        (:func:`~.design.spatial_estimator`; ``self.estimator_rules``, recorded where ``[sensing]`` gives
        the law a navigation), and its base gains by rule H (:func:`~.design.spatial_hold`) from the mass
        matrix at the first state, where the base's force and torque are bounded (``self.hold``: those
        gains, or None)."""
        settings = SpatialSettings.from_scenario(scenario)
        self.hold: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self.estimator_rules: dict[str, Any] = {}
        if self.base_law == BaseLaw.ALLOCATED:
            paper = (settings.base_kp, settings.base_kd)
            self.hold = spatial_hold(scenario, self.dyn.terms(first.qpos, first.qvel)[0], paper)
            rules = spatial_estimator(scenario, settings.control)
            control = settings.control.model_copy(update=rules)
            settings = dataclasses.replace(settings, control=control)
            self.estimator_rules = rules if scenario.sensing.active else {}
        if self.hold is None:
            return settings
        kp, kd = (np.array(gains) for gains in self.hold)
        return dataclasses.replace(settings, base_kp=kp, base_kd=kd)

    def _rigid(self, qpos: np.ndarray) -> np.ndarray:
        rigid = qpos.copy()
        rigid[self.layout.springs_q] = 0.0
        return rigid

    def _pose(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """The task pose (6,): the face's centre and its attitude as the rotation vector from the first."""
        return np.concatenate([position, rotation_vector(rotation @ self._R0.T)])

    def __call__(self, t: float, m: SpatialMeasurement) -> Command:
        if self._law is not None:
            return self._law(self, m)
        return self.reference_sample(t, m)

    def reference_sample(self, t: float, m: SpatialMeasurement) -> Command:
        """One sample of the law in Python: the reference the compiled law is checked against."""
        lay, dt, dyn = self.layout, self.settings.dt, self.dyn
        q, qd = self.estimator.estimated(dt, m, self.base.position_d, self.base.quat_d)
        H, C, J, Jg = dyn.terms(q, qd)
        pose = self._pose(*dyn.face())
        springs_q, springs_v = q[lay.springs_q], qd[lay.springs_v]
        axes = dyn.spring_axes()
        wrench = self.sensor.wrench(springs_q, springs_v, axes)

        # the reference (Eq. 23, 25) keyed on the target's twist relative to the base (as filtered; in
        # contact, along the normal, the plate's: rule S), then the admittance (Eq. 15) under the wrench
        relative = self.estimator.filtered(dt, m.relative_twist())
        force = math.sqrt(float(wrench[:3] @ wrench[:3]))
        est = self.estimator
        relative = est.in_contact(relative, J[:3] @ qd - qd[:3], axes[0], force, est.floor)
        self.ee_ref = self.reference.update(pose, relative).copy()
        self.admittance.step(dt, self.ee_ref, wrench)

        # the joint command (Eq. 24, 26): the commanded pose's error, springs at rest, through the
        # strategy's Jacobian of the current state
        commanded = self._rigid(q)
        commanded[lay.joints_q] = self.joints.angles
        position, rotation = dyn.face_at(commanded)
        wanted = _rotation_of(self.admittance.pose[3:]) @ self._R0
        error = np.concatenate([self.admittance.pose[:3] - position, rotation_vector(wanted @ rotation.T)])
        jacobian = Jg if self.jacobian == Jacobian.GENERALIZED else J[:, lay.joints_v]
        self.joints.step(dt, jacobian, error, self.admittance.rate)

        # accelerations wanted of the base (Eq. 9) and of the joints (tracking, bounded by Eq. 26)
        cmd, control = self.joints, self.settings.control
        joint_acc = (cmd.accels + control.joint_kd * (cmd.rates - qd[lay.joints_v])
                     + control.joint_kp * (cmd.angles - q[lay.joints_q]))  # fmt: skip
        a_max = cmd.accel_limit
        joint_acc = self.joint_acceleration = np.minimum(np.maximum(joint_acc, -a_max), a_max)
        base_acc = self.base.acceleration(m.qpos, m.qvel)  # the measured base (the estimator's for the arm)
        if self.base_law == BaseLaw.ALLOCATED:
            wanted = np.concatenate([base_acc, joint_acc])
            return self._allocated(H, C, J, wanted, wrench, m.qpos[3:7])
        return self._torques(H, C, J, base_acc, joint_acc, wrench)

    def _allocated(self, H: np.ndarray, C: np.ndarray, J: np.ndarray, wanted: np.ndarray, wrench: np.ndarray,
                   quat: np.ndarray) -> Command:  # fmt: skip
        """``allocated``: the wanted accelerations (6 + N,) realized by the allocation (Eq. 10-14's actuated
        rows within the actuator limits and Eq. 26), the base's attitude ``quat`` placing its axes."""
        a = slice(0, self.layout.joints_v.stop)
        accelerations, u, level = self.allocation(
            H[a, a], C[a] - J[:, a].T @ wrench, wanted, quat, self.joints.accel_limit
        )
        self.joint_acceleration = accelerations[6:]
        self.allocation_level = np.array([float(level)])
        return Command(np.ascontiguousarray(u[:6]), np.ascontiguousarray(u[6:]))

    def _torques(self, H: np.ndarray, C: np.ndarray, J: np.ndarray, base_acc: np.ndarray,
                 joint_acc: np.ndarray, wrench: np.ndarray) -> Command:  # fmt: skip
        """The base wrench and joint torques that realize the wanted accelerations: the coupled model's
        actuated rows ``H_aa a + C_a - J_a^T F_e`` (Eq. 10-14) or the arm's own and D0 a (Eq. 12-13)."""
        b, j = slice(0, 6), self.layout.joints_v
        a = slice(0, j.stop)
        if self.torques == Torques.COUPLED or self.base_law == BaseLaw.COUPLED:
            u = H[a, a] @ np.concatenate([base_acc, joint_acc]) + C[a] - J[:, a].T @ wrench
        if self.torques == Torques.COUPLED:
            tau = u[j]
        else:
            tau = H[j, j] @ joint_acc + C[j] - J[:, j].T @ wrench
        base = u[b] if self.base_law == BaseLaw.COUPLED else self.base.wrench_decoupled(base_acc)
        return Command(np.ascontiguousarray(base), np.ascontiguousarray(tau))

    def result_metadata(self) -> dict[str, Any]:
        """The model and implementation; for ``allocated``, ``allocation``: the samples at which Eq. 26 gave
        way (``relaxed``, level 1) and those commanded by the fallback (``fallback``, level 2); ``design``:
        rule H's base gains (acceleration gains, ``[x, y, z, about x, about y, about z]``) where it gave
        them, and rules J, V, B, S and E's settings where ``[sensing]`` gives the law a navigation (without
        it they are the paper's: no filter, the measured base, eps 1 cm/s), each with its rule."""
        implementation = "python" if self._law is None else "c"
        recorded: dict[str, Any] = {"controller_model": "engine", "implementation": implementation}
        if self.base_law == BaseLaw.ALLOCATED:
            counts = self.allocation
            recorded["allocation"] = {"relaxed": int(counts.relaxed), "fallback": int(counts.fallback)}
        settings: dict[str, Any] = {}
        if self.hold is not None:
            settings = {"base_kp": list(self.hold[0]), "base_kd": list(self.hold[1])}
        settings.update(self.estimator_rules)
        if settings:
            recorded["design"] = {"settings": settings, "rules": {key: RULES[key] for key in settings}}
        return recorded


class SpatialNone:
    """No control at all: a free-floating chaser with a passive end-effector."""

    channels: dict[str, Channel] = {}

    def reset(self, scenario: SpatialScenario, first: SpatialMeasurement) -> None:
        n = scenario.chaser.n_links
        self._command = Command(np.zeros(6), np.zeros(n))

    def __call__(self, t: float, m: SpatialMeasurement) -> Command:
        return self._command

    def result_metadata(self) -> dict[str, Any]:
        return {}


def _capture(name: str, base_law: BaseLaw, jacobian: Jacobian, torques: Torques, doc: str) -> type:
    return type(f"Spatial{name.title().replace('_', '')}", (SpatialCapture,),
                {"base_law": base_law, "jacobian": jacobian, "torques": torques, "__doc__": doc})  # fmt: skip


#: The strategies built in 3-D, by name: what each is (the planar strategy of the same name, in 3-D).
SPATIAL_STRATEGIES: dict[str, type] = {
    "none": SpatialNone,
    "combined": _capture("combined", BaseLaw.COUPLED, Jacobian.GENERALIZED, Torques.COUPLED,
                         "The paper's PD-impedance combined control in 3-D (Eq. 9-26)."),
    "independent": _capture("independent", BaseLaw.DECOUPLED, Jacobian.GENERALIZED, Torques.ARM,
                            "The paper's PD and impedance control independently, in 3-D."),
    "fixed_base": _capture("fixed_base", BaseLaw.DECOUPLED, Jacobian.FIXED_BASE, Torques.ARM,
                           "The base PD alone and a fixed-base arm's impedance control, in 3-D."),
    "allocated": _capture("allocated", BaseLaw.ALLOCATED, Jacobian.GENERALIZED, Torques.ALLOCATED,
                          "combined's reference, admittance and joint command, its accelerations realized "
                          "within the actuator limits and Eq. 26 by the allocation (SpatialAllocation)."),
}  # fmt: skip

#: What a strategy not built in 3-D says.
NOT_BUILT_STRATEGY = ("the spatial law is built for {built} (issue 30: the Python reference); strategy "
                      "{name!r} takes planar scenarios only")  # fmt: skip


def make_spatial_controller(strategy: str) -> Any:
    """A fresh spatial controller of a strategy built in 3-D; :class:`ScenarioError` in one line otherwise."""
    from ..errors import ScenarioError

    if not isinstance(strategy, str) or strategy not in SPATIAL_STRATEGIES:
        built = ", ".join(SPATIAL_STRATEGIES)
        raise ScenarioError(NOT_BUILT_STRATEGY.format(built=built, name=strategy))
    return SPATIAL_STRATEGIES[strategy]()
