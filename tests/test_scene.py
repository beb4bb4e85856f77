"""The scene as one MjSpec: the same compiled model as main's MJCF text (237d4e1), field for field; the
patched keyframe and solref what a fresh compile of the finished spec gives; the same runs; one compile
per run and per campaign run."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from spacecapture import simulate
from spacecapture.control import strategy_names
from spacecapture.feasibility import feasibility
from spacecapture.plant import scene as scene_module
from spacecapture.plant.scene import Scene, build_scene, chaser_model, viewer_mjcf

from .scene_cases import FIXTURES, SCENES, scenario_of


def _fields(model) -> dict[str, object]:
    """Every array, name table and option of a compiled model."""
    out: dict[str, object] = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name)
        if isinstance(value, np.ndarray | bytes):
            out[name] = value
    for name in dir(model.opt):
        value = getattr(model.opt, name)
        if not name.startswith("_") and isinstance(value, np.ndarray | float | int):
            out[f"opt.{name}"] = np.asarray(value)
    return out


def _differing(model, other) -> list[str]:
    """The fields in which two compiled models differ in any bit (NaN equal to NaN)."""
    mine, theirs = _fields(model), _fields(other)
    assert len(mine) > 400 and mine.keys() == theirs.keys()
    bad = []
    for name, value in mine.items():
        them = theirs[name]
        if isinstance(value, bytes):
            same = value == them
        else:
            assert isinstance(value, np.ndarray) and isinstance(them, np.ndarray)
            nan = value.dtype.kind == "f"
            same = value.dtype == them.dtype and np.array_equal(value, them, equal_nan=nan)
        if not same:
            bad.append(name)
    return bad


def _main(name: str, kind: str = ""):
    return mujoco.MjModel.from_xml_path(str(FIXTURES / f"{name}{kind}.xml"))


@pytest.mark.parametrize("name", SCENES)
def test_the_spec_compiles_to_mains_scene_bit_for_bit(name):
    """Every field of the compiled model (masses, inertias, joints, geoms, the pair, sensors, options,
    names, the keyframe) is main's, whose XML carried every double in full (repr)."""
    scene = build_scene(scenario_of(name))
    assert _differing(scene.model, _main(name)) == []


@pytest.mark.parametrize("name", ["paper", "moved"])
def test_the_model_is_a_compile_of_the_finished_spec(name):
    """The keyframe and the solref, computed on the compiled model and written into it, are what MuJoCo
    gives for the finished spec: the plant's model is the spec's, nothing else edited."""
    scene = build_scene(scenario_of(name))
    fresh = scene.spec.compile()
    assert _differing(scene.model, fresh) == []
    np.testing.assert_array_equal(fresh.key_qpos[0], scene.initial.qpos)
    assert fresh.pair_solref[0][0] == -scenario_of(name).contact.stiffness / scene.initial.effective_mass


@pytest.mark.parametrize("name", ["paper", "links4", "moved"])
def test_the_printed_scene_is_mains_viewer_scene(name):
    """``spacecapture mjcf``: MuJoCo's to_xml of the viewer's spec compiles to main's viewer scene, field for
    field (its numbers printed at 17 digits), and says what it is."""
    text = viewer_mjcf(scenario_of(name))
    assert _differing(mujoco.MjModel.from_xml_string(text), _main(name, ".viewer")) == []
    assert "MjSpec" in text and "17 significant digits" in text


@pytest.mark.parametrize("name", ["paper", "links4"])
def test_the_chaser_alone_is_mains(name):
    assert _differing(chaser_model(scenario_of(name)), _main(name, ".chaser")) == []


def _mains_scene(name: str) -> Scene:
    """A scene whose model is compiled from main's MJCF text (its spec parsed from it)."""
    text = (FIXTURES / f"{name}.xml").read_text()
    scenario = scenario_of(name)
    return Scene(scenario, mujoco.MjSpec.from_string(text), mujoco.MjModel.from_xml_string(text),
                 build_scene(scenario).initial)  # fmt: skip


@pytest.mark.parametrize(("name", "implementation"), [("paper", "auto"), ("realistic", "auto"),
                                                       ("paper", "python")])  # fmt: skip
def test_the_same_runs_as_on_mains_scene(name, implementation):
    """Every channel of every registered strategy through the first contact (0.5 s), on the spec's scene
    (its plant on the data the initial state was computed on) and on main's MJCF (a new data): equal bit
    for bit, status and message too."""
    scenario = scenario_of(name)
    main = _mains_scene(name)
    for strategy in strategy_names():
        ours = simulate(scenario, strategy, duration=0.5, progress=False, implementation=implementation)
        theirs = simulate(scenario, strategy, duration=0.5, progress=False, implementation=implementation,
                          scene=main)  # fmt: skip
        assert (ours.status, ours.message) == (theirs.status, theirs.message)
        assert ours.channels.keys() == theirs.channels.keys()
        for channel, values in ours.channels.items():
            np.testing.assert_array_equal(values, theirs[channel], err_msg=f"{strategy}: {channel}")
        assert ours["contact_force"].max() > 0  # the runs reach the contact


def _counting(monkeypatch) -> list[int]:
    compiled: list[int] = []
    compile_spec = scene_module.compile_spec

    def counted(spec):
        compiled.append(1)
        return compile_spec(spec)

    monkeypatch.setattr(scene_module, "compile_spec", counted)
    return compiled


def test_a_run_and_a_campaign_run_compile_the_scene_once(monkeypatch):
    from spacecapture.campaign.execute import run_one
    from spacecapture.campaign.spec import RunSpec

    compiled = _counting(monkeypatch)
    simulate(scenario_of("paper"), "none", duration=0.01, progress=False)
    assert len(compiled) == 1
    compiled.clear()
    row = run_one(RunSpec(index=0, scenario=0, strategy="none", values={}), {}, 0.01)
    assert row["status"] == "completed" and isinstance(row["feasible"], bool)
    assert len(compiled) == 1


def test_feasibility_on_a_built_scene_is_feasibility():
    scenario = scenario_of("moved")
    assert feasibility(scenario, scene=build_scene(scenario)) == feasibility(scenario)


def test_a_scene_of_another_scenario_is_refused():
    from spacecapture.plant import MujocoPlant

    with pytest.raises(ValueError, match="another scenario"):
        MujocoPlant(scenario_of("paper"), build_scene(scenario_of("moved")))
