"""The compiled spatial law (``control/spatial_capture.c``) agrees with its readable Python reference
(``SpatialCapture.reference_sample``), as tests/test_compiled.py holds the planar one: sample by sample from
the reference's own state along a capture through the impact, and whole runs of either path channel by
channel; sensed runs too (the relative twist as delivered, allocated's estimator of rules J, V, B and S);
its buffers are the declarations' (``SPATIAL_LAW``, ``SPATIAL_OUT``).

The reference is written with NumPy's products and solves (LU), the compiled law with loops in index order
and Cholesky solves, so they round differently: from the same state, each output of a sample agrees to
``SAMPLE_TOLERANCE`` of its scale (max(1, |value|)); over a whole run the rounding of one sample feeds the
next, through the contact too, and the runs agree to ``RUN_TOLERANCE`` of each channel's scale.
"""

from __future__ import annotations

import re
import subprocess
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.buffers import SPATIAL_BUFFERS, SPATIAL_LAW, SPATIAL_OUT, c_header
from spacecapture.control.spatial import SpatialMeasurement, make_spatial_controller
from spacecapture.native import find_compiler
from spacecapture.plant.spatial_scene import SpatialLayout
from spacecapture.scenario.files import load_any_scenario, spatial_scenario_from_dict
from spacecapture.spatial_sensing import spatial_sensing_plan
from spacecapture.spatial_simulate import spatial_state

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: only the Python law exists")

EXAMPLES = ("examples/spatial-paper.toml", "examples/spatial-7dof.toml")
#: One sample's outputs from the same state, relative to max(1, |x|): machine epsilon (2.2e-16) times the
#: condition number of the damped solve J J^T + 1e-6 I (1e3 to 1e5 along these captures) with room for
#: the 6 x 6 solves of J_g and the rotations. Measured at most 1.8e-12 (combined, 3 joints), 1.5e-13 (7-DOF).
SAMPLE_TOLERANCE = 1e-11
#: Whole 1.2 s runs through the impact, each channel relative to its largest value. Measured at most
#: 1.7e-11 (3 joints: the joint accelerations), 2.1e-11 (7-DOF: the base's velocity).
RUN_TOLERANCE = 1e-9
#: The penetration channel is MuJoCo's distance sensor of the plate and the target, whose iterative convex
#: collision moves by up to 1.5e-8 m (7-DOF, at 0.96 s) between states equal to 1e-15 m: the engine's
#: resolution of a distance, not the law's; [m].
PENETRATION_TOLERANCE = 1e-7
#: Through the impact: the plate touches the target from 0.33 s (3 joints; the peak force 49.8 N at
#: 0.34 s) and 0.26 s (7-DOF; 27.2 N at 0.40 s).
DURATION = 1.2


def _states(result) -> np.ndarray:
    qpos, qvel = spatial_state(result)
    return np.column_stack([result.t, qpos, qvel])


def _pair(path: str, strategy: str, first: SpatialMeasurement):
    scenario = _scenario(path)
    python, compiled = make_spatial_controller(strategy), make_spatial_controller(strategy)
    python.compiled, compiled.compiled = False, None
    python.reset(scenario, first)
    compiled.reset(scenario, first)
    assert python._law is None and compiled._law is not None
    return python, compiled


#: A user's arm of 4 joints (examples/spatial-arm.toml): its 6-row task is rank-deficient, the damped
#: solve's J J^T + 1e-6 I conditioned up to 2.3e6, so each output agrees to what rounding allows there:
#: this many times machine epsilon times that condition number (measured 3.3: 1.7e-9 of max(1, |x|)).
ARM_TOLERANCE = 100.0


def _scenario(path: str):
    """An example, or ``realistic-7dof``: examples/spatial-7dof.toml with the realistic actuators (22 N and
    1 N*m per base axis, 100 N*m joints), allocated's."""
    if path == "realistic-7dof":
        from .test_spatial_feasibility import realistic_7dof

        return realistic_7dof()
    return load_any_scenario(path)


