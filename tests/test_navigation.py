"""Navigation errors as a spacecraft has them ([sensing.<field>]): each error model has the statistics it
is declared with (white: sigma; Gauss-Markov: sigma and e^-1 correlation at its time; bias: constant in a
run, sigma across runs; random walk: variance growing as sigma^2 t), rate and latency deliver exactly the
value of the step they say, the relative fields keep exactly their own error and timing, both loops give
the same run bit for bit, and the shorthand [sensing.noise] is the same white noise as before."""

from __future__ import annotations

import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.control import make_controller
from spacecapture.errors import ScenarioError
from spacecapture.layout import ChainLayout
from spacecapture.plant.stepper import c_loop_available
from spacecapture.scenario import scenario_from_dict
from spacecapture.sensing import sensing_plan

LOOPS = ["c", "python"] if c_loop_available() else ["python"]
LAYOUT = ChainLayout(3)  # the paper's chain: 3 links
TARGET = LAYOUT.target.start  # the target's x in qpos (its twist: nq later)


def _plan(sensing: dict, duration: float = 10.0, control_period: float = 1e-3):
    scenario = scenario_from_dict(
        {"sensing": sensing, "simulation": {"duration": duration, "control_period": control_period}}
    )
    samples = int(round(duration / control_period)) + 1
    return sensing_plan(scenario, LAYOUT, samples)


def _autocorrelation(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x) * len(x) / (len(x) - lag))


def test_gauss_markov_has_its_sigma_and_its_correlation_time():
    plan = _plan({"target_pose": {"markov": ["2 cm", "1 cm", "1 deg"], "markov_time": "0.5 s"}}, 400.0,
                 control_period=0.01)  # fmt: skip
    error = plan.noise[:, TARGET : TARGET + 3]  # the target's own error (the base has none here)
    sigma = np.array([0.02, 0.01, np.radians(1)])
    # 400 s of a 0.5 s process: 800 correlation times, the sample deviation within about 7 %
    assert np.allclose(error.std(axis=0), sigma, rtol=0.12)
    for col in range(3):
        assert _autocorrelation(error[:, col], 50) == pytest.approx(np.exp(-1), abs=0.08)  # at tau
        assert abs(_autocorrelation(error[:, col], 500)) < 0.12  # at 10 tau: gone
    # white noise of the same sigma is uncorrelated from one sample to the next
    white = _plan({"target_pose": {"white": ["2 cm", "1 cm", "1 deg"]}}, 400.0, 0.01).noise[:, TARGET]
    assert abs(_autocorrelation(white, 1)) < 0.03


def test_a_bias_is_constant_in_a_run_and_has_its_sigma_across_runs():
    draws = []
    for seed in range(300):
        plan = _plan({"seed": seed, "joint_angles": {"bias": "0.1 deg"}}, 0.2)
        error = plan.noise[:, LAYOUT.joints]
        assert np.all(error == error[0])
        draws.append(error[0])
    assert np.std(draws) == pytest.approx(np.radians(0.1), rel=0.1)  # 900 draws


def test_a_random_walk_starts_at_zero_and_its_variance_grows_linearly():
    sigma = np.radians(0.01)  # rad per root second
    ends = []
    for seed in range(300):
        walks = ["0 m/s**0.5", "0 m/s**0.5", "0.01 deg/s**0.5"]
        plan = _plan({"seed": seed, "base_pose": {"random_walk": walks}}, 4.0, 0.01)
        walk = plan.noise[:, 2]
        assert walk[0] == 0.0 and np.all(plan.noise[:, :2] == 0)
        ends.append(walk[[100, 200, 400]])  # at 1, 2 and 4 s
    variance = np.var(ends, axis=0)
    assert variance / (sigma**2 * np.array([1.0, 2.0, 4.0])) == pytest.approx(np.ones(3), rel=0.2)


def test_the_shorthand_is_the_same_white_noise():
    sigmas = {"target_pose": ["1 cm", "1 cm", "1 deg"], "joint_rates": "0.02 deg/s"}
    short = _plan({"seed": 4, "noise": sigmas})
    tables = _plan({"seed": 4, **{key: {"white": value} for key, value in sigmas.items()}})
    assert np.array_equal(short.noise, tables.noise) and short.source is None and tables.source is None
    with pytest.raises(ScenarioError, match="sensing.noise.joint_rates and sensing.joint_rates.white"):
        scenario_from_dict({"sensing": {"noise": {"joint_rates": 1e-3}, "joint_rates": {"white": 1e-3}}})


def test_a_new_value_at_each_rate_is_held_and_the_base_timing_stays_the_bases():
    plan = _plan({"target_twist": {"rate": "4 Hz", "latency": "30 ms", "markov": 0.01}}, 2.0)
    nq = LAYOUT.n + 3
    steps = np.arange(len(plan.source))
    # the target's twist: taken every 250 steps, arriving 30 steps later
    expected = np.maximum(steps - 30, 0) // 250 * 250
    assert np.array_equal(plan.source[:, nq + TARGET], expected)
    # its error changes only when a new value arrives
    changes = np.flatnonzero(np.diff(plan.noise[:, nq + TARGET])) + 1
    assert np.array_equal(changes, np.arange(280, len(steps), 250))
    # every other coordinate: the current step
    others = np.delete(plan.source, [nq + TARGET + i for i in range(3)], axis=1)
    assert np.all(others == steps[:, None])


