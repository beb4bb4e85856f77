"""The end-effector reference trajectory of Eq. 22-23 and 25."""

from __future__ import annotations

import math

import numpy as np

from ..buffers import ReferenceFields

__all__ = ["ReferenceTrajectory", "shift"]


def shift(speed: float, lam: float, eps: float) -> float:
    """Magnitude of G of Eq. 25 for a relative speed: lam (e^|v| - 1) while |v| >= eps, else 0.

    The printed Eq. 25 reads lam e^|v| v/|v|, which jumps by lam (10 cm) when |v| crosses eps and stays
    about lam at every speed; we read the lost term as e^|v| - 1, which grows fast with the speed, as the
    text asks, and vanishes continuously as the relative speed goes to zero (docs/paper-mapping.md).
    """
    # e^|v| overflows a float beyond |v| = 709; no physical speed comes near it, but a diverging run may
    return lam * math.expm1(min(speed, 700.0)) if speed >= eps else 0.0


class ReferenceTrajectory(ReferenceFields):
    """x_ed = xi x_e + G(v_ct) (Eq. 23), applied per sample as a low-pass follow of the end-effector:

    while the relative speed is at least eps, ``x_ed <- xi x_e + (1 - xi) x_ed + G(v_ct)``, so the
    reference follows the end-effector (the impedance stiffness stores nothing, the impedance acts as a
    damper) and leads it by G/xi along the impact direction (Eq. 22); below eps it is held.
    The translation is keyed on the relative linear speed, the attitude on the relative angular speed.

    Its fields (``xi``, ``lam``, ``eps``: Eq. 23 and 25's weight, scale of G [m], threshold [m/s], also
    used in rad/s for the attitude; the state ``value``) are declared in
    :class:`~spacecapture.buffers.ReferenceFields`.
    """

    def reset(self, pose: np.ndarray) -> None:
        self.value = np.array(pose, dtype=float)

    def update(self, pose: np.ndarray, v_ct: np.ndarray, w_ct: float) -> np.ndarray:
        """Advance one sample.

        Parameters
        ----------
        pose : (3,) array
            Measured end-effector pose [x, y, phi] (the contact face).
        v_ct : (2,) array
            Velocity of the target relative to the chaser base [m/s]; G points along it (the impact
            direction), so the reference gives way with the target.
        w_ct : float
            Angular velocity of the target relative to the chaser base [rad/s].
        """
        xi, ref = self.xi, self.value
        speed = math.hypot(v_ct[0], v_ct[1])
        g = shift(speed, self.lam, self.eps) / speed if speed > 0 else 0.0
        ref[:2] = xi * pose[:2] + (1 - xi) * ref[:2] + g * np.asarray(v_ct)
        spin = math.copysign(shift(abs(w_ct), self.lam, self.eps), w_ct)
        ref[2] = xi * pose[2] + (1 - xi) * ref[2] + spin
        return ref
