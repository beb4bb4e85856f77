"""``allocated``'s allocation: its solver finds the optimum of the quadratic program (the KKT conditions,
checked independently of the solver), the command respects every limit on random states, saturated ones
included, the compiled law equals the Python reference, and without limits it is combined_jm's computed
torque."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from spacecapture import load_scenario, simulate
from spacecapture.control import make_controller
from spacecapture.control.allocation import INFEASIBLE, OPTIMAL, allocation_problem, solve_qp
from spacecapture.model import ChaserDynamics
from spacecapture.native import find_compiler
from spacecapture.scenario import scenario_from_dict

from .helpers import random_state, scenario_with_links

REALISTIC = {"base_force": "22 N", "base_torque": "1 N*m", "joint_torque": "100 N*m"}


def _kkt_residual(Q, c, A, b, x) -> tuple[float, float]:
    """(the worst constraint violation, the residual of stationarity with non-negative multipliers on the
    active constraints): both zero at the optimum of a strictly convex program."""
    slack = A @ x - b
    active = slack < 1e-7 * max(1.0, float(np.abs(b).max()))
    grad = Q @ x + c
    if active.any():
        _, residual = nnls(A[active].T, grad)
    else:
        residual = float(np.linalg.norm(grad))
    return float(max(0.0, -slack.min())), residual / max(1.0, float(np.linalg.norm(c)))


@pytest.mark.parametrize("seed", range(40))
def test_the_solver_meets_the_kkt_conditions(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(2, 8), rng.integers(1, 30)
    R = rng.normal(size=(n, n))
    Q = R @ R.T + 0.1 * np.eye(n)
    c = rng.normal(size=n) * 10
    A = rng.normal(size=(m, n))
    b = A @ rng.normal(size=n) - rng.uniform(0, 1, m)  # feasible: a point with positive slack exists
    x, outcome = solve_qp(Q, c, A, b)
    assert outcome == OPTIMAL
    violation, stationarity = _kkt_residual(Q, c, A, b, x)
    assert violation < 1e-8 and stationarity < 1e-8, (violation, stationarity)


def test_the_solver_says_when_nothing_is_feasible():
    Q, c = np.eye(2), np.zeros(2)
    A = np.array([[1.0, 0.0], [-1.0, 0.0]])
    b = np.array([1.0, 1.0])  # x >= 1 and x <= -1
    assert solve_qp(Q, c, A, b)[1] == INFEASIBLE


def _problem(rng, dyn, scale):
    q, qd = random_state(rng, dyn.n)
    H, C, J, _ = dyn.terms(q, qd)
    a = slice(0, dyn.layout.n_actuated)
    wrench = rng.normal(size=3) * 20
    M, h = H[a, a], C[a] - J[:, a].T @ wrench
    wanted = rng.normal(size=dyn.layout.n_actuated) * scale
    return M, h, wanted


@pytest.mark.parametrize("n_links", [2, 3, 4])
def test_the_allocation_respects_every_limit(n_links):
    scenario = load_scenario() if n_links == 3 else scenario_with_links(n_links)
    dyn = ChaserDynamics(scenario.chaser)
    rng = np.random.default_rng(n_links)
    force, torque, joint, a_max = 22.0, 1.0, 100.0, np.radians(80)
    limits = (force, torque, np.full(n_links, joint))
    weights = np.r_[np.full(3, 100.0), np.ones(n_links)]
    saturated = 0
    for _ in range(200):
        M, h, wanted = _problem(rng, dyn, scale=rng.choice([0.01, 1.0, 10.0]))
        unconstrained = M @ wanted + h
        saturated += np.hypot(*unconstrained[:2]) > force or abs(unconstrained[2]) > torque
        Q, c, A, b = allocation_problem(M, h, wanted, weights, 0.0, limits, a_max)
        accelerations, outcome = solve_qp(Q, c, A, b)
        if outcome != OPTIMAL:  # the bias and the contact exceed what the actuators can give within Eq. 26
            continue
        u = M @ accelerations + h
        assert np.hypot(u[0], u[1]) <= force * (1 + 1e-9)
        assert abs(u[2]) <= torque * (1 + 1e-9)
        assert np.all(np.abs(u[3:]) <= joint * (1 + 1e-9))
        assert np.all(np.abs(accelerations[3:]) <= a_max * (1 + 1e-9))
        violation, stationarity = _kkt_residual(Q, c, A, b, accelerations)
        assert violation < 1e-8 and stationarity < 1e-7
    assert saturated > 100, "the cases must saturate the base actuators"


def test_without_limits_the_allocation_is_the_computed_torque_of_combined_jm():
    scenario = load_scenario()
    a = simulate(scenario, "allocated", duration=2.0, progress=False)
    b = simulate(scenario, "combined_jm", duration=2.0, progress=False)
    for name in ("tau", "base_wrench", "q"):
        assert np.allclose(a[name], b[name], rtol=1e-7, atol=1e-9), name


@pytest.mark.parametrize("n_links", [2, 3, 4])
def test_the_compiled_allocation_equals_the_reference_on_saturated_states(n_links):
    if find_compiler() is None:
        pytest.skip("no C compiler here")
    base = {"chaser": {"actuators": REALISTIC}}
    if n_links != 3:
        links = scenario_with_links(n_links).model_dump(mode="json")["chaser"]["links"]
        base["chaser"]["links"] = links
    scenario = scenario_from_dict(base)
    rng = np.random.default_rng(10 + n_links)
    from .test_compiled import _near_limits

    worst = 0.0
    for _ in range(30):
        python, compiled = make_controller("allocated"), make_controller("allocated")
        python.compiled, compiled.compiled = False, True
        first = _near_limits(rng, scenario, 0.0)
        python.reset(scenario, first)
        compiled.reset(scenario, first)
        for k in range(3):
            m = _near_limits(rng, scenario, 1e-3 * (k + 1))
            from spacecapture.buffers import IMPEDANCE_STATE
            from spacecapture.control.compiled import _state_of

            compiled._law.state[:] = IMPEDANCE_STATE.pack(n_links, _state_of(python))
            x, y = python(m.t, m), compiled(m.t, m)
            for u, v in ((x.base_wrench, y.base_wrench), (x.joint_torques, y.joint_torques)):
                worst = max(worst, float(np.abs(u - v).max()) / max(1.0, float(np.abs(u).max())))
    assert worst <= 1e-8, worst
