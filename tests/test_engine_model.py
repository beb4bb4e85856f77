"""The controllers' model from the engine (control.model = "engine"): MuJoCo's functions against the symbolic
derivation, in Python and compiled, the believed chaser, chains beyond the derivation and the closed loop."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.errors import ScenarioError
from spacecapture.model import ChaserDynamics, EngineDynamics, controller_model, model_kind
from spacecapture.momentum import momentum_balance
from spacecapture.plant import MujocoPlant
from spacecapture.requirements import evaluate
from spacecapture.scenario import load_scenario, scenario_from_dict
from spacecapture.scenario.schema import AUTO_SYMBOLIC_LINKS, MAX_SYMBOLIC_LINKS

from .helpers import random_state, scenario_with_links

LINK_COUNTS = (2, 3, 4)
#: A chain beyond the symbolic derivation's (MAX_SYMBOLIC_LINKS = 16).
LONG = [{"mass": 2.0, "length": 0.15, "inertia": 0.004}] * 20


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def _with_model(scenario, kind: str):
    """``scenario`` with ``control.model = kind``."""
    return scenario.model_copy(update={"control": scenario.control.model_copy(update={"model": kind})})


def _quantities(dyn, q: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
    H, C, J, Jg = dyn.terms(q, qd)
    return {"H": H, "C": C, "J": J, "Jg": Jg, "ee_pose": dyn.ee_pose(q), "momentum": dyn.momentum(q, qd),
            "mass_matrix": dyn.mass_matrix(q), "bias": dyn.bias(q, qd), "ee_jacobian": dyn.ee_jacobian(q),
            "generalized_jacobian": dyn.generalized_jacobian(q)}  # fmt: skip


@pytest.fixture(scope="module", params=LINK_COUNTS, ids=lambda n: f"N{n}")
def chains(request):
    scenario = scenario_with_links(request.param)
    engines = {backend: EngineDynamics(scenario, backend=backend) for backend in ("c", "python")}
    return scenario, ChaserDynamics(scenario.chaser), engines


def test_the_engine_is_the_symbolic_model_on_random_states(chains, rng):
    """H, C, J, J_g, the end-effector pose and the momentum to 1e-10 relative, in Python (MuJoCo's Python
    functions) and compiled (engine.c), on random states (angles anywhere: the pose's angle on the
    symbolic branch, never wrapped)."""
    _scenario, symbolic, engines = chains
    assert [e.backend for e in engines.values()] == ["c", "python"]
    for _ in range(50):
        q, qd = random_state(rng, symbolic.n)
        q[3:-2] *= 3.0  # summed angles well past +-pi
        want = _quantities(symbolic, q, qd)
        for engine in engines.values():
            got = _quantities(engine, q, qd)
            for name, value in want.items():
                assert _relative(got[name], value) <= 1e-10, (engine.backend, name)
    Q, Qd = rng.uniform(-1, 1, (40, symbolic.n)), rng.uniform(-1, 1, (40, symbolic.n))
    for engine in engines.values():
        assert _relative(engine.momentum_series(Q, Qd), symbolic.momentum_series(Q, Qd)) <= 1e-10


def test_the_compiled_engine_is_its_python_reference(chains, rng):
    """engine.c's functions and MuJoCo's Python functions: the same calls, the same numbers."""
    _scenario, _symbolic, engines = chains
    for _ in range(20):
        q, qd = random_state(rng, engines["c"].n)
        c, py = _quantities(engines["c"], q, qd), _quantities(engines["python"], q, qd)
        for name in c:
            assert _relative(c[name], py[name]) <= 1e-13, name


def test_the_compiled_engine_redoes_what_a_new_state_needs(chains, rng):
    """engine.c skips the stages already done at the same positions: calls in any order, at states that
    change or repeat, give what MuJoCo's Python functions give."""
    _scenario, _symbolic, engines = chains
    states = [random_state(rng, engines["c"].n) for _ in range(3)]
    calls = ("ee_pose", "ee_jacobian", "mass_matrix", "ee_pose", "bias", "momentum", "ee_jacobian")
    for k in range(12):
        q, qd = states[k % 2] if k < 6 else states[rng.integers(3)]
        name = calls[k % len(calls)]
        args = (q, qd) if name in ("bias", "momentum") else (q,)
        c, py = getattr(engines["c"], name)(*args), getattr(engines["python"], name)(*args)
        assert _relative(c, py) <= 1e-13, (k, name)


