"""Rule P's "a plan that fails its checks is not flown", on a grid's rows already run: the rows of
``allocated`` with its profile (the grid's own) and of ``allocated`` at ``control.momentum_budget = 0`` (no
profile: the paper's reference) on the same scenarios and seeds, paired by the plan's feasibility, and the
rule's outcome (the profile's row where its plan holds, the budget-0 row elsewhere: the runs are
deterministic, and the plan is made from the first measurement, before the run).

    python benchmarks/grid_unflown.py docs/realistic-grid4/campaign.parquet \
        docs/realistic-grid4/allocated-2521fd7.parquet docs/realistic-grid4/allocated-budget0.parquet
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd


def main() -> None:
    grid, flown_path, none_path = sys.argv[1:4]
    rows = pd.read_parquet(grid)
    flown = pd.read_parquet(flown_path).set_index("scenario")
    none = pd.read_parquet(none_path).set_index("scenario").loc[flown.index]
    ceiling = rows[rows.strategy == "ideal"].set_index("scenario").loc[flown.index]
    reach = ceiling["all_passed"].astype(bool) & flown["feasible"].astype(bool)
    holds = flown["plan_feasible"].astype(bool)
    for name, mask in (("the plan holds", holds), ("the plan fails a check", ~holds)):
        print(f"{name}: {int(mask.sum())} scenarios, {int((mask & reach).sum())} of the ceiling's captures")
        for label, r in (("with the profile", flown), ("without (budget 0)", none)):
            met = int((mask & reach & r["all_passed"].astype(bool)).sum())
            print(f"  {label}: met all five {met}; diverged {int((mask & r['status'].eq('diverged')).sum())}")
    rule = pd.Series(np.where(holds, flown["all_passed"], none["all_passed"]), index=flown.index).astype(bool)
    diverged = np.where(holds, flown["status"].eq("diverged"), none["status"].eq("diverged"))
    print(f"the rule: met all five {int(rule.sum())} of {len(rule)}, {int((rule & reach).sum())} of the "
          f"ceiling's {int(reach.sum())}; diverged {int(diverged.sum())}")  # fmt: skip


if __name__ == "__main__":
    main()
