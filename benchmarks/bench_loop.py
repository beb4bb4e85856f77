"""The closed loop against the engine doing the same work: ``simulate`` against MuJoCo's own C loop
(``mujoco.rollout``) replaying that run's held commands from the same initial state (the same states and
contacts).

    python benchmarks/bench_loop.py [--strategies combined,none] [--duration 40] [--repeat 5]
        [--scenario FILE] [--implementation auto|c|python]

For each strategy: one run gives the commands; each replay is checked to reproduce every logged state to
the last bit; then, interleaved, best of --repeat, in this process:

- ``loop``: ``simulate`` (the closed loop: set-up, the loop, the result's channels);
- ``engine``: ``mujoco.rollout`` of the held commands (the engine alone, stepping in C);
- ``held``: ``simulate`` with a law in C that replays the held commands (the loop, its logging and checks,
  no control law);
- ``py-mj_step``: a Python loop of ``mj_step`` with the held commands (what any Python loop pays).

Per physics step: engine; logging = held - engine (the loop's copies, checks and set-up); control = loop -
held (the control law, and for a controller in Python its calls). Goals: combined <= 1.3x the engine,
none <= 1.1x.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from spacecapture import Command, load_scenario, simulate
from spacecapture.control.compiled import LawInC
from spacecapture.plant import MujocoPlant
from spacecapture.plant.stepper import c_loop_available
from spacecapture.scenario.schema import Actuators

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.helpers import replay_commands_address  # noqa: E402  (test support, not shipped)


class HeldCommands:
    """Replays a table of commands, one row per control sample; in C where the loop runs in C."""

    def __init__(self, table: np.ndarray) -> None:
        self.table = np.ascontiguousarray(table, dtype=float)

    def reset(self, scenario, first) -> None:
        self._row = np.zeros(1)

    def __call__(self, t, m) -> Command:
        row = self.table[int(self._row[0])]
        self._row[0] += 1
        return Command(row[:3].copy(), row[3:].copy())

    def law_in_c(self) -> LawInC | None:
        if not c_loop_available():
            return None
        n_act = self.table.shape[1]
        return LawInC(replay_commands_address(), np.array([float(n_act)]), self.table.reshape(-1),
                      self._row, np.zeros(n_act))  # fmt: skip


def _states(result) -> np.ndarray:
    parts = ("q", "target_pose", "qd", "target_twist")
    return np.column_stack([result.t, *(result[part] for part in parts)])


def engine(scenario, commands: np.ndarray, k_ctrl: int, n_steps: int) -> tuple[float, np.ndarray]:
    """``mujoco.rollout`` with the held commands (applied forces, one row per step): its time, its states."""
    plant = MujocoPlant(scenario)
    model, data = plant.model, plant.data
    per_step = np.repeat(commands, k_ctrl, axis=0)[:n_steps]
    control = np.zeros((len(per_step), model.nv))
    control[:, plant.layout.actuated] = per_step
    full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    initial = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, initial, full)
    t0 = time.perf_counter()
    spec, warm = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED), data.qacc_warmstart.copy()
    state, _ = rollout.rollout(model, data, initial, control, control_spec=spec, initial_warmstart=warm)
    wall = time.perf_counter() - t0
    return wall, state[0, :, : plant.state_size]


def python_steps(scenario, commands: np.ndarray, k_ctrl: int, n_steps: int) -> float:
    """A Python loop of bare ``mj_step`` with the held commands."""
    plant = MujocoPlant(scenario)
    model, data = plant.model, plant.data
    applied, step = data.qfrc_applied[plant.layout.actuated], mujoco.mj_step
    t0 = time.perf_counter()
    for k in range(n_steps):
        if k % k_ctrl == 0:
            applied[:] = commands[k // k_ctrl]
        step(model, data)
    return time.perf_counter() - t0


def _timed(run, scenario, strategy, duration: float, implementation: str) -> float:
    t0 = time.perf_counter()
    run(scenario, strategy, duration=duration, progress=False, implementation=implementation)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategies", default="combined,none")
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--scenario", default=None, help="a scenario file (default: the paper's)")
    parser.add_argument("--implementation", default="auto", choices=("auto", "c", "python"))
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    impl = args.implementation
    sim, duration = scenario.simulation, args.duration
    k_ctrl = sim.steps_per(sim.control_period, "control_period")
    k_log = sim.steps_per(sim.log_period, "log_period")
    if k_log != 1:
        raise SystemExit("the check of the replays needs a log at every physics step (simulation.log_period)")
    n_steps = int(round(args.duration / sim.physics_step))
    loop_kind = "C" if c_loop_available() and impl != "python" else "Python"
    print(f"scene: {args.duration:g} s, {sim.integrator} at {sim.physics_step:g} s, control every "
          f"{sim.control_period:g} s; the loop in {loop_kind} (implementation={impl}); best of "
          f"{args.repeat}, interleaved")  # fmt: skip
    print(f"{'strategy':12s} {'loop [s]':>9s} {'engine [s]':>10s} {'ratio':>6s} {'held':>6s} "
          f"{'py-mj_step':>10s}   per step [us]: {'engine':>7s} {'logging':>8s} {'control':>8s}")  # fmt: skip
    for strategy in args.strategies.split(","):
        first = simulate(scenario, strategy, duration=args.duration, progress=False, implementation=impl)
        if len(first.t) != n_steps + 1:
            raise SystemExit(f"{strategy}: {first.message}; the benchmark needs a completed run")
        commands = np.column_stack([first["base_wrench"], first["tau"]])[:-1:k_ctrl]
        held = HeldCommands(commands)
        # the logged commands are the applied ones, already within the actuator limits: replayed without
        # the limits (saturating them again could round their last bit differently)
        unlimited = scenario.model_copy(update={"chaser": scenario.chaser.model_copy(update={
            "actuators": Actuators()})})  # fmt: skip
        logged = _states(first)
        _, replayed = engine(scenario, commands, k_ctrl, n_steps)
        if not np.array_equal(replayed, logged[1:]):
            raise SystemExit(f"{strategy}: the engine's replay did not reproduce the run's states exactly")
        if not np.array_equal(
            _states(simulate(unlimited, held, duration=duration, progress=False, implementation=impl)), logged
        ):
            raise SystemExit(f"{strategy}: the held commands did not reproduce the run's states exactly")
        times: dict[str, list[float]] = {"loop": [], "engine": [], "held": [], "python": []}
        for _ in range(args.repeat):  # interleaved, so that drifts of the machine hit all alike
            times["loop"].append(_timed(simulate, scenario, strategy, duration, impl))
            times["engine"].append(engine(scenario, commands, k_ctrl, n_steps)[0])
            times["held"].append(_timed(simulate, unlimited, HeldCommands(commands), duration, impl))
            times["python"].append(python_steps(scenario, commands, k_ctrl, n_steps))
        best = {key: min(values) for key, values in times.items()}
        per = 1e6 / n_steps
        loop, eng, held_t = best["loop"], best["engine"], best["held"]
        print(f"{strategy:12s} {loop:9.3f} {eng:10.3f} {loop / eng:6.2f} {held_t / eng:6.2f} "
              f"{best['python'] / eng:10.2f}   {'':14s} {eng * per:7.2f} {(held_t - eng) * per:8.2f} "
              f"{(loop - held_t) * per:8.2f}")  # fmt: skip
    print("ratio, held, py-mj_step: times the engine's")


if __name__ == "__main__":
    main()
