"""The co-simulation loop in C (``stepper.c``): the same step, sample, hold, log and checks as the Python
loop of :mod:`spacecapture.simulate`, without Python per physics step.

The C file is compiled (:mod:`spacecapture.native`) against the headers the ``mujoco`` wheel ships and
cached; MuJoCo itself is called through the addresses of ``mj_step``, ``mj_forward`` and ``mj_getState``
in the library the Python bindings loaded, so nothing is linked. The bindings document no C-level entry
(their own ``rollout`` is compiled into them), so the library is found beside the bindings and checked to
be the one they run (its ``mj_version`` is theirs); the model and data are reached through the bindings'
``_address``. The structure, its field offsets and the return codes are read from the compiled library
and checked when it is loaded: nothing is mirrored by hand. Where no compiler, header or library is
found, :func:`c_loop_available` is False and the Python loop runs, with the same results
(``tests/test_stepper.py``).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CommandError
from ..native import build_key, built_library, cache_dir, find_compiler, symbol_address

__all__ = ["CLoop", "Code", "End", "c_loop_available"]

_SOURCE = Path(__file__).with_name("stepper.c")
_KINDS = {"P": ctypes.c_void_p, "D": ctypes.c_double, "L": ctypes.c_longlong, "I": ctypes.c_int}


class Code(IntEnum):
    """How a loop ends, either loop (the ``CODES`` of stepper.c, checked at load). ``RUNNING``: not yet;
    ``CONTROLLER_ERROR`` comes only from Python (a controller called there raised)."""

    RUNNING = 0
    COMPLETED = 1
    BAD_COMMAND = 2
    ENGINE_WARNING = 3
    BAD_ROW = 4
    MONITOR = 5
    ENGINE_ERROR = 6
    CONTROLLER_ERROR = 7


@dataclass(frozen=True)
class End:
    """How a run's loop ended (either loop: what a backend returns): the :class:`Code`, the rows logged,
    the physics step it stopped at, the row a failure refers to (``bad``, -1: none) and the words of the
    engine's error or of the controller's failure (``detail``)."""

    code: Code
    row: int
    step: int
    bad: int = -1
    detail: str = ""


def _mujoco_library(mujoco: Any) -> ctypes.CDLL | None:
    """The MuJoCo library the bindings loaded (the one beside them whose version is theirs), or None."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so.*", "libmujoco*.dylib", "mujoco.dll"):
        for found in sorted(folder.glob(pattern)):
            lib = ctypes.CDLL(str(found))
            lib.mj_version.restype = ctypes.c_int
            if lib.mj_version() == mujoco.mj_version():
                return lib
    return None


def _structure(code: ctypes.CDLL) -> type[ctypes.Structure]:
    """``Loop`` of stepper.c as a ctypes structure, from the fields the library declares, its size and
    every offset checked against the library's own."""
    code.loop_fields.restype = code.loop_codes.restype = code.loop_error.restype = ctypes.c_char_p
    fields = [item.split(":") for item in code.loop_fields().decode().strip(",").split(",")]
    loop = type("Loop", (ctypes.Structure,), {"_fields_": [(name, _KINDS[kind]) for name, kind in fields]})
    offsets = (ctypes.c_longlong * len(fields))()
    code.loop_offsets.restype = ctypes.c_longlong
    size = code.loop_offsets(offsets)
    mine = [getattr(loop, name).offset for name, _ in fields]
    if size != ctypes.sizeof(loop) or list(offsets) != mine:
        raise RuntimeError(f"stepper.c's Loop ({size} bytes, offsets {list(offsets)}) is not the structure "
                           f"ctypes lays out ({ctypes.sizeof(loop)} bytes, {mine})")  # fmt: skip
    codes = tuple(code.loop_codes().decode().strip(",").split(","))
    if codes != tuple(Code.__members__):
        raise RuntimeError(f"stepper.c's return codes {codes} are not {tuple(Code.__members__)}")
    return loop


