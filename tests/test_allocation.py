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
from spacecapture.control.allocation import (
    FALLBACK,
    INFEASIBLE,
    MET,
    OPTIMAL,
    RELAXED,
    TOLERANCE,
    allocate,
    allocation_problem,
    clipped_command,
    solve_qp,
)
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


def test_where_every_solve_fails_the_fallback_is_flagged_and_within_the_limits():
    """A singular objective (no weight on the base): level 2, the wanted command with the base force scaled
    into the polygon's inner circle and the torques clipped."""
    M = np.diag([100.0, 100.0, 10.0, 5.0, 3.0, 1.0])
    h = np.array([30.0, 40.0, -5.0, 200.0, -300.0, 0.5])
    wanted = np.zeros(6)
    limits = (22.0, 1.0, np.full(3, 100.0))
    a, u, level = allocate(M, h, wanted, np.r_[np.zeros(3), np.ones(3)], 0.0, limits, 1.4)
    assert level == FALLBACK
    inner = 22.0 * np.cos(np.pi / 16)
    np.testing.assert_allclose(u, [30 * inner / 50, 40 * inner / 50, -1.0, 100.0, -100.0, 0.5], rtol=1e-12)
    np.testing.assert_allclose(M @ a + h, u, rtol=1e-12)


def test_where_eq_26_cannot_be_met_it_gives_way_by_the_least_bound():
    """A contact the joints cannot resist within Eq. 26 (1 N*m wheels, 5 N*m joints): level 1, every
    actuator limit met, the joints' largest acceleration the least common bound the actuators allow (by
    hand: a diagonal M makes each coordinate's least |a| = (|h| - limit) / M_kk)."""
    M = np.diag([100.0, 100.0, 10.0, 5.0, 3.0, 1.0])
    h = np.array([0.0, 0.0, 0.0, 20.0, -8.0, 1.0])  # joint torques of 20, 8 and 1 N*m to resist
    limits = (22.0, 1.0, np.full(3, 5.0))
    a, u, level = allocate(M, h, np.zeros(6), np.r_[np.full(3, 100.0), np.ones(3)], 0.0, limits, 1.4)
    assert level == RELAXED
    assert np.all(np.abs(u[3:]) <= 5.0 * (1 + 1e-12))
    least = (20.0 - 5.0) / 5.0  # joint 1: 3 rad/s^2; joint 2 needs 1, joint 3 none
    assert least <= np.abs(a[3:]).max() <= least * (1 + 2 * TOLERANCE)


def test_a_closed_loop_logs_and_counts_the_samples_where_eq_26_gave_way():
    """1 N*m joints and Eq. 26 at 2 deg/s^2: from the contact (0.376 s) on, the joints cannot hold the
    plate within Eq. 26. The level is logged at every sample (allocation_level), the run's metadata counts
    the same samples, the loop in C and the Python reference agree, and every command asked is within the
    actuator limits."""
    scenario = scenario_from_dict({"chaser": {"actuators": {**REALISTIC, "joint_torque": "1 N*m"}},
                                   "control": {"joint_acceleration_limit": "2 deg/s^2"}})  # fmt: skip
    runs = {way: simulate(scenario, "allocated", duration=0.42, progress=False, implementation=way)
            for way in ("c", "python")}  # fmt: skip
    for way, result in runs.items():
        # one row per sample (log_period = control_period), and the final state's row, which holds the last
        levels = np.asarray(result["allocation_level"]).ravel()[:-1]
        assert set(np.unique(levels)) <= {MET, RELAXED}, way
        counted = result.metadata["allocation"]
        assert counted == {"relaxed": int((levels == RELAXED).sum()), "fallback": 0}, way
        assert counted["relaxed"] > 30, (way, counted)
        wrench, tau = np.asarray(result["base_wrench_wanted"]), np.asarray(result["tau_wanted"])
        assert np.hypot(wrench[:, 0], wrench[:, 1]).max() <= 22.0 * (1 + 1e-9), way
        assert np.abs(wrench[:, 2]).max() <= 1.0 * (1 + 1e-9) and np.abs(tau).max() <= 1.0 * (1 + 1e-9), way
    assert runs["c"].metadata["allocation"] == runs["python"].metadata["allocation"]
    assert "allocation" not in simulate(scenario, "combined", duration=0.05, progress=False).metadata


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
            from spacecapture.buffers import IMPEDANCE_LAW

            compiled._law.state[:] = IMPEDANCE_LAW.pack(python, "state", n_links)
            x, y = python(m.t, m), compiled(m.t, m)
            for u, v in ((x.base_wrench, y.base_wrench), (x.joint_torques, y.joint_torques)):
                worst = max(worst, float(np.abs(u - v).max()) / max(1.0, float(np.abs(u).max())))
    assert worst <= 1e-8, worst


