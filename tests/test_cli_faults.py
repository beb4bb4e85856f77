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
    cases += _silently_wrong_cases(where) + _controller_cases(where)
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


def _failure(index: int, case: tuple, folder: Path, at_most: bool = False) -> str | None:
    """What is wrong with how one case ended (None: one line on stderr, or with ``at_most`` none or one,
    no traceback, its exit code)."""
    name, args, env, code = case
    environment = {k: v for k, v in {**os.environ, **env}.items() if v is not None}  # None: unset
    args = [arg.replace(OUT, str(folder / f"out-{index}")) for arg in args]
    proc = subprocess.run([sys.executable, "-m", "spacecapture", *args], capture_output=True, text=True,
                          env=environment, timeout=120, cwd=folder)  # fmt: skip
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    if (
        proc.returncode != code
        or "Traceback" in proc.stderr
        or len(lines) not in ((0, 1) if at_most else (1,))
    ):
        return f"{name}: exit {proc.returncode} (expected {code}), stderr: {proc.stderr[-300:]!r}"
    return None


#: Inputs that once ran and looked right, or ended in a traceback: each is refused in one line, exit 2.
SILENTLY_WRONG = {
    "log_longer.toml": "[simulation]\nlog_period = 0.5\nduration = 0.1\n",
    "unit_alone.toml": '[target]\nmass = "kg"\n',
    "unit_code.toml": '[target]\nmass = "1 kg**"\n',
    "unit_paren.toml": '[target]\nmass = "(1 kg"\n',
    "unit_index.toml": '[target]\nmass = "1 kg[0]"\n',
    "fast.toml": "[initial.target]\nspeed = 1e200\n",
    "spin.toml": '[initial.target]\nspin = "1e200 deg/s"\n',
    "light_base.toml": "[chaser.base]\nmass = 1e-30\n",
    "deep.toml": "[target]\nmass = " + "[" * 3000 + "]" * 3000 + "\n",
    "deep_table.toml": "[target]\nmass = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n",
    "tiny_step.toml": "[simulation]\nphysics_step = 1e-9\ncontrol_period = 1e-9\nlog_period = 1e-9\n"
                      "duration = 1e8\n",
}  # fmt: skip


def _silently_wrong_cases(where: Path) -> list[tuple[str, list[str], dict[str, str | None], int]]:
    for name, text in SILENTLY_WRONG.items():
        (where / name).write_text(text)
    (where / "deep_campaign.toml").write_text('[campaign]\nstrategies = ["combined"]\nx = ' + "[" * 3000
                                              + "]" * 3000 + "\n")  # fmt: skip
    run = ["run", "--quiet", "--out", OUT]
    cases = [(f"run {name}", [*run, "--scenario", str(where / name)], {}, 2) for name in SILENTLY_WRONG
             if name != "tiny_step.toml"]  # fmt: skip
    cases += [
        ("run --duration 1e-9", [*run, "--duration", "1e-9"], {}, 2),
        ("run --duration 0.0015", [*run, "--duration", "0.0015"], {}, 2),
        ("compare --duration 0.0015", ["compare", "--duration", "0.0015", "--out", OUT], {}, 2),
        ("run a tiny step --allow-large", [*run, "--allow-large", "--scenario",
                                           str(where / "tiny_step.toml")], {}, 2),
        ("scenario show deep.toml", ["scenario", "show", str(where / "deep.toml")], {}, 2),
        ("campaign deep_campaign.toml", ["campaign", str(where / "deep_campaign.toml"), "--out", OUT], {}, 2),
    ]  # fmt: skip
    return cases


#: A user's controllers that fail before their run or declare their channels wrongly.
CONTROLLERS = """
import numpy as np
from spacecapture import Channel, Command


class _Base:
    def reset(self, scenario, first):
        self.n = scenario.chaser.n_links

    def __call__(self, t, m):
        return Command(np.zeros(3), np.zeros(self.n))


class InitRaises(_Base):
    def __init__(self):
        raise ValueError("no gains given")


class ResetRaises(_Base):
    def reset(self, scenario, first):
        raise RuntimeError("cannot reset")


class CallRaises(_Base):
    def __call__(self, t, m):
        raise ZeroDivisionError("at the first sample")


class ChannelsList(_Base):
    channels = ["x"]


class ChannelsTaken(_Base):
    channels = {"q": Channel(("a",), ("m",))}


class ChannelsShape(_Base):
    channels = {"x": Channel(("a", "b"), ("m", "m"))}
    x = np.zeros(3)


class Prints(_Base):
    def __call__(self, t, m):
        print("sample", t)
        return super().__call__(t, m)
"""


