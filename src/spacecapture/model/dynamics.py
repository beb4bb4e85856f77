"""Numeric dynamics of the chaser: the model a controller uses (Eq. 3-8, Appendix A)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..layout import ChainLayout
from ..scenario import Chaser
from .codegen import CompiledChain, load_chain
from .names import parameter_names

__all__ = ["ChainModel", "ChaserDynamics", "parameter_vector"]


def parameter_vector(chaser: Chaser) -> np.ndarray:
    """The physical parameters in the order of :func:`parameter_names` (SI units)."""
    base = chaser.base
    values = [base.mass, base.inertia, base.mount]
    for link in chaser.links:
        values += [link.mass, link.length, link.inertia]
    ee = chaser.end_effector
    for part in (ee.housing, ee.slider, ee.plate):
        values += [part.mass, part.length, part.inertia]
    return np.array(values, dtype=float)


class ChainModel(ABC):
    """What every controllers' model of the chaser shares (:class:`ChaserDynamics`, the symbolic one, and
    :class:`~spacecapture.model.engine.EngineDynamics`, MuJoCo's): the coordinates, the persistent buffers
    the numeric functions fill in place, and everything computed from H, C, J and the springs. A subclass
    binds ``_run_H``, ``_run_C``, ``_run_X``, ``_run_J``, ``_run_A`` and ``_run_terms`` (H, C, J, J_g) to its
    functions on those buffers."""

    _run_H: Callable[[], None]
    _run_C: Callable[[], None]
    _run_X: Callable[[], None]
    _run_J: Callable[[], None]
    _run_A: Callable[[], None]
    _run_terms: Callable[[], None]

    def _chain(self, chaser: Chaser) -> None:
        """The coordinates and the buffers of ``chaser``'s chain, its parameters and its springs."""
        self.chaser = chaser
        self.layout = ChainLayout(chaser.n_links)
        self.n_links = chaser.n_links
        self.n = self.layout.n
        self.coordinate_names: tuple[str, ...] = self.layout.coordinate_names
        self.parameter_names: tuple[str, ...] = tuple(parameter_names(self.n_links))
        self._p = parameter_vector(chaser)
        ee = chaser.end_effector
        self._k = np.array([ee.axial_spring.stiffness, ee.torsional_spring.stiffness])
        self._c = np.array([ee.axial_spring.damping, ee.torsional_spring.damping])
        n, N = self.n, self.n_links
        # Persistent buffers: inputs are copied in, the numeric functions write the outputs in place.
        self._q, self._qd = np.zeros(n), np.zeros(n)
        self._H, self._C = np.zeros((n, n)), np.zeros(n)
        self._J, self._A, self._X = np.zeros((3, n)), np.zeros((3, n)), np.zeros(3)
        self._Jg = np.zeros((3, N))

    @property
    def parameters(self) -> np.ndarray:
        """The physical parameters the model was built from, in the order of :attr:`parameter_names`."""
        return self._p.copy()

    @property
    @abstractmethod
    def backend(self) -> str:
        """Where the numbers come from: ``"c"`` (compiled) or ``"python"``."""

    @abstractmethod
    def bind_compiled(
        self, name: str, before: tuple[np.ndarray, ...], after: tuple[np.ndarray, ...]
    ) -> Callable[[], None] | None:
        """A call without arguments of the compiled function ``name`` (the law, for one) on float64 buffers,
        ``name(*before, p, *after)`` with ``p`` what the model's C functions take; None without C."""

    @abstractmethod
    def compiled_function(self, name: str) -> tuple[int, np.ndarray] | None:
        """The address of the compiled function ``name`` and the ``p`` it takes; None without C."""

    def _terms_then_jg(self, run_terms: Callable[[], None]) -> Callable[[], None]:
        """``_run_terms`` from a function that fills H, C and J: J_g computed here from them."""

        def run_terms_jg() -> None:
            run_terms()
            self._Jg[:] = self._generalized_jacobian(self._H, self._J)

        return run_terms_jg

    def _vec(self, x: object, name: str) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n,):
            raise ValueError(f"{name} has shape {arr.shape}; expected ({self.n},) for {self.n_links} links")
        return arr

    def _set(self, q: object, qd: object = None) -> None:
        self._q[:] = self._vec(q, "q")
        if qd is not None:
            self._qd[:] = self._vec(qd, "qd")

    def mass_matrix(self, q: object) -> np.ndarray:
        """H(q), (n, n), symmetric positive definite."""
        self._set(q)
        self._run_H()
        return self._H.copy()

    def bias(self, q: object, qd: object) -> np.ndarray:
        """C(q, qd), (n,): Coriolis and centrifugal terms only (no springs, no external forces)."""
        self._set(q, qd)
        self._run_C()
        return self._C.copy()

    def spring_forces(self, q: object, qd: object) -> np.ndarray:
        """Generalized forces of the axial and torsional spring-dampers (Eq. 1-2), (n,); zero but the last
        two entries, which are -(s_as dxs + s_ad dxs_dot) and -(s_ts ths + s_td ths_dot)."""
        q = self._vec(q, "q")
        qd = self._vec(qd, "qd")
        out = np.zeros(self.n)
        springs = self.layout.springs
        out[springs] = -(self._k * q[springs] + self._c * qd[springs])
        return out

    def generalized_force(
        self, q: object, qd: object, base_wrench: object, joint_torques: object
    ) -> np.ndarray:
        """Q = [base wrench, joint torques, spring forces], (n,)."""
        out = self.spring_forces(q, qd)
        wrench = np.asarray(base_wrench, dtype=float)
        torques = np.asarray(joint_torques, dtype=float)
        if wrench.shape != (3,):
            raise ValueError(f"base_wrench has shape {wrench.shape}; expected (3,) [N, N, N*m]")
        if torques.shape != (self.n_links,):
            raise ValueError(f"joint_torques has shape {torques.shape}; expected ({self.n_links},) [N*m]")
        out[self.layout.base] += wrench
        out[self.layout.joints] += torques
        return out

    def forward_dynamics(
        self, q: object, qd: object, base_wrench: object = (0.0, 0.0, 0.0), joint_torques: object = None
    ) -> np.ndarray:
        """qdd = H^-1 (Q - C), (n,), with the springs included.

        Parameters
        ----------
        base_wrench : (3,) array, [N, N, N*m]
            Force on the base centre of mass in the world frame and torque about z.
        joint_torques : (N,) array, [N*m]
            Default zeros.
        """
        if joint_torques is None:
            joint_torques = np.zeros(self.n_links)
        force = self.generalized_force(q, qd, base_wrench, joint_torques)
        H = self.mass_matrix(q)
        C = self.bias(q, qd)
        return np.linalg.solve(H, force - C)

    def momentum(self, q: object, qd: object) -> np.ndarray:
        """[px, py, L]: linear momentum (N*s) and angular momentum about the world origin (N*m*s)."""
        self._set(q, qd)
        self._run_A()
        return self._A @ self._qd

    def momentum_series(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """:meth:`momentum` of every row of ``q``, ``qd`` (T, n): (T, 3), in one compiled call."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.n or qd.shape != q.shape:
            raise ValueError(f"q and qd have shapes {q.shape}, {qd.shape}; expected (T, {self.n}) both")
        series = self._momentum_series(q, qd)
        if series is None:
            series = np.array([self.momentum(q[k], qd[k]) for k in range(len(q))]).reshape(-1, 3)
        return series

    def ee_pose(self, q: object) -> np.ndarray:
        """Centre of the contact face of the plate and its angle: [x, y, phi], (3,) [m, m, rad]."""
        self._set(q)
        self._run_X()
        return self._X.copy()

    def ee_jacobian(self, q: object) -> np.ndarray:
        """d(ee_pose)/dq, (3, n)."""
        self._set(q)
        self._run_J()
        return self._J.copy()

    def _generalized_jacobian(self, H: np.ndarray, J: np.ndarray) -> np.ndarray:
        b, j = self.layout.base, self.layout.joints
        return J[:, j] - J[:, b] @ np.linalg.solve(H[b, b], H[b, j])

    def generalized_jacobian(self, q: object) -> np.ndarray:
        """Umetani-Yoshida generalized Jacobian, (3, N): end-effector twist per joint rate for a
        free-floating base with zero momentum and the spring offsets held (dxs_dot = ths_dot = 0).

        Zero momentum gives Hb xb_dot + Hbm th_dot = 0 (the base rows of H are the linear momentum and the
        angular momentum about the base centre of mass), so Jg = Jm - Jb Hb^-1 Hbm.
        """
        return self._generalized_jacobian(self.mass_matrix(q), self.ee_jacobian(q))

    def terms(self, q: object, qd: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """H, C, ee_jacobian and generalized_jacobian in one call (shared subexpressions)."""
        self._set(q, qd)
        self._run_terms()
        return self._H.copy(), self._C.copy(), self._J.copy(), self._Jg.copy()

    def _momentum_series(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """:meth:`momentum_series` in one compiled call, or None (then row by row)."""
        return None


class ChaserDynamics(ChainModel):
    """H(q) qdd + C(q, qd) = Q for the planar free-floating chaser with the spring-damper end-effector,
    from the SymPy derivation of the paper's Lagrangian (Section 2, Appendix A).

    Coordinates ``q = [x0, y0, th0, th1..thN, dxs, ths]`` (m, m, rad, rad..., m, rad): base centre of mass
    and attitude, relative joint angles, axial and torsional spring offsets. The generalized forces are
    the base wrench (world-frame force at the base centre of mass, torque about z), the joint torques and
    the spring forces of Eq. 1-2.

    Parameters
    ----------
    chaser : Chaser
        ``scenario.chaser``.
    backend : {"c", "python"}, optional
        Numeric back end of the generated code (default: C where a compiler exists).
    cache : Path, optional
        Folder of the generated code (default: the user's cache).
    """

    def __init__(self, chaser: Chaser, *, backend: str | None = None, cache: Path | None = None) -> None:
        self._chain(chaser)
        self._code: CompiledChain = load_chain(self.n_links, backend=backend, folder=cache)
        q, qd, p = self._q, self._qd, self._p
        bind = self._code.bind
        self._run_H = bind("mass_matrix", (q, p), (self._H,))
        self._run_C = bind("bias", (q, qd, p), (self._C,))
        self._run_X = bind("ee_pose", (q, p), (self._X,))
        self._run_J = bind("ee_jacobian", (q, p), (self._J,))
        self._run_A = bind("momentum_matrix", (q, p), (self._A,))
        if self._code.backend == "c":
            self._run_terms = bind("terms_jg", (q, qd, p), (self._H, self._C, self._J, self._Jg))
        else:
            self._run_terms = self._terms_then_jg(bind("terms", (q, qd, p), (self._H, self._C, self._J)))

    @property
    def backend(self) -> str:
        return self._code.backend

    def bind_compiled(
        self, name: str, before: tuple[np.ndarray, ...], after: tuple[np.ndarray, ...]
    ) -> Callable[[], None] | None:
        """A call without arguments of the function ``name`` of the chain's compiled C code on float64
        buffers: ``name(*before, p, *after)`` with ``p`` the chain's parameter vector; None with the
        Python back end. The compiled control law is bound this way."""
        if self._code.backend != "c":
            return None
        return self._code.bind(name, (*before, self._p), after)

    def compiled_function(self, name: str) -> tuple[int, np.ndarray] | None:
        """The address of the function ``name`` of the chain's compiled C code and the parameter vector it
        takes (the buffer itself, kept alive by this object), for C that calls it; None with the Python
        back end."""
        if self._code.backend != "c":
            return None
        return self._code.address(name), self._p

    def _momentum_series(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        return self._code.momentum_series(q, qd, self._p)