@pytest.mark.parametrize(
    ("path", "strategy"),
    [(path, strategy) for strategy in ("combined", "fixed_base", "independent") for path in EXAMPLES]
    + [("realistic-7dof", "allocated"), (EXAMPLES[0], "allocated")],
)  # fmt: skip
def test_compiled_spatial_law_agrees_sample_by_sample_along_a_capture(path, strategy):
    scenario = _scenario(path)
    result = simulate(scenario, strategy, duration=DURATION)
    assert result["contact_force"].max() > 10.0  # through the impact
    layout = SpatialLayout(scenario.chaser.n_links)
    samples = [SpatialMeasurement(row, layout) for row in _states(result)[:-1:5]]
    python, compiled = _pair(path, strategy, samples[0])
    n, worst = scenario.chaser.n_links, 0.0
    for m in samples:
        compiled._law.state[:] = SPATIAL_LAW.pack(python, "state", n)
        a, b = python(m.t, m), compiled(m.t, m)
        pairs = [(a.base_wrench, b.base_wrench), (a.joint_torques, b.joint_torques)]
        pairs += [(python.ee_ref, compiled.ee_ref), (python.joint_acceleration, compiled.joint_acceleration)]
        if strategy == "allocated":
            pairs.append((python.allocation_level, compiled.allocation_level))
        for x, y in pairs:
            worst = max(worst, float(np.abs(x - y).max()) / max(1.0, float(np.abs(x).max())))
    assert worst <= SAMPLE_TOLERANCE, worst


@pytest.mark.parametrize(("path", "strategy"), [*((path, "combined") for path in EXAMPLES),
                                               ("realistic-7dof", "allocated")])  # fmt: skip
def test_compiled_and_python_spatial_runs_agree_channel_by_channel(path, strategy):
    scenario = _scenario(path)
    python = simulate(scenario, strategy, duration=DURATION, implementation="python")
    compiled = simulate(scenario, strategy, duration=DURATION)
    assert (python.metadata["implementation"], compiled.metadata["implementation"]) == ("python", "c")
    assert python.status == compiled.status and len(python.t) == len(compiled.t)
    for name in python.channels:
        x, y = python[name], compiled[name]
        if name == "penetration":  # MuJoCo's distance sensor: see PENETRATION_TOLERANCE
            assert float(np.abs(x - y).max()) <= PENETRATION_TOLERANCE, name
            continue
        scale = max(float(np.abs(x).max()), 1e-300)
        assert float(np.abs(x - y).max()) <= RUN_TOLERANCE * scale, name
    # the parts' state after the run is the last sample's in C (finish)
    np.testing.assert_allclose(compiled.controller.joints.angles, python.controller.joints.angles,
                               rtol=0, atol=1e-12)  # fmt: skip


def test_sensed_runs_run_the_compiled_law_and_python_still_selects_the_reference():
    scenario = load_any_scenario("examples/spatial-paper.toml")
    sensed = load_any_scenario("examples/spatial-7dof-realistic.toml")
    assert simulate(sensed, "allocated", duration=0.01).metadata["implementation"] == "c"
    assert simulate(sensed, "allocated", duration=0.01, implementation="python").metadata[
        "implementation"] == "python"  # fmt: skip
    assert simulate(scenario, "combined", duration=0.01, implementation="python").metadata[
        "implementation"] == "python"  # fmt: skip


SENSED = "examples/spatial-7dof-realistic.toml"


def _sensed_combined():
    """examples/spatial-7dof.toml (unlimited actuators) with examples/spatial-7dof-realistic.toml's
    [sensing]: combined on the whole navigation, its relative twist as delivered (no estimator: combined
    has no design rules)."""
    import tomllib

    data = tomllib.loads(Path("examples/spatial-7dof.toml").read_text())
    data["sensing"] = tomllib.loads(Path(SENSED).read_text())["sensing"]
    return spatial_scenario_from_dict(data, "spatial-7dof.toml with the realistic sensing")


