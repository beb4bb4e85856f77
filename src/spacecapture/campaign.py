"""Robustness campaigns: many scenarios, each a row of metrics, run on dask.distributed, resumable.

A campaign file (TOML) names a base scenario, the strategies, a seed, the varied keys and the number of
random samples::

    [campaign]
    scenario = "base.toml"        # optional, relative to the campaign file; default: the paper's
    strategies = ["combined", "independent"]
    seed = 2020
    samples = 0                   # random draws of the distribution keys
    duration = 40                 # optional, s

    [[vary]]                      # a grid: values, or start/stop/num
    key = "initial.target.speed"
    start = 0.05
    stop = 0.25
    num = 5

    [[vary]]                      # a distribution: uniform (low, high) or normal (mean, std, low/high bounds)
    key = "target.mass"
    distribution = "normal"
    mean = 115
    std = 10
    low = 80

The runs are the product of the grid values, times the random draws (if any), times the strategies. Every
run has its own seed from the campaign seed, so the same file gives the same rows.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
import time
import tomllib
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ScenarioError
from .scenario import format_validation_error, load_scenario, scenario_from_dict

__all__ = ["Campaign", "RunSpec", "load_campaign", "run_campaign", "run_one", "summarize"]

ROWS_DIR = "rows"
TABLE_FILE = "campaign.parquet"

_NUMBER = float | int | str


class Vary(BaseModel):
    """One varied scenario key: a grid (``values`` or ``start``/``stop``/``num``) or a distribution."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    key: str = Field(description="dotted scenario key, e.g. initial.target.speed or control.base_kp[0]")
    values: list[_NUMBER] | None = None
    start: _NUMBER | None = None
    stop: _NUMBER | None = None
    num: int | None = Field(None, ge=1)
    distribution: Literal["uniform", "normal"] | None = None
    low: _NUMBER | None = None
    high: _NUMBER | None = None
    mean: _NUMBER | None = None
    std: _NUMBER | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> Vary:
        grid_values = self.values is not None
        grid_range = any(v is not None for v in (self.start, self.stop, self.num))
        kinds = [grid_values, grid_range, self.distribution is not None]
        if sum(kinds) != 1:
            raise ValueError(
                f"vary '{self.key}': give exactly one of values = [...], start/stop/num, or distribution"
            )
        if grid_range and None in (self.start, self.stop, self.num):
            raise ValueError(f"vary '{self.key}': a range needs start, stop and num")
        if self.distribution == "uniform" and (self.low is None or self.high is None):
            raise ValueError(f"vary '{self.key}': a uniform distribution needs low and high")
        if self.distribution == "normal" and (self.mean is None or self.std is None):
            raise ValueError(
                f"vary '{self.key}': a normal distribution needs mean and std (low/high optional)"
            )
        if grid_values and not self.values:
            raise ValueError(f"vary '{self.key}': values is empty")
        return self

    @property
    def is_grid(self) -> bool:
        return self.distribution is None


class CampaignSection(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    scenario: str | None = Field(None, description="base scenario file, relative to the campaign file")
    strategies: list[str] = Field(["combined"], min_length=1)
    seed: int = Field(0, ge=0)
    samples: int = Field(0, ge=0, description="random draws of the distribution keys")
    duration: float | None = Field(None, gt=0)


class Campaign(BaseModel):
    """A validated campaign. ``base`` is the scenario as data; ``folder`` resolves relative paths."""

    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)

    campaign: CampaignSection = CampaignSection()
    vary: list[Vary] = Field(default_factory=list)
    base: dict = Field(default_factory=dict, exclude=True)
    source: str = Field("campaign", exclude=True)

    @model_validator(mode="after")
    def _check(self) -> Campaign:
        from .control import strategy_names

        unknown = [s for s in self.campaign.strategies if s not in strategy_names()]
        if unknown:
            raise ValueError(
                f"campaign.strategies: unknown {unknown}; registered: {', '.join(strategy_names())}"
            )
        keys = [v.key for v in self.vary]
        if len(set(keys)) != len(keys):
            raise ValueError(f"vary: a key appears twice in {keys}")
        if any(not v.is_grid for v in self.vary) and self.campaign.samples == 0:
            raise ValueError(
                "campaign.samples = 0, but distributions are given: set the number of random draws"
            )
        return self


