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
from .writing import write_file

__all__ = ["FAULTS", "StudyFailed", "TuneFile", "load_tune", "run_tune", "score"]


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
    run_timeout: float = Field(
        1800.0, gt=0, description="s of wall time after which a run is stopped; its trial fails ('timeout')"
    )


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
                            "scenario": section.scenario, "run_timeout": section.run_timeout}  # fmt: skip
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
    unknown = sorted(set(raw) - {"tune", "parameter", "vary", "validate"})
    if unknown:
        raise ScenarioError(f"{path}: unknown table {unknown[0]!r}; a tune file holds [tune], "
                            "[[parameter]], [[vary]] and [[validate]] (a scenario's tables go in "
                            "tune.scenario's file)")  # fmt: skip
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
    for table, name in ((file.vary, "vary"), (file.validate_, "validate")):
        both = sorted(set(bounds) & {str(v.get("key")) for v in table})
        if both:
            raise ScenarioError(f"{path}: {', '.join(both)} is both a [[parameter]] and a [[{name}]] key: a "
                                "key is either tuned or varied, not both")  # fmt: skip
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


#: A run's statuses that are faults, not outcomes: a trial with such a run is FAIL, never scored (a
#: diverged run is an outcome of its gains, scored low).
FAULTS = ("error", "crashed", "timeout")


class StudyFailed(RuntimeError):
    """A study in which a trial's run faulted (``FAULTS``), or in which no trial could be scored."""


def _with(specs: list[RunSpec], params: dict[str, float]) -> list[RunSpec]:
    """The runs with the trial's parameters set."""
    return [s.model_copy(update={"values": {**s.values, **params}}) for s in specs]


def _fragment(params: dict[str, float], base: dict[str, Any]) -> dict[str, Any]:
    """A scenario fragment that sets ``params`` (dotted keys, list indices allowed), the defaults of the
    study's base scenario's dimension (planar or spatial) where a key's place needs them."""
    from .scenario import scenario_from_dict
    from .scenario.files import spatial_scenario_from_dict
    from .scenario.spatial import dimension_of

    data: dict[str, Any] = {}
    spatial = dimension_of(base) == "spatial"
    defaults = (spatial_scenario_from_dict({"chaser": {"dimension": "spatial"}}) if spatial
                else scenario_from_dict({})).model_dump()  # fmt: skip
    for key, value in params.items():
        set_key(data, key, value, defaults)
    if spatial:  # the fragment loads as the spatial scenario it tunes
        data.setdefault("chaser", {})["dimension"] = "spatial"
    return data


def run_tune(tune: Tune, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
             storage: str | None = None, resume: bool = False,
             dashboard: str | None = None) -> dict[str, Any]:  # fmt: skip
    """Run the study to ``trials`` in all and validate the best parameters against the starting ones on the
    held-out scenarios; writes ``best.toml``, ``study.json`` and ``report.html`` into ``out``."""
    import optuna

    from .campaign.execute import Where, cluster_client
    from .outputs import check_out
    from .writing import refuse_links

    out = Path(out)
    check_out(out)
    refuse_links(out)
    url = _storage_url(storage, out, resume)  # before anything is created
    if storage is None:  # the default database lives in --out
        _make_folder(out)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = _open_study(optuna, tune, url, resume)
    _make_folder(out)
    client, cluster = cluster_client(Where(workers, scheduler, dashboard))
    try:
        _optimize(study, tune, client)
        summary = _summarize(study, tune, client, out)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return summary


def _make_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"--out = {str(out)!r}: cannot create it ({exc.strerror or exc})") from None


#: The database back ends Optuna's storage is tested on (any SQLAlchemy URL of theirs, drivers included).
_BACKENDS = ("sqlite", "postgresql", "mysql")


def _storage_url(storage: str | None, out: Path, resume: bool) -> str:
    """The study's database URL, checked before anything is created: a URL of a back end this
    installation can open (its driver imported), a SQLite file in a folder that exists and can be
    written, a SQLite database if the file exists; with ``resume``, a SQLite file that exists. The default
    is ``OUT/study.db``. Raises :class:`ScenarioError` naming ``--storage`` and what is allowed."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    if storage is None:
        if resume and not (out / "study.db").is_file():
            raise ScenarioError(
                f"--resume: {str(out)!r} holds no study (no study.db there); nothing was created"
            )
        return f"sqlite:///{(out / 'study.db').resolve()}"
    said = f"--storage = {storage!r}"
    try:
        url = make_url(storage)
    except ArgumentError:
        raise ScenarioError(f"{said}: not a database URL; give e.g. sqlite:///path/study.db or "
                            "postgresql://user@host/db") from None  # fmt: skip
    if url.get_backend_name() not in _BACKENDS:
        raise ScenarioError(f"{said}: scheme {url.drivername!r} is not one of {', '.join(_BACKENDS)}")
    try:
        url.get_dialect().import_dbapi()
    except ImportError as exc:
        raise ScenarioError(
            f"{said}: its driver is not installed ({exc}); install it, or use sqlite:///"
        ) from None
    except ArgumentError as exc:  # an unknown driver after the '+'
        raise ScenarioError(f"{said}: {exc}") from None
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        _check_sqlite(Path(url.database), said, resume)
    return storage


def _check_sqlite(path: Path, said: str, resume: bool) -> None:
    import os

    if path.is_dir():
        raise ScenarioError(f"{said}: {str(path)!r} is a folder; give a database file")
    if not path.parent.is_dir():
        raise ScenarioError(f"{said}: the folder {str(path.parent)!r} does not exist")
    if not path.exists():
        if resume:
            raise ScenarioError(f"--resume: no study in {said} (no such file); nothing was created")
        if not os.access(path.parent, os.W_OK | os.X_OK):
            raise ScenarioError(f"{said}: the folder {str(path.parent)!r} cannot be written")
        return
    with open(path, "rb") as handle:
        head = handle.read(16)
    if head and head != b"SQLite format 3\x00":
        raise ScenarioError(f"{said}: {str(path)!r} is not a SQLite database")
    if not os.access(path, os.R_OK | os.W_OK) or not os.access(path.parent, os.W_OK | os.X_OK):
        raise ScenarioError(f"{said}: {str(path)!r} cannot be written (SQLite writes beside it too)")


def _open_storage(optuna: Any, storage: str) -> Any:
    """Optuna's storage at ``storage``; :class:`ScenarioError` in one line if the database refuses."""
    from sqlalchemy.exc import SQLAlchemyError

    try:
        return optuna.storages.RDBStorage(storage)
    except (SQLAlchemyError, ImportError, ValueError, RuntimeError) as exc:
        reason = str(getattr(exc, "orig", None) or exc).splitlines()[0]
        raise ScenarioError(f"--storage = {storage!r}: cannot open the study's database ({reason})") from None