def _delivered(scenario, strategy, monkeypatch) -> list[SpatialMeasurement]:
    """What a sensed run of the Python law was given at each of its samples (the sensor's deliveries)."""
    from spacecapture.spatial_sensing import SpatialSensor

    seen, deliver = [], SpatialSensor.deliver
    monkeypatch.setattr(SpatialSensor, "deliver", lambda self, *args: seen.append(deliver(self, *args)) or
                        seen[-1])  # fmt: skip
    result = simulate(scenario, strategy, duration=DURATION, implementation="python")
    monkeypatch.undo()
    assert result.status.value == "completed" and result["contact_force"].max() > 10.0  # through the impact
    return seen


@pytest.mark.parametrize("case", ["allocated", "combined"])
def test_the_compiled_law_agrees_sample_by_sample_along_a_sensed_capture(case, monkeypatch):
    """From the reference's own state (the estimator's filters included) at every fifth sample of a sensed
    capture through the impact, each output within SAMPLE_TOLERANCE of its scale: the relative twist as
    delivered, allocated's rules J, V, B and S on (filters, the held base, the plate's normal velocity in
    contact; the axial spring pushed in at 180 of the 240 samples). Measured at most 6.0e-14 (allocated)
    and 6.3e-14 (combined), the estimator's state included."""
    scenario = load_any_scenario(SENSED) if case == "allocated" else _sensed_combined()
    samples = _delivered(scenario, case, monkeypatch)[1::5]
    assert all(m.delivered for m in samples)
    python, compiled = make_spatial_controller(case), make_spatial_controller(case)
    python.compiled = False
    python.reset(scenario, samples[0])
    compiled.reset(scenario, samples[0])
    assert python._law is None and compiled._law is not None
    est = compiled.estimator
    if case == "allocated":  # the rules the sensing asks for, all on
        assert est.twist_filter > 0 and est.joint_filter > 0 and est.held_base and est.contact_twist
    n, worst, touching = scenario.chaser.n_links, 0.0, 0
    for m in samples:
        compiled._law.state[:] = SPATIAL_LAW.pack(python, "state", n)
        a, b = python(m.t, m), compiled(m.t, m)
        pairs = [(a.base_wrench, b.base_wrench), (a.joint_torques, b.joint_torques)]
        pairs += [(python.ee_ref, compiled.ee_ref), (python.joint_acceleration, compiled.joint_acceleration)]
        pairs.append((SPATIAL_LAW.pack(python, "state", n), compiled._law.state))  # the filters' state too
        for x, y in pairs:
            worst = max(worst, float(np.abs(x - y).max()) / max(1.0, float(np.abs(x).max())))
        touching += m.qpos[SpatialLayout(n).springs_q][0] < -1e-3  # the axial spring pushed in: rule S on
    assert touching > 10
    assert worst <= SAMPLE_TOLERANCE, worst


