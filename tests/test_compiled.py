"""The compiled control law agrees with the readable Python reference: on every sample of 40 s captures,
and on random states near the joint limits (the braking branch of Eq. 26) for N = 2, 3, 4.

The reference is written with NumPy's products and solves, the compiled law with loops in index order, so
the two round differently: from the same state, each output of a sample agrees to ``SAMPLE_TOLERANCE``
of its scale (max(1, |value|)). Along a capture both start each sample from the reference's state (the
compiled law's state buffer is set from it), so the comparison is of the law at every state the capture
visits, not of two integrations whose rounding drifts apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacecapture import Measurement, load_scenario, simulate
from spacecapture.buffers import IMPEDANCE_STATE
from spacecapture.control import make_controller
from spacecapture.control.compiled import _state_of
from spacecapture.control.strategies import ImpedanceCapture
from spacecapture.layout import ChainLayout
from spacecapture.native import find_compiler

from .helpers import scenario_with_links

#: Agreement of one sample's outputs from the same state, relative to each output's scale (max(1, |x|)),
#: in units of what rounding allows: machine epsilon times the condition number of the damped solve of the
#: inverse kinematics, ``J J^T + mu^2 I`` (mu^2 = 1e-6; about 1e3 for the paper's arm, up to 1e9 for a
#: 2-link arm, whose 3 x 3 J J^T has rank 2). Measured: at most 680 along the captures, 0.07 near the
#: limits.
SAMPLE_TOLERANCE = 1e4
#: Agreement of the controller's state after 0.5 s run by either path (the rounding drifts apart).
STATE_TOLERANCE = 1e-9


def _measurements(result, n_links: int, k_ctrl: int) -> list[Measurement]:
    states = np.column_stack([result.t, result["q"], result["target_pose"], result["qd"],
                              result["target_twist"]])  # fmt: skip
    layout = ChainLayout(n_links)
    return [Measurement(states[k], layout) for k in range(0, len(states) - 1, k_ctrl)]


def _pair(strategy: str, scenario, first: Measurement) -> tuple[ImpedanceCapture, ImpedanceCapture]:
    python, compiled = make_controller(strategy), make_controller(strategy)
    assert isinstance(python, ImpedanceCapture) and isinstance(compiled, ImpedanceCapture)
    python.compiled, compiled.compiled = False, True
    python.reset(scenario, first)
    compiled.reset(scenario, first)
    if compiled._law is None and find_compiler() is None:
        pytest.skip("no C compiler here: only the Python reference exists")
    assert compiled._law is not None, "a C compiler is here, but the compiled law is not available"
    return python, compiled


def _conditioning(python: ImpedanceCapture, m: Measurement) -> float:
    """The condition number of the damped solve of the inverse kinematics at ``m``: ``J J^T + mu^2 I``."""
    _, _, J, Jg = python.dyn.terms(m.q, m.qd)
    jac = Jg if python.jacobian == "generalized" else J[:, python.layout.joints]
    return float(np.linalg.cond(jac @ jac.T + 1e-6 * np.eye(3)))


def _worst(python: ImpedanceCapture, compiled: ImpedanceCapture, m: Measurement) -> float:
    """The largest difference of one sample's outputs, both laws starting from the reference's state,
    relative to each output's scale and to what rounding allows: machine epsilon times the condition
    number of the inverse kinematics' solve."""
    assert compiled._law is not None
    compiled._law.state[:] = IMPEDANCE_STATE.pack(python.layout.n_links, _state_of(python))
    allowed = np.finfo(float).eps * _conditioning(python, m)
    a, b = python(m.t, m), compiled(m.t, m)
    worst = 0.0
    pairs = [(a.base_wrench, b.base_wrench), (a.joint_torques, b.joint_torques)]
    pairs += [(python.ee_ref, compiled.ee_ref), (python.joint_acceleration, compiled.joint_acceleration)]
    for x, y in pairs:
        scale = max(1.0, float(np.abs(x).max()))
        worst = max(worst, float(np.abs(x - y).max()) / scale / allowed)
    return worst


@pytest.mark.slow
@pytest.mark.parametrize(
    ("n_links", "strategy"),
    [(3, "combined"), (3, "independent"), (3, "fixed_base"), (3, "combined_jm"), (3, "combined_eq14"),
     (2, "combined"), (4, "combined")],
)  # fmt: skip
def test_compiled_law_agrees_with_the_python_reference_on_every_sample(n_links, strategy):
    scenario = load_scenario() if n_links == 3 else scenario_with_links(n_links)
    # the states of the run are only the laws' inputs: the loop that produced them does not matter
    result = simulate(scenario, strategy, duration=40.0, progress=False)
    k_ctrl = scenario.simulation.steps_per(scenario.simulation.control_period, "control_period")
    samples = _measurements(result, n_links, k_ctrl)
    python, compiled = _pair(strategy, scenario, samples[0])
    worst = max(_worst(python, compiled, m) for m in samples)
    assert worst <= SAMPLE_TOLERANCE, worst
    # every sample of the run: the whole 40 s, or up to where it diverged (independent, at about 1 s)
    assert len(samples) == 40_000 or result.status.value == "diverged"


