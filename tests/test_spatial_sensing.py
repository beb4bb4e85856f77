"""[sensing] in a spatial scenario (issue 30, item 2): the planar tables and keys on the spatial fields, the
planar models applied to the spatial state (white, Gauss-Markov, bias, random walk with their statistics;
the attitude's error a rotation vector turning the quaternion; rate and latency exact, the target's
relative values with their own timing), the refusals in one line, what the law is given is what the log
says, perfect sensing is no sensing, a seed gives the same run and a spatial run without [sensing] is the
one main wrote before the spatial law took [sensing] (tests/data/spatial-5505851)."""

from __future__ import annotations

import importlib.util
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.control.spatial import SpatialMeasurement, relative_twist, rotation_vector
from spacecapture.control.spatial import quat_rotation as R
from spacecapture.errors import ScenarioError
from spacecapture.plant.spatial_scene import SpatialLayout, build_spatial_scene
from spacecapture.scenario.files import spatial_scenario_from_dict
from spacecapture.spatial_sensing import SpatialSensor, spatial_columns, spatial_sensing_plan

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("base_pose", "base_twist", "joint_angles", "joint_rates", "spring_offsets", "spring_rates",
          "target_pose", "target_twist")  # fmt: skip
LAYOUT = SpatialLayout(3)


def _scenario(sensing: dict, duration: float = 1.0, control_period: float = 1e-3, **extra):
    data = {"chaser": {"dimension": "spatial"}, "sensing": sensing,
            "simulation": {"duration": duration, "control_period": control_period}, **extra}  # fmt: skip
    return spatial_scenario_from_dict(data)


def _state(scenario) -> np.ndarray:
    data = build_spatial_scene(scenario).new_data()
    return np.concatenate([data.qpos, data.qvel])


def _deliveries(sensing: dict, duration: float, control_period: float = 1e-3, state=None):
    """Every sample's delivered fields (samples, 32 + 2N) of a constant state (the scene's initial one)."""
    scenario = _scenario(sensing, duration, control_period)
    k = round(control_period / scenario.simulation.physics_step)
    samples = round(duration / control_period) + 1
    state = _state(scenario) if state is None else state
    sensor = SpatialSensor(spatial_sensing_plan(scenario, samples, len(state)), k, LAYOUT, len(state))
    out = []
    for sample in range(samples):
        for step in range(max(sample * k - k + 1, 0), sample * k + 1):
            sensor.store(step, state)
        out.append(sensor.fields(sample * k, state).copy())
    return np.array(out), _truth(state)


def _truth(state: np.ndarray) -> np.ndarray:
    """The fields of ``state`` delivered without errors (a plan with a rate alone)."""
    scenario = _scenario({"base_pose": {"rate": "1 kHz"}})
    sensor = SpatialSensor(spatial_sensing_plan(scenario, 2, len(state)), 1, LAYOUT, len(state))
    sensor.store(0, state)
    return sensor.fields(0, state).copy()


def _pose_errors(given: np.ndarray, truth: np.ndarray, at: int) -> np.ndarray:
    """(samples, 6) a pose field's error at column ``at``: the position's difference and the rotation vector
    of ``conj(q_true) q_given`` (the error in the body's own axes)."""
    rotation = R(truth[at + 3 : at + 7])
    turns = [rotation_vector(rotation.T @ R(q)) for q in given[:, at + 3 : at + 7]]
    return np.hstack([given[:, at : at + 3] - truth[at : at + 3], np.array(turns)])


# columns of the delivered fields for 3 links: base pose 0:7, twist 7:13, joints 13:16, 16:19, springs
# 19:22, 22:25, target pose 25:32, twist 32:38
BASE_POSE, BASE_TWIST, TARGET_POSE, TARGET_TWIST = 0, 7, 25, 32


def test_white_noise_on_the_relative_pose_has_its_sigma_the_attitude_turning_the_quaternion():
    sigma = np.array([0.01, 0.02, 0.005, np.radians(1), np.radians(0.5), np.radians(2)])
    given, truth = _deliveries({"target_pose": {"white": ["1 cm", "2 cm", "5 mm", "1 deg", "0.5 deg",
                                                          "2 deg"]}}, 4.0)  # fmt: skip
    error = _pose_errors(given, truth, TARGET_POSE)
    assert np.allclose(error.std(axis=0), sigma, rtol=0.06)  # 4001 samples: the deviation within 6 %
    assert np.all(np.abs(error.mean(axis=0)) < 5 * sigma / np.sqrt(len(error)))
    others = np.delete(given - truth, np.r_[TARGET_POSE : TARGET_POSE + 7], axis=1)
    assert np.all(others == 0)  # no other field has an error


