"""What an estimator reports each tick (logged as ``E/<name>/status``)."""

from __future__ import annotations

from enum import IntEnum


class EstimatorStatus(IntEnum):
    """What an estimator did at a tick (the log's ``E/<name>/status``)."""

    OK = 0
    """predicted, and updated with every usable sample"""
    REJECTED = 1
    """this tick's update was refused (innovation covariance not positive definite or ill-conditioned,
    or a non-finite prediction): the estimate is held at its prediction"""
    DIVERGED = 2
    """the state or covariance became non-finite or a standard deviation exceeded its bound:
    the estimate is held (frozen) until reset"""
    ERROR = 3
    """an exception inside the estimator: the estimate is held (frozen) until reset"""
    DISABLED = 4
    """``enabled: false``: the uncertain objects stay at the prior mean"""

    @property
    def label(self) -> str:
        return self.name.lower()


__all__ = ["EstimatorStatus"]
