"""The Lagrangian model: invariants, the generated code against SymPy, and the model against MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from spacecapture.model import ChaserDynamics, parameter_vector
from spacecapture.model.symbolic import bias_by_eq8, derive_chain
from spacecapture.plant import chaser_model

from .helpers import random_state, scenario_with_links

LINK_COUNTS = (2, 3, 4)


@pytest.fixture(scope="module", params=LINK_COUNTS, ids=lambda n: f"N{n}")
def setup(request):
    scenario = scenario_with_links(request.param)
    return scenario, ChaserDynamics(scenario.chaser)


def _engine(scenario):
    model = chaser_model(scenario)
    return model, mujoco.MjData(model)


def test_mass_matrix_symmetric_positive_definite(setup, rng):
    _, dyn = setup
    for _ in range(200):
        q, _ = random_state(rng, dyn.n)
        H = dyn.mass_matrix(q)
        assert np.allclose(H, H.T, rtol=0, atol=1e-12 * np.abs(H).max())
        assert np.linalg.eigvalsh(H).min() > 0


def test_mass_matrix_and_bias_equal_mujoco(setup, rng):
    scenario, dyn = setup
    model, data = _engine(scenario)
    assert model.nv == dyn.n
    M = np.zeros((model.nv, model.nv))
    for _ in range(100):
        q, qd = random_state(rng, dyn.n)
        data.qpos[:] = q
        data.qvel[:] = qd
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        H = dyn.mass_matrix(q)
        C = dyn.bias(q, qd)
        assert np.abs(H - M).max() <= 1e-9 * np.abs(M).max()
        assert np.abs(C - data.qfrc_bias).max() <= 1e-9 * np.abs(data.qfrc_bias).max()
        assert np.allclose(dyn.spring_forces(q, qd), data.qfrc_passive, rtol=1e-12, atol=1e-12)


def test_forward_dynamics_equals_mujoco_qacc(setup, rng):
    scenario, dyn = setup
    model, data = _engine(scenario)
    for _ in range(20):
        q, qd = random_state(rng, dyn.n)
        wrench = rng.normal(0, 10, 3)
        tau = rng.normal(0, 2, dyn.n_links)
        data.qpos[:], data.qvel[:] = q, qd
        data.qfrc_applied[:] = np.concatenate([wrench, tau, [0.0, 0.0]])
        mujoco.mj_forward(model, data)
        qdd = dyn.forward_dynamics(q, qd, wrench, tau)
        assert np.allclose(qdd, data.qacc, rtol=1e-9, atol=1e-9 * np.abs(data.qacc).max())


def test_ee_pose_is_the_contact_face_site(setup, rng):
    scenario, dyn = setup
    model, data = _engine(scenario)
    site = model.site("contact_face").id
    for _ in range(20):
        q, _ = random_state(rng, dyn.n)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        pose = dyn.ee_pose(q)
        assert np.allclose(pose[:2], data.site_xpos[site][:2], atol=1e-12)
        rot = data.site_xmat[site].reshape(3, 3)
        assert np.isclose(np.cos(pose[2]), rot[0, 0], atol=1e-12)
        assert np.isclose(np.sin(pose[2]), rot[1, 0], atol=1e-12)


def test_momentum_equals_mujoco_subtree_momentum(setup, rng):
    scenario, dyn = setup
    model, data = _engine(scenario)
    total_mass = model.body_subtreemass[0]
    for _ in range(20):
        q, qd = random_state(rng, dyn.n)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        mujoco.mj_subtreeVel(model, data)
        linear = total_mass * data.subtree_linvel[0]
        com = data.subtree_com[0]
        # subtree_angmom is about the subtree's centre of mass; move it to the origin
        angular = data.subtree_angmom[0][2] + com[0] * linear[1] - com[1] * linear[0]
        assert np.allclose(dyn.momentum(q, qd), [linear[0], linear[1], angular], rtol=1e-10, atol=1e-10)


def test_ee_jacobian_is_the_derivative_of_ee_pose(setup, rng):
    _, dyn = setup
    q, _ = random_state(rng, dyn.n)
    J = dyn.ee_jacobian(q)
    h = 1e-6
    for k in range(dyn.n):
        dq = np.zeros(dyn.n)
        dq[k] = h
        fd = (dyn.ee_pose(q + dq) - dyn.ee_pose(q - dq)) / (2 * h)
        assert np.allclose(J[:, k], fd, atol=1e-8)


def test_generalized_jacobian_maps_joint_rates_of_a_zero_momentum_motion(setup, rng):
    _, dyn = setup
    N = dyn.n_links
    for _ in range(20):
        q, _ = random_state(rng, dyn.n)
        th_dot = rng.normal(0, 1, N)
        H = dyn.mass_matrix(q)
        # base velocity that makes the total momentum zero, with the springs held
        base_rate = -np.linalg.solve(H[:3, :3], H[:3, 3 : 3 + N] @ th_dot)
        qd = np.concatenate([base_rate, th_dot, [0.0, 0.0]])
        assert np.allclose(dyn.momentum(q, qd), 0.0, atol=1e-10)
        twist = dyn.ee_jacobian(q) @ qd
        assert np.allclose(dyn.generalized_jacobian(q) @ th_dot, twist, rtol=1e-10, atol=1e-12)
        # and the fixed-base Jacobian does not: the base reaction moves the end-effector
        assert not np.allclose(dyn.ee_jacobian(q)[:, 3 : 3 + N] @ th_dot, twist, atol=1e-6)


def test_terms_agree_with_single_calls(setup, rng):
    _, dyn = setup
    q, qd = random_state(rng, dyn.n)
    H, C, J, Jg = dyn.terms(q, qd)
    assert np.allclose(H, dyn.mass_matrix(q), rtol=1e-14, atol=1e-14)
    assert np.allclose(C, dyn.bias(q, qd), rtol=1e-14, atol=1e-14)
    assert np.allclose(J, dyn.ee_jacobian(q), rtol=1e-14, atol=1e-14)
    assert np.allclose(Jg, dyn.generalized_jacobian(q), rtol=1e-12, atol=1e-14)


def test_momentum_series_is_the_momentum_of_each_row(setup, rng):
    scenario, dyn = setup
    states = [random_state(rng, dyn.n) for _ in range(7)]
    q, qd = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    expected = np.array([dyn.momentum(a, b) for a, b in states])
    for model in (dyn, ChaserDynamics(scenario.chaser, backend="python")):
        assert np.allclose(model.momentum_series(q, qd), expected, rtol=1e-13, atol=1e-13)
    with pytest.raises(ValueError, match="expected"):
        dyn.momentum_series(q[:, :-1], qd)


def test_python_backend_equals_c_backend(setup, rng):
    scenario, dyn = setup
    if dyn.backend != "c":
        pytest.skip("no C compiler here: only the Python back end exists")
    py = ChaserDynamics(scenario.chaser, backend="python")
    q, qd = random_state(rng, dyn.n)
    for a, b in zip(dyn.terms(q, qd), py.terms(q, qd), strict=True):
        assert np.allclose(a, b, rtol=1e-13, atol=1e-13)
    assert np.allclose(dyn.momentum(q, qd), py.momentum(q, qd), rtol=1e-13, atol=1e-13)
    assert np.allclose(dyn.ee_pose(q), py.ee_pose(q), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("n_links", [2, 3])
def test_generated_code_equals_sympy_expressions(n_links, rng):
    scenario = scenario_with_links(n_links)
    dyn = ChaserDynamics(scenario.chaser)
    chain = derive_chain(n_links)
    sym = chain.symbols
    p = parameter_vector(scenario.chaser)
    args = [*sym.q, *sym.qd, *sym.p]
    exprs = {name: sp.lambdify(args, getattr(chain, name), "numpy") for name in ("H", "C", "J", "ee", "A")}
    eq8 = sp.lambdify(args, bias_by_eq8(chain), "numpy") if n_links == 2 else None
    for _ in range(10):
        q, qd = random_state(rng, dyn.n)
        vals = (*q, *qd, *p)
        assert np.allclose(dyn.mass_matrix(q), exprs["H"](*vals), rtol=1e-12, atol=1e-12)
        assert np.allclose(dyn.bias(q, qd), exprs["C"](*vals).ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(dyn.ee_jacobian(q), exprs["J"](*vals), rtol=1e-12, atol=1e-12)
        assert np.allclose(dyn.ee_pose(q), exprs["ee"](*vals).ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(dyn.momentum(q, qd), exprs["A"](*vals) @ qd, rtol=1e-12, atol=1e-12)
        if eq8 is not None:
            # the compact C of the derivation is Eq. 8 written out
            assert np.allclose(dyn.bias(q, qd), eq8(*vals).ravel(), rtol=1e-10, atol=1e-10)


def test_momentum_conserved_under_joint_torques_alone(rng):
    scenario = scenario_with_links(3)
    dyn = ChaserDynamics(scenario.chaser)
    q0, qd0 = random_state(rng, dyn.n)
    q0[-2] = 0.02
    qd0 *= 0.2
    tau = np.array([-0.3, 2.3, 1.2])

    def rhs(_t, x):
        return np.concatenate([x[dyn.n :], dyn.forward_dynamics(x[: dyn.n], x[dyn.n :], np.zeros(3), tau)])

    sol = solve_ivp(
        rhs, (0, 10), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-13, dense_output=True
    )
    assert sol.success
    p0 = dyn.momentum(q0, qd0)
    # the joints and springs did move: this is not a trivial trajectory
    assert np.abs(sol.y[3:6, -1] - q0[3:6]).max() > 0.1
    for t in np.linspace(0, 10, 101):
        x = sol.sol(t)
        p = dyn.momentum(x[: dyn.n], x[dyn.n :])
        assert np.abs(p[:2] - p0[:2]).max() <= 1e-9 * np.linalg.norm(p0[:2])
        assert abs(p[2] - p0[2]) <= 1e-9 * abs(p0[2])


def test_momentum_conserved_by_the_engine_under_joint_torques(rng):
    scenario = scenario_with_links(3)
    dyn = ChaserDynamics(scenario.chaser)
    model, data = _engine(scenario)
    q0, qd0 = random_state(rng, dyn.n)
    q0[-2] = 0.02
    data.qpos[:], data.qvel[:] = q0, 0.2 * qd0
    data.qfrc_applied[3:6] = [-0.3, 2.3, 1.2]
    p0 = dyn.momentum(data.qpos, data.qvel)
    for _ in range(10):
        for _ in range(1000):
            mujoco.mj_step(model, data)
        p = dyn.momentum(data.qpos, data.qvel)
        assert np.abs(p - p0).max() <= 1e-9 * np.abs(p0).max()


def test_bad_state_shape_is_an_error():
    dyn = ChaserDynamics(scenario_with_links(3).chaser)
    with pytest.raises(ValueError, match=r"q has shape \(7,\); expected \(8,\)"):
        dyn.mass_matrix(np.zeros(7))
    with pytest.raises(ValueError, match="joint_torques"):
        dyn.forward_dynamics(np.zeros(8), np.zeros(8), np.zeros(3), np.zeros(2))


def test_appendix_a_entries_that_the_extraction_kept_intact(rng):
    """Entries of Appendix A whose printed form is unambiguous, against our H (3-link chain).

    The paper's H is 6 x 6 over [x0, y0, th0, th1, th2, th3]; its index 4 in c4 is the plate's torsional
    angle ths, and h_k = l3 + l5 + dxs, h_p the first moment of the mass beyond joint 3.
    """
    scenario = scenario_with_links(3)
    dyn = ChaserDynamics(scenario.chaser)
    p = dict(zip(dyn.parameter_names, dyn.parameters, strict=True))
    m = [p["m0"], p["m1"], p["m2"], p["m3"], p["m_h"], p["m_s"], p["m_p"]]
    inertia = [p["I0"], p["I1"], p["I2"], p["I3"], p["I_h"], p["I_s"], p["I_p"]]
    l2, l3, l4, l5, l6 = p["l2"], p["l3"], p["l_h"], p["l_s"], p["l_p"]
    for _ in range(20):
        q, _ = random_state(rng, dyn.n)
        th3, dxs, ths = q[5], q[6], q[7]
        hk = l3 + l5 + dxs
        hp = m[3] * l3 / 2 + m[4] * (2 * l3 + l4) / 2 + m[5] * (2 * hk - l5) / 2 + m[6] * hk
        c3, c4, c34 = np.cos(th3), np.cos(ths), np.cos(th3 + ths)
        tail = (
            0.25 * m[3] * l3**2 + m[4] * (l3 + 0.5 * l4) ** 2 + m[5] * (hk - 0.5 * l5) ** 2
            + m[6] * hk**2 + 0.25 * m[6] * l6**2
        )  # fmt: skip
        i36 = sum(inertia[3:])
        i26 = sum(inertia[2:])
        H = dyn.mass_matrix(q)
        assert np.isclose(H[0, 0], sum(m)) and H[0, 1] == 0 and np.isclose(H[1, 1], sum(m))
        assert np.isclose(H[5, 5], tail + m[6] * hk * l6 * c4 + i36)  # H66
        assert np.isclose(H[4, 5], tail + hp * l2 * c3 + m[6] * l6 * (hk * c4 + 0.5 * l2 * c34) + i36)  # H56
        h55 = (0.25 * m[2] + sum(m[3:])) * l2**2 + tail + 2 * hp * l2 * c3
        h55 += m[6] * l6 * (hk * c4 + l2 * c34) + i26
        assert np.isclose(H[4, 4], h55)  # H55
