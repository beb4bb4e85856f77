"""The user-facing API: scenarios that never change each other, the controller interface, strategies named
anywhere as ``module:Class``, and the examples."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import spacecapture
from spacecapture import Command, CommandError, Measurement, Scenario, load_scenario, simulate
from spacecapture.cli import app
from spacecapture.layout import ChainLayout
from spacecapture.plant.stepper import c_loop_available
from spacecapture.scenario import Chaser, Link

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
USER_STRATEGY = "custom_controller:JointDamper"


@pytest.fixture
def examples_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """The examples folder importable here and in any worker process started from now on."""
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.setenv("PYTHONPATH", str(EXAMPLES))


def test_scenarios_of_other_chains_leave_the_defaults_alone():
    link = Link(mass=17.1, length=1.0, inertia=1.52)
    two = Scenario(chaser=Chaser(links=(link, link)))
    four = Scenario(chaser=Chaser(links=(link,) * 4))
    default = Scenario()
    loaded = load_scenario()
    assert len(two.initial.arm_angles) == 2 and len(two.control.joint_angle_limits) == 2
    assert len(four.initial.arm_angles) == 4 and len(four.validation.joint_torques) == 4
    for paper in (default, loaded):
        assert np.allclose(np.degrees(paper.initial.arm_angles), [30, -60, 30])
        assert len(paper.control.joint_angle_limits) == 3
        assert paper.validation.joint_torques == (-0.3, 2.3, 1.2)
    # the frozen default sections are shared and were never written to
    assert Scenario.model_fields["initial"].default.arm_angles is None
    assert default.digest() == loaded.digest()


def test_top_level_exports_what_a_user_needs():
    for name in ("load_scenario", "simulate", "evaluate", "Result", "Controller", "Command", "Measurement",
                 "register_strategy"):  # fmt: skip
        assert hasattr(spacecapture, name), name
    assert callable(spacecapture.evaluate)


def test_measurement_reads_the_state_through_the_layout():
    layout = ChainLayout(3)
    nq = layout.n + 3
    state = np.arange(1 + 2 * nq, dtype=float)
    m = Measurement(state, layout)
    qpos, qvel = state[1 : 1 + nq], state[1 + nq :]
    assert m.t == 0.0
    assert np.array_equal(m.q, qpos[:8]) and np.array_equal(m.qd, qvel[:8])
    assert np.array_equal(m.joint_angles, qpos[3:6]) and np.array_equal(m.spring_offsets, qpos[6:8])
    assert np.array_equal(m.target_pose, qpos[8:11] - qpos[0:3])
    assert np.array_equal(m.target_twist, qvel[8:11] - qvel[0:3])
    assert layout.coordinate_names == ("x0", "y0", "th0", "th1", "th2", "th3", "dxs", "ths")


class _Returns:
    """Returns whatever it was built with."""

    def __init__(self, command: object) -> None:
        self.command = command

    def reset(self, scenario, first) -> None:
        pass

    def __call__(self, t, m):
        return self.command


@pytest.mark.parametrize(
    ("command", "match"),
    [
        (Command(1.0, 0.5), r"'_Returns': Command.base_wrench has shape \(\); expected \(3,\)"),
        (Command(np.zeros(3), np.zeros(2)), r"Command.joint_torques has shape \(2,\); expected \(3,\)"),
        ((np.zeros(3), np.zeros(3)), r"returned tuple; expected a spacecapture.Command"),
        (Command(np.zeros(3), np.array(["a", "b", "c"])), "expected real numbers"),
    ],
)
def test_a_wrong_command_gives_a_clear_error(command, match):
    with pytest.raises(CommandError, match=match):
        simulate(load_scenario(), _Returns(command), duration=0.01, progress=False)


def test_reset_sees_the_first_measurement_and_declared_channels_are_logged():
    seen = {}

    class Probe:
        channels = {"clock": spacecapture.Channel(("t",), ("s",))}

        def reset(self, scenario, first):
            seen["q"] = first.q.copy()
            self.clock = np.array([np.nan])

        def __call__(self, t, m):
            self.clock = np.array([t])
            return Command.zero(3)

    result = simulate(load_scenario(), Probe(), duration=0.02, progress=False)
    assert np.array_equal(seen["q"], result["q"][0])
    assert np.allclose(result["clock"][:-1, 0], result.t[:-1])
    assert result.units["clock"] == ["s"] and result.labels["clock"] == ["t"]


def test_a_user_strategy_by_module_and_class_in_simulate_run_and_compare(examples_on_path, tmp_path):
    result = simulate(load_scenario(), USER_STRATEGY, duration=1.0, progress=False)
    assert result.metadata["strategy"] == USER_STRATEGY
    assert result["joint_deflection"].shape == (len(result.t), 3)
    runner = CliRunner()
    out = runner.invoke(app, ["run", "--strategy", USER_STRATEGY, "--duration", "1", "--json",
                              "--no-animation", "--out", str(tmp_path / "run")])  # fmt: skip
    assert out.exit_code == 0, out.output
    assert json.loads(out.stdout)["strategy"] == USER_STRATEGY
    assert (tmp_path / "run" / "report.html").exists()
    out = runner.invoke(app, ["compare", "--strategies", f"combined,none,{USER_STRATEGY}", "--duration",
                              "1", "--json", "--no-animation", "--out", str(tmp_path / "cmp")])  # fmt: skip
    assert out.exit_code == 0, out.output
    assert list(json.loads(out.stdout)) == ["combined", "none", USER_STRATEGY]
    assert (tmp_path / "cmp" / "report.html").exists()


def test_a_user_strategy_in_a_two_worker_campaign(examples_on_path, tmp_path):
    from spacecapture.campaign import load_campaign, run_campaign

    file = tmp_path / "user.toml"
    file.write_text(
        f'[campaign]\nstrategies = ["none", "{USER_STRATEGY}"]\nduration = 0.5\n'
        '[[vary]]\nkey = "initial.target.speed"\nvalues = [0.1, 0.2]\n'
    )
    table = run_campaign(load_campaign(file), tmp_path / "out", workers=2, progress=False)
    assert len(table) == 4 and set(table["status"]) == {"completed"}, table[["strategy", "message"]]
    assert set(table["strategy"]) == {"none", USER_STRATEGY}


def test_unknown_strategies_are_named_in_one_line():
    runner = CliRunner()
    out = runner.invoke(app, ["run", "--strategy", "no_such_module:Thing", "--duration", "0.1"])
    assert out.exit_code == 2 and "cannot import module 'no_such_module'" in out.output
    out = runner.invoke(app, ["compare", "--strategies", "combined,nope", "--duration", "0.1"])
    assert out.exit_code == 2 and "'nope': unknown; registered strategies" in out.output


def test_strategies_lists_each_with_a_description():
    out = CliRunner().invoke(app, ["strategies", "--json"])
    assert out.exit_code == 0
    entries = json.loads(out.stdout)
    names = [e["name"] for e in entries]
    assert {"combined", "independent", "none"} <= set(names)
    assert all(e["description"] for e in entries)


def test_the_custom_controller_example_runs(tmp_path, monkeypatch, examples_on_path):
    monkeypatch.setattr(sys, "argv", ["custom_controller.py", "--duration", "1", "--out", str(tmp_path)])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(EXAMPLES / "custom_controller.py"), run_name="__main__")
    assert done.value.code == 0
    assert (tmp_path / "evaluation.json").exists() and (tmp_path / "report.html").exists()


def test_the_robustness_campaign_example_runs(tmp_path):
    """The distribution example, every draw and strategy, with its runs shortened to 0.3 s."""
    from spacecapture.campaign import load_campaign, run_campaign, run_specs

    campaign = load_campaign(EXAMPLES / "robustness.toml")
    specs = run_specs(campaign)
    assert len(specs) == 2 * 12 * 2
    masses = [s.values["target.mass"] for s in specs]
    assert min(masses) >= 60 and len(set(masses)) == 12
    short = campaign.model_copy(update={"campaign": campaign.campaign.model_copy(update={"duration": 0.3})})
    table = run_campaign(short, tmp_path, workers=2, progress=False)
    assert len(table) == len(specs) and set(table["status"]) == {"completed"}


def _attributes(controller) -> dict:
    """A controller's attributes, copied (compared by value below)."""
    import copy

    return copy.deepcopy(vars(controller))


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=True)
    return a == b