def test_gauss_markov_on_the_base_twist_has_its_sigma_and_its_correlation_time():
    sigma = np.array([0.002] * 3 + [np.radians(0.1)] * 3)
    given, truth = _deliveries({"base_twist": {"markov": ["2 mm/s"] * 3 + ["0.1 deg/s"] * 3,
                                               "markov_time": "0.25 s"}}, 200.0, 0.01)  # fmt: skip
    error = given[:, BASE_TWIST : BASE_TWIST + 6] - truth[BASE_TWIST : BASE_TWIST + 6]
    assert np.allclose(error.std(axis=0), sigma, rtol=0.15)  # 800 correlation times each
    centred = error - error.mean(axis=0)
    lag = 25  # tau
    correlation = (centred[:-lag] * centred[lag:]).sum(axis=0) / (centred * centred).sum(axis=0)
    assert correlation.mean() == pytest.approx(np.exp(-1), abs=0.06)


def test_a_bias_on_the_base_attitude_is_constant_in_a_run_and_has_its_sigma_across_runs():
    draws = []
    for seed in range(150):
        given, truth = _deliveries({"seed": seed, "base_pose": {"bias": [0, 0, 0, "0.1 deg", "0.1 deg",
                                                                             "0.1 deg"]}}, 0.05)  # fmt: skip
        error = _pose_errors(given, truth, BASE_POSE)
        assert np.allclose(error, error[0], atol=1e-15) and np.all(error[:, :3] == 0)
        draws.append(error[0, 3:])
    assert np.std(draws) == pytest.approx(np.radians(0.1), rel=0.12)  # 450 draws


def test_a_random_walk_on_a_spatial_field_grows_as_sigma_squared_t():
    scenario = _scenario({"base_pose": {"random_walk": [0, 0, 0, "0.01 deg/s**0.5", 0, 0]}}, 4.0, 0.01)
    column = spatial_columns(3)["base"][3]
    ends = []
    for seed in range(300):
        plan = spatial_sensing_plan(scenario.model_copy(update={"sensing": scenario.sensing.model_copy(
            update={"seed": seed})}), 401, 40)  # fmt: skip
        assert plan is not None and plan.noise[0, column] == 0
        ends.append(plan.noise[[100, 400], column])
    variance = np.var(ends, axis=0) / (np.radians(0.01) ** 2 * np.array([1.0, 4.0]))
    assert variance == pytest.approx(np.ones(2), rel=0.2)


def test_rate_and_latency_deliver_exactly_the_value_taken_the_relative_twist_at_its_own_step():
    scenario = _scenario({"delay": "2 ms", "target_twist": {"rate": "10 Hz", "latency": "30 ms"},
                          "base_twist": {"rate": "50 Hz"}}, 0.5)  # fmt: skip
    state0, nq = _state(scenario), LAYOUT.nq_chaser + 7
    target_vx, base_vx = nq + LAYOUT.target_v.start, nq

    def state_at(step: int) -> np.ndarray:
        state = state0.copy()
        state[target_vx], state[base_vx] = 1e-3 * step, -2e-4 * step
        return state

    sensor = SpatialSensor(spatial_sensing_plan(scenario, 501, len(state0)), 1, LAYOUT, len(state0))
    for step in range(501):
        state = state_at(step)
        sensor.store(step, state)
        given = sensor.deliver(step, state, step * 1e-3)
        taken = max(step - 32, 0) // 100 * 100  # value j taken at 100 j, arriving 32 steps later
        base_taken = max(step - 2, 0) // 20 * 20
        source = state_at(taken)
        qpos, qvel = source[:nq], source[nq:]
        want = relative_twist(qpos, qvel, qpos[LAYOUT.target_q], qvel[LAYOUT.target_v])
        assert np.array_equal(given.relative_twist(), want), step
        assert given.qvel[0] == -2e-4 * base_taken, step
        # the target's state placed so that its twist relative to the measured base is the delivered one
        placed = relative_twist(given.qpos, given.qvel, given.target_qpos, given.target_qvel)
        assert np.allclose(placed, want, rtol=0, atol=1e-15)


