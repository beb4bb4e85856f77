"""What a controller is: the :class:`Controller` protocol, the :class:`Measurement` it is given and the
:class:`Command` it returns. This module depends on nothing but the chain layout, so a user's controller
can be written against it alone.

Frames and units: every vector is in the world frame (the inertial x-y plane of the scene), SI units
(m, rad, s, N, N*m); angles are counter-clockwise about +z.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from .errors import CommandError
from .layout import ChainLayout

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = [
    "Channel", "Command", "CompiledController", "Controller", "ControllerBase", "LawInC", "Measurement",
    "check_command", "completed",
]  # fmt: skip


@dataclass(frozen=True)
class Channel:
    """An extra channel a controller declares for the loop to log (see :class:`Controller`).

    labels : tuple of str
        One name per column, e.g. ``("xe", "ye", "phie")``.
    units : tuple of str
        One SI unit per column.
    """

    labels: tuple[str, ...]
    units: tuple[str, ...]

    def __post_init__(self) -> None:
        if len(self.labels) != len(self.units) or not self.labels:
            raise ValueError(f"Channel: {len(self.labels)} labels and {len(self.units)} units; give one each")


@dataclass(slots=True)
class Command:
    """What a controller commands, held by the plant until the next sample.

    Attributes
    ----------
    base_wrench : (3,) array, [N, N, N*m]
        Force on the base centre of mass in world axes, and the torque about z.
    joint_torques : (N,) array, [N*m]
        Torques of the N joints, base outward; positive turns the outer link counter-clockwise.
    """

    base_wrench: np.ndarray
    joint_torques: np.ndarray

    @classmethod
    def zero(cls, n_links: int) -> Command:
        """No wrench, no torques."""
        return cls(np.zeros(3), np.zeros(n_links))


_FLOAT = np.dtype(float)


def check_command(command: object, n_links: int, strategy: str) -> Command:
    """``command`` if it is a :class:`Command` with a (3,) base wrench and (N,) joint torques of real numbers;
    otherwise :class:`CommandError` naming the strategy, what it returned and what is expected."""
    if type(command) is Command:  # the common case, checked cheaply: float arrays of the right lengths
        wrench, torques = command.base_wrench, command.joint_torques
        arrays = type(wrench) is np.ndarray and type(torques) is np.ndarray
        if arrays and wrench.shape == (3,) and torques.shape == (n_links,):
            if wrench.dtype == _FLOAT and torques.dtype == _FLOAT:
                return command
    if type(command) is not Command:
        raise CommandError(
            f"strategy {strategy!r} returned {type(command).__name__}; expected a spacecapture.Command"
            f"(base_wrench (3,), joint_torques ({n_links},))"
        )
    for name, value, size in (("base_wrench", command.base_wrench, 3), ("joint_torques",
                              command.joint_torques, n_links)):  # fmt: skip
        shape = np.shape(value)
        if shape != (size,):
            raise CommandError(
                f"strategy {strategy!r}: Command.{name} has shape {shape}; expected ({size},) "
                f"({'[Fx, Fy, Mz]' if size == 3 and name == 'base_wrench' else 'one torque per joint'})"
            )
        kind = np.asarray(value).dtype.kind
        if kind not in "fiu":
            raise CommandError(f"strategy {strategy!r}: Command.{name} has dtype {np.asarray(value).dtype}; "
                               "expected real numbers")  # fmt: skip
    return command


class _Part:
    """A named part of a :class:`Measurement`: the ``part`` slice of :class:`ChainLayout` in ``qpos`` or
    ``qvel`` of the snapshot, as a view."""

    def __init__(self, vector: str, part: str, doc: str) -> None:
        self.vector, self.part, self.__doc__ = vector, part, doc

    def __get__(self, m: Measurement | None, owner: type | None = None) -> Any:
        if m is None:
            return self
        part: slice = getattr(m._layout, self.part)
        start = 1 if self.vector == "qpos" else 1 + m._nq
        return m._state[start + part.start : start + part.stop]


class Measurement:
    """What a controller may use at one sample.

    The chaser's coordinates and rates (the spring offsets and their rates are the paper's force sensing,
    Eq. 1-2 and Appendix B) and the target's pose and twist relative to the chaser base (a relative
    navigation sensor). The engine's contact force is not here: it is logged for evaluation only.

    The object wraps one snapshot of the physics state ``[time, qpos, qvel]`` (MuJoCo's ``mjSTATE_TIME |
    QPOS | QVEL`` layout); the named arrays are views of it. Treat them as read-only; copy what you keep
    beyond the call.
    """

    __slots__ = ("_state", "_layout", "_nq")

    def __init__(self, state: np.ndarray, layout: ChainLayout | int) -> None:
        self._state = state
        self._layout = layout if isinstance(layout, ChainLayout) else ChainLayout(layout)
        self._nq = self._layout.n + 3

    @property
    def layout(self) -> ChainLayout:
        """Where each coordinate sits in :attr:`q`."""
        return self._layout

    @property
    def t(self) -> float:
        """Time [s]."""
        return float(self._state[0])

    @property
    def q(self) -> np.ndarray:
        """(N + 5,) chaser coordinates ``[x0, y0, th0, th1..thN, dxs, ths]`` [m, m, rad, rad.., m, rad]:
        base centre of mass (world), base attitude, relative joint angles, spring offsets."""
        return self._state[1 : 1 + self._layout.n]

    @property
    def qd(self) -> np.ndarray:
        """(N + 5,) chaser rates, the time derivatives of :attr:`q` [m/s, m/s, rad/s, ...]."""
        start = 1 + self._nq
        return self._state[start : start + self._layout.n]

    base_pose = _Part("qpos", "base", "(3,) ``[x0, y0, th0]`` of the base centre of mass, world [m, m, rad].")
    base_twist = _Part("qvel", "base", "(3,) ``[vx0, vy0, w0]`` of the base, world [m/s, m/s, rad/s].")
    joint_angles = _Part("qpos", "joints", "(N,) relative joint angles [rad]; th1 from the base's x axis.")
    joint_rates = _Part("qvel", "joints", "(N,) joint rates [rad/s].")
    spring_offsets = _Part("qpos", "springs", "(2,) ``[dxs, ths]`` [m, rad]; dxs < 0: compressed.")
    spring_rates = _Part("qvel", "springs", "(2,) rates of the spring offsets [m/s, rad/s].")

    @property
    def target_pose(self) -> np.ndarray:
        """(3,) target centre of mass and attitude relative to the base centre of mass and attitude,
        world axes [m, m, rad] (differences of world-frame quantities)."""
        return self._relative(1)

    @property
    def target_twist(self) -> np.ndarray:
        """(3,) target velocity and angular velocity relative to the base, world axes [m/s, m/s, rad/s]."""
        return self._relative(1 + self._nq)

    def _relative(self, start: int) -> np.ndarray:
        lay, state = self._layout, self._state
        return state[start + lay.n : start + lay.n + 3] - state[start : start + 3]


@runtime_checkable
class Controller(Protocol):
    """A controller, sampled every ``scenario.simulation.control_period``; its command is held between
    samples (zero-order hold).

    ``reset(scenario, first)`` is called once before a run with the measurement of the initial state;
    ``__call__(t, measurement)`` at every sample, from ``t = 0`` on, returns a :class:`Command`.

    Optionally, a controller declares extra channels for the loop to log: an attribute ``channels`` (on
    the class, or set by ``reset``) mapping a name to a :class:`Channel`; it then keeps an attribute of
    that name holding the current value, a (k,) array, read by the loop at every logged sample. The
    built-in strategies declare ``ee_ref`` (the end-effector reference) and ``joint_acceleration`` (the
    joint accelerations they ask of the plant), ``allocated`` also ``allocation_level`` (0 all met, 1 Eq.
    26 relaxed, 2 the fallback: :mod:`spacecapture.control.allocation`). A method ``result_metadata()``,
    where a controller has one, returns a dict merged into the run's metadata after the run (``allocated``:
    ``allocation``, its samples at levels 1 and 2).
    """

    def reset(self, scenario: Scenario, first: Measurement, /) -> None: ...

    def __call__(self, t: float, measurement: Measurement, /) -> Command: ...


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


@runtime_checkable
class CompiledController(Controller, Protocol):
    """What the loop (:func:`~spacecapture.simulate`) drives: a :class:`Controller` with every optional
    part, each called once at its time. :class:`ControllerBase` gives them as no-ops; a controller that
    derives from neither is completed with those defaults (:func:`completed`).

    ``channels``
        The extra channels it declares (read after ``reset``), name -> :class:`Channel`.
    ``compiled``
        For a law with a compiled form and a Python reference: True the compiled one, False the reference,
        None as the run's ``implementation`` says (``"python"`` sets it False).
    ``law_in_c()``
        Its law for the loop in C (:class:`LawInC`), or None: it is called from Python at its samples.
    ``finish()``
        Called once after the run, whichever loop ran it (a law in C copies its state back).
    ``result_metadata()``
        What the run's metadata records of it, merged after the run.
    """

    channels: Mapping[str, Channel]
    compiled: bool | None

    def law_in_c(self) -> LawInC | None: ...

    def finish(self) -> None: ...

    def result_metadata(self) -> dict[str, Any]: ...


class ControllerBase:
    """The optional parts of :class:`CompiledController` as no-ops: no extra channel, no compiled form, no
    law in C, nothing to finish, nothing recorded. Derive a controller from it and override what it has
    (the built-in strategies do)."""

    channels: Mapping[str, Channel] = {}
    compiled: bool | None = None

    def law_in_c(self) -> LawInC | None:
        """No law in C: the loop calls the controller from Python at its samples."""
        return None

    def finish(self) -> None:
        """Nothing to do after the run."""

    def result_metadata(self) -> dict[str, Any]:
        """Nothing recorded in the run's metadata."""
        return {}


