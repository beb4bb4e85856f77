"""The compiled path of the built-in strategies: one call per sample of the control law in C
(``impedance_capture.c``, compiled with the chain's generated code), the same law as the Python reference
of :class:`~spacecapture.control.strategies.ImpedanceCapture`, which stays as the reference and runs where
no compiler is found (or with ``SPACECAPTURE_CONTROL=python``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..interface import Command, Measurement

__all__ = ["CompiledLaw", "LawInC", "compiled_control_enabled"]


def compiled_control_enabled() -> bool:
    """False when ``SPACECAPTURE_CONTROL=python`` asks for the Python reference."""
    return os.environ.get("SPACECAPTURE_CONTROL", "compiled") != "python"


@dataclass(frozen=True)
class LawInC:
    """A controller's law for the loop in C (``plant/stepper.c``), which then calls it at every control
    sample without Python: ``function(q, qd, rel, p, cp, mem, out)`` with ``q``, ``qd`` the chaser's
    coordinates and rates, ``rel`` the target's twist relative to the base and ``out`` = [base wrench (3),
    joint torques (N), the declared channels in their order]. ``function`` None: the command ``out`` is
    constant and is held from the start. The buffers are the controller's own (its state is ``mem``)."""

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
    """The control law of one strategy (an ``ImpedanceCapture``) in C, its state copied from the Python
    reference after ``reset``.

    Parameters and state travel in flat float64 buffers whose layout ``impedance_capture.c`` reads.
    """

    def __init__(self, strategy: Any) -> None:
        s, lay = strategy, strategy.layout
        N = lay.n_links
        adm, ref, cmd, base = s.admittance, s.reference, s.joints, s.base
        flags = (s.base_law == "coupled", s.jacobian == "generalized", s.torques == "coupled")
        self.params = np.concatenate([
            [s.dt, ref.xi, ref.lam, ref.eps], adm.m, adm.b, adm.k, s.sensor.k, s.sensor.c, cmd.lo, cmd.hi,
            [cmd.rate_limit, cmd.accel_limit, cmd.ik_gain, cmd.tau, s.kp, s.kd], base.kp, base.kd, base.d0,
            np.array(flags, dtype=float),
        ]).astype(float)  # fmt: skip
        self.state = np.concatenate(
            [ref.value, adm.pose, adm.rate, cmd.angles, cmd.rates, cmd.accels, base.pose_d]
        ).astype(float)
        self.q, self.qd, self.rel = np.zeros(lay.n), np.zeros(lay.n), np.zeros(3)
        self.out = np.zeros(2 * (3 + N))
        self._a = 3 + N
        self._run = s.dyn.bind_compiled(
            "impedance_capture", (self.q, self.qd, self.rel), (self.params, self.state, self.out)
        )

    @property
    def available(self) -> bool:
        return self._run is not None

    def in_c(self, strategy: Any) -> LawInC | None:
        """The law for the loop in C; its outputs after a run are synchronized by :meth:`finish`."""
        found = strategy.dyn.compiled_function("impedance_capture")
        if found is None:
            return None
        address, p = found
        return LawInC(address, p, self.params, self.state, self.out)

    def finish(self, strategy: Any) -> None:
        """The strategy's channels as the last sample in C left them."""
        out, a = self.out, self._a
        strategy.ee_ref = out[a : a + 3].copy()
        strategy.joint_acceleration = out[a + 3 :].copy()

    def __call__(self, strategy: Any, m: Measurement) -> Command:
        self.q[:] = m.q
        self.qd[:] = m.qd
        self.rel[:] = m.target_twist
        self._run()
        out, a = self.out, self._a
        strategy.ee_ref = out[a : a + 3].copy()
        strategy.joint_acceleration = out[a + 3 :].copy()
        return Command(out[:3].copy(), out[3:a].copy())
