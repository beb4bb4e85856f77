"""The MuJoCo scene, the plant, the loop and the result: the open-loop impact of strategy ``none``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacecapture import Command, Result, ScenarioError, Status, load_scenario, simulate
from spacecapture.control import register_strategy
from spacecapture.plant import MujocoPlant, initial_scene
from spacecapture.plant.scene import contact_solref
from spacecapture.scenario import scenario_from_dict


@pytest.fixture(scope="module")
def impact() -> Result:
    """The paper's scenario with no control: 4 s covers the impact, the compression and the separation."""
    return simulate(load_scenario(), "none", duration=4.0, progress=False)


def test_scene_has_target_on_three_planar_joints():
    plant = MujocoPlant(load_scenario())
    assert plant.model.nv == 11 and plant.model.nq == 11
    names = [plant.model.joint(i).name for i in range(plant.model.njnt)]
    assert names[-3:] == ["target_x", "target_y", "target_th"]
    # only the plate and the target may collide: every geom has contype = conaffinity = 0, one explicit pair
    assert not plant.model.geom_contype.any() and not plant.model.geom_conaffinity.any()
    assert plant.model.npair == 1


def test_initial_conditions_follow_the_scenario():
    s = load_scenario()
    plant = MujocoPlant(s)
    qpos, qvel = plant.data.qpos, plant.data.qvel
    face = plant.sensor("face_pos")[:2]
    axis = plant.tool_axis()
    a = s.target.size[0]
    gap = (qpos[8:10] - face) @ axis - a / 2
    assert gap == pytest.approx(s.initial.target.gap, abs=1e-12)
    assert qvel[8:10] @ axis == pytest.approx(-s.initial.target.speed)
    assert qvel[10] == pytest.approx(math.radians(1.4))
    assert plant.contact_force() == 0.0 and plant.penetration() == 0.0
    m = plant.measure()
    assert np.allclose(m.target_twist, qvel[8:11]) and np.allclose(m.joint_angles, s.initial.arm_angles)


def test_measurement_is_relative_to_the_base():
    s = scenario_from_dict({"initial": {"base_pose": [0.1, -0.2, 0.05], "base_twist": [0.01, 0.02, 0.001]}})
    plant = MujocoPlant(s)
    m = plant.measure()
    qpos, qvel = plant.data.qpos, plant.data.qvel
    assert np.allclose(m.target_pose, qpos[8:11] - qpos[:3])
    assert np.allclose(m.target_twist, qvel[8:11] - qvel[:3])
    assert np.allclose(m.spring_offsets, qpos[6:8]) and np.allclose(m.base_twist, [0.01, 0.02, 0.001])


def test_contact_stiffness_is_physical():
    """At first touch, before the axial spring loads the contact, force over penetration is the scenario's
    stiffness in N/m (not MuJoCo's mass-normalized number). Under a sustained load the engine's contact is
    stiffer than that (it rejects most of the unconstrained acceleration); docs/paper-mapping.md."""
    for stiffness in (2e4, 1e5):
        gentle = {"speed": 0.05, "spin": 0.0, "gap": 0.0005}
        s = scenario_from_dict(
            {"contact": {"stiffness": stiffness, "damping": 0.0}, "initial": {"target": gentle}}
        )
        plant = MujocoPlant(s)
        ratios = []
        while len(ratios) < 3 and plant.time < 0.1:
            plant.step()
            depth = plant.penetration()
            if depth > 0:
                ratios.append(plant.contact_force() / depth)
        assert len(ratios) == 3, "the target never touched the plate"
        assert np.allclose(ratios, stiffness, rtol=0.03)


def test_solref_is_stiffness_over_effective_mass():
    s = load_scenario()
    init = initial_scene(s)
    k, b = contact_solref(s, init.effective_mass)
    assert k == pytest.approx(-s.contact.stiffness / init.effective_mass)
    assert b == pytest.approx(-s.contact.damping / init.effective_mass)
    # slider + plate on the spring against 115 kg: a few kg
    assert 3.0 < init.effective_mass < 5.0


def test_open_loop_impact_hits_compresses_and_rebounds(impact):
    assert impact.status is Status.COMPLETED
    force, t = impact["contact_force"], impact.t
    touching = force > 0
    assert touching.any()
    first = t[touching][0] + (t[1] - t[0])  # the force of a sample acts over the interval after it
    gap, speed = load_scenario().initial.target.gap, load_scenario().initial.target.speed
    assert first == pytest.approx(gap / speed, abs=0.01)  # the target covers the gap at its speed
    dxs = impact.column("q", "dxs")
    assert dxs.min() < -0.02  # the axial spring compresses by centimetres
    # the target separates: at the end no contact, and the distance from plate to target grows
    assert not touching[-200:].any()
    face_to_target = impact["target_pose"][:, 0] - impact["ee_pose"][:, 0]
    assert face_to_target[-1] > face_to_target[t.searchsorted(2.0)] > face_to_target[touching.argmax()]


def test_contact_force_is_zero_before_contact_and_while_apart(impact):
    s = load_scenario()
    force, t = impact["contact_force"], impact.t
    penetration = impact["penetration"]
    assert np.all(force[t < 0.9 * s.initial.target.gap / s.initial.target.speed] == 0.0)
    # the force of a sample is the one applied over the interval after it: a touch within the interval
    # (RK4's stages may meet the target mid-step) counts, a force far from any penetration does not
    near = np.convolve(penetration > 0, np.ones(5), mode="same") > 0
    assert np.all(force[~near] == 0.0)
    assert np.all(force >= 0)


