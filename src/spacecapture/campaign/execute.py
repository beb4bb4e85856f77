"""Running a campaign: each run a row, written as it finishes, on dask.distributed; resumable."""

from __future__ import annotations

import asyncio
import importlib.util
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import ScenarioError
from ..scenario.files import any_scenario_from_dict
from ..scenario.spatial import SpatialScenario
from .folder import (
    CAMPAIGN_FILE,
    ROWS_DIR,
    SUBFOLDERS,
    FolderLock,
    campaign_identity,
    check_identity,
    spec_digest,
    trusted_rows,
    write_identity,
    write_row,
)
from .spec import Campaign, RunSpec, apply_values, run_specs

__all__ = [
    "TABLE_FILE", "connect", "load_rows", "local_cluster", "rows_kept", "run_campaign", "run_one", "run_task",
]  # fmt: skip

TABLE_FILE = "campaign.parquet"
#: How often a run whose worker died under it is submitted again before it is a row with status "crashed".
_RESUBMISSIONS = 1
#: How long past its run_timeout a run's worker may take to hand in its row (the worker ends the run's
#: process at run_timeout; this is for a worker that stopped answering) [s].
_GRACE = 30.0
#: How often a run is submitted at most while its workers die before it started (another run's crash).
_BYSTANDER_TRIES = 5


#: The topic of the events by which a run tells the scheduler it has started executing (run_timeout
#: counts from then: a run only queued behind a hung one is never its bystander).
STARTED = "spacecapture-started"


