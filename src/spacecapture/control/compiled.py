"""The compiled path of the built-in strategies: one call per sample of the control law in C
(``impedance_capture.c``, compiled with the chain's generated code), the same law as the Python reference
of :class:`~spacecapture.control.strategies.ImpedanceCapture`, which stays as the reference and runs where
no compiler is found (or with ``simulate(..., implementation="python")``); the spatial law likewise
(``spatial_capture.c``, :class:`SpatialCompiledLaw`, the reference
:class:`~spacecapture.control.spatial.SpatialCapture`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..buffers import IMPEDANCE_LAW, IMPEDANCE_OUT, SPATIAL_LAW, SPATIAL_OUT, BaseLaw
from ..interface import Command, LawInC, Measurement

__all__ = ["CompiledLaw", "LawInC", "SpatialCompiledLaw"]


class CompiledLaw:
    """The control law of one strategy (an ``ImpedanceCapture``) in C, its parameters and state packed from
    the strategy's parts after ``reset``. Parameters, state and outputs travel in the flat float64 buffers
    of the parts declared once in :mod:`spacecapture.buffers` (``IMPEDANCE_LAW``, ``IMPEDANCE_OUT``), whose
    named offsets and choices ``impedance_capture.c`` is compiled with."""

    def __init__(self, strategy: Any) -> None:
        lay = strategy.layout
        self.n_links = N = lay.n_links
        self.params = IMPEDANCE_LAW.pack(strategy, "param", N)
        self.state = IMPEDANCE_LAW.pack(strategy, "state", N)
        self.q, self.qd, self.rel = np.zeros(lay.n), np.zeros(lay.n), np.zeros(6)
        self.out = np.zeros(IMPEDANCE_OUT.size(N))
        self._out = IMPEDANCE_OUT.views(self.out, N)
        self._run = strategy.dyn.bind_compiled(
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
        declared = len(self.out) - (0 if strategy.base_law == BaseLaw.ALLOCATED else 1)
        return LawInC(address, p, self.params, self.state, self.out[:declared])

    def finish(self, strategy: Any) -> None:
        """The strategy as the last sample in C left it: its channels and the state of its parts, as the
        Python reference would."""
        IMPEDANCE_LAW.restore(strategy, self.state, self.n_links)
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
        _channels(strategy, self._out, IMPEDANCE_LAW.state.views(self.state, self.n_links))


class SpatialCompiledLaw:
    """The spatial capture law of one strategy (a ``SpatialCapture``, its estimator included) in C
    (``spatial_capture.c``), its parameters and state packed from the strategy's parts after ``reset``
    (``SPATIAL_LAW``, ``SPATIAL_OUT`` of :mod:`spacecapture.buffers`), its model engine.c's Engine on the
    strategy's chaser-only model (:class:`~spacecapture.model.engine.SpatialEngine`). Called with the
    scene's state (the chaser's and the target's positions and rates) as measured and, where a sensing
    plan delivered it, the target's relative twist as delivered (``rel``; the law forms it from the state
    otherwise)."""

    def __init__(self, strategy: Any, engine: Any) -> None:
        lay = strategy.layout
        self.n_links = N = lay.n_links
        self.params = SPATIAL_LAW.pack(strategy, "param", N)
        self.state = SPATIAL_LAW.pack(strategy, "state", N)
        self.qpos, self.qvel = np.zeros(lay.nq_chaser + 7), np.zeros(lay.nv_chaser + 6)
        self.out = np.zeros(SPATIAL_OUT.size(N))
        self._out = SPATIAL_OUT.views(self.out, N)
        self._state = SPATIAL_LAW.state.views(self.state, N)  # once: the Python loop reads them every sample
        self._engine, self._rel = engine, np.zeros(6)  # the delivered relative twist (a sensed run's)
        self._run = engine.bind("spatial_capture", (self.qpos, self.qvel, self._rel),
                                (self.params, self.state, self.out))  # fmt: skip

    def in_c(self, strategy: Any) -> LawInC:
        """The law for the loop in C; the strategy's state after a run is synchronized by :meth:`finish`."""
        address, p = self._engine.function("spatial_capture")
        # allocation_level, the buffer's last field, only allocated's (the law writes it only for allocated)
        declared = len(self.out) - (0 if strategy.base_law == BaseLaw.ALLOCATED else 1)
        return LawInC(address, p, self.params, self.state, self.out[:declared])

    def finish(self, strategy: Any) -> None:
        """The strategy as the last sample in C left it: its channels and the state of its parts."""
        SPATIAL_LAW.restore(strategy, self.state, self.n_links)
        self._channels(strategy)

    def __call__(self, strategy: Any, m: Any) -> Command:
        nq, nv = len(m.qpos), len(m.qvel)
        self.qpos[:nq], self.qpos[nq:] = m.qpos, m.target_qpos
        self.qvel[:nv], self.qvel[nv:] = m.qvel, m.target_qvel
        if m.delivered:
            self._rel[:] = m.relative_twist()
        self._run()
        self._channels(strategy)
        return Command(self._out["base_wrench"].copy(), self._out["joint_torques"].copy())

    def _channels(self, strategy: Any) -> None:
        _channels(strategy, self._out, self._state)


def _channels(strategy: Any, out: dict[str, np.ndarray], state: dict[str, np.ndarray]) -> None:
    """A strategy's declared channels and its allocation's counts as the last sample in C left them
    (copies), from the law's output views ``out`` and state views ``state`` (planar or spatial)."""
    strategy.ee_ref = out["ee_ref"].copy()
    strategy.joint_acceleration = out["joint_acceleration"].copy()
    strategy.allocation_level = out["allocation_level"].copy()
    strategy.allocation.relaxed = float(state["allocation_relaxed"][0])
    strategy.allocation.fallback = float(state["allocation_fallback"][0])
