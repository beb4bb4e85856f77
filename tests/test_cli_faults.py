"""Every command of the command line, walked with bad inputs and bad environments: one line on stderr,
no traceback, the documented exit code (docs/faults.md, "Exit codes and faults")."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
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
    cases += _campaign_and_tune_cases(where)
    if not Path("/sys/kernel").is_dir():  # no sysfs here (not Linux): nothing is unwritable to root
        cases = [case for case in cases if not any(UNWRITABLE in arg for arg in case[1])]
    return cases


def _campaign_and_tune_cases(where: Path) -> list[tuple[str, list[str], dict[str, str | None], int]]:
    """Issue 28's campaign and tune faults, each one line: the working folder as --out, a planted link, a
    scenario's table in a campaign file, a bad --storage, --resume with no study."""
    (where / "tune.toml").write_text(TUNE_FILE)
    (where / "target.toml").write_text(SMALL_CAMPAIGN + "[target]\nmass = 3\n")
    (where / "linked").mkdir(exist_ok=True)
    if not (where / "linked" / "rows").is_symlink():
        (where / "linked" / "rows").symlink_to(where / "elsewhere")
    good, tune = str(where / "good.toml"), str(where / "tune.toml")
    cases = [("campaign --out .", ["campaign", good, "--out", "."], {}, 2)]
    cases += [
        ("tune --out .", ["tune", tune, "--out", "."], {}, 2),
        ("campaign a linked rows/", ["campaign", good, "--out", str(where / "linked")], {}, 2),
        ("campaign [target]", ["campaign", str(where / "target.toml"), "--out", OUT], {}, 2),
        ("tune --resume no study", ["tune", tune, "--out", OUT, "--resume"], {}, 2),
    ]
    # one storage here (each of the others: test_a_bad_storage_is_one_line_and_exit_2_and_creates_nothing)
    storage = f"sqlite:///{where / 'a_file'}"
    cases.append(("tune --storage not a database", ["tune", tune, "--out", OUT, "--storage", storage], {}, 2))
    return cases


#: A folder that cannot be made, whoever runs the tests (sysfs refuses new entries even to root).
UNWRITABLE = "/sys/spacecapture-test"


#: The cases in parts of a test each (one test of all 100 ran past pytest's 300 s on a loaded machine).
PARTS = 4


@pytest.mark.slow
@pytest.mark.parametrize("part", range(PARTS))
def test_every_command_faults_in_one_line(folder, part):
    from concurrent.futures import ThreadPoolExecutor

    cases = list(enumerate(_cases(folder)))[part::PARTS]
    with ThreadPoolExecutor(2) as pool:  # each case is a process of its own
        outcomes = list(pool.map(lambda item: _failure(*item, folder), cases))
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
        if name in ("InitRaises", "ChannelsShape"):  # compare: a fault before the run and one in it (the
            # others take the same path in compare; each compare writes the figures of the run that completed)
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
@pytest.mark.parametrize("environment", ["no compiler", "MUJOCO_GL=bogus", "unwritable HOME"])
def test_every_command_in_a_bad_environment_says_it_in_one_line_at_most(folder, environment):
    from concurrent.futures import ThreadPoolExecutor

    cases = [(i, c) for i, c in enumerate(_environment_cases(folder), 1000) if c[0].endswith(environment)]
    assert len(cases) == 12
    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(lambda item: _failure(item[0], item[1], folder, at_most=True), cases))
    failures = [failure for failure in outcomes if failure]
    assert not failures, "\n".join(failures)


# --- issue 28: links in --out, a campaign that hangs, results that look right and are not (faults1) ---

#: Controllers that fail in every way a process can, from 0.05 s on.
FAULT_STRATEGIES = """
import ctypes, os, time
from spacecapture import Command


class _Late:
    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        if t > 0.05:
            self.fault()
        return Command.zero(3)


class Hangs(_Late):
    def fault(self):
        time.sleep(3600)


class Busy(_Late):
    def fault(self):
        while True:
            pass


class Segfault(_Late):
    def fault(self):
        ctypes.string_at(0)


class Exits(_Late):
    def fault(self):
        os._exit(3)


class Interrupts(_Late):
    def fault(self):
        raise KeyboardInterrupt


class Raises(_Late):
    def fault(self):
        raise RuntimeError("navigation lost")
"""


