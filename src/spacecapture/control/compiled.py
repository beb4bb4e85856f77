"""The compiled path of the built-in strategies: one call per sample of the control law in C
(``impedance_capture.c``, compiled with the chain's generated code), the same law as the Python reference
of :class:`~spacecapture.control.strategies.ImpedanceCapture`, which stays as the reference and runs where
no compiler is found (or with ``simulate(..., implementation="python")``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..buffers import IMPEDANCE_OUT, IMPEDANCE_PARAMS, IMPEDANCE_STATE
from ..interface import Command, Measurement

__all__ = ["BASE_LAW_CODES", "CompiledLaw", "LawInC"]


@dataclass(frozen=True)
class LawInC:
    """A controller's law for the loop in C (``plant/stepper.c``), which then calls it at every control
    sample without Python: ``function(q, qd, rel, p, cp, mem, out)`` with ``q``, ``qd`` the chaser's
    coordinates and rates, ``rel`` the target's pose and twist relative to the base (6,) and ``out`` =
    [base wrench (3), joint torques (N), the declared channels in their order]. ``function`` None: the
    command ``out`` is constant and is held from the start. The buffers are the controller's own (its
    state is ``mem``)."""

    function: int | None
    p: np.ndarray
    cp: np.ndarray
    mem: np.ndarray
    out: np.ndarray

    @classmethod
    def constant(cls, command: Command) -> LawInC:
        empty = np.zeros(0)
        return cls(None, empty, empty, empty, np.concatenate([command.base_wrench, command.joint_torques]))


class CompiledLaw:
    """The control law of one strategy (an ``ImpedanceCapture``) in C, its state packed from the Python
    reference after ``reset``. Parameters, state and outputs travel in the flat float64 buffers declared
    once in :mod:`spacecapture.buffers` (``IMPEDANCE_PARAMS``, ``IMPEDANCE_STATE``, ``IMPEDANCE_OUT``), whose
    named offsets ``impedance_capture.c`` is compiled with."""

    def __init__(self, strategy: Any) -> None:
        s, lay = strategy, strategy.layout
        self.n_links = N = lay.n_links
        adm, ref, cmd, base = s.admittance, s.reference, s.joints, s.base
        self.params = IMPEDANCE_PARAMS.pack(N, {
            "dt": s.dt, "xi": ref.xi, "lam": ref.lam, "eps": ref.eps, "adm_m": adm.m, "adm_b": adm.b,
            "adm_k": adm.k, "spring_k": s.sensor.k, "spring_c": s.sensor.c, "angle_lo": cmd.lo,
            "angle_hi": cmd.hi, "rate_limit": cmd.rate_limit, "accel_limit": cmd.accel_limit,
            "ik_gain": cmd.ik_gain, "tau": cmd.tau, "joint_kp": s.kp, "joint_kd": s.kd, "base_kp": base.kp,
            "base_kd": base.kd, "d0": base.d0, "base_law": BASE_LAW_CODES[s.base_law],
            "generalized": s.jacobian == "generalized", "torques_coupled": s.torques == "coupled",
            "base_force_limit": s.limits[0], "base_torque_limit": s.limits[1],
            "joint_torque_limit": s.limits[2], "alloc_weights": s.allocation_weights,
            "alloc_rho": s.allocation_effort, "twist_filter": s.twist_filter,
            "joint_filter": s.joint_filter, "held_base": s.held_base, "contact_twist": s.contact_twist,
            "target_mass": s.profile.target_mass, "target_inertia": s.profile.target_inertia,
            "momentum_budget": s.profile.budget,
            "profile_engage": s.profile.engage, "profile_end": s.profile.end,
            "profile_handback": s.profile.handback, "contact_threshold": s.profile.threshold,
            "contact_floor": s.profile.floor,
        })  # fmt: skip
        self.state = IMPEDANCE_STATE.pack(N, _state_of(strategy))
        self.q, self.qd, self.rel = np.zeros(lay.n), np.zeros(lay.n), np.zeros(6)
        self.out = np.zeros(IMPEDANCE_OUT.size(N))
        self._out = IMPEDANCE_OUT.views(self.out, N)
        self._run = s.dyn.bind_compiled(
            "impedance_capture", (self.q, self.qd, self.rel), (self.params, self.state, self.out)
        )

    @property
    def available(self) -> bool:
        return self._run is not None

    def in_c(self, strategy: Any) -> LawInC | None:
        """The law for the loop in C; the strategy's state after a run is synchronized by :meth:`finish`."""
        found = strategy.dyn.compiled_function("impedance_capture")
        if found is None:
            return None
        address, p = found
        # the command and the channels the strategy declares: allocation_level, the buffer's last field,
        # only allocated's (the law writes it only for allocated)
        declared = len(self.out) - (0 if strategy.base_law == "allocated" else 1)
        return LawInC(address, p, self.params, self.state, self.out[:declared])

    def finish(self, strategy: Any) -> None:
        """The strategy as the last sample in C left it: its channels and the state of its parts (the
        reference, the admittance, the joint command, the base PD), as the Python reference would."""
        _set_state(strategy, IMPEDANCE_STATE.views(self.state, self.n_links))
        self._channels(strategy)

    def __call__(self, strategy: Any, m: Measurement) -> Command:
        self.q[:] = m.q
        self.qd[:] = m.qd
        self.rel[:3], self.rel[3:] = m.target_pose, m.target_twist
        self._run()
        self._channels(strategy)
        return Command(self._out["base_wrench"].copy(), self._out["joint_torques"].copy())

    def _channels(self, strategy: Any) -> None:
        """The strategy's declared channels as the last sample left them (copies)."""
        strategy.ee_ref = self._out["ee_ref"].copy()
        strategy.joint_acceleration = self._out["joint_acceleration"].copy()
        strategy.allocation_level = self._out["allocation_level"].copy()
        state = IMPEDANCE_STATE.views(self.state, self.n_links)
        strategy.allocation_counts = np.concatenate([state["alloc_relaxed"], state["alloc_fallback"]])


#: The code of each base law in the parameter buffer.
BASE_LAW_CODES = {"decoupled": 0, "coupled": 1, "given_torques": 2, "allocated": 3}


def _state_of(s: Any) -> dict[str, np.ndarray]:
    """The state of an impedance capture's parts, by the names of ``IMPEDANCE_STATE``."""
    return {"ref": s.reference.value, "adm_pose": s.admittance.pose, "adm_rate": s.admittance.rate,
            "angles": s.joints.angles, "rates": s.joints.rates, "accels": s.joints.accels,
            "base_pose_d": s.base.pose_d, "twist": s.twist, "joint_angles_f": s.joint_estimate[0],
            "joint_rates_f": s.joint_estimate[1], "alloc_relaxed": s.allocation_counts[0],
            "alloc_fallback": s.allocation_counts[1], **s.profile.state()}  # fmt: skip


def _set_state(s: Any, state: dict[str, np.ndarray]) -> None:
    """Set the state of an impedance capture's parts from ``state`` (copies)."""
    s.reference.value = state["ref"].copy()
    s.admittance.pose, s.admittance.rate = state["adm_pose"].copy(), state["adm_rate"].copy()
    s.joints.angles, s.joints.rates = state["angles"].copy(), state["rates"].copy()
    s.joints.accels = state["accels"].copy()
    s.base.pose_d = state["base_pose_d"].copy()
    s.twist = state["twist"].copy()
    s.joint_estimate = (state["joint_angles_f"].copy(), state["joint_rates_f"].copy())
    s.allocation_counts = np.concatenate([state["alloc_relaxed"], state["alloc_fallback"]])
    s.profile.set_state(state)
