"""Writing into an output folder without following a link the tool did not make: every file is written
under a fresh name (created with ``O_EXCL | O_NOFOLLOW``, which never opens an existing entry or a link)
and renamed over its final name (a rename replaces a link planted there instead of writing through it),
and a folder whose entries are links is refused before anything is written into it.

A reader of the folder meanwhile sees the old file or the new one, whole: never a file cut short by a
write the system refused (a full disk, ``ulimit -f``).
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable, Iterable
from pathlib import Path

from .errors import ScenarioError

__all__ = ["open_private", "refuse_links", "write_file", "write_via"]


def _temporary(path: Path) -> Path:
    # the final suffix kept at the end: a writer that picks the format by it (ffmpeg) picks the same one
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")


def write_via(path: Path, write: Callable[[Path], object]) -> Path:
    """Call ``write`` on a fresh temporary name beside ``path`` (made empty here, never a link), then
    rename it to ``path``: the file appears whole or not at all, and a link at ``path`` is replaced,
    never followed. The temporary file is removed if ``write`` raises."""
    tmp = _temporary(path)
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644))
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_file(path: Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` as :func:`write_via` does."""
    payload = data.encode("utf-8") if isinstance(data, str) else data

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            handle.write(payload)

    return write_via(path, write)


def open_private(path: Path, flags: int, mode: int = 0o644) -> int:
    """``os.open`` that refuses a link at ``path`` (``O_NOFOLLOW``): one line naming it, instead of
    opening (or creating) the file the link points to."""
    try:
        return os.open(path, flags | os.O_NOFOLLOW, mode)
    except OSError as exc:
        if path.is_symlink():
            raise _linked(path.parent, path) from None
        raise exc


def refuse_links(folder: Path, subfolders: Iterable[str] = ()) -> None:
    """Refuse (:class:`ScenarioError`) an output folder holding a symbolic link among its entries or the
    entries of the ``subfolders`` a command writes into: a command that clears and writes a folder never
    follows a link it did not make. The folder itself may be a link (its name is the user's choice)."""
    places = [folder, *(folder / name for name in subfolders)]
    for place in places:
        if place is not folder and (place.is_symlink() or not place.is_dir()):
            continue  # a linked subfolder is an entry of the folder: refused there
        try:
            entries = list(os.scandir(place))
        except FileNotFoundError:
            continue
        for entry in entries:
            if entry.is_symlink():
                raise _linked(folder, Path(entry.path))


def _linked(folder: Path, path: Path) -> ScenarioError:
    try:
        target = os.readlink(path)
    except OSError:
        target = "?"
    return ScenarioError(
        f"--out = {str(folder)!r}: {path.relative_to(folder) if path.is_relative_to(folder) else path} is "
        f"a symbolic link (to {target}); outputs are never written through a link: remove it, or use "
        "another folder"
    )
