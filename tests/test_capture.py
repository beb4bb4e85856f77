"""Capture control (Section 3, 4.3) and the requirements of Section 4.1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacecapture import Result, Status, load_scenario, simulate
from spacecapture.control.estimate import SpringSensor
from spacecapture.control.impedance import Admittance
from spacecapture.control.joints import JointCommand
from spacecapture.control.reference import ReferenceTrajectory, shift
from spacecapture.requirements import capture_metrics, evaluate
from spacecapture.scenario import scenario_from_dict

REQUIREMENTS = (
    "a_distance", "b_velocity", "b_angular_velocity", "c_base_position", "c_base_attitude", "d_contact_force",
    "e_stable_time",
)  # fmt: skip


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, Result]:
    scenario = load_scenario()
    names = ("combined", "independent", "fixed_base")
    return {name: simulate(scenario, name, progress=False) for name in names}


def test_combined_meets_all_five_requirements_on_the_papers_scenario(paper_runs):
    result = paper_runs["combined"]
    evaluation = evaluate(result)
    assert result.status is Status.COMPLETED
    assert list(evaluation.requirements) == list(REQUIREMENTS)
    failed = {k: (r.value, r.threshold) for k, r in evaluation.requirements.items() if not r.passed}
    assert evaluation.all_passed, failed
    # the capture really happened: the target came in at 17 cm/s and 1.4 deg/s and the plate touched it
    metrics = capture_metrics(result, load_scenario())
    assert metrics["target_speed"][0] == pytest.approx(0.17)
    assert result["contact_force"].max() > 5.0
    assert evaluation.stable_since is not None and evaluation.stable_since > 5.0


def test_fixed_base_variant_captures_and_holds_the_base_less_well(paper_runs):
    """The decoupled base PD with the fixed-base arm also captures; the coupled model holds the base
    better."""
    scenario = load_scenario()
    fixed = capture_metrics(paper_runs["fixed_base"], scenario)
    combined = capture_metrics(paper_runs["combined"], scenario)
    assert evaluate(paper_runs["fixed_base"], scenario).all_passed
    # the coupled model cancels the arm's reaction on the base; the decoupled base PD does not
    assert np.abs(combined["base_rotation"]).max() < 0.1 * np.abs(fixed["base_rotation"]).max()
    assert combined["base_displacement"].max() < 0.1 * fixed["base_displacement"].max()


def test_the_papers_independent_strategy_does_not_capture(paper_runs):
    """Section 4.3: the base PD and the impedance control through J_g independently fail; here the arm,
    mapped through the free-floating J_g onto a base the PD holds, drives the capture unstable."""
    result = paper_runs["independent"]
    evaluation = evaluate(result, load_scenario())
    assert not evaluation.all_passed
    assert result.status is Status.DIVERGED and result.t[-1] < 5.0


@pytest.mark.parametrize(
    "initial",
    [
        {"speed": 0.10},
        {"speed": 0.25},
        {"spin": "3 deg/s"},
        {"spin": "-2 deg/s"},
        {"lateral_offset": 0.1},
        {"approach_angle": "10 deg"},
    ],
    ids=lambda d: ",".join(f"{k}={v}" for k, v in d.items()),
)
def test_combined_captures_under_other_conditions(initial):
    scenario = scenario_from_dict({"initial": {"target": initial}})
    evaluation = evaluate(simulate(scenario, "combined", progress=False), scenario)
    failed = {k: (r.value, r.threshold) for k, r in evaluation.requirements.items() if not r.passed}
    assert evaluation.all_passed, failed


def test_joint_limits_hold_for_the_commanded_motion(paper_runs):
    """Eq. 26 bounds the command; the measured joints stay within angle and rate limits too."""
    scenario = load_scenario()
    ctrl = scenario.control
    q, qd = paper_runs["combined"]["q"], paper_runs["combined"]["qd"]
    lo, hi = np.array(ctrl.joint_angle_limits).T
    assert np.all(q[:, 3:6] >= lo) and np.all(q[:, 3:6] <= hi)
    assert np.abs(qd[:, 3:6]).max() <= ctrl.joint_rate_limit

    rate, accel = ctrl.joint_rate_limit, ctrl.joint_acceleration_limit
    command = JointCommand(lo, hi, rate, accel, ctrl.ik_gain, ctrl.command_time_constant)
    command.reset(np.radians([260.0, 0.0, 0.0]))
    jac = np.eye(3)
    previous = command.rates.copy()
    for _ in range(3000):  # demand far more than the limits allow, toward the joint-1 bound
        command.step(1e-3, jac, np.array([10.0, -10.0, 10.0]), np.array([5.0, -5.0, 5.0]))
        assert np.all(np.abs(command.rates) <= ctrl.joint_rate_limit + 1e-12)
        assert np.all(np.abs(command.rates - previous) <= ctrl.joint_acceleration_limit * 1e-3 + 1e-12)
        assert np.all(command.angles >= lo) and np.all(command.angles <= hi)
        previous = command.rates.copy()
    assert command.angles[0] == pytest.approx(hi[0])  # it reached the limit and stopped there
    assert command.rates[0] == 0.0


def test_spring_sensor_signs():
    sensor = SpringSensor.from_scenario(load_scenario())
    f_e, t_e = sensor.force_torque(np.array([-0.01, 0.02]), np.zeros(2))
    assert f_e == pytest.approx(5.0)  # 1 cm compression of the 500 N/m spring
    assert t_e == pytest.approx(0.02 * 0.5 / math.radians(1.0))
    wrench = sensor.wrench(np.array([-0.01, 0.0]), np.zeros(2), math.radians(90.0))
    assert wrench[:2] == pytest.approx([0.0, -5.0], abs=1e-12)  # pushes back along the tool axis


def test_reference_follows_and_leads_by_g():
    ref = ReferenceTrajectory(xi=0.8, lam=0.1, eps=0.01)
    ref.reset(np.zeros(3))
    pose = np.array([1.0, 2.0, 0.3])
    for _ in range(200):
        value = ref.update(pose, np.array([-0.17, 0.0]), 0.0)
    # fixed point: the pose plus G/xi along the relative velocity
    assert value[:2] == pytest.approx(pose[:2] + np.array([-shift(0.17, 0.1, 0.01) / 0.8, 0.0]))
    assert value[2] == pytest.approx(pose[2])
    assert shift(0.009, 0.1, 0.01) == 0.0 and shift(0.011, 0.1, 0.01) == pytest.approx(
        0.1 * math.expm1(0.011)
    )


def test_admittance_settles_at_force_over_stiffness():
    adm = Admittance(
        np.array([1.5, 1.5, 0.75]), np.array([100.0, 100.0, 50.0]), np.array([120.0, 120.0, 60.0])
    )
    adm.reset(np.zeros(3))
    wrench = np.array([-6.0, 3.0, 0.6])
    for _ in range(20000):
        adm.step(1e-3, np.zeros(3), wrench)
    assert adm.pose == pytest.approx(wrench / np.array([120.0, 120.0, 60.0]), rel=1e-6)


def _hand_made(speed, force, duration=40.0, dt=0.01) -> Result:
    """A result whose target drifts at ``speed(t)`` away from a plate held at the origin, touching it."""
    t = np.arange(0, duration + dt / 2, dt)
    n = len(t)
    scenario = load_scenario()
    a = scenario.target.size[0]
    q = np.zeros((n, 8))
    qd = np.zeros((n, 8))
    target = np.zeros((n, 3))
    target[:, 0] = a / 2  # near face exactly on the contact face at x = 0
    twist = np.zeros((n, 3))
    twist[:, 0] = speed(t)
    channels = {
        "t": t, "q": q, "qd": qd, "contact_force": force(t), "target_pose": target, "target_twist": twist,
        "ee_pose": np.zeros((n, 3)),
    }  # fmt: skip
    return Result(channels, {}, {k: ["-"] for k in channels}, metadata={"scenario": scenario.model_dump()})


def test_requirements_on_hand_made_series():
    speed = lambda t: 0.01 * np.exp(-t / 2)  # noqa: E731  (below 0.5 cm/s from t = 2 ln 2 s)
    force = lambda t: np.where(t < 12.0, 1.0, 0.05)  # noqa: E731
    evaluation = evaluate(_hand_made(speed, force), metrics=False)
    req = evaluation.requirements
    assert evaluation.stable_since == pytest.approx(12.0, abs=0.011)
    assert req["e_stable_time"].value == pytest.approx(28.0, abs=0.011) and req["e_stable_time"].passed
    assert req["e_stable_time"].margin == pytest.approx(18.0, abs=0.011)
    assert req["d_contact_force"].value == pytest.approx(0.05) and req["d_contact_force"].passed
    assert req["d_contact_force"].margin == pytest.approx(0.05)
    assert req["b_velocity"].value == pytest.approx(0.01 * np.exp(-15.0), rel=1e-3)
    assert req["a_distance"].value == pytest.approx(0.0, abs=1e-12)
    assert evaluation.all_passed


def test_requirements_fail_when_the_stable_state_is_too_short():
    force = lambda t: np.where(t < 35.0, 1.0, 0.0)  # noqa: E731
    evaluation = evaluate(_hand_made(lambda t: 0.0 * t, force), metrics=False)
    req = evaluation.requirements
    assert req["e_stable_time"].value == pytest.approx(5.0, abs=0.011) and not req["e_stable_time"].passed
    assert not req["d_contact_force"].passed and req["d_contact_force"].value == pytest.approx(1.0)
    assert not evaluation.all_passed


def test_requirements_fail_when_never_stable():
    evaluation = evaluate(_hand_made(lambda t: 0.02 + 0.0 * t, lambda t: 0.0 * t), metrics=False)
    assert evaluation.stable_since is None
    assert evaluation.requirements["e_stable_time"].value == 0.0
    assert not evaluation.requirements["b_velocity"].passed


@pytest.mark.parametrize(
    "links",
    [
        [{"mass": 20.0, "length": 1.5, "inertia": 3.0}] * 2,  # two joints for a 3-DOF task: least squares
        [{"mass": 17.1, "length": 0.8, "inertia": 0.9}] * 3
        + [{"mass": 17.35, "length": 0.6, "inertia": 0.6}],
    ],
    ids=["2 links", "4 links (redundant)"],
)
def test_combined_captures_with_other_chains(links):
    scenario = scenario_from_dict({"chaser": {"links": links}})
    evaluation = evaluate(simulate(scenario, "combined", progress=False), scenario)
    failed = {k: (r.value, r.threshold) for k, r in evaluation.requirements.items() if not r.passed}
    assert evaluation.all_passed, failed
