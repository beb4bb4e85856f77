"""The independent plant: the MuJoCo scene generated from the scenario, and the object that steps it."""

from .chain import chaser_mjcf
from .initial import InitialScene, initial_chaser_state, initial_scene
from .mjcf import scene_mjcf, viewer_mjcf
from .plant import MujocoPlant, compressive_force

__all__ = [
    "InitialScene",
    "MujocoPlant",
    "chaser_mjcf",
    "compressive_force",
    "initial_chaser_state",
    "initial_scene",
    "scene_mjcf",
    "viewer_mjcf",
]
