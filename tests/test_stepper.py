"""The loop in C (plant/stepper.c) gives the Python loop's log, status and message bit for bit: for a law in
C, a Python controller, a constant command, held samples, saturated actuators and every way a run ends.
And the log's channels: the same whatever the blocks they are derived in, in a file with a log in one."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from spacecapture import Channel, Command, ControllerBase, load_scenario, simulate
from spacecapture.control import make_controller
from spacecapture.plant.stepper import Code, c_loop_available
from spacecapture.result import Status
from spacecapture.scenario import scenario_from_dict

from .helpers import Lost, replay_commands_address

needs_c = pytest.mark.skipif(not c_loop_available(), reason="no C compiler: the Python loop runs alone")

sys.path.insert(0, str(Path(__file__).parents[1] / "examples"))
from custom_controller import JointDamper  # noqa: E402

SLOW_SAMPLES = {"simulation": {"control_period": "5 ms", "log_period": "3 ms", "duration": 6.0}}
LIMITS = {"base_force": "20 N", "base_torque": "5 N*m", "joint_torque": [40, 30, 20]}
LIMITED = {"chaser": {"actuators": LIMITS}}


def _both(scenario, make, duration):
    """The run in the loop in C and in the Python loop, each law as ``make`` gives it (a built-in strategy
    by name: the compiled law in both loops)."""
    runs = []
    for loop in ("c", "python"):
        controller = make()
        if isinstance(controller, str):  # the same law in both loops: the compiled one
            controller = make_controller(controller)
            controller.compiled = True
        runs.append(simulate(scenario, controller, duration=duration, progress=False, implementation=loop))
    return runs


def _recording_ends(monkeypatch) -> list:
    """The end codes of the runs from now on, in order (what each backend returned)."""
    loop_module = sys.modules["spacecapture.simulate"]
    codes, ending = [], loop_module.ending

    def recorded(run, end):
        codes.append(end.code)
        return ending(run, end)

    monkeypatch.setattr(loop_module, "ending", recorded)
    return codes


def _reference(strategy):
    def make():
        controller = make_controller(strategy)
        controller.compiled = False
        return controller

    return make


class NaNLater:
    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        return Command(np.zeros(3), np.full(3, np.nan if t >= 0.2505 else 0.0))


class Kicks:
    """A base force that drives the chaser into the target: penetration or energy beyond their bounds."""

    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        return Command(np.array([5e5, 0.0, 0.0]), np.zeros(3))


class Blows:
    """A base force no step survives: MuJoCo's bad-acceleration warning."""

    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        return Command(np.array([1e308 if t > 0.1 else 0.0, 0.0, 0.0]), np.zeros(3))


class Overflows:
    """A finite command whose sum is not (each value is checked, as stepper.c checks them: not a bad
    command, the engine's warning)."""

    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        return Command(np.array([1e308, 1e308, 0.0]) if t > 0.1 else np.zeros(3), np.zeros(3))


class LosesItsChannel:
    """A declared channel that turns non-finite: a bad row, found by the check of every tenth row."""

    channels = {"health": Channel(("h",), ("1",))}

    def reset(self, scenario, first):
        self.health = np.zeros(1)

    def __call__(self, t, m):
        self.health = np.array([np.nan if t > 0.2035 else t])
        return Command.zero(3)


class FailsToFinish(ControllerBase):
    """Completes its samples, then raises in ``finish``: the run's end is the controller's fault."""

    def reset(self, scenario, first):
        pass

    def __call__(self, t, m):
        return Command.zero(3)

    def finish(self):
        raise RuntimeError("no log to close")


CASES = {
    "combined, law in C": ({}, lambda: "combined", 12.0),
    "independent (diverges), law in C": ({}, lambda: "independent", 12.0),
    "combined, Python reference": ({}, _reference("combined"), 3.0),
    "none, a constant command": ({}, lambda: "none", 12.0),
    "a Python controller with a channel": ({}, JointDamper, 4.0),
    "held samples, law in C": (SLOW_SAMPLES, lambda: "combined", None),
    "held samples, Python": (SLOW_SAMPLES, JointDamper, None),
    "saturated actuators, law in C": (LIMITED, lambda: "combined", 12.0),
    "saturated actuators, Python": (LIMITED, _reference("fixed_base"), 3.0),
    "a non-finite command": ({}, NaNLater, 1.0),
    "a raising controller": ({}, Lost, 1.0),
    "a kick beyond the bounds": ({}, Kicks, 3.0),
    "a kick beyond the penetration bound": (
        {"simulation": {"max_penetration": "0.5 mm", "max_energy_growth": 1e12}},
        Kicks,
        3.0,
    ),
    "a bad acceleration": ({}, Blows, 1.0),
    "a finite command that overflows its sum": ({}, Overflows, 1.0),
    "a non-finite channel": ({}, LosesItsChannel, 1.0),
    "a finish that raises": ({}, FailsToFinish, 0.5),
}