class _Completed(ControllerBase):
    """The optional parts of a controller that does not derive from :class:`ControllerBase`: those it has of
    its own (looked up here, the one place) are its own, the others the defaults. The loop calls the
    controller itself at its samples and reads its declared channels' values there."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner

    def reset(self, scenario: Scenario, first: Measurement, /) -> None:
        self.inner.reset(scenario, first)
        #: The controller's own ``channels`` as reset leaves them (checked by the loop).
        self.channels = getattr(self.inner, "channels", None) or {}

    def __call__(self, t: float, measurement: Measurement, /) -> Command:
        return self.inner(t, measurement)

    def law_in_c(self) -> LawInC | None:
        return self._own("law_in_c", None)

    def finish(self) -> None:
        self._own("finish", None)

    def result_metadata(self) -> dict[str, Any]:
        return self._own("result_metadata", {})

    def _own(self, method: str, default: Any) -> Any:
        own = getattr(self.inner, method, None)
        return own() if callable(own) else default


def completed(controller: Controller) -> CompiledController:
    """The optional parts of ``controller`` (:class:`CompiledController`): the controller itself where it
    derives from :class:`ControllerBase`, else its own parts with the defaults of those it lacks (reset
    through it: the controller's ``channels`` are read after its ``reset``)."""
    return controller if isinstance(controller, ControllerBase) else _Completed(controller)