@pytest.fixture
def faulty(tmp_path, monkeypatch):
    """A folder holding ``faultzoo.py`` (the strategies above), on the path of this process and of the
    processes it starts."""
    (tmp_path / "faultzoo.py").write_text(FAULT_STRATEGIES)
    monkeypatch.syspath_prepend(str(tmp_path))
    paths = [str(tmp_path), os.environ.get("PYTHONPATH")]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, paths)))
    return tmp_path


def _spacecapture(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "spacecapture", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)  # fmt: skip


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


def test_a_campaign_of_hanging_busy_segfaulting_and_exiting_runs_ends_in_bounded_time(faulty):
    """The issue's campaign (each fault beside ``combined``, two scenarios, two workers; the issue's
    run_timeout of 8 s is 3 here, each ``combined`` run taking 30-50 ms in its warmed-up process)
    once left six runs waiting for ever. Each run now ends as a row within its timeout plus its process's
    restart, whatever its neighbours do: the hung and busy ones ``timeout``, the segfaulting and exiting
    ones ``crashed`` (their process died twice), a controller's KeyboardInterrupt an ``error`` row, every
    ``combined`` run ``completed``; exit 1 (runs did not complete) in one line."""
    from spacecapture import load_scenario, simulate

    simulate(load_scenario(), "combined", duration=0.01, progress=False)  # the compiled law, built once
    names, timeout = ["Hangs", "Busy", "Segfault", "Exits", "Interrupts"], 3
    strategies = ", ".join(f'"faultzoo:{name}"' for name in names)
    (faulty / "c.toml").write_text(f'[campaign]\nstrategies = [{strategies}, "combined"]\nduration = 0.3\n'
                                   f'run_timeout = {timeout}\n[[vary]]\nkey = "initial.target.speed"\n'
                                   "values = [0.1, 0.2]\n")  # fmt: skip
    started = time.monotonic()
    proc = _spacecapture("campaign", "c.toml", "--out", "o", "--workers", "2", "--json", cwd=faulty)
    took = time.monotonic() - started
    # 4 runs of 3 s, 4 of two process starts each, on 2 workers
    assert took < 200, took
    assert proc.returncode == 1, proc.stderr
    lines = _lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert "10 of 12 runs did not complete (4 crashed, 2 error, 4 timeout)" in lines[0], lines
    import pandas as pd

    table = pd.read_parquet(faulty / "o" / "campaign.parquet")
    assert sorted(table["index"]) == list(range(12))
    statuses = table.groupby("strategy")["status"].apply(set).to_dict()
    assert statuses == {"faultzoo:Hangs": {"timeout"}, "faultzoo:Busy": {"timeout"},
                        "faultzoo:Segfault": {"crashed"}, "faultzoo:Exits": {"crashed"},
                        "faultzoo:Interrupts": {"error"}, "combined": {"completed"}}, statuses  # fmt: skip
    assert (
        table[table["strategy"] == "faultzoo:Interrupts"]["message"].str.contains("KeyboardInterrupt").all()
    )
    assert table[table["strategy"] == "faultzoo:Segfault"]["message"].str.contains("SIGSEGV").all()
    timed = table[table["status"] == "timeout"]["wall_time_s"]
    assert (timed >= timeout).all() and (timed < timeout + 10).all(), timed
    assert json.loads(proc.stdout)["runs"] == 12


TUNE_FILE = """
[tune]
strategy = "none"
trials = 2
duration = 0.1

[[parameter]]
key = "control.joint_kp"
low = 25
high = 400

[[vary]]
key = "initial.target.spin"
values = ["0 deg/s"]
"""
SMALL_CAMPAIGN = '[campaign]\nstrategies = ["none"]\nduration = 0.1\n'


def _invoke(args: list[str]):
    from typer.testing import CliRunner

    from spacecapture.cli import app

    return CliRunner().invoke(app, args)