def _announce_start() -> None:
    """Tell the scheduler that this worker started executing its current task (nothing outside Dask)."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return
    worker.log_event(STARTED, {"key": worker.get_current_task(), "worker": worker.address})


def run_task(spec: RunSpec, base: dict, duration: float | None, timeout: float | None) -> dict:
    """A campaign's run on a Dask worker, as a row: :func:`run_one` in the worker's child process
    (:mod:`.isolate`), ended at ``timeout`` seconds (a row with status ``timeout``); a child that dies under
    the run (a segfault, ``os._exit``) is started again for one more try, then the row is ``crashed``. The
    worker itself never runs the controller: it neither hangs nor dies with it."""

    from .isolate import run_isolated  # here: `python -m` runs isolate as the child, found imported otherwise

    _announce_start()
    start = time.perf_counter()
    for attempt in range(1 + _RESUBMISSIONS):
        outcome, value = run_isolated("spacecapture.campaign.execute:_child_row", (spec, base, duration),
                                      timeout)  # fmt: skip
        if outcome == "ok":
            return value
        if outcome == "timeout":
            row = _failed_row(spec, "timeout", f"still running after run_timeout = {value:g} s; its process "
                                               "was ended")  # fmt: skip
            break
        row = _failed_row(spec, "crashed", f"its process died running it, {attempt + 1} times ({value})")
    row["wall_time_s"] = time.perf_counter() - start
    return row


def _child_row(spec: RunSpec, base: dict, duration: float | None) -> dict:
    """:func:`run_one` in the child process, where a ``KeyboardInterrupt`` can only be the controller's
    (the child ignores Ctrl-C): a row with status ``error`` too."""
    try:
        return run_one(spec, base, duration)
    except KeyboardInterrupt as exc:
        row = _failed_row(spec, "error", f"KeyboardInterrupt raised in the run: {exc}".rstrip(": "))
        return row


def run_one(spec: RunSpec, base: dict, duration: float | None) -> dict:
    """One run in this process, as a row. Never raises an ``Exception``: a run that diverges or fails is a
    row with its status and message. A spatial run's row has the planar row's columns (the five
    requirements have the same names, ``feasible`` and ``min_time`` its scenario's bound in 3-D)."""
    row: dict[str, Any] = {"index": spec.index, "scenario": spec.scenario, "strategy": spec.strategy}
    row.update({f"value:{k}": v for k, v in (spec.values | spec.options).items()})
    row["spec_digest"] = spec_digest(spec)
    start = time.perf_counter()
    try:
        data = apply_values(base, spec.values, spec.overrides, spec.variant)
        scenario = any_scenario_from_dict(data, source=f"run {spec.index}")
        result, evaluation = _simulated(scenario, spec.runs or spec.strategy, duration, row)
        row.update({"status": result.status.value, "message": result.message})
        for level, count in result.metadata.get("allocation", {}).items():  # allocated's relaxed, fallback
            row[f"allocation_{level}"] = count
        plan = result.metadata.get("design", {}).get("plan")
        if plan is not None:  # a strategy's capture plan (allocated's design rules): whether it can
            row.update({"plan_feasible": bool(plan["feasible"]), "plan_reason": str(plan["reason"]),
                        "plan_duration": float(plan["time"]),
                        "plan_flown": bool(plan.get("flown", True))})  # fmt: skip
        flown = result.metadata.get("profile")
        if flown is not None:  # whether the planned profile flew (its first contact above the threshold)
            row["profile_engaged"] = bool(flown["engaged"])
        if "traceback" in result.metadata:  # the controller's own fault, with where it happened
            row["traceback"] = result.metadata["traceback"]
        for name, check in evaluation.requirements.items():
            row[f"{name}:value"] = check.value
            row[f"{name}:margin"] = check.margin
            row[f"{name}:passed"] = check.passed
        for name, value in evaluation.metrics.items():
            if isinstance(value, float | int):
                row[f"metric:{name}"] = float(value)
        row["all_passed"] = evaluation.all_passed
        row["stable_since"] = evaluation.stable_since if evaluation.stable_since is not None else math.nan
    except Exception as exc:  # a campaign records failures as data, never stops on them
        row.update({"status": "error", "message": f"{type(exc).__name__}: {exc}", "all_passed": False})
    row["wall_time_s"] = time.perf_counter() - start
    return row


def _simulated(scenario: Any, strategy: str, duration: float | None, row: dict[str, Any]) -> tuple[Any, Any]:
    """The run of ``strategy`` on ``scenario`` (planar or spatial) and its evaluation
    (:func:`spacecapture.evaluate`), the scene compiled once for all of it; the scenario's feasibility
    (``feasible``, ``min_time``: :mod:`spacecapture.feasibility`) put into ``row`` first."""
    from ..feasibility import feasibility
    from ..simulate import simulate

    if isinstance(scenario, SpatialScenario):
        from ..plant.spatial_scene import build_spatial_scene
        from ..spatial_requirements import evaluate_spatial_result

        spatial = build_spatial_scene(scenario)
        _bound(row, feasibility(scenario, duration, scene=spatial))
        result = simulate(scenario, strategy, duration=duration, progress=False, scene=spatial)  # type: ignore[arg-type]
        return result, evaluate_spatial_result(result, scenario, spatial)
    from ..plant.scene import build_scene
    from ..requirements import evaluate

    scene = build_scene(scenario)
    _bound(row, feasibility(scenario, duration, scene=scene))
    result = simulate(scenario, strategy, duration=duration, progress=False, scene=scene)
    return result, evaluate(result, scenario)


def _bound(row: dict[str, Any], possible: dict[str, Any]) -> None:
    """The bound's columns of a row, planar and spatial alike."""
    row.update({"feasible": possible["feasible"], "min_time": possible["min_time"]})


def rows_kept(folder: str | Path) -> tuple[int, int]:
    """(row files in the folder, runs of the campaign it records): what an interruption left."""
    folder = Path(folder)
    kept = len(list((folder / ROWS_DIR).glob("run-*.parquet"))) if (folder / ROWS_DIR).is_dir() else 0
    try:
        total = int(json.loads((folder / CAMPAIGN_FILE).read_text())["runs"])
    except (OSError, ValueError, KeyError):
        total = kept
    return kept, total


def load_rows(folder: str | Path):
    """All rows written so far, one per run, sorted by index (a pandas DataFrame)."""
    import pandas as pd
    import pyarrow.parquet as pq

    files = sorted((Path(folder) / ROWS_DIR).glob("run-*.parquet"))
    if not files:
        return pd.DataFrame()
    frames = [pq.read_table(f).to_pandas() for f in files]
    table = pd.concat(frames, ignore_index=True).sort_values("index")
    return table.drop_duplicates("index", keep="last").reset_index(drop=True)


def _failed_row(spec: RunSpec, status: str, message: str) -> dict[str, Any]:
    """The row of a run that produced none of its own (timed out, its worker died)."""
    row: dict[str, Any] = {"index": spec.index, "scenario": spec.scenario, "strategy": spec.strategy}
    row.update({f"value:{k}": v for k, v in (spec.values | spec.options).items()})
    row.update({"status": status, "message": message, "all_passed": False, "spec_digest": spec_digest(spec)})
    return row


def run_campaign(
    campaign: Campaign,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    dashboard: str | None = None,
    resume: bool = False,
    progress: bool = True,
    limit: int | None = None,
):
    """Run a campaign on dask.distributed; write each row to Parquet as it finishes.

    The folder records the campaign's identity; ``resume`` refuses a folder that holds another campaign
    (or none), checks every row file and sets aside (``rows-set-aside/``) and runs again the ones it
    cannot trust. A lock keeps a second process off the folder. A run past ``campaign.run_timeout`` is a
    row with status ``timeout`` (its worker is restarted); a run whose worker dies twice is a row with
    status ``crashed``; the campaign goes on.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster (default: one per core). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``).
    dashboard : str, optional
        Serve the local cluster's Dask dashboard at this address (``127.0.0.1:8787``); none by default.
    resume : bool
        Continue the campaign in ``out``; without it, ``out`` must not hold rows.
    limit : int, optional
        Run at most this many of the remaining runs (an interruption on purpose).

    Returns
    -------
    pandas.DataFrame
        Every row in ``out``, sorted by run index; also written to ``out/campaign.parquet``.
    """
    from ..outputs import check_out
    from ..writing import refuse_links, write_via

    folder = Path(out)
    check_out(folder)
    refuse_links(folder, SUBFOLDERS)  # before anything is read or written there
    specs = run_specs(campaign)
    identity = campaign_identity(campaign, len(specs))
    check_identity(folder, identity, resume)
    with FolderLock(folder):
        write_identity(folder, identity)
        (folder / ROWS_DIR).mkdir(exist_ok=True)
        done, moved = trusted_rows(folder, specs) if resume else (set(), [])
        todo = [s for s in specs if s.index not in done]
        if limit is not None:
            todo = todo[:limit]
        if todo:
            _build_once(campaign)
            _execute(
                campaign, folder, todo, len(specs), len(done), Where(workers, scheduler, dashboard), progress
            )
        table = load_rows(folder)
        if len(table) == len(specs):
            write_via(folder / TABLE_FILE, lambda tmp: table.to_parquet(tmp, index=False))
    table.attrs["set_aside"] = moved
    return table


def _build_once(campaign: Campaign) -> None:
    """Build the compiled code the runs load (the chain, the loop, a registered strategy's law) in this
    process, before any run is on its clock: a fresh cache's first build, tens of seconds on a loaded
    machine, once timed out every run of a campaign with a short run_timeout (each killed mid-build). A
    strategy of the user's is never run here (it may hang): the chain and the loop are built with
    ``none``. A failure here is left to the runs to report."""
    from ..control import strategy_names
    from .isolate import warm_up

    registered = set(strategy_names())
    for name in campaign.campaign.strategies:
        variant = campaign.campaign.variants.get(name)
        runs = variant.strategy if variant is not None else name
        data = apply_values(campaign.base, {}, None, None if variant is None else variant.scenario)
        try:
            warm_up(
                any_scenario_from_dict(data, source=f"strategy {name}"),
                runs if runs in registered else "none",
            )
        except Exception:  # noqa: BLE001, S112 (each run says what is wrong with it, as a row)
            continue


class Where(NamedTuple):
    """Where runs execute: ``workers`` local processes (default one per core) or the Dask scheduler at
    ``scheduler``; ``dashboard``, the local cluster's dashboard address (opt-in; none by default)."""

    workers: int | None = None
    scheduler: str | None = None
    dashboard: str | None = None


def cluster_client(where: Where):
    """A client of the scheduler at ``where.scheduler``, else of a new local cluster (returned too, to
    close)."""
    from dask.distributed import Client

    if where.scheduler:
        if where.dashboard is not None:
            raise ScenarioError(
                "--dashboard is for the local cluster; a scheduler of your own serves its own"
            )
        return connect(where.scheduler), None
    cluster = local_cluster(where.workers or os.cpu_count() or 1, where.dashboard)
    return Client(cluster), cluster


def _execute(campaign: Campaign, folder: Path, todo: list[RunSpec], total: int, done: int, where: Where,
             progress: bool) -> None:  # fmt: skip
    """Submit the runs, write each row as it finishes, turn hung and crashed runs into rows."""
    client, cluster = cluster_client(where)
    try:
        base, duration = campaign.base, campaign.campaign.duration
        timeout = campaign.campaign.run_timeout
        runs = _Runs(
            client, lambda spec, key: client.submit(run_task, spec, base, duration, timeout, key=key)
        )
        for spec in todo:
            runs.submit(spec)
        bar, look = _bar(progress, total, done), _Every(_LOOK_EVERY)
        while runs.futures and not runs.lost:  # lost: the cluster went away (its rows are kept)
            finished = [f for f in runs.futures if f.done()]
            if not finished:
                time.sleep(0.2)
            for future in finished:
                row = runs.settle(future)
                if row is not None:
                    write_row(folder, row)
                    bar(1)
            late = runs.overdue(timeout + _GRACE) if look.due() else []
            for future in late:  # its worker stopped answering (the run's own timeout is the worker's)
                write_row(folder, runs.drop(future, "timeout", f"its worker gave no row within run_timeout "
                                            f"= {timeout:g} s + {_GRACE:g} s; it was restarted"))  # fmt: skip
                bar(1)
            if late:  # a hung run holds its worker until the worker's process ends
                _restart(client, sorted({runs.worker_of(future) for future in late}))
        bar(None)
    finally:
        _close(client, cluster)


class _Runs:
    """The campaign's runs on the cluster: their futures, and for each key its last start event
    (``STARTED``: where it ran, when this process first saw it). A run is executing only where its last
    start event came from; its timeout counts from then; a worker's death is charged to a run only if the
    run had started."""

    def __init__(self, client: Any, submit: Any) -> None:
        self.client, self._submit = client, submit
        self.futures: dict[Any, RunSpec] = {}
        self._tries: dict[int, int] = {}  # submissions of each run
        self._charged: dict[int, int] = {}  # resubmissions after its own workers died
        self._starts: dict[str, tuple[str, float]] = {}  # key: (worker of its last start, when first seen)
        self._last = -math.inf  # the time stamp of the last start event read
        self.lost = False  # the scheduler stopped answering

    def submit(self, spec: RunSpec) -> None:
        tries = self._tries[spec.index] = self._tries.get(spec.index, 0) + 1
        key = f"run-{spec.index}" if tries == 1 else f"run-{spec.index}-retry{tries - 1}"
        self.futures[self._submit(spec, key)] = spec

    def settle(self, future: Any) -> dict[str, Any] | None:
        """The row of a run that ended; None if it is cancelled (by us, or a cluster that went away) or
        submitted again: its worker died while it only waited there (a bystander of another run's
        crash, up to ``_BYSTANDER_TRIES`` submissions), or under it for the first time (the culprit's
        workers die every time)."""
        spec = self.futures.pop(future)
        try:
            if future.status == "cancelled":
                return None
            from distributed import KilledWorker

            if future.status == "finished":
                try:
                    return self._ask(future.result, None)
                except Exception as exc:  # noqa: BLE001 (its result lost with its worker, and then failed)
                    failure = exc
            else:
                failure = self._ask(future.exception, None)
            if self.lost:
                return None
            if not isinstance(failure, KilledWorker):  # not a worker's death: the run's own end
                return _failed_row(spec, "error", f"{type(failure).__name__}: {failure}")
            self._look()
            started = future.key in self._starts
            if not started and self._tries[spec.index] < _BYSTANDER_TRIES:
                self.submit(spec)
                return None
            if started and self._charged.get(spec.index, 0) < _RESUBMISSIONS:
                self._charged[spec.index] = self._charged.get(spec.index, 0) + 1
                self.submit(spec)
                return None
            return _failed_row(spec, "crashed", "its workers died running it (KilledWorker)")
        finally:
            future.release()  # its result is written: no copy is kept on a worker (nor recomputed)

    def drop(self, future: Any, status: str, message: str) -> dict[str, Any]:
        """Give up a run (cancelled first, so that no restarted worker is handed it); its row."""
        spec = self.futures.pop(future)
        future.cancel()
        return _failed_row(spec, status, message)

    def worker_of(self, future: Any) -> str:
        """The worker a run's last start event came from."""
        return self._starts[future.key][0]

    def overdue(self, timeout: float) -> list[Any]:
        """The runs executing for longer than ``timeout``: placed on the worker their last start event came
        from, counted from when this process first saw that event (never from when they were queued)."""
        self._look()
        now = time.monotonic()
        processing = self._ask(self.client.processing, {})
        placed = {key: worker for worker, keys in processing.items() for key in keys}
        return [future for future in self.futures if future.key in self._starts
                and placed.get(future.key) == self._starts[future.key][0]
                and now - self._starts[future.key][1] > timeout]  # fmt: skip

    def _ask(self, question: Callable[[], Any], default: Any) -> Any:
        """The scheduler's answer to ``question``; ``default`` if it no longer answers (then ``lost``)."""
        try:
            return question()
        except Exception as exc:
            if not _gone(exc):
                raise
            self.lost = True
            return default

    def _look(self) -> None:
        """Read the start events new since the last look (by the scheduler's time stamps: it keeps only
        its last ``distributed.admin.low-level-log-length``, 1000 by default, and a look comes every
        ``_LOOK_EVERY`` seconds): a key that started (again) starts its clock now."""
        now = time.monotonic()
        for stamp, message in self._ask(lambda: self.client.get_events(STARTED), ()):
            if stamp > self._last:
                self._last = stamp
                self._starts[str(message.get("key"))] = (str(message.get("worker")), now)


def _gone(exc: BaseException) -> bool:
    """Whether ``exc`` says the scheduler went away: Dask's CommClosedError and its timeouts (OSErrors), a
    closed client, or its connection pool closed under a call (a RuntimeError of that message: a killed
    scheduler once ended a campaign with it)."""
    from distributed.client import ClosedClientError

    if isinstance(exc, OSError | ClosedClientError):
        return True
    return isinstance(exc, RuntimeError) and "ConnectionPool is closed" in str(exc)


def _close(*closing: Any) -> None:
    """Close the client and the cluster, the scheduler gone or not."""
    for thing in closing:
        if thing is None:
            continue
        try:
            thing.close()
        except Exception as exc:
            if not _gone(exc):
                raise


def _restart(client: Any, workers: list[str]) -> None:
    """Restart the workers of hung runs (their nannies end the processes and start new ones) in the
    background: Dask waits for the new workers to join, for minutes while another worker is dying too,
    and the campaign goes on writing the other runs' rows meanwhile."""

    def restart() -> None:
        try:
            client.restart_workers(workers, raise_for_error=False)
        except (Exception, asyncio.CancelledError):  # the campaign ended and closed its client first
            return

    threading.Thread(target=restart, name="spacecapture-restart", daemon=True).start()


#: How often the scheduler is asked which runs are on a worker (for run_timeout) [s].
_LOOK_EVERY = 2.0


class _Every:
    """``due()`` is True at most once every ``seconds``."""

    def __init__(self, seconds: float) -> None:
        self.seconds, self._last = seconds, -math.inf

    def due(self) -> bool:
        now = time.monotonic()
        if now - self._last < self.seconds:
            return False
        self._last = now
        return True


#: Worker settings for CPU-bound runs: the statistical profiler (every 10 ms) and the GIL monitor (every
#: 1 ms) take the GIL from the simulation thread; a campaign needs neither.
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    # one run at a time per worker thread, so a run's time on a worker is the time it has been running
    "distributed.scheduler.worker-saturation": 1.0,
    # a run whose worker dies is tried once more by the scheduler (and resubmitted once, _execute),
    # then it is a row with status "crashed"
    "distributed.scheduler.allowed-failures": 1,
    # the workers' own log (a run cancelled on Ctrl-C is a warning there; a heartbeat that meets the
    # scheduler already closed at the end is an error with its traceback, which a fresh-clone CI printed
    # under a campaign's one line) is Dask's, not the campaign's: a run's own failure comes back through
    # its future as a row. Read by each worker process as Dask starts in it, before the nanny hands it any
    # run
    "distributed.nanny.pre-spawn-environ.DASK_LOGGING__DISTRIBUTED": "critical",
}


