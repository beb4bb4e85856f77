"""The design rules of ``allocated`` (spacecapture.control.design): on constructed spacecraft, each
derived setting and the capture plan equal the answer worked by hand from the rule; keys the scenario
sets are kept; ``design_rules = false`` and unlimited actuators leave the defaults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacecapture import Measurement, simulate
from spacecapture.control import make_controller
from spacecapture.control.design import design, designed_scenario
from spacecapture.plant import MujocoPlant
from spacecapture.scenario import scenario_from_dict

ACTUATORS = {"base_force": "22 N", "base_torque": "1 N*m", "joint_torque": "100 N*m"}
# requirement (d) at 1 kN: rule D's touch speed (about 1 m/s) does not bind, so that the cap a test is about
# is the one that does (at the default 0.1 N rule D binds on a correlated base error: its own tests below)
NO_TAP = {"contact_force": "1000 N"}


def _scenario(**sections):
    data = {"chaser": {"actuators": ACTUATORS}, **sections}
    return scenario_from_dict(data)


def _first(scenario) -> Measurement:
    plant = MujocoPlant(scenario)
    return Measurement(plant.snapshot(), plant.layout)


def _chaser_mass(scenario) -> float:
    chaser = scenario.chaser
    ee = chaser.end_effector
    return chaser.base.mass + sum(link.mass for link in chaser.links) + ee.housing.mass + ee.slider.mass + \
        ee.plate.mass  # fmt: skip


def test_the_hold_asks_the_whole_thrust_at_half_the_threshold():
    scenario = _scenario()
    got = design(scenario, _first(scenario)).settings
    # x: M w^2 (b / sqrt 2) / 2 = F / sqrt 2, M the whole chaser's mass: w^2 = 2 F / (M b)
    w2 = 2 * 22.0 / (_chaser_mass(scenario) * 0.05)
    assert got["base_kp"][:2] == pytest.approx((w2, w2), rel=1e-9)
    assert got["base_kd"][0] == pytest.approx(2 * math.sqrt(w2), rel=1e-9)  # critically damped
    # no sensor errors: no filters, the measured base pose in the arm
    assert got["joint_filter"] == 0.0 and got["relative_twist_filter"] == 0.0
    assert got["held_base_kinematics"] is False


def test_the_navigation_error_caps_the_hold():
    # 2 cm of navigation error: a tenth of F / sqrt 2 at 2 cm is below the authority rule's gain
    scenario = _scenario(sensing={"base_pose": {"markov": ["2 cm", "2 cm", 0.0]}}, requirements=NO_TAP)
    got = design(scenario, _first(scenario)).settings
    w2 = 0.1 * (22.0 / math.sqrt(2)) / (_chaser_mass(scenario) * 0.02)
    authority = 2 * 22.0 / (_chaser_mass(scenario) * 0.05)
    assert w2 < authority and w2 < math.sqrt(authority)  # below the authority and the correlation cap
    assert got["base_kp"][0] == pytest.approx(w2, rel=1e-9)
    assert got["held_base_kinematics"] is True


def test_the_hold_is_slower_than_a_correlated_navigation_error():
    # 1 mm over 10 s: the noise cap does not bind; the slow pole kp / kd at half the error's rate does
    scenario = _scenario(sensing={"base_pose": {"markov": ["1 mm", "1 mm", 0.0], "markov_time": "10 s"}},
                         requirements=NO_TAP)  # fmt: skip
    got = design(scenario, _first(scenario)).settings
    kd = 2 * math.sqrt(2 * 22.0 / (_chaser_mass(scenario) * 0.05))
    assert got["base_kd"][0] == pytest.approx(kd, rel=1e-9)
    assert got["base_kp"][0] == pytest.approx(kd / (2 * 10.0), rel=1e-9)
    assert got["base_kp"][2] == pytest.approx(got["base_kd"][2] ** 2 / 4, rel=1e-9)  # no error on the angle


@pytest.mark.parametrize("actuators", [ACTUATORS, {}])
def test_the_hold_is_slower_than_a_correlated_error_with_the_damping_the_scenario_sets(actuators):
    """Rule H's correlation pole ``kp <= kd / (2 tau)`` on the kd the law flies: a scenario that sets
    ``control.base_kd`` keeps it, and the kp the rule derives is slowed by it, bounded axes or not (before,
    on bounded axes the pole took the rule's own kd, 2.9 1/s, where the law flew the set 0.55 1/s: a pole at
    0.26 1/s, five times the error's 0.05)."""
    sensing = {"base_pose": {"markov": ["5 mm", "5 mm", 0.0], "markov_time": "10 s"}}
    kd = ["200 N*s/m", "200 N*s/m", "100 N*m*s/rad"]
    scenario = scenario_from_dict({"chaser": {"actuators": actuators}, "sensing": sensing,
                                   "control": {"base_kd": kd}, "requirements": NO_TAP})  # fmt: skip
    designed, made = designed_scenario(scenario, _first(scenario))
    assert made is not None and "base_kd" not in made.settings and "base_kp" in made.settings
    flown_kp, flown_kd = np.array(designed.control.base_kp), np.array(designed.control.base_kd)
    assert (flown_kd == scenario.control.base_kd).all()  # the set damping, kept
    assert flown_kp[:2] == pytest.approx(flown_kd[:2] / (2 * 10.0), rel=1e-12)  # x, y: the pole binds
    assert flown_kp[2] == made.settings["base_kp"][2]  # no correlated error on the attitude


def test_the_estimators_follow_the_sensors():
    scenario = _scenario(sensing={"joint_angles": {"white": "0.005 deg"},
                                  "target_twist": {"white": ["5 mm/s", "5 mm/s", 0.001]}})  # fmt: skip
    got = design(scenario, _first(scenario)).settings
    assert got["joint_filter"] == pytest.approx(1 / (5 * 10.0))  # joint_kp 100: 10 rad/s
    assert got["relative_twist_filter"] == pytest.approx(math.sqrt(1.5 / 120.0))  # Mc / Kc along the axis
    slow = _scenario(sensing={"target_twist": {"rate": "4 Hz", "markov": 0.001}})
    assert design(slow, _first(slow)).settings["relative_twist_filter"] == pytest.approx(0.5)  # 2 updates


def test_the_plan_counts_orbit_and_spin_and_fits_the_run():
    scenario = _scenario(initial={"target": {"approach_angle": "8 deg", "spin": "2 deg/s"}})
    first = _first(scenario)
    plan = design(scenario, first).plan
    (x, y), (vx, vy), w = first.target_pose[:2], first.target_twist[:2], first.target_twist[2]
    L = abs(115.0 * (x * vy - y * vx) + 6.11 * w)
    assert plan.momentum == pytest.approx(L, rel=1e-12) and plan.budget == pytest.approx(0.65)
    assert plan.time == pytest.approx(L / 0.65, rel=1e-12) and plan.feasible
    # a run too short for it: the budget raised to the 0.75 the hold leaves, then said impossible
    short = _scenario(initial={"target": {"approach_angle": "8 deg", "spin": "2 deg/s"}},
                      simulation={"duration": math.ceil((10.0 + 0.5 + plan.contact_time + L / 0.7) * 1e3)
                                  / 1e3})  # fmt: skip
    fits = design(short, _first(short)).plan  # a whole number of steps: a little more room than 0.7 needs
    assert fits.feasible and 0.699 < fits.budget < 0.7
    shorter = _scenario(initial={"target": {"approach_angle": "8 deg"}}, simulation={"duration": 12.0})
    failed = design(shorter, _first(shorter)).plan
    assert not failed.feasible and "the run leaves" in failed.reason and failed.budget == 0.75


def test_a_budget_of_zero_plans_no_profile(recwarn):
    """``control.momentum_budget = 0`` (no profile) planned T = inf, said "the run leaves 0 s" of a 40 s run
    and printed nan into its reason with a numpy warning; it is the paper's reference throughout, impossible
    only where the whole wheel cannot remove |L| before the stable time."""
    scenario = _scenario(initial={"target": {"approach_angle": "8 deg"}}, control={"momentum_budget": 0})
    plan = design(scenario, _first(scenario)).plan
    assert plan.feasible and plan.time == 0.0 and plan.budget == 0.0 and "no profile" in plan.reason
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
    assert type(plan.momentum) is float
    spun = _scenario(initial={"target": {"spin": "20 deg/s"}}, control={"momentum_budget": 0},
                     simulation={"duration": 12.0})  # fmt: skip
    short = design(spun, _first(spun)).plan  # 6.11 * 0.349 = 2.13 N*m*s: 2.1 s at 1 N*m, 12 - 10 - t_c left
    assert not short.feasible and "the wheels need at least 2.13 s at their whole 1 N*m" in short.reason


def test_a_run_says_whether_its_profile_flew():
    """The profile engages at the first spring-sensed force above control.contact_threshold; a light target
    arriving slowly (0.05 m/s: about 2.3 N on the axial spring) never presses a set 6 N, and its plan is
    then not flown, where rule F's threshold (half its first impact) engages it: the metadata says which."""
    budget = {"momentum_budget": 0.65}  # set: flown although a 3 s run leaves no room for its plan
    approach = {"target": {"speed": 0.05, "approach_angle": "8 deg"}}
    slow = {"target": {"mass": 40.0, "inertia": 2.0}, "initial": approach}
    for threshold, engaged in (({"contact_threshold": "6 N"}, False), ({}, True)):
        scenario = _scenario(control=budget | threshold, **slow)
        result = simulate(scenario, "allocated", duration=3.0, progress=False)
        assert result.metadata["design"]["plan"]["time"] > 0.5  # a profile planned
        flown = result.metadata["profile"]
        peak = float(np.max(result.channels["contact_force"]))
        assert flown["engaged"] is engaged and (flown["contact"] is None) is (not engaged), (flown, peak)
    assert "profile" not in simulate(_scenario(), "combined", duration=0.01, progress=False).metadata


def test_a_plan_that_fails_its_checks_is_not_flown():
    """Rule P: where the plan says it cannot (here the friction), the rules fly no profile (the paper's
    reference); a budget the scenario sets is flown as set, whatever its plan says."""
    scenario = _scenario(initial={"target": {"approach_angle": "15 deg"}}, contact={"friction": 0.2})
    made = design(scenario, _first(scenario))
    assert not made.plan.feasible and not made.plan.flown and made.settings["momentum_budget"] == 0.0
    assert made.plan.reason.endswith("not flown: the paper's reference instead") and made.plan.time > 0
    fits = _scenario(initial={"target": {"approach_angle": "8 deg"}})
    assert design(fits, _first(fits)).plan.flown
    set_budget = _scenario(initial={"target": {"approach_angle": "15 deg"}}, contact={"friction": 0.2},
                           control={"momentum_budget": 0.65})  # fmt: skip
    kept = design(set_budget, _first(set_budget))
    assert not kept.plan.feasible and kept.plan.flown and kept.settings["momentum_budget"] == 0.65
    result = simulate(scenario, "allocated", duration=0.05, progress=False)
    assert result.metadata["design"]["plan"]["flown"] is False and "profile" not in result.metadata


def test_the_plan_says_when_the_friction_is_too_low():
    scenario = _scenario(initial={"target": {"approach_angle": "15 deg"}}, contact={"friction": 0.2})
    plan = design(scenario, _first(scenario)).plan
    assert not plan.feasible and "friction 0.2 below the approach's slope" in plan.reason


def test_set_keys_are_kept_and_the_rules_can_be_switched_off():
    scenario = _scenario(control={"joint_filter": "5 ms", "base_kp": [2, 2, 2], "contact_twist": False},
                         sensing={"joint_angles": {"white": "0.005 deg"}})  # fmt: skip
    designed, made = designed_scenario(scenario, _first(scenario))
    assert made is not None and "joint_filter" not in made.settings and "base_kp" not in made.settings
    assert designed.control.contact_twist is False  # set to what is also the others' default: kept
    assert designed.control.joint_filter == 0.005 and designed.control.base_kp == (2.0, 2.0, 2.0)
    assert designed.control.base_kd == made.settings["base_kd"]  # the unset one derived
    off = _scenario(control={"design_rules": False})
    assert designed_scenario(off, _first(off)) == (off, None)
    unlimited = scenario_from_dict({})
    kept, ideal = designed_scenario(unlimited, _first(unlimited))
    assert ideal is not None and "base_kp" not in ideal.settings and ideal.settings["momentum_budget"] == 0.0
    assert kept.control.base_kp == unlimited.control.base_kp  # the paper's gains: the ideal ceiling


def test_a_run_records_its_design_and_flies_it():
    scenario = _scenario(sensing={"joint_angles": {"white": "0.005 deg"}})
    result = simulate(scenario, "allocated", duration=0.2, progress=False)
    recorded = result.metadata["design"]
    assert recorded["settings"]["joint_filter"] == pytest.approx(0.02)
    # the plan is checked against the run's own duration (0.2 s), not the scenario's 40 s
    assert not recorded["plan"]["feasible"] and "the run leaves 0 s" in recorded["plan"]["reason"]
    controller = simulate(scenario, make_controller("allocated"), duration=0.01, progress=False).controller
    assert controller.estimator.joint_filter == pytest.approx(0.02)
    assert np.allclose(controller.base.kp, recorded["settings"]["base_kp"])
    assert "design" not in simulate(scenario, "combined", duration=0.01, progress=False).metadata


def test_the_contact_floor_is_half_the_planned_push_above_the_spring_noise():
    """Rule L by hand: P_d = m_t v_n / T (the uniform deceleration of the plan), the floor P_d / 2; no lower
    than 3 sigma of the spring-sensed force, no higher than a tenth of contact_threshold; the tenth without
    a profile."""
    scenario = _scenario(initial={"target": {"approach_angle": "12 deg", "speed": "0.15 m/s"}})
    first = _first(scenario)
    made = design(scenario, first)
    v_n = -first.target_twist[0]  # the paper's arm points its tool along +x at the start
    push = 115.0 * v_n / made.plan.time
    # P_d / 2, no higher than the tenth of rule F's threshold (half the first impact, 3.46 N here)
    expected = min(push / 2, 0.1 * _impact(scenario) / 2)
    assert 0.05 < push / 2 < 0.5 and made.settings["contact_floor"] == pytest.approx(expected, rel=1e-9)
    assert made.rules["contact_floor"].startswith("L:")
    # the spring sensors' noise: 3 * hypot(500 N/m * 0.3 mm, 5 N*s/m * 4 mm/s) = 0.454 N, above P_d / 2
    noisy = _scenario(initial={"target": {"approach_angle": "12 deg", "speed": "0.15 m/s"}},
                      sensing={"spring_offsets": {"white": ["0.3 mm", 0.0]},
                               "spring_rates": {"white": ["4 mm/s", 0.0]}})  # fmt: skip
    floor = design(noisy, _first(noisy)).settings["contact_floor"]
    noise = math.hypot(500 * 3e-4, 5 * 4e-3)
    # rule F's threshold for that approach, half its first impact, bounds it by its tenth (since rule F the
    # tenth binds wherever the plan is shorter than m_t / (0.1 sqrt(s_as m_p)), 24 s for 115 kg)
    assert floor == pytest.approx(min(max(3 * noise, push / 2), 0.1 * _impact(noisy) / 2), rel=1e-9)
    # a short plan pushes more than a newton: the tenth of rule F's threshold bounds it
    short = _scenario(initial={"target": {"approach_angle": "3 deg", "speed": "0.2 m/s"}})
    assert design(short, _first(short)).settings["contact_floor"] == pytest.approx(0.1 * _impact(short) / 2)
    # set, the threshold's tenth is the set one's; without a plan the tenth, of rule F's threshold
    kept = _scenario(initial={"target": {"approach_angle": "3 deg", "speed": "0.2 m/s"}},
                     control={"contact_threshold": "8 N"})  # fmt: skip
    assert design(kept, _first(kept)).settings["contact_floor"] == pytest.approx(0.8)
    unlimited = scenario_from_dict({})
    assert design(unlimited, _first(unlimited)).settings["contact_floor"] == pytest.approx(
        0.1 * _impact(unlimited) / 2, rel=1e-9
    )


def _impact(scenario) -> float:
    """The first impact's force on the axial spring by hand, v_n sqrt(s_as m_p) (rule F): the paper's arm
    points its tool along +x at the start, so v_n is the target's measured speed along -x."""
    ee = scenario.chaser.end_effector
    return -_first(scenario).target_twist[0] * math.sqrt(500.0 * (ee.plate.mass + ee.slider.mass))


@pytest.mark.parametrize(("speed", "bound"), [(0.05, None), (0.08, None), (0.25, "paper")])
def test_rule_f_first_contact_is_half_the_first_impact(speed, bound):
    """Rule F by hand: half of v_n sqrt(s_as m_p) (about 2.3 N at 0.05 m/s: the paper's 5 N is never
    reached there), at most the paper's 5 N; at least six sigmas of the springs' force error."""
    scenario = _scenario(initial={"target": {"speed": speed}})
    got = design(scenario, _first(scenario)).settings["contact_threshold"]
    assert got == pytest.approx(5.0 if bound else _impact(scenario) / 2, rel=1e-9)
    spring = {"spring_offsets": {"white": ["0.5 mm", 0.0]}}  # 6 sigma = 1.5 N, above 0.05 m/s's half impact
    noisy = _scenario(initial={"target": {"speed": speed}}, sensing=spring)
    assert design(noisy, _first(noisy)).settings["contact_threshold"] == pytest.approx(
        min(5.0, max(_impact(noisy) / 2, 6 * 500 * 5e-4)), rel=1e-9
    )
    given = _scenario(initial={"target": {"speed": speed}}, control={"contact_threshold": "3 N"})
    kept, made = designed_scenario(given, _first(scenario))
    assert kept.control.contact_threshold == 3.0 and made is not None
    assert "contact_threshold" not in made.settings


def test_rule_f_first_impact_is_the_engines():
    """The first impact's spring force that rule F reads, v_n sqrt(s_as m_p), against the engine: the peak
    of the axial spring's force (from the slider's true offset and rate) in the 0.4 s after the first
    contact, on the paper's chaser for a light and a heavy target at two speeds: within 20 % of it (the
    sixth grid's runs gave 0.96 to 1.17 times)."""
    for mass, speed in ((60.0, 0.06), (220.0, 0.06), (60.0, 0.2), (220.0, 0.2)):
        target = {"mass": mass, "inertia": mass * 0.053}
        scenario = _scenario(target=target, initial={"target": {"speed": speed}})
        result = simulate(scenario, "allocated", duration=1.2, progress=False)
        ee = scenario.chaser.end_effector
        xs, rate = np.asarray(result.channels["q"])[:, -2], np.asarray(result.channels["qd"])[:, -2]
        spring = -(ee.axial_spring.stiffness * xs + ee.axial_spring.damping * rate)
        touch = int(np.argmax(np.asarray(result.channels["contact_force"]) > 1e-6))
        peak = float(spring[touch : touch + 400].max())
        assert peak == pytest.approx(_impact(scenario), rel=0.2), (mass, speed, peak, _impact(scenario))


def test_eq25_threshold_clears_three_sigma_of_the_filtered_navigation_error():
    """Rule E by hand: 3 sigma of the target twist's error after rule V's filter T_v, the larger of the
    linear axes' and the spin's, no lower than the paper's 1 cm/s; a set threshold is kept."""
    markov = _scenario(sensing={"target_twist": {"rate": "5 Hz", "markov": ["6 mm/s", "4 mm/s", 0.001],
                                                 "markov_time": "3 s"}})  # fmt: skip
    got = design(markov, _first(markov)).settings
    assert got["relative_twist_filter"] == pytest.approx(0.4)  # two updates at 5 Hz (rule V)
    assert got["eps"] == pytest.approx(3 * 0.006 * math.sqrt(3.0 / 3.4), rel=1e-12)
    # white noise held for 0.1 s through T_v = 0.2 s, and a bias, in quadrature
    white = _scenario(sensing={"target_twist": {"rate": "10 Hz", "white": ["8 mm/s", "1 mm/s", 0.0],
                                                "bias": ["3 mm/s", 0.0, 0.0]}})  # fmt: skip
    expected = 3 * math.sqrt(0.008**2 * 0.1 / 0.5 + 0.003**2)
    assert design(white, _first(white)).settings["eps"] == pytest.approx(expected, rel=1e-12)
    # a spin error above the linear ones sets it (in rad/s: Eq. 25's one threshold serves both)
    spin = _scenario(sensing={"target_twist": {"markov": [0.0, 0.0, 0.01], "markov_time": "2 s"}})
    made = design(spin, _first(spin)).settings
    assert made["eps"] == pytest.approx(3 * 0.01 * math.sqrt(2 / (2 + made["relative_twist_filter"])))
    quiet = _scenario(sensing={"target_twist": {"markov": ["1 mm/s", "1 mm/s", 0.0]}})
    assert design(quiet, _first(quiet)).settings["eps"] == pytest.approx(0.01)  # the paper's, not lower
    ideal = _scenario()
    assert design(ideal, _first(ideal)).settings["eps"] == pytest.approx(0.01)
    kept, made = designed_scenario(_scenario(control={"eps": "2 cm/s"}, sensing=markov.sensing.model_dump()),
                                   _first(markov))  # fmt: skip
    assert kept.control.eps == pytest.approx(0.02) and made is not None and "eps" not in made.settings


def _closed_form_reach(scenario, dyn, q0, travel, steps=4000):
    """The share of a straight path of the face (its angle held) that the paper's 3-link arm follows on
    the elbow branch it starts on, within Eq. 26's angle limits: the two-link inverse kinematics of the
    wrist in closed form, joint 3 from the face's angle, each continued without wrapping. Independent of
    design.follows (no Jacobian, no iteration); the forward kinematics only gives the tool's length."""
    chaser = scenario.chaser
    l1, l2, l3 = (link.length for link in chaser.links)
    tool = dyn.ee_pose(np.zeros(8))[0] - chaser.base.mount - l1 - l2  # joint 3 to the face's centre
    lo, hi = (np.array(side) for side in zip(*scenario.control.joint_angle_limits, strict=True))
    start = dyn.ee_pose(q0)
    sign, previous = np.sign(q0[4]), q0[3:6]
    for k in range(1, steps + 1):
        s = k / steps
        x, y, phi = start[0] + travel[0] * s, start[1] + travel[1] * s, start[2]
        wx, wy = x - tool * math.cos(phi) - chaser.base.mount, y - tool * math.sin(phi)
        c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if abs(c2) > 1:
            return s
        t2 = sign * math.acos(c2)
        t1 = math.atan2(wy, wx) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
        angles = np.array([t1, t2, phi - t1 - t2])
        angles = previous + (angles - previous + math.pi) % (2 * math.pi) - math.pi  # continued
        if (angles < lo).any() or (angles > hi).any():
            return s
        previous = angles
    return 1.0


@pytest.mark.parametrize("travel", [(-0.8, 0.0), (-2.5, 0.0), (-2.0, -0.6), (-1.2, 0.9), (0.5, 0.3)])
def test_the_plan_checks_the_arms_path_against_the_closed_form(travel):
    """Rule P's reach (design.follows) against the paper's arm in closed form: the share of the path
    followed to within one of its 40 steps, and the whole path where the closed form follows it all."""
    from spacecapture.control.design import PATH_STEPS, follows
    from spacecapture.model import controller_model

    scenario = _scenario()
    dyn, q0 = controller_model(scenario), _first(scenario).q
    share, why = follows(scenario, dyn, q0, np.array(travel), 0.0)
    expected = _closed_form_reach(scenario, dyn, q0, np.array(travel))
    if expected == 1.0:
        assert share == 1.0 and why == "the arm follows the whole path"
    else:
        assert expected - 1.0 / PATH_STEPS <= share < expected, (share, expected, why)
        assert "angle limit" in why or "no arm pose" in why


def test_the_plan_checks_the_joint_rates_the_path_asks():
    """The face's speed along the path within Eq. 26's rate limit: the joint rates ``J^-1 v`` at the
    start, worked here through the arm's Jacobian, just below the limit pass, just above fail at once."""
    from spacecapture.control.design import follows
    from spacecapture.model import controller_model

    scenario = _scenario()
    dyn, q0 = controller_model(scenario), _first(scenario).q
    travel = np.array([-0.05, 0.0])  # short: the Jacobian barely changes along it
    rates = np.linalg.solve(dyn.ee_jacobian(q0)[:, 3:6], np.array([-1.0, 0.0, 0.0]))
    limit_speed = scenario.control.joint_rate_limit / np.abs(rates).max()  # the face's speed at the limit
    assert follows(scenario, dyn, q0, travel, 0.9 * limit_speed)[0] == 1.0
    share, why = follows(scenario, dyn, q0, travel, 1.1 * limit_speed)
    assert share == 0.0 and "rate limit" in why


def test_a_plan_the_arm_cannot_follow_is_shortened_or_said_impossible():
    """A long plan (a heavy target, a wide approach) the arm cannot follow at 0.65 of the wheels: the
    budget raised toward the 0.75 the hold leaves so that it may; beyond it, toward the whole wheel, the
    plan then infeasible (the hold's share spent); where even that is too long the plan says why, with
    the share it follows."""
    wide = _scenario(initial={"target": {"approach_angle": "11 deg", "speed": 0.17}})
    plan = design(wide, _first(wide)).plan
    assert plan.feasible and 0.66 < plan.budget < 0.75  # the whole run's room fits 0.65: raised for the arm
    kept = _scenario(initial={"target": {"approach_angle": "11 deg", "speed": 0.17}},
                     control={"momentum_budget": 0.65})  # fmt: skip
    fixed = design(kept, _first(kept)).plan  # a budget the scenario sets is flown as it is, and checked
    assert not fixed.feasible and fixed.budget == 0.65 and "the arm follows" in fixed.reason
    heavy = _scenario(target={"mass": 207.0, "inertia": 11.0},
                      initial={"target": {"approach_angle": "12 deg", "speed": 0.2}})  # fmt: skip
    plan = design(heavy, _first(heavy)).plan
    assert not plan.feasible and plan.budget == 1.0  # the whole wheel, and still beyond the arm
    assert "the arm follows 1." in plan.reason and "at 1.00 of the wheels (joint 3 beyond" in plan.reason
    # beyond the 0.75 the hold leaves, less than the whole: the arm follows all of it, the hold pays
    faster = _scenario(initial={"target": {"approach_angle": "10 deg", "speed": 0.2}})
    plan = design(faster, _first(faster)).plan
    assert not plan.feasible and 0.75 < plan.budget < 1.0 and "m of the" not in plan.reason
    assert f"the arm follows the path only at {plan.budget:.2f} of the wheels, beyond the 0.75" in plan.reason


# --- rule H in 3-D: the spatial allocated ---------------------------------------------------------------

#: A constructed spacecraft: a box of its own on each axis, a single link (the by-hand answers need only H's
#: diagonal, given below, and the totals of its masses).
SPATIAL_BOX = {"base_force": [20.0, 30.0, 40.0], "base_torque": [1.0, 2.0, 0.5], "joint_torque": 100.0}


def _spatial(actuators=SPATIAL_BOX, sensing=None, requirements=None):
    from spacecapture.scenario.files import spatial_scenario_from_dict

    link = {"mass": 10, "length": 0.5, "inertia": [0.01, 0.2, 0.2], "axis": [0, 1, 0]}
    chaser = {"dimension": "spatial", "actuators": actuators, "links": [link]}
    data = {"chaser": chaser, "sensing": sensing or {}, "requirements": requirements or {}}
    return spatial_scenario_from_dict(data)


def _spatial_first(scenario):
    from spacecapture.control.spatial import SpatialMeasurement
    from spacecapture.plant.spatial_scene import SpatialLayout, build_spatial_scene

    initial = build_spatial_scene(scenario).initial
    return SpatialMeasurement(np.r_[0.0, initial.qpos, initial.qvel], SpatialLayout(1))


#: H's base diagonal by hand [kg, kg, kg, kg m^2, kg m^2, kg m^2], and requirement (c)'s (5 cm, 1 deg).
H_DIAGONAL = np.array([400.0, 400.0, 400.0, 50.0, 40.0, 30.0])
CUBE = np.array([0.05] * 3 + [math.radians(1.0)] * 3) / math.sqrt(3)


def _hold_3d(sensing=None, actuators=None, requirements=NO_TAP):
    from spacecapture.control.design import spatial_hold
    from spacecapture.control.spatial import SpatialSettings

    H = np.diag([*H_DIAGONAL, 7.0])  # the joint's entry is not the base's
    box = SPATIAL_BOX if actuators is None else actuators
    scenario = _spatial(box, sensing=sensing, requirements=requirements)
    paper = SpatialSettings.from_scenario(scenario)
    gains = spatial_hold(scenario, H, (paper.base_kp, paper.base_kd))
    assert gains is not None
    return np.array(gains[0]), np.array(gains[1])


def test_the_spatial_hold_asks_each_axis_whole_bound_at_half_its_cube():
    kp, kd = _hold_3d()
    # x: 400 w^2 (0.05 / sqrt 3) / 2 = 20 N: w^2 = 40 sqrt 3 / (400 * 0.05) = 3.4641; about z 2 * 0.5 / (30 e)
    bound = np.array([20.0, 30.0, 40.0, 1.0, 2.0, 0.5])
    assert kp[0] == pytest.approx(2 * math.sqrt(3), rel=1e-12)
    assert kp == pytest.approx(2 * bound / (H_DIAGONAL * CUBE), rel=1e-12)
    assert kd == pytest.approx(2 * np.sqrt(kp), rel=1e-12)  # critically damped


def test_the_spatial_hold_takes_a_tenth_for_the_navigation_and_is_slower_than_its_drift():
    # white 2 cm on y's position, 1 cm/s on z's rate, 1 mm Gauss-Markov over 10 s on x
    sensing = {"base_pose": {"white": [0.0, 0.02, 0.0, 0.0, 0.0, 0.0], "markov": [0.001, 0, 0, 0, 0, 0],
                             "markov_time": "10 s"},
               "base_twist": {"white": [0.0, 0.0, 0.01, 0.0, 0.0, 0.0]}}  # fmt: skip
    kp, kd = _hold_3d(sensing)
    plain_kp, plain_kd = _hold_3d()
    assert kp[1] == pytest.approx(0.1 * 30.0 / (400.0 * 0.02), rel=1e-12) and kp[1] < plain_kp[1]
    assert kd[2] == pytest.approx(0.1 * 40.0 / (400.0 * 0.01), rel=1e-12) and kd[2] < plain_kd[2]
    assert kd[0] == plain_kd[0] and kp[0] == pytest.approx(kd[0] / (2 * 10.0), rel=1e-12)
    assert (kp[3:] == plain_kp[3:]).all() and (kd[3:] == plain_kd[3:]).all()  # no error on the attitude


def test_the_spatial_allocated_flies_rule_h_from_its_model_and_the_others_the_papers_gains():
    from spacecapture.control.design import spatial_hold
    from spacecapture.control.spatial import SPATIAL_STRATEGIES, SpatialSettings

    scenario = _spatial()
    first = _spatial_first(scenario)
    law = SPATIAL_STRATEGIES["allocated"]()
    law.reset(scenario, first)
    H = law.dyn.terms(first.qpos, first.qvel)[0]
    ee = scenario.chaser.end_effector
    total = scenario.chaser.base.mass + 10.0 + ee.housing.mass + ee.slider.mass + ee.plate.mass
    assert np.diag(H)[:3] == pytest.approx([total] * 3, rel=1e-12)  # the locked chaser's mass on each axis
    paper = SpatialSettings.from_scenario(scenario)
    kp, kd = spatial_hold(scenario, H, (paper.base_kp, paper.base_kd))
    assert (law.base.kp == kp).all() and (law.base.kd == kd).all()
    assert law.result_metadata()["design"]["settings"] == {"base_kp": list(kp), "base_kd": list(kd)}
    paper = SpatialSettings.from_scenario(scenario)
    combined = SPATIAL_STRATEGIES["combined"]()
    combined.reset(scenario, first)
    assert (combined.base.kp == paper.base_kp).all() and "design" not in combined.result_metadata()


def test_the_spatial_allocated_without_a_bounded_base_keeps_the_papers_gains():
    from spacecapture.control.spatial import SPATIAL_STRATEGIES, SpatialSettings

    scenario = _spatial({})
    law = SPATIAL_STRATEGIES["allocated"]()
    law.reset(scenario, _spatial_first(scenario))
    paper = SpatialSettings.from_scenario(scenario)
    assert (law.base.kp == paper.base_kp).all() and (law.base.kd == paper.base_kd).all()
    assert "design" not in law.result_metadata()


@pytest.mark.parametrize("bounded", ["base_force", "base_torque"])
def test_the_spatial_hold_takes_the_rule_on_the_bounded_axes_and_the_papers_on_the_others(bounded):
    """Each axis on its own bound: a box of thrusters without a bound on the wheels (or the reverse) gets
    rule H on its bounded axes and the paper's gains on the others (before, either bound missing left the
    paper's gains on all six)."""
    from spacecapture.control.spatial import SpatialSettings

    actuators = {bounded: SPATIAL_BOX[bounded]}
    kp, kd = _hold_3d(actuators=actuators)
    box_kp, box_kd = _hold_3d()
    paper = SpatialSettings.from_scenario(_spatial(actuators))
    rule = slice(0, 3) if bounded == "base_force" else slice(3, 6)
    other = slice(3, 6) if bounded == "base_force" else slice(0, 3)
    assert (kp[rule] == box_kp[rule]).all() and (kd[rule] == box_kd[rule]).all()
    assert (kp[other] == paper.base_kp[other]).all() and (kd[other] == paper.base_kd[other]).all()


def test_an_unlimited_hold_is_still_slower_than_a_correlated_navigation_error():
    """Rule H's correlation pole is the navigation's, not the actuators': on unlimited actuators the paper's
    gains stand but kp <= kd / (2 tau) where the base pose's error is Gauss-Markov (5 mm over 10 s: the
    paper's 5000 N/m against 1000 N*s/m is a pole at 5 1/s, a hundred times the error's 0.05 1/s), in
    the plane and in 3-D; the axes without a correlated error keep the paper's kp."""
    from spacecapture.control.spatial import SPATIAL_STRATEGIES, SpatialSettings

    sensing = {"base_pose": {"markov": ["5 mm", "5 mm", 0.0], "markov_time": "10 s"}}
    planar = scenario_from_dict({"sensing": sensing, "requirements": NO_TAP})
    got = design(planar, _first(planar)).settings
    paper_kp, paper_kd = planar.control.base_kp, planar.control.base_kd
    assert got["base_kd"] == pytest.approx(paper_kd, rel=1e-12)
    assert got["base_kp"][:2] == pytest.approx([paper_kd[0] / 20.0] * 2, rel=1e-12)
    assert got["base_kp"][2] == paper_kp[2] and got["base_kp"][0] < paper_kp[0] / 50
    correlated = {"markov": [0.005, 0.005, 0.005, 0, 0, 0], "markov_time": "10 s"}
    spatial = _spatial({}, sensing={"base_pose": correlated}, requirements=NO_TAP)
    law = SPATIAL_STRATEGIES["allocated"]()
    law.reset(spatial, _spatial_first(spatial))
    paper = SpatialSettings.from_scenario(spatial)
    assert (law.base.kd == paper.base_kd).all() and (law.base.kp[3:] == paper.base_kp[3:]).all()
    assert law.base.kp[:3] == pytest.approx(paper.base_kd[:3] / 20.0, rel=1e-12)


def _pole_by_hand(touch, markov=0.0, tau=1.0, white=0.0, walk=0.0):
    """Rule D's pole worked by hand where one error model is alone: 9 p^2 s^2 / (1 + p tau) = v^2 (a
    quadratic in p), 3 p s = v, 9 s_rw^2 p / 2 = v^2."""
    if markov:
        a, b, c = 9 * markov**2, -(touch**2) * tau, -(touch**2)
        return (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return touch / (3 * white) if white else 2 * touch**2 / (9 * walk**2)


def test_rule_d_touch_speed_is_the_taps_force_at_the_requirement():
    from spacecapture.control.design import touch_speed

    scenario = _scenario(requirements={"contact_force": "0.3 N"}, contact={"stiffness": 4e4, "damping": 200})
    ee = scenario.chaser.end_effector
    by_hand = 0.3 / (200 + math.sqrt(4e4 * (ee.plate.mass + ee.slider.mass)))
    assert touch_speed(scenario) == pytest.approx(by_hand, rel=1e-12)


@pytest.mark.parametrize("error", [{"markov": [0.005, 0, 0], "markov_time": "10 s"},
                                   {"markov": [0.002, 0, 0], "markov_time": "2 s"},
                                   {"white": [0.003, 0, 0]}, {"random_walk": [1e-4, 0, 0]}])  # fmt: skip
def test_rule_d_pole_is_the_largest_whose_drift_stays_three_sigmas_under_the_touch(error):
    from spacecapture.control.design import drift_pole

    scenario = _scenario(sensing={"base_pose": error})
    touch = 1e-4
    got = drift_pole(scenario.sensing, 0, 3, touch)
    markov, white, walk = (error.get(k, [0.0])[0] for k in ("markov", "white", "random_walk"))
    tau = scenario.sensing.base_pose.markov_time
    assert got == pytest.approx(_pole_by_hand(touch, markov, tau, white, walk), rel=1e-9)
    assert drift_pole(scenario.sensing, 1, 3, touch) == math.inf  # no error on y: no cap


def test_rule_d_drift_speed_is_the_filtered_errors_as_simulated():
    """The variance rule D bounds, p^2 s^2 / (1 + p tau) for a Gauss-Markov error through the hold's slow
    pole p / (s + p), against the first-order filter simulated on 400 sampled realizations of the error
    (an independent check of the formula: its closed form shares nothing with the sampling)."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(7)
    sigma, tau, p, dt, steps = 0.005, 10.0, 0.05, 0.01, 40000
    phi = math.exp(-dt / tau)
    error = lfilter([math.sqrt(1 - phi * phi) * sigma], [1, -phi], rng.standard_normal((400, steps)), axis=1)
    error += sigma * rng.standard_normal((400, 1)) * phi ** np.arange(1, steps + 1)  # stationary from t = 0
    follow = lfilter([1 - math.exp(-p * dt)], [1, -math.exp(-p * dt)], error, axis=1)
    speed = p * (error[:, steps // 2 :] - follow[:, steps // 2 :])
    assert float(speed.std()) == pytest.approx(p * sigma / math.sqrt(1 + p * tau), rel=0.03)


def test_rule_d_slows_the_hold_on_the_position_axes_only():
    """The realistic base pose error (5 mm Gauss-Markov over 10 s on x and y, a star tracker's on the
    angle): kp = kd p on x and y with p the pole worked by hand at the tap's speed; the angle keeps rule H's
    authority gain (rule D is the plate's drift against the target, a translation)."""
    from spacecapture.control.design import touch_speed

    sensing = {"base_pose": {"markov": ["5 mm", "5 mm", "0.01 deg"], "markov_time": "10 s"}}
    scenario = _scenario(sensing=sensing)
    got = design(scenario, _first(scenario)).settings
    free = design(_scenario(sensing=sensing, requirements=NO_TAP), _first(scenario)).settings
    p = _pole_by_hand(touch_speed(scenario), 0.005, 10.0)
    assert got["base_kd"] == free["base_kd"]
    assert got["base_kp"][:2] == pytest.approx([got["base_kd"][0] * p] * 2, rel=1e-9)
    assert got["base_kp"][0] < free["base_kp"][0] / 2 and got["base_kp"][2] == free["base_kp"][2]
    kp, kd = _hold_3d({"base_pose": {"markov": [0.005] * 3 + [1e-4] * 3, "markov_time": "10 s"}},
                      requirements=None)  # fmt: skip
    plain_kp, _ = _hold_3d({"base_pose": {"markov": [0.005] * 3 + [1e-4] * 3, "markov_time": "10 s"}})
    spatial_touch = touch_speed(_spatial())
    assert kp[:3] == pytest.approx(kd[:3] * _pole_by_hand(spatial_touch, 0.005, 10.0), rel=1e-9)
    assert (kp[3:] == plain_kp[3:]).all()
