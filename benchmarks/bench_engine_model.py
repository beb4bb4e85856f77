"""The closed loop with the controllers' model from the engine against the symbolic model's, in one run
(issue 29's goals: the loop with ``control.model = "engine"`` costs <= 1.1x the symbolic model's; the
paper's capture's requirement values agree to 1e-4 relative).

    python benchmarks/bench_engine_model.py [--strategies combined,allocated] [--duration 40]
        [--repeat 5] [--scenario FILE] [--implementation auto|c|python]

For each strategy: ``simulate`` with ``control.model`` = "symbolic" and = "engine", interleaved, best of
--repeat, in this process (the compiled model and law built before the first timing); the ratio of the
two; then the requirement values of each (``evaluate``) and their relative difference, and each
difference relative to the requirement's threshold. The per-call cost of ``terms_jg`` (what the law calls
once per sample) is printed beside it, through ctypes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spacecapture import load_scenario, simulate
from spacecapture.model import ChaserDynamics, EngineDynamics
from spacecapture.plant.scene import initial_chaser_state
from spacecapture.requirements import evaluate

KINDS = ("symbolic", "engine")


def _with_model(scenario, kind: str):
    return scenario.model_copy(update={"control": scenario.control.model_copy(update={"model": kind})})


def _timed(scenario, strategy: str, duration: float, implementation: str) -> float:
    t0 = time.perf_counter()
    simulate(scenario, strategy, duration=duration, progress=False, implementation=implementation)
    return time.perf_counter() - t0


def _per_call(scenario, calls: int = 20000) -> dict[str, float]:
    """Microseconds per ``terms_jg`` of each model through its bound call."""
    q, qd = initial_chaser_state(scenario)
    out = {}
    for kind, dyn in (("symbolic", ChaserDynamics(scenario.chaser)), ("engine", EngineDynamics(scenario))):
        dyn.terms(q, qd)
        run = dyn._run_terms
        t0 = time.perf_counter()
        for _ in range(calls):
            run()
        out[kind] = (time.perf_counter() - t0) / calls * 1e6
    return out


def _requirements(scenarios: dict, strategy: str, duration: float, impl: str) -> None:
    evaluations = {}
    for kind, scenario in scenarios.items():
        result = simulate(scenario, strategy, duration=duration, progress=False, implementation=impl)
        evaluations[kind] = evaluate(result, scenario, metrics=False)
    sym, eng = evaluations["symbolic"], evaluations["engine"]
    print(f"  stable since {sym.stable_since} s (symbolic), {eng.stable_since} s (engine); all passed "
          f"{sym.all_passed}, {eng.all_passed}")  # fmt: skip
    print(f"  {'requirement':20s} {'symbolic':>14s} {'engine':>14s} {'relative':>9s} {'/threshold':>10s}")
    for key, want in sym.requirements.items():
        got = eng.requirements[key].value
        diff = abs(got - want.value)
        rel = diff / abs(want.value) if want.value else (0.0 if diff == 0 else np.inf)
        print(f"  {key:20s} {want.value:14.8g} {got:14.8g} {rel:9.2e} {diff / want.threshold:10.2e}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategies", default="combined,allocated")
    parser.add_argument("--duration", type=float, default=40.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--scenario", default=None, help="a scenario file (default: the paper's)")
    parser.add_argument("--implementation", default="auto", choices=("auto", "c", "python"))
    args = parser.parse_args()
    base = load_scenario(args.scenario)
    scenarios = {kind: _with_model(base, kind) for kind in KINDS}
    impl, duration = args.implementation, args.duration
    calls = _per_call(base)
    print(f"{base.chaser.n_links} links, {duration:g} s, implementation={impl}, best of {args.repeat}, "
          f"interleaved; terms_jg per call: symbolic {calls['symbolic']:.2f} us, engine "
          f"{calls['engine']:.2f} us")  # fmt: skip
    for strategy in args.strategies.split(","):
        for scenario in scenarios.values():  # built and compiled before the timings
            simulate(scenario, strategy, duration=0.01, progress=False, implementation=impl)
        times: dict[str, list[float]] = {kind: [] for kind in KINDS}
        for _ in range(args.repeat):
            for kind, scenario in scenarios.items():
                times[kind].append(_timed(scenario, strategy, duration, impl))
        best = {kind: min(values) for kind, values in times.items()}
        print(f"{strategy}: loop symbolic {best['symbolic']:.3f} s, engine {best['engine']:.3f} s, ratio "
              f"{best['engine'] / best['symbolic']:.3f} (goal <= 1.1)")  # fmt: skip
        _requirements(scenarios, strategy, duration, impl)


if __name__ == "__main__":
    main()
