"""The allocation of ``allocated``: base wrench and joint torques chosen together within the actuator limits.

Each control sample, the accelerations ``a = [a_base, a_joints]`` of the actuated coordinates are chosen
so that the generalized force that produces them through the model, ``u = M a + h`` (``M = H_aa``,
``h = C_a - J_a^T F_e`` with the spring-sensed contact wrench), is one the thrusters, wheels and joints
can give, and the joint accelerations stay within Eq. 26 (as constraints, not clipping after the fact):

    minimize    sum_i w_i (a_i - a*_i)^2 + rho |u|^2
    subject to  |u_joint k| <= tau_max,k,   |u_torque| <= base_torque,
                n_j . u_force <= base_force cos(pi / 16)   (16 faces inside the circle |F| <= base_force),
                |a_joint k| <= a_max,

with ``a*`` the accelerations the capture wants (the base PD of Eq. 9 and the joint tracking loop) and
``w`` weighting base stillness above joint tracking. What the joints assume about the base is then what
the base actuators deliver: no feed-forward assumes an unsaturated base. Without limits, the solution is
the computed torque of ``combined_jm``.

The solver is Goldfarb and Idnani's dual active-set method for strictly convex quadratic programs (Math.
Programming 27, 1983), written here in NumPy as the readable reference of its C twin in
``impedance_capture.c``; ``tests/test_allocation.py`` checks its solutions against the KKT conditions and
the C against it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FORCE_FACES", "allocation_problem", "solve_qp"]

#: Faces of the polygon inside the base force's circle.
FORCE_FACES = 16
#: A constraint is met when its slack is above -this.
_FEASIBLE = 1e-9


def solve_qp(Q: np.ndarray, c: np.ndarray, A: np.ndarray, b: np.ndarray,
             max_iter: int = 200) -> tuple[np.ndarray, bool]:  # fmt: skip
    """``argmin 1/2 x^T Q x + c^T x`` subject to ``A x >= b`` (Q positive definite), by the dual active-set
    method; returns the solution and whether it is feasible (False: the constraints admit no point, and
    the last iterate is returned)."""
    Qinv = np.linalg.inv(Q)
    x = -Qinv @ c
    active: list[int] = []
    u = np.zeros(0)
    for _ in range(max_iter):
        slack = A @ x - b
        p = int(np.argmin(slack))
        if slack[p] >= -_FEASIBLE:
            return x, True
        u = np.append(u, 0.0)  # the multiplier of p, last
        while True:
            N = A[active].T
            r = np.linalg.solve(N.T @ Qinv @ N, N.T @ Qinv @ A[p]) if active else np.zeros(0)
            z = Qinv @ A[p] - Qinv @ N @ r if active else Qinv @ A[p]
            ratios = [(u[j] / r[j], j) for j in range(len(active)) if r[j] > 0]
            t1, drop = min(ratios) if ratios else (math.inf, -1)
            # the primal step is zero when p's normal lies in the span of the active ones (relative test)
            zn, scale = float(z @ A[p]), float(A[p] @ Qinv @ A[p])
            t2 = -(A[p] @ x - b[p]) / zn if zn > 1e-12 * scale else math.inf
            t = min(t1, t2)
            if math.isinf(t):
                return x, False
            if not math.isinf(t2):
                x = x + t * z
            u[: len(active)] -= t * r
            u[-1] += t
            if t == t2:  # a full step: p joins the active set
                active.append(p)
                break
            active.pop(drop)  # a partial step: the constraint whose multiplier reached zero leaves
            u = np.delete(u, drop)
    return x, False


def allocation_problem(M: np.ndarray, h: np.ndarray, wanted: np.ndarray, weights: np.ndarray, rho: float,
                       limits: tuple[float, float, np.ndarray],
                       a_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The quadratic program of one sample in the accelerations ``a``: ``(Q, c, A, b)`` for
    :func:`solve_qp`. ``limits`` = (base force, base torque, joint torques (N,)); a negative bound is
    unlimited."""
    n = len(wanted)
    Q = 2 * (np.diag(weights) + rho * M.T @ M)
    c = -2 * weights * wanted + 2 * rho * M.T @ h
    rows, bounds = [], []

    def bound(row: np.ndarray, offset: float, limit: float) -> None:  # |row . a + offset| <= limit
        rows.extend([-row, row])
        bounds.extend([offset - limit, -offset - limit])

    force, torque, joints = limits
    if force >= 0:
        inner = force * math.cos(math.pi / FORCE_FACES)
        for k in range(FORCE_FACES):  # n_k . (M a + h)_force <= inner
            angle = 2 * math.pi * k / FORCE_FACES
            normal = math.cos(angle) * M[0] + math.sin(angle) * M[1]
            rows.append(-normal)
            bounds.append(math.cos(angle) * h[0] + math.sin(angle) * h[1] - inner)
    if torque >= 0:
        bound(M[2], h[2], torque)
    for k, limit in enumerate(joints):
        if limit >= 0:
            bound(M[3 + k], h[3 + k], limit)
    for k in range(3, n):  # Eq. 26 on the joint accelerations
        bound(np.eye(n)[k], 0.0, a_max)
    return Q, c, np.array(rows).reshape(-1, n), np.array(bounds)