@needs_c
@pytest.mark.parametrize("case", list(CASES))
def test_the_loop_in_c_logs_what_the_python_loop_logs(case, monkeypatch):
    overrides, make, duration = CASES[case]
    scenario = scenario_from_dict(overrides) if overrides else load_scenario()
    codes = _recording_ends(monkeypatch)
    fast, reference = _both(scenario, make, duration)
    assert codes[0] == codes[1], codes  # both loops ended the same way
    assert (fast.status, fast.message) == (reference.status, reference.message)
    assert fast.channels.keys() == reference.channels.keys()
    for name, values in reference.channels.items():
        assert np.array_equal(fast[name], values, equal_nan=True), name


@needs_c
def test_the_cases_reach_every_way_a_run_ends(monkeypatch):
    """The comparison above is only as good as its cases: they complete, diverge for each reason and err,
    each end code but MuJoCo's own error (test_faults' mid-run error, in both loops)."""
    messages = {}
    codes = _recording_ends(monkeypatch)
    for case, (overrides, make, duration) in CASES.items():
        scenario = scenario_from_dict(overrides) if overrides else load_scenario()
        result = simulate(scenario, make(), duration=duration, progress=False, implementation="c")
        messages[case] = (result.status, result.message)
    assert set(codes) == set(Code) - {Code.RUNNING, Code.ENGINE_ERROR}
    assert messages["a finish that raises"] == (Status.ERROR, "strategy 'FailsToFinish' raised in finish: "
                                                "RuntimeError: no log to close")  # fmt: skip
    assert messages["combined, law in C"][0] is Status.COMPLETED
    assert messages["independent (diverges), law in C"][0] is Status.DIVERGED
    assert "non-finite joint_torques at t = 0.2510 s" in messages["a non-finite command"][1]
    assert messages["a raising controller"][0] is Status.ERROR
    assert "mechanical energy" in messages["a kick beyond the bounds"][1]
    assert "penetration" in messages["a kick beyond the penetration bound"][1]
    assert "non-finite acceleration" in messages["a bad acceleration"][1]
    assert "commanded a non-finite" not in messages["a finite command that overflows its sum"][1]
    assert "non-finite health at t = 0.2040 s" in messages["a non-finite channel"][1]
    assert any(status is Status.COMPLETED for status, _ in messages.values())


def test_the_derived_channels_do_not_depend_on_their_chunks(monkeypatch):
    loop_module = sys.modules["spacecapture.runlog"]
    whole = simulate(load_scenario(), "combined", duration=1.0, progress=False)
    monkeypatch.setattr(loop_module, "_DERIVE_ROWS", 7)  # 1001 rows: 143 blocks, the last of one row
    chunked = simulate(load_scenario(), "combined", duration=1.0, progress=False)
    for name, values in whole.channels.items():
        assert np.array_equal(chunked[name], values, equal_nan=True), name


def test_a_large_log_and_its_channels_live_in_a_file(monkeypatch):
    loop_module = sys.modules["spacecapture.runlog"]
    monkeypatch.setattr(loop_module, "_MEMORY_LOG_BYTES", 1 << 16)
    result = simulate(load_scenario(), "combined", duration=1.0, progress=False)
    for name in ("q", "contact_force", "ee_pose", "ee_ref"):
        base = result[name]
        while not isinstance(base, np.memmap) and base.base is not None:
            base = base.base
        assert isinstance(base, np.memmap), name
    in_memory = simulate(load_scenario(), "combined", duration=1.0, progress=False)
    assert np.array_equal(result["contact_force"], in_memory["contact_force"])


@needs_c
def test_a_law_in_c_of_the_wrong_size_is_a_command_error():
    from spacecapture.control.compiled import LawInC
    from spacecapture.errors import CommandError

    class Short:
        def reset(self, scenario, first):
            self.mem = np.zeros(1)

        def __call__(self, t, m):
            return Command.zero(3)

        def law_in_c(self):
            table = np.zeros(6)
            return LawInC(replay_commands_address(), np.array([6.0]), table, self.mem, np.zeros(5))

    with pytest.raises(CommandError, match="out has 5 values; expected 6"):
        simulate(load_scenario(), Short(), duration=0.1, progress=False)


def test_every_end_code_maps_to_one_status():
    """One table from a loop's end code to the run's status (either loop), over the codes stepper.c has."""
    from spacecapture.result import Status
    from spacecapture.simulate import ENDINGS

    assert set(ENDINGS) == set(Code) - {Code.RUNNING}  # RUNNING is no end
    assert all(isinstance(status, Status) and callable(words) for status, words in ENDINGS.values())
    expected = {Code.COMPLETED: Status.COMPLETED, Code.ENGINE_ERROR: Status.ERROR,
                Code.CONTROLLER_ERROR: Status.ERROR}  # fmt: skip
    assert {code: status for code, (status, _) in ENDINGS.items()} == {
        code: expected.get(code, Status.DIVERGED) for code in ENDINGS
    }
    if c_loop_available():  # the C library's codes, in its order, are this enumeration
        from spacecapture.plant.stepper import _compiled

        library = _compiled()[0]  # type: ignore[index]
        assert library.loop_codes().decode().strip(",").split(",") == list(Code.__members__)
