"""The contact wrench sensed through the end-effector's springs (Eq. 1-2, Appendix B)."""

from __future__ import annotations

import numpy as np

from ..scenario import Chaser

__all__ = ["SpringSensor"]


class SpringSensor:
    """Contact force and torque from the spring offsets and rates, no force sensor (Section 2.1).

    With the slider and the plate light against the target (quasi-static end-effector), the axial spring
    carries the contact force along the tool axis and the torsional spring the contact moment:
    ``f_e = -(s_as dxs + s_ad dxs_dot)`` (compressive, > 0 when the plate is pushed in; Eq. 1) and
    ``T_e = s_ts ths + s_td ths_dot`` (Eq. 2).
    """

    def __init__(self, chaser: Chaser) -> None:
        ee = chaser.end_effector
        self.k = np.array([ee.axial_spring.stiffness, ee.torsional_spring.stiffness])
        self.c = np.array([ee.axial_spring.damping, ee.torsional_spring.damping])

    def force_torque(self, offsets: np.ndarray, rates: np.ndarray) -> tuple[float, float]:
        """(f_e [N], T_e [N*m]) from [dxs, ths] and their rates."""
        f, torque = self.k * offsets + self.c * rates
        return -float(f), float(torque)

    def wrench(self, offsets: np.ndarray, rates: np.ndarray, tool_angle: float) -> np.ndarray:
        """The target's wrench on the end-effector in world axes, [Fx, Fy, Mz], (3,): the compressive force
        pushes back along the tool axis (angle ``tool_angle`` of the slider)."""
        f_e, t_e = self.force_torque(offsets, rates)
        return np.array([-f_e * np.cos(tool_angle), -f_e * np.sin(tool_angle), t_e])