@functools.cache
def _compiled() -> tuple[ctypes.CDLL, type[ctypes.Structure], tuple[int, int, int, int]] | None:
    """The compiled loop, its structure and the addresses of mj_step, mj_forward, mj_getState and of
    MuJoCo's error handler (the variable ``mju_user_error``, which the loop replaces during a call);
    None where unavailable."""
    import mujoco

    engine = _mujoco_library(mujoco)
    include = Path(mujoco.__file__).parent / "include"
    cc = find_compiler()
    if engine is None or cc is None or not (include / "mujoco" / "mujoco.h").exists():
        return None
    key = build_key(cc, _SOURCE.read_bytes(), f"mujoco={mujoco.__version__}")
    lib = cache_dir() / f"stepper-{key}" / "stepper.so"
    code = built_library(_SOURCE, lib, cc, (str(include),))
    if code is None:
        return None
    loop = _structure(code)
    code.advance.argtypes = [ctypes.POINTER(loop), ctypes.c_longlong]
    code.advance.restype = ctypes.c_int
    code.sense.argtypes = [ctypes.POINTER(loop)]
    code.sense.restype = None
    handler = ctypes.addressof(ctypes.c_void_p.in_dll(engine, "mju_user_error"))
    return code, loop, (symbol_address(engine, "mj_step"), symbol_address(engine, "mj_forward"),
                        symbol_address(engine, "mj_getState"), handler)  # fmt: skip


@functools.cache
def _quaternion_functions() -> dict[str, int]:
    """The addresses of MuJoCo's quaternion functions the spatial sensor calls (the library the bindings
    loaded: the loop in C delivers what the Python sensor does), as ``Loop``'s fields."""
    import mujoco

    engine = _mujoco_library(mujoco)
    assert engine is not None, "check c_loop_available() first"
    names = {"mul_quat": "mju_mulQuat", "rot_vec_quat": "mju_rotVecQuat", "neg_quat": "mju_negQuat",
             "axis_angle_quat": "mju_axisAngle2Quat"}  # fmt: skip
    return {field: symbol_address(engine, name) for field, name in names.items()}


def c_loop_available() -> bool:
    """Whether the loop in C can run here (a compiler, MuJoCo's headers and its library)."""
    return _compiled() is not None


def _address(array: np.ndarray) -> int:
    if array.dtype not in (np.float64, np.int64) or not array.flags.c_contiguous:
        raise ValueError("the loop in C needs contiguous float64 (or int64 index) buffers")
    return int(array.ctypes.data)