@pytest.mark.parametrize(("sensing", "line"), [
    ({"base_pose": {"white": [1, 2, 3]}}, "sensing.base_pose.white = [1, 2, 3]: 3 values; give one for "
     "every component or 6 (one per component)"),
    ({"spring_offsets": {"bias": ["1 mm", "1 deg"]}}, "sensing.spring_offsets.bias = ['1 mm', '1 deg']: 2 "
     "values; give one for every component or 3"),
    ({"joint_rates": {"markov": [0.1, 0.2]}}, "sensing.joint_rates.markov = [0.1, 0.2]: 2 values; give one, "
     "or 3 (one per component)"),
    ({"noise": {"target_twist": [1, 2, 3, 4]}}, "sensing.noise.target_twist = [1, 2, 3, 4]: 4 values"),
    ({"target_pose": {"rate": "3 Hz"}}, "sensing.target_pose.rate = 3.0 Hz: its period"),
    ({"target_pose": {"latency": "0.5 ms"}}, "sensing.target_pose.latency = 0.0005: must be a whole number"),
    ({"base_pose": {"white": "1 cm"}}, "sensing.base_pose.white = '1 cm': unit of '1 cm' is cm"),
    ({"target_twist": {"colour": 1}}, "unknown key 'sensing.target_twist.colour'"),
])  # fmt: skip
def test_a_wrong_spatial_sensing_table_is_one_line_naming_it(sensing, line):
    with pytest.raises(ScenarioError) as caught:
        _scenario(sensing)
    message = str(caught.value)
    assert len(message.splitlines()) == 1 and line in message, message


def _seven(sensing: dict | None = None):
    data = tomllib.loads((ROOT / "examples" / "spatial-7dof.toml").read_text())
    return spatial_scenario_from_dict(data if sensing is None else {**data, "sensing": sensing})


def test_perfect_sensing_is_no_sensing_bit_for_bit():
    # every field timed at the control rate: a plan with every value taken now, its errors 0
    # through the impact at 0.29 s; both the Python law (the compiled law forms the relative twist of an
    # unsensed run in C and takes a sensed run's as delivered, which round apart: it is held to the Python
    # law in tests/test_spatial_compiled.py)
    truth = simulate(_seven(), "combined", duration=0.4, progress=False, implementation="python")
    perfect = simulate(_seven({f: {"rate": "1 kHz"} for f in FIELDS}), "combined", duration=0.4,
                       progress=False, implementation="python")  # fmt: skip
    assert truth["contact_force"].max() > 1.0
    for name in truth.channels:
        assert np.array_equal(truth[name], perfect[name], equal_nan=True), name
    # each row logs what its step's sample was given (the last row, after the last sample, the one before)
    assert np.array_equal(perfect["measured_joint_angles"][:-1], truth["joint_angles"][:-1])


class _Recorder:
    """A controller that holds the base and records what it is given."""

    channels: dict = {}

    def reset(self, scenario, first):
        self.seen = [np.concatenate([first.qpos[:7], first.relative_twist()])]

    def __call__(self, t, m: SpatialMeasurement):
        from spacecapture import Command

        self.seen.append(np.concatenate([m.qpos[:7], m.relative_twist()]))
        return Command(np.zeros(6), np.zeros(7))


NOISY = {
    "seed": 4, "delay": "2 ms", "base_pose": {"white": 1e-3, "rate": "100 Hz"},
    "target_twist": {"markov": 0.01, "markov_time": "0.1 s", "rate": "20 Hz", "latency": "20 ms"},
}  # fmt: skip


def test_the_law_is_given_what_the_log_says_and_a_seed_gives_the_same_run():
    result = simulate(_seven(NOISY), _Recorder(), duration=0.2, progress=False)
    seen = np.array(result.controller.seen)
    logged = np.hstack([result["measured_base_pose"], result["measured_target_twist"]])
    assert np.array_equal(seen[1:], logged[:-1])  # each row logs the sample of its step
    assert np.array_equal(seen[0], seen[1])  # reset is given sample 0
    assert not np.allclose(logged[:, :3], result["base_position"], atol=1e-4)
    again = simulate(_seven(NOISY), "combined", duration=0.2, progress=False)
    twice = simulate(_seven(NOISY), "combined", duration=0.2, progress=False)
    other = simulate(_seven({**NOISY, "seed": 5}), "combined", duration=0.2, progress=False)
    for name in again.channels:
        assert np.array_equal(again[name], twice[name], equal_nan=True), name
    assert not np.array_equal(again["measured_base_pose"], other["measured_base_pose"])
    assert not np.array_equal(again["tau"], other["tau"])  # the law reads what it is given