def test_the_engines_coordinates_and_bias_are_the_symbolic_models(chains, rng):
    """The joints in coordinate order, and the bias free of the springs: at rest with the springs
    stretched, C is zero while MuJoCo's passive force is the spring force of Eq. 1-2."""
    scenario, symbolic, engines = chains
    engine = engines["python"]
    names = tuple(engine.model.joint(i).name for i in range(engine.model.njnt))
    assert names == engine.layout.mjcf_joint_names and engine.model.nv == symbolic.n
    q, _ = random_state(rng, symbolic.n)
    q[-2:] = (0.03, 0.2)
    rest = np.zeros(symbolic.n)
    assert np.abs(engine.bias(q, rest)).max() == 0.0
    engine.data.qpos[:], engine.data.qvel[:] = q, rest
    mujoco.mj_forward(engine.model, engine.data)
    assert np.allclose(engine.data.qfrc_passive, engine.spring_forces(q, rest), rtol=1e-13, atol=0)
    assert np.abs(engine.spring_forces(q, rest)[-2:]).min() > 0


def test_the_compiled_law_on_the_engine_is_the_law_on_the_symbolic_model():
    """The first samples of ``combined``'s and ``allocated``'s laws in C with either model."""
    base = load_scenario()
    for strategy in ("combined", "allocated"):
        commands = {}
        for kind in ("symbolic", "engine"):
            scenario = _with_model(base, kind)
            result = simulate(scenario, strategy, duration=0.5, implementation="c")
            assert result.status.value == "completed"
            commands[kind] = np.column_stack([result["base_wrench"], result["tau"]])
        assert _relative(commands["engine"], commands["symbolic"]) <= 1e-9, strategy


def test_the_engine_model_believes_the_model_error_not_the_plant():
    """With [control.model_error], the engine's model is the symbolic one of the same believed chaser, and
    not the plant's."""
    error = {"mass": 0.1, "inertia": -0.2}
    truth = scenario_from_dict({"control": {"model": "engine", "model_error": error}})
    believed = truth.believed()
    engine = controller_model(believed)
    assert isinstance(engine, EngineDynamics)
    symbolic = ChaserDynamics(believed.chaser)
    plant = MujocoPlant(truth)
    q = np.array([0.1, -0.2, 0.3, 0.5, -0.7, 0.4, 0.01, 0.05])
    assert _relative(engine.mass_matrix(q), symbolic.mass_matrix(q)) <= 1e-12
    assert engine.model is not plant.model
    plant.data.qpos[: len(q)] = q
    mujoco.mj_forward(plant.model, plant.data)
    M = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, plant.data, M)
    assert _relative(engine.mass_matrix(q), M[: len(q), : len(q)]) > 0.01


def test_auto_is_symbolic_up_to_the_derivations_limit_and_the_engine_beyond():
    assert model_kind(load_scenario()) == "symbolic"
    long = scenario_from_dict({"chaser": {"links": LONG}})
    assert long.control.model == "auto" and model_kind(long) == "engine"
    at_limit = scenario_from_dict({"chaser": {"links": LONG[:AUTO_SYMBOLIC_LINKS]}})
    assert model_kind(at_limit) == "symbolic"
    beyond = scenario_from_dict({"chaser": {"links": LONG[: AUTO_SYMBOLIC_LINKS + 1]}})
    assert model_kind(beyond) == "engine"
    asked = {"links": LONG[:MAX_SYMBOLIC_LINKS]}
    assert model_kind(scenario_from_dict({"chaser": asked, "control": {"model": "symbolic"}})) == "symbolic"
    assert isinstance(controller_model(scenario_from_dict({"control": {"model": "engine"}})), EngineDynamics)


def test_a_symbolic_model_of_a_chain_beyond_the_derivation_is_refused_in_one_line():
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict({"chaser": {"links": LONG}, "control": {"model": "symbolic"}})
    said = str(caught.value)
    assert "control.model = 'symbolic' for 20 links" in said and "'engine'" in said
    assert len([line for line in said.splitlines() if "control.model" in line]) == 1
    with pytest.raises(ScenarioError, match="control.model"):
        scenario_from_dict({"control": {"model": "sympy"}})


