"""Tuning throughput: the same study with 1 and with 2 workers, in one run of this script.

    python benchmarks/bench_tune.py [--trials 8] [--duration 10]

Each worker count gets its own LocalCluster, started before the clock starts; the clock covers the study
(asking, running and telling every trial) and its validation. Goal on a 2-core machine: 2 workers >= 1.8x
one.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from spacecapture.campaign.execute import local_cluster
from spacecapture.tune import load_tune, run_tune

TUNE = """
[tune]
strategy = "combined"
trials = {trials}
seed = 1
duration = {duration}
[[parameter]]
key = "control.joint_kp"
low = 25
high = 400
log = true
[[vary]]
key = "initial.target.spin"
values = ["0 deg/s", "1 deg/s", "2 deg/s", "3 deg/s"]
"""


def elapsed(tune, workers: int, folder: Path) -> float:
    with local_cluster(workers) as cluster:
        start = time.perf_counter()
        run_tune(tune, folder, scheduler=cluster.scheduler_address)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--duration", type=float, default=10.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tune.toml"
        path.write_text(TUNE.format(trials=args.trials, duration=args.duration))
        tune = load_tune(path)
        one = elapsed(tune, 1, Path(tmp) / "one")
        two = elapsed(tune, 2, Path(tmp) / "two")
    print(f"{args.trials} trials of 4 runs of {args.duration:g} s (strategy combined)")
    print(f"1 worker:  {one:6.1f} s")
    print(f"2 workers: {two:6.1f} s")
    print(f"speed-up: {one / two:.2f} (goal >= 1.8)")


if __name__ == "__main__":
    main()