@pytest.mark.parametrize(
    ("command", "entry"),
    [
        ("run", "metadata.json"),
        ("run", "energy_combined.json"),
        ("compare", "combined/metadata.json"),
        ("campaign", "rows"),
        ("campaign", ".lock"),
        ("campaign", "summary.json"),
        ("campaign", "campaign.parquet"),
        ("campaign", "report.html"),
        ("tune", "best.toml"),
        ("tune", "study.db"),
    ],
)
def test_a_link_planted_in_out_is_refused_and_nothing_is_written_through_it(command, entry, tmp_path):
    """A symbolic link among an output folder's entries (or a strategy folder's): one line naming it, exit
    2, before anything is computed; its target, outside --out, is never created or written."""
    outside = tmp_path / "outside"
    outside.mkdir()
    if entry == "rows":
        (outside / "rows").mkdir()
    out = tmp_path / "o"
    (out / entry).parent.mkdir(parents=True)
    (out / entry).symlink_to(outside / Path(entry).name)  # dangling, except the folder
    (tmp_path / "c.toml").write_text(SMALL_CAMPAIGN)
    (tmp_path / "t.toml").write_text(TUNE_FILE)
    args = {"run": ["run", "--duration", "0.05", "--quiet", "--no-animation"],
            "compare": ["compare", "--duration", "0.05", "--strategies", "combined,none", "--no-animation"],
            "campaign": ["campaign", str(tmp_path / "c.toml"), "--workers", "1"],
            "tune": ["tune", str(tmp_path / "t.toml"), "--workers", "1"]}[command]  # fmt: skip
    result = _invoke([*args, "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = _lines(result.stderr)
    assert len(lines) == 1 and f"{entry} is a symbolic link" in lines[0], result.output
    assert [p.name for p in outside.rglob("*")] == (["rows"] if entry == "rows" else [])
    assert (out / entry).is_symlink()  # not touched either


def test_files_are_written_under_a_fresh_name_then_renamed_never_through_a_link(tmp_path):
    """The one writer of outputs: a link at the final name is replaced (its target untouched); a write that
    fails leaves the old file whole and no temporary file; a linked lock file is refused."""
    from spacecapture.campaign.folder import FolderLock
    from spacecapture.errors import ScenarioError
    from spacecapture.writing import write_file, write_via

    target = tmp_path / "target"
    target.write_text("theirs")
    (tmp_path / "report.html").symlink_to(target)
    write_file(tmp_path / "report.html", "ours")
    assert target.read_text() == "theirs" and not (tmp_path / "report.html").is_symlink()
    assert (tmp_path / "report.html").read_text() == "ours"

    def refused(tmp: Path) -> None:
        tmp.write_text("half a rep")
        raise OSError(27, "File too large")

    with pytest.raises(OSError, match="too large"):
        write_via(tmp_path / "report.html", refused)
    assert (tmp_path / "report.html").read_text() == "ours"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html", "target"]
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / ".lock").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ScenarioError, match="symbolic link"), FolderLock(tmp_path / "c"):
        pass
    assert not (tmp_path / "elsewhere").exists()


def test_a_saved_result_and_a_video_replace_a_link_at_their_names_and_leave_its_target(tmp_path):
    """Result.save (channels.parquet, metadata.json) and the video through the same writer: a link planted
    at the final name is replaced, the file it points to untouched; the temporary name keeps the suffix
    (ffmpeg picks the container by it) and nothing of it is left."""
    import numpy as np

    from spacecapture import Result, load_scenario, simulate
    from spacecapture.plotting.animation import animate

    result = simulate(load_scenario(), "none", duration=0.05, progress=False)
    out = tmp_path / "r"
    out.mkdir()
    for name in ("channels.parquet", "metadata.json", "capture.gif"):
        (tmp_path / f"theirs-{name}").write_text("theirs")
        (out / name).symlink_to(tmp_path / f"theirs-{name}")
    result.save(out)
    animate(result, out / "capture.gif", fps=2)
    for name in ("channels.parquet", "metadata.json", "capture.gif"):
        assert (tmp_path / f"theirs-{name}").read_text() == "theirs" and not (out / name).is_symlink()
    assert np.array_equal(Result.load(out)["q"], result["q"])
    assert sorted(p.name for p in out.iterdir()) == ["capture.gif", "channels.parquet", "metadata.json"]


def test_a_study_whose_every_run_raises_fails_in_one_line_and_writes_no_best(faulty):
    """Every run raising once made every trial COMPLETE with score 0 and a best.toml: now each such trial is
    FAIL with its run's message, and a study with none scored exits 1 in one line, no best.toml."""
    (faulty / "t.toml").write_text(TUNE_FILE.replace('strategy = "none"', 'strategy = "faultzoo:Raises"'))
    result = _invoke(["tune", str(faulty / "t.toml"), "--out", str(faulty / "o"), "--workers", "1"])
    assert result.exit_code == 1, result.output
    lines = _lines(result.stderr)
    assert len(lines) == 1 and "no trial could be scored (2 failed)" in lines[0], result.output
    assert "RuntimeError: navigation lost" in lines[0]
    assert not (faulty / "o" / "best.toml").exists()
    import optuna

    study = optuna.load_study(study_name="spacecapture", storage=f"sqlite:///{faulty / 'o' / 'study.db'}")
    assert [t.state.name for t in study.trials] == ["FAIL", "FAIL"]