_INDEX = re.compile(r"^(\w+)\[(\d+)\]$")


def _set_key(data: dict, key: str, value: Any) -> None:
    """Set a dotted key (with ``name[i]`` list indices) in nested scenario data, creating tables."""
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        match = _INDEX.match(part)
        name, index = (match.group(1), int(match.group(2))) if match else (part, None)
        if index is None:
            if last:
                node[name] = value
            else:
                node = node.setdefault(name, {})
        else:
            seq = node.get(name)
            if not isinstance(seq, list) or index >= len(seq):
                raise ScenarioError(f"vary key '{key}': '{name}' has no entry [{index}]")
            if last:
                seq[index] = value
            else:
                node = seq[index]


def _get_key(data: Any, key: str) -> Any:
    node = data
    for part in key.split("."):
        match = _INDEX.match(part)
        node = node[match.group(1)][int(match.group(2))] if match else node[part]
    return node


def _to_si(base: dict, key: str, value: Any, source: str) -> float:
    """A value of ``key`` in SI units, converted the way the scenario converts it (unit strings allowed)."""
    data = copy.deepcopy(base)
    _set_key(data, key, value)
    scenario = scenario_from_dict(data, source=f"{source}: vary {key}")
    return float(_get_key(scenario.model_dump(), key))


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file. Raises :class:`ScenarioError` naming the field and value."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read campaign file ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    try:
        campaign = Campaign.model_validate({**raw, "source": str(path)})
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(exc, str(path))) from None
    base_file = campaign.campaign.scenario
    if base_file is not None:
        base_path = (path.parent / base_file).resolve()
        load_scenario(base_path)  # validates it, with its own errors
        base = tomllib.loads(base_path.read_text(encoding="utf-8"))
    else:
        base = {}
    campaign = campaign.model_copy(update={"base": base})
    # every varied key must exist and accept its values: check the extremes now, not in a worker
    for vary in campaign.vary:
        probes = vary.values or [
            v for v in (vary.start, vary.stop, vary.low, vary.high, vary.mean) if v is not None
        ]
        for probe in probes:
            _to_si(base, vary.key, probe, str(path))
    return campaign


class RunSpec(BaseModel):
    """One run of a campaign: its index, strategy, seed and the scenario values it sets (SI)."""

    model_config = ConfigDict(frozen=True)

    index: int
    strategy: str
    seed: int
    values: dict[str, float]


def _grid_values(campaign: Campaign, vary: Vary) -> list[float]:
    source = campaign.source
    if vary.values is not None:
        return [_to_si(campaign.base, vary.key, v, source) for v in vary.values]
    start = _to_si(campaign.base, vary.key, vary.start, source)
    stop = _to_si(campaign.base, vary.key, vary.stop, source)
    return [float(v) for v in np.linspace(start, stop, vary.num)]


def _draw(campaign: Campaign, vary: Vary, rng: np.random.Generator) -> float:
    si = lambda v: None if v is None else _to_si(campaign.base, vary.key, v, campaign.source)  # noqa: E731
    low, high = si(vary.low), si(vary.high)
    if vary.distribution == "uniform":
        return float(rng.uniform(low, high))
    mean, std = si(vary.mean), abs(si(vary.std))
    for _ in range(10_000):  # a normal truncated to [low, high] by rejection
        value = float(rng.normal(mean, std))
        if (low is None or value >= low) and (high is None or value <= high):
            return value
    raise ScenarioError(f"vary '{vary.key}': no draw of normal({mean}, {std}) fell within [{low}, {high}]")


