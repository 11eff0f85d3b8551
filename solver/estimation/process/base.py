"""Process models of uncertainty coordinates (how chi_u moves between two
ticks), discretised over one tick dt [s]: ``blocks(q, dt) -> (F, Q)`` of one
uncertainty with k coordinates and per-coordinate process noise q, such that

    x[n+1] = F x[n] + w,   E[w w^T] = Q

with x the uncertainty's part of the estimator's state: its k coordinates,
then (a model with ``has_rate``) their k rates chi'. The estimator's state
stacks the uncertainties in order; its F and Q are block diagonal.

A process model is one file: subclass :class:`ProcessModel` with a
``name``, :func:`register_process_model`, and ``uncertainties[].model`` can
name it.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ...spec.errors import Issue
from ...spec.registry import PROCESS_MODELS


class ProcessModel:
    """How one uncertainty's coordinates move between ticks (a subclass per model)."""

    name: ClassVar[str]
    has_rate: ClassVar[bool] = False
    """the state carries the rates chi' after the coordinates (2k entries): a moving object, whose rows get the
    feedforward -J_u chi_hat'"""
    description: ClassVar[str] = ""

    def state_size(self, k: int) -> int:
        """The state entries of an uncertainty with k coordinates (2k with rates)."""
        return 2 * k if self.has_rate else k

    def blocks(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(F, Q) of one uncertainty with per-coordinate process noise q (k coordinates) over dt [s]."""
        raise NotImplementedError

    def check(self, uncertainty, path: str) -> list[Issue]:
        """What this model refuses of an uncertainty (its JSON path ``path``)."""
        return []


def register_process_model(cls: type[ProcessModel]) -> type[ProcessModel]:
    """Make a process model available to task files by its ``name`` (usable as a class decorator)."""
    PROCESS_MODELS.add(cls.name, cls())
    return cls


def block_diag(mats: list[np.ndarray]) -> np.ndarray:
    n = sum(m.shape[0] for m in mats)
    out = np.zeros((n, n))
    i = 0
    for m in mats:
        k = m.shape[0]
        out[i:i + k, i:i + k] = m
        i += k
    return out


__all__ = ["PROCESS_MODELS", "ProcessModel", "block_diag", "register_process_model"]
