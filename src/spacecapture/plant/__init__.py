"""The independent plant: the MuJoCo scene generated from the scenario."""

from .mjcf import chaser_mjcf, initial_scene, scene_mjcf
from .plant import Command, Measurement, MujocoPlant

__all__ = ["Command", "Measurement", "MujocoPlant", "chaser_mjcf", "initial_scene", "scene_mjcf"]
