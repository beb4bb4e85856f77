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
    "FLAGS", "build_key", "built_library", "cache_dir", "compile_shared", "find_compiler", "first_error",
    "flags", "load_library", "symbol_address", "write_atomic",
]  # fmt: skip

#: Flags of every compiled artefact: no fused multiply-add (the compiled laws must round as their
#: references do), every warning shown. Warnings are errors only where ``$SPACECAPTURE_WERROR`` is 1
#: (CI sets it, :func:`flags`): a user's newer compiler may warn where CI's does not, and that must not
#: cost the compiled path.
FLAGS = ("-O2", "-ffp-contract=off", "-Wall", "-shared", "-fPIC")


def flags() -> tuple[str, ...]:
    """The flags of this build: :data:`FLAGS`, with ``-Werror`` where ``$SPACECAPTURE_WERROR`` is 1."""
    return (*FLAGS, "-Werror") if os.environ.get("SPACECAPTURE_WERROR") == "1" else FLAGS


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
    if not os.environ.get(CACHE_SAID):  # a campaign's run processes: their campaign has said it
        print(f"warning: cache folder {str(folder)!r} cannot be used ({why}); using {temporary} instead",
              file=sys.stderr)  # fmt: skip
    return temporary


#: Set in a campaign's run processes: the cache's fallback is said once, by the campaign itself.
CACHE_SAID = "SPACECAPTURE_CACHE_FALLBACK_SAID"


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
    """The C compiler command (``$CC``, else Python's, else ``cc``), or None where none is found (said
    once per process, in one line: the Python references run instead)."""
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    exe = cc.split()[0]
    if shutil.which(exe):
        return cc
    _no_compiler(exe)
    return None


#: Set in the environment once the missing compiler is said: the processes started after it (a
#: campaign's workers) inherit it and say nothing more.
_SAID = "SPACECAPTURE_NO_COMPILER_SAID"


@functools.cache
def _no_compiler(exe: str) -> None:
    import sys

    if os.environ.get(_SAID) == exe:
        return
    os.environ[_SAID] = exe
    print(f"note: no C compiler found ({exe!r} is not on PATH; set CC to one): the model, the laws and the "
          "loop run in Python (same results, many times slower)", file=sys.stderr)  # fmt: skip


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
    digest.update(f"cc={cc and _compiler_identity(cc)};flags={' '.join(flags())};v={__version__}".encode())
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
    and digest recorded); None when the compiler fails, said in one line on stderr with the compiler's
    first error (the caller runs its Python reference instead)."""
    import sys

    lib.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=lib.parent, prefix=f".{lib.stem}.", suffix=".so")
    os.close(fd)
    command = [*cc.split(), *flags(), *(f"-I{folder}" for folder in include), "-o", tmp, str(source), "-lm"]
    try:
        proc = subprocess.run(command, capture_output=True, text=True)
    except OSError as exc:  # the compiler found on PATH cannot be started
        proc = subprocess.CompletedProcess(command, 127, "", f"{cc}: {exc.strerror or exc}")
    if proc.returncode != 0:
        os.unlink(tmp)
        print(f"warning: compiling {source.name} failed ({first_error(proc.stderr, proc.returncode)}); the "
              "compiled path is off and the Python reference runs instead (same results, many times "
              "slower)", file=sys.stderr)  # fmt: skip
        return None
    write_atomic(_record(lib), _fingerprint(Path(tmp).read_bytes()))
    os.replace(tmp, lib)
    return lib


def first_error(stderr: str, returncode: int) -> str:
    """The compiler's first error in its output (the first line that says "error", else its first line),
    shortened to one line."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    found = next((line for line in lines if "error" in line.lower()), lines[0] if lines else "")
    found = found or f"exit {returncode}, nothing said"
    return found if len(found) <= 200 else found[:197] + "..."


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