def _open_study(optuna: Any, tune: Tune, url: str, resume: bool) -> Any:
    sampler = optuna.samplers.TPESampler(seed=tune.file.tune.seed, constant_liar=True)
    storage = _open_storage(optuna, url)
    held = "spacecapture" in optuna.study.get_all_study_names(storage)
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
    start = _start(tune)
    if not resume:  # the first trial: the starting parameters, where they lie within the bounds
        if start is not None:
            study.enqueue_trial(start)
    else:
        _fail_interrupted(optuna, study, start)
    return study


def _fail_interrupted(optuna: Any, study: Any, start: dict[str, float] | None) -> None:
    """Trials left RUNNING by an interrupted process are marked FAIL (``interrupted``: not counted among
    the study's trials, so the resumed study runs as many again); the starting parameters are queued again
    if no trial has scored them."""
    state = optuna.trial.TrialState
    for trial in study.get_trials(deepcopy=False, states=(state.RUNNING,)):
        study._storage.set_trial_user_attr(trial._trial_id, "interrupted", True)
        study._storage.set_trial_state_values(trial._trial_id, state.FAIL)
    scored = [t.params for t in study.get_trials(deepcopy=False, states=(state.COMPLETE, state.PRUNED))]
    waiting = study.get_trials(deepcopy=False, states=(state.WAITING,))
    scored += [t.system_attrs.get("fixed_params") for t in waiting]
    if start is not None and start not in scored:
        study.enqueue_trial(start)


def _start(tune: Tune) -> dict[str, float] | None:
    """The parameters as the base scenario (planar or spatial) sets them, or None if one lies outside its
    bounds."""
    from .scenario.files import any_scenario_from_dict
    from .scenario.keys import get_key

    scenario = any_scenario_from_dict(tune.training.base).model_dump()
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

    from .campaign.execute import run_task

    base, duration = tune.training.base, tune.training.campaign.duration
    timeout = tune.training.campaign.run_timeout  # a run past it is a fault: its trial fails
    specs = run_specs(tune.training)
    done = sum(t.state.is_finished() and not t.user_attrs.get("interrupted") for t in study.trials)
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
        futures[trial.number] = [client.submit(run_task, spec, base, duration, timeout, pure=False)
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
        fault = next((r for r in got if r.get("status") in FAULTS), None)
        if fault is not None:  # not a score: the trial failed, and says why
            trial.set_user_attr(
                "fault", f"run {fault['index']}: {fault['status']}: {fault.get('message', '')}"
            )
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            client.cancel([f for f in futures[trial.number] if not f.done()])
        elif len(got) < total and best is not None and sum(bool(r.get("all_passed")) for r in got) + (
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

    from .campaign.execute import run_task
    from .campaign.statistics import mcnemar_exact, wilson_interval

    complete = [t for t in study.trials if t.value is not None]
    failed = [f"trial {t.number}: {t.user_attrs['fault']}" for t in study.trials if "fault" in t.user_attrs]
    if not complete:
        (out / "best.toml").unlink(missing_ok=True)  # nothing that looks like a result
        said = f"; trial {failed[0]}" if failed else ""
        raise StudyFailed(f"no trial could be scored ({len(failed)} failed){said}; no best.toml written")
    best = max(complete, key=lambda t: t.value)
    write_file(out / "best.toml", f"# spacecapture tune: trial {best.number}, score {best.value:.4f}\n"
               + tomlkit.dumps(_fragment(best.params, tune.training.base)))  # fmt: skip
    trials = [{"number": t.number, "params": t.params, "score": t.value, "state": t.state.name,
               **({"fault": t.user_attrs["fault"]} if "fault" in t.user_attrs else {})}
              for t in study.trials]  # fmt: skip
    summary: dict[str, Any] = {"best": {"number": best.number, "params": best.params, "score": best.value},
                               "start": _start(tune), "trials": trials, "failed": failed}  # fmt: skip
    if tune.held_out is not None:
        specs = run_specs(tune.held_out)
        base, duration = tune.held_out.base, tune.held_out.campaign.duration
        timeout = tune.held_out.campaign.run_timeout
        tuned = client.gather([client.submit(run_task, s, base, duration, timeout, pure=False)
                               for s in _with(specs, best.params)])  # fmt: skip
        start = client.gather([client.submit(run_task, s, base, duration, timeout, pure=False)
                               for s in specs])  # fmt: skip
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
    write_file(out / "study.json", json.dumps(summary, indent=2, default=str))
    from .report import tune_report

    counts = (len(run_specs(tune.training)), len(run_specs(tune.held_out)) if tune.held_out else None)
    summary["report"] = str(tune_report(out / "report.html", study, summary, tune, counts))
    return summary