def test_a_study_whose_runs_hang_fails_each_trial_at_its_run_timeout(faulty):
    """tune waited forever on a hanging controller: a run past [tune] run_timeout is ended, its trial is
    FAIL with the timeout's message, and the study exits 1 in one line in bounded time."""
    # every run hangs (none completes): 1 s is time enough to prove it (each hung run costs it)
    text = TUNE_FILE.replace('strategy = "none"', 'strategy = "faultzoo:Hangs"\nrun_timeout = 1')
    (faulty / "t.toml").write_text(text)
    started = time.monotonic()
    result = _invoke(["tune", str(faulty / "t.toml"), "--out", str(faulty / "o"), "--workers", "1"])
    assert time.monotonic() - started < 120, "the study waited on its hanging runs"
    assert result.exit_code == 1, result.output
    lines = _lines(result.stderr)
    assert len(lines) == 1 and "no trial could be scored (2 failed)" in lines[0], result.output
    assert "timeout" in lines[0] and "run_timeout = 1 s" in lines[0]
    assert not (faulty / "o" / "best.toml").exists()


def test_a_tuned_key_that_is_also_varied_is_refused(tmp_path):
    from spacecapture.errors import ScenarioError
    from spacecapture.tune import load_tune

    (tmp_path / "t.toml").write_text(TUNE_FILE.replace("initial.target.spin", "control.joint_kp").replace(
        '["0 deg/s"]', "[100, 200]"))  # fmt: skip
    with pytest.raises(
        ScenarioError, match=r"control.joint_kp is both a \[\[parameter\]\] and a \[\[vary\]\]"
    ):
        load_tune(tmp_path / "t.toml")
    (tmp_path / "t.toml").write_text(TUNE_FILE + "[target]\nmass = 3\n")
    with pytest.raises(ScenarioError, match=r"unknown table 'target'; a tune file holds \[tune\]"):
        load_tune(tmp_path / "t.toml")


def test_resume_fails_the_interrupted_trials_and_scores_the_starting_values(tmp_path):
    """Ctrl-C left trials RUNNING (the first of them the hand-set values): on --resume they are FAIL,
    marked interrupted (not counted among the trials), and the hand-set values are queued again."""
    import optuna

    from spacecapture import tune as tuning

    (tmp_path / "t.toml").write_text(TUNE_FILE)
    spec = tuning.load_tune(tmp_path / "t.toml")
    url = f"sqlite:///{tmp_path / 'study.db'}"
    study = tuning._open_study(optuna, spec, url, resume=False)
    first, second = study.ask(), study.ask()  # both running when the process was interrupted
    for trial in (first, second):
        for key, (low, high, log) in spec.bounds.items():
            trial.suggest_float(key, low, high, log=log)
    start = tuning._start(spec)
    assert start is not None and first.params == start
    again = tuning._open_study(optuna, spec, url, resume=True)
    states = {t.number: (t.state.name, t.user_attrs.get("interrupted")) for t in again.trials}
    assert states == {0: ("FAIL", True), 1: ("FAIL", True), 2: ("WAITING", None)}, states
    assert again.trials[2].system_attrs["fixed_params"] == start
    third = again.ask()
    low, high, log = spec.bounds["control.joint_kp"]
    assert third.suggest_float("control.joint_kp", low, high, log=log) == start["control.joint_kp"]
    assert second.number == 1