def _near_limits(rng: np.random.Generator, scenario, t: float) -> Measurement:
    """A random state whose joint angles lie within the braking distance of their limits."""
    layout = ChainLayout(scenario.chaser.n_links)
    nq = layout.n + 3
    state = np.zeros(1 + 2 * nq)
    state[0] = t
    lo, hi = np.array(scenario.control.joint_angle_limits).T
    side = rng.integers(0, 2, layout.n_links)
    angles = np.where(
        side, hi - rng.uniform(0, 0.3, layout.n_links), lo + rng.uniform(0, 0.3, layout.n_links)
    )
    qpos, qvel = state[1 : 1 + nq], state[1 + nq :]
    qpos[layout.base] = rng.uniform(-0.05, 0.05, 3)
    qpos[layout.joints] = angles
    qpos[layout.springs] = rng.uniform(-0.03, 0.0), rng.uniform(-0.1, 0.1)
    qpos[layout.target] = qpos[layout.base] + rng.uniform(-1, 1, 3)
    qvel[:] = rng.uniform(-0.5, 0.5, nq)
    return Measurement(state, layout)


@pytest.mark.parametrize("n_links", [2, 3, 4])
@pytest.mark.parametrize("strategy", ["combined", "fixed_base", "combined_eq14"])
def test_compiled_law_agrees_near_the_joint_limits(n_links, strategy):
    scenario = load_scenario() if n_links == 3 else scenario_with_links(n_links)
    rng = np.random.default_rng(n_links)
    braking = 0
    for trial in range(20):
        python, compiled = _pair(strategy, scenario, _near_limits(rng, scenario, 0.0))
        for k in range(5):
            cmd = python.joints
            room = min((cmd.hi - cmd.angles).min(), (cmd.angles - cmd.lo).min())
            w, a = cmd.rate_limit, cmd.accel_limit
            braking += room < w * (w + a * python.dt) / (2 * a)
            worst = _worst(python, compiled, _near_limits(rng, scenario, 1e-3 * (k + 1)))
            assert worst <= SAMPLE_TOLERANCE, (trial, k, worst)
    assert braking >= 50, f"only {braking} of 100 samples reached the braking branch"


def test_the_controller_state_after_a_run_is_the_same_whichever_path_ran_it():
    scenario = load_scenario()
    states = []
    for implementation in ("c", "python"):
        if implementation == "c" and find_compiler() is None:
            pytest.skip("no C compiler here")
        controller = make_controller("combined")
        simulate(scenario, controller, duration=0.5, progress=False, implementation=implementation)
        states.append({k: np.array(v) for k, v in _state_of(controller).items()})
        states[-1]["ee_ref"] = controller.ee_ref
    for key in states[0]:
        scale = max(1.0, float(np.abs(states[1][key]).max()))
        assert np.abs(states[0][key] - states[1][key]).max() <= STATE_TOLERANCE * scale, key
    assert not np.allclose(states[0]["angles"], load_scenario().initial.arm_angles), "the state moved"


def test_user_strategies_and_the_python_path_keep_working():
    controller = make_controller("combined")
    result = simulate(load_scenario(), controller, duration=0.5, progress=False, implementation="python")
    assert controller._law is None and result.success


def _estimating(scenario, **control):
    from spacecapture.scenario import scenario_from_dict

    data = scenario.model_dump(mode="json")
    data["control"].update(joint_filter=0.05, held_base_kinematics=True, **control)
    return scenario_from_dict(data)


