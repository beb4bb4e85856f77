"""Turn the symbolic chain into fast numeric code, cached on disk by the chain's structure.

The generated code takes the physical parameters as an input vector, so new numbers never re-derive.
Two back ends share one common-subexpression elimination: C, compiled with the system compiler and loaded
with ctypes (the fast path), and pure Python (used when no compiler is found, when the compiler fails,
which is said in one line with its first error, or on request with ``SPACECAPTURE_BACKEND=python``).
"""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from importlib.metadata import version
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..buffers import LAW_BUFFERS, c_header
from ..native import build_key, built_library, cache_dir, find_compiler, symbol_address, write_atomic

if TYPE_CHECKING:  # sympy is imported only to generate code, never on a warm start
    import sympy as sp

    from . import symbolic

__all__ = ["CompiledChain", "cache_dir", "find_compiler", "load_chain"]

#: Functions generated for each chain: name -> (inputs, outputs).
#: Inputs are among "q", "qd", "p"; outputs are names of SymbolicChain matrices (flattened row-major).
FUNCTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "mass_matrix": (("q", "p"), ("H",)),
    "bias": (("q", "qd", "p"), ("C",)),
    "ee_pose": (("q", "p"), ("ee",)),
    "ee_jacobian": (("q", "p"), ("J",)),
    "momentum_matrix": (("q", "p"), ("A",)),
    "terms": (("q", "qd", "p"), ("H", "C", "J")),
}


def _structure_key(n_links: int, cc: str | None) -> str:
    """Changes whenever anything the generated code depends on changes: the derivation and the printer,
    the parameter and coordinate order (names, layout), the compiled law and its buffers, the number of
    links, SymPy's version, the compiler, the flags and the package version."""
    here = Path(__file__)
    package = here.parent.parent
    sources = (here.with_name("symbolic.py"), here, here.with_name("names.py"), package / "layout.py",
               package / "buffers.py", package / "control" / "allocation.c",
               package / "control" / "impedance_capture.c")  # fmt: skip
    key = build_key(cc, *(path.read_bytes() for path in sources), f"N={n_links};sympy={version('sympy')}")
    return f"chain{n_links}-{key}"


def _inputs(chain: symbolic.SymbolicChain, names: tuple[str, ...]) -> dict[str, list[sp.Symbol]]:
    sym = chain.symbols
    return {name: {"q": sym.q, "qd": sym.qd, "p": sym.p}[name] for name in names}


def _outputs(chain: symbolic.SymbolicChain, names: tuple[str, ...]) -> list[tuple[str, list[sp.Expr]]]:
    return [(name, list(getattr(chain, name))) for name in names]


def _python_function(name: str, chain: symbolic.SymbolicChain) -> str:
    import sympy as sp

    inputs, outputs = FUNCTIONS[name]
    outs = _outputs(chain, outputs)
    flat = [e for _, exprs in outs for e in exprs]
    replacements, reduced = sp.cse(flat, symbols=sp.numbered_symbols("cse"))
    lines = [f"def {name}({', '.join(inputs)}):"]
    for arg, syms in _inputs(chain, inputs).items():
        lines.append(f"    {', '.join(str(s) for s in syms)}, = {arg}")
    for sym, expr in replacements:
        lines.append(f"    {sym} = {sp.pycode(expr, fully_qualified_modules=False)}")
    pos = 0
    results = []
    for _out_name, exprs in outs:
        items = ", ".join(
            sp.pycode(e, fully_qualified_modules=False) for e in reduced[pos : pos + len(exprs)]
        )
        results.append(f"[{items}]")
        pos += len(exprs)
    lines.append(f"    return ({', '.join(results)},)")
    return "\n".join(lines)


def _c_function(name: str, chain: symbolic.SymbolicChain) -> str:
    import sympy as sp

    inputs, outputs = FUNCTIONS[name]
    outs = _outputs(chain, outputs)
    flat = [e for _, exprs in outs for e in exprs]
    replacements, reduced = sp.cse(flat, symbols=sp.numbered_symbols("cse"))
    args = [f"const double *restrict {a}" for a in inputs] + [f"double *restrict out_{o}" for o in outputs]
    lines = [f"void {name}({', '.join(args)}) {{"]
    used = set().union(*(e.free_symbols for e in (*[r for _, r in replacements], *reduced)))
    for arg, syms in _inputs(chain, inputs).items():
        for i, s in enumerate(syms):
            if s in used:  # an unused input would be a warning, and warnings are errors
                lines.append(f"    const double {s} = {arg}[{i}];")
    for sym, expr in replacements:
        lines.append(f"    const double {sym} = {sp.ccode(expr)};")
    pos = 0
    for out_name, exprs in outs:
        for i, e in enumerate(reduced[pos : pos + len(exprs)]):
            lines.append(f"    out_{out_name}[{i}] = {sp.ccode(e)};")
        pos += len(exprs)
    lines.append("}")
    return "\n".join(lines)


