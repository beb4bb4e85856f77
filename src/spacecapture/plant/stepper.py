"""The co-simulation loop in C (``stepper.c``): the same step, sample, hold, log and checks as the Python
loop of :mod:`spacecapture.simulate`, without Python per physics step.

The C file is compiled once per MuJoCo version against the headers the ``mujoco`` wheel ships and cached
beside the generated chain code; MuJoCo itself is called through the addresses of ``mj_step``,
``mj_forward`` and ``mj_getState`` in the library the Python bindings loaded, so nothing is linked. Where
no compiler, header or library is found (or with ``SPACECAPTURE_LOOP=python``) :func:`c_loop_available`
is False and the Python loop runs, with the same results (``tests/test_stepper.py``).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CommandError
from ..model.codegen import cache_dir, compile_shared, find_compiler, symbol_address

__all__ = ["CLoop", "Code", "c_loop_available", "function_address"]

_SOURCE = Path(__file__).with_name("stepper.c")
_P, _D, _I, _L = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_longlong


class _Loop(ctypes.Structure):
    """``Loop`` of stepper.c, field for field."""

    _fields_ = [
        *((name, _P) for name in ("m", "d", "do_step", "do_forward", "do_get_state", "law", "law_p",
                                  "law_cp", "law_mem", "law_out", "log", "wanted", "extra", "joint_limit")),
        *((name, _D) for name in ("base_force", "base_torque", "max_penetration", "energy_limit")),
        *((name, _L) for name in ("n_steps", "step", "row", "bad")),
        *((name, _I) for name in ("spec", "n", "n_act", "target", "k_ctrl", "k_log", "check_every",
                                  "c_cmd", "c_want", "c_sens", "c_extra", "width", "n_extra", "i_kin",
                                  "i_pot", "i_dist")),
    ]  # fmt: skip


class Code:
    """What :meth:`CLoop.advance` returns (``enum`` of stepper.c)."""

    RUNNING, COMPLETED, BAD_COMMAND, BAD_ACCELERATION, BAD_ROW, MONITOR = range(6)


def _mujoco_library(mujoco: Any) -> ctypes.CDLL | None:
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so.*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return ctypes.CDLL(str(found[0]))
    return None


@functools.cache
def _compiled() -> tuple[ctypes.CDLL, tuple[int, int, int]] | None:
    """The compiled loop and the addresses of mj_step, mj_forward, mj_getState; None where unavailable."""
    import mujoco

    engine = _mujoco_library(mujoco)
    include = Path(mujoco.__file__).parent / "include"
    cc = find_compiler()
    if engine is None or cc is None or not (include / "mujoco" / "mujoco.h").exists():
        return None
    digest = hashlib.sha256(_SOURCE.read_bytes() + f"mujoco={mujoco.__version__};cc={cc}".encode())
    lib = cache_dir() / f"stepper-{digest.hexdigest()[:12]}" / "stepper.so"
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        if compile_shared(_SOURCE, lib, cc, (str(include),)) is None:
            return None
    code = ctypes.CDLL(str(lib))
    code.advance.argtypes = [ctypes.POINTER(_Loop), _L]
    code.advance.restype = _I
    return code, (symbol_address(engine, "mj_step"), symbol_address(engine, "mj_forward"),
                  symbol_address(engine, "mj_getState"))  # fmt: skip


def c_loop_available() -> bool:
    """Whether the loop runs in C (False with ``SPACECAPTURE_LOOP=python``)."""
    return os.environ.get("SPACECAPTURE_LOOP", "c") != "python" and _compiled() is not None


def function_address(name: str) -> int:
    """The address of a function of stepper.c (``replay_commands``: a law that replays a table)."""
    compiled = _compiled()
    assert compiled is not None, "check c_loop_available() first"
    return symbol_address(compiled[0], name)


def _address(array: np.ndarray) -> int:
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        raise ValueError("the loop in C needs contiguous float64 buffers")
    return int(array.ctypes.data)


class CLoop:
    """One run's loop in C over the plant's ``MjData`` and the preallocated log (rows of ``layout``).

    ``law`` (a :class:`~spacecapture.control.compiled.LawInC`) is called at the control samples; without
    one, the command set from Python is held. :meth:`advance` runs the steps before ``stop``; ``step``,
    ``row`` (rows logged) and ``bad`` (the row a failure refers to) are read back after it.
    """

    def __init__(self, plant: Any, layout: Any, log: np.ndarray, monitor: Any, n_steps: int, k_ctrl: int,
                 k_log: int, check_every: int, law: Any = None) -> None:  # fmt: skip
        compiled = _compiled()
        assert compiled is not None, "check c_loop_available() first"
        self._code, (step, forward, get_state) = compiled
        lay, limits = plant.layout, plant.limits
        if lay.actuated != slice(0, lay.n_actuated) or lay.base != slice(0, 3):
            raise ValueError("the loop in C needs the base and joint dofs first")
        self._keep: list[np.ndarray] = [log, plant.wanted]  # the buffers C points into stay alive
        extra = np.zeros(max(layout.width - layout.sensors.stop, 1))  # the held sample's channels
        joint_limit = None if limits.joint_torque is None else self._buffer(
            np.broadcast_to(limits.joint_torque, (lay.n_links,)))  # fmt: skip
        L = _Loop(
            m=plant.model._address, d=plant.data._address, do_step=step, do_forward=forward,
            do_get_state=get_state, log=_address(log), wanted=_address(plant.wanted),
            joint_limit=joint_limit,
            base_force=-1.0 if limits.base_force is None else limits.base_force,
            base_torque=-1.0 if limits.base_torque is None else limits.base_torque,
            max_penetration=monitor.max_penetration, energy_limit=monitor.energy_limit,
            n_steps=n_steps, step=0, row=0, bad=-1, spec=plant.state_spec, n=lay.n,
            n_act=lay.n_actuated, target=lay.target.start, k_ctrl=k_ctrl, k_log=k_log,
            check_every=check_every, c_cmd=layout.command.start, c_want=layout.wanted.start,
            c_sens=layout.sensors.start, c_extra=layout.sensors.stop, width=layout.width,
            n_extra=layout.width - layout.sensors.stop, i_kin=layout.sensor["kinetic_energy"].start,
            i_pot=layout.sensor["potential_energy"].start, i_dist=layout.sensor["distance"].start,
        )  # fmt: skip
        if law is not None and law.function is not None:
            if len(law.out) != lay.n_actuated + L.n_extra:
                raise CommandError(f"law_in_c(): out has {len(law.out)} values; expected {lay.n_actuated} "
                                   f"(the command) + {L.n_extra} (the declared channels)")  # fmt: skip
            L.law = law.function
            L.law_p, L.law_cp = self._buffer(law.p), self._buffer(law.cp)  # read only: a copy would do
            self._keep += [law.mem, law.out]  # written by the law: the controller's own buffers, never copies
            L.law_mem, L.law_out = _address(law.mem), _address(law.out)
            L.extra = L.law_out + 8 * lay.n_actuated
        else:
            L.extra = self._buffer(extra)
        self.extra = extra
        #: The ``Loop`` structure itself: its ``step`` and ``row`` are cheapest read here in a hot loop.
        self.fields = L
        self._ref = ctypes.byref(L)
        self._advance = self._code.advance

    def _buffer(self, array: np.ndarray) -> int:
        array = np.ascontiguousarray(array, dtype=float)
        self._keep.append(array)
        return _address(array) if array.size else 0

    def advance(self, stop: int) -> int:
        """Run the steps before ``stop`` (at most through the final state); a :class:`Code`."""
        return self._advance(self._ref, stop)

    @property
    def step(self) -> int:
        """The next physics step."""
        return self.fields.step

    @property
    def row(self) -> int:
        """The rows logged."""
        return self.fields.row

    @property
    def bad(self) -> int:
        """The row a failure refers to (the log ends before it)."""
        return self.fields.bad
