"""Controllers and the registry of strategies."""

from . import passive  # noqa: F401  (registers "none")
from .base import Controller, make_controller, register_strategy, strategy_names

__all__ = ["Controller", "make_controller", "register_strategy", "strategy_names"]
