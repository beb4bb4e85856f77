"""What is possible at all: the necessary conditions on constructed cases with known answers, and against
runs (no run of a scenario called infeasible meets all five)."""

from __future__ import annotations

import math

import pytest

from spacecapture import evaluate, simulate
from spacecapture.feasibility import feasibility
from spacecapture.scenario import scenario_from_dict

LIMITS = {"base_force": "20 N", "base_torque": "0.5 N*m"}


def test_a_pure_spin_brings_only_angular_momentum():
    scenario = scenario_from_dict({"chaser": {"actuators": LIMITS},
                                   "initial": {"target": {"speed": 0.0, "spin": "3 deg/s"}}})  # fmt: skip
    f = feasibility(scenario)
    spin = math.radians(3)
    assert f["momentum"] == pytest.approx(0.0, abs=1e-12)
    assert f["linear_time"] == pytest.approx(0.0, abs=1e-12)
    # about the system's centre of mass, a spinning target at rest carries its own I w
    assert f["angular_momentum"] == pytest.approx(scenario.target.inertia * spin, rel=1e-9)
    assert f["angular_time"] == pytest.approx(scenario.target.inertia * spin / 0.5, rel=1e-9)
    assert f["min_time"] == f["angular_time"] and f["feasible"]


def test_a_pure_lateral_motion_brings_its_momentum_and_its_moment():
    speed = 0.1
    scenario = scenario_from_dict({"chaser": {"actuators": LIMITS}, "initial": {"target": {
        "speed": speed, "spin": 0.0, "approach_angle": "90 deg"}}})  # fmt: skip
    f = feasibility(scenario)
    assert f["momentum"] == pytest.approx(scenario.target.mass * speed, rel=1e-9)
    assert f["linear_time"] == pytest.approx(scenario.target.mass * speed / 20.0, rel=1e-9)
    # about the base's centre of mass (where the thrusters act), the moment of the target's momentum
    from spacecapture.plant import initial_scene

    qpos = initial_scene(scenario).qpos
    lever = qpos[-3] - qpos[0]  # the target's centre ahead of the base's, along the lateral motion's normal
    assert f["angular_momentum"] == pytest.approx(scenario.target.mass * speed * lever, rel=1e-9)
    assert f["friction_needed"] == pytest.approx((speed - 0.005) / 0.005, rel=1e-9)


@pytest.mark.parametrize(("angle", "friction"), [(0.0, 0.0), (10.0, None), (90.0, None)])
def test_the_friction_the_plate_needs_is_the_slope_of_the_approach(angle, friction):
    scenario = scenario_from_dict({"initial": {"target": {"approach_angle": f"{angle} deg", "spin": 0.0}}})
    v, allowed = scenario.initial.target.speed, scenario.requirements.velocity
    across, along = v * math.sin(math.radians(angle)), v * math.cos(math.radians(angle))
    expected = max(0.0, across - allowed) / (along + allowed) if friction is None else friction
    assert feasibility(scenario)["friction_needed"] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_unlimited_actuators_make_no_time_and_weak_ones_make_it_infeasible():
    assert feasibility(scenario_from_dict({}))["min_time"] == 0.0
    weak = scenario_from_dict({"chaser": {"actuators": {"base_force": "0.1 N", "base_torque": "0.01 N*m"}},
                               "initial": {"target": {"approach_angle": "10 deg"}}})  # fmt: skip
    f = feasibility(weak, duration=30.0)
    assert not f["feasible"] and f["min_time"] > 20.0 and f["reasons"]


@pytest.mark.slow
def test_no_run_of_an_infeasible_scenario_meets_all_five():
    weak = scenario_from_dict({"chaser": {"actuators": {"base_force": "1 N", "base_torque": "0.1 N*m"}},
                               "initial": {"target": {"approach_angle": "10 deg"}}})  # fmt: skip
    assert not feasibility(weak, duration=30.0)["feasible"]
    for strategy in ("allocated", "fixed_base"):
        result = simulate(weak, strategy, duration=30.0, progress=False)
        assert not evaluate(result, weak).all_passed, strategy