@pytest.mark.parametrize("case", ["allocated", "combined"])
def test_compiled_and_python_sensed_runs_agree_channel_by_channel(case):
    """Whole sensed runs of 1.2 s through the impact, the compiled law and loop (the sensing delivered in
    C: the loop is the Python one to the bit, test_a_sensed_spatial_loop_in_c_is_the_python_loop) against
    the Python law and loop, each channel (what the law was given included) within RUN_TOLERANCE of
    its scale: the same tolerance as the unsensed runs, the estimator's filters and the delivered twist
    adding no amplification of their own. Measured at most 2.8e-12 (allocated) and 2.3e-12 (combined),
    both the contact force's; the penetration 2e-15 m."""
    scenario = load_any_scenario(SENSED) if case == "allocated" else _sensed_combined()
    python = simulate(scenario, case, duration=DURATION, implementation="python")
    compiled = simulate(scenario, case, duration=DURATION)
    assert (python.metadata["implementation"], compiled.metadata["implementation"]) == ("python", "c")
    assert (python.metadata["loop"], compiled.metadata["loop"]) == ("python", "c")  # the sensing in C too
    assert python.status == compiled.status and len(python.t) == len(compiled.t)
    assert "measured_target_twist" in python.channels and python["contact_force"].max() > 10.0
    worst = {}
    for name in python.channels:
        x, y = python[name], compiled[name]
        if name == "penetration":  # MuJoCo's distance sensor: see PENETRATION_TOLERANCE
            assert float(np.abs(x - y).max()) <= PENETRATION_TOLERANCE, name
            continue
        worst[name] = float(np.abs(x - y).max()) / max(float(np.abs(x).max()), 1e-300)
    assert max(worst.values()) <= RUN_TOLERANCE, max(worst.items(), key=lambda item: item[1])
    assert python.metadata.get("design") == compiled.metadata.get("design")
    assert python.metadata.get("allocation") == compiled.metadata.get("allocation")
    # the estimator's state after the run is the last sample's in C (finish)
    np.testing.assert_allclose(compiled.controller.estimator.twist, python.controller.estimator.twist,
                               rtol=0, atol=1e-12)  # fmt: skip


def test_every_declared_field_is_read_by_the_spatial_law_and_it_reads_no_other():
    source = (files("spacecapture.control") / "spatial_capture.c").read_text()
    used = set(re.findall(r"\b(?:CP|MEM|OUT)_[A-Z0-9_]+\b", source))
    expected = {f"CP_{f.name.upper()}" for f in SPATIAL_LAW.params.fields}
    expected |= {f"MEM_{f.name.upper()}" for f in SPATIAL_LAW.state.fields}
    expected |= {f"OUT_{f.name.upper()}" for f in SPATIAL_OUT.fields}
    defined = set(re.findall(r"#define ((?:CP|MEM|OUT)_\w+) ", c_header(SPATIAL_BUFFERS, 3)))
    assert {name for name in defined if not name.endswith("_SIZE")} == expected
    assert sorted(expected - used) == [], "declared but not read by the compiled law"
    assert sorted(used - expected) == [], "read by the compiled law but not declared"
    assert not re.search(r"cp\[CP_LAW_\w+\] == \d", source), "a choice compared with a bare number"


def test_the_spatial_state_buffer_and_the_parts_round_trip_bit_for_bit():
    scenario = load_any_scenario("examples/spatial-7dof.toml")
    result = simulate(scenario, "combined", duration=0.05)
    controller, n = result.controller, scenario.chaser.n_links
    buffer = np.random.default_rng(7).normal(size=SPATIAL_LAW.state.size(n))
    SPATIAL_LAW.restore(controller, buffer, n)
    assert np.array_equal(SPATIAL_LAW.pack(controller, "state", n), buffer)


#: The loop in C against the Python loop where the plant clips the base force in the base's axes: the
#: turn into those axes and back is NumPy's product in Python and a sum in C, which round differently;
#: measured 1.1e-15 of each channel's scale (the realistic combined, up to its divergence at 0.179 s).
CLIPPED_TOLERANCE = 1e-13


def _both_loops(scenario, strategy: str, duration: float, monkeypatch):
    """The run of ``strategy`` in the loop in C and in the Python loop calling the same compiled law (the
    loop in C refused), after checking that each ran where it should and both ended alike."""
    import spacecapture.spatial_simulate as spatial_simulate

    in_c = simulate(scenario, strategy, duration=duration)
    monkeypatch.setattr(spatial_simulate, "_law_in_c", lambda run: None)
    in_python = simulate(scenario, strategy, duration=duration)
    assert (in_c.metadata["loop"], in_python.metadata["loop"]) == ("c", "python")
    assert in_c.metadata["implementation"] == in_python.metadata["implementation"] == "c"
    assert (in_c.status, in_c.message) == (in_python.status, in_python.message)
    return in_c, in_python


