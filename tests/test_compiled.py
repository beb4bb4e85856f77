"""The compiled control law agrees with the readable Python reference: along 40 s captures (at every fifth
sample), and on random states near the joint limits (the braking branch of Eq. 26) for N = 2, 3, 4.

The reference is written with NumPy's products and solves, the compiled law with loops in index order, so
the two round differently: from the same state, each output of a sample agrees to ``SAMPLE_TOLERANCE``
of its scale (max(1, |value|)). Along a capture both start each sample from the reference's state (the
compiled law's state buffer is set from it), so the comparison is of the law at every state the capture
visits, not of two integrations whose rounding drifts apart.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from spacecapture import Measurement, load_scenario, simulate
from spacecapture.buffers import IMPEDANCE_LAW, BaseLaw, Choice, SettingsFields
from spacecapture.control import make_controller
from spacecapture.control.impedance import Admittance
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
#: The control samples of a capture compared: every fifth.
ALONG_EVERY = 5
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
    compiled._law.state[:] = IMPEDANCE_LAW.pack(python, "state", python.layout.n_links)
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
def test_compiled_law_agrees_with_the_python_reference_along_a_capture(n_links, strategy):
    scenario = load_scenario() if n_links == 3 else scenario_with_links(n_links)
    # the states of the run are only the laws' inputs: the loop that produced them does not matter
    result = simulate(scenario, strategy, duration=40.0, progress=False)
    k_ctrl = scenario.simulation.steps_per(scenario.simulation.control_period, "control_period")
    samples = _measurements(result, n_links, k_ctrl)
    python, compiled = _pair(strategy, scenario, samples[0])
    # every fifth control sample (5 ms apart: the states in between differ by less than they do from
    # these; the Python reference of every one of 40 000 samples was 4 minutes of the suite)
    worst = max(_worst(python, compiled, m) for m in samples[::ALONG_EVERY])
    assert worst <= SAMPLE_TOLERANCE, worst
    # the whole 40 s, or up to where it diverged (independent, at about 1 s)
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
            braking += room < w * (w + a * python.settings.dt) / (2 * a)
            worst = _worst(python, compiled, _near_limits(rng, scenario, 1e-3 * (k + 1)))
            assert worst <= SAMPLE_TOLERANCE, (trial, k, worst)
    assert braking >= 50, f"only {braking} of 100 samples reached the braking branch"


def test_the_controller_state_after_a_run_is_the_same_whichever_path_ran_it():
    scenario = load_scenario()
    states = []
    for implementation in ("c", "python"):
        if implementation == "c" and find_compiler() is None:
            pytest.skip("no C compiler here")
        result = simulate(scenario, "combined", duration=0.5, progress=False, implementation=implementation)
        controller = result.controller  # the run's own, as it left it
        states.append({k: np.array(v) for k, v in IMPEDANCE_LAW.values(controller, "state").items()})
        states[-1]["ee_ref"] = controller.ee_ref
    for key in states[0]:
        scale = max(1.0, float(np.abs(states[1][key]).max()))
        assert np.abs(states[0][key] - states[1][key]).max() <= STATE_TOLERANCE * scale, key
    assert not np.allclose(states[0]["joints_angles"], load_scenario().initial.arm_angles), "the state moved"


def test_user_strategies_and_the_python_path_keep_working():
    controller = make_controller("combined")
    result = simulate(load_scenario(), controller, duration=0.5, progress=False, implementation="python")
    assert result.controller._law is None and result.success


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
    views = IMPEDANCE_LAW.state.views(compiled._law.state, 3)
    np.testing.assert_allclose(
        views["estimator_joint_angles"], python.estimator.joint_angles, rtol=0, atol=1e-15
    )
    assert python.profile.stage == views["profile_stage"][0]
    if strategy == "allocated":  # engaged at contact (combined diverges before it on these actuators)
        assert python.profile.stage == 1.0
    np.testing.assert_allclose(views["profile_travel"], python.profile.travel, rtol=1e-9)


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
    dt = scenario.simulation.control_period
    seen = []
    for k in range(1, 50):
        q, qd = python.estimator.estimated(dt, Measurement(states[k], layout), python.base.pose_d)
        np.testing.assert_array_equal(q[layout.base], held)
        seen.append(np.concatenate([q[layout.joints], qd[layout.joints]]))
    alpha = dt / (0.05 + dt)
    x = np.column_stack([states[:, 1 + layout.joints.start : 1 + layout.joints.stop],
                         states[:, 1 + nq + layout.joints.start : 1 + nq + layout.joints.stop]])  # fmt: skip
    # y_k = y_{k-1} + alpha (x_k - y_{k-1}) from y_0 = x_0
    expected, _ = lfilter([alpha], [1, alpha - 1], x[1:], axis=0, zi=[(1 - alpha) * x[0]])
    np.testing.assert_allclose(np.array(seen), expected, rtol=1e-12, atol=1e-15)


def _reset(strategy: str, scenario=None) -> ImpedanceCapture:
    scenario = scenario or load_scenario()
    controller = make_controller(strategy)
    assert isinstance(controller, ImpedanceCapture)
    controller.compiled = False
    layout = ChainLayout(scenario.chaser.n_links)
    state = np.zeros(1 + 2 * (layout.n + 3))
    state[1 + layout.joints.start : 1 + layout.joints.stop] = scenario.initial.arm_angles
    controller.reset(scenario, Measurement(state, layout))
    return controller


def test_every_declared_field_is_read_by_the_compiled_law_and_it_reads_no_other():
    """The header's names are the declarations' (CP_<PART>_<FIELD>, MEM_<PART>_<FIELD>, OUT_<FIELD>), and
    impedance_capture.c uses each of them: a setting declared but forgotten in C, or C reading a name
    that no longer exists, fails here with its name."""
    from importlib.resources import files

    from spacecapture.buffers import IMPEDANCE_OUT, LAW_BUFFERS, c_header

    source = (files("spacecapture.control") / "impedance_capture.c").read_text()
    used = set(re.findall(r"\b(?:CP|MEM|OUT)_[A-Z0-9_]+\b", source))
    header = c_header(LAW_BUFFERS, 3)
    defined = {name for name in re.findall(r"#define (\w+) ", header) if not name.endswith("_SIZE")}
    offsets = {name for name in defined if name.split("_")[0] in ("CP", "MEM", "OUT")}
    expected = {f"CP_{f.name.upper()}" for f in IMPEDANCE_LAW.params.fields}
    expected |= {f"MEM_{f.name.upper()}" for f in IMPEDANCE_LAW.state.fields}
    expected |= {f"OUT_{f.name.upper()}" for f in IMPEDANCE_OUT.fields}
    assert offsets == expected
    assert sorted(expected - used) == [], "declared but not read by the compiled law"
    assert sorted(used - expected) == [], "read by the compiled law but not declared"
    assert "#define BASE_LAW_ALLOCATED 3" in header and "#define JACOBIAN_GENERALIZED 1" in header
    assert "#define PROFILE_STAGE_ENGAGED 1" in header
    assert not re.search(r"cp\[CP_SETTINGS_\w+\] == \d", source), "a choice compared with a bare number"
    assert not re.search(r"\*stage [!=]= \d|\*stage = \d", source), "a stage written as a bare number"


@pytest.mark.parametrize("n_links", [2, 3])
def test_the_state_buffer_and_the_parts_round_trip_bit_for_bit(n_links):
    """Any state buffer copied back into the strategy's parts packs to itself (each slot is one field of
    one part: none shared, none lost), and the parameters packed are the parts' fields, each at its
    declared offset, a choice as its code."""
    scenario = load_scenario() if n_links == 3 else scenario_with_links(n_links)
    controller = _reset("allocated", scenario)
    rng = np.random.default_rng(n_links)
    buffer = rng.normal(size=IMPEDANCE_LAW.state.size(n_links))
    IMPEDANCE_LAW.restore(controller, buffer, n_links)
    assert isinstance(controller.profile.stage, float) and controller.joints.angles.shape == (n_links,)
    np.testing.assert_array_equal(IMPEDANCE_LAW.pack(controller, "state", n_links), buffer)
    params = IMPEDANCE_LAW.params.views(IMPEDANCE_LAW.pack(controller, "param", n_links), n_links)
    for attr, part in IMPEDANCE_LAW.parts:
        for name, slot in part.slots().items():
            if slot.kind == "param":
                value = getattr(getattr(controller, attr), name)
                want = value.code if isinstance(value, Choice) else value
                np.testing.assert_array_equal(
                    params[f"{attr}_{name}"], np.reshape(want, -1), f"{attr}.{name}"
                )
    assert params["settings_base_law"][0] == BaseLaw.ALLOCATED.code == 3


def test_a_part_is_built_from_its_declaration_and_says_what_is_wrong():
    from spacecapture.control.joints import JointCommand
    from spacecapture.control.reference import ReferenceTrajectory

    scenario = load_scenario()
    ref = ReferenceTrajectory.from_scenario(scenario)
    assert (ref.xi, ref.lam, ref.eps) == (scenario.control.xi, scenario.control.lam, scenario.control.eps)
    np.testing.assert_array_equal(ref.value, np.zeros(3))
    cmd = JointCommand.from_scenario(scenario)
    np.testing.assert_array_equal(np.column_stack([cmd.lo, cmd.hi]), scenario.control.joint_angle_limits)
    with pytest.raises(TypeError, match="SettingsFields.base_law has no source"):
        SettingsFields.from_scenario(scenario)
    with pytest.raises(ValueError, match=r"Admittance.m = \(1.0, 2.0\): 2 values; expected 3"):
        Admittance((1.0, 2.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="ReferenceTrajectory.xi"):
        ReferenceTrajectory("much", 0.1, 0.01)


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
    views = IMPEDANCE_LAW.state.views(compiled._law.state, 3)
    assert python.profile.stage == views["profile_stage"][0] == 1.0
    np.testing.assert_allclose(views["profile_last_contact"], python.profile.last_contact, rtol=0, atol=1e-12)
    felt = np.hypot(*result["contact_force_sensor"].T)
    held = (felt > 0.3) & (felt < 0.5) & (result.t > 1.0)
    assert held.any()  # the floor, not the tenth, read these as in contact (100 of the 3001 samples)
