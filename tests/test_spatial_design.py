"""Design rules J, V, B, S and E in 3-D (spacecapture.control.design.spatial_estimator) for the spatial
``allocated``: on a constructed spatial spacecraft each rule's value equals the answer worked by hand from
the planar rule on the spatial fields; perfect sensing gives the paper's settings; the law flies the rules'
settings (its estimator's filters, the held base in its kinematics, the plate's normal velocity in contact,
Eq. 25's threshold) and records them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.control.design import spatial_estimator
from spacecapture.control.spatial import SPATIAL_STRATEGIES, SpatialEstimator, SpatialMeasurement
from spacecapture.plant.spatial_scene import SpatialLayout, build_spatial_scene
from spacecapture.scenario.files import spatial_scenario_from_dict
from spacecapture.scenario.schema import Control

#: The paper's Eq. 15 along the tool axis (Mc 1.5 kg, Kc 120 N/m) and its joint loop (joint_kp 100 /s^2).
NATURAL = math.sqrt(1.5 / 120.0)
JOINT = 1.0 / (5.0 * 10.0)
#: The constructed spacecraft: a box of its own on each axis, a single link.
BOX = {"base_force": [20.0, 30.0, 40.0], "base_torque": [1.0, 2.0, 0.5], "joint_torque": 100.0}


def _spatial(sensing=None, actuators=BOX):
    link = {"mass": 10, "length": 0.5, "inertia": [0.01, 0.2, 0.2], "axis": [0, 1, 0]}
    chaser = {"dimension": "spatial", "actuators": actuators, "links": [link]}
    return spatial_scenario_from_dict({"chaser": chaser, "sensing": sensing or {}})


def _rules(sensing=None):
    return spatial_estimator(_spatial(sensing), Control())


def _first(scenario):
    initial = build_spatial_scene(scenario).initial
    return SpatialMeasurement(np.r_[0.0, initial.qpos, initial.qvel], SpatialLayout(1))


def test_perfect_sensing_gives_the_papers_settings():
    assert _rules() == {"joint_filter": 0.0, "relative_twist_filter": 0.0, "held_base_kinematics": False,
                        "contact_twist": False, "eps": 0.01}  # fmt: skip
    scenario = _spatial()
    law = SPATIAL_STRATEGIES["allocated"]()
    law.reset(scenario, _first(scenario))
    est = law.estimator
    assert (est.twist_filter, est.joint_filter, est.held_base, est.contact_twist) == (0.0, 0.0, False, False)
    assert law.reference.eps == Control().eps == 0.01
    assert set(law.result_metadata()["design"]["settings"]) == {"base_kp", "base_kd"}  # rule H's alone


def test_rule_j_filters_encoders_with_any_error_at_a_fifth_of_the_joint_loop():
    assert _rules({"joint_angles": {"white": "0.005 deg"}})["joint_filter"] == pytest.approx(JOINT)
    assert _rules({"joint_rates": {"markov": "0.01 rad/s"}})["joint_filter"] == pytest.approx(JOINT)
    assert _rules({"joint_angles": {"bias": "0.01 deg"}})["joint_filter"] == 0.0  # a bias is not filtered


def test_rule_v_filters_the_six_components_at_the_admittances_period_and_two_updates():
    # an error on the angular velocity about y alone (the twist's fifth component) is an error on it
    angular = {"target_twist": {"white": [0.0, 0.0, 0.0, 0.0, 0.001, 0.0]}}
    assert _rules(angular)["relative_twist_filter"] == pytest.approx(NATURAL)
    slow = {"target_twist": {"rate": "4 Hz", "markov": ["1 mm/s", 0, 0, 0, 0, 0]}}
    assert _rules(slow)["relative_twist_filter"] == pytest.approx(0.5)  # two updates at 4 Hz
    assert _rules({"target_pose": {"white": 0.01}})["relative_twist_filter"] == 0.0


def test_rule_b_holds_the_base_in_the_kinematics_with_any_error_on_its_six_components():
    assert _rules({"base_pose": {"white": [0, 0, 0, 0, 0, 1e-4]}})["held_base_kinematics"] is True
    assert _rules({"base_pose": {"bias": [0, 0, "1 mm", 0, 0, 0]}})["held_base_kinematics"] is True
    assert _rules({"base_twist": {"white": 1e-3}})["held_base_kinematics"] is False


def test_rule_e_clears_three_sigma_of_the_filtered_error_on_the_largest_of_six_components():
    # z's velocity (component 3) the largest: Gauss-Markov 6 mm/s over 3 s through T_v = 0.4 s (5 Hz)
    markov = {"target_twist": {"rate": "5 Hz", "markov": ["1 mm/s", "2 mm/s", "6 mm/s", 1e-3, 2e-3, 1e-3],
                               "markov_time": "3 s"}}  # fmt: skip
    got = _rules(markov)
    assert got["relative_twist_filter"] == pytest.approx(0.4)
    assert got["eps"] == pytest.approx(3 * 0.006 * math.sqrt(3.0 / 3.4), rel=1e-12)
    # the angular velocity about x (component 4) the largest, in rad/s; white noise held 0.1 s through
    # T_v = 0.2 s and a bias, in quadrature
    white = {
        "target_twist": {"rate": "10 Hz", "white": [0.001, 0, 0, 0.008, 0, 0], "bias": [0, 0, 0, 0.003, 0, 0]}
    }
    assert _rules(white)["eps"] == pytest.approx(3 * math.sqrt(0.008**2 * 0.1 / 0.5 + 0.003**2), rel=1e-12)
    # a random walk counts at the run's end; a small error leaves the paper's threshold
    walk = {"target_twist": {"random_walk": [0, 0, 0, 0, 0, 1e-3]}}
    assert _rules(walk)["eps"] == pytest.approx(3 * 1e-3 * math.sqrt(40.0), rel=1e-12)
    assert _rules({"target_twist": {"markov": 0.001}})["eps"] == 0.01


def _estimator(*args, **kwargs) -> SpatialEstimator:
    """An estimator of a 3-joint chain (its joints' filter states sized), its settings as given."""
    return SpatialEstimator(*args, **kwargs, joint_angles=np.zeros(3), joint_rates=np.zeros(3))


def test_rule_s_takes_the_plates_velocity_along_the_normal_in_contact():
    # any error, a rate or a latency on the target's twist
    assert _rules({"target_twist": {"bias": [0, 0, 0, 0, 0, 1e-4]}})["contact_twist"] is True
    assert _rules({"target_twist": {"rate": "5 Hz"}})["contact_twist"] is True
    assert _rules({"target_pose": {"white": 0.01}})["contact_twist"] is False
    est = _estimator(0.0, 0.0, False, contact_twist=True)
    twist = np.array([0.03, -0.02, 0.01, 0.1, 0.2, 0.3])
    tool = np.array([0.6, 0.8, 0.0])  # the normal
    plate = np.array([-0.05, 0.02, 0.04])  # along the normal: -0.03 + 0.016 = -0.014
    got = est.in_contact(twist, plate, tool, force=2.0, floor=0.5)
    # by hand: the normal component 0.6 * 0.03 - 0.8 * 0.02 = 0.002 becomes -0.014, the rest kept
    assert got[:3] == pytest.approx(twist[:3] + tool * (-0.014 - 0.002), abs=1e-15)
    assert float(tool @ got[:3]) == pytest.approx(-0.014, abs=1e-15) and (got[3:] == twist[3:]).all()
    assert est.in_contact(twist, plate, tool, force=0.5, floor=0.5) is twist  # not above the floor
    assert _estimator(0.0, 0.0, False).in_contact(twist, plate, tool, 2.0, 0.5) is twist  # no rule S


def test_the_filter_answers_a_step_as_a_first_order_lag():
    """Each of the six components of the relative twist, and the joints, follow a unit step as the
    backward-Euler first-order filter: ``1 - (T / (T + dt))^k`` after k samples, within ``dt / T`` of
    ``1 - exp(-t / T)``."""
    dt, T = 1e-3, 0.4
    est = _estimator(twist_filter=T, joint_filter=0.0, held_base=False)
    step = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3])
    for _ in range(800):
        out = est.filtered(dt, step)
    assert out == pytest.approx(step * (1 - (T / (T + dt)) ** 800), rel=1e-12)
    assert out == pytest.approx(step * (1 - math.exp(-2.0)), rel=dt / T)  # two time constants
    assert _estimator(0.0, 0.0, False).filtered(dt, step) is step  # no filter: as measured