def run_specs(campaign: Campaign) -> list[RunSpec]:
    """Every run of the campaign, in a fixed order: grid point, then draw, then strategy."""
    grid = [v for v in campaign.vary if v.is_grid]
    dists = [v for v in campaign.vary if not v.is_grid]
    grid_points = list(itertools.product(*[_grid_values(campaign, v) for v in grid])) or [()]
    seq = np.random.SeedSequence(campaign.campaign.seed)
    draw_rng = np.random.default_rng(seq.spawn(1)[0])
    draws = [{v.key: _draw(campaign, v, draw_rng) for v in dists} for _ in range(campaign.campaign.samples)]
    draws = draws or [{}]
    combos = [(point, draw) for point in grid_points for draw in draws]
    n_runs = len(combos) * len(campaign.campaign.strategies)
    seeds = np.random.SeedSequence(campaign.campaign.seed).generate_state(n_runs)
    specs = []
    for point, draw in combos:
        values = {v.key: x for v, x in zip(grid, point, strict=True)} | draw
        for strategy in campaign.campaign.strategies:
            index = len(specs)
            specs.append(RunSpec(index=index, strategy=strategy, seed=int(seeds[index]), values=values))
    return specs


def run_one(spec: RunSpec, base: dict, duration: float | None) -> dict:
    """One run, as a row. Never raises: a run that diverges or fails is a row with its status and message."""
    from .evaluate import evaluate
    from .simulate import simulate

    row: dict[str, Any] = {"index": spec.index, "strategy": spec.strategy, "seed": spec.seed}
    row.update({f"value:{k}": v for k, v in spec.values.items()})
    start = time.perf_counter()
    try:
        data = copy.deepcopy(base)
        for key, value in spec.values.items():
            _set_key(data, key, value)
        scenario = scenario_from_dict(data, source=f"run {spec.index}")
        result = simulate(scenario, spec.strategy, duration=duration, progress=False)
        evaluation = evaluate(result, scenario)
        row.update({"status": result.status.value, "message": result.message})
        for name, check in evaluation.requirements.items():
            row[f"{name}:value"] = check.value
            row[f"{name}:passed"] = check.passed
        row["all_passed"] = evaluation.all_passed
        row["stable_since"] = evaluation.stable_since if evaluation.stable_since is not None else math.nan
    except Exception as exc:  # a campaign records failures as data (STYLE.md: throw=False for batches)
        row.update({"status": "error", "message": f"{type(exc).__name__}: {exc}", "all_passed": False})
    row["wall_time_s"] = time.perf_counter() - start
    return row


def _row_path(folder: Path, index: int) -> Path:
    return folder / ROWS_DIR / f"run-{index:06d}.parquet"


def _write_row(folder: Path, row: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = _row_path(folder, row["index"])
    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist([row]), tmp)
    os.replace(tmp, path)  # a row file is there whole or not at all


def load_rows(folder: str | Path):
    """All rows written so far, one per run, sorted by index (a pandas DataFrame)."""
    import pandas as pd
    import pyarrow.parquet as pq

    files = sorted((Path(folder) / ROWS_DIR).glob("run-*.parquet"))
    if not files:
        return pd.DataFrame()
    frames = [pq.read_table(f).to_pandas() for f in files]
    return pd.concat(frames, ignore_index=True).sort_values("index").reset_index(drop=True)


def run_campaign(
    campaign: Campaign,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    limit: int | None = None,
):
    """Run a campaign on dask.distributed; write each row to Parquet as it finishes.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster (default: one per core). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``).
    resume : bool
        Skip the runs whose rows are already in ``out``; without it, ``out`` must not hold rows.
    limit : int, optional
        Run at most this many of the remaining runs (an interruption on purpose).

    Returns
    -------
    pandas.DataFrame
        Every row in ``out``, sorted by run index; also written to ``out/campaign.parquet``.
    """
    from dask.distributed import Client, as_completed

    folder = Path(out)
    rows_dir = folder / ROWS_DIR
    done = {int(p.stem.split("-")[1]) for p in rows_dir.glob("run-*.parquet")} if rows_dir.exists() else set()
    if done and not resume:
        raise ScenarioError(
            f"--out = {str(folder)!r} already holds {len(done)} rows; pass --resume to continue"
        )
    rows_dir.mkdir(parents=True, exist_ok=True)
    specs = run_specs(campaign)
    (folder / "campaign.json").write_text(json.dumps({
        "source": campaign.source, "campaign": campaign.campaign.model_dump(), "base": campaign.base,
        "vary": [v.model_dump(exclude_none=True) for v in campaign.vary], "runs": len(specs),
    }, indent=2, default=str))  # fmt: skip
    todo = [s for s in specs if s.index not in done]
    if limit is not None:
        todo = todo[:limit]
    if todo:
        if scheduler:
            client, cluster = Client(scheduler), None
        else:
            cluster = local_cluster(workers or os.cpu_count() or 1)
            client = Client(cluster)
        try:
            duration = campaign.campaign.duration
            futures = [client.submit(run_one, s, campaign.base, duration, pure=False) for s in todo]
            bar = _bar(progress, len(specs), len(done))
            for future in as_completed(futures):
                _write_row(folder, future.result())
                bar(1)
            bar(None)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    table = load_rows(folder)
    if len(table) == len(specs):
        table.to_parquet(folder / TABLE_FILE, index=False)
    return table


