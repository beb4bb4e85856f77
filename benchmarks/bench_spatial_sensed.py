"""A sensed spatial run (a scenario with ``[sensing]``) with the Python law against the compiled one: the
seconds of each 40 s run and the five requirements of each, side by side (issue 30).

    python benchmarks/bench_spatial_sensed.py [--scenario examples/spatial-7dof-realistic.toml]
        [--strategy allocated] [--duration 40] [--repeat 1]
    python benchmarks/bench_spatial_sensed.py --profile [--duration 5] [--implementation python]

The runs are interleaved (Python, then compiled, ``--repeat`` times) so that the load of a shared machine
moves both alike; each prints its wall and CPU time (``simulate``, the whole call; the process's CPU time,
which other processes on a shared machine move less) and its loop's (``metadata.wall_time_s``), the best of
each is compared, then the requirements of the last run of each with their verdicts. ``--profile`` runs
one ``simulate`` under cProfile and prints the 30 entries of most cumulative time.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from spacecapture import evaluate, simulate
from spacecapture.scenario.files import load_any_scenario


def _run(scenario, strategy: str, duration: float, implementation: str):
    started, cpu = time.perf_counter(), time.process_time()
    result = simulate(scenario, strategy, duration=duration, implementation=implementation)
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    meta = result.metadata
    print(f"  {implementation}: {wall:.2f} s, cpu {cpu:.2f} s (loop {meta['wall_time_s']:.2f} s; law "
          f"{meta['implementation']}, loop {meta['loop']}), {result.message}", flush=True)  # fmt: skip
    return result, wall, cpu


def _show(label: str, result) -> bool:
    evaluation = evaluate(result)
    values = " ".join(
        f"{k}={c.value:.6g}{'' if c.passed else '(FAIL)'}" for k, c in evaluation.requirements.items()
    )
    print(f"{label}: all five {evaluation.all_passed}, stable since {evaluation.stable_since}\n    {values}")
    return bool(evaluation.all_passed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="examples/spatial-7dof-realistic.toml")
    parser.add_argument("--strategy", default="allocated")
    parser.add_argument("--duration", type=float, default=None, help="default 40 s (--profile: 5 s)")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--implementation", default="auto", choices=("auto", "c", "python"),
                        help="--profile's implementation")  # fmt: skip
    args = parser.parse_args()
    scenario = load_any_scenario(args.scenario)
    if args.profile:
        duration = 5.0 if args.duration is None else args.duration
        profile = cProfile.Profile()
        implementation = args.implementation
        profile.runcall(simulate, scenario, args.strategy, duration=duration, implementation=implementation)
        pstats.Stats(profile).sort_stats("cumulative").print_stats(30)
        return
    duration = 40.0 if args.duration is None else args.duration
    walls: dict[str, list[float]] = {"python": [], "c": []}
    cpus: dict[str, list[float]] = {"python": [], "c": []}
    results = {}
    for _ in range(args.repeat):
        for implementation in walls:
            results[implementation], wall, cpu = _run(scenario, args.strategy, duration, implementation)
            walls[implementation].append(wall)
            cpus[implementation].append(cpu)
    best = {key: min(values) for key, values in walls.items()}
    cpu = {key: min(values) for key, values in cpus.items()}
    print(f"{args.strategy}, {duration:g} s of {args.scenario} (best of {args.repeat}): Python law "
          f"{best['python']:.2f} s, compiled {best['c']:.2f} s: {best['python'] / best['c']:.2f}x; in CPU "
          f"time {cpu['python']:.2f} s and {cpu['c']:.2f} s: {cpu['python'] / cpu['c']:.2f}x")  # fmt: skip
    verdicts = [_show(f"{key} law", results[key]) for key in walls]
    print(f"the same verdict: {verdicts[0] == verdicts[1]}")


if __name__ == "__main__":
    main()