def test_the_law_flies_the_rules_the_held_base_in_its_model_and_records_them(monkeypatch):
    sensing = {"base_pose": {"markov": 0.005, "markov_time": "10 s"},
               "joint_angles": {"white": "0.005 deg"},
               "target_twist": {"rate": "5 Hz", "markov": 0.005, "markov_time": "2 s"}}  # fmt: skip
    scenario = _spatial(sensing)
    rules = spatial_estimator(scenario, Control())
    law = SPATIAL_STRATEGIES["allocated"]()
    law.compiled = False  # the Python reference (the compiled law is held to it: test_spatial_compiled)
    first = _first(scenario)
    law.reset(scenario, first)
    est = law.estimator
    assert (est.twist_filter, est.joint_filter, est.held_base, est.contact_twist) == (0.4, JOINT, True, True)
    assert est.floor == pytest.approx(0.5)  # the tenth of the first impact's 5 N
    assert law.reference.eps == rules["eps"] == pytest.approx(3 * 0.005 * math.sqrt(2 / 2.4), rel=1e-12)
    recorded = law.result_metadata()["design"]
    assert {k: recorded["settings"][k] for k in rules} == rules
    assert set(recorded["rules"]) == set(recorded["settings"]) and recorded["rules"]["eps"].startswith("E:")
    # a measured base 1 cm off: the model's terms at the held base, the base PD on the measured one
    seen = []
    terms = law.dyn.terms
    monkeypatch.setattr(law.dyn, "terms", lambda q, qd: (seen.append(q.copy()), terms(q, qd))[1])
    state = np.r_[0.0, first.qpos, first.target_qpos, first.qvel, first.target_qvel]
    state[1] += 0.01
    law(0.001, SpatialMeasurement(state, first.layout))
    assert seen[0][:7] == pytest.approx(first.qpos[:7], abs=0) and law.base.position_d[0] == first.qpos[0]
    assert law.base.acceleration(state[1:], first.qvel)[0] == pytest.approx(-0.01 * law.base.kp[0])
    # combined keeps the paper's: no filter, the measured base, eps 1 cm/s, nothing recorded
    combined = SPATIAL_STRATEGIES["combined"]()
    combined.reset(scenario, first)
    est = combined.estimator
    assert (est.twist_filter, est.held_base, est.contact_twist, combined.reference.eps) == (
        0.0,
        False,
        False,
        0.01,
    )
    assert "design" not in combined.result_metadata()