class _Remembers:
    """Keeps what it is given, from an attribute set when it was made."""

    def __init__(self) -> None:
        self.seen: list[float] = []
        self.gain = 2.0

    def reset(self, scenario, first) -> None:
        self.gain = 3.0

    def __call__(self, t, m):
        self.seen.append(t)
        return Command.zero(3)


@pytest.mark.parametrize("implementation", ["auto", "python"])
def test_simulate_leaves_the_callers_controller_as_it_was(implementation):
    from spacecapture.control import make_controller

    built_in = make_controller("combined")  # compiled None: "python" sets it False on the run's copy
    user = _Remembers()
    for controller in (built_in, user):
        before = _attributes(controller)
        result = simulate(load_scenario(), controller, duration=0.05, progress=False,
                          implementation=implementation)  # fmt: skip
        assert result.success and _same(_attributes(controller), before), type(controller).__name__
        assert result.controller is not controller and type(result.controller) is type(controller)
    assert built_in.compiled is None and not hasattr(built_in, "dyn")
    assert user.seen == [] and user.gain == 2.0
    ran = result.controller  # the user's run: its copy, reset and called at every sample
    assert ran.gain == 3.0 and len(ran.seen) == 50 and ran.seen[0] == 0.0


def test_a_controller_that_cannot_be_copied_is_its_fault_in_one_line():
    import threading

    from spacecapture.errors import ControllerError

    controller = _Remembers()
    controller.lock = threading.Lock()  # type: ignore[attr-defined]
    with pytest.raises(ControllerError, match=r"'_Remembers' raised when simulate copied it .*TypeError"):
        simulate(load_scenario(), controller, duration=0.01, progress=False)