@pytest.mark.parametrize(
    ("given", "match"),
    [
        ({"target_pose": {"rate": "3 kHz"}}, "at least simulation.control_period"),
        ({"target_pose": {"rate": "0.33333 s"}}, "whole number of simulation.physics_step"),
        ({"base_twist": {"latency": "0.5 ms"}}, "sensing.base_twist.latency = 0.0005"),
        ({"target_pose": {"markov": [1, 2]}}, "sensing.target_pose.markov = \\[1, 2\\]: 2 values"),
        ({"target_pose": {"random_walk": "1 m"}}, "random_walk"),
        ({"target_pose": {"rate": "-1 Hz"}}, "rate"),
        ({"target_pose": {"markov_time": 0}}, "markov_time"),
    ],
)
def test_a_wrong_field_table_is_one_clear_error(given, match):
    with pytest.raises(ScenarioError, match=match):
        scenario_from_dict({"sensing": given})


def test_the_ring_is_bounded_and_refused_beyond_memory():
    scenario = scenario_from_dict({"sensing": {"delay": "1e6 s"}, "simulation": {"duration": 1.0}})
    assert sensing_plan(scenario, LAYOUT, 1001).ring == 1001  # never more than the run's steps
    # 1500 s of latency at 1 ms steps: 1.5e6 states of 22 values, 252 MiB; at 0.1 ms, 2.46 GiB
    old = _plan({"target_pose": {"latency": "1500 s"}}, 2000.0, control_period=0.01)
    assert old is not None and old.ring == 1_500_001
    with pytest.raises(ScenarioError, match="past states kept need 2.46 GiB; at most 2 GiB"):
        sensing_plan(scenario_from_dict({"sensing": {"target_pose": {"latency": "1500 s"}}, "simulation": {
            "duration": 2000.0, "physics_step": 1e-4, "control_period": 0.01}}), LAYOUT, 200001)  # fmt: skip
    with pytest.raises(ScenarioError, match="the tables of the errors and timing need 164 GiB"):
        sensing_plan(scenario_from_dict({"sensing": {"target_pose": {"markov": 0.01}}}), LAYOUT, 10**9)


def _timed(duration: float = 1.5):
    return scenario_from_dict({
        "sensing": {"seed": 2, "target_pose": {"rate": "10 Hz", "latency": "120 ms"},
                    "target_twist": {"rate": "20 Hz", "latency": "50 ms", "markov_time": "2 s",
                                     "markov": ["1 mm/s", "1 mm/s", 0.001]},
                    "base_pose": {"white": ["1 cm", "1 cm", "0.5 deg"], "bias": 0.001},
                    "base_twist": {"latency": "3 ms"}, "joint_angles": {"random_walk": "0.01 deg/s**0.5"}},
        "simulation": {"duration": duration}})  # fmt: skip


@pytest.mark.parametrize("loop", LOOPS)
def test_rate_and_latency_deliver_exactly_the_value_taken_and_the_relative_pose_its_own_error(loop):
    result = simulate(_timed(), "fixed_base", progress=False, implementation=loop)
    relative = result["target_pose"] - result["q"][:, :3]  # the truth, logged at every step
    steps = np.arange(len(relative) - 1)  # the last row holds the last sample's measurement
    taken = np.maximum(steps - 120, 0) // 100 * 100
    # the base's navigation is noisy and biased, the relative pose is exactly the one taken (no error of
    # its own): equal to rounding (the correction by the base's measured value is arithmetic)
    assert np.allclose(result["measured_target_pose"][:-1], relative[taken], rtol=0, atol=1e-15)
    assert not np.allclose(result["measured_q"][:, :3], result["q"][:, :3], atol=1e-4)
    # the base's twist is 3 steps old, exactly
    assert np.array_equal(result["measured_qd"][3:-1, :3], result["qd"][: len(steps) - 3, :3])


@pytest.mark.skipif(len(LOOPS) < 2, reason="no C compiler: the Python loop runs alone")
def test_both_loops_give_the_same_timed_noisy_run():
    runs = []
    for loop in LOOPS:
        controller = make_controller("combined")
        controller.compiled = True
        runs.append(simulate(_timed(3.0), controller, progress=False, implementation=loop))
    for name in runs[0].channels:
        assert np.array_equal(runs[0][name], runs[1][name], equal_nan=True), name


def test_a_campaign_key_draws_a_field_table_value():
    from spacecapture.scenario.keys import set_key

    data: dict = {}
    set_key(data, "sensing.target_pose.markov", 0.003)
    set_key(data, "sensing.target_pose.rate", "5 Hz")
    scenario = scenario_from_dict(data)
    assert scenario.sensing.target_pose.markov == (0.003,) and scenario.sensing.target_pose.rate == 5.0
