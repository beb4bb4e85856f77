"""What the law makes of the measurements: the contact wrench sensed through the end-effector's springs
(Eq. 1-2, Appendix B) and the estimator (the filters, the held base)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..buffers import EstimatorFields, SensorFields

__all__ = ["Estimator", "SpringSensor", "low_pass"]


def low_pass(filtered: np.ndarray, value: np.ndarray, dt: float, time_constant: float) -> np.ndarray:
    """One sample of a first-order low-pass filter of time constant ``time_constant`` (> 0) discretized at
    ``dt`` (backward Euler): ``y + dt / (T + dt) (u - y)``, the estimator's one filter, planar and spatial."""
    alpha = dt / (time_constant + dt)
    return filtered + alpha * (value - filtered)


class SpringSensor(SensorFields):
    """Contact force and torque from the spring offsets and rates, no force sensor (Section 2.1).

    With the slider and the plate light against the target (quasi-static end-effector), the axial spring
    carries the contact force along the tool axis and the torsional spring the contact moment:
    ``f_e = -(s_as dxs + s_ad dxs_dot)`` (compressive, > 0 when the plate is pushed in; Eq. 1) and
    ``T_e = s_ts ths + s_td ths_dot`` (Eq. 2). Its fields (``k``, ``c``: the axial and torsional springs'
    stiffness and damping) are declared in :class:`~spacecapture.buffers.SensorFields`.
    """

    def force_torque(self, offsets: np.ndarray, rates: np.ndarray) -> tuple[float, float]:
        """(f_e [N], T_e [N*m]) from [dxs, ths] and their rates."""
        f, torque = self.k * offsets + self.c * rates
        return -float(f), float(torque)

    def wrench(self, offsets: np.ndarray, rates: np.ndarray, tool_angle: float) -> np.ndarray:
        """The target's wrench on the end-effector in world axes, [Fx, Fy, Mz], (3,): the compressive force
        pushes back along the tool axis (angle ``tool_angle`` of the slider)."""
        f_e, t_e = self.force_torque(offsets, rates)
        return np.array([-f_e * np.cos(tool_angle), -f_e * np.sin(tool_angle), t_e])


class Estimator(EstimatorFields):
    """The target's relative twist and the chaser's coordinates as the law works with them. Its fields
    (``twist_filter``, ``joint_filter``, ``held_base``, ``contact_twist``; the state ``twist``,
    ``joint_angles``, ``joint_rates``) are declared in :class:`~spacecapture.buffers.EstimatorFields`."""

    def reset(self, m: Any) -> None:
        """From the first measurement: the filters start at the measured values."""
        self.twist = np.array(m.target_twist, dtype=float)
        self.joint_angles = np.array(m.joint_angles, dtype=float)
        self.joint_rates = np.array(m.joint_rates, dtype=float)

    def filtered(self, dt: float, twist: np.ndarray) -> np.ndarray:
        """The target's relative twist, low-passed with ``control.relative_twist_filter`` (first order,
        discretized at the control period ``dt``) when it is > 0; as measured otherwise."""
        if self.twist_filter <= 0:
            return twist
        self.twist = low_pass(self.twist, twist, dt, self.twist_filter)
        return self.twist

    def estimated(self, dt: float, m: Any, held_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The chaser's coordinates and rates the law works with: the joints low-passed with
        ``control.joint_filter`` (first order, discretized at ``dt``) when it is > 0, and with
        ``control.held_base_kinematics`` the base at ``held_pose`` (the pose its PD holds); the
        measurement otherwise. The base PD itself always reads the measured base."""
        q, qd = m.q.copy(), m.qd.copy()
        j = m.layout.joints
        if self.joint_filter > 0:
            angles, rates = self.joint_angles, self.joint_rates
            angles[:] = low_pass(angles, q[j], dt, self.joint_filter)
            rates[:] = low_pass(rates, qd[j], dt, self.joint_filter)
            q[j], qd[j] = angles, rates
        if self.held_base:
            q[m.layout.base] = held_pose
        return q, qd