class _Minimal:
    def reset(self, scenario, first) -> None:
        pass

    def __call__(self, t, m):
        return Command.zero(3)


class _Derived(spacecapture.ControllerBase):
    def reset(self, scenario, first) -> None:
        pass

    def __call__(self, t, m):
        return Command.zero(3)


def test_the_optional_parts_default_to_nothing():
    from spacecapture.interface import CompiledController, completed

    scenario = load_scenario()
    first = Measurement(np.zeros(1 + 2 * 11), 3)
    for controller in (_Minimal(), _Derived()):
        driven = completed(controller)
        assert isinstance(driven, CompiledController)
        driven.reset(scenario, first)
        assert driven.law_in_c() is None and driven.finish() is None and driven.result_metadata() == {}
        assert dict(driven.channels) == {} and driven.compiled is None
    derived = _Derived()
    assert completed(derived) is derived  # used as it is: the parts are its own
    plain = simulate(scenario, _Minimal(), duration=0.02, progress=False)
    keys = set(simulate(scenario, "none", duration=0.02, progress=False).metadata)
    assert plain.success and set(plain.metadata) == keys  # nothing recorded beyond the run's own


def test_a_controllers_own_optional_parts_are_its_own():
    class Records(_Minimal):
        channels = {"gain": spacecapture.Channel(("k",), ("1",))}

        def reset(self, scenario, first) -> None:
            self.gain, self.finished = np.array([4.0]), False

        def finish(self) -> None:
            self.finished = True

        def result_metadata(self) -> dict:
            return {"mine": {"finished": self.finished}}

    for implementation in ("c", "python") if c_loop_available() else ("python",):
        result = simulate(load_scenario(), Records(), duration=0.02, progress=False,
                          implementation=implementation)  # fmt: skip
        assert result.metadata["mine"] == {"finished": True} and result.controller.finished
        assert np.array_equal(result["gain"][:, 0], np.full(len(result.t), 4.0))


def test_a_controller_that_raises_after_its_run_is_an_error_with_its_rows():
    class Fails(_Minimal):
        def result_metadata(self) -> dict:
            raise KeyError("lost")

    result = simulate(load_scenario(), Fails(), duration=0.02, progress=False)
    assert result.status is spacecapture.Status.ERROR and len(result.t) == 21  # every row kept
    assert result.message == "strategy 'Fails' raised in result_metadata: KeyError: 'lost'"
    assert "KeyError" in result.metadata["traceback"]