def _controller_cases(where: Path) -> list[tuple[str, list[str], dict[str, str | None], int]]:
    (where / "faults2_controllers.py").write_text(CONTROLLERS)
    env: dict[str, str | None] = {"PYTHONPATH": str(where)}
    cases = []
    for name in ("InitRaises", "ResetRaises", "CallRaises", "ChannelsList", "ChannelsTaken", "ChannelsShape"):
        strategy = f"faults2_controllers:{name}"
        cases.append((f"run {name} --quiet", ["run", "--strategy", strategy, "--duration", "0.01", "--quiet",
                      "--no-figures", "--out", OUT], env, 1))  # fmt: skip
        if name != "CallRaises":
            cases.append((f"compare {name}", ["compare", "--strategies", f"none,{strategy}", "--duration",
                          "0.01", "--no-animation", "--out", OUT], env, 1))  # fmt: skip
    return cases


def test_run_json_keeps_stdout_json_when_the_controller_prints(folder, tmp_path):
    (folder / "faults2_controllers.py").write_text(CONTROLLERS)
    env = {**os.environ, "PYTHONPATH": str(folder)}
    proc = subprocess.run([sys.executable, "-m", "spacecapture", "run", "--strategy",
                           "faults2_controllers:Prints", "--duration", "0.003", "--json", "--no-figures",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env,
                          timeout=120)  # fmt: skip
    import json

    assert proc.returncode == 0, proc.stderr[-1000:]
    assert json.loads(proc.stdout)["status"] == "completed"
    assert proc.stderr.count("sample ") == 3  # t = 0, 1 and 2 ms (the final state is logged, not sampled)


def test_view_on_a_display_that_cannot_be_opened_is_one_line_and_leaves_no_log(folder, tmp_path):
    env = {**os.environ, "DISPLAY": ":97", "WAYLAND_DISPLAY": ""}
    proc = subprocess.run([sys.executable, "-m", "spacecapture", "view", str(folder / "result")],
                          capture_output=True, text=True, env=env, timeout=120, cwd=tmp_path)  # fmt: skip
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "cannot open the display" in lines[0], proc.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


TUNE = """[tune]
strategy = "combined"
trials = 1
duration = 0.05
[[parameter]]
key = "control.ik_gain"
low = 5
high = 40
[[vary]]
key = "initial.target.spin"
values = ["0 deg/s", "2 deg/s"]
"""


def _environment_cases(where: Path) -> list[tuple[str, list[str], dict[str, str | None], int]]:
    """Every command in three environments a user's machine may have: no C compiler on PATH, a MUJOCO_GL
    MuJoCo does not know, a HOME that cannot be written. Each completes (view: no display, exit 2)."""
    from .test_environment import no_compiler_env

    (where / "tune.toml").write_text(TUNE)
    bare = {k: v for k, v in no_compiler_env(where / "bare").items() if k in ("PATH", "SPACECAPTURE_CACHE")}
    environments: dict[str, dict[str, str | None]] = {
        "no compiler": {**bare, "CC": None, "SPACECAPTURE_NO_COMPILER_SAID": None},
        "MUJOCO_GL=bogus": {"MUJOCO_GL": "bogus"},
        "unwritable HOME": {"HOME": "/sys", "SPACECAPTURE_CACHE": None, "XDG_CACHE_HOME": None,
                            "XDG_CONFIG_HOME": None, "MPLCONFIGDIR": None},
    }  # fmt: skip
    result, good = str(where / "result"), str(where / "good.toml")
    commands = [
        (["run", "--duration", "0.05", "--quiet", "--out", OUT], 0),
        (["compare", "--strategies", "combined,none", "--duration", "0.05", "--out", OUT], 0),
        (["validate", "--duration", "0.05", "--out", OUT], 0),
        (["converge", "--duration", "0.05", "--steps", "0.001", "--integrators", "RK4", "--out", OUT], 0),
        (["campaign", good, "--workers", "1", "--out", OUT], 0),
        (["tune", str(where / "tune.toml"), "--workers", "1", "--out", OUT], 0),
        (["animate", result, "--out", OUT + ".gif", "--fps", "2"], 0),
        (["mjcf"], 0), (["scenario", "show", "--json"], 0), (["scenario", "init", OUT + ".toml"], 0),
        (["strategies"], 0), (["view", result], 2),
    ]  # fmt: skip
    cases = []
    for label, env in environments.items():
        for args, code in commands:
            view = {"DISPLAY": None, "WAYLAND_DISPLAY": None} if args[0] == "view" else {}
            cases.append((f"{' '.join(args[:2])} with {label}", args, {**env, **view}, code))
    return cases


@pytest.mark.slow
def test_every_command_in_a_bad_environment_says_it_in_one_line_at_most(folder):
    from concurrent.futures import ThreadPoolExecutor

    cases = _environment_cases(folder)
    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(lambda item: _failure(*item, folder, at_most=True), enumerate(cases, 1000)))
    failures = [failure for failure in outcomes if failure]
    assert not failures, "\n".join(failures)
