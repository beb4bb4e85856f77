"""Native code, in one place: the C compiler, its flags, the cache folder, the build keys and the checks
that an artefact is the one that was built, for every compiled piece of the package (the chain's generated
model and control law, the loop in C).

Every artefact is written atomically beside a record of its size and SHA-256 (``<lib>.sha256``); a
library whose bytes no longer match its record (a truncated or foreign file) is rebuilt, never loaded.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path

__all__ = [
    "FLAGS", "build_key", "built_library", "cache_dir", "compile_shared", "find_compiler", "load_library",
    "symbol_address", "write_atomic",
]  # fmt: skip

#: Flags of every compiled artefact: no fused multiply-add (the compiled laws must round as their
#: references do), warnings as errors.
FLAGS = ("-O2", "-ffp-contract=off", "-Wall", "-Werror", "-shared", "-fPIC")


def cache_dir() -> Path:
    """Where generated code lives: ``$SPACECAPTURE_CACHE``, else the user's cache folder; created private
    to the user. Code found there is executed, so a folder another user owns or others can write to is
    refused (:class:`~spacecapture.errors.ScenarioError`); one that cannot be written is replaced by a
    private temporary folder for this process, with a one-line warning."""
    env = os.environ.get("SPACECAPTURE_CACHE")
    if env:
        return _private(Path(env))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return _private(Path(base) / "spacecapture")


@functools.cache
def _private(folder: Path) -> Path:
    from .errors import ScenarioError

    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = folder.stat()
    except OSError as exc:
        return _temporary(folder, exc.strerror or str(exc))
    if info.st_uid != os.getuid():
        raise ScenarioError(f"cache folder {str(folder)!r} belongs to another user; its code would run as "
                            "yours: set SPACECAPTURE_CACHE to a folder of your own")  # fmt: skip
    if info.st_mode & 0o022:
        raise ScenarioError(f"cache folder {str(folder)!r} can be written by others (mode "
                            f"{info.st_mode & 0o777:o}); its code would run as yours: chmod go-w it, or set "
                            "SPACECAPTURE_CACHE to a private folder")  # fmt: skip
    if not os.access(folder, os.W_OK | os.X_OK):
        return _temporary(folder, "not writable")
    return folder


def _temporary(folder: Path, why: str) -> Path:
    import sys

    temporary = private_temporary("spacecapture-cache")
    print(f"warning: cache folder {str(folder)!r} cannot be used ({why}); using {temporary} instead",
          file=sys.stderr)  # fmt: skip
    return temporary


def private_temporary(prefix: str) -> Path:
    """A folder of this user's in the temporary folder, the same for every process (``PREFIX-UID``, made
    private, refused if another user owns it, it is a link or others may enter it); where it cannot be
    had, a new one for this process, removed when the process ends."""
    import atexit
    import stat

    shared = Path(tempfile.gettempdir()) / f"{prefix}-{os.getuid()}"
    try:
        shared.mkdir(mode=0o700, exist_ok=True)
        info = shared.lstat()
        if stat.S_ISDIR(info.st_mode) and info.st_uid == os.getuid() and not info.st_mode & 0o077:
            return shared
    except OSError:
        pass
    own = Path(tempfile.mkdtemp(prefix=f"{prefix}-"))
    atexit.register(shutil.rmtree, own, ignore_errors=True)
    return own


def find_compiler() -> str | None:
    """The C compiler command (``$CC``, else Python's, else ``cc``), or None where none is found."""
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    exe = cc.split()[0]
    return cc if shutil.which(exe) else None


@functools.cache
def _compiler_identity(cc: str) -> str:
    """The first line of ``cc --version`` (the compiler and its version), part of every build key."""
    try:
        proc = subprocess.run([*cc.split(), "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return cc
    return (proc.stdout.splitlines() or [cc])[0]


def build_key(cc: str | None, *inputs: bytes | str) -> str:
    """A digest of everything an artefact is built from: its ``inputs`` (sources, versions), the
    compiler's identity, the flags and the package version."""
    from ._version import __version__

    digest = hashlib.sha256()
    for item in inputs:
        digest.update(item if isinstance(item, bytes) else item.encode())
        digest.update(b"\0")
    digest.update(f"cc={cc and _compiler_identity(cc)};flags={' '.join(FLAGS)};v={__version__}".encode())
    return digest.hexdigest()[:12]


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
    os.replace(tmp, path)


def _record(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def _fingerprint(data: bytes) -> str:
    return f"{len(data)} {hashlib.sha256(data).hexdigest()}"


def compile_shared(source: Path, lib: Path, cc: str, include: tuple[str, ...] = ()) -> Path | None:
    """Compile the C file ``source`` into the shared library ``lib`` (written atomically, with its size
    and digest recorded); None when the compiler fails."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=lib.parent, prefix=f".{lib.stem}.", suffix=".so")
    os.close(fd)
    command = [*cc.split(), *FLAGS, *(f"-I{folder}" for folder in include), "-o", tmp, str(source), "-lm"]
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        os.unlink(tmp)
        return None
    write_atomic(_record(lib), _fingerprint(Path(tmp).read_bytes()))
    os.replace(tmp, lib)
    return lib


def load_library(lib: Path) -> ctypes.CDLL | None:
    """The library ``lib`` if its bytes are the ones recorded when it was built, else None (the caller
    rebuilds it): a truncated or replaced file is never loaded."""
    try:
        recorded = _record(lib).read_text().strip()
        data = lib.read_bytes()
    except OSError:
        return None
    if recorded != _fingerprint(data):
        return None
    return ctypes.CDLL(str(lib))


def built_library(source: Path, lib: Path, cc: str, include: tuple[str, ...] = ()) -> ctypes.CDLL | None:
    """The library ``lib`` of the C file ``source``: the one cached if its bytes are the ones recorded
    (:func:`load_library`), else compiled anew (:func:`compile_shared`) and loaded; None when the compiler
    fails."""
    loaded = load_library(lib)
    if loaded is None and compile_shared(source, lib, cc, include) is not None:
        loaded = load_library(lib)
    return loaded


def symbol_address(lib: ctypes.CDLL, name: str) -> int:
    """The address of the function ``name`` of a loaded library, for C that calls it."""
    address = ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
    assert address is not None, name
    return address
