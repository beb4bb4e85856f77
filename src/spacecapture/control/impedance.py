"""Position-based impedance (admittance) control of the end-effector, Eq. 15-21."""

from __future__ import annotations

import numpy as np

from ..buffers import AdmittanceFields

__all__ = ["Admittance"]


class Admittance(AdmittanceFields):
    """The commanded end-effector pose X_c obeys the target impedance of Eq. 15 under the sensed wrench:

        Mc Xc_ddot + Bc Xc_dot + Kc (Xc - X_ed) = F_ext

    per task coordinate (x, y, phi; diagonal matrices), integrated at the control period (semi-implicit
    Euler). The reference X_ed is a set point, not differentiated: Bc damps the commanded motion itself.
    Its fields (``m``, ``b``, ``k``; the state ``pose``, ``rate``) are declared in
    :class:`~spacecapture.buffers.AdmittanceFields`.
    """

    def reset(self, pose: np.ndarray, rate: np.ndarray | None = None) -> None:
        self.pose = np.array(pose, dtype=float)
        self.rate = np.zeros(3) if rate is None else np.array(rate, dtype=float)

    def step(self, dt: float, reference: np.ndarray, wrench: np.ndarray) -> None:
        accel = (wrench - self.b * self.rate - self.k * (self.pose - reference)) / self.m
        self.rate = self.rate + accel * dt
        self.pose = self.pose + self.rate * dt
