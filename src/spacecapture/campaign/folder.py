"""A campaign's folder: what campaign it holds (a digest of the resolved campaign), who is using it (a lock
with the owner's process id) and which row files can be trusted (readable, the right index, the right
spec)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import uuid
from pathlib import Path
from typing import Any

from .._version import __version__
from ..errors import ScenarioError
from ..writing import open_private, write_file, write_via
from .spec import Campaign, RunSpec

__all__ = [
    "CAMPAIGN_FILE",
    "BAD_DIR",
    "ROWS_DIR",
    "FolderLock",
    "campaign_identity",
    "check_identity",
    "row_path",
    "spec_digest",
    "trusted_rows",
    "write_row",
]

ROWS_DIR = "rows"
BAD_DIR = "rows-set-aside"
#: The subfolders a campaign writes into (its rows, the rows set aside, the worst runs' scenarios).
SUBFOLDERS = (ROWS_DIR, BAD_DIR, "worst")
CAMPAIGN_FILE = "campaign.json"
LOCK_FILE = ".lock"


def _digest(data: Any) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def campaign_identity(campaign: Campaign, n_runs: int) -> dict[str, Any]:
    """What makes a campaign the one it is, each part with its digest, and the digest of the whole."""
    parts = {
        "campaign": campaign.campaign.model_dump(mode="json"),
        "vary": [v.model_dump(mode="json", exclude_none=True) for v in campaign.vary],
        "base scenario": campaign.base,
        "package version": __version__,
    }
    digests = {name: _digest(value) for name, value in parts.items()}
    return {"source": campaign.source, "runs": n_runs, "parts": parts, "digests": digests,
            "digest": _digest(digests)}  # fmt: skip


def check_identity(folder: Path, identity: dict[str, Any], resume: bool) -> None:
    """Refuse a folder that holds another campaign (or, to resume, none at all); touches nothing."""
    path = folder / CAMPAIGN_FILE
    has_rows = (folder / ROWS_DIR).is_dir() and any((folder / ROWS_DIR).glob("run-*.parquet"))
    if not resume:
        if has_rows:
            raise ScenarioError(
                f"--out = {str(folder)!r} already holds a campaign's rows; pass --resume to continue it, "
                "or choose another folder"
            )
        return
    if not path.exists():
        raise ScenarioError(f"--out = {str(folder)!r} holds no campaign to resume (no {CAMPAIGN_FILE})")
    try:
        recorded = json.loads(path.read_text())
        old = recorded["digests"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ScenarioError(f"{path}: not a campaign record this version can read; resume refused") from None
    if recorded.get("digest") != identity["digest"]:
        changed = [name for name, digest in identity["digests"].items() if old.get(name) != digest]
        raise ScenarioError(
            f"--resume: {str(folder)!r} holds another campaign ({', '.join(changed) or 'its record'} "
            "changed); nothing was touched: resume with the file it was started with, or use another --out"
        )


def write_identity(folder: Path, identity: dict[str, Any]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    write_file(folder / CAMPAIGN_FILE, json.dumps(identity, indent=2, default=str))


class FolderLock:
    """Keeps a second process off a campaign folder: an OS lock (``fcntl.flock``) on ``.lock``, held as
    long as its descriptor is open, so a process that dies releases it and no stale lock can be taken
    twice; the file names the owner (host and process id) for the message."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK_FILE
        self.mine = f"{socket.gethostname()} {os.getpid()}"
        self._fd: int | None = None

    def __enter__(self) -> FolderLock:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = open_private(self.path, os.O_CREAT | os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            owner = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise ScenarioError(f"{str(self.path.parent)!r} is in use by {owner} (it holds {LOCK_FILE}); "
                                "wait for it, or use another --out") from None  # fmt: skip
        os.ftruncate(fd, 0)
        os.pwrite(fd, self.mine.encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.close(self._fd)  # releases the lock; the file stays, free
            self._fd = None


def spec_digest(spec: RunSpec) -> str:
    """The digest of what a run is (scenario values, options, strategy); a row file carries it."""
    return _digest(spec.model_dump(mode="json"))


def row_path(folder: Path, index: int) -> Path:
    return folder / ROWS_DIR / f"run-{index:06d}.parquet"


def write_row(folder: Path, row: dict[str, Any]) -> None:
    """Write one row file, whole or not at all (a unique temporary name, then an atomic rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    write_via(row_path(folder, row["index"]), lambda tmp: pq.write_table(pa.Table.from_pylist([row]), tmp))


def trusted_rows(folder: Path, specs: list[RunSpec]) -> tuple[set[int], list[str]]:
    """The indices whose row file is readable, holds one row of that index and the spec's digest; every
    other row file is moved to ``rows-set-aside/`` (kept, not trusted). Returns (indices, what was moved
    and why)."""
    import pyarrow.parquet as pq

    digests = {s.index: spec_digest(s) for s in specs}
    good: set[int] = set()
    moved: list[str] = []
    for path in sorted((folder / ROWS_DIR).glob("*")):
        reason = None
        try:
            index = int(path.stem.split("-")[1]) if path.name.startswith("run-") else None
            if index is None or path.suffix != ".parquet":
                reason = "not a row file"
            else:
                table = pq.read_table(path)
                if table.num_rows != 1 or table.column("index")[0].as_py() != index:
                    reason = "its index is not its name's"
                elif table.column("spec_digest")[0].as_py() != digests.get(index):
                    reason = "it belongs to another run"
        except Exception as exc:  # unreadable, truncated, garbled: any reader error
            reason = f"unreadable ({type(exc).__name__})"
        if reason is None:
            good.add(index)  # type: ignore[arg-type]
            continue
        aside = folder / BAD_DIR
        aside.mkdir(exist_ok=True)
        shutil.move(str(path), aside / f"{path.name}.{uuid.uuid4().hex[:6]}")
        moved.append(f"{path.name}: {reason}")
    return good, moved
