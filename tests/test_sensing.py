"""What the controller is given ([sensing], [control.model_error]): the noise has the statistics asked
for, a seed gives the same run bit for bit, the delay shifts the measurement by exactly its steps, the
model error changes the controller's model and not the plant, and both loops agree bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spacecapture import Command, load_scenario, simulate
from spacecapture.control import make_controller
from spacecapture.plant.stepper import c_loop_available
from spacecapture.scenario import scenario_from_dict
from spacecapture.scenario.schema import NOISE_DIMENSIONS

NOISE = {
    "joint_angles": "0.01 deg", "joint_rates": "0.02 deg/s", "spring_offsets": ["0.1 mm", "0.05 deg"],
    "spring_rates": ["1 mm/s", "0.5 deg/s"], "base_pose": ["1 cm", "2 cm", "0.1 deg"],
    "base_twist": ["1 mm/s", "1 mm/s", "0.01 deg/s"], "target_pose": ["1 cm", "1 cm", "1 deg"],
    "target_twist": ["1 cm/s", "2 cm/s", "0.1 deg/s"],
}  # fmt: skip
LOOPS = ["c", "python"] if c_loop_available() else ["python"]


def _noisy(seed: int = 3, delay: str = "0 ms", duration: float = 4.0):
    return scenario_from_dict({"sensing": {"seed": seed, "delay": delay, "noise": NOISE},
                               "simulation": {"duration": duration}})  # fmt: skip


def _given_and_true(result):
    """Each Measurement field as the controller was given it and as it was, over the whole run."""
    n_links = len(result.labels["tau"])
    joints, springs = slice(3, 3 + n_links), slice(3 + n_links, 5 + n_links)
    out = {}
    poses = ("measured_q", "q", ("base_pose", "joint_angles", "spring_offsets"))
    rates = ("measured_qd", "qd", ("base_twist", "joint_rates", "spring_rates"))
    for given, truth, parts in (poses, rates):
        for part, cols in zip(parts, (slice(0, 3), joints, springs), strict=True):
            out[part] = (result[given][:, cols], result[truth][:, cols])
    out["target_pose"] = (result["measured_target_pose"], result["target_pose"] - result["q"][:, :3])
    out["target_twist"] = (result["measured_target_twist"], result["target_twist"] - result["qd"][:, :3])
    return out


def test_the_noise_has_the_asked_mean_and_deviation_per_field():
    scenario = _noisy(duration=20.0)
    result = simulate(scenario, "fixed_base", progress=False)
    fields = _given_and_true(result)
    assert set(fields) == set(NOISE_DIMENSIONS)
    for name, (given, truth) in fields.items():
        error = given - truth
        sigma = np.broadcast_to(getattr(scenario.sensing.noise, name), (error.shape[1],))
        n = len(error)
        # 20 000 samples: the mean within 5 standard errors, the deviation within 5 % of the one asked for
        assert np.all(np.abs(error.mean(axis=0)) < 5 * sigma / np.sqrt(n)), name
        assert np.allclose(error.std(axis=0), sigma, rtol=0.05), name


@pytest.mark.parametrize("loop", LOOPS)
def test_the_same_seed_gives_the_same_run_and_another_seed_another(loop):
    a = simulate(_noisy(seed=1), "combined", progress=False, implementation=loop)
    b = simulate(_noisy(seed=1), "combined", progress=False, implementation=loop)
    c = simulate(_noisy(seed=2), "combined", progress=False, implementation=loop)
    for name in a.channels:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    assert not np.array_equal(a["tau"], c["tau"])


@pytest.mark.parametrize("loop", LOOPS)
def test_the_delay_shifts_the_measurement_by_exactly_its_steps(loop):
    scenario = scenario_from_dict({"sensing": {"delay": "7 ms"}, "simulation": {"duration": 2.0}})
    result = simulate(scenario, "combined", progress=False, implementation=loop)
    # log and control every step: 7 rows are 7 steps (the final row holds the last sample's measurement)
    given, truth = result["measured_q"][:-1], result["q"][:-1]
    assert np.array_equal(given[7:], truth[:-7])
    assert np.array_equal(given[:7], np.repeat(truth[:1], 7, axis=0))  # before that: the initial state
    relative = (result["target_twist"] - result["qd"][:, :3])[:-1]
    assert np.array_equal(result["measured_target_twist"][:-1][7:], relative[:-7])


class Remembers:
    """Keeps what it is given and the scenario it is reset with."""

    def reset(self, scenario, first):
        self.scenario, self.seen = scenario, []

    def __call__(self, t, m):
        self.seen.append(m.q.copy())
        return Command.zero(3)


@pytest.mark.parametrize("loop", LOOPS)
def test_a_python_controller_is_given_what_the_log_says(loop):
    result = simulate(_noisy(delay="3 ms"), Remembers(), duration=0.5, progress=False, implementation=loop)
    assert np.array_equal(np.array(result.controller.seen), result["measured_q"][:-1])
    assert not np.array_equal(result["measured_q"], result["q"])


@pytest.mark.skipif(len(LOOPS) < 2, reason="no C compiler: the Python loop runs alone")
@pytest.mark.parametrize("strategy", ["combined", "fixed_base"])
def test_both_loops_give_the_same_noisy_delayed_run(strategy):
    scenario = _noisy(delay="4 ms")
    runs = []
    for loop in LOOPS:
        controller = make_controller(strategy)
        controller.compiled = True
        runs.append(simulate(scenario, controller, progress=False, implementation=loop))
    assert runs[0].channels.keys() == runs[1].channels.keys()
    for name in runs[0].channels:
        assert np.array_equal(runs[0][name], runs[1][name], equal_nan=True), name


def test_no_realism_logs_nothing_more_and_changes_nothing():
    plain = simulate(load_scenario(), "combined", duration=1.0, progress=False)
    zero = scenario_from_dict({"sensing": {"delay": 0, "seed": 5, "noise": {"joint_angles": 0}},
                               "control": {"model_error": {"mass": 0.0}}})  # fmt: skip
    same = simulate(zero, "combined", duration=1.0, progress=False)
    assert "measured_q" not in plain.channels and plain.channels.keys() == same.channels.keys()
    for name in plain.channels:
        assert np.array_equal(plain[name], same[name], equal_nan=True), name


def test_the_model_error_changes_the_controllers_model_and_not_the_plant():
    wrong = scenario_from_dict({"control": {"model_error": {"mass": [0.1, -0.1, 0.05, 0, 0, 0, 0.2],
                                                            "inertia": -0.05}}})  # fmt: skip
    result = simulate(wrong, Remembers(), duration=0.3, progress=False)
    believed, true = result.controller.scenario.chaser, wrong.chaser
    assert believed.base.mass == pytest.approx(true.base.mass * 1.1)
    assert believed.links[0].mass == pytest.approx(true.links[0].mass * 0.9)
    assert believed.end_effector.plate.mass == pytest.approx(true.end_effector.plate.mass * 1.2)
    assert believed.links[2].inertia == pytest.approx(true.links[2].inertia * 0.95)
    # the plant: the true masses (the same open-loop run as without any error)
    plain = simulate(load_scenario(), Remembers(), duration=0.3, progress=False)
    assert np.array_equal(result["q"], plain["q"])
    strategy = simulate(wrong, "combined", duration=0.01, progress=False).controller
    assert strategy.dyn.parameters[0] == pytest.approx(true.base.mass * 1.1)


def test_the_realistic_example_is_realistic():
    scenario = load_scenario(
        Path(__file__).resolve().parents[1] / "examples" / "realistic-white-scenario.toml"
    )
    assert scenario.sensing.active and scenario.chaser.actuators.base_force == 22.0
    assert scenario.control.relative_twist_filter == pytest.approx(0.1)
