"""The strategies of Section 4.3 and two variants: ``combined`` (the paper's PD-impedance method),
``independent`` (the paper's comparison), ``fixed_base`` and ``combined_jm``."""

from __future__ import annotations

import numpy as np

from ..interface import Channel, Command, Measurement
from ..layout import TASK_COORDINATES, TASK_UNITS
from ..model import ChaserDynamics
from ..scenario import Scenario
from .base_pd import BasePD
from .compiled import CompiledLaw, LawInC, compiled_control_enabled
from .estimate import SpringSensor
from .impedance import Admittance
from .joints import JointCommand, matvec
from .reference import ReferenceTrajectory
from .registry import register_strategy

__all__ = [
    "STRATEGY_TABLE",
    "CombinedJmStrategy",
    "CombinedStrategy",
    "FixedBaseStrategy",
    "ImpedanceCapture",
    "IndependentStrategy",
]

#: What each of the three choices of an impedance-capture strategy means, for its table entry.
_BASE_LAW = {
    "coupled": "coupled computed torque through the full model, Eq. 10-14 (the arm's reaction and the "
    "contact cancelled)",
    "decoupled": "D0 times the PD acceleration, Eq. 12-13 (the arm ignored)",
}
_JACOBIAN = {
    "generalized": "generalized J_g (free-floating base, zero momentum), Eq. 24",
    "fixed_base": "fixed-base J_m (the base held still)",
}
_TORQUES = {
    "coupled": "joint rows of the coupled model: inertia and bias of base and arm together, the PD base "
    "acceleration and the spring-sensed contact wrench",
    "arm": "the arm's own inertia and bias and the spring-sensed contact wrench, the base's motion ignored",
}


class ImpedanceCapture:
    """The capture of Section 3: spring sensing, the reference trajectory, the admittance, the joint
    command and its tracking loop, shared by every strategy of this module. Three choices tell them apart:

    ``base_law``
        "coupled": the base wrench realizes the PD acceleration through the coupled model (Eq. 10-14);
        "decoupled": ``F_b = D0 a`` with D0 = diag(M0, M0, J0) (Eq. 12-13).
    ``jacobian``
        "generalized": the end-effector motion maps to the joints through J_g (Eq. 24);
        "fixed_base": through the fixed-base J_m.
    ``torques``
        "coupled": ``tau`` from the joint rows of ``H_aa [a_base; a_joints] + C_a - J_a^T F_e``;
        "arm": ``tau = H_jj a_joints + C_j - J_j^T F_e``, the base's motion ignored.
    """

    base_law: str = "coupled"
    jacobian: str = "generalized"
    torques: str = "coupled"
    #: True: the compiled law (one C call per sample) where the model is compiled; False: the Python
    #: reference; None: compiled unless ``SPACECAPTURE_CONTROL=python``. The two give the same commands
    #: to rounding (tests/test_compiled.py).
    compiled: bool | None = None
    channels = {"ee_ref": Channel(TASK_COORDINATES, TASK_UNITS)}

    def reset(self, scenario: Scenario, first: Measurement) -> None:
        ctrl, chaser = scenario.control, scenario.chaser
        N = chaser.n_links
        self.dt = scenario.simulation.control_period
        self.dyn = ChaserDynamics(chaser)
        self.sensor = SpringSensor(chaser)
        self.reference = ReferenceTrajectory(ctrl.xi, ctrl.lam, ctrl.eps)
        self.admittance = Admittance(ctrl.impedance_mass, ctrl.impedance_damping, ctrl.impedance_stiffness)
        self.joints = JointCommand(
            np.array(ctrl.joint_angle_limits),
            ctrl.joint_rate_limit,
            ctrl.joint_acceleration_limit,
            ctrl.ik_gain,
            ctrl.command_time_constant,
        )
        assert ctrl.base_kp is not None and ctrl.base_kd is not None  # resolved by the Scenario
        self.base = BasePD(ctrl.base_kp, ctrl.base_kd, chaser.base.mass, chaser.base.inertia)
        self.kp, self.kd = ctrl.joint_kp, ctrl.joint_kd
        self.layout = self.dyn.layout
        self._joints = self.layout.joints
        names = self.layout.joint_names
        self.channels = {**type(self).channels, "joint_acceleration": Channel(names, ("rad/s^2",) * N)}
        self.ee_ref = np.full(3, np.nan)
        self.joint_acceleration = np.zeros(N)
        self._start(first)
        self._law: CompiledLaw | None = None
        if self.compiled if self.compiled is not None else compiled_control_enabled():
            law = CompiledLaw(self)
            self._law = law if law.available else None

    def _rigid(self, q: np.ndarray) -> np.ndarray:
        """The chaser with its springs at rest: the pose the arm commands."""
        rigid = q.copy()
        rigid[self.layout.springs] = 0.0
        return rigid

    def _start(self, m: Measurement) -> None:
        q = m.q
        self.base.reset(m.base_pose)
        self.joints.reset(m.joint_angles)
        self.admittance.reset(self.dyn.ee_pose(self._rigid(q)))
        self.reference.reset(self.dyn.ee_pose(q))

    def __call__(self, t: float, m: Measurement) -> Command:
        if self._law is not None:
            return self._law(self, m)
        return self.reference_step(m)

    def law_in_c(self) -> LawInC | None:
        """The compiled law for the loop in C (None: the Python reference is asked for, or no compiler)."""
        return None if self._law is None else self._law.in_c(self)

    def finish(self) -> None:
        """After a run in C: the channels of the last sample."""
        if self._law is not None:
            self._law.finish(self)

    def reference_step(self, m: Measurement) -> Command:
        """One sample of the control law in Python: the reference the compiled path is checked against."""
        dt, dyn = self.dt, self.dyn
        q, qd = m.q, m.qd
        H, C, J, Jg = dyn.terms(q, qd)
        pose = dyn.ee_pose(q)
        wrench = self.sensor.wrench(m.spring_offsets, m.spring_rates, pose[2] - q[self.layout.torsional])

        # the reference (Eq. 23, 25) keyed on the target's velocity relative to the chaser base
        relative = m.target_twist
        self.ee_ref = self.reference.update(pose, relative[:2], relative[2]).copy()
        self.admittance.step(dt, self.ee_ref, wrench)

        # joint command (Eq. 24, 26): inverse kinematics of the commanded pose, springs at rest, through
        # the strategy's Jacobian (generalized or fixed-base) of the current state
        commanded = q.copy()
        commanded[self._joints] = self.joints.angles
        commanded[self.layout.springs] = 0.0
        error = self.admittance.pose - dyn.ee_pose(commanded)
        error[2] = (error[2] + np.pi) % (2 * np.pi) - np.pi
        jacobian = Jg if self.jacobian == "generalized" else J[:, self._joints]
        self.joints.step(dt, jacobian, error, self.admittance.rate)

        # accelerations wanted of the base (Eq. 9) and of the joints (tracking the command); Eq. 26 bounds
        # the whole joint acceleration asked of the plant, the feedback included, not only the command's
        cmd = self.joints
        joint_acc = (
            cmd.accels + self.kd * (cmd.rates - m.joint_rates) + self.kp * (cmd.angles - m.joint_angles)
        )
        a_max = cmd.accel_limit
        joint_acc = self.joint_acceleration = np.minimum(np.maximum(joint_acc, -a_max), a_max)
        base_acc = self.base.acceleration(m.base_pose, m.base_twist)
        return self._torques(H, C, J, base_acc, joint_acc, wrench)

    def _torques(self, H, C, J, base_acc, joint_acc, wrench) -> Command:
        """The base wrench and joint torques that realize the wanted accelerations (the three choices)."""
        lay = self.layout
        a, b, j = lay.actuated, lay.base, lay.joints
        if self.torques == "coupled" or self.base_law == "coupled":
            u = matvec(H[a, a], np.concatenate([base_acc, joint_acc])) + C[a] - matvec(J[:, a].T, wrench)
        if self.torques == "coupled":
            tau = u[j]
        else:
            tau = matvec(H[j, j], joint_acc) + C[j] - matvec(J[:, j].T, wrench)
        base = u[b] if self.base_law == "coupled" else self.base.wrench_decoupled(base_acc)
        return Command(base, tau)

    @classmethod
    def table_entry(cls) -> dict[str, str]:
        """What the three choices mean, in words."""
        return {
            "base_law": _BASE_LAW[cls.base_law],
            "jacobian": _JACOBIAN[cls.jacobian],
            "compensates": _TORQUES[cls.torques],
        }