@pytest.mark.parametrize(
    ("storage", "message"),
    [
        ("", "not a database URL"),
        ("nonsense", "not a database URL"),
        ("oracle+nope://u@h/db", "is not one of sqlite, postgresql, mysql"),
        ("redis://127.0.0.1/0", "is not one of sqlite, postgresql, mysql"),
        ("sqlite:///{tmp}/missing/s.db", "does not exist"),
        ("sqlite:///{tmp}", "is a folder"),
        ("sqlite:///{tmp}/not_a_db", "is not a SQLite database"),
        ("sqlite:////sys/s.db", "(cannot be written|cannot open the study's database)"),
        ("sqlite:///{tmp}/readonly.db", "cannot be written"),
    ],
)
def test_a_bad_storage_is_one_line_and_exit_2_and_creates_nothing(storage, message, tmp_path):
    (tmp_path / "t.toml").write_text(TUNE_FILE)
    (tmp_path / "not_a_db").write_text("my notes")
    import sqlite3

    sqlite3.connect(tmp_path / "readonly.db").execute("create table x (y)").connection.close()
    (tmp_path / "readonly.db").chmod(0o444)
    if os.geteuid() == 0 and "readonly" in storage:
        pytest.skip("root writes a read-only file")
    before = sorted(p.name for p in tmp_path.iterdir())
    result = _invoke(["tune", str(tmp_path / "t.toml"), "--out", str(tmp_path / "o"),
                      "--storage", storage.format(tmp=tmp_path)])  # fmt: skip
    assert result.exit_code == 2, result.output
    lines = _lines(result.stderr)
    assert len(lines) == 1 and "--storage" in lines[0] and re.search(message, lines[0]), result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("driver", ["postgresql://u@127.0.0.1/db", "mysql://u@127.0.0.1/db"])
def test_a_database_without_its_driver_is_one_line(driver, tmp_path):
    from sqlalchemy.engine import make_url

    try:
        make_url(driver).get_dialect().import_dbapi()
        pytest.skip("the driver is installed here")
    except ImportError:
        pass
    (tmp_path / "t.toml").write_text(TUNE_FILE)
    result = _invoke(["tune", str(tmp_path / "t.toml"), "--out", str(tmp_path / "o"), "--storage", driver])
    assert result.exit_code == 2 and "its driver is not installed" in result.stderr, result.output


def test_resume_of_no_study_and_the_working_folder_as_out_are_refused(tmp_path, monkeypatch):
    (tmp_path / "t.toml").write_text(TUNE_FILE)
    (tmp_path / "c.toml").write_text(SMALL_CAMPAIGN)
    result = _invoke(["tune", str(tmp_path / "t.toml"), "--out", str(tmp_path / "o"), "--resume"])
    assert result.exit_code == 2 and "holds no study" in result.stderr, result.output
    assert not (tmp_path / "o").exists()
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    here = str(tmp_path)
    for args in (["tune", "t.toml", "--out", "."], ["campaign", "c.toml", "--out", "."],
                 ["campaign", "c.toml", "--out", ""], ["campaign", "c.toml", "--out", here]):  # fmt: skip
        result = _invoke(args)
        assert result.exit_code == 2 and "not the working folder" in result.stderr, (args, result.output)
        assert len(_lines(result.stderr)) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_scenario_table_in_a_campaign_file_names_what_a_campaign_file_holds(tmp_path):
    from spacecapture.campaign import load_campaign
    from spacecapture.errors import ScenarioError

    (tmp_path / "c.toml").write_text(SMALL_CAMPAIGN + "[target]\nmass = 3\n")
    with pytest.raises(ScenarioError, match=r"unknown table 'target'; a campaign file holds \[campaign\] and "
                                            r"\[\[vary\]\]") as caught:  # fmt: skip
        load_campaign(tmp_path / "c.toml")
    assert "chaser" not in str(caught.value)


REPLICATES = """
[campaign]
strategies = ["none", "quiet"]
samples = 3
duration = 0.1

[campaign.variants.quiet]   # sets what the others vary: its runs repeat each other
strategy = "none"
scenario = {{ initial = {{ target = {{ speed = 0.1 }} }} }}

[[vary]]
key = "initial.target.speed"
values = [0.1, 0.2]
{noise}
"""


