"""The strategies of Section 4.3 and two variants: ``combined`` (the paper's PD-impedance method),
``independent`` (the paper's comparison), ``fixed_base`` and ``combined_jm``."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..buffers import BaseLaw, Jacobian, SettingsFields, Torques
from ..interface import Channel, Command, ControllerBase, Measurement
from ..layout import TASK_COORDINATES, TASK_UNITS
from ..model import controller_model, model_kind
from ..scenario import Scenario
from .allocation import AllocationSettings, allocate
from .base_pd import BasePD
from .compiled import CompiledLaw, LawInC
from .design import Design, designed_scenario
from .estimate import Estimator, SpringSensor
from .impedance import Admittance
from .joints import JointCommand
from .profile import CaptureProfile
from .reference import ReferenceTrajectory
from .registry import register_strategy

__all__ = [
    "STRATEGY_TABLE",
    "AllocatedStrategy",
    "CombinedEq14Strategy",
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
    "allocated": "chosen with the joint torques within the actuator limits (a quadratic program per sample)",
    "given_torques": "the base rows of the model given the joint torques and the spring-sensed contact, "
    "Eq. 11-14 (the base wrench that gives the PD acceleration with the arm's torques as they are)",
}
_JACOBIAN = {
    "generalized": "generalized J_g (free-floating base, zero momentum), Eq. 24",
    "fixed_base": "fixed-base J_m (the base held still)",
}
_TORQUES_ALLOCATED = ("allocated with the base wrench: the accelerations nearest the wanted ones whose "
                      "generalized force the actuators can give, Eq. 26 as constraints")  # fmt: skip
_TORQUES = {
    "coupled": "joint rows of the coupled model: inertia and bias of base and arm together, the PD base "
    "acceleration and the spring-sensed contact wrench",
    "arm": "the arm's own inertia and bias and the spring-sensed contact wrench, the base's motion ignored",
    "allocated": _TORQUES_ALLOCATED,
}


class ImpedanceCapture(ControllerBase):
    """The capture of Section 3: spring sensing, the reference trajectory, the admittance, the joint
    command and its tracking loop, shared by every strategy of this module. Three choices tell them apart:

    ``base_law``
        "coupled": the base wrench realizes the PD acceleration through the coupled model (Eq. 10-14);
        "decoupled": ``F_b = D0 a`` with D0 = diag(M0, M0, J0) (Eq. 12-13);
        "given_torques": ``F_b = H_bb a + H_bj a_j + C_b - J_b^T F_e`` with ``a_j`` the joint accelerations
        the joint torques give with that base acceleration (Eq. 11-14 read literally).
    ``jacobian``
        "generalized": the end-effector motion maps to the joints through J_g (Eq. 24);
        "fixed_base": through the fixed-base J_m.
    ``torques``
        "coupled": ``tau`` from the joint rows of ``H_aa [a_base; a_joints] + C_a - J_a^T F_e``;
        "arm": ``tau = H_jj a_joints + C_j - J_j^T F_e``, the base's motion ignored.
    """

    base_law: BaseLaw = BaseLaw.COUPLED
    jacobian: Jacobian = Jacobian.GENERALIZED
    torques: Torques = Torques.COUPLED
    #: True: the compiled law (one C call per sample) where the model is compiled; False: the Python
    #: reference; None: as the run's ``implementation`` says (:func:`~spacecapture.simulate`). The two
    #: agree from the same state to what rounding allows, along captures (tests/test_compiled.py).
    compiled: bool | None = None
    channels = {"ee_ref": Channel(TASK_COORDINATES, TASK_UNITS)}

    def reset(self, scenario: Scenario, first: Measurement) -> None:
        self.dyn = controller_model(scenario)
        #: "symbolic" or "engine": the model control.model resolved to (recorded in the run's metadata).
        self.model_kind = model_kind(scenario)
        #: The settings the design rules gave and the capture plan (``allocated``; control.design).
        self.design: Design | None = None
        if self.base_law == BaseLaw.ALLOCATED:
            scenario, self.design = designed_scenario(scenario, first, self.dyn)
        # the law's parts, each read from the scenario as its declaration in spacecapture/buffers.py says
        # (IMPEDANCE_LAW), the compiled law's buffers packed from them
        choices = {"base_law": self.base_law, "jacobian": self.jacobian, "torques": self.torques}
        self.settings = SettingsFields.from_scenario(scenario, **choices)
        self.sensor = SpringSensor.from_scenario(scenario)
        self.reference = ReferenceTrajectory.from_scenario(scenario)
        self.admittance = Admittance.from_scenario(scenario)
        self.joints = JointCommand.from_scenario(scenario)
        self.base = BasePD.from_scenario(scenario)
        self.estimator = Estimator.from_scenario(scenario)
        self.allocation = AllocationSettings.from_scenario(scenario)
        self.profile = CaptureProfile.from_scenario(scenario)
        N = scenario.chaser.n_links
        self.layout = self.dyn.layout
        self._joints = self.layout.joints
        names = self.layout.joint_names
        self.channels = {**type(self).channels, "joint_acceleration": Channel(names, ("rad/s^2",) * N)}
        if self.base_law == BaseLaw.ALLOCATED:  # the level the allocation reached (control/allocation.py)
            self.channels["allocation_level"] = Channel(("allocation_level",), ("",))
        self.ee_ref = np.full(3, np.nan)
        self.joint_acceleration = np.zeros(N)
        self.allocation_level = np.zeros(1)
        self._start(first)
        self._law: CompiledLaw | None = None
        if self.compiled is not False:
            law = CompiledLaw(self)
            self._law = law if law.available else None

    def _rigid(self, q: np.ndarray) -> np.ndarray:
        """The chaser with its springs at rest: the pose the arm commands."""
        rigid = q.copy()
        rigid[self.layout.springs] = 0.0
        return rigid

    def _start(self, m: Measurement) -> None:
        q = m.q
        self.estimator.reset(m)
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

    def result_metadata(self) -> dict[str, Any]:
        """What the run's metadata records of this controller: ``controller_model``, the model
        ``control.model`` resolved to ("symbolic" or "engine"); ``design``, the settings its design rules
        gave and its capture plan (``allocated``: control.design); for ``allocated``, ``allocation``, the
        samples at which Eq. 26 gave way (``relaxed``, level 1) and those commanded by the fallback
        (``fallback``, level 2; control/allocation.py); where a capture profile was planned, ``profile``,
        whether it flew (:meth:`~.profile.CaptureProfile.flown`)."""
        recorded: dict[str, Any] = {"controller_model": self.model_kind}
        if self.design is not None:
            recorded["design"] = self.design.as_dict()
        if self.profile.budget > 0:
            recorded["profile"] = self.profile.flown()
        if self.base_law == BaseLaw.ALLOCATED:
            relaxed, fallback = int(self.allocation.relaxed), int(self.allocation.fallback)
            recorded["allocation"] = {"relaxed": relaxed, "fallback": fallback}
        return recorded

    def reference_step(self, m: Measurement) -> Command:
        """One sample of the control law in Python: the reference the compiled path is checked against."""
        dt, dyn, est = self.settings.dt, self.dyn, self.estimator
        q, qd = est.estimated(dt, m, self.base.pose_d)
        H, C, J, Jg = dyn.terms(q, qd)
        pose = dyn.ee_pose(q)
        wrench = self.sensor.wrench(m.spring_offsets, m.spring_rates, pose[2] - q[self.layout.torsional])

        # the reference (Eq. 23, 25) keyed on the target's velocity relative to the chaser base, the
        # navigation's; the capture profile's force law, in contact (control.contact_twist), on the
        # plate's, from the joints and springs (it plans at the first contact with the navigation's: the
        # plate has not yet the target's velocity then; fed to Eq. 25 the plate's own velocity would
        # shift the reference ahead of the plate and push it on)
        relative = est.filtered(dt, m.target_twist)
        sensed = relative
        if est.contact_twist and np.hypot(wrench[0], wrench[1]) > self.profile.floor:
            sensed = J @ qd - qd[self.layout.base]
        if self.profile.step(dt, pose, wrench, m.target_pose, relative, self.admittance, self.reference,
                             sensed=sensed):  # fmt: skip
            self.ee_ref = self.reference.value.copy()
        else:
            self.ee_ref = self.reference.update(pose, relative[:2], relative[2]).copy()
            self.admittance.step(dt, self.ee_ref, wrench)

        # joint command (Eq. 24, 26): inverse kinematics of the commanded pose, springs at rest, through
        # the strategy's Jacobian (generalized or fixed-base) of the current state
        commanded = q.copy()
        commanded[self._joints] = self.joints.angles
        commanded[self.layout.springs] = 0.0
        error = self.admittance.pose - dyn.ee_pose(commanded)
        error[2] = (error[2] + np.pi) % (2 * np.pi) - np.pi
        jacobian = Jg if self.settings.jacobian == Jacobian.GENERALIZED else J[:, self._joints]
        self.joints.step(dt, jacobian, error, self.admittance.rate)

        # accelerations wanted of the base (Eq. 9) and of the joints (tracking the command); Eq. 26 bounds
        # the whole joint acceleration asked of the plant, the feedback included, not only the command's
        cmd, kp, kd = self.joints, self.settings.joint_kp, self.settings.joint_kd
        joint_acc = cmd.accels + kd * (cmd.rates - qd[self._joints]) + kp * (cmd.angles - q[self._joints])
        a_max = cmd.accel_limit
        joint_acc = self.joint_acceleration = np.minimum(np.maximum(joint_acc, -a_max), a_max)
        base_acc = self.base.acceleration(m.base_pose, m.base_twist)
        return self._torques(H, C, J, base_acc, joint_acc, wrench)

    def _torques(self, H, C, J, base_acc, joint_acc, wrench) -> Command:
        """The base wrench and joint torques that realize the wanted accelerations (the three choices)."""
        lay, alloc, law = self.layout, self.allocation, self.settings
        a, b, j = lay.actuated, lay.base, lay.joints
        if law.base_law == BaseLaw.ALLOCATED:
            M, h = H[a, a], C[a] - J[:, a].T @ wrench
            wanted = np.concatenate([base_acc, joint_acc])
            weights = np.concatenate([alloc.weights, np.ones(len(joint_acc))])
            accelerations, u, level = allocate(M, h, wanted, weights, alloc.effort, alloc.limits,
                                               self.joints.accel_limit)  # fmt: skip
            self.joint_acceleration = accelerations[j]
            self.allocation_level = np.array([float(level)])
            alloc.count(level)
            return Command(u[b], u[j])
        if law.torques == Torques.COUPLED or law.base_law == BaseLaw.COUPLED:
            u = H[a, a] @ np.concatenate([base_acc, joint_acc]) + C[a] - J[:, a].T @ wrench
        if law.torques == Torques.COUPLED:
            tau = u[j]
        else:
            tau = H[j, j] @ joint_acc + C[j] - J[:, j].T @ wrench
        if law.base_law == BaseLaw.COUPLED:
            base = u[b]
        elif law.base_law == BaseLaw.GIVEN_TORQUES:  # Eq. 11-14: the base rows, given tau and the contact
            a_j = np.linalg.solve(H[j, j], tau + J[:, j].T @ wrench - C[j] - H[j, b] @ base_acc)
            base = H[b, b] @ base_acc + H[b, j] @ a_j + C[b] - J[:, b].T @ wrench
        else:
            base = self.base.wrench_decoupled(base_acc)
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
        {"base_law": BaseLaw(base_law), "jacobian": Jacobian(jacobian), "torques": Torques(torques),
         "__doc__": doc, "__module__": __name__},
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

CombinedEq14Strategy = _strategy(
    "combined_eq14",
    "given_torques",
    "generalized",
    "arm",
    """The paper's Eq. 11-14
    read literally: the joint torques from the impedance and the arm's own model, the base wrench from the
    base rows of the model given those torques and the spring-sensed contact wrench (Eq. 14 solved for
    the wrench that realizes the PD acceleration of Eq. 9).""",
)

AllocatedStrategy = _strategy(
    "allocated",
    "allocated",
    "fixed_base",
    "allocated",
    """A capture for finite actuators:
    each sample, base wrench and joint torques chosen together within the actuator limits, with Eq. 26 as
    constraints, so that the joints assume of the base what its thrusters and wheels deliver; the base's
    stillness weighted above joint tracking (control.allocation_weights); the impedance through J_m.""",
)

#: What each strategy of this module does, one row each (``spacecapture strategies --json``).
STRATEGY_TABLE: dict[str, dict[str, str]] = {
    cls_name: cls.table_entry()
    for cls_name, cls in {"combined": CombinedStrategy, "independent": IndependentStrategy,
                          "fixed_base": FixedBaseStrategy, "combined_jm": CombinedJmStrategy,
                          "combined_eq14": CombinedEq14Strategy, "allocated": AllocatedStrategy}.items()
}  # fmt: skip