@pytest.mark.parametrize(
    ("path", "strategy"),
    [(EXAMPLES[0], "combined"), (EXAMPLES[1], "combined"), (EXAMPLES[1], "fixed_base"),
     (EXAMPLES[0], "independent"), ("realistic-7dof", "allocated"), ("realistic-7dof", "combined")],
)  # fmt: skip
def test_the_spatial_loop_in_c_is_the_python_loop(path, strategy, monkeypatch):
    """The loop in C (plant/stepper.c, the law called there) against the Python loop calling the same
    compiled law: every channel equal to the bit, the status and message the same; ``independent`` on
    the paper's chaser diverges at 1.099 s (the energy monitor), inside the run; with the realistic
    actuators (the box of the base's axes, the joints' bounds) ``allocated`` to the bit (its command
    within the box: the base torque at its bound, no force clipped) and ``combined``, whose force the plant
    clips until it diverges at 0.179 s, to ``CLIPPED_TOLERANCE``."""
    in_c, in_python = _both_loops(_scenario(path), strategy, DURATION, monkeypatch)
    diverges = strategy == "independent" or (path, strategy) == ("realistic-7dof", "combined")
    assert in_c.status.value == ("diverged" if diverges else "completed")
    clipped = (path, strategy) == ("realistic-7dof", "combined")
    for name in in_python.channels:
        x, y = in_python[name], in_c[name]
        if clipped:
            assert np.abs(x - y).max() <= CLIPPED_TOLERANCE * max(float(np.abs(x).max()), 1e-300), name
        else:
            assert np.array_equal(x, y, equal_nan=True), name
    if not clipped:
        assert np.array_equal(in_c.controller.admittance.pose, in_python.controller.admittance.pose)


#: White errors on the base's and the target's poses, the joints and the target's twist (no timing of their
#: own: every value taken at the sample, or ``delay`` old).
_WHITE = {"base_pose": {"white": [0.002, 0.002, 0.002, 0.001, 0.001, 0.001]},
          "joint_angles": {"white": "0.01 deg"}, "target_pose": {"white": 0.002},
          "target_twist": {"white": 0.002}}  # fmt: skip


def _untimed(delay: bool):
    """examples/spatial-7dof.toml sampled every 2 ms with _WHITE's errors: a plan with no source table, its
    values taken at the sample (``delay`` False) or 3 ms old with a Gauss-Markov on the base's twist too,
    logged every 4 ms (True)."""
    import tomllib

    data = tomllib.loads(Path("examples/spatial-7dof.toml").read_text())
    markov = {"delay": "3 ms", "base_twist": {"markov": 0.001, "markov_time": "1 s"}}
    sensing = {**_WHITE, **markov} if delay else _WHITE
    simulation = {"control_period": "2 ms", **({"log_period": "4 ms"} if delay else {})}
    return spatial_scenario_from_dict({**data, "sensing": sensing, "simulation": simulation})


@pytest.mark.parametrize(("case", "duration"), [("allocated", DURATION), ("combined", DURATION),
                                                ("untimed", 0.4), ("delayed", 0.4)])  # fmt: skip