def local_cluster(workers: int, dashboard: str | None = None):
    """A LocalCluster of ``workers`` single-threaded processes set up for simulations; with ``dashboard``
    (``host:port``, ``:port``) Dask's dashboard is served there and its link printed on stderr."""
    import dask
    from dask.distributed import LocalCluster

    if dashboard is not None and importlib.util.find_spec("bokeh") is None:  # Dask draws it with bokeh
        raise ScenarioError(f"--dashboard = {dashboard!r}: Dask's dashboard needs bokeh; install "
                            "spacecapture[dashboard]")  # fmt: skip

    # the worker processes ignore Ctrl-C (they inherit it): the campaign's own process handles it and
    # closes them, instead of every worker printing its traceback
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set(QUIET_WORKERS):
            # the scheduler serves HTTP (health, metrics) even without a dashboard: on a free port of the
            # loopback interface only, as the scheduler itself listens (nothing is reachable from outside)
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=dashboard or "127.0.0.1:0")  # fmt: skip
    except OSError as exc:
        if dashboard is None:  # not the dashboard's: as it was
            raise
        raise ScenarioError(f"--dashboard = {dashboard!r}: cannot serve it ({exc})") from None
    finally:
        signal.signal(signal.SIGINT, previous)
    if dashboard is not None:
        print(f"dashboard: {cluster.dashboard_link}", file=sys.stderr)
    return cluster