# Jg = Jm - Jb Hb^-1 Hbm after `terms`, with a 3x3 Cholesky factorization of the base block Hb (SPD).
_C_GENERALIZED_JACOBIAN = """
void terms_jg(const double *restrict q, const double *restrict qd, const double *restrict p,
              double *restrict H, double *restrict C, double *restrict J, double *restrict Jg) {
    const int n = @n@, N = @N@;
    terms(q, qd, p, H, C, J);
    const double l00 = sqrt(H[0]);
    const double l10 = H[n] / l00, l20 = H[2 * n] / l00;
    const double l11 = sqrt(H[n + 1] - l10 * l10);
    const double l21 = (H[2 * n + 1] - l20 * l10) / l11;
    const double l22 = sqrt(H[2 * n + 2] - l20 * l20 - l21 * l21);
    for (int k = 0; k < N; ++k) {
        const double y0 = H[3 + k] / l00;
        const double y1 = (H[n + 3 + k] - l10 * y0) / l11;
        const double y2 = (H[2 * n + 3 + k] - l20 * y0 - l21 * y1) / l22;
        const double x2 = y2 / l22;
        const double x1 = (y1 - l21 * x2) / l11;
        const double x0 = (y0 - l10 * x1 - l20 * x2) / l00;
        for (int r = 0; r < 3; ++r) {
            const double *Jr = J + r * n;
            Jg[r * N + k] = Jr[3 + k] - (Jr[0] * x0 + Jr[1] * x1 + Jr[2] * x2);
        }
    }
}

void momentum_series(const double *restrict q, const double *restrict qd, const double *restrict p,
                     double *restrict out, long long count) {
    const int n = @n@;
    double A[3 * n];
    for (long long k = 0; k < count; ++k) {
        momentum_matrix(q + k * n, p, A);
        for (int r = 0; r < 3; ++r) {
            double s = 0.0;
            for (int c = 0; c < n; ++c) s += A[r * n + c] * qd[k * n + c];
            out[3 * k + r] = s;
        }
    }
}
"""


def _estimate(n_links: int) -> float:
    """About how long the first derivation of an N-link chain takes [s] (measured on a 2-core machine:
    4.3 s at 5 links, 15 s at 10, 51 s at 14; roughly N^3)."""
    return 0.02 * n_links**3


def _generate(n_links: int, folder: Path, want_c: bool) -> None:
    from . import symbolic

    if n_links > 4:  # the first derivation of a long chain takes a while: say so, once
        import sys

        estimate = _estimate(n_links)
        print(f"deriving the model of a {n_links}-link chain (once per chain; about {estimate:.0f} s here)",
              file=sys.stderr)  # fmt: skip
    chain = symbolic.derive_chain(n_links)
    header = f'"""Generated by spacecapture for a {n_links}-link chain. Do not edit."""\n'
    py = (
        header
        + "from math import sin, cos, sqrt\n\n\n"
        + "\n\n\n".join(_python_function(name, chain) for name in FUNCTIONS)
        + "\n"
    )
    write_atomic(folder / "chain.py", py)
    if want_c:
        c = "#include <math.h>\n\n" + "\n\n".join(_c_function(name, chain) for name in FUNCTIONS)
        c += "\n\n" + _C_GENERALIZED_JACOBIAN.replace("@n@", str(chain.n)).replace("@N@", str(n_links))
        c += "\n\n" + c_header(LAW_BUFFERS, n_links)
        c += "\n" + _control_source().replace("@n@", str(chain.n)).replace("@N@", str(n_links))
        write_atomic(folder / "chain.c", c)


def _control_source() -> str:
    """The compiled control law of the built-in strategies (control/impedance_capture.c, after the
    allocation it calls, control/allocation.c), compiled with the chain's code so that it calls the model
    in C."""
    from importlib.resources import files

    control = files("spacecapture.control")
    return (control / "allocation.c").read_text() + "\n" + (control / "impedance_capture.c").read_text()