def _reference():
    folder = ROOT / "tests" / "data" / "spatial-5505851"
    spec = importlib.util.spec_from_file_location("make_spatial_runs", folder / "make.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, np.load(folder / "runs.npz")


@pytest.mark.parametrize("case", range(3))
def test_a_spatial_run_without_sensing_is_the_one_main_wrote_before(case, monkeypatch):
    monkeypatch.chdir(ROOT)
    # written before rule H in 3-D: its allocated case flew the paper's gains, as here without the rule
    monkeypatch.setattr("spacecapture.control.spatial.spatial_hold", lambda scenario, H, paper: None)
    make, reference = _reference()
    name, scenario, strategy, duration = make.cases()[case]
    # the Python law, which wrote them (the compiled law is held to it in tests/test_spatial_compiled.py)
    got = make.sampled(
        simulate(scenario, strategy, duration=duration, progress=False, implementation="python")
    )
    names = {key.split("/", 1)[1] for key in reference.files if key.startswith(f"{name}/")} - {"status"}
    assert names == set(got)
    for channel in sorted(names):
        want, have = reference[f"{name}/{channel}"], got[channel]
        scale = max(float(np.nanmax(np.abs(want))) if want.size else 0.0, 1e-300)
        # bit for bit here when written; 1e-12 of the scale, as tests/test_same_runs.py holds
        assert have.shape == want.shape and np.nanmax(np.abs(have - want), initial=0.0) <= 1e-12 * scale, (
            channel
        )


def test_a_spatial_campaign_draws_a_sensing_key_and_each_scenario_its_seed(tmp_path):
    from spacecapture.campaign import load_campaign, run_specs
    from spacecapture.campaign.spec import run_identities

    base = tmp_path / "base.toml"
    noise = "\n[sensing.noise]\nbase_pose = [0.001, 0.001, 0.001, 0.0001, 0.0001, 0.0001]\n"
    base.write_text((ROOT / "examples" / "spatial-paper.toml").read_text() + noise)
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(f"""
[campaign]
scenario = "{base}"
strategies = ["combined", "fixed_base"]
samples = 3
seed = 2
duration = 0.05

[[vary]]
key = "sensing.target_pose.markov_time"
distribution = "uniform"
low = "1 s"
high = "3 s"
""")
    specs = run_specs(load_campaign(campaign))
    seeds = [s.values["sensing.seed"] for s in specs]
    assert len(specs) == 6 and seeds[0] == seeds[1] != seeds[2]  # paired across strategies
    assert len(set(run_identities(load_campaign(campaign), specs).values())) == 6


def test_the_realistic_7dof_example_is_the_7dof_capture_on_the_realistic_spacecraft():
    """examples/spatial-7dof-realistic.toml: spatial-7dof.toml's sections, realistic-scenario.toml's
    actuators and its navigation errors on the spatial fields (each planar position's figure on every axis,
    its angle's about every axis; the springs' angle on both hinges; the rates and times as they are)."""
    read = {name: tomllib.loads((ROOT / "examples" / name).read_text()) for name in
            ("spatial-7dof.toml", "spatial-7dof-realistic.toml", "realistic-scenario.toml")}  # fmt: skip
    seven, real, planar = read.values()
    assert {k: v for k, v in real.items() if k != "sensing"} == {**seven, "chaser": {
        **seven["chaser"], "actuators": planar["chaser"]["actuators"]}}  # fmt: skip
    spread = {3: (0, 1, 1, 2, 2, 2), 2: (0, 1, 1)}  # the planar components each spatial one takes
    assert set(real["sensing"]) == set(planar["sensing"])
    for field, table in planar["sensing"].items():
        if not isinstance(table, dict):
            assert real["sensing"][field] == table, field
            continue
        assert set(real["sensing"][field]) == set(table), field
        for key, value in table.items():
            mapped = [value[i] for i in spread[len(value)]] if isinstance(value, list) else value
            assert real["sensing"][field][key] == mapped, (field, key)


def test_tables_beyond_memory_are_refused_before_a_spatial_run_starts():
    from spacecapture.spatial_simulate import check_spatial_run

    scenario = _scenario({"base_pose": {"white": 1e-3}}, duration=1e6)  # 10**9 samples' tables
    with pytest.raises(ScenarioError) as caught:
        check_spatial_run(scenario, "none")
    (line,) = str(caught.value).splitlines()
    assert line.startswith("sensing: the tables of the errors and timing need") and "GiB" in line
