"""The environments a user's machine may have and CI's does not: no C compiler on PATH, a compiler that
fails (or warns), a MUJOCO_GL that MuJoCo does not know. Each runs, with the same results, and says what it
does instead in one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spacecapture import load_scenario, simulate
from spacecapture.native import compile_shared, find_compiler, flags


def no_compiler_env(where: Path) -> dict[str, str]:
    """The environment of a machine without a C compiler: a PATH of one folder holding only Python (no cc,
    gcc or clang), no CC, and a cache of its own (no compiled artefact from another test is found)."""
    bin_dir = where / "bin"
    bin_dir.mkdir(parents=True, exist_ok=True)
    for name in ("python", "python3"):
        if not (bin_dir / name).exists():
            (bin_dir / name).symlink_to(sys.executable)
    env = {k: v for k, v in os.environ.items() if k not in ("CC", "SPACECAPTURE_NO_COMPILER_SAID")}
    env.update(PATH=str(bin_dir), SPACECAPTURE_CACHE=str(where / "cache"))
    return env


def _spacecapture(*args: str, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "spacecapture", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=280)  # fmt: skip


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    """A folder and the environment of a machine without a compiler, shared (its cache: the Python chain
    is derived once)."""
    where = tmp_path_factory.mktemp("no-compiler")
    return where, no_compiler_env(where)


def test_without_a_compiler_the_default_run_is_the_python_path_with_the_same_results(bare):
    tmp_path, env = bare
    check = "import shutil, sysconfig; print(shutil.which(sysconfig.get_config_var('CC') or 'cc'))"
    assert subprocess.run([sys.executable, "-c", check], env=env, capture_output=True, text=True).stdout == (
        "None\n")  # fmt: skip
    out = tmp_path / "run"
    proc = _spacecapture("run", "--duration", "0.2", "--no-animation", "--quiet", "--out", str(out), env=env,
                         cwd=tmp_path)  # fmt: skip
    lines = _lines(proc.stderr)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(lines) == 1 and "no C compiler found" in lines[0], proc.stderr
    assert "<html" in (out / "report.html").read_text()[:500].lower()
    assert not list((tmp_path / "cache").rglob("*.so"))  # nothing was compiled
    # the Python path's run against the compiled one of this process: the laws agree to 1e-9 of their
    # scale on every sample (tests/test_compiled.py), so do the trajectories over 0.2 s
    from spacecapture.result import Result

    python = Result.load(out)
    compiled = simulate(load_scenario(), "combined", duration=0.2, progress=False)
    assert python.t.shape == compiled.t.shape
    for channel, atol in (("q", 1e-9), ("qd", 1e-8), ("tau", 1e-6), ("contact_force", 1e-6)):
        assert np.allclose(python[channel], compiled[channel], rtol=0, atol=atol), channel
    evaluation = json.loads((out / "evaluation.json").read_text())
    assert evaluation["status"] == "completed"


def test_without_a_compiler_a_campaign_completes_every_run(bare):
    tmp_path, env = bare
    (tmp_path / "c.toml").write_text('[campaign]\nstrategies = ["combined", "independent"]\n'
                                     'duration = 0.1\n[[vary]]\nkey = "initial.target.speed"\n'
                                     "values = [0.1, 0.2]\n")  # fmt: skip
    proc = _spacecapture("campaign", "c.toml", "--out", "c", "--workers", "2", "--json", env=env,
                         cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = _lines(proc.stderr)
    assert len(lines) == 1 and "no C compiler found" in lines[0], proc.stderr  # said once, not per worker
    import pandas as pd

    table = pd.read_parquet(tmp_path / "c" / "campaign.parquet")
    assert len(table) == 4 and set(table["status"]) == {"completed"}, table[["status", "message"]]


@pytest.fixture
def failing_cc(tmp_path, monkeypatch):
    """A "compiler" that says what a compiler says when it fails (a warning, then an error) and exits 1."""
    script = tmp_path / "failing-cc"
    script.write_text('#!/bin/sh\nif [ "$1" = "--version" ]; then echo "failing-cc 1.0"; exit 0; fi\n'
                      'echo "x.c:3:5: warning: unused variable" >&2\n'
                      'echo "x.c:7:1: error: expected declaration before end of input" >&2\n'
                      "exit 1\n")  # fmt: skip
    script.chmod(0o755)
    monkeypatch.setenv("CC", str(script))
    return str(script)


def test_a_compiler_that_fails_is_said_in_one_line_with_its_first_error(failing_cc, tmp_path, capsys):
    from spacecapture.model.codegen import load_chain

    source = tmp_path / "x.c"
    source.write_text("int f(void) { return 1; }\n")
    assert compile_shared(source, tmp_path / "x.so", failing_cc) is None
    lines = _lines(capsys.readouterr().err)
    assert len(lines) == 1, lines
    assert "x.c:7:1: error: expected declaration" in lines[0] and "compiled path is off" in lines[0]
    assert not list(tmp_path.glob("*.so")) and not list(tmp_path.glob(".x.*"))  # nothing half-written
    chain = load_chain(2, folder=tmp_path / "cache")  # the chain falls back to its Python code
    assert chain.backend == "python"
    assert "compiled path is off" in capsys.readouterr().err


def test_warnings_are_errors_only_where_asked(monkeypatch):
    monkeypatch.delenv("SPACECAPTURE_WERROR", raising=False)
    assert "-Werror" not in flags() and "-Wall" in flags()
    monkeypatch.setenv("SPACECAPTURE_WERROR", "1")
    assert flags()[-1] == "-Werror"


def test_the_packages_c_builds_without_a_warning(tmp_path, capsys):
    """CI's check (SPACECAPTURE_WERROR=1 in .ci/run) made here too: the generated chain with the control
    law, the spatial law with engine.c, and the loop in C, compile with -Wall -Werror and say nothing."""
    import mujoco

    from spacecapture.model.codegen import load_chain
    from spacecapture.model.engine import _load_spatial

    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler here")
    chain = load_chain(3, folder=tmp_path / "cache")
    include = Path(mujoco.__file__).parent / "include"
    stepper = Path(__import__("spacecapture.plant.stepper").plant.stepper.__file__).with_name("stepper.c")
    _load_spatial(3, cc, str(include), tmp_path / "cache")
    (spatial,) = (tmp_path / "cache").glob("spatial3-*/spatial.c")
    capsys.readouterr()
    command = [*cc.split(), *flags(), "-Werror", "-o"]
    sources = ((chain.folder / "chain.c", []), (stepper, [f"-I{include}"]), (spatial, [f"-I{include}"]))
    for source, extra in sources:
        proc = subprocess.run([*command, str(tmp_path / "out.so"), *extra, str(source), "-lm"],
                              capture_output=True, text=True)  # fmt: skip
        assert proc.returncode == 0 and not proc.stderr.strip(), (source.name, proc.stderr[:2000])


def test_a_mujoco_gl_that_mujoco_does_not_know_is_taken_out_before_its_import(monkeypatch, tmp_path):
    from spacecapture.plotting import render

    monkeypatch.setattr(render, "_REFUSED_GL", [])
    monkeypatch.setenv("MUJOCO_GL", "bogus")
    said = render.unknown_gl_backend()
    assert said is not None and "MUJOCO_GL = 'bogus'" in said and "egl" in said
    assert "MUJOCO_GL" not in os.environ
    path, reason = render.render_saved(tmp_path / "nothing", tmp_path / "capture.mp4")
    assert reason == said and not path.exists()  # no child tried, nothing written
    for known in ("egl", "osmesa", "OSMesa ", "disable", ""):
        monkeypatch.setenv("MUJOCO_GL", known)
        assert render.unknown_gl_backend() is None and os.environ["MUJOCO_GL"] == known


def test_the_command_line_starts_without_the_heavy_libraries():
    """A command that refuses its input, or prints help, starts on what it needs: importing the command
    line (and the package with it) loads none of the libraries that cost a second or more of start each
    (scipy alone was 1.6 s of a refused scenario's 2.4 s; the paper's base gains as unit strings imported
    pint for every scenario); each is imported where it is used."""
    heavy = ("scipy", "pint", "sympy", "mujoco", "matplotlib", "pandas", "pyarrow", "distributed", "optuna")
    code = f"import sys, spacecapture.cli, spacecapture; print([m for m in {heavy!r} if m in sys.modules])"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]", proc.stdout
    code = "import sys; from spacecapture import load_scenario; load_scenario(); print('pint' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip() == "False", proc.stdout + proc.stderr