#: Worker settings for CPU-bound runs: the statistical profiler (every 10 ms) and the GIL monitor (every
#: 1 ms) take the GIL from the simulation thread; a campaign needs neither.
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
}


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` single-threaded processes set up for simulations."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set(QUIET_WORKERS):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)


def _bar(enabled: bool, total: int, completed: int):
    import sys

    if not (enabled and sys.stderr.isatty()):
        return lambda step: None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("campaign"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), transient=True
    )
    bar.start()
    task = bar.add_task("runs", total=total, completed=completed)

    def advance(step):
        if step is None:
            bar.stop()
        else:
            bar.advance(task, step)

    return advance


REQUIREMENT_NAMES = (
    "a_distance", "b_velocity", "b_angular_velocity", "c_base_position", "c_base_attitude", "d_contact_force",
    "e_stable_time",
)  # fmt: skip


def summarize(table, campaign: Campaign, out: str | Path, worst: int = 5) -> dict:
    """Success rates per requirement and overall, per strategy; the worst runs, each with a scenario file
    and the command that reproduces it."""
    out = Path(out)
    summary: dict[str, Any] = {"runs": int(len(table)), "strategies": {}}
    for strategy, group in table.groupby("strategy"):
        rates = {}
        for name in REQUIREMENT_NAMES:
            column = f"{name}:passed"
            rates[name] = float(group[column].fillna(False).astype(bool).mean()) if column in group else 0.0
        failures = group[group["status"] != "completed"]
        entry = {
            "runs": int(len(group)),
            "all_passed": float(group["all_passed"].astype(bool).mean()),
            "requirements": rates,
            "not_completed": int(len(failures)),
        }
        # worst: failed runs first, then by the smallest margin of the stable time
        ranked = group.assign(_key=group.get("e_stable_time:value", 0.0)).sort_values(
            ["all_passed", "_key"], ascending=[True, True]
        )
        entry["worst"] = []
        for _, series in ranked.head(worst).iterrows():
            row = {k: (v.item() if hasattr(v, "item") else v) for k, v in series.items()}
            scenario_file = out / "worst" / f"run-{int(row['index']):06d}.toml"
            _write_case(campaign, row, scenario_file)
            entry["worst"].append({
                "index": int(row["index"]),
                "status": row["status"],
                "all_passed": bool(row["all_passed"]),
                "values": {k.removeprefix("value:"): v for k, v in row.items() if k.startswith("value:")},
                "failed": [n for n in REQUIREMENT_NAMES if row.get(f"{n}:passed") is not True],
                "command": f"spacecapture run --scenario {scenario_file} --strategy {strategy}"
                + (f" --duration {campaign.campaign.duration:g}" if campaign.campaign.duration else ""),
            })  # fmt: skip
        summary["strategies"][str(strategy)] = entry
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def _write_case(campaign: Campaign, row: dict, path: Path) -> None:
    import tomlkit

    data = copy.deepcopy(campaign.base)
    for key, value in row.items():
        if key.startswith("value:"):
            _set_key(data, key.removeprefix("value:"), float(value))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        f"# campaign run {int(row['index'])} ({row['strategy']}): {row['status']}\n" + tomlkit.dumps(data)
    )
