"""The controllers' model of the chaser from the engine: MuJoCo's own functions on a chaser-only model.

:class:`EngineDynamics` has the interface of the symbolic :class:`~spacecapture.model.ChaserDynamics`
(both are a :class:`~spacecapture.model.dynamics.ChainModel`); its numbers come from MuJoCo on a model
compiled from the chaser's part of the scene's spec (:func:`spacecapture.plant.scene.chaser_model`) for the
scenario the controller believes in (``[control.model_error]`` applied), never the plant's own model:

- H: ``mj_fullM`` after ``mj_kinematics``, ``mj_comPos``, ``mj_makeM`` (the composite rigid body algorithm);
- C: ``mj_rne`` with zero acceleration after ``mj_comVel``: Coriolis and centrifugal terms only, since the
  scene has no gravity and the springs are joint stiffness and damping (``qfrc_passive``, not in ``mj_rne``);
- the end-effector pose and Jacobian: the site ``contact_face`` (``site_xpos``, ``site_xmat``,
  ``mj_jacSite``: rows x, y of the translation and z of the rotation); its angle on the branch of the summed
  hinge angles, as the symbolic model has it (no wrap at +-pi);
- J_g = J_m - J_b H_bb^-1 H_bm and the momentum [px, py, L about the origin] from H's base rows (the shared
  code of :class:`~spacecapture.model.dynamics.ChainModel` and of codegen's ``terms_jg``).

The compiled path: ``engine.c`` implements the functions the compiled law calls (``terms_jg``, ``ee_pose``
and the others of the generated chain code) by calling MuJoCo on the model's own ``mjModel``/``mjData``,
reached through the addresses of the library the bindings loaded (as the loop in C does,
:mod:`spacecapture.plant.stepper`). The law's ``p`` is a float64 buffer whose bytes hold those addresses
(``engine_bind``). Where no compiler, header or library is found, the MuJoCo Python functions serve: the
same calls, the readable reference (tests/test_engine_model.py holds the two equal).
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..buffers import LAW_BUFFERS, SPATIAL_BUFFERS, c_header
from ..errors import ScenarioError
from ..native import build_key, built_library, cache_dir, find_compiler, symbol_address, write_atomic
from ..scenario import Scenario
from ..scenario.schema import AUTO_SYMBOLIC_LINKS
from .codegen import _C_GENERALIZED_JACOBIAN, _control_source, _declare
from .dynamics import ChainModel, ChaserDynamics

__all__ = ["EngineDynamics", "SpatialEngine", "controller_model", "model_kind"]

_SOURCE = Path(__file__).with_name("engine.c")
#: The MuJoCo functions engine.c calls, in the order engine_bind takes them.
_ENGINE_FUNCTIONS = ("mj_kinematics", "mj_comPos", "mj_makeM", "mj_comVel", "mj_fullM", "mj_rne",
                     "mj_jacSite")  # fmt: skip
_SITE = "contact_face"


def model_kind(scenario: Scenario) -> str:
    """``"symbolic"`` or ``"engine"``: ``control.model``, with ``"auto"`` the symbolic model up to
    :data:`~spacecapture.scenario.schema.AUTO_SYMBOLIC_LINKS` links (a derivation of seconds: the paper's
    chain and the examples') and the engine's beyond."""
    kind = scenario.control.model
    if kind == "auto":
        return "symbolic" if scenario.chaser.n_links <= AUTO_SYMBOLIC_LINKS else "engine"
    return kind


def controller_model(scenario: Scenario) -> ChainModel:
    """The controllers' model of ``scenario``'s chaser, as ``control.model`` chooses (:func:`model_kind`).
    Every place that builds a controller's model calls this, with the scenario the controller believes in
    (``Scenario.believed``)."""
    if model_kind(scenario) == "engine":
        return EngineDynamics(scenario)
    return ChaserDynamics(scenario.chaser)


class EngineDynamics(ChainModel):
    """H(q) qdd + C(q, qd) = Q of the chaser from MuJoCo (the module's docstring), with the coordinates,
    generalized forces and methods of :class:`~spacecapture.model.ChaserDynamics`.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose chaser the model is of (the controller's: ``Scenario.believed``).
    backend : {"c", "python"}, optional
        Default: ``$SPACECAPTURE_BACKEND``, else C where a compiler and MuJoCo's headers and library are
        found, else MuJoCo's Python functions.
    cache : Path, optional
        Folder of the compiled code (default: the user's cache).
    """

    def __init__(self, scenario: Scenario, *, backend: str | None = None, cache: Path | None = None) -> None:
        import mujoco

        from ..plant.scene import chaser_model

        self._chain(scenario.chaser)
        self.model = chaser_model(scenario)
        self.data = mujoco.MjData(self.model)
        _check_coordinates(self.model, self.layout.mjcf_joint_names)
        self._site = self.model.site(_SITE).id
        self._lib = _engine_library(self.n_links, _backend(backend), cache)
        self._e, self._done = np.zeros(0), np.zeros(1 + self.n)  # engine.c's stages done, at which q
        if self._lib is not None:
            self._e = _bind_engine(self._lib, self.model, self.data, self._site, self._done)
        self._bind()

    def _bind(self) -> None:
        q, qd, H, C, J, Jg = self._q, self._qd, self._H, self._C, self._J, self._Jg
        if self._lib is None:
            self._run_H, self._run_C = partial(self._mass_matrix, q, H), partial(self._bias, q, qd, C)
            self._run_X, self._run_J = partial(self._ee_pose, q, self._X), partial(self._ee_jacobian, q, J)
            self._run_A = partial(self._momentum_matrix, q, self._A)
            self._run_terms = self._terms_then_jg(partial(self._terms, q, qd, H, C, J))
            return
        bind = partial(_bound, self._lib, self._e)
        self._run_H = bind("mass_matrix", (q,), (H,))
        self._run_C = bind("bias", (q, qd), (C,))
        self._run_X = bind("ee_pose", (q,), (self._X,))
        self._run_J = bind("ee_jacobian", (q,), (J,))
        self._run_A = bind("momentum_matrix", (q,), (self._A,))
        self._run_terms = bind("terms_jg", (q, qd), (H, C, J, Jg))

    @property
    def backend(self) -> str:
        return "python" if self._lib is None else "c"

    def bind_compiled(
        self, name: str, before: tuple[np.ndarray, ...], after: tuple[np.ndarray, ...]
    ) -> Callable[[], None] | None:
        """A call without arguments of the function ``name`` of the engine's compiled C code (engine.c, the
        shared J_g and the law) on float64 buffers: ``name(*before, p, *after)`` with ``p`` the buffer that
        holds the model's and its data's addresses; None with the Python back end."""
        if self._lib is None:
            return None
        return _bound(self._lib, self._e, name, before, after)

    def compiled_function(self, name: str) -> tuple[int, np.ndarray] | None:
        """The address of the compiled function ``name`` and the ``p`` it takes (the buffer of addresses,
        kept alive by this object with the model and data it points to); None with the Python back end."""
        if self._lib is None:
            return None
        return symbol_address(self._lib, name), self._e

    def _momentum_series(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        if self._lib is None:
            return None
        q, qd = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float)
        out = np.empty((len(q), 3))
        self._lib.momentum_series(q.ctypes.data, qd.ctypes.data, self._e.ctypes.data, out.ctypes.data, len(q))
        return out

    # --- the Python reference: MuJoCo's Python functions, the calls engine.c makes ---------------------

    def _at(self, q: np.ndarray, com: bool = True) -> None:
        import mujoco

        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        if com:
            mujoco.mj_comPos(self.model, self.data)

    def _mass_matrix(self, q: np.ndarray, H: np.ndarray) -> None:
        import mujoco

        self._at(q)
        mujoco.mj_makeM(self.model, self.data)
        mujoco.mj_fullM(self.model, self.data, H)

    def _bias(self, q: np.ndarray, qd: np.ndarray, C: np.ndarray) -> None:
        import mujoco

        self._at(q)
        self.data.qvel[:] = qd
        mujoco.mj_comVel(self.model, self.data)
        mujoco.mj_rne(self.model, self.data, 0, C)

    def _ee_pose(self, q: np.ndarray, X: np.ndarray) -> None:
        self._at(q, com=False)
        R = self.data.site_xmat[self._site]
        turned = q[2] + q[self.layout.joints].sum() + q[-1]
        X[:2] = self.data.site_xpos[self._site][:2]
        X[2] = turned + math.remainder(math.atan2(R[3], R[0]) - turned, 2 * math.pi)  # C's remainder

    def _ee_jacobian(self, q: np.ndarray, J: np.ndarray) -> None:
        self._at(q)
        self._face_jacobian(J)

    def _face_jacobian(self, J: np.ndarray) -> None:
        import mujoco

        jacp, jacr = np.zeros((3, self.n)), np.zeros((3, self.n))
        mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self._site)
        J[:2], J[2] = jacp[:2], jacr[2]

    def _momentum_matrix(self, q: np.ndarray, A: np.ndarray) -> None:
        H = np.zeros((self.n, self.n))
        self._mass_matrix(q, H)
        A[:2] = H[:2]
        A[2] = H[2] + q[0] * H[1] - q[1] * H[0]

    def _terms(self, q: np.ndarray, qd: np.ndarray, H: np.ndarray, C: np.ndarray, J: np.ndarray) -> None:
        self._mass_matrix(q, H)
        self._face_jacobian(J)
        self._bias(q, qd, C)


def _bound(lib: ctypes.CDLL, p: np.ndarray, name: str, before: tuple[np.ndarray, ...],
           after: tuple[np.ndarray, ...]) -> Callable[[], None]:  # fmt: skip
    """``name(*before, p, *after)`` of ``lib`` on those buffers, as a call without arguments."""
    return partial(getattr(lib, name), *(a.ctypes.data for a in (*before, p, *after)))


def _check_coordinates(model: Any, names: tuple[str, ...]) -> None:
    """The engine's coordinates are the symbolic model's: one dof per joint, the joints in coordinate order
    (base x, y, attitude, the links' hinges, the axial slide, the torsional hinge), the base's centre of
    mass at its joints' frame, no gravity (C is then Coriolis and centrifugal terms alone)."""
    import mujoco

    kinds = [mujoco.mjtJoint.mjJNT_SLIDE] * 2 + [mujoco.mjtJoint.mjJNT_HINGE] * (len(names) - 4)
    kinds += [mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE]
    found = tuple(model.joint(i).name for i in range(model.njnt))
    problems = []
    if model.nq != len(names) or model.nv != len(names) or found != names:
        problems.append(f"joints {found}, expected {names}")
    if list(model.jnt_type) != [int(k) for k in kinds]:
        problems.append(f"joint types {list(model.jnt_type)}")
    if np.any(model.body("base").ipos != 0) or np.any(model.opt.gravity != 0):
        problems.append("the base's centre of mass off its joints, or gravity")
    if problems:
        raise AssertionError(f"the chaser's MuJoCo model is not the symbolic model's chain: {problems}")


def _backend(backend: str | None) -> str:
    chosen = backend or os.environ.get("SPACECAPTURE_BACKEND") or "auto"
    if chosen not in ("auto", "c", "python"):
        where = "SPACECAPTURE_BACKEND" if os.environ.get("SPACECAPTURE_BACKEND") == chosen else "backend"
        raise ScenarioError(f"{where} = {chosen!r}: allowed are 'c', 'python' (or unset for automatic)")
    return chosen


@functools.cache
def _functions() -> Any:
    """The addresses of :data:`_ENGINE_FUNCTIONS` in the library the bindings loaded (a C array)."""
    import mujoco

    from ..plant.stepper import _mujoco_library

    lib = _mujoco_library(mujoco)
    assert lib is not None  # _engine_library found it
    return (ctypes.c_void_p * len(_ENGINE_FUNCTIONS))(*(symbol_address(lib, f) for f in _ENGINE_FUNCTIONS))


def _engine_library(
    n_links: int, backend: str, folder: Path | None, spatial: bool = False
) -> ctypes.CDLL | None:
    """The compiled engine model and law of an N-link chain (``spatial``: the spatial law's); None for the
    Python back end or where no compiler, header or MuJoCo library is found (``backend = "c"`` then
    refused in one line)."""
    import mujoco

    from ..plant.stepper import _mujoco_library

    if backend == "python":
        return None
    include = Path(mujoco.__file__).parent / "include"
    cc = find_compiler()
    missing = cc is None or _mujoco_library(mujoco) is None or not (include / "mujoco" / "mujoco.h").exists()
    load = _load_spatial if spatial else _load
    lib = None if missing else load(n_links, cc, str(include), folder or cache_dir())
    if lib is None and backend == "c":
        raise ScenarioError("backend 'c' asked for, but the engine model's C code cannot be built here (no "
                            "compiler, no MuJoCo header or library, or a failing compile; unset "
                            "SPACECAPTURE_BACKEND for MuJoCo's Python functions)")  # fmt: skip
    return lib


def _engine_source(nq: str, nv: str, n: str) -> str:
    """engine.c for a model of ``nq`` positions and ``nv`` rates (``n``: the planar functions' size)."""
    return _SOURCE.read_text().replace("@nq@", nq).replace("@nv@", nv).replace("@n@", n)


def _bind_engine(lib: ctypes.CDLL, model: Any, data: Any, site: int, done: np.ndarray) -> np.ndarray:
    """The ``p`` buffer of an Engine (engine.c's engine_bind) on ``model`` and ``data``; ``done`` (1 +
    nq,) the stages done and at which positions."""
    engine = np.zeros(lib.engine_doubles())
    lib.engine_bind(engine.ctypes.data, model._address, data._address, ctypes.addressof(_functions()), site,
                    done.ctypes.data)  # fmt: skip
    return engine


class SpatialEngine:
    """The spatial law's compiled code (``control/spatial_capture.c``, after engine.c and the header of
    :data:`~spacecapture.buffers.SPATIAL_BUFFERS`) on a chaser-only spatial ``MjModel``, with an
    ``MjData`` of its own: engine.c's Engine bound to them. :attr:`available` is False where no compiler,
    MuJoCo header or library is found, or with ``SPACECAPTURE_BACKEND=python``: the Python reference runs.
    """

    def __init__(self, model: Any, n_links: int, *, cache: Path | None = None) -> None:
        import mujoco

        self.model, self.data = model, mujoco.MjData(model)
        self._lib = _engine_library(n_links, _backend(None), cache, spatial=True)
        self._done = np.zeros(1 + model.nq)
        self._e = np.zeros(0)
        if self._lib is not None:
            self._e = _bind_engine(self._lib, model, self.data, model.site(_SITE).id, self._done)

    @property
    def available(self) -> bool:
        return self._lib is not None

    def bind(
        self, name: str, before: tuple[np.ndarray, ...], after: tuple[np.ndarray, ...]
    ) -> Callable[[], None]:
        """``name(*before, p, *after)`` on float64 buffers, as a call without arguments (C back end only)."""
        assert self._lib is not None
        return _bound(self._lib, self._e, name, before, after)

    def function(self, name: str) -> tuple[int, np.ndarray]:
        """The address of the compiled function ``name`` and the ``p`` it takes (kept alive by this object
        with the model and data it points to)."""
        assert self._lib is not None
        return symbol_address(self._lib, name), self._e


@functools.lru_cache(maxsize=32)
def _load_spatial(n_links: int, cc: str, include: str, folder: Path) -> ctypes.CDLL | None:
    """engine.c for the spatial chaser-only model (a free base: nq = 7 + N + 3, nv = 6 + N + 3), the spatial
    law's header, allocation.c's linear algebra and the spatial law, compiled once and cached."""
    import mujoco

    here = Path(__file__)
    package = here.parent.parent
    control = package / "control"
    sources = (_SOURCE, package / "buffers.py", control / "allocation.c", control / "spatial_capture.c")
    key = build_key(cc, *(p.read_bytes() for p in sources), f"N={n_links};mujoco={mujoco.__version__}")
    target = folder / f"spatial{n_links}-{key}"
    nq, nv = str(n_links + 10), str(n_links + 9)
    law = (control / "spatial_capture.c").read_text()
    # the spatial law calls allocation.c's allocate_rows and Cholesky solve, not the plane's allocate()
    allocation = ('#pragma GCC diagnostic push\n#pragma GCC diagnostic ignored "-Wunused-function"\n'
                  + (control / "allocation.c").read_text() + "\n#pragma GCC diagnostic pop")  # fmt: skip
    law = law.replace("@nq@", nq).replace("@nv@", nv).replace("@N@", str(n_links))
    code = "\n\n".join((_engine_source(nq, nv, nv), c_header(SPATIAL_BUFFERS, n_links), allocation, law))
    if not (target / "spatial.c").exists():
        write_atomic(target / "spatial.c", code)
    lib = built_library(target / "spatial.c", target / "spatial.so", cc, (include,))
    if lib is None:
        return None
    lib.engine_doubles.argtypes, lib.engine_doubles.restype = [], ctypes.c_longlong
    lib.engine_bind.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_longlong, ctypes.c_void_p]
    lib.engine_bind.restype = None
    lib.spatial_capture.argtypes, lib.spatial_capture.restype = [ctypes.c_void_p] * 7, None
    return lib


@functools.lru_cache(maxsize=32)
def _load(n_links: int, cc: str, include: str, folder: Path) -> ctypes.CDLL | None:
    """engine.c, the shared J_g and momentum series, the law's header and the law, for N links, compiled
    once and cached by everything they are built from."""
    import mujoco

    here = Path(__file__)
    package = here.parent.parent
    control = package / "control"
    sources = (_SOURCE, here.with_name("codegen.py"), package / "buffers.py", control / "allocation.c",
               control / "impedance_capture.c")  # fmt: skip
    key = build_key(cc, *(p.read_bytes() for p in sources), f"N={n_links};mujoco={mujoco.__version__}")
    target = folder / f"engine{n_links}-{key}"
    n = str(n_links + 5)
    code = "\n\n".join((_engine_source(n, n, n),
                        _C_GENERALIZED_JACOBIAN.replace("@n@", n).replace("@N@", str(n_links)),
                        c_header(LAW_BUFFERS, n_links),
                        _control_source().replace("@n@", n).replace("@N@", str(n_links))))  # fmt: skip
    if not (target / "engine.c").exists():
        write_atomic(target / "engine.c", code)
    lib = built_library(target / "engine.c", target / "engine.so", cc, (include,))
    if lib is None:
        return None
    _declare(lib)
    lib.engine_doubles.argtypes, lib.engine_doubles.restype = [], ctypes.c_longlong
    lib.engine_bind.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_longlong, ctypes.c_void_p]
    lib.engine_bind.restype = None
    return lib