def test_a_sensed_spatial_loop_in_c_is_the_python_loop(case, duration, monkeypatch):
    """The loop in C delivering the spatial fields itself (stepper.c's spatial_measure: each field taken at
    its own step from its ring of past states, its error from the plan's tables, the attitudes turned and
    the relative pose and twist formed by MuJoCo's own quaternion functions, as SpatialSensor) against the
    Python loop (SpatialSensor) calling the same compiled law: every channel, what the law was given
    included, equal to the bit through the impact (1.2 s of examples/spatial-7dof-realistic.toml with
    allocated: rates, latencies, the delay, every error model; a sensed combined; allocated on plans
    without a source table, sampled every 2 ms, its values taken now or 3 ms old, logged every 4 ms); the
    status and message the same."""
    scenarios = {"allocated": lambda: load_any_scenario(SENSED), "combined": _sensed_combined,
                 "untimed": lambda: _untimed(False), "delayed": lambda: _untimed(True)}  # fmt: skip
    scenario, strategy = scenarios[case](), "combined" if case == "combined" else "allocated"
    plan = spatial_sensing_plan(scenario, 2, 1)
    assert plan is not None and (plan.source is None) == (case in ("untimed", "delayed"))
    assert plan.delay == (3 if case == "delayed" else 2 if case in ("allocated", "combined") else 0)
    in_c, in_python = _both_loops(scenario, strategy, duration, monkeypatch)
    assert in_c.status.value == "completed" and in_c["contact_force"].max() > 10.0
    assert "measured_target_twist" in in_c.channels
    for name in in_python.channels:
        assert np.array_equal(in_python[name], in_c[name], equal_nan=True), name
    assert np.array_equal(in_c.controller.estimator.twist, in_python.controller.estimator.twist)


def _spatial_allocate_in_c(folder: Path):
    """allocation.c's allocate_rows (the spatial allocation of spatial_capture.c) behind a wrapper, compiled
    with the package's flags: ``(a, u, level)`` as control/allocation.py's allocate."""
    import ctypes

    from spacecapture.native import flags

    source = Path(str(files("spacecapture.control") / "allocation.c"))
    wrapper = folder / "spatial_allocate.c"
    wrapper.write_text(f'#include "{source}"\n'
                       "int spatial_allocate(int n, const double *M, const double *h, const double *wanted,\n"
                       "    const double *weights, double rho, const double *limits, const double *R,\n"
                       "    double a_max, double *a, double *u) {\n"
                       "    return allocate_rows(n, M, h, wanted, weights, rho, limits, R, a_max, a, u);\n"
                       "}\n")  # fmt: skip
    library = folder / "spatial_allocate.so"
    subprocess.run([*find_compiler().split(), *flags(), "-Wno-unused-function", "-o", str(library),
                    str(wrapper), "-lm"], check=True)  # fmt: skip
    lib = ctypes.CDLL(str(library))
    pointer = ctypes.c_void_p
    lib.spatial_allocate.argtypes = [ctypes.c_int, *[pointer] * 4, ctypes.c_double, pointer, pointer,
                                     ctypes.c_double, pointer, pointer]  # fmt: skip

    def allocate(M, h, wanted, weights, rho, limits, a_max):
        act, n = limits.actuators, len(h)
        parts = ((act.force, 3), (act.torque, 3), (act.joint_torque, n - 6))
        bounds = [np.full(size, -1.0) if values is None else np.broadcast_to(values, (size,))
                  for values, size in parts]  # fmt: skip
        given = [np.ascontiguousarray(x, dtype=float) for x in (M, h, wanted, weights, np.concatenate(bounds),
                                                                 limits.rotation)]  # fmt: skip
        a, u = np.zeros(n), np.zeros(n)
        level = lib.spatial_allocate(n, *(x.ctypes.data for x in given[:4]), rho, given[4].ctypes.data,
                                     given[5].ctypes.data, a_max, a.ctypes.data, u.ctypes.data)  # fmt: skip
        return a, u, level

    return allocate


