"""Every command of the command line, walked with bad inputs and bad environments: one line on stderr,
no traceback, the documented exit code (docs/faults.md, "Exit codes and faults")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

BAD_FILES = {
    "unknown_key.toml": "[target]\nmas = 3\n",
    "bad_unit.toml": '[target]\nmass = "3 m"\n',
    "nested.toml": "[target]\nmass = [[[[1]]]]\n",
    "powers.toml": '[target]\nmass = "9**9**9 kg"\n',
    "not_toml.toml": "[target\nmass = 3\n",
    "bad_noise.toml": '[sensing.noise]\nbase_pose = ["1 mm", "1 mm"]\n',
    "bad_delay.toml": '[sensing]\ndelay = "0.5 ms"\n',
}
CAMPAIGNS = {
    "twice.toml": '[campaign]\nstrategies = ["combined", "combined"]\n',
    "string_key.toml": '[campaign]\nstrategies = ["combined"]\n[[vary]]\nkey = "simulation.integrator"\n'
                       'values = ["RK4", "Euler"]\n',
    "bad_variant.toml": '[campaign]\nstrategies = ["x"]\n[campaign.variants.x]\nstrategy = "nope"\n',
}  # fmt: skip


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    where = tmp_path_factory.mktemp("cli")
    for name, text in {**BAD_FILES, **CAMPAIGNS}.items():
        (where / name).write_text(text)
    (where / "a_file").write_text("not a folder")
    (where / "good.toml").write_text('[campaign]\nstrategies = ["combined"]\nduration = 0.1\n')
    shared = where / "shared-cache"
    shared.mkdir()
    shared.chmod(0o777)
    from spacecapture import load_scenario, simulate

    simulate(load_scenario(), "none", duration=0.05, progress=False).save(where / "result")
    return where


#: Where a case's command writes: a folder of its own for each case (they run two at a time).
OUT = "{out}"


def _cases(where: Path) -> list[tuple[str, list[str], dict[str, str | None], int]]:
    out = OUT
    cases = []
    for command in (["run", "--duration", "0.1", "--quiet", "--out", out], ["compare", "--duration", "0.1",
                    "--out", out], ["validate", "--duration", "0.1", "--out", out], ["converge", "--duration",
                    "0.1", "--steps", "0.001", "--integrators", "RK4", "--out", out], ["mjcf"]):  # fmt: skip
        for name in BAD_FILES:
            cases.append((f"{command[0]} {name}", [*command, "--scenario", str(where / name)], {}, 2))
    for name in BAD_FILES:
        cases.append((f"scenario show {name}", ["scenario", "show", str(where / name)], {}, 2))
    for command in ("run", "compare", "validate", "converge"):
        a_file = str(where / "a_file")
        cases.append((f"{command} --out a file", [command, "--duration", "0.1", "--out", a_file], {}, 2))
        cases.append((f"{command} --out ''", [command, "--duration", "0.1", "--out", ""], {}, 2))
    for name in CAMPAIGNS:
        cases.append((f"campaign {name}", ["campaign", str(where / name), "--out", out + "-c"], {}, 2))
    good = str(where / "good.toml")
    cases += [
        ("campaign ucx://", ["campaign", good, "--scheduler", "ucx://127.0.0.1:1", "--out", out], {}, 2),
        ("campaign tls://", ["campaign", good, "--scheduler", "tls://127.0.0.1:1", "--out", out], {}, 2),
        ("run unknown strategy", ["run", "--strategy", "nope", "--out", out], {}, 2),
        ("run a path as strategy", ["run", "--strategy", "./x.py:X", "--out", out], {}, 2),
        ("run a bad implementation", ["run", "--duration", "0.1", "--quiet", "--out", out],
         {"SPACECAPTURE_IMPLEMENTATION": "fast"}, 2),
        ("run a bad backend", ["run", "--duration", "0.1", "--quiet", "--out", out],
         {"SPACECAPTURE_BACKEND": "fast"}, 2),
        ("run a shared cache", ["run", "--duration", "0.1", "--quiet", "--out", out],
         {"SPACECAPTURE_CACHE": str(where / "shared-cache")}, 2),
        ("validate huge torques", ["validate", "--torques=1e8,1e8,1e8", "--duration", "0.5", "--out", out],
         {}, 2),
        ("animate no result", ["animate", str(where / "nothing-here")], {}, 2),
        ("scenario init onto a folder", ["scenario", "init", str(where)], {}, 2),
        # the environment: folders nobody may write (sysfs refuses even root), a HOME that cannot be
        # written (its cache and matplotlib's) (one line of warning, the run goes on: exit 0)
        ("campaign --out unwritable", ["campaign", good, "--out", f"{UNWRITABLE}/c", "--workers", "1"], {},
         2),
        ("scenario init unwritable", ["scenario", "init", f"{UNWRITABLE}.toml"], {}, 2),
        ("animate --out unwritable", ["animate", str(where / "result"), "--out", f"{UNWRITABLE}.mp4"], {}, 2),
        ("run an unwritable HOME", ["run", "--duration", "0.05", "--quiet", "--no-animation", "--out", out],
         {"HOME": "/sys", "SPACECAPTURE_CACHE": None, "XDG_CACHE_HOME": None, "XDG_CONFIG_HOME": None,
          "MPLCONFIGDIR": None}, 0),
    ]  # fmt: skip
    for command in ("run", "compare", "validate", "converge"):
        unwritable = [command, "--duration", "0.1", "--out", UNWRITABLE]
        cases.append((f"{command} --out unwritable", unwritable, {}, 2))
    if not Path("/sys/kernel").is_dir():  # no sysfs here (not Linux): nothing is unwritable to root
        cases = [case for case in cases if not any(UNWRITABLE in arg for arg in case[1])]
    return cases


#: A folder that cannot be made, whoever runs the tests (sysfs refuses new entries even to root).
UNWRITABLE = "/sys/spacecapture-test"


@pytest.mark.slow
def test_every_command_faults_in_one_line(folder):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:  # each case is a process of its own
        outcomes = list(pool.map(lambda item: _failure(*item, folder), enumerate(_cases(folder))))
    failures = [failure for failure in outcomes if failure]
    assert not failures, "\n".join(failures)


def _failure(index: int, case: tuple, folder: Path) -> str | None:
    """What is wrong with how one case ended (None: one line on stderr, no traceback, its exit code)."""
    name, args, env, code = case
    environment = {k: v for k, v in {**os.environ, **env}.items() if v is not None}  # None: unset
    args = [arg.replace(OUT, str(folder / f"out-{index}")) for arg in args]
    proc = subprocess.run([sys.executable, "-m", "spacecapture", *args], capture_output=True, text=True,
                          env=environment, timeout=120, cwd=folder)  # fmt: skip
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    if proc.returncode != code or "Traceback" in proc.stderr or len(lines) != 1:
        return f"{name}: exit {proc.returncode} (expected {code}), stderr: {proc.stderr[-300:]!r}"
    return None
