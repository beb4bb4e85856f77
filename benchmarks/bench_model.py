"""Model evaluation speed against MuJoCo, and derivation / cache-load times.

Prints, for the paper's 3-link chaser: microseconds per evaluation of H, C, ee_jacobian and
generalized_jacobian together, microseconds per mj_forward of the generated MJCF, and their ratio, all
measured in this run. Goal: ratio <= 2; first derivation <= 30 s; warm load <= 1 s.

    python benchmarks/bench_model.py
"""

from __future__ import annotations

import os
import tempfile
import time
import timeit

import mujoco
import numpy as np

from spacecapture import load_scenario
from spacecapture.model import ChaserDynamics
from spacecapture.plant import chaser_model


def per_call_us(fn, number: int = 20000, repeat: int = 5) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    scenario = load_scenario()
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SPACECAPTURE_CACHE"] = cache
        t0 = time.perf_counter()
        ChaserDynamics(scenario.chaser)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        dyn = ChaserDynamics(scenario.chaser)
        warm = time.perf_counter() - t0

        model = chaser_model(scenario)
        data = mujoco.MjData(model)
        rng = np.random.default_rng(0)
        q = np.concatenate([[0.1, -0.2, 0.3], scenario.initial.arm_angles, [0.01, 0.02]])
        qd = rng.normal(0, 0.2, dyn.n)
        data.qpos[:], data.qvel[:] = q, qd

        t_terms = per_call_us(lambda: dyn.terms(q, qd))
        t_separate = per_call_us(
            lambda: (dyn.mass_matrix(q), dyn.bias(q, qd), dyn.ee_jacobian(q), dyn.generalized_jacobian(q))
        )
        t_forward = per_call_us(lambda: mujoco.mj_forward(model, data))

    print(f"model back end: {dyn.backend}")
    print(f"first derivation + code generation + compile: {cold:.2f} s (goal <= 30 s)")
    print(f"warm start from cache:                        {warm * 1e3:.1f} ms (goal <= 1 s)")
    print(f"H, C, ee_jacobian, generalized_jacobian (terms):   {t_terms:7.2f} us")
    print(f"the same as four separate calls:                   {t_separate:7.2f} us")
    print(f"mj_forward on the same model:                      {t_forward:7.2f} us")
    print(f"ratio terms / mj_forward: {t_terms / t_forward:.2f} (goal <= 2)")


if __name__ == "__main__":
    main()
