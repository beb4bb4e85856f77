"""Gains for your own spacecraft: an Optuna study over scenario keys, scored on a campaign of training
scenarios, checked on held-out ones (``spacecapture tune``).

A tune file names a base scenario, a strategy, the parameters (any scenario key, with bounds) and, in the
campaign grammar, the training scenarios (``[[vary]]``) and the held-out ones (``[[validate]]``), which the
optimizer never sees. A trial sets the parameters on every training scenario and is scored by
:func:`score`. Trials run on the same Dask cluster as campaigns, several at a time; the study lives in a
database (``--storage``, default a SQLite file in the output folder) and resumes to ``trials`` in all.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .campaign.spec import Campaign, RunSpec, _to_si, campaign_from_data, one_number, run_specs
from .errors import ScenarioError
from .requirements import REQUIREMENTS
from .scenario.files import format_validation_error, read_small_file
from .scenario.keys import set_key

__all__ = ["TuneFile", "load_tune", "run_tune", "score"]


class Parameter(BaseModel):
    """A tuned key: bounds in its unit (unit strings allowed), on a log scale if ``log``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    key: str
    low: float | str
    high: float | str
    log: bool = False


class TuneSection(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    scenario: str | None = Field(None, description="base scenario file, relative to the tune file")
    strategy: str
    trials: int = Field(ge=1, le=10_000)
    seed: int = Field(0, ge=0)
    samples: int = Field(0, ge=0, description="random draws of the distribution keys of [[vary]]")
    duration: float | None = Field(None, gt=0)


class TuneFile(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    tune: TuneSection
    parameter: list[Parameter] = Field(min_length=1)
    vary: list[dict[str, Any]] = Field(default_factory=list)
    validate_: list[dict[str, Any]] = Field(default_factory=list, alias="validate")


class Tune(BaseModel):
    """A validated tune file: its sections, the training and held-out campaigns, the parameters' bounds in
    SI units and the digest of everything but ``trials`` (a resumed study must have the same)."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    file: TuneFile
    training: Campaign
    held_out: Campaign | None
    bounds: dict[str, tuple[float, float, bool]]
    digest: str


def _campaign(section: TuneSection, vary: list[dict[str, Any]], path: Path) -> Campaign:
    head: dict[str, Any] = {"strategies": [section.strategy], "seed": section.seed,
                            "samples": section.samples, "duration": section.duration,
                            "scenario": section.scenario}  # fmt: skip
    head = {k: v for k, v in head.items() if v is not None}
    return campaign_from_data({"campaign": head, "vary": vary}, path)


def load_tune(path: str | Path) -> Tune:
    """Read and validate a tune file; :class:`ScenarioError` naming the field, the value and what is
    allowed."""
    path = Path(path)
    try:
        raw = tomllib.loads(read_small_file(path, "tune file"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    try:
        file = TuneFile.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(exc, str(path))) from None
    training = _campaign(file.tune, file.vary, path)
    held_out = _campaign(file.tune, file.validate_, path) if file.validate_ else None
    bounds = {}
    for p in file.parameter:
        low, high = (_to_si(training.base, p.key, v, f"{path}: parameter") for v in (p.low, p.high))
        if not low < high:
            raise ScenarioError(f"{path}: parameter {p.key}: low = {p.low!r} must be below high = {p.high!r}")
        if p.log and low <= 0:
            raise ScenarioError(f"{path}: parameter {p.key}: a log scale needs low > 0 (low = {p.low!r})")
        bounds[p.key] = (low, high, p.log)
    if len(bounds) != len(file.parameter):
        raise ScenarioError(f"{path}: a parameter key appears twice")
    kept = {**raw, "tune": {k: v for k, v in raw["tune"].items() if k != "trials"}}
    digest = hashlib.sha256(json.dumps([kept, training.base], sort_keys=True, default=str).encode())
    return Tune(
        file=file, training=training, held_out=held_out, bounds=bounds, digest=digest.hexdigest()[:16]
    )


def score(rows: list[dict[str, Any]]) -> float:
    """The objective of a trial's training rows: the number that met all five requirements, the ties broken
    by the margins: each requirement's margin over its threshold, clipped to [-1, 1] (-1 for a run that did
    not complete), averaged over runs and requirements and mapped to [0, 0.999]. One more scenario that
    meets all five therefore always wins; among equals, the larger margins do."""
    passed = sum(bool(r.get("all_passed")) for r in rows)
    parts = []
    for r in rows:
        for req in REQUIREMENTS:
            value, margin = r.get(f"{req.key}:value"), r.get(f"{req.key}:margin")
            if r.get("status") != "completed" or value is None or margin is None:
                parts.append(-1.0)
                continue
            value, margin = float(value), float(margin)
            threshold = value + margin if req.sense == "max" else value - margin
            relative = margin / threshold if threshold > 0 and math.isfinite(margin) else -1.0
            parts.append(max(-1.0, min(1.0, relative)))
    tiebreak = 0.999 * (sum(parts) / len(parts) + 1.0) / 2.0 if parts else 0.0
    return passed + tiebreak


def _with(specs: list[RunSpec], params: dict[str, float]) -> list[RunSpec]:
    """The runs with the trial's parameters set."""
    return [s.model_copy(update={"values": {**s.values, **params}}) for s in specs]


def _fragment(params: dict[str, float]) -> dict[str, Any]:
    """A scenario fragment that sets ``params`` (dotted keys, list indices allowed)."""
    from .scenario import scenario_from_dict

    data: dict[str, Any] = {}
    defaults = scenario_from_dict({}).model_dump()
    for key, value in params.items():
        set_key(data, key, value, defaults)
    return data


def run_tune(tune: Tune, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
             storage: str | None = None, resume: bool = False,
             dashboard: str | None = None) -> dict[str, Any]:  # fmt: skip
    """Run the study to ``trials`` in all and validate the best parameters against the starting ones on the
    held-out scenarios; writes ``best.toml``, ``study.json`` and ``report.html`` into ``out``."""
    import optuna

    from .campaign.execute import Where, cluster_client

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{(out / 'study.db').resolve()}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = _open_study(optuna, tune, storage, resume)
    client, cluster = cluster_client(Where(workers, scheduler, dashboard))
    try:
        _optimize(study, tune, client)
        summary = _summarize(study, tune, client, out)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return summary


def _open_study(optuna: Any, tune: Tune, storage: str, resume: bool) -> Any:
    sampler = optuna.samplers.TPESampler(seed=tune.file.tune.seed, constant_liar=True)
    try:
        held = "spacecapture" in optuna.study.get_all_study_names(storage)
    except Exception:  # noqa: BLE001 (a new database holds no study)
        held = False
    if resume and not held:
        raise ScenarioError(f"--resume: no study in {storage!r}")
    if not resume and held:
        raise ScenarioError(f"{storage!r} holds a study already: continue it with --resume, or use "
                            "another --out or --storage")  # fmt: skip
    study = optuna.create_study(study_name="spacecapture", storage=storage, direction="maximize",
                                sampler=sampler, load_if_exists=resume)  # fmt: skip
    if resume and study.user_attrs.get("digest") != tune.digest:
        raise ScenarioError("--resume: the tune file differs from the study's (in more than trials); use "
                            "another --out")  # fmt: skip
    study.set_user_attr("digest", tune.digest)
    if not resume:  # the first trial: the starting parameters, where they lie within the bounds
        start = _start(tune)
        if start is not None:
            study.enqueue_trial(start)
    return study


def _start(tune: Tune) -> dict[str, float] | None:
    """The parameters as the base scenario sets them, or None if one lies outside its bounds."""
    from .scenario import scenario_from_dict
    from .scenario.keys import get_key

    scenario = scenario_from_dict(tune.training.base).model_dump()
    values = {}
    for key, (low, high, _log) in tune.bounds.items():
        value = one_number(get_key(scenario, key))
        if value is None or not low <= value <= high:
            return None
        values[key] = value
    return values


def _optimize(study: Any, tune: Tune, client: Any) -> None:
    """Ask, run and tell trials until the study has ``trials`` finished ones; several in flight at once,
    each of its runs a task; a trial that can no longer beat the best is pruned."""
    import optuna
    from dask.distributed import as_completed

    from .campaign.execute import run_one

    base, duration = tune.training.base, tune.training.campaign.duration
    specs = run_specs(tune.training)
    done = sum(t.state.is_finished() for t in study.trials)
    width = max(1, len(client.scheduler_info().get("workers", {})))
    total = len(specs)
    flying: dict[Any, Any] = {}  # a run's future -> its trial
    futures: dict[int, list[Any]] = {}  # a trial's number -> its runs' futures
    rows: dict[int, list[dict[str, Any]]] = {}
    trials: dict[int, Any] = {}
    pool = as_completed()

    def launch() -> None:
        trial = study.ask()
        params = {}
        for key, (low, high, log) in tune.bounds.items():
            params[key] = trial.suggest_float(key, low, high, log=log)
        trials[trial.number], rows[trial.number] = trial, []
        futures[trial.number] = [client.submit(run_one, spec, base, duration, pure=False)
                                 for spec in _with(specs, params)]  # fmt: skip
        for future in futures[trial.number]:
            flying[future] = trial
            pool.add(future)

    while done + len(trials) < tune.file.tune.trials and len(trials) < width:
        launch()
    for future in pool:
        trial = flying.pop(future)
        if trial.number not in trials:
            continue  # pruned: its runs were cancelled
        rows[trial.number].append(future.result())
        got = rows[trial.number]
        best = _best(study)
        if len(got) < total and best is not None and sum(bool(r.get("all_passed")) for r in got) + (
            total - len(got)) + 1 <= best:  # fmt: skip
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
            client.cancel([f for f in futures[trial.number] if not f.done()])  # no work for a lost trial
        elif len(got) == total:
            study.tell(trial, score(got))
        else:
            continue
        del futures[trial.number], rows[trial.number], trials[trial.number]
        done += 1
        if done + len(trials) < tune.file.tune.trials:
            launch()


def _best(study: Any) -> float | None:
    values = [t.value for t in study.trials if t.value is not None]
    return max(values) if values else None


def _summarize(study: Any, tune: Tune, client: Any, out: Path) -> dict[str, Any]:
    """best.toml, study.json, the validation of the best against the starting parameters, report.html."""
    import tomlkit

    from .campaign.execute import run_one
    from .campaign.statistics import mcnemar_exact, wilson_interval

    complete = [t for t in study.trials if t.value is not None]
    if not complete:
        raise ScenarioError("no trial completed: nothing to report")
    best = max(complete, key=lambda t: t.value)
    (out / "best.toml").write_text(f"# spacecapture tune: trial {best.number}, score {best.value:.4f}\n"
                                   + tomlkit.dumps(_fragment(best.params)))  # fmt: skip
    trials = [{"number": t.number, "params": t.params, "score": t.value, "state": t.state.name}
              for t in study.trials]  # fmt: skip
    summary: dict[str, Any] = {"best": {"number": best.number, "params": best.params, "score": best.value},
                               "start": _start(tune), "trials": trials}  # fmt: skip
    if tune.held_out is not None:
        specs = run_specs(tune.held_out)
        base, duration = tune.held_out.base, tune.held_out.campaign.duration
        tuned = client.gather([client.submit(run_one, s, base, duration, pure=False)
                               for s in _with(specs, best.params)])  # fmt: skip
        start = client.gather([client.submit(run_one, s, base, duration, pure=False) for s in specs])
        a = [bool(r.get("all_passed")) for r in tuned]
        b = [bool(r.get("all_passed")) for r in start]
        only_a = sum(x and not y for x, y in zip(a, b, strict=True))
        only_b = sum(y and not x for x, y in zip(a, b, strict=True))
        both = sum(x and y for x, y in zip(a, b, strict=True))
        summary["validation"] = {
            "scenarios": len(specs), "tuned": sum(a), "start": sum(b), "both": both, "only_tuned": only_a,
            "only_start": only_b, "p_value": mcnemar_exact(only_a, only_b),
            "tuned_ci95": wilson_interval(sum(a), len(a)), "start_ci95": wilson_interval(sum(b), len(b)),
        }  # fmt: skip
    (out / "study.json").write_text(json.dumps(summary, indent=2, default=str))
    from .report import tune_report

    counts = (len(run_specs(tune.training)), len(run_specs(tune.held_out)) if tune.held_out else None)
    summary["report"] = str(tune_report(out / "report.html", study, summary, tune, counts))
    return summary