def test_the_spatial_allocation_in_c_is_the_python_one_at_every_level(tmp_path):
    """allocate_rows against allocation.py's allocate: tests/test_spatial_allocation.py's problems built by
    hand (the fallback, Eq. 26 relaxed, the box in a turned base's axes) and its 60 random states of the
    7-DOF chain with the realistic actuators: the same level, a and u within 1e-9 of their scale."""
    from spacecapture.control.allocation import FALLBACK, MET, RELAXED, allocate
    from spacecapture.control.spatial import SpatialModel

    from .test_spatial_allocation import M_DIAG, TURN, _limits, _spatial_problem

    in_c = _spatial_allocate_in_c(tmp_path)
    base = np.r_[np.full(6, 100.0), np.ones(3)]
    problems = [
        (M_DIAG, np.array([30.0, -40.0, 25.0, -5.0, 0.5, 4.0, 200.0, -300.0, 0.5]), np.zeros(9),
         np.r_[np.zeros(6), np.ones(3)], _limits((22.0, 10.0, 5.0), (1.0, 2.0, 3.0), (100.0,) * 3, TURN)),
        (M_DIAG, np.r_[np.zeros(6), 20.0, -8.0, 1.0], np.zeros(9), base,
         _limits((22.0, 10.0, 5.0), (1.0, 2.0, 3.0), (5.0,) * 3, TURN)),
        (M_DIAG, np.zeros(9), np.r_[1.0, np.zeros(8)], base, _limits((22.0, 10.0, 5.0), None, None, TURN)),
    ]  # fmt: skip
    scenario = load_any_scenario("examples/spatial-7dof.toml")
    model, n, rng = SpatialModel(scenario), scenario.chaser.n_links, np.random.default_rng(30)
    for _ in range(60):
        M, h, wanted, rotation = _spatial_problem(rng, model, n)
        problems.append((M, h, wanted, np.r_[np.full(6, 100.0), np.ones(n)],
                         _limits((22.0,) * 3, (1.0,) * 3, (100.0,) * n, rotation)))  # fmt: skip
    levels = []
    for M, h, wanted, weights, limits in problems:
        a_max = 1.4 if len(h) == 9 else np.radians(80)
        (a, u, level), (ac, uc, level_c) = (
            f(M, h, wanted, weights, 0.0, limits, a_max) for f in (allocate, in_c)
        )
        assert level == level_c
        for x, y in ((a, ac), (u, uc)):
            assert np.abs(x - y).max() <= 1e-9 * max(1.0, float(np.abs(x).max()))
        levels.append(level)
    assert {MET, RELAXED, FALLBACK} <= set(levels)


def test_compiled_spatial_law_agrees_on_a_users_arm_to_what_rounding_allows():
    """examples/spatial-arm.toml (chaser.arm, an MJCF arm attached to the base): sample by sample from the
    reference's state along 1.2 s through the impact, each output within ARM_TOLERANCE times epsilon times
    the condition number of the damped solve at that sample."""
    scenario = load_any_scenario("examples/spatial-arm.toml")
    result = simulate(scenario, "combined", duration=DURATION)
    assert result.metadata["implementation"] == "c" and result["contact_force"].max() > 10.0
    layout = SpatialLayout(scenario.chaser.n_links)
    samples = [SpatialMeasurement(row, layout) for row in _states(result)[:-1:5]]
    python, compiled = _pair("examples/spatial-arm.toml", "combined", samples[0])
    n, worst = scenario.chaser.n_links, 0.0
    for m in samples:
        Jg = python.dyn.terms(m.qpos, m.qvel)[3]
        allowed = np.finfo(float).eps * np.linalg.cond(Jg @ Jg.T + 1e-6 * np.eye(6))
        compiled._law.state[:] = SPATIAL_LAW.pack(python, "state", n)
        a, b = python(m.t, m), compiled(m.t, m)
        pairs = [(a.base_wrench, b.base_wrench), (a.joint_torques, b.joint_torques)]
        pairs += [(python.ee_ref, compiled.ee_ref), (python.joint_acceleration, compiled.joint_acceleration)]
        for x, y in pairs:
            worst = max(worst, float(np.abs(x - y).max()) / max(1.0, float(np.abs(x).max())) / allowed)
    assert worst <= ARM_TOLERANCE, worst
