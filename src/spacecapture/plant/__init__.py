"""The independent plant: the MuJoCo scene built from the scenario as one spec (:mod:`.scene`), and the
object that steps it (:mod:`.plant`)."""

from .plant import MujocoPlant, compressive_force
from .scene import (
    InitialScene,
    Scene,
    build_scene,
    chaser_model,
    chaser_spec,
    initial_chaser_state,
    initial_scene,
    viewer_mjcf,
)

__all__ = [
    "InitialScene",
    "MujocoPlant",
    "Scene",
    "build_scene",
    "chaser_model",
    "chaser_spec",
    "compressive_force",
    "initial_chaser_state",
    "initial_scene",
    "viewer_mjcf",
]
