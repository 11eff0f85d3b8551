"""Charts: how the relative pose of two feature frames becomes coordinates z
(see :mod:`.base`); the built-in ones register themselves on import."""

from . import cylindrical, distance, pose, pose6, rotation, spherical  # noqa: F401  (they register themselves)
from .base import CHARTS, DEFAULT_CHART, SINGULAR_EPS, Chart, PairPlan, get_chart, register_chart, safe_radius, skew

__all__ = ["CHARTS", "Chart", "DEFAULT_CHART", "PairPlan", "SINGULAR_EPS", "get_chart", "register_chart",
           "safe_radius", "skew"]