@pytest.mark.parametrize("strategy", ["combined", "allocated"])
@pytest.mark.parametrize("implementation", ["c", "python"])
def test_a_twenty_link_chain_captures_with_the_engine_model(strategy, implementation):
    """A 20-link chain (beyond the derivation) through the first contact and 0.7 s of capture: completed,
    and the total momentum of chaser and target changed by the base thrusters' impulse alone (the only
    external force) over every 1 s window, as test_physics holds the paper's chain to."""
    scenario = scenario_from_dict({"chaser": {"links": LONG}, "simulation": {"duration": 1.0}})
    result = simulate(scenario, strategy, implementation=implementation)
    assert result.status.value == "completed", result.message
    assert result["contact_force"].max() > 10.0  # the capture has begun
    errors = momentum_balance(result, scenario).errors(1.0)
    assert errors["total"]["relative"] < 2e-3 and errors["chaser"]["relative"] < 2e-3, errors


def test_the_paper_run_with_the_engine_model_in_the_first_five_seconds():
    """The paper's run with ``combined`` and the engine's model: every channel within 1e-10 of the
    symbolic model's over the first 5 s (contact, detumbling begun)."""
    runs = {}
    base = load_scenario()
    for kind in ("symbolic", "engine"):
        scenario = _with_model(base, kind)
        runs[kind] = simulate(scenario, "combined", duration=5.0, implementation="c")
    channels = ("q", "qd", "tau", "base_wrench", "contact_force", "target_pose", "target_twist", "ee_ref")
    for channel in channels:
        assert _relative(runs["engine"][channel], runs["symbolic"][channel]) <= 1e-10, channel
    for kind, run in runs.items():  # the run says which model its controller had
        assert run.metadata["controller_model"] == kind


@pytest.mark.slow
def test_the_paper_capture_requirements_with_the_engine_model():
    """The paper's 40 s capture with ``combined``: the requirements' verdicts and the stable interval the
    same; the base displacement (c) and the stable time (e) to 1e-4 relative. The stable state's values
    (a), (b), (d) are residuals near 1e-10 (m, m/s, N) after the light, intermittent contact near 8.5 s
    has amplified rounding differences to 1e-3 of the channels (docs/design.md; measured: up to 2.4x
    apart at 40 s): they are held to 1e-4 of their thresholds (measured: 1.9e-7 at most)."""
    base = load_scenario()
    evaluations = {}
    for kind in ("symbolic", "engine"):
        scenario = _with_model(base, kind)
        evaluations[kind] = evaluate(simulate(scenario, "combined", implementation="c"), scenario)
    symbolic, engine = evaluations["symbolic"], evaluations["engine"]
    assert engine.stable_since == symbolic.stable_since and engine.all_passed == symbolic.all_passed
    for key, want in symbolic.requirements.items():
        got = engine.requirements[key]
        assert got.passed == want.passed
        scale = abs(want.value) if key[0] in "ce" else want.threshold
        assert abs(got.value - want.value) <= 1e-4 * scale, (key, got.value, want.value)


def test_without_a_compiler_the_engine_model_is_mujocos_python_functions(monkeypatch):
    """No compiler: MuJoCo's Python functions serve (no compiled law: the strategies' Python reference
    runs); a C back end asked for is refused in one line."""
    from spacecapture.model import engine as engine_module

    monkeypatch.setattr(engine_module, "find_compiler", lambda: None)
    scenario = scenario_with_links(3)
    dyn = EngineDynamics(scenario)
    assert dyn.backend == "python" and dyn.compiled_function("terms_jg") is None
    assert dyn.bind_compiled("terms_jg", (), ()) is None
    q = np.array([0.1, -0.2, 0.3, 0.5, -0.7, 0.4, 0.01, 0.05])
    assert _relative(dyn.mass_matrix(q), ChaserDynamics(scenario.chaser).mass_matrix(q)) <= 1e-12
    with pytest.raises(ScenarioError, match="backend 'c' asked for"):
        EngineDynamics(scenario, backend="c")


def test_the_command_line_refuses_a_symbolic_model_of_twenty_links_in_one_line(tmp_path):
    import subprocess
    import sys

    links = "".join("[[chaser.links]]\nmass = 2.0\nlength = 0.15\ninertia = 0.004\n" for _ in LONG)
    (tmp_path / "long.toml").write_text(links + '[control]\nmodel = "symbolic"\n')
    done = subprocess.run([sys.executable, "-m", "spacecapture", "run", "--scenario", "long.toml", "--quiet",
                           "--no-figures", "--out", "out"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: long.toml: control.model = 'symbolic' for 20 links: the symbolic model is derived for at "
        "most 16; use 'engine' or 'auto' (MuJoCo's model)"
    ]
    assert not (tmp_path / "out").exists()