@dataclass
class CompiledChain:
    """The numeric functions of one chain structure. ``backend`` is ``"c"`` or ``"python"``."""

    n_links: int
    backend: str
    folder: Path
    _py: ModuleType
    _lib: Any = None

    def bind(self, name: str, inputs: tuple[Any, ...], outputs: tuple[Any, ...]) -> Callable[[], None]:
        """A call without arguments that evaluates ``name`` on the given float64 buffers, in place.

        The buffers are the caller's persistent arrays: fill the inputs, call, read the outputs. Binding
        once keeps the per-call cost to the arithmetic (no argument conversion, no allocation in C).
        """
        if self._lib is not None:
            return partial(getattr(self._lib, name), *(a.ctypes.data for a in (*inputs, *outputs)))
        fn = getattr(self._py, name)
        flat_outputs = [o.reshape(-1) for o in outputs]

        def run() -> None:
            for out, values in zip(flat_outputs, fn(*inputs), strict=True):
                out[:] = values

        return run

    def momentum_series(self, q: np.ndarray, qd: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """[px, py, L] of every row of ``q``, ``qd`` (T, n) in one C call; None with the Python back end."""
        if self._lib is None:
            return None
        q, qd = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(qd, dtype=float)
        out = np.empty((len(q), 3))
        self._lib.momentum_series(q.ctypes.data, qd.ctypes.data, p.ctypes.data, out.ctypes.data, len(q))
        return out

    def address(self, name: str) -> int:
        """The address of the compiled function ``name`` (C back end only)."""
        return symbol_address(self._lib, name)


def _load_python(path: Path, n_links: int) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"spacecapture_generated_chain{n_links}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load the generated model {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    arities = {name: len(inputs) + len(outputs) for name, (inputs, outputs) in FUNCTIONS.items()}
    arities["terms_jg"] = 7
    arities["impedance_capture"] = 7
    for name, arity in arities.items():
        fn = getattr(lib, name)
        fn.argtypes = [ctypes.c_void_p] * arity
        fn.restype = None
    lib.momentum_series.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_longlong]
    lib.momentum_series.restype = None
    return lib


def load_chain(n_links: int, *, backend: str | None = None, folder: Path | None = None) -> CompiledChain:
    """Load the generated code for an N-link chain, deriving and compiling it first if not cached.

    Parameters
    ----------
    n_links : int
        Number of revolute links (>= 1).
    backend : {"c", "python"}, optional
        Default: ``$SPACECAPTURE_BACKEND``, else C where a compiler is found, else Python.
    folder : Path, optional
        Cache folder; default :func:`cache_dir`.
    """
    if n_links < 1:
        raise ValueError(f"n_links = {n_links}: a chain needs at least one link")
    backend = backend or os.environ.get("SPACECAPTURE_BACKEND") or "auto"
    if backend not in ("auto", "c", "python"):
        from ..errors import ScenarioError

        where = "SPACECAPTURE_BACKEND" if os.environ.get("SPACECAPTURE_BACKEND") == backend else "backend"
        raise ScenarioError(f"{where} = {backend!r}: allowed are 'c', 'python' (or unset for automatic)")
    cc = find_compiler() if backend in ("auto", "c") else None
    if backend == "c" and cc is None:
        from ..errors import ScenarioError

        raise ScenarioError("backend 'c' asked for, but no C compiler was found (set CC, or unset "
                            "SPACECAPTURE_BACKEND for the Python back end)")  # fmt: skip
    return _load(n_links, backend, cc, (folder or cache_dir()) / _structure_key(n_links, cc))


@functools.lru_cache(maxsize=32)
def _load(n_links: int, backend: str, cc: str | None, target: Path) -> CompiledChain:
    """The chain's code, loaded once per process (a campaign's runs share it)."""
    want_c = cc is not None
    if not (target / "chain.py").exists() or (want_c and not (target / "chain.c").exists()):
        _generate(n_links, target, want_c)
    module = _load_python(target / "chain.py", n_links)
    if cc is not None:
        lib = built_library(target / "chain.c", target / "chain.so", cc)
        if lib is not None:
            return CompiledChain(n_links, "c", target, module, _declare(lib))
        if backend == "c":  # the compiler's first error is on stderr already (native.compile_shared)
            from ..errors import ScenarioError

            raise ScenarioError(f"backend 'c' asked for, but compiling {target / 'chain.c'} failed")
    return CompiledChain(n_links, "python", target, module)
