"""The allocation's cost per sample in C against DAQP's, measured in this run.

On allocation problems of the paper's arm at random states (realistic actuators: 22 N, 1 N*m, 100 N*m;
contact wrenches of 1 N to 300 N), prints microseconds per ``allocate`` of control/allocation.c (compiled
with the package's flags) at level 0 (Eq. 26 met: one solve) and level 1 (relaxed: the solves of the
bisection), and DAQP's time on the same level-0 programs (its own solve time, C, and the Python call), with
the ratios. ``--source FILE`` times another allocation.c (the same ``allocate`` signature), for a before
and after in one session.

    python benchmarks/bench_allocation.py [--source FILE]
"""

from __future__ import annotations

import argparse
import ctypes
import subprocess
import tempfile
import time
from importlib.resources import files
from pathlib import Path

import numpy as np

from spacecapture import load_scenario
from spacecapture.control.allocation import MET, RELAXED, allocation_problem
from spacecapture.model import ChaserDynamics
from spacecapture.native import FLAGS, find_compiler

#: A timing loop over packed problems (M, h, wanted, weights, rho, limits (n - 1), a_max each).
HARNESS = r"""
#include <time.h>
#include "allocation.c"
double time_allocate(int count, int n, const double *data, int repeats, double *levels) {
    const int size = n * n + 3 * n + 1 + (n - 1) + 1;
    double a[n], u[n];
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (int r = 0; r < repeats; ++r)
        for (int k = 0; k < count; ++k) {
            const double *p = data + (long)k * size;
            const double *M = p, *h = p + n * n, *wanted = h + n, *weights = wanted + n;
            levels[k] = allocate(n, M, h, wanted, weights, weights[n], weights + n + 1, weights[2 * n], a, u);
        }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    return (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
}
"""


def problems(count: int, seed: int = 7) -> list[tuple]:
    """Allocation problems of the paper's arm at random states."""
    rng = np.random.default_rng(seed)
    dyn = ChaserDynamics(load_scenario().chaser)
    out = []
    for _ in range(count):
        q = rng.uniform(-np.pi, np.pi, dyn.n)
        q[:2], q[-2] = rng.uniform(-2, 2, 2), rng.uniform(-0.1, 0.1)
        H, C, J, _ = dyn.terms(q, rng.uniform(-1, 1, dyn.n))
        a = slice(0, dyn.layout.n_actuated)
        wrench = rng.normal(size=3) * 10.0 ** rng.uniform(0, 2.5)
        M, h = H[a, a], C[a] - J[:, a].T @ wrench
        wanted = rng.normal(size=6) * 10.0 ** rng.uniform(-2, 0)
        out.append((M, h, wanted, np.r_[np.full(3, 100.0), np.ones(3)], 0.0, (22.0, 1.0, np.full(3, 100.0)),
                    np.radians(80)))  # fmt: skip
    return out


def compiled(source: Path, folder: Path):
    """The timing loop built around ``source`` with the package's flags."""
    cc = find_compiler()
    if cc is None:
        raise SystemExit("no C compiler found: nothing to time")
    (folder / "allocation.c").write_text(source.read_text())
    (folder / "harness.c").write_text(HARNESS)
    lib = folder / "harness.so"
    subprocess.run([*cc.split(), *FLAGS, f"-I{folder}", str(folder / "harness.c"), "-o", str(lib), "-lm"],
                   check=True)  # fmt: skip
    fn = ctypes.CDLL(str(lib)).time_allocate
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    fn.restype = ctypes.c_double
    return fn


def c_time(fn, chosen: list[tuple], repeats: int) -> tuple[float, np.ndarray]:
    """Microseconds per allocate over ``chosen`` (best of 5) and the levels it reached."""
    data = np.concatenate([np.concatenate([M.ravel(), h, w, wt, [rho, lim[0], lim[1]], lim[2], [amax]])
                           for M, h, w, wt, rho, lim, amax in chosen])  # fmt: skip
    levels = np.zeros(len(chosen))
    best = min(fn(len(chosen), 6, data.ctypes.data, repeats, levels.ctypes.data) for _ in range(5))
    return best / (len(chosen) * repeats) * 1e6, levels


def daqp_time(chosen: list[tuple]) -> tuple[float, float]:
    """DAQP on the same programs: microseconds per solve, its own (info solve_time) and the Python call."""
    import daqp

    inner, outer = [], []
    for p in chosen:
        Q, c, A, b = allocation_problem(*p)
        args = (np.ascontiguousarray(Q), c, np.ascontiguousarray(A), np.full(len(b), 1e30), b,
                np.zeros(len(b), dtype=np.intc))  # fmt: skip
        t0 = time.perf_counter()
        _, _, _, info = daqp.solve(*args)
        outer.append(time.perf_counter() - t0)
        inner.append(info["solve_time"])
    return float(np.median(inner)) * 1e6, float(np.median(outer)) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ours = Path(str(files("spacecapture.control") / "allocation.c"))
    parser.add_argument("--source", type=Path, default=ours)
    parser.add_argument("--count", type=int, default=2000)
    args = parser.parse_args()
    every = problems(args.count)
    with tempfile.TemporaryDirectory() as folder:
        fn = compiled(args.source, Path(folder))
        _, levels = c_time(fn, every, 1)
        met = [p for p, level in zip(every, levels, strict=True) if level == MET]
        relaxed = [p for p, level in zip(every, levels, strict=True) if level == RELAXED]
        print(f"{args.source}: {len(met)} problems at level 0, {len(relaxed)} at level 1, "
              f"{len(every) - len(met) - len(relaxed)} other")  # fmt: skip
        ours_us, _ = c_time(fn, met, 200)
        inner, outer = daqp_time(met)
        print(f"level 0: allocate {ours_us:.2f} us; DAQP {inner:.2f} us (its solve time), "
              f"{outer:.1f} us (Python call)")  # fmt: skip
        print(f"  ratio allocate / DAQP's solve time: {ours_us / inner:.2f}; / DAQP's Python call: "
              f"{ours_us / outer:.3f}")  # fmt: skip
        if relaxed:
            slow, _ = c_time(fn, relaxed, 20)
            print(f"level 1: allocate {slow:.2f} us ({slow / ours_us:.1f} x level 0)")


if __name__ == "__main__":
    main()
