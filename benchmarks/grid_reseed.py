"""How much of a grid's verdict is its navigation's draw: one strategy of a campaign run again on the same
scenarios with other realizations of the sensing noise (each scenario's ``sensing.seed`` shifted by 1, 2,
...; everything else the campaign's own, each run the campaign's ``run_one``), then each scenario's
captures counted over the realizations (a diagnosis on seen scenarios, not a verdict).

    python benchmarks/grid_reseed.py run examples/realistic-grid5.toml --shifts 1,2 --out out/reseed5
    python benchmarks/grid_reseed.py report docs/realistic-grid5/campaign.parquet out/reseed5

A campaign whose ceiling another campaign ran on the same scenarios (the spatial one with the navigation):

    python benchmarks/grid_reseed.py report docs/spatial-campaign-nav/campaign.parquet \
        docs/spatial-campaign-nav-reseed --ceiling combined \
        --ceiling-rows docs/spatial-campaign/campaign.parquet
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool
from pathlib import Path

import pandas as pd

from grid_attribution import passed  # this folder's: met all five, a column per strategy
from spacecapture.campaign.execute import run_one
from spacecapture.campaign.spec import load_campaign, run_specs
from spacecapture.campaign.statistics import mcnemar_exact


def run(path: str, strategy: str, shifts: list[int], out: Path, workers: int) -> None:
    campaign = load_campaign(path)
    specs = [s for s in run_specs(campaign) if s.strategy == strategy]
    if not specs or "sensing.seed" not in specs[0].values:
        raise SystemExit(f"{path}: no {strategy} runs with a sensing seed")
    out.mkdir(parents=True, exist_ok=True)
    for shift in shifts:
        jobs = []
        for spec in specs:
            seed = (int(spec.values["sensing.seed"]) + shift) % 2**32
            jobs.append((spec.model_copy(update={"values": spec.values | {"sensing.seed": float(seed)}}),
                         campaign.base, campaign.campaign.duration))  # fmt: skip
        with Pool(workers) as pool:
            rows = pool.starmap(run_one, jobs, chunksize=4)
        frame = pd.DataFrame(rows).assign(shift=shift)
        frame.to_parquet(out / f"{strategy}-shift{shift}.parquet")
        print(f"shift {shift}: {int(frame.all_passed.sum())} of {len(frame)} met all five")


def report(grid: str, folder: Path, strategy: str, ceiling: str, ceiling_rows: str | None = None) -> None:
    rows = pd.read_parquet(grid)
    if ceiling_rows is not None:  # the ceiling run by another campaign on the same scenarios
        rows = pd.concat([rows, pd.read_parquet(ceiling_rows).query("strategy == @ceiling")])
    met = passed(rows)
    cap = met[ceiling]
    draws = {0: met[strategy]}
    for path in sorted(folder.glob(f"{strategy}-shift*.parquet")):
        frame = pd.read_parquet(path)
        draws[int(frame["shift"].iloc[0])] = frame.set_index("scenario")["all_passed"].astype(bool)
    table = pd.DataFrame(draws).reindex(met.index)
    print(
        f"{strategy} over {len(draws)} realizations of the navigation (the grid's own: shift 0), of "
        f"{ceiling}'s {int(cap.sum())} captures:"
    )
    for shift, got in table.items():
        print(f"  shift {shift}: {int((got & cap).sum())} ({(got & cap).sum() / cap.sum():.1%})")
    shifts = list(table.columns)
    for a, b in zip(shifts, shifts[1:], strict=False):
        only, lost = int((table[b] & ~table[a] & cap).sum()), int((~table[b] & table[a] & cap).sum())
        print(f"  shift {b} against {a}: {only} only in {b}, {lost} only in {a}, McNemar p = "
              f"{mcnemar_exact(only, lost):.2g}")  # fmt: skip
    count = table[cap].sum(axis=1)
    n = len(shifts)
    print(
        f"  captured in every realization {int((count == n).sum())}, in none {int((count == 0).sum())}, "
        f"in some {int(((count > 0) & (count < n)).sum())}; the mean rate {count.mean() / n:.1%}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    go = sub.add_parser("run")
    go.add_argument("campaign")
    go.add_argument("--strategy", default="allocated")
    go.add_argument("--shifts", default="1,2")
    go.add_argument("--out", type=Path, required=True)
    go.add_argument("--workers", type=int, default=2)
    show = sub.add_parser("report")
    show.add_argument("grid")
    show.add_argument("folder", type=Path)
    show.add_argument("--strategy", default="allocated")
    show.add_argument("--ceiling", default="ideal")
    show.add_argument("--ceiling-rows", help="another campaign's rows that hold the ceiling's runs")
    args = parser.parse_args()
    if args.command == "run":
        run(args.campaign, args.strategy, [int(x) for x in args.shifts.split(",")], args.out, args.workers)
    else:
        report(args.grid, args.folder, args.strategy, args.ceiling, args.ceiling_rows)


if __name__ == "__main__":
    main()