def test_deterministic_replicates_count_once_in_the_rates(tmp_path):
    """Samples with nothing drawn at random, and a variant that sets the varied key, are the same run
    again (runs are deterministic): each distinct run is one sample in the rates and the paired counts;
    with noise drawn (a seed per scenario) the samples are distinct."""
    import pandas as pd

    from spacecapture.campaign import load_campaign, run_specs, summarize
    from spacecapture.campaign.spec import run_identities

    (tmp_path / "c.toml").write_text(REPLICATES.format(noise=""))
    campaign = load_campaign(tmp_path / "c.toml")
    specs = run_specs(campaign)
    identity = run_identities(campaign, specs)
    distinct = {s: len({identity[x.index] for x in specs if x.strategy == s}) for s in ("none", "quiet")}
    assert len(specs) == 12 and distinct == {"none": 2, "quiet": 1}
    rows = [{"index": s.index, "scenario": s.scenario, "strategy": s.strategy, "status": "completed",
             "all_passed": s.values["initial.target.speed"] < 0.15 or s.strategy == "quiet",
             "value:initial.target.speed": s.values["initial.target.speed"]} for s in specs]  # fmt: skip
    summary = summarize(pd.DataFrame(rows), campaign, tmp_path / "o")
    assert summary["runs"] == 12 and summary["replicates"] == 9
    assert summary["success"]["none"]["overall"] | {"ci95": None} == {"rate": 0.5, "ci95": None, "passed": 1,
                                                                      "runs": 2}  # fmt: skip
    assert summary["success"]["quiet"]["overall"]["runs"] == 1
    assert [(p["scenarios"], p["both"], p["only_b"]) for p in summary["paired"]] == [(2, 1, 1)]
    (tmp_path / "n.toml").write_text(REPLICATES.format(noise='[[vary]]\nkey = "sensing.noise.joint_angles"\n'
                                                             'values = ["0.1 deg"]\n'))  # fmt: skip
    noisy = load_campaign(tmp_path / "n.toml")
    identity = run_identities(noisy)
    assert len({identity[s.index] for s in run_specs(noisy) if s.strategy == "none"}) == 6


def test_a_campaign_whose_runs_did_not_complete_exits_1_and_draws_no_warning(tmp_path):
    """All runs (or any) not completed: the summary is written, then exit 1 in one line by status;
    margins of no completed run are drawn without matplotlib's warning of an empty legend."""
    import warnings

    import pandas as pd
    import typer

    from spacecapture.campaign import load_campaign, summarize
    from spacecapture.cli import _exit_if_not_completed

    (tmp_path / "c.toml").write_text(SMALL_CAMPAIGN.replace('["none"]', '["none", "combined"]'))
    campaign = load_campaign(tmp_path / "c.toml")
    table = pd.DataFrame([{"index": i, "scenario": 0, "strategy": s, "status": "error", "all_passed": False,
                           "message": "no"} for i, s in enumerate(["none", "combined"])])  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summarize(table, campaign, tmp_path / "o")
    with pytest.raises(typer.Exit) as caught:
        _exit_if_not_completed(table, tmp_path / "o")
    assert caught.value.exit_code == 1
    _exit_if_not_completed(table.assign(status="completed"), tmp_path / "o")  # all completed: no exit


def test_a_connection_pool_closed_under_a_call_is_the_cluster_going_away():
    """A killed scheduler once ended a campaign in ``RuntimeError: ConnectionPool is closed`` (only
    OSError was caught): it is the cluster going away, the rows kept; another RuntimeError is raised."""
    from spacecapture.campaign import execute

    class Client:
        def __init__(self, error: BaseException) -> None:
            self.error = error

        def get_events(self, topic: str) -> list:
            raise self.error

        def processing(self) -> dict:
            raise self.error

        def close(self) -> None:
            raise self.error

    runs = execute._Runs(Client(RuntimeError("ConnectionPool is closed")), lambda spec, key: None)
    assert runs.overdue(15) == [] and runs.lost
    execute._close(Client(RuntimeError("ConnectionPool is closed")), None)
    with pytest.raises(RuntimeError, match="something else"):
        execute._Runs(Client(RuntimeError("something else")), lambda spec, key: None).overdue(15)


def test_an_unusable_home_shares_one_private_temporary_folder(tmp_path, monkeypatch):
    """A HOME that cannot be written once left a /tmp/spacecapture-cache-* folder per process: one folder
    of the user's is used by every process (private); where another user holds it, one of the process's
    own, removed at its end."""
    import tempfile

    from spacecapture.native import private_temporary

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    first, second = private_temporary("spacecapture-cache"), private_temporary("spacecapture-cache")
    assert first == second == tmp_path / f"spacecapture-cache-{os.getuid()}"
    assert first.stat().st_mode & 0o777 == 0o700
    first.chmod(0o755)  # others may enter it: not private, not used
    own = private_temporary("spacecapture-cache")
    assert own != first and own.parent == tmp_path and own.stat().st_mode & 0o777 == 0o700