def test_a_spatial_run_with_sensing_records_the_rules():
    scenario = _spatial({"joint_angles": {"white": "0.005 deg"}})
    result = simulate(scenario, "allocated", duration=0.05, progress=False)
    settings = result.metadata["design"]["settings"]
    assert settings["joint_filter"] == pytest.approx(JOINT) and settings["eps"] == 0.01
    assert settings["relative_twist_filter"] == 0.0 and settings["held_base_kinematics"] is False


def test_in_contact_the_law_keys_eq25_on_the_plates_normal_velocity(monkeypatch):
    """Rule S wired in the law: with the axial spring compressed, the relative velocity given to Eq. 25 has
    the plate's component along the tool axis (the face's velocity less the base's, from the model at the
    state) and the filtered navigation's across it and for the angular velocity; at rest, the filtered."""
    scenario = _spatial({"target_twist": {"markov": 0.005, "markov_time": "2 s"}})
    first = _first(scenario)
    lay = first.layout
    seen = []

    def given(qpos, qvel):
        law = SPATIAL_STRATEGIES["allocated"]()
        law.compiled = False  # the Python reference's reference part, watched
        law.reset(scenario, first)
        update = law.reference.update
        monkeypatch.setattr(
            law.reference, "update", lambda pose, rel: (seen.append(rel.copy()), update(pose, rel))[1]
        )
        law(0.001, SpatialMeasurement(np.r_[0.0, qpos, first.target_qpos, qvel, first.target_qvel], lay))
        return law, seen[-1]

    qpos, qvel = first.qpos.copy(), first.qvel.copy()
    qvel[lay.joints_v] = 0.05
    resting, at_rest = given(qpos, qvel)
    assert (at_rest == resting.estimator.twist).all()  # no contact: the filtered navigation as it is
    qpos[np.arange(qpos.size)[lay.springs_q][0]] = -0.01  # the axial spring 1 cm compressed
    qvel[np.arange(qvel.size)[lay.springs_v][0]] = -0.02
    law, got = given(qpos, qvel)
    _, _, J, _ = law.dyn.terms(qpos, qvel)
    tool = law.dyn.spring_axes()[0]
    plate, filtered = J[:3] @ qvel - qvel[:3], law.estimator.twist
    assert abs(plate @ tool - filtered[:3] @ tool) > 1e-3  # the two differ: the test can tell them apart
    assert got[:3] @ tool == pytest.approx(plate @ tool, abs=1e-15)
    across = got[:3] - tool * (got[:3] @ tool)
    assert across == pytest.approx(filtered[:3] - tool * (filtered[:3] @ tool), abs=1e-15)
    assert (got[3:] == filtered[3:]).all()
