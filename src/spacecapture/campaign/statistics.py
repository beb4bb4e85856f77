"""The statistics of a campaign: success rates with Wilson intervals, and paired comparisons of strategies
on the same scenarios with the exact McNemar test (scipy.stats)."""

from __future__ import annotations

import itertools
import math
from typing import Any

__all__ = ["mcnemar_exact", "paired_counts", "wilson_interval"]


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a success rate; (nan, nan) for no trials."""
    from scipy import stats

    if trials == 0:
        return math.nan, math.nan
    ci = stats.binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value: under the null hypothesis that both strategies succeed equally
    often, the discordant pairs split as a fair coin (a binomial test of ``only_a`` of ``only_a + only_b``
    at 1/2). 1 when there is no discordant pair."""
    from scipy import stats

    n = only_a + only_b
    return 1.0 if n == 0 else float(stats.binomtest(only_a, n, 0.5).pvalue)


def paired_counts(table: Any, column: str = "all_passed") -> list[dict[str, Any]]:
    """For each pair of strategies, over the scenarios both ran: ``both``, ``only_a``, ``only_b``,
    ``neither`` (by ``column``, a pass/fail column of the rows) and the exact McNemar ``p_value``.

    ``table`` is the campaign's rows (a pandas DataFrame with ``scenario``, ``strategy`` and ``column``);
    with an ``identity`` column (what decides a run's result), a pair of runs that repeats another pair
    exactly is counted once.
    """
    wide = table.pivot_table(index="scenario", columns="strategy", values=column, aggfunc="first")
    same = None
    if "identity" in table:
        same = table.pivot_table(index="scenario", columns="strategy", values="identity", aggfunc="first")
    strategies = list(dict.fromkeys(table["strategy"]))
    out = []
    for a, b in itertools.combinations(strategies, 2):
        pair = wide[[a, b]].dropna().astype(bool)
        if same is not None:
            pair = pair[~same.loc[pair.index, [a, b]].duplicated().to_numpy()]
        pa, pb = pair[a].to_numpy(), pair[b].to_numpy()
        counts = {
            "both": int((pa & pb).sum()),
            "only_a": int((pa & ~pb).sum()),
            "only_b": int((~pa & pb).sum()),
            "neither": int((~pa & ~pb).sum()),
        }
        out.append({"a": a, "b": b, **counts, "scenarios": int(len(pair)),
                    "p_value": mcnemar_exact(counts["only_a"], counts["only_b"])})  # fmt: skip
    return out