def test_sighup_of_a_campaign_is_sigterm(tmp_path):
    """The terminal closing (SIGHUP) once ended a campaign with 129 and no word of its rows: as SIGTERM,
    one line of the rows kept and 130."""
    import signal

    (tmp_path / "c.toml").write_text(SMALL_CAMPAIGN.replace("0.1", "40") + '[[vary]]\nkey = '
                                     '"initial.target.speed"\nvalues = [0.1, 0.15, 0.2]\n')  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "spacecapture", "campaign", "c.toml", "--out", "o",
                             "--workers", "1"], cwd=tmp_path, stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    rows = tmp_path / "o" / "rows"
    while time.monotonic() < deadline and not (rows.is_dir() and any(rows.glob("run-*.parquet"))):
        time.sleep(0.1)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=60)
    kept = len(list(rows.glob("run-*.parquet")))
    assert proc.returncode == 130 and _lines(err) == [
        f"interrupted: {kept} of 3 rows kept; continue with --resume"], err  # fmt: skip
    assert kept < 3


REFUSED_RERUNS = [("run", "--duration=100000"), ("compare", "--duration=100000"),
                  ("run", "SPACECAPTURE_IMPLEMENTATION=bogus")]  # fmt: skip


@pytest.mark.parametrize(("command", "refusal"), REFUSED_RERUNS)
def test_a_refused_planar_rerun_keeps_the_earlier_run_in_its_folder(command, refusal, tmp_path):
    """What a planar run refuses before its first step (the log's size, the implementation) is refused
    before ``--out`` is cleared (simulate.check_run): the earlier run's files stay. They were deleted,
    then the one line said (found by a reviewer on the spatial path, then here)."""
    from typer.testing import CliRunner

    from spacecapture.cli import app

    out = tmp_path / "o"
    quick = (
        ["--strategy", "none", "--no-figures"]
        if command == "run"
        else ["--strategies", "none", "--no-animation"]
    )
    args = [command, *quick, "--out", str(out)]
    first = CliRunner().invoke(app, [*args, "--duration", "0.05"])
    assert first.exit_code == 0, first.output
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    extra, env = (
        ([refusal], {})
        if refusal.startswith("--")
        else (["--duration", "0.05"], {"SPACECAPTURE_IMPLEMENTATION": "bogus"})
    )
    refused = CliRunner().invoke(app, [*args, *extra], env=env)
    assert refused.exit_code == 2, refused.output
    assert len(refused.output.strip().splitlines()) == 1, refused.output
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before and len(before) >= 2


def test_compare_takes_the_allow_large_its_refusal_names(tmp_path, monkeypatch):
    """compare's refusal of a log beyond the size limit names --allow-large; compare has it, and with it
    the run is started with allow_large (the simulation replaced here by one that records its call)."""
    from typer.testing import CliRunner

    from spacecapture.cli import app

    out = tmp_path / "earlier"
    out.mkdir()
    (out / "kept.txt").write_text("an earlier comparison")
    refused = CliRunner().invoke(app, ["compare", "--duration", "100000", "--out", str(out)])
    assert refused.exit_code == 2 and "--allow-large" in refused.output and (out / "kept.txt").exists()
    calls = []

    def recorded(*args, **kwargs):
        calls.append(kwargs)
        raise KeyboardInterrupt  # stop before a 100000 s run

    monkeypatch.setattr(sys.modules["spacecapture.simulate"], "simulate", recorded)
    CliRunner().invoke(app, ["compare", "--duration", "100000", "--allow-large", "--out", str(out)])
    assert calls and calls[0]["allow_large"] is True


@pytest.mark.parametrize("command", [["run", "--scenario"], ["compare", "--scenario"], ["scenario", "show"],
                                     ["mjcf", "--scenario"]])  # fmt: skip
def test_a_campaign_file_given_for_a_scenario_is_one_line_that_says_so(command, tmp_path):
    """A campaign file where a scenario file is wanted: one line naming it a campaign file and the command
    that runs it (it was one line per top-level key the scenario does not have, 'campaign' and 'vary')."""
    path = tmp_path / "grid.toml"
    path.write_text('[campaign]\nscenario = "x.toml"\nstrategies = ["none"]\n\n'
                    '[[vary]]\nkey = "contact.friction"\nvalues = [0.2]\n')  # fmt: skip
    result = _invoke([*command, str(path)])
    assert result.exit_code == 2, result.output
    (line,) = result.output.strip().splitlines()
    assert "a campaign file" in line and f"spacecapture campaign {path}" in line and "Traceback" not in line
