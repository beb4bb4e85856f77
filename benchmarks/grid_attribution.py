"""Which realism costs ``allocated`` its captures, on a grid already judged (a diagnosis on seen scenarios,
not a verdict): the grid's own rows (``allocated`` with the spacecraft's actuators and navigation, the
ideal ceiling) beside an attribution campaign's (``allocated`` with the actuators and perfect sensing,
``allocated`` with the navigation and unlimited actuators), per scenario; then the misses by the ratio of
the approach's slope to the friction, and by what the plan did.

    spacecapture campaign examples/realistic-grid5-attribution.toml --out out/attr5 --workers 2
    python benchmarks/grid_attribution.py docs/realistic-grid5/campaign.parquet out/attr5/campaign.parquet

The same joins a spatial campaign's rows and another campaign's on its scenarios (the planar classes
left out):

    python benchmarks/grid_attribution.py docs/spatial-campaign/campaign.parquet \
        docs/spatial-campaign-nav/campaign.parquet --ceiling combined --reference allocated \
        --keep combined,fixed_base,allocated_real --no-classes
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from spacecapture.campaign.statistics import mcnemar_exact

#: The ratio tan(approach angle) / friction in bins: above 1 the friction cannot stop the motion across the
#: face with the normal motion's impulse (what (b)'s 5 mm/s lets remain aside).
SLOPE_BINS = [0.0, 0.25, 0.5, 0.75, 1.0, np.inf]


def passed(rows: pd.DataFrame) -> pd.DataFrame:
    """Met all five, a column per strategy, a row per scenario that every strategy ran."""
    met = rows.pivot(index="scenario", columns="strategy", values="all_passed")
    return met.dropna().astype(bool)


def compare(met: pd.DataFrame, ceiling: str, reference: str, allowed: pd.Series) -> None:
    """Each strategy's captures, of the ceiling's where the bound allows (``allowed``), and paired against
    ``reference``."""
    reach = met[ceiling] & allowed
    print(f"scenarios {len(met)}, {int(allowed.sum())} possible by the bound; {ceiling} meets all five in "
          f"{int(met[ceiling].sum())}, {int(reach.sum())} of them possible")  # fmt: skip
    for name in met.columns:
        got = met[name]
        line = f"  {name}: {int(got.sum())} ({got.mean():.1%}); of {ceiling}'s {int((got & reach).sum())}"
        line += f" ({(got & reach).sum() / max(reach.sum(), 1):.1%})"
        if name != reference:
            only, lost = int((got & ~met[reference]).sum()), int((~got & met[reference]).sum())
            p = mcnemar_exact(only, lost)
            line += f"; against {reference}: {only} only here, {lost} only there, p = {p:.2g}"
        print(line)


def by_slope(rows: pd.DataFrame, met: pd.DataFrame, ceiling: str) -> None:
    """Each strategy's captures among the ceiling's, by tan(approach) / friction."""
    first = rows.drop_duplicates("scenario").set_index("scenario").reindex(met.index)
    ratio = np.tan(first["value:initial.target.approach_angle"]) / first["value:contact.friction"]
    bins = pd.cut(ratio, SLOPE_BINS, right=False)
    print(f"of {ceiling}'s captures, by tan(approach angle) / friction:")
    for interval, group in met[met[ceiling]].groupby(bins[met[ceiling]], observed=True):
        counts = ", ".join(f"{name} {int(group[name].sum())}" for name in met.columns if name != ceiling)
        print(f"  [{interval.left:.2f}, {interval.right:.2f}): {len(group)}; {counts}")


def by_plan(rows: pd.DataFrame, met: pd.DataFrame, strategy: str, ceiling: str) -> None:
    """``strategy``'s misses among the ceiling's captures by what its plan did, and what failed."""
    own = rows[rows.strategy == strategy].set_index("scenario").reindex(met.index)
    flown = own["plan_flown"].fillna(False).astype(bool)
    engaged = own["profile_engaged"].fillna(False).astype(bool)
    kinds = {"unflown": ~flown, "flown, engaged": flown & engaged, "flown, never engaged": flown & ~engaged}
    checks = [c[: -len(":passed")] for c in own.columns if c.endswith(":passed") and "stable" not in c]
    print(f"{strategy} where {ceiling} met all five, by its plan:")
    for name, mask in kinds.items():
        mask = mask & met[ceiling]
        missed = own[mask & ~met[strategy]]
        failed = {c: int((~missed[f"{c}:passed"].astype(bool)).sum()) for c in checks}
        print(f"  {name}: {int(mask.sum())}, met {int((mask & met[strategy]).sum())}; misses fail {failed}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("grid")
    parser.add_argument("attribution")
    parser.add_argument("--ceiling", default="ideal")
    parser.add_argument("--reference", default="allocated")
    parser.add_argument("--keep", default="allocated,ideal", help="the grid's strategies kept")
    parser.add_argument("--no-classes", dest="classes", action="store_false")
    args = parser.parse_args()
    grid, attribution = pd.read_parquet(args.grid), pd.read_parquet(args.attribution)
    kept = grid[grid.strategy.isin(args.keep.split(","))]
    rows = pd.concat([kept, attribution], ignore_index=True)
    met = passed(rows)
    for name in (args.ceiling, args.reference):
        if name not in met.columns:
            kept = ", ".join(met.columns)
            parser.error(f"strategy {name!r} not in the rows kept: {kept} (see --keep)")
    own = rows[rows.strategy == args.reference].set_index("scenario").reindex(met.index)
    compare(met, args.ceiling, args.reference, own["feasible"].astype(bool))
    if args.classes:
        by_slope(rows, met, args.ceiling)
        by_plan(rows, met, args.reference, args.ceiling)


if __name__ == "__main__":
    main()