class CLoop:
    """One run's loop in C over the plant's ``MjData`` and the preallocated log (rows of ``layout``).

    ``law`` (a :class:`~spacecapture.control.compiled.LawInC`) is called at the control samples; without
    one, the command set from Python is held. :meth:`advance` runs the steps before ``stop``; ``step`` and
    ``row`` (rows logged) are read back after it, and :meth:`end` once it has ended.
    """

    def __init__(self, run: Any, check_every: int, law: Any = None) -> None:
        """``run``: a :class:`spacecapture.simulate.Run` (plant, layout, log, monitor, sensing, timing)."""
        plant, layout, log, monitor, sensing = run.plant, run.layout, run.log, run.monitor, run.sensing
        n_steps, k_ctrl, k_log = run.n_steps, run.k_ctrl, run.k_log
        compiled = _compiled()
        assert compiled is not None, "check c_loop_available() first"
        self._code, structure, (step, forward, get_state, handler) = compiled
        lay, limits = plant.layout, plant.limits
        if lay.actuated != slice(0, lay.n_actuated) or lay.base != slice(0, 3):
            raise ValueError("the loop in C needs the base and joint dofs first")
        self._keep: list[np.ndarray] = [log, plant.wanted]  # the buffers C points into stay alive
        joint_limit = None if limits.joint_torque is None else self._buffer(
            np.broadcast_to(limits.joint_torque, (lay.n_links,)))  # fmt: skip
        nq = plant.model.nq
        self.measured = np.zeros(2 * nq)
        ring = np.zeros((sensing.ring if sensing else 1, 2 * nq))
        noise = sensing.noise if sensing is not None else np.zeros((1, 2 * nq))
        source = None if sensing is None or sensing.source is None else self._buffer(
            np.ascontiguousarray(sensing.source, dtype=np.int64), copy=False)  # fmt: skip
        L = structure(
            m=plant.model._address, d=plant.data._address, do_step=step, do_forward=forward,
            do_get_state=get_state, error_hook=handler, log=_address(log), wanted=_address(plant.wanted),
            joint_limit=joint_limit, base_box=None, n_base=3,
            base_force=-1.0 if limits.base_force is None else limits.base_force,
            base_torque=-1.0 if limits.base_torque is None else limits.base_torque,
            max_penetration=monitor.max_penetration, energy_limit=monitor.energy_limit,
            ring=self._buffer(ring, copy=False), noise=self._buffer(noise),
            measured=self._buffer(self.measured, copy=False), n_steps=n_steps, step=0, row=0, bad=-1,
            spec=plant.state_spec, n=lay.n,
            n_act=lay.n_actuated, nq=nq, target=lay.target.start, k_ctrl=k_ctrl, k_log=k_log,
            check_every=check_every, c_cmd=layout.command.start, c_want=layout.wanted.start,
            c_sens=layout.sensors.start, c_meas=layout.measured.start, c_extra=layout.measured.stop,
            width=layout.width, n_extra=layout.width - layout.measured.stop,
            i_kin=layout.sensor["kinetic_energy"].start, i_pot=layout.sensor["potential_energy"].start,
            i_dist=layout.sensor["distance"].start, sensing=int(sensing is not None),
            delay=sensing.delay if sensing is not None else 0, ring_len=sensing.ring if sensing else 1,
            source=source, nv=nq, n_meas=2 * nq,
        )  # fmt: skip
        self._attach(L, law, lay.n_actuated, run.held)

    @classmethod
    def spatial(cls, run: Any, log: Any, check_every: int, law: Any, energy_limit: float) -> CLoop:
        """The spatial scene's loop (:mod:`spacecapture.spatial_simulate`'s run and log, the same row
        layout), its law in C (``spatial_capture``, which forms the target's relative twist from the scene's
        state itself without sensing: ``target`` 0 hands it zeros), the actuator limits the box of the
        base's axes (``base_box``) and the joints'; ``energy_limit``: the divergence monitor's, from the
        initial state's energy. With a sensing plan (``run.sensor``) the loop delivers the spatial fields
        as :class:`~spacecapture.spatial_sensing.SpatialSensor` does (``spatial_measure``, from the plan's
        tables and a ring of past states of its own) and the law takes the delivered relative twist."""
        compiled = _compiled()
        assert compiled is not None, "check c_loop_available() first"
        self = cls.__new__(cls)
        self._code, structure, (step, forward, get_state, handler) = compiled
        self._keep = [log.rows, run.wanted]
        model, sim, n_act, act = run.model, run.scenario.simulation, 6 + run.layout.n_links, run.limits
        sensed = self._spatial_sensing(run, model)
        box = [np.full(3, -1.0) if bound is None else np.asarray(bound, dtype=float)
               for bound in (act.force, act.torque)]  # fmt: skip
        joints = None if act.joint_torque is None else self._buffer(
            np.broadcast_to(act.joint_torque, (run.layout.n_links,)))  # fmt: skip
        L = structure(
            m=model._address, d=run.data._address, do_step=step, do_forward=forward, do_get_state=get_state,
            error_hook=handler, log=_address(log.rows), wanted=_address(run.wanted), joint_limit=joints,
            base_box=self._buffer(np.concatenate(box)), n_base=6, base_force=-1.0, base_torque=-1.0,
            max_penetration=sim.max_penetration, energy_limit=energy_limit,
            n_steps=run.n_steps, step=0, row=0, bad=-1,
            spec=run.spec, n=model.nv, n_act=n_act, nq=model.nq, nv=model.nv, target=0, k_ctrl=run.k_ctrl,
            k_log=run.k_log, check_every=check_every, c_cmd=log.command.start, c_want=log.wanted.start,
            c_sens=log.sensors.start, c_meas=log.measured.start, c_extra=log.measured.stop,
            width=log.rows.shape[1], n_extra=log.rows.shape[1] - log.measured.stop,
            i_kin=log.sensor("kinetic_energy"), i_pot=log.sensor("potential_energy"),
            i_dist=log.sensor("distance"), **sensed,
        )  # fmt: skip
        self._attach(L, law, n_act, np.zeros(0))
        return self

    def _spatial_sensing(self, run: Any, model: Any) -> dict[str, Any]:
        """The spatial loop's sensing fields of ``Loop``: the plan's tables (``run.sensor.plan``), the
        sensor's ring of past states ``[qpos, qvel]`` (C writes into it), the buffers of what is delivered
        and MuJoCo's quaternion functions the Python sensor calls; none without a sensing plan."""
        sensor, width = run.sensor, model.nq + model.nv
        self.measured = np.zeros(1 if sensor is None else len(sensor.measured))
        common = {"measured": self._buffer(self.measured, copy=False)}
        if sensor is None:
            return {**common, "ring": self._buffer(np.zeros(1)), "noise": self._buffer(np.zeros(1)),
                    "sensing": 0, "delay": 0, "ring_len": 1, "source": None, "n_meas": 0}  # fmt: skip
        plan = sensor.plan
        source = None if plan.source is None else self._buffer(
            np.ascontiguousarray(plan.source, dtype=np.int64), copy=False)  # fmt: skip
        functions = _quaternion_functions()
        if sensor.ring.shape != (plan.ring, width):
            raise ValueError(f"the sensor's ring has shape {sensor.ring.shape}; expected "
                             f"({plan.ring}, {width})")  # fmt: skip
        return {**common, "ring": self._buffer(sensor.ring, copy=False),
                "noise": self._buffer(plan.noise), "source": source, "sensing": 1, "spatial": 1,
                "delay": plan.delay, "ring_len": plan.ring, "n_meas": len(self.measured),
                "n_cols": plan.noise.shape[1], "given": self._buffer(np.zeros(width), copy=False),
                **functions}  # fmt: skip

    def _attach(self, L: Any, law: Any, n_act: int, held: np.ndarray) -> None:
        """The law in C (or the held channels of a controller in Python) into the structure ``L``."""
        if law is not None and law.function is not None:
            if len(law.out) != n_act + L.n_extra:
                raise CommandError(f"law_in_c(): out has {len(law.out)} values; expected {n_act} "
                                   f"(the command) + {L.n_extra} (the declared channels)")  # fmt: skip
            L.law = law.function
            L.law_p, L.law_cp = self._buffer(law.p), self._buffer(law.cp)  # read only: a copy would do
            self._keep += [law.mem, law.out]  # written by the law: the controller's own buffers, never copies
            L.law_mem, L.law_out = _address(law.mem), _address(law.out)
            L.extra = L.law_out + 8 * n_act
        else:  # the held sample's channels, as the controller in Python left them (Run.hold)
            L.extra = self._buffer(held, copy=False)
        #: The ``Loop`` structure itself: its ``step`` and ``row`` are cheapest read here in a hot loop.
        self.fields = L
        self._ref = ctypes.byref(L)
        self._advance = self._code.advance

    def _buffer(self, array: np.ndarray, copy: bool = True) -> int:
        """The address of ``array`` (a contiguous copy unless ``copy`` is False: C then writes into it),
        kept alive as long as the loop."""
        if copy:
            array = np.ascontiguousarray(array, dtype=float)
        self._keep.append(array)
        return _address(array) if array.size else 0

    def sense(self) -> np.ndarray:
        """What a controller in Python is given at the current step (delay, noise): ``[qpos, qvel]``."""
        self._code.sense(self._ref)
        return self.measured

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

    def end(self, code: int) -> End:
        """The loop's end after :meth:`advance` returned ``code`` (not ``RUNNING``), MuJoCo's message with
        :attr:`Code.ENGINE_ERROR`."""
        L, code = self.fields, Code(code)
        error = self._code.loop_error().decode(errors="replace") if code == Code.ENGINE_ERROR else ""
        return End(code, L.row, L.step, L.bad, error)
