"""Loop overhead: ``simulate`` against bare ``mj_step`` of the same scene for the same simulated time.

    python benchmarks/bench_loop.py [--strategy none] [--duration 40]

Prints both wall times and their ratio, measured in this run (best of --repeat, interleaved). Goals:
ratio <= 1.3 for strategy ``none`` (the loop, the logging and the zero-order hold), <= 2.0 closed loop.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from spacecapture import load_scenario, simulate
from spacecapture.plant import MujocoPlant


def bare_steps(scenario, duration: float) -> float:
    plant = MujocoPlant(scenario)
    n_steps = int(round(duration / scenario.simulation.physics_step))
    model, data = plant.model, plant.data
    t0 = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def loop(scenario, strategy: str, duration: float) -> float:
    t0 = time.perf_counter()
    result = simulate(scenario, strategy, duration=duration, progress=False)
    wall = time.perf_counter() - t0
    if not result.success:
        raise SystemExit(f"the run did not complete: {result.status}: {result.message}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategy", default="none")
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario()
    bares, ourss = [], []
    for _ in range(args.repeat):  # interleaved, so that drifts of the machine hit both alike
        bares.append(bare_steps(scenario, args.duration))
        ourss.append(loop(scenario, args.strategy, args.duration))
    bare, ours = min(bares), min(ourss)
    steps = round(args.duration / scenario.simulation.physics_step)
    print(f"scene: {args.duration:g} s simulated, {steps} steps of {scenario.simulation.physics_step:g} s")
    print(f"bare mj_step:                {bare:7.3f} s  ({bare / steps * 1e6:6.2f} us/step)")
    print(f"simulate(strategy={args.strategy!r}): {ours:7.3f} s  ({ours / steps * 1e6:6.2f} us/step)")
    print(f"ratio: {ours / bare:.2f}")


if __name__ == "__main__":
    main()
