"""PD control of the base (Eq. 9, 12-13)."""

from __future__ import annotations

import numpy as np

from ..buffers import BasePDFields

__all__ = ["BasePD"]


class BasePD(BasePDFields):
    """Eq. 9: the desired base acceleration ``Kp (X0d - X0) + Kd (X0d_dot - X0_dot)`` holding the base at its
    initial pose. :meth:`wrench_decoupled` is Eq. 12-13, ``F_b = D0 a`` with D0 = diag(M0, M0, J0), the base
    taken alone; the combined strategy instead passes the acceleration through the coupled model (Eq. 10-14).
    Its fields (``kp``, ``kd``, ``d0``; the state ``pose_d``) are declared in
    :class:`~spacecapture.buffers.BasePDFields`.
    """

    def reset(self, pose: np.ndarray) -> None:
        self.pose_d = np.array(pose, dtype=float)

    def acceleration(self, pose: np.ndarray, twist: np.ndarray) -> np.ndarray:
        return self.kp * (self.pose_d - pose) - self.kd * twist

    def wrench_decoupled(self, acceleration: np.ndarray) -> np.ndarray:
        return self.d0 * acceleration
