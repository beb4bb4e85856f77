"""The spatial closed loop (issue 30's law) against the engine replaying its held commands: ``simulate`` of
a spatial scenario (the whole call: the controller's reset, the loop, the result) against
``mujoco.rollout`` of the same run's applied commands from the same initial state (checked to reproduce
the logged states).

    python benchmarks/bench_spatial_loop.py [--scenario examples/spatial-paper.toml] [--strategy combined]
        [--duration 40] [--repeat 3] [--implementation auto]

Prints the best wall time of each, their ratio (issue 30's goal: <= 1.3x; also of their best CPU times,
which other processes on a shared machine move less), and the runs per core-minute
of ``simulate`` from its best CPU time (the process's, one thread; the goal: >= 20 for a 40 s capture).
``--implementation python`` times the Python reference of the law (and its Python loop); the default
runs the compiled law in the loop in C where the strategy has one (combined, independent, fixed_base;
the metadata's ``implementation`` and ``loop`` are printed).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

from spacecapture import simulate
from spacecapture.plant.spatial_scene import build_spatial_scene
from spacecapture.scenario.files import load_any_scenario
from spacecapture.scenario.spatial import SpatialScenario
from spacecapture.spatial_simulate import spatial_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="examples/spatial-paper.toml")
    parser.add_argument("--strategy", default="combined")
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--implementation", default="auto", choices=("auto", "c", "python"))
    args = parser.parse_args()
    scenario = load_any_scenario(args.scenario)
    if not isinstance(scenario, SpatialScenario):
        raise SystemExit(f"{args.scenario}: not a spatial scenario")
    scene = build_spatial_scene(scenario)
    model = scene.model
    loop, cpu, engine, engine_cpu = [], [], [], []
    for _ in range(args.repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = simulate(
            scenario, args.strategy, duration=args.duration, scene=scene, implementation=args.implementation
        )
        loop.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        qpos, qvel = spatial_state(result)
        steps = len(result.t) - 1  # the log period is the physics step (checked below)
        if not np.isclose(scenario.simulation.log_period, model.opt.timestep):
            raise SystemExit("the replay needs simulation.log_period = physics_step")
        applied = np.zeros((1, steps, model.nv))
        applied[0, :, : result["base_wrench"].shape[1] + result["tau"].shape[1]] = np.c_[
            result["base_wrench"], result["tau"]
        ][:-1]
        data = scene.new_data()
        state0 = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(model, data, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        control_spec = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)
        start, start_cpu = time.perf_counter(), time.process_time()
        states, _ = rollout.rollout(
            model, data, state0[None], applied, control_spec=control_spec, nstep=steps
        )
        engine.append(time.perf_counter() - start)
        engine_cpu.append(time.process_time() - start_cpu)
        nq = model.nq
        replayed = states[0, :, 1 : 1 + nq]
        same = np.abs(replayed - qpos[1:]).max()
        print(f"  loop {loop[-1]:.2f} s (cpu {cpu[-1]:.2f} s), engine {engine[-1]:.3f} s (cpu "
              f"{engine_cpu[-1]:.3f} s), replay's largest qpos difference {same:.1e}")  # fmt: skip
    best_loop, best_engine = min(loop), min(engine)
    ratio, rate = best_loop / best_engine, 60.0 / min(cpu)
    how = f"law {result.metadata['implementation']}, loop {result.metadata['loop']}"
    print(f"{args.strategy} ({how}), {args.duration:g} s: loop {best_loop:.2f} s, engine replaying its "
          f"commands {best_engine:.3f} s, {ratio:.2f}x (in CPU time {min(cpu) / min(engine_cpu):.2f}x); "
          f"{rate:.1f} runs per core-minute")  # fmt: skip


if __name__ == "__main__":
    main()
