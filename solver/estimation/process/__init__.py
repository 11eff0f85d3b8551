"""Process models of uncertainty coordinates (see :mod:`.base`); the built-in
ones register themselves on import."""

from . import constant, constant_velocity, random_walk  # noqa: F401  (they register themselves)
from .base import PROCESS_MODELS, ProcessModel, block_diag, register_process_model

__all__ = ["PROCESS_MODELS", "ProcessModel", "block_diag", "register_process_model"]