@pytest.mark.parametrize("strategy", ["allocated", "combined"])
def test_compiled_law_agrees_with_the_reference_with_the_estimator_and_the_profile_on(strategy):
    """control.joint_filter, control.held_base_kinematics and the capture profile (an oblique approach, so
    that it engages at contact), on noisy measurements: the same outputs and the same state from the same
    state, sample by sample (the filter's and the profile's state are the law's)."""
    realistic = load_scenario("examples/realistic-scenario.toml").model_dump(mode="json")
    realistic["initial"]["target"]["approach_angle"] = math.radians(10)
    from spacecapture.scenario import scenario_from_dict

    scenario = _estimating(scenario_from_dict(realistic), momentum_budget=0.8)
    result = simulate(scenario, strategy, duration=1.5, progress=False, implementation="python")
    k_ctrl = scenario.simulation.steps_per(scenario.simulation.control_period, "control_period")
    states = np.column_stack([result.t, result["measured_q"], result["measured_target_pose"],
                              result["measured_qd"], result["measured_target_twist"]])  # fmt: skip
    layout = ChainLayout(3)
    samples = [Measurement(states[k], layout) for k in range(0, len(states) - 1, k_ctrl)]
    python, compiled = _pair(strategy, scenario, samples[0])
    assert max(_worst(python, compiled, m) for m in samples) <= SAMPLE_TOLERANCE
    assert compiled._law is not None
    views = IMPEDANCE_STATE.views(compiled._law.state, 3)
    np.testing.assert_allclose(views["joint_angles_f"], python.joint_estimate[0], rtol=0, atol=1e-15)
    assert python.profile.stage == views["stage"][0]
    if strategy == "allocated":  # engaged at contact (combined diverges before it on these actuators)
        assert python.profile.stage == 1.0
    np.testing.assert_allclose(views["travel"], python.profile.travel, rtol=1e-9)


def test_the_joint_filter_is_a_first_order_low_pass_and_the_held_base_the_pds_pose():
    from scipy.signal import lfilter

    scenario = _estimating(load_scenario())
    rng = np.random.default_rng(7)
    layout = ChainLayout(3)
    nq = layout.n + 3
    states = np.tile(np.zeros(1 + 2 * nq), (50, 1))
    states[:, 1 + layout.joints.start : 1 + layout.joints.stop] = rng.normal(0.5, 0.01, (50, 3))
    states[:, 1 + nq + layout.joints.start : 1 + nq + layout.joints.stop] = rng.normal(0, 0.01, (50, 3))
    states[:, 1:4] = rng.normal(0, 0.01, (50, 3))  # the base's navigation, noisy
    python = make_controller("allocated")
    python.compiled = False
    python.reset(scenario, Measurement(states[0], layout))
    held = python.base.pose_d.copy()
    seen = []
    for k in range(1, 50):
        q, qd = python._estimated(Measurement(states[k], layout))
        np.testing.assert_array_equal(q[layout.base], held)
        seen.append(np.concatenate([q[layout.joints], qd[layout.joints]]))
    dt = scenario.simulation.control_period
    alpha = dt / (0.05 + dt)
    x = np.column_stack([states[:, 1 + layout.joints.start : 1 + layout.joints.stop],
                         states[:, 1 + nq + layout.joints.start : 1 + nq + layout.joints.stop]])  # fmt: skip
    # y_k = y_{k-1} + alpha (x_k - y_{k-1}) from y_0 = x_0
    expected, _ = lfilter([alpha], [1, alpha - 1], x[1:], axis=0, zi=[(1 - alpha) * x[0]])
    np.testing.assert_allclose(np.array(seen), expected, rtol=1e-12, atol=1e-15)


def test_compiled_law_agrees_with_the_reference_on_the_contact_floor():
    """control.contact_floor (design rule L) with contact_twist: a 12 deg target held by a push below the
    first impact's tenth, so that the plate's twist and the profile's contact are read at the floor; the
    same outputs and profile state, sample by sample, and the profile still engaged where the tenth
    (0.5 N) would have read the held target as gone."""
    realistic = load_scenario("examples/realistic-scenario.toml").model_dump(mode="json")
    realistic["initial"]["target"]["approach_angle"] = math.radians(12)
    from spacecapture.scenario import scenario_from_dict

    scenario = _estimating(scenario_from_dict(realistic), momentum_budget=0.65, contact_twist=True,
                           contact_floor=0.3, relative_twist_filter=0.4)  # fmt: skip
    result = simulate(scenario, "allocated", duration=3.0, progress=False, implementation="python")
    k_ctrl = scenario.simulation.steps_per(scenario.simulation.control_period, "control_period")
    states = np.column_stack([result.t, result["measured_q"], result["measured_target_pose"],
                              result["measured_qd"], result["measured_target_twist"]])  # fmt: skip
    samples = [Measurement(states[k], ChainLayout(3)) for k in range(0, len(states) - 1, k_ctrl)]
    python, compiled = _pair("allocated", scenario, samples[0])
    assert python.profile.floor == 0.3
    assert max(_worst(python, compiled, m) for m in samples) <= SAMPLE_TOLERANCE
    assert compiled._law is not None
    views = IMPEDANCE_STATE.views(compiled._law.state, 3)
    assert python.profile.stage == views["stage"][0] == 1.0
    np.testing.assert_allclose(views["last_contact"], python.profile.last_contact, rtol=0, atol=1e-12)
    felt = np.hypot(*result["contact_force_sensor"].T)
    held = (felt > 0.3) & (felt < 0.5) & (result.t > 1.0)
    assert held.any()  # the floor, not the tenth, read these as in contact (100 of the 3001 samples)
