"""The controllers' model of the chaser: the Lagrangian model of Section 2 (symbolic derivation, generated
numeric code) or MuJoCo's own (the engine), behind one interface and one choosing function."""

from .dynamics import ChainModel, ChaserDynamics, parameter_vector
from .engine import EngineDynamics, controller_model, model_kind
from .names import parameter_names

__all__ = [
    "ChainModel",
    "ChaserDynamics",
    "EngineDynamics",
    "controller_model",
    "model_kind",
    "parameter_names",
    "parameter_vector",
]