# --- the compiled solver under AddressSanitizer against DAQP ------------------------------------------------
#
# tests/allocation_asan.c drives control/allocation.c alone, compiled with -fsanitize=address,undefined, on
# random programs of four classes: degenerate (duplicated, scaled and combined rows, many active at one
# point), near-dependent (those rows perturbed by 1e-13 to 1e-6), infeasible (a row and its opposite, both
# violated) and the allocation's own (the paper's arm at random states with contact wrenches up to 3 kN,
# Eq. 26 infeasible as posed in about half). DAQP (a dual active-set solver of its own, in C) answers each.

#: Instances per class (4 classes: 10 000 in all).
ASAN_PER_CLASS = 2500


def _spd(rng, n):
    R = rng.normal(size=(n, n))
    return R @ R.T + 0.1 * np.eye(n)


def _generic(rng, kind: str):
    """A random program ``(Q, c, A, b)`` of ``kind``: "degenerate" and "near" feasible at a point x0 (half
    their rows active there), "infeasible" with a row and its opposite."""
    n = int(rng.integers(2, 9))
    m = int(rng.integers(n, 4 * n + 8))
    Q, x0 = _spd(rng, n), rng.normal(size=n)
    c = -Q @ (x0 + rng.normal(size=n) * 10)  # the unconstrained optimum away from x0
    base = rng.normal(size=(max(2, n // 2), n))
    rows = []
    for _ in range(m):
        pick = rng.integers(0, 4)
        if pick == 0:  # a row of the base, scaled: a duplicate direction
            rows.append(base[rng.integers(len(base))] * rng.uniform(0.5, 2))
        elif pick == 1:  # a combination of the base's rows
            rows.append(rng.normal(size=len(base)) @ base)
        else:
            rows.append(rng.normal(size=n))
    A = np.array(rows)
    if kind == "near":
        A = A + rng.normal(size=A.shape) * 10.0 ** rng.integers(-13, -5)
    b = A @ x0 - np.where(rng.random(m) < 0.5, 0.0, rng.uniform(0, 1, m))
    if kind == "infeasible":
        a = rng.normal(size=n)
        A, b = np.vstack([A, a, -a]), np.r_[b, 1.0, 1.0]
        order = rng.permutation(len(A))
        A, b = A[order], b[order]
    return Q, c, A, b


def _spd_inertia(rng, n):
    """An inertia-like matrix for the chains other than the paper's (2 and 4 links): positive definite,
    its entries of the model's scale."""
    R = rng.normal(size=(n, n)) * rng.uniform(0.5, 5.0, n)
    return R @ R.T + np.diag(rng.uniform(1.0, 100.0, n))


def _allocation(rng, dyn):
    """One allocation problem: the paper's arm at a random state (or, one in three, a 2- or 4-link
    inertia-like matrix) with a contact wrench of 1 N to 3 kN and realistic or tighter actuators."""
    if rng.random() < 1 / 3:
        N = int(rng.choice([2, 4]))
        M, h = _spd_inertia(rng, N + 3), rng.normal(size=N + 3) * 10.0 ** rng.uniform(0, 3.5)
    else:
        N = 3
        q, qd = random_state(rng, dyn.n)
        H, C, J, _ = dyn.terms(q, qd)
        a = slice(0, dyn.layout.n_actuated)
        wrench = rng.normal(size=3) * 10.0 ** rng.uniform(0, 3.5)
        M, h = H[a, a], C[a] - J[:, a].T @ wrench
    wanted = rng.normal(size=N + 3) * 10.0 ** rng.uniform(-2, 1)
    weights = np.r_[np.full(3, 100.0), np.ones(N)]
    limits = (22.0, 1.0, np.full(N, float(rng.choice([100.0, 20.0, 5.0]))))
    return M, h, wanted, weights, float(rng.choice([0.0, 1e-4])), limits, np.radians(80)


def _pack(problems) -> np.ndarray:
    """The driver's input (tests/allocation_asan.c)."""
    parts = []
    for kind, p in problems:
        if kind in ("allocation", "singular"):
            M, h, wanted, weights, rho, limits, a_max = p
            parts += [[1, len(h), 0], M, h, wanted, weights, [rho, limits[0], limits[1]], limits[2], [a_max]]
        else:
            Q, c, A, b = p
            parts += [[0, len(c), len(b)], Q, c, A, b]
    return np.concatenate([np.asarray(x, dtype=float).ravel() for x in parts])


def _answers(problems, flat: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray | None]]:
    """(outcome or level, x or a, u or None) of each problem, from the driver's output."""
    out, at = [], 0
    for kind, p in problems:
        n = len(p[1])
        if kind in ("allocation", "singular"):
            out.append((int(flat[at]), flat[at + 1 : at + 1 + n], flat[at + 1 + n : at + 1 + 2 * n]))
            at += 1 + 2 * n
        else:
            out.append((int(flat[at]), flat[at + 1 : at + 1 + n], None))
            at += 1 + n
    assert at == len(flat), "the driver answered a different number of problems"
    return out


def _sanitized_driver(folder) -> str:
    """tests/allocation_asan.c compiled with AddressSanitizer and UBSan (skip where no compiler or no
    sanitizer runtime exists)."""
    import subprocess
    from importlib.resources import files
    from pathlib import Path

    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler here: the compiled solver is not used, nothing to sanitize")
    control = Path(str(files("spacecapture.control") / "allocation.c")).parent
    exe = str(folder / "allocation_asan")
    flags = ["-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
             "-fno-sanitize-recover=all", "-ffp-contract=off", "-Wall", "-Werror"]  # fmt: skip
    probe = subprocess.run([*cc.split(), "-fsanitize=address,undefined", "-x", "c", "-", "-o", exe],
                           input="int main(void) { return 0; }", capture_output=True, text=True)  # fmt: skip
    if probe.returncode != 0:
        pytest.skip(f"{cc} cannot build with -fsanitize=address,undefined here: {probe.stderr.strip()[:200]}")
    source = Path(__file__).with_name("allocation_asan.c")
    built = subprocess.run([*cc.split(), *flags, f"-I{control}", str(source), "-o", exe, "-lm"],
                           capture_output=True, text=True)  # fmt: skip
    assert built.returncode == 0, built.stderr
    return exe


def _daqp(Q, c, A, b):
    """DAQP's solution of ``min 1/2 x'Qx + c'x, A x >= b``, whether it found the optimum, and its
    multipliers."""
    daqp = pytest.importorskip("daqp", reason="daqp is the independent solver (pip install -e '.[test]')")
    sense = np.zeros(len(b), dtype=np.intc)
    x, _, flag, info = daqp.solve(np.ascontiguousarray(Q), np.ascontiguousarray(c), np.ascontiguousarray(A),
                                  np.full(len(b), 1e30), np.ascontiguousarray(b), sense,
                                  primal_tol=1e-9)  # fmt: skip
    return np.asarray(x), flag == 1, np.asarray(info["lam"])


def _least_bound(M, h, limits, a_max) -> float:
    """The least common bound ``|a_joint k| <= g`` with which the actuator limits can be met: an LP
    (HiGHS), independent of the allocation's bisection."""
    from scipy.optimize import linprog

    n = len(h)
    _, _, A, b = allocation_problem(M, h, np.zeros(n), np.ones(n), 0.0, limits, a_max)
    actuators = len(b) - 2 * (n - 3)
    rows = np.zeros((len(b), n + 1))
    rows[:actuators, :n] = -A[:actuators]
    for k in range(n - 3):  # a_k - g <= 0, -a_k - g <= 0
        rows[actuators + 2 * k, [3 + k, n]] = [1.0, -1.0]
        rows[actuators + 2 * k + 1, [3 + k, n]] = [-1.0, -1.0]
    bounds = np.r_[-b[:actuators], np.zeros(2 * (n - 3))]
    lp = linprog(np.eye(n + 1)[n], A_ub=rows, b_ub=bounds, bounds=[(None, None)] * (n + 1), method="highs")
    assert lp.status == 0, lp.message
    return float(lp.x[n])


def _check_generic(kind, problem, outcome, x) -> str | None:
    """What is wrong with the compiled solver's answer to a generic program (None: nothing). Infeasible
    programs must be found so; no other may be given up where DAQP finds the optimum (near-dependent rows
    may read as dependent where it does not); a solution meets every row to 1e-8 of the bounds' scale and
    its objective is DAQP's to within what rows 1e-9 of the scale away would change (the multipliers
    times that: the answer is the optimum of a program that near)."""
    Q, c, A, b = problem
    reference, solved, multipliers = _daqp(Q, c, A, b)
    if kind == "infeasible":
        return None if outcome == INFEASIBLE else f"outcome {outcome} on an infeasible program"
    if outcome != OPTIMAL:  # given up: checked again with the rows 1e-7 looser (_rounding_level)
        return "given up" if solved or kind == "degenerate" else None
    scale = max(1.0, float(np.abs(b).max()))
    violation = max(0.0, -float((A @ x - b).min())) / scale
    if violation > 1e-8:
        return f"a row violated by {violation:.3g}"
    objective = lambda y: 0.5 * y @ Q @ y + c @ y  # noqa: E731
    allowed = 1e-9 * max(1.0, abs(objective(reference))) + 1e-9 * scale * float(np.abs(multipliers).sum())
    if solved and objective(x) > objective(reference) + allowed:
        return f"objective {objective(x):.12g}, DAQP's {objective(reference):.12g} ({allowed:.2g} allowed)"
    return None


def _check_allocation(problem, level, a, u) -> str | None:
    """What is wrong with the compiled allocation's answer (None: nothing): every actuator limit met; at
    level 0, DAQP's solution; at level 1, Eq. 26 indeed infeasible, its bound the least (the LP's) to
    TOLERANCE, and DAQP's solution at that bound."""
    M, h, wanted, weights, rho, limits, a_max = problem
    force, torque, joints = limits
    if np.hypot(u[0], u[1]) > force * (1 + 1e-9) or abs(u[2]) > torque * (1 + 1e-9):
        return f"base command {u[:3]} beyond its limits"
    if np.any(np.abs(u[3:]) > joints * (1 + 1e-9)):
        return f"joint torques {u[3:]} beyond {joints}"
    if level not in (MET, RELAXED):
        return f"level {level}"
    Q, c, A, b = allocation_problem(M, h, wanted, weights, rho, limits, a_max)
    if level == RELAXED:
        least, bound = _least_bound(M, h, limits, a_max), float(np.abs(a[3:]).max())
        if least <= a_max * (1 + 1e-9) or not least * (1 - 1e-9) <= bound <= least * (1 + 2 * TOLERANCE):
            return f"Eq. 26 relaxed to {bound:.9g}; the least bound is {least:.9g} (a_max {a_max:.6g})"
        b[len(b) - 2 * (len(h) - 3) :] = -bound
    reference, solved, _ = _daqp(Q, c, A, b)
    if not solved:
        return f"DAQP finds no optimum at level {level}"
    error = float(np.abs(a - reference).max()) / max(1.0, float(np.abs(reference).max()))
    return None if error <= 1e-6 else f"accelerations {error:.3g} from DAQP's at level {level}"


def _singular(problem):
    """An allocation problem whose objective is not positive definite (no weight on the base, no effort
    weight): every solve FAILS, so the allocation falls back."""
    M, h, wanted, weights, _, limits, a_max = problem
    return M, h, wanted, np.r_[np.zeros(3), weights[3:]], 0.0, limits, a_max


def _check_fallback(problem, level, a, u) -> str | None:
    """The fallback (level 2) is flagged and is the actuator-clipped wanted command of the reference."""
    M, h, wanted, _, _, limits, _ = problem
    if level != FALLBACK:
        return f"level {level} where every solve fails"
    ref_a, ref_u = clipped_command(M, h, wanted, limits)
    off = max(float(np.abs(u - ref_u).max()) / max(1.0, float(np.abs(ref_u).max())),
              float(np.abs(a - ref_a).max()) / max(1.0, float(np.abs(ref_a).max())))  # fmt: skip
    if off > 1e-9:
        return f"fallback {u} where the reference gives {ref_u}"
    return None


def _run_driver(exe: str, problems, folder) -> list[tuple[int, np.ndarray, np.ndarray | None]]:
    """The sanitized driver's answers to ``problems`` (any sanitizer report fails the test)."""
    import os
    import subprocess

    _pack(problems).tofile(folder / "problems.bin")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0:abort_on_error=0", UBSAN_OPTIONS="print_stacktrace=1")
    run = subprocess.run([exe, str(folder / "problems.bin"), str(folder / "answers.bin")],
                         capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert run.returncode == 0 and not run.stderr, run.stderr[-3000:]
    return _answers(problems, np.fromfile(folder / "answers.bin"))


def _rounding_level(exe: str, given_up, folder) -> list[str]:
    """Programs given up where DAQP found the optimum, solved again with every row 1e-7 of the bounds'
    scale looser: what is wrong with those answers (a give-up must be at rounding's level: a degenerate
    vertex whose rows the iterate misses by ~1e-9)."""
    looser = []
    for kind, (Q, c, A, b) in given_up:
        looser.append((kind, (Q, c, A, b - 1e-7 * max(1.0, float(np.abs(b).max())))))
    wrong = []
    for (kind, problem), (outcome, x, _) in zip(looser, _run_driver(exe, looser, folder), strict=True):
        why = _check_generic(kind, problem, outcome, x)
        if why is not None:
            wrong.append(f"{kind}, 1e-7 looser: {why}")
    return wrong


def test_the_compiled_solver_is_memory_safe_and_agrees_with_daqp(tmp_path):
    """10 000 programs through the compiled solver under AddressSanitizer and UBSan (any report ends the
    driver with an error), each answer checked against DAQP (and HiGHS' LP for the relaxed bound)."""
    pytest.importorskip("daqp", reason="daqp is the independent solver (pip install -e '.[test]')")
    exe = _sanitized_driver(tmp_path)
    rng = np.random.default_rng(2026)
    dyn = ChaserDynamics(load_scenario().chaser)
    problems = [(kind, _generic(rng, kind)) for kind in ("degenerate", "near", "infeasible")
                for _ in range(ASAN_PER_CLASS)]  # fmt: skip
    problems += [("allocation", _allocation(rng, dyn)) for _ in range(ASAN_PER_CLASS)]
    problems += [("singular", _singular(_allocation(rng, dyn))) for _ in range(20)]
    answers = _run_driver(exe, problems, tmp_path)
    wrong, given_up, levels = [], [], {MET: 0, RELAXED: 0, FALLBACK: 0}
    for (kind, problem), (outcome, x, u) in zip(problems, answers, strict=True):
        if kind == "allocation":
            levels[outcome] = levels.get(outcome, 0) + 1
            why = _check_allocation(problem, outcome, x, u)
        elif kind == "singular":
            why = _check_fallback(problem, outcome, x, u)
        else:
            why = _check_generic(kind, problem, outcome, x)
        if why == "given up":
            given_up.append((kind, problem))
        elif why is not None:
            wrong.append(f"{kind}: {why}")
    wrong += _rounding_level(exe, given_up, tmp_path)
    assert not wrong, f"{len(wrong)} wrong answers, first: {wrong[:5]}"
    assert len(given_up) <= len(problems) // 1000, f"{len(given_up)} programs given up where DAQP solved them"
    assert levels[RELAXED] > ASAN_PER_CLASS // 4, f"the allocation must meet infeasible programs: {levels}"


def test_a_campaign_row_counts_the_samples_where_eq_26_gave_way():
    """The row of an allocated run carries the run's counts (allocation_relaxed, allocation_fallback);
    another strategy's row has no such columns."""
    from spacecapture.campaign.execute import run_one
    from spacecapture.campaign.spec import RunSpec

    base = {"chaser": {"actuators": {**REALISTIC, "joint_torque": "1 N*m"}},
            "control": {"joint_acceleration_limit": "2 deg/s^2"}}  # fmt: skip
    rows = {name: run_one(RunSpec(index=0, scenario=0, strategy=name, values={}), base, 0.45)
            for name in ("allocated", "combined")}  # fmt: skip
    assert rows["allocated"]["status"] == "completed", rows["allocated"]["message"]
    assert rows["allocated"]["allocation_relaxed"] > 50 and rows["allocated"]["allocation_fallback"] == 0
    assert not any(key.startswith("allocation_") for key in rows["combined"])
