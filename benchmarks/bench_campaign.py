"""Campaign throughput: runs per minute with 1 and with 2 workers, in one run of this script.

    python benchmarks/bench_campaign.py [--runs 24] [--duration 20] [--strategy combined] [--scenario FILE]

Each worker count gets its own LocalCluster, started before the clock starts (a real campaign pays the
start-up once); the clock covers submitting the runs, running them and writing every row. Goal on a
2-core machine: 2 workers >= 1.8x one.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from spacecapture.campaign import load_campaign, run_campaign
from spacecapture.campaign.execute import local_cluster

CAMPAIGN = """
[campaign]
strategies = ["{strategy}"]
{scenario}
seed = 1
duration = {duration}
[[vary]]
key = "initial.target.speed"
start = 0.08
stop = 0.22
num = {runs}
"""


def throughput(campaign, workers: int, folder: Path) -> float:
    with local_cluster(workers) as cluster:
        # warm each worker (imports, generated code) outside the clock, as a long campaign amortizes it
        run_campaign(
            campaign, folder / "warm", scheduler=cluster.scheduler_address, progress=False, limit=workers
        )
        start = time.perf_counter()
        table = run_campaign(campaign, folder / "timed", scheduler=cluster.scheduler_address, progress=False)
        elapsed = time.perf_counter() - start
    assert (table["status"] == "completed").all()
    return len(table) / elapsed * 60.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--strategy", default="combined")
    parser.add_argument("--scenario", default=None, help="a base scenario file (default: the paper's)")
    args = parser.parse_args()
    base = f'scenario = "{Path(args.scenario).resolve()}"' if args.scenario else ""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = tmp / "bench.toml"
        path.write_text(CAMPAIGN.format(duration=args.duration, runs=args.runs, strategy=args.strategy,
                                        scenario=base))  # fmt: skip
        campaign = load_campaign(path)
        one = throughput(campaign, 1, tmp / "one")
        two = throughput(campaign, 2, tmp / "two")
    print(f"{args.runs} runs of {args.duration:g} s (strategy {args.strategy}, scenario "
          f"{args.scenario or 'the paper'})")  # fmt: skip
    print(f"1 worker:  {one:6.1f} runs/min (per core-minute)")
    print(f"2 workers: {two:6.1f} runs/min")
    print(f"speed-up: {two / one:.2f} (goal >= 1.8)")


if __name__ == "__main__":
    main()