def _strategy(name: str, base_law: str, jacobian: str, torques: str, doc: str) -> type[ImpedanceCapture]:
    cls: type[ImpedanceCapture] = type(
        f"{name.title().replace('_', '')}Strategy",
        (ImpedanceCapture,),
        {"base_law": base_law, "jacobian": jacobian, "torques": torques, "__doc__": doc,
         "__module__": __name__},
    )  # fmt: skip
    cls.describe = cls.table_entry()  # type: ignore[attr-defined]
    register_strategy(name)(cls)
    return cls


CombinedStrategy = _strategy(
    "combined",
    "coupled",
    "generalized",
    "coupled",
    """The paper's PD-impedance
    combined control: the base PD realized through the coupled model (Eq. 10-14), the impedance through
    the generalized Jacobian (Eq. 24).""",
)
IndependentStrategy = _strategy(
    "independent",
    "decoupled",
    "generalized",
    "arm",
    """The paper's "PD
    control and impedance control independently": the same impedance law and Jacobian as combined, the base
    wrench from Eq. 12-13 alone (D0 times the PD acceleration, the arm ignored), the joint torques from the
    arm's own model (the base's PD ignored).""",
)
FixedBaseStrategy = _strategy(
    "fixed_base",
    "decoupled",
    "fixed_base",
    "arm",
    """The base PD alone (Eq.
    12-13) and the impedance control of a fixed-base arm (fixed-base Jacobian, the arm's own model): the
    first version's "independent".""",
)
CombinedJmStrategy = _strategy(
    "combined_jm",
    "coupled",
    "fixed_base",
    "coupled",
    """The combined strategy
    with the held-base Jacobian J_m in place of J_g: the kinematics of a base the PD actually holds.""",
)

#: What each strategy of this module does, one row each (``spacecapture strategies --json``).
STRATEGY_TABLE: dict[str, dict[str, str]] = {
    cls_name: cls.table_entry()
    for cls_name, cls in {"combined": CombinedStrategy, "independent": IndependentStrategy,
                          "fixed_base": FixedBaseStrategy, "combined_jm": CombinedJmStrategy}.items()
}  # fmt: skip