def test_momentum_is_conserved_through_the_impact():
    plant = MujocoPlant(load_scenario())
    p0 = plant.momentum()
    scale = np.abs(p0).max()
    for _ in range(40):
        plant.step(50)
        assert np.abs(plant.momentum() - p0).max() <= 1e-6 * scale


def test_mechanical_energy_never_grows(impact):
    energy = impact["energy"].sum(axis=1)
    e0 = energy[0]
    assert energy.max() <= e0 * (1 + 1e-9)
    # the contact stores a little energy that the engine does not count as potential; away from contact
    # the engine's energy must not rise from one contact-free sample to the next
    free = impact["penetration"] == 0
    assert np.all(np.diff(energy[free]) <= 1e-9 * e0)
    assert energy[-1] < e0  # the spring dampers and the contact dissipate


def test_result_round_trip(tmp_path, impact):
    impact.save(tmp_path)
    again = Result.load(tmp_path)
    assert again.status is impact.status and again.message == impact.message
    for name, values in impact.channels.items():
        assert np.array_equal(values, again[name], equal_nan=True), name
    assert again.labels == impact.labels and again.units == impact.units
    frame = impact.to_dataframe()
    assert "q[th1]" in frame.columns and len(frame) == len(impact.t)
    assert again.metadata["strategy"] == "none" and again.metadata["scenario"]["target"]["mass"] == 115.0


def test_control_period_is_an_integer_multiple_of_the_step():
    with pytest.raises(
        ScenarioError, match="simulation.control_period = 0.0025: must be an integer multiple"
    ):
        scenario_from_dict({"simulation": {"control_period": 0.0025}})
    s = scenario_from_dict({"simulation": {"control_period": 0.004, "log_period": 0.002}})
    calls = []

    class Recorder:
        def reset(self, scenario, first):
            pass

        def __call__(self, t, measurement):
            calls.append(t)
            return Command.zero(3)

    result = simulate(s, Recorder(), duration=0.1, progress=False)
    assert np.allclose(np.diff(calls), 0.004)
    assert np.allclose(np.diff(result.t), 0.002)


def test_commands_are_held_between_samples():
    s = scenario_from_dict({"simulation": {"control_period": 0.005}})
    count = iter(range(1000))

    class Ramp:
        def reset(self, scenario, first):
            pass

        def __call__(self, t, measurement):
            return Command(np.zeros(3), np.full(3, float(next(count))))

    result = simulate(s, Ramp(), duration=0.05, progress=False)
    tau = result["tau"][:, 0]
    assert np.array_equal(tau[:-1], np.repeat(np.arange(10.0), 5))


def test_bad_inputs_of_the_plant():
    with pytest.raises(ScenarioError, match="contact.stiffness = -10.0"):
        scenario_from_dict({"contact": {"stiffness": -10.0}})
    with pytest.raises(ScenarioError, match="initial.target.gap = -0.02"):
        scenario_from_dict({"initial": {"target": {"gap": -0.02}}})
    tilted = scenario_from_dict({"initial": {"target": {"gap": 0.01, "attitude": "10 deg"}}})
    with pytest.raises(ScenarioError, match="the target starts .* mm inside the plate"):
        MujocoPlant(tilted)
    with pytest.raises(ScenarioError, match="unknown; registered strategies: .*none"):
        simulate(load_scenario(), "no-such-strategy", duration=0.01)


def test_a_diverging_run_stops_with_its_status_and_keeps_the_data():
    @register_strategy("test-kick")
    class Kick:
        """Pushes the arm ever harder: the energy grows beyond the bound."""

        def reset(self, scenario, first):
            pass

        def __call__(self, t, measurement):
            return Command(np.zeros(3), np.full(3, 2000.0))

    result = simulate(load_scenario(), "test-kick", duration=20.0, progress=False)
    assert result.status is Status.DIVERGED and "mechanical energy" in result.message
    assert 0 < result.t[-1] < 20.0 and np.isfinite(result["q"]).all()
    assert len(result.t) == len(result["contact_force"])


@pytest.mark.parametrize("body", ["base", "target"])
def test_a_scene_mujoco_refuses_is_a_scenario_error_naming_the_body(body):
    """The one compile (the chaser's bodies too, which the chaser's own compile once raised as MuJoCo's bare
    ValueError) refused as a ScenarioError that names the body and MuJoCo's least value. The schema refuses
    such values first (its least mass and inertia); the scenario is built past it, to reach the engine."""
    scenario = load_scenario()
    if body == "base":
        base = scenario.chaser.base.model_copy(update={"mass": 1e-20})
        tiny = scenario.model_copy(update={"chaser": scenario.chaser.model_copy(update={"base": base})})
    else:
        tiny = scenario.model_copy(update={"target": scenario.target.model_copy(update={"inertia": 1e-20})})
    with pytest.raises(ScenarioError, match=f"does not compile in MuJoCo: .*'{body}'.*mjMINVAL"):
        MujocoPlant(tiny)
