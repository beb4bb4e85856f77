"""The verdict of a campaign by class: per strategy, met all five, and for ``allocated`` the scenarios the
ceiling captured and the bound allows but it did not, sorted by what failed and where in the grid.

    python benchmarks/grid_classes.py docs/realistic-grid/campaign.parquet [--ceiling ideal]
        [--strategy allocated] [--baseline fixed_base]
"""

from __future__ import annotations

import argparse

import pandas as pd

from spacecapture.campaign.statistics import mcnemar_exact

REQUIREMENTS = ["a_distance", "b_velocity", "b_angular_velocity", "c_base_position", "c_base_attitude",
                "d_contact_force", "e_stable_time"]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("rows")
    parser.add_argument("--ceiling", default="ideal")
    parser.add_argument("--strategy", default="allocated")
    parser.add_argument("--baseline", default="fixed_base")
    args = parser.parse_args()
    rows = pd.read_parquet(args.rows)
    by = {name: group.set_index("scenario") for name, group in rows.groupby("strategy")}
    s = by[args.strategy]
    c, b = by[args.ceiling].reindex(s.index), by[args.baseline].reindex(s.index)
    n = len(s)
    print(f"scenarios: {n}")
    for name, g in by.items():
        print(f"  {name}: met all five {int(g['all_passed'].sum())} ({g['all_passed'].mean():.1%}), "
              f"statuses {g['status'].value_counts().to_dict()}")  # fmt: skip
    allowed = s["feasible"].astype(bool)
    reach = c["all_passed"].astype(bool) & allowed
    got = s["all_passed"].astype(bool)
    both = int((got & reach).sum())
    print(f"ceiling captures and the bound allows: {int(reach.sum())}; {args.strategy} meets all five in "
          f"{both} of them ({both / max(int(reach.sum()), 1):.1%})")  # fmt: skip
    if "plan_feasible" in s:
        planned = reach & s["plan_feasible"].eq(True)
        met = int((got & planned).sum())
        print(f"  of them the plan said it could capture: {int(planned.sum())}; {args.strategy} meets all "
              f"five in {met} ({met / max(int(planned.sum()), 1):.1%}); where it said it could not: "
              f"{int((got & reach & ~planned).sum())} of {int((reach & ~planned).sum())}")  # fmt: skip
    unexplained = allowed & ~got
    print(f"unexplained ({args.strategy}: possible by the bound, not captured): {int(unexplained.sum())} "
          f"({unexplained.mean():.1%} of all)")  # fmt: skip
    if "plan_feasible" in s:
        foreseen = unexplained & s["plan_feasible"].eq(False)
        print(f"  of which its plan said before the run it could not: {int(foreseen.sum())} "
              f"({foreseen.mean():.1%} of all)")  # fmt: skip
        diverged = s["status"].eq("diverged")
        print(f"  diverged: {int(diverged.sum())}, of which the plan said it could not: "
              f"{int((diverged & s['plan_feasible'].eq(False)).sum())}")  # fmt: skip
    if "profile_engaged" in s:
        planned = s["plan_duration"].gt(0) & s.get("plan_flown", pd.Series(True, index=s.index)).eq(True)
        idle = planned & s["profile_engaged"].eq(False)
        print(f"  a profile planned and flown by the rules: {int(planned.sum())}; never engaged (the first "
              f"contact below the threshold): {int(idle.sum())}, of which met all five "
              f"{int((idle & got).sum())}")  # fmt: skip
    if "plan_flown" in s:
        unflown = s["plan_flown"].eq(False)
        lost = int((unflown & s["status"].eq("diverged")).sum())
        print(f"  plans not flown (they failed a check): {int(unflown.sum())}, of which met all five "
              f"{int((unflown & got).sum())}; diverged {lost}")  # fmt: skip
    only_s = int((got & ~b["all_passed"].astype(bool)).sum())
    only_b = int((~got & b["all_passed"].astype(bool)).sum())
    print(f"paired with {args.baseline}: only {args.strategy} {only_s}, only {args.baseline} {only_b}, "
          f"exact McNemar p = {mcnemar_exact(only_s, only_b):.3g}")  # fmt: skip
    missed = s[reach & ~got]
    print(f"\n{args.strategy}'s misses where the ceiling captured ({len(missed)}):")
    failed = missed[[f"{r}:passed" for r in REQUIREMENTS]].eq(False)
    print("  requirements failed (a miss may fail several):")
    for r in REQUIREMENTS:
        print(f"    {r}: {int(failed[f'{r}:passed'].sum())}")
    print("  status:", missed["status"].value_counts().to_dict())
    if "plan_feasible" in missed:
        print("  the plan said it could:", missed["plan_feasible"].value_counts(dropna=False).to_dict())
    keys = [k for k in s.columns if k.startswith("value:") and k != "value:sensing.seed"]
    for key in keys:
        values = s[key]
        if values.nunique() <= 4:
            table = pd.DataFrame(
                {
                    "scenarios": values.groupby(values).size(),
                    "ceiling": (values[reach]).groupby(values[reach]).size(),
                    args.strategy: values[reach & got].groupby(values[reach & got]).size(),
                }
            )
            print(f"\n  by {key[6:]}:\n" + table.fillna(0).astype(int).to_string())  # fmt: skip
        else:
            bins = pd.cut(values, 4)
            table = pd.DataFrame(
                {
                    "ceiling": reach.groupby(bins, observed=False).sum(),
                    args.strategy: (reach & got).groupby(bins, observed=False).sum(),
                }
            )
            print(f"\n  by {key[6:]} (quartile bins):\n" + table.to_string())  # fmt: skip


if __name__ == "__main__":
    main()