def connect(address: str, timeout: float = 10.0):
    """A client of the Dask scheduler at ``address`` with at least one worker; :class:`ScenarioError`
    within ``timeout`` seconds if there is no scheduler there, or (within as long again) no worker."""
    from dask.distributed import Client

    if "://" not in address or not address.split("://", 1)[1]:
        raise ScenarioError(f"--scheduler = {address!r}: give an address like tcp://host:8786")
    scheme = address.split("://", 1)[0]
    if scheme not in ("tcp", "tls", "inproc", "ws", "wss"):
        raise ScenarioError(f"--scheduler = {address!r}: scheme {scheme!r} is not one this installation can "
                            "use (tcp://, or tls:// with Dask's TLS configuration)")  # fmt: skip
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ScenarioError(f"--scheduler = {address!r}: no Dask scheduler answered ({exc})") from None
    except TypeError as exc:  # tls:// without a security configuration, among others
        raise ScenarioError(
            f"--scheduler = {address!r}: cannot connect ({exc}); for tls:// set Dask's "
            "distributed.comm.tls configuration (certificates)"
        ) from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        client.close()
        raise ScenarioError(
            f"--scheduler = {address!r}: the scheduler has no workers (none joined within "
            f"{timeout:g} s); start dask workers for it"
        ) from None
    return client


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
